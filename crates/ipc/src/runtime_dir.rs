//! The directory iceoryx2 keeps its state in (its nodes, services and
//! event sockets), only its owner's: a user's runs never meet another
//! user's, and nobody else can create it first, take a publisher slot in
//! it or read from it.
//!
//! The base, in order: `$FLEXLOOP_RUNTIME_DIR` if set, else
//! `$XDG_RUNTIME_DIR/flexloop` (the login session's own directory, per
//! the XDG Base Directory spec), else `/tmp/flexloop-<uid>`. It is created
//! with mode 0700 if missing, and refused with one line if it is not a
//! directory of this user's with no access for others (a symlink, another
//! owner, a mode looser than 0700). iceoryx2's root is `<base>/iceoryx2/`,
//! and its shared-memory files, which live in `/dev/shm` whatever the root,
//! carry the user's id in their prefix (`iox2_u<uid>_`), so that two users'
//! runs of the same instance name do not collide there.

use std::ffi::OsString;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Set to a directory, it is the base (tests, or a site's own layout).
pub const RUNTIME_DIR_ENV: &str = "FLEXLOOP_RUNTIME_DIR";

/// The base directory for this process's user, created or checked; the
/// error is one line naming the directory and what is wrong with it.
pub fn runtime_dir() -> Result<PathBuf, String> {
    let uid = crate::sys::effective_uid();
    let base = base_for(
        std::env::var_os(RUNTIME_DIR_ENV),
        std::env::var_os("XDG_RUNTIME_DIR"),
        uid,
    );
    ensure_private_dir(&base, uid)?;
    Ok(base)
}

/// The prefix of every file iceoryx2 makes for this user.
pub fn file_prefix() -> String {
    format!("iox2_u{}_", crate::sys::effective_uid())
}

/// The base directory from the environment's values (see the module).
fn base_for(explicit: Option<OsString>, xdg: Option<OsString>, uid: u32) -> PathBuf {
    let absolute = |v: Option<OsString>| v.map(PathBuf::from).filter(|p| p.is_absolute());
    if let Some(p) = absolute(explicit) {
        return p;
    }
    if let Some(p) = absolute(xdg) {
        return p.join("flexloop");
    }
    PathBuf::from(format!("/tmp/flexloop-{uid}"))
}

/// Creates `dir` with mode 0700 if it is missing (not its parents: a
/// missing `$XDG_RUNTIME_DIR` is an error), then checks, without following
/// a symlink, that it is a directory owned by `uid` with no permission
/// bits for group or others.
fn ensure_private_dir(dir: &Path, uid: u32) -> Result<(), String> {
    let shown = dir.display();
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(format!("cannot create the runtime directory {shown}: {e}")),
    }
    let m = std::fs::symlink_metadata(dir)
        .map_err(|e| format!("cannot read the runtime directory {shown}: {e}"))?;
    let fix = format!("remove it, or set {RUNTIME_DIR_ENV} to a directory of your own");
    if m.file_type().is_symlink() || !m.is_dir() {
        return Err(format!(
            "the runtime directory {shown} is not a directory (a symlink or a file); {fix}"
        ));
    }
    if m.uid() != uid {
        return Err(format!(
            "the runtime directory {shown} belongs to uid {}, not to this user (uid {uid}); {fix}",
            m.uid()
        ));
    }
    let mode = m.mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(format!(
            "the runtime directory {shown} has mode {mode:04o}: others could reach the run's shared memory; make it 0700 (chmod 700) or {fix}"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A fresh directory path under the system's temporary directory.
    fn scratch(tag: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!(
            "flexloop-rtdir-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&p);
        p
    }

    #[test]
    fn the_base_is_the_explicit_then_the_session_then_a_per_user_directory() {
        let some = |s: &str| Some(OsString::from(s));
        assert_eq!(
            base_for(some("/a"), some("/run/user/7"), 7),
            Path::new("/a")
        );
        assert_eq!(
            base_for(None, some("/run/user/7"), 7),
            Path::new("/run/user/7/flexloop")
        );
        // Relative values are not trusted: they depend on the working
        // directory.
        assert_eq!(
            base_for(some("rel"), some("also/rel"), 7),
            Path::new("/tmp/flexloop-7")
        );
        assert_eq!(base_for(None, None, 1000), Path::new("/tmp/flexloop-1000"));
    }

    #[test]
    fn a_missing_directory_is_made_private_and_a_private_one_is_taken() {
        let d = scratch("new");
        let uid = crate::sys::effective_uid();
        ensure_private_dir(&d, uid).unwrap();
        let m = std::fs::metadata(&d).unwrap();
        assert_eq!(m.mode() & 0o777, 0o700);
        ensure_private_dir(&d, uid).unwrap();
        std::fs::remove_dir(&d).unwrap();
    }

    #[test]
    fn a_directory_others_can_reach_or_own_is_refused_in_one_line() {
        let uid = crate::sys::effective_uid();
        let d = scratch("open");
        std::fs::create_dir(&d).unwrap();
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = ensure_private_dir(&d, uid).unwrap_err();
        assert!(e.contains("mode 0777") && !e.contains('\n'), "{e}");
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o750)).unwrap();
        assert!(
            ensure_private_dir(&d, uid)
                .unwrap_err()
                .contains("mode 0750")
        );
        // Owned by someone else (as seen from another uid).
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).unwrap();
        let e = ensure_private_dir(&d, uid.wrapping_add(1)).unwrap_err();
        assert!(e.contains("belongs to uid"), "{e}");
        std::fs::remove_dir(&d).unwrap();
        // A symlink to a private directory of ours is still refused.
        let target = scratch("target");
        std::fs::create_dir(&target).unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o700)).unwrap();
        let link = scratch("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        assert!(
            ensure_private_dir(&link, uid)
                .unwrap_err()
                .contains("not a directory")
        );
        std::fs::remove_file(&link).unwrap();
        std::fs::remove_dir(&target).unwrap();
    }
}
