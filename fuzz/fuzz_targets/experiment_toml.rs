//! Fuzz target: the experiment TOML reader (`pgl_learn::TrainConfig::from_toml_str`, which
//! parses and validates a config).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = pgl_learn::TrainConfig::from_toml_str(text, "fuzz.toml");
    }
});
