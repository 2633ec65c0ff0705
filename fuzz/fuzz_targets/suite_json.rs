//! Fuzz target: the suite reader (`pgl_env::SuiteFile` parse, then `to_instances`, which
//! checks every import invariant). Any input must give `Ok` or `Err`, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = serde_json::from_slice::<pgl_env::SuiteFile>(data) {
        let _ = file.to_instances();
    }
});
