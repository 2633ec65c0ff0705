//! Fuzz target: the checkpoint state reader (`pgl_learn::checkpoint::load_state`), which only
//! takes a directory: the bytes are written as `state.json` of a temporary checkpoint.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(dir) = tempfile::tempdir() else { return };
    if std::fs::write(dir.path().join("state.json"), data).is_ok() {
        let _ = pgl_learn::checkpoint::load_state(dir.path());
    }
});
