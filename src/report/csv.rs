//! trajectory.csv written row by row as a recording is read, in the
//! format of every trajectory.csv ([`CsvRows`]), into a temporary file
//! that takes its name only when the report succeeds.

use crate::results::CsvRows;
use anyhow::{Context, Result};
use flexloop_node::PeriodRecord;
use std::fs::File;
use std::io::{BufWriter, Seek as _, Write as _};
use std::path::{Path, PathBuf};

/// trajectory.csv being written.
pub struct TrajectoryCsv {
    path: PathBuf,
    part: PathBuf,
    w: BufWriter<File>,
    rows: CsvRows,
}

impl TrajectoryCsv {
    /// Starts `path` (written beside it until [`Self::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        let name = path
            .file_name()
            .map_or_else(Default::default, |n| n.to_owned());
        let mut part = std::ffi::OsString::from(".");
        part.push(name);
        part.push(".part");
        let part = path.with_file_name(part);
        let file = crate::results::create_replacing(&part)?;
        Ok(Self {
            path: path.to_owned(),
            part,
            w: BufWriter::new(file),
            rows: CsvRows::default(),
        })
    }

    /// Starts over (a restarted plant's record replaces the last one).
    pub fn restart(&mut self) -> Result<()> {
        self.w.flush()?;
        self.w.get_mut().set_len(0)?;
        self.w.rewind()?;
        self.rows.reset();
        Ok(())
    }

    /// Writes one period's row (the header before the first).
    pub fn row(&mut self, s: &PeriodRecord) -> Result<()> {
        self.rows
            .write(&mut self.w, s)
            .with_context(|| format!("cannot write {}", self.part.display()))
    }

    /// Gives the file its name.
    pub fn finish(mut self) -> Result<()> {
        self.w
            .flush()
            .with_context(|| format!("cannot write {}", self.part.display()))?;
        std::fs::rename(&self.part, &self.path)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Removes the unfinished file.
    pub fn abandon(self) {
        let _ = std::fs::remove_file(&self.part);
    }
}
