#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// The suffix of a file still being written ([`Partial`]).
pub const PARTIAL_SUFFIX: &str = ".partial";

/// `path` with [`PARTIAL_SUFFIX`]: the name a [`Partial`] has until it
/// is finished.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = OsString::from(path.as_os_str());
    name.push(PARTIAL_SUFFIX);
    PathBuf::from(name)
}

/// The directory `path` is in (`.` for a bare name).
fn dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `bytes` as the whole of `path`: to a new temporary file of an
/// unguessable name in the same directory, then renamed over `path`
/// (atomic on one file system; a symlink at `path` is replaced, not
/// followed). On an error nothing is left but what `path` was. A device
/// or pipe at `path` (`/dev/null`) is written to as it is.
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    // A device or a pipe (`/dev/null`) is written to, never replaced.
    if let Ok(m) = std::fs::symlink_metadata(path)
        && !(m.is_file() || m.file_type().is_symlink() || m.is_dir())
    {
        return create_replacing(path)?.write_all(bytes);
    }
    let mut tmp = tempfile::Builder::new()
        .prefix(".flexloop-")
        .tempfile_in(dir_of(path))?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_data()?;
    set_readable(tmp.as_file())?;
    tmp.persist(path).map(drop).map_err(|e| e.error)
}

/// A file's mode for outputs: readable by others, as a results directory
/// is shared (tempfile makes its files 0600).
fn set_readable(f: &File) -> io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    f.set_permissions(std::fs::Permissions::from_mode(0o644))
}

/// Creates `path` exclusively: fails if anything is there, a symlink
/// included (`O_CREAT | O_EXCL | O_NOFOLLOW`), mode 0644.
pub fn create_new(path: &Path) -> io::Result<File> {
    std::fs::OpenOptions::new()
        .write(true)
        .read(true)
        .create_new(true)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
}

/// Creates `path` anew for a file written as it goes under its final
/// name: a regular file or a symlink there is removed (never truncated in
/// place: a reader holding it keeps it whole; a link is not followed),
/// then the file is created exclusively ([`create_new`]). Anything else
/// there (a device such as `/dev/null`, a pipe) is opened for writing as
/// it is, never removed; a directory is an error.
pub fn create_replacing(path: &Path) -> io::Result<File> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() || m.file_type().is_symlink() => std::fs::remove_file(path)?,
        Ok(m) if m.is_dir() => {
            return Err(io::Error::new(
                io::ErrorKind::IsADirectory,
                "a directory is in the way",
            ));
        }
        Ok(_) => {
            return std::fs::OpenOptions::new()
                .write(true)
                .custom_flags(libc::O_NOFOLLOW)
                .open(path);
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    create_new(path)
}

/// Whether `dir` can be written: makes and drops an unnamed temporary
/// file in it (`O_TMPFILE` where the file system has it, else a random
/// name, removed at once).
pub fn probe_dir(dir: &Path) -> io::Result<()> {
    tempfile::tempfile_in(dir).map(drop)
}

/// A file written as a run goes: `NAME.partial` until [`Partial::finish`]
/// renames it to `NAME`. Created exclusively and never through a symlink;
/// a `NAME.partial` left by an earlier, killed writer is removed first (a
/// symlink there is removed, not followed). A device or a pipe at the
/// final name (`/dev/null`) is written to directly, and finishing renames
/// nothing. Unbuffered: wrap it in a `BufWriter`, or write whole lines.
#[derive(Debug)]
pub struct Partial {
    file: File,
    partial: PathBuf,
    path: PathBuf,
}

impl Partial {
    /// Creates `path`'s partial file.
    pub fn create(path: &Path) -> io::Result<Self> {
        if let Ok(m) = std::fs::symlink_metadata(path)
            && !(m.is_file() || m.file_type().is_symlink() || m.is_dir())
        {
            return Ok(Self {
                file: create_replacing(path)?,
                partial: path.to_owned(),
                path: path.to_owned(),
            });
        }
        let partial = partial_path(path);
        match std::fs::remove_file(&partial) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => return Err(e),
            _ => {}
        }
        Ok(Self {
            file: create_new(&partial)?,
            partial,
            path: path.to_owned(),
        })
    }

    /// The final name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The name while it is written.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// The file, to write through (or to seek).
    pub fn file(&mut self) -> &mut File {
        &mut self.file
    }

    /// Renames it to its final name (over what was there: a symlink is
    /// replaced, not followed).
    pub fn finish(self) -> io::Result<()> {
        if self.partial == self.path {
            return Ok(());
        }
        self.file.sync_data()?;
        std::fs::rename(&self.partial, &self.path)
    }
}

impl Write for Partial {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl io::Seek for Partial {
    fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
        self.file.seek(pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flexloop-files-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_whole_file_replaces_a_symlink_instead_of_writing_through_it() {
        let d = scratch("write");
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        let out = d.join("summary.json");
        std::os::unix::fs::symlink(&victim, &out).unwrap();
        write(&out, b"{}\n").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        assert!(
            !std::fs::symlink_metadata(&out)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read(&out).unwrap(), b"{}\n");
        assert_eq!(std::fs::metadata(&out).unwrap().mode() & 0o777, 0o644);
        // Nothing else left in the directory.
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        assert_eq!(names, ["summary.json", "victim"]);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_partial_file_is_named_so_until_finished_and_never_follows_a_link() {
        let d = scratch("partial");
        let out = d.join("run.mcap");
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        // A link planted at the partial name is removed, not written to.
        std::os::unix::fs::symlink(&victim, partial_path(&out)).unwrap();
        let mut p = Partial::create(&out).unwrap();
        p.write_all(b"abc").unwrap();
        assert!(!out.exists());
        assert_eq!(std::fs::read(partial_path(&out)).unwrap(), b"abc");
        p.finish().unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"abc");
        assert!(!partial_path(&out).exists());
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        // Exclusive creation refuses what is there, a link included.
        assert!(create_new(&out).is_err());
        std::os::unix::fs::symlink(&victim, d.join("link")).unwrap();
        assert!(create_new(&d.join("link")).is_err());
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        // Replacing: a file is removed, not truncated (a reader holding it
        // keeps it); a device is written as it is, never removed.
        let mut held = std::fs::File::open(&out).unwrap();
        create_replacing(&out).unwrap().write_all(b"new").unwrap();
        let mut old = Vec::new();
        std::io::Read::read_to_end(&mut held, &mut old).unwrap();
        assert_eq!(old, b"abc");
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
        let null = Path::new("/dev/null");
        create_replacing(null).unwrap().write_all(b"x").unwrap();
        write(null, b"x").unwrap();
        let mut p = Partial::create(null).unwrap();
        p.write_all(b"x").unwrap();
        p.finish().unwrap();
        assert!(!partial_path(null).exists());
        assert!(
            !std::fs::metadata(null).unwrap().is_file(),
            "still the device"
        );
        assert!(create_replacing(&d).is_err());
        probe_dir(&d).unwrap();
        assert!(probe_dir(&d.join("missing")).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
