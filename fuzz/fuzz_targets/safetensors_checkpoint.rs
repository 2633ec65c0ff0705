//! Fuzz target: the safetensors reader of checkpoints (`pgl_nn::io::from_bytes`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pgl_nn::io::from_bytes(data);
});
