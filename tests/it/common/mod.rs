//! Helpers for the tests that run the real binaries.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `flexloop` with these arguments.
pub fn flexloop(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flexloop"))
        .args(args)
        .output()
        .expect("run flexloop")
}

/// `flexloop run` on instance `inst` into `out`, unprivileged (`--no-rt`)
/// and without figures, with `flags` (the case, the duration, ...).
pub fn run_command(inst: &str, out: &str, flags: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_flexloop"));
    c.args([
        "run",
        "--no-rt",
        "--no-plots",
        "--instance",
        inst,
        "--out",
        out,
    ])
    .args(flags);
    c
}

/// [`run_command`], run to its end.
pub fn run(inst: &str, out: &str, flags: &[&str]) -> Output {
    run_command(inst, out, flags)
        .output()
        .expect("run flexloop")
}

/// An iceoryx2 instance name no other test process uses (tests in one
/// process give distinct tags).
pub fn instance(tag: &str) -> String {
    format!("test-{tag}-{}", std::process::id())
}

/// Another binary of the package (`flexloop-plant`, `flexloop-controller`).
pub fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_flexloop")).with_file_name(name)
}

/// A directory of this test process's own, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A fresh directory named after `tag` and the process id.
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("flexloop-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }

    /// A path inside it, as a string for command lines.
    pub fn path(&self, sub: &str) -> String {
        self.0.join(sub).display().to_string()
    }

    /// Runs `flexloop sim` on a scenario file with this text, output here.
    pub fn sim(&self, scenario: &str) -> Output {
        let path = self.0.join("s.toml");
        std::fs::write(&path, scenario).unwrap();
        flexloop(&[
            "sim",
            "--scenario",
            path.to_str().unwrap(),
            "--no-plots",
            "--out",
            &self.path("out"),
        ])
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A trajectory.csv as (header, rows of numbers).
pub fn csv(path: impl AsRef<std::path::Path>) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// The index of column `name` in a csv header.
pub fn column(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// A recording's data message as JSON, decoded by its channel's encoding:
/// JSON as it is, a per-period channel's protobuf with the file's own
/// descriptor (flexloop_recorder::proto).
pub fn message_json(m: &mcap::Message<'_>) -> serde_json::Value {
    let schema = m.channel.schema.as_ref().expect("a schema");
    let json = match m.channel.message_encoding.as_str() {
        "protobuf" => {
            let desc = flexloop_recorder::proto::descriptor_of(&schema.data, &schema.name).unwrap();
            flexloop_recorder::proto::json_of(&desc, &m.data).unwrap()
        }
        _ => m.data.to_vec(),
    };
    serde_json::from_slice(&json).unwrap()
}
