//! Records the commit flexloop is built from (`FLEXLOOP_COMMIT`, for the
//! provenance of every summary and recording): `git describe` of the
//! work tree, with `-dirty` for uncommitted changes; "unknown" outside a
//! git checkout (a crates.io build).

fn main() {
    let commit = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=FLEXLOOP_COMMIT={commit}");
    // A new commit or a changed index re-runs this.
    for path in [".git/HEAD", ".git/index"] {
        if std::path::Path::new(path).exists() {
            println!("cargo:rerun-if-changed={path}");
        }
    }
}
