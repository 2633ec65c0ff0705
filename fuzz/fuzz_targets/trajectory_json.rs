//! Fuzz target: the trajectory reader (`pgl_env::TrajectoryFile::from_json`) and, for a file
//! that parses, the validator against a small fixed suite.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use pgl_env::{Instance, Suite, SuiteFile, TrajectoryFile};

fn suite() -> &'static (SuiteFile, Vec<Instance>) {
    static S: OnceLock<(SuiteFile, Vec<Instance>)> = OnceLock::new();
    S.get_or_init(|| {
        let f = SuiteFile::generate(&Suite::new(6, 2, 3)).expect("the suite generates");
        let i = f.to_instances().expect("the suite decodes");
        (f, i)
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(t) = TrajectoryFile::from_json(text) {
        let (f, i) = suite();
        let _ = pgl_planners::validate(f, i, &t, &pgl_planners::ValidateConfig::default());
    }
});
