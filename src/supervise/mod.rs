//! The child processes of this executable, `flexloop run`'s (plant,
//! controller, recorder) and `flexloop bench`'s (its loops, the load, and
//! `flexloop run` itself) alike: started from their command lines
//! ([`command`]), waited for with a time limit, and stopped (SIGTERM, then
//! SIGKILL). [`run`] is `flexloop run`'s supervisor.

pub mod command;
pub mod run;

pub use command::{ChildCommand, LoopCommand, LoopRole, PeerCommand, RecorderCommand, RunCommand};

use anyhow::{Context, Result, bail};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Starts this executable again with `cmd`'s arguments (the same build,
/// so the processes always agree on the sample layout), stdin from
/// nowhere, stdout and stderr as given.
pub fn spawn(cmd: &dyn ChildCommand, stdout: Stdio, stderr: Stdio) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    Command::new(exe)
        .args(cmd.args())
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .with_context(|| format!("cannot start {}", cmd.what()))
}

/// As [`spawn`], stdout to nowhere and stderr (the child's own progress
/// and safe-mode messages) into `log`, so that the bench's output stays
/// its tables.
pub fn spawn_logged(cmd: &dyn ChildCommand, log: &Path) -> Result<Child> {
    let file = crate::results::create_replacing(log)?;
    spawn(cmd, Stdio::null(), Stdio::from(file))
}

/// Children that are killed if this process gives up on them.
pub struct Children(pub Vec<Child>);

impl Children {
    /// Stops them politely (SIGTERM), then for good.
    pub fn stop(&mut self) {
        for c in &mut self.0 {
            sigterm(c);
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

/// Sends SIGTERM to `child`.
pub fn sigterm(child: &Child) {
    // SAFETY: kill with a child's pid and SIGTERM.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

/// Sends SIGTERM to `child`, then SIGCONT: a stopped child (SIGSTOP)
/// would hold the SIGTERM unhandled until [`wait_or_kill`] ran out and
/// killed it (a stopped recorder then lost all it had not yet written).
pub fn terminate(child: &Child) {
    sigterm(child);
    // SAFETY: kill with a child's pid and SIGCONT.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGCONT);
    }
}

/// Waits for `child` up to `limit`, looking every `poll`; `None` if it is
/// still running then.
fn wait_within(child: &mut Child, limit: Duration, poll: Duration) -> Result<Option<ExitStatus>> {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(Some(s));
        }
        if Instant::now() > until {
            return Ok(None);
        }
        std::thread::sleep(poll);
    }
}

/// Waits for `child` up to `secs`, then kills it; its exit status either
/// way.
pub fn wait_or_kill(child: &mut Child, secs: f64) -> Result<ExitStatus> {
    let limit = Duration::from_secs_f64(secs);
    match wait_within(child, limit, Duration::from_millis(10))? {
        Some(s) => Ok(s),
        None => {
            let _ = child.kill();
            Ok(child.wait()?)
        }
    }
}

/// Waits for `child` up to `limit`, then kills it: an error naming `what`.
pub fn wait_for(child: &mut Child, limit: Duration, what: &str) -> Result<ExitStatus> {
    match wait_within(child, limit, Duration::from_millis(20))? {
        Some(s) => Ok(s),
        None => {
            let _ = child.kill();
            let _ = child.wait();
            bail!(
                "{what} did not finish within {:.0} s and was stopped",
                limit.as_secs_f64()
            );
        }
    }
}

/// Starts the recorder and waits until it is subscribed (it prints
/// `ready`): the loops connect to it in their handshake, so it must be
/// there before they start.
pub fn start_recorder(cmd: &RecorderCommand) -> Result<Child> {
    let mut child = spawn(cmd, Stdio::piped(), Stdio::inherit())?;
    let stdout = child.stdout.take().context("the recorder's output")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line);
        let _ = tx.send(line);
    });
    match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(line) if line.trim() == "ready" => Ok(child),
        _ => {
            let _ = child.kill();
            let status = child.wait()?;
            bail!("the recorder did not start ({status}); run with --no-record to go without it")
        }
    }
}
