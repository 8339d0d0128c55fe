//! The launcher's handling of its children beyond starting them: the
//! recorder's start (it must be subscribed before the loops begin), and
//! stopping a child.

use crate::cmd_run::spawn;
use anyhow::{Context, Result, bail};
use std::path::Path;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// Starts the recorder and waits until it is subscribed (it prints
/// `ready`): the loops connect to it in their handshake, so it must be
/// there before they start. `extra` are more of its flags.
pub fn start_recorder(instance: &str, path: &Path, extra: &[String]) -> Result<Child> {
    let mut args = vec![
        "--instance".to_string(),
        instance.to_string(),
        "--out".to_string(),
        path.display().to_string(),
    ];
    args.extend_from_slice(extra);
    let mut child = spawn("recorder", &args)?;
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

/// The live view's flags, to pass on to the recorder process.
pub fn live_args(live: &crate::recorder_main::LiveArgs) -> Vec<String> {
    match live.live {
        Some(addr) => vec![
            format!("--live={addr}"),
            format!("--live-rate-hz={}", live.live_rate_hz),
        ],
        None => Vec::new(),
    }
}

/// The 3D scene's flags, to pass on to the recorder process.
pub fn scene_args(scene: &crate::recorder_main::SceneArgs) -> Vec<String> {
    match scene.no_scene {
        true => vec!["--no-scene".into()],
        false => vec![format!("--scene-rate-hz={}", scene.scene_rate_hz)],
    }
}

/// Sends SIGTERM to `child`, then SIGCONT: a stopped child (SIGSTOP)
/// would hold the SIGTERM unhandled until [`wait_or_kill`] ran out and
/// killed it (a stopped recorder then lost all it had not yet written).
pub fn terminate(child: &Child) {
    // SAFETY: kill with a child's pid and SIGTERM, then SIGCONT.
    #[allow(unsafe_code)]
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
        libc::kill(child.id() as libc::pid_t, libc::SIGCONT);
    }
}

/// Waits for `child` up to `secs`, then kills it.
pub fn wait_or_kill(child: &mut Child, secs: f64) -> Result<ExitStatus> {
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    loop {
        if let Some(c) = child.try_wait()? {
            return Ok(c);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            return Ok(child.wait()?);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
