//! trajectory.csv written row by row as a recording is read, in
//! [`crate::results::write_trajectory_csv`]'s format (a test holds them
//! equal), into a temporary file that takes its name only when the
//! report succeeds.

use anyhow::{Context, Result};
use flexloop_msgs::record::View;
use flexloop_msgs::{FIELDS, Field, Kind};
use flexloop_node::PeriodRecord;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Seek as _, Write as _};
use std::path::{Path, PathBuf};

/// trajectory.csv being written.
pub struct TrajectoryCsv {
    path: PathBuf,
    part: PathBuf,
    w: BufWriter<File>,
    fields: Vec<&'static Field>,
    /// Flexible coordinates per row, from the first row.
    n: Option<usize>,
    row: String,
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
        let file =
            File::create(&part).with_context(|| format!("cannot create {}", part.display()))?;
        Ok(Self {
            path: path.to_owned(),
            part,
            w: BufWriter::new(file),
            fields: FIELDS.iter().filter(|f| f.outputs.csv).collect(),
            n: None,
            row: String::new(),
        })
    }

    /// Starts over (a restarted plant's record replaces the last one).
    pub fn restart(&mut self) -> Result<()> {
        self.w.flush()?;
        self.w.get_mut().set_len(0)?;
        self.w.rewind()?;
        self.n = None;
        Ok(())
    }

    /// Writes one period's row (the header before the first).
    pub fn row(&mut self, s: &PeriodRecord) -> Result<()> {
        let n = match self.n {
            Some(n) => n,
            None => {
                let n = s.n_flex();
                let header: Vec<String> = self.fields.iter().flat_map(|f| f.columns(n)).collect();
                writeln!(self.w, "{}", header.join(","))?;
                *self.n.insert(n)
            }
        };
        self.row.clear();
        for f in &self.fields {
            // Scalars as Rust prints them, arrays in exponent form.
            match f.view(s) {
                View::U64(v) => write!(self.row, ",{v}")?,
                View::U32(v) => write!(self.row, ",{v}")?,
                View::F64(v) => write!(self.row, ",{v}")?,
                View::F64s(v) => {
                    let v = if f.kind == Kind::Flex { &v[..n] } else { v };
                    for x in v {
                        write!(self.row, ",{x:e}")?;
                    }
                }
            }
        }
        writeln!(self.w, "{}", &self.row[1..])?;
        Ok(())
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
