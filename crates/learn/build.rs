//! Build-time provenance for `meta.json`: the commit this crate was built from, whether the
//! tracked files differed from it, and the rustc version. Read from git and rustc here, at
//! build time, so a run records the binary's source, not the directory it runs in. Outside a
//! git checkout (a source tarball) the commit and dirty flag are left unset.

use std::path::Path;
use std::process::Command;

fn run(cmd: &str, args: &[&str], dir: &Path) -> Option<String> {
    let out = Command::new(cmd)
        .args(args)
        .current_dir(dir)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = Path::new(&manifest);
    let commit = run("git", &["rev-parse", "HEAD"], dir).filter(|s| !s.is_empty());
    if let Some(c) = &commit {
        println!("cargo:rustc-env=PGL_BUILD_GIT_COMMIT={c}");
        if let Some(s) = run(
            "git",
            &["status", "--porcelain", "--untracked-files=no"],
            dir,
        ) {
            println!("cargo:rustc-env=PGL_BUILD_GIT_DIRTY={}", !s.is_empty());
        }
        // Re-run when HEAD moves, the index changes (commit, add) or a branch ref does.
        for (flag, file) in [
            ("--git-dir", "HEAD"),
            ("--git-dir", "index"),
            ("--git-common-dir", "refs/heads"),
            ("--git-common-dir", "packed-refs"),
        ] {
            if let Some(g) = run("git", &["rev-parse", flag], dir) {
                let p = dir.join(g).join(file);
                if p.exists() {
                    println!("cargo:rerun-if-changed={}", p.display());
                }
            }
        }
    }
    // Edits to any crate's sources change the dirty flag.
    println!("cargo:rerun-if-changed=../../crates");
    println!("cargo:rerun-if-changed=../../Cargo.toml");
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
    if let Some(v) = run(&rustc, &["--version"], dir) {
        println!("cargo:rustc-env=PGL_BUILD_RUSTC={v}");
    }
}
