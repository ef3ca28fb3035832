//! Records the git commit the program is built from (`VIBROBOWL_GIT_COMMIT`, in `summary.json`).

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let commit = match git(&["rev-parse", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        _ => "unknown".to_string(),
    };
    println!("cargo:rustc-env=VIBROBOWL_GIT_COMMIT={commit}");
    // a new commit, a checkout, or an edit of the sources (for the -dirty mark)
    // (only paths that exist: cargo reruns the script on every build for a missing one)
    for path in [".git/HEAD", ".git/index", ".git/refs/heads", ".git/packed-refs", "src", "Cargo.toml"] {
        if std::path::Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
