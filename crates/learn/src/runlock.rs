//! One process per run directory: `<run>/lock` holds the pid of the process training there.
//! A second `train --resume` of a live run fails with a message naming that pid; a lock left by
//! a process that no longer exists (killed with `kill -9`, a crashed node) is stale and taken
//! over. The lock file goes away when the [`RunLock`] is dropped.

use crate::error::LearnError;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The name of the lock file inside a run directory.
pub const LOCK_FILE: &str = "lock";

/// A held run-directory lock; dropping it removes the lock file.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// Whether a process with this pid exists (on Unix, `kill(pid, 0)`; elsewhere always true,
/// so a lock is never taken from a live process).
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(p) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if p <= 0 {
            return false;
        }
        // SAFETY: signal 0 only checks that the process exists and may be signalled.
        let r = unsafe { libc::kill(p, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

impl RunLock {
    /// Takes the lock of the run directory `root` (which must exist).
    pub fn acquire(root: &Path) -> Result<Self, LearnError> {
        let path = root.join(LOCK_FILE);
        // Two tries: the second after removing a stale lock.
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    writeln!(f, "{}", std::process::id())
                        .and_then(|()| f.sync_all())
                        .map_err(|e| LearnError::io(&path, e))?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    match text.trim().parse::<u32>() {
                        Ok(pid) if pid != std::process::id() && alive(pid) => {
                            return Err(LearnError::Locked {
                                path: root.to_path_buf(),
                                pid,
                                lock: path,
                            });
                        }
                        // Stale (dead process), ours, or unreadable (a writer killed between
                        // creating and writing it): take it over.
                        _ => std::fs::remove_file(&path)
                            .or_else(|e| match e.kind() {
                                std::io::ErrorKind::NotFound => Ok(()),
                                _ => Err(e),
                            })
                            .map_err(|e| LearnError::io(&path, e))?,
                    }
                }
                Err(e) => return Err(LearnError::io(&path, e)),
            }
        }
        Err(LearnError::Checkpoint(format!(
            "{}: another process took the lock at the same time",
            path.display()
        )))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_live_lock_refuses_and_a_stale_one_is_taken_over() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        let lock = RunLock::acquire(root).unwrap();
        let pid: u32 = std::fs::read_to_string(root.join(LOCK_FILE))
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert_eq!(pid, std::process::id());
        drop(lock);
        assert!(!root.join(LOCK_FILE).exists());
        // pid 1 (init) is alive and not us.
        std::fs::write(root.join(LOCK_FILE), "1\n").unwrap();
        let msg = RunLock::acquire(root).unwrap_err().to_string();
        assert!(msg.contains("in use by process 1"), "{msg}");
        // A pid beyond any real one is stale.
        std::fs::write(root.join(LOCK_FILE), "2147483000\n").unwrap();
        let _held = RunLock::acquire(root).unwrap();
        let pid = std::fs::read_to_string(root.join(LOCK_FILE)).unwrap();
        assert_eq!(pid.trim(), std::process::id().to_string());
    }
}
