//! Records the git commit the `qimpc` crate is built from as
//! `QIMPC_GIT_HASH` (for `summary.json`'s provenance). Outside a git
//! checkout (a source tarball, a clone without git) nothing is set and the
//! program says `unknown`; a `QIMPC_GIT_HASH` in the environment wins.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
    println!("cargo:rerun-if-env-changed=QIMPC_GIT_HASH");
    if let Ok(hash) = std::env::var("QIMPC_GIT_HASH") {
        println!("cargo:rustc-env=QIMPC_GIT_HASH={hash}");
        return;
    }
    let Some(hash) = git(&["rev-parse", "HEAD"]) else {
        return;
    };
    println!("cargo:rustc-env=QIMPC_GIT_HASH={hash}");
    // Rebuild when HEAD moves (a commit, a checkout).
    for dir in [
        git(&["rev-parse", "--git-dir"]),
        git(&["rev-parse", "--git-common-dir"]),
    ]
    .into_iter()
    .flatten()
    {
        for f in ["HEAD", "packed-refs", "refs/heads"] {
            let p = std::path::Path::new(&dir).join(f);
            if p.exists() {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
    }
}
