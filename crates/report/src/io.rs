//! Atomic file output for every report artefact (tables, CSVs, SVGs): the bytes go to a
//! temporary file in the destination directory, are flushed to disk and renamed over the
//! target, so a reader never sees a half-written table (ARCHITECTURE.md, shared conventions).

use std::fs;
use std::path::Path;

use crate::error::{ReportError, Result};

/// Writes `bytes` to `path` atomically (temp file in the same directory, then rename; see
/// [`pgl_env::write_atomic`]). Creates the parent directory when missing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    pgl_env::write_atomic(path, bytes).map_err(|e| ReportError::io(path, e))
}

/// Reads a whole file to a string, with the path in the error.
pub fn read_to_string(path: &Path) -> Result<String> {
    fs::read_to_string(path).map_err(|e| ReportError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces_without_leaving_temp_files() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub").join("t.md");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "two");
        let names: Vec<_> = fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("t.md")]);
    }
}
