//! The bench's child processes and its work directory.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Children that are killed if this process gives up on them.
pub struct Children(pub Vec<Child>);

impl Children {
    /// Stops them politely (SIGTERM), then for good.
    pub fn stop(&mut self) {
        for c in &mut self.0 {
            // SAFETY: kill with our child's pid and SIGTERM.
            #[allow(unsafe_code)]
            unsafe {
                libc::kill(c.id() as libc::pid_t, libc::SIGTERM);
            }
        }
        let until = Instant::now() + Duration::from_secs(2);
        for c in &mut self.0 {
            while Instant::now() < until {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        self.0.clear();
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Starts this executable with `words`, stdout to nowhere.
pub fn spawn(words: &[String]) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    Command::new(exe)
        .args(words)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .with_context(|| format!("cannot start `flexloop {}`", words[..2].join(" ")))
}

/// As [`spawn`], with stderr (the run's own progress and safe-mode
/// messages) into `log`, so that the bench's output stays its tables.
pub fn spawn_logged(words: &[String], log: &Path) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    let file =
        std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    Command::new(exe)
        .args(words)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .with_context(|| format!("cannot start `flexloop {}`", words[..2].join(" ")))
}

/// Waits for `child` up to `limit`, then kills it.
pub fn wait_for(child: &mut Child, limit: Duration, what: &str) -> Result<ExitStatus> {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(s);
        }
        if Instant::now() > until {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "{what} did not finish within {:.0} s and was stopped",
                limit.as_secs_f64()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The work directory: `--out`, or a temporary one removed at the end.
pub struct WorkDir {
    /// Where the loops write.
    pub path: PathBuf,
    keep: bool,
}

impl WorkDir {
    /// `out` kept, or a fresh temporary directory.
    pub fn new(out: Option<&Path>) -> Result<Self> {
        let (path, keep) = match out {
            Some(p) => (p.to_path_buf(), true),
            None => (
                std::env::temp_dir().join(format!("flexloop-bench-{}", std::process::id())),
                false,
            ),
        };
        std::fs::create_dir_all(&path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Self { path, keep })
    }
}

impl Drop for WorkDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}
