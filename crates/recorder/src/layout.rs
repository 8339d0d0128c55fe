//! Where a recording's files are. Unsplit, it is the one file it was
//! told to write (`run.mcap`); split, a directory beside it named after
//! it (`run.mcap.d/`) holding the pieces `run-000000.mcap`,
//! `run-000001.mcap`, ... numbered from 0 in the order written (more than
//! six digits once past 999,999: readers order pieces by their number,
//! not by their name). A file still being written has `.partial` after
//! its name (`run.mcap.partial`, `run-000003.mcap.partial`,
//! [`flexloop_files::Partial`]) and gets its name when closed; readers take
//! either, so a recording whose recorder was killed reads as it is.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// The directory of the pieces of a recording told to write `out`:
/// `out` with `.d` added (`results/run.mcap.d`).
pub fn pieces_dir(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".d");
    PathBuf::from(s)
}

/// Piece `k` of a recording told to write `out`
/// (`results/run.mcap.d/run-000003.mcap`).
pub fn piece_path(out: &Path, k: u64) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    pieces_dir(out).join(format!("{stem}-{k:06}.mcap"))
}

/// A piece's number, from a name `<stem>-<digits>.mcap` (or the same
/// with `.partial`: the piece being written, or left by a killed
/// recorder).
fn piece_number(name: &str) -> Option<u64> {
    let name = name
        .strip_suffix(flexloop_files::PARTIAL_SUFFIX)
        .unwrap_or(name);
    let (_, digits) = name.strip_suffix(".mcap")?.rsplit_once('-')?;
    (digits.len() >= 6 && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// The pieces in `dir`, ordered by their number (empty if `dir` does
/// not exist).
///
/// # Errors
/// `dir` exists and cannot be listed.
pub fn pieces(dir: &Path) -> Result<Vec<(u64, PathBuf)>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot list {}", dir.display())),
    };
    let mut found = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("cannot list {}", dir.display()))?;
        if let Some(k) = e.file_name().to_str().and_then(piece_number)
            && e.path().is_file()
        {
            found.push((k, e.path()));
        }
    }
    found.sort();
    Ok(found)
}

/// A recording as named on a command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// One MCAP file (a whole recording, or one piece read alone).
    File(PathBuf),
    /// A directory of pieces.
    Pieces(PathBuf),
}

/// What `path` names: an MCAP file (or, if there is none, the same
/// name being written, `.partial`); a directory of pieces; or a run's
/// output directory, meaning its `run.mcap.d` of pieces, else its
/// `run.mcap` (or `run.mcap.partial`). `None` if it names none of these
/// (yet).
pub fn locate(path: &Path) -> Option<Source> {
    let file = |p: &Path| {
        let partial = flexloop_files::partial_path(p);
        if p.is_file() {
            Some(Source::File(p.to_owned()))
        } else {
            partial.is_file().then_some(Source::File(partial))
        }
    };
    if !path.is_dir() {
        return file(path);
    }
    if pieces(path).is_ok_and(|p| !p.is_empty()) {
        return Some(Source::Pieces(path.to_owned()));
    }
    let run = path.join("run.mcap");
    let dir = pieces_dir(&run);
    if pieces(&dir).is_ok_and(|p| !p.is_empty()) {
        return Some(Source::Pieces(dir));
    }
    file(&run)
}

/// Removes what an earlier recording told to write `out` left, in the
/// other layout or this one: the file `out`, and the pieces in its
/// directory (the directory too when nothing else is in it).
///
/// # Errors
/// Something there cannot be removed.
pub fn remove_earlier(out: &Path) -> Result<()> {
    let gone = |r: std::io::Result<()>| match r {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    };
    for f in [out.to_owned(), flexloop_files::partial_path(out)] {
        gone(std::fs::remove_file(&f)).with_context(|| format!("cannot remove {}", f.display()))?;
    }
    let dir = pieces_dir(out);
    for (_, p) in pieces(&dir)? {
        gone(std::fs::remove_file(&p)).with_context(|| format!("cannot remove {}", p.display()))?;
    }
    // Only if empty: anything else there is not ours.
    let _ = std::fs::remove_dir(&dir);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_are_named_after_the_file_and_ordered_by_number() {
        let out = Path::new("results/run.mcap");
        assert_eq!(pieces_dir(out), Path::new("results/run.mcap.d"));
        assert_eq!(
            piece_path(out, 3),
            Path::new("results/run.mcap.d/run-000003.mcap")
        );
        assert_eq!(
            piece_path(out, 1_234_567),
            Path::new("results/run.mcap.d/run-1234567.mcap")
        );
        assert_eq!(piece_number("run-000003.mcap"), Some(3));
        assert_eq!(piece_number("run-1234567.mcap"), Some(1_234_567));
        assert_eq!(piece_number("run-000004.mcap.partial"), Some(4));
        for name in [
            "run.mcap",
            "run-12.mcap",
            "run-00000x.mcap",
            "run-000001.txt",
        ] {
            assert_eq!(piece_number(name), None, "{name}");
        }
    }
}
