//! Records the git commit the CLI is built from as `NSA_GIT_COMMIT`, which `main` hands to
//! `nsa_master::provenance::set_commit` (a build script here, in the leaf crate, rather than in
//! nsa-master: a new commit then rebuilds only the CLI, not every crate above nsa-master): `$NSA_GIT_COMMIT` if set (a build outside a checkout, e.g. a wheel
//! built from an sdist), else `git rev-parse HEAD`, else "unknown". Rebuilt when HEAD moves.

use std::path::Path;
use std::process::Command;

fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (out.status.success() && !s.is_empty()).then_some(s)
}

fn main() {
    println!("cargo:rerun-if-env-changed=NSA_GIT_COMMIT");
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let dir = Path::new(&dir);
    if let Some(git_dir) = git(dir, &["rev-parse", "--absolute-git-dir"]) {
        let git_dir = Path::new(&git_dir);
        // HEAD (a checkout), its reflog (every commit, also in a worktree) and the branch ref.
        let mut watch = vec![git_dir.join("HEAD"), git_dir.join("logs").join("HEAD")];
        if let (Some(common), Some(branch)) = (
            git(dir, &["rev-parse", "--git-common-dir"]),
            git(dir, &["rev-parse", "--symbolic-full-name", "HEAD"]),
        ) {
            let common = dir.join(common);
            watch.push(common.join(&branch));
            watch.push(common.join("packed-refs"));
        }
        for p in watch.iter().filter(|p| p.exists()) {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    let commit = std::env::var("NSA_GIT_COMMIT")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .or_else(|| git(dir, &["rev-parse", "HEAD"]))
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=NSA_GIT_COMMIT={commit}");
}
