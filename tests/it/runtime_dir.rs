//! iceoryx2's state lives in a directory only the run's user can reach
//! (flexloop_ipc::runtime_dir): one that others can reach or own is
//! refused in one line before anything starts, and runs of two instances
//! in one private directory go side by side.

use crate::common::{TempDir, instance, run_command};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::process::Output;

/// A lockstep run of paper case 1 with its iceoryx2 root under `base`.
fn run_in(base: &str, inst: &str, out: &str) -> std::process::Child {
    run_command(
        inst,
        out,
        &["--lockstep", "--case", "paper-case1", "--duration", "0.3"],
    )
    .env("FLEXLOOP_RUNTIME_DIR", base)
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::piped())
    .spawn()
    .unwrap()
}

fn refused(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(needle), "{err}");
}

#[test]
fn a_runtime_directory_others_can_reach_or_own_is_refused_before_anything_starts() {
    let dir = TempDir::new("rtdir-bad");
    let base = dir.0.join("base");
    std::fs::create_dir(&base).unwrap();
    std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o777)).unwrap();
    let base_s = base.display().to_string();
    let out = dir.path("run");
    let o = run_in(&base_s, &instance("rtdir-bad"), &out)
        .wait_with_output()
        .unwrap();
    refused(&o, "has mode 0777");
    assert!(!base.join("iceoryx2").exists(), "nothing made in it");
    assert!(!dir.0.join("run/summary.json").exists());
    // Owned by another user (root can give it away; others cannot make
    // such a directory, so the check is shown where the tests run as
    // root, as CI does).
    // (We are root if what we made is root's.)
    if std::fs::metadata(&dir.0).unwrap().uid() == 0 {
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::chown(&base, Some(65534), Some(65534)).unwrap();
        assert_eq!(std::fs::metadata(&base).unwrap().uid(), 65534);
        let o = run_in(&base_s, &instance("rtdir-bad"), &out)
            .wait_with_output()
            .unwrap();
        refused(&o, "belongs to uid 65534");
    }
    // A symlink to a private directory is no private directory.
    let private = dir.0.join("private");
    std::fs::create_dir(&private).unwrap();
    std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o700)).unwrap();
    let link = dir.0.join("link");
    std::os::unix::fs::symlink(&private, &link).unwrap();
    let o = run_in(&link.display().to_string(), &instance("rtdir-bad"), &out)
        .wait_with_output()
        .unwrap();
    refused(&o, "not a directory");
}

#[test]
fn two_instances_run_side_by_side_in_a_private_runtime_directory() {
    let dir = TempDir::new("rtdir-two");
    let base = dir.0.join("base");
    let base_s = base.display().to_string();
    // Made by the first run, 0700.
    let a = run_in(&base_s, &instance("rtdir-a"), &dir.path("a"));
    let b = run_in(&base_s, &instance("rtdir-b"), &dir.path("b"));
    for (name, child) in [("a", a), ("b", b)] {
        let o = child.wait_with_output().unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(dir.0.join(name).join("summary.json").exists());
    }
    let m = std::fs::metadata(&base).unwrap();
    assert_eq!(m.mode() & 0o777, 0o700);
    // iceoryx2's state was there, not in /tmp/iceoryx2.
    assert!(base.join("iceoryx2").is_dir());
}

/// The uid of the second user: `nobody`.
const OTHER_UID: u32 = 65534;

#[test]
fn two_users_run_the_same_instance_side_by_side_each_in_a_directory_of_its_own() {
    use std::os::unix::process::CommandExt;
    let dir = TempDir::new("rtdir-users");
    if std::fs::metadata(&dir.0).unwrap().uid() != 0 {
        eprintln!("skipped: running a second user's process needs root (CI runs as root)");
        return;
    }
    // The other user's results directory is its own.
    let theirs = dir.0.join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    std::os::unix::fs::chown(&theirs, Some(OTHER_UID), Some(OTHER_UID)).unwrap();
    let as_other = |c: &mut std::process::Command| {
        c.uid(OTHER_UID).gid(OTHER_UID);
    };
    // A checkout under a directory only root may enter cannot be run by
    // anyone else: nothing to show there.
    let mut probe = std::process::Command::new(env!("CARGO_BIN_EXE_flexloop"));
    as_other(probe.arg("--version"));
    if !probe.output().is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: uid {OTHER_UID} cannot run this build's binaries");
        return;
    }
    // The same instance name, each user's default runtime directory: the
    // names a neighbour could guess are the same, the state is not shared.
    let inst = instance("rtdir-users");
    let spawn = |out: String, other: bool| {
        let mut c = run_command(
            &inst,
            &out,
            &["--lockstep", "--case", "paper-case1", "--duration", "0.3"],
        );
        c.env_remove("FLEXLOOP_RUNTIME_DIR")
            .env_remove("XDG_RUNTIME_DIR")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        if other {
            as_other(&mut c);
        }
        c.spawn().unwrap()
    };
    let mine = spawn(dir.path("mine"), false);
    let other = spawn(theirs.join("run").display().to_string(), true);
    for (name, child, out) in [
        ("root's", mine, dir.0.join("mine")),
        ("nobody's", other, theirs.join("run")),
    ] {
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name} run: {err}");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&summary).unwrap();
        assert_eq!(v["cycles"], 300, "{name} run: {summary}");
    }
    let theirs_meta = std::fs::metadata(format!("/tmp/flexloop-{OTHER_UID}")).unwrap();
    assert_eq!(theirs_meta.uid(), OTHER_UID);
    assert_eq!(theirs_meta.mode() & 0o777, 0o700);
    let run_meta = std::fs::metadata(theirs.join("run/summary.json")).unwrap();
    assert_eq!(run_meta.uid(), OTHER_UID, "written by the other user");
}
