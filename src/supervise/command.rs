//! The command lines of the children this executable starts of itself:
//! one type per kind of child, holding that child's options and rendering
//! them as its arguments (subcommand first), so that what a child is
//! started with is written in this one place. `flexloop run` starts
//! [`LoopCommand`]s and a [`RecorderCommand`]; `flexloop bench` starts
//! [`PeerCommand`]s and [`RunCommand`]s.

use crate::bench::peer::PeerRole;
use crate::cli_common::loop_args::LoopArgs;
use crate::cli_common::recorder_main::{LiveArgs, SceneArgs};
use flexloop_ipc::WakeStrategy;
use std::path::PathBuf;

/// A child process: this executable again, with a subcommand and its
/// options.
pub trait ChildCommand {
    /// The command line after the executable's name, subcommand first.
    fn args(&self) -> Vec<String>;

    /// Names the child in the error when it cannot be started.
    fn what(&self) -> String {
        let args = self.args();
        format!("`flexloop {}`", args[..2.min(args.len())].join(" "))
    }
}

/// Which of the two loop processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopRole {
    /// `flexloop plant`.
    Plant,
    /// `flexloop controller`.
    Controller,
}

impl LoopRole {
    /// The subcommand.
    pub fn name(self) -> &'static str {
        match self {
            LoopRole::Plant => "plant",
            LoopRole::Controller => "controller",
        }
    }
}

/// `flexloop plant|controller`, as `flexloop run` starts them: the run's
/// loop settings, and the faults to inject into this process alone.
#[derive(Debug, Clone)]
pub struct LoopCommand {
    /// Plant or controller.
    pub role: LoopRole,
    /// The settings both processes get (without `--inject`).
    pub run: LoopArgs,
    /// `--no-plots`.
    pub no_plots: bool,
    /// `--inject`: this process's faults.
    pub inject: Option<String>,
}

impl ChildCommand for LoopCommand {
    fn args(&self) -> Vec<String> {
        let mut a = vec![self.role.name().to_string()];
        a.extend(self.run.to_args());
        if self.no_plots {
            a.push("--no-plots".into());
        }
        if let Some(s) = &self.inject {
            a.extend(["--inject".into(), s.clone()]);
        }
        a
    }

    fn what(&self) -> String {
        format!("the {} process", self.role.name())
    }
}

/// `flexloop recorder`, as `flexloop run` starts it.
#[derive(Debug, Clone)]
pub struct RecorderCommand {
    /// The run's iceoryx2 instance.
    pub instance: String,
    /// The MCAP file to write.
    pub out: PathBuf,
    /// The live view's flags.
    pub live: LiveArgs,
    /// The 3D scene's flags.
    pub scene: SceneArgs,
    /// `--max-bytes`.
    pub max_bytes: Option<u64>,
    /// `--split-bytes`, `--split-seconds`.
    pub split: flexloop_recorder::Split,
    /// `--keep-pieces`, `--keep-bytes`.
    pub keep: flexloop_recorder::Keep,
}

impl ChildCommand for RecorderCommand {
    fn args(&self) -> Vec<String> {
        let mut a = vec![
            "recorder".to_string(),
            "--instance".to_string(),
            self.instance.clone(),
            "--out".to_string(),
            self.out.display().to_string(),
        ];
        if let Some(addr) = self.live.live {
            a.extend([
                format!("--live={addr}"),
                format!("--live-rate-hz={}", self.live.live_rate_hz),
            ]);
            if self.live.live_allow_remote {
                a.push("--live-allow-remote".into());
            }
        }
        match self.scene.no_scene {
            true => a.push("--no-scene".into()),
            false => a.push(format!("--scene-rate-hz={}", self.scene.scene_rate_hz)),
        }
        if self.scene.encoding == flexloop_recorder::Encoding::Json {
            a.push("--encoding=json".into());
        }
        if let Some(n) = self.max_bytes {
            a.push(format!("--max-bytes={n}"));
        }
        a.extend(crate::cli_common::recorder_main::SplitArgs::flags(
            &self.split,
            &self.keep,
        ));
        a
    }

    fn what(&self) -> String {
        "the recorder process".into()
    }
}

/// `flexloop bench-peer`: one loop of the bench.
#[derive(Debug, Clone)]
pub struct PeerCommand {
    /// The loop to run.
    pub role: PeerRole,
    /// Names the ping-pong's services or sockets.
    pub name: String,
    /// Period, ns.
    pub period_ns: u64,
    /// Periods, the handshake included.
    pub cycles: u64,
    /// Deadline after each release, ns.
    pub deadline_ns: u64,
    /// Wake-up strategy.
    pub wake: WakeStrategy,
    /// Ping payload, bytes.
    pub ping_bytes: usize,
    /// Pong payload, bytes.
    pub pong_bytes: usize,
    /// Pin to this CPU.
    pub cpu: usize,
    /// Where it writes peer.json and the .hgrm files.
    pub out: PathBuf,
    /// SCHED_FIFO priority, or none asked for.
    pub priority: Option<i32>,
    /// PM QoS CPU latency target, µs, or none asked for.
    pub cpu_latency_us: Option<u32>,
}

impl ChildCommand for PeerCommand {
    fn args(&self) -> Vec<String> {
        let role = PeerRole::ALL
            .iter()
            .find(|(r, _)| *r == self.role)
            .map(|(_, n)| *n)
            .expect("PeerRole::ALL names every role");
        let mut a: Vec<String> = vec![
            "bench-peer".into(),
            role.into(),
            "--name".into(),
            self.name.clone(),
            "--period-ns".into(),
            self.period_ns.to_string(),
            "--cycles".into(),
            self.cycles.to_string(),
            "--deadline-ns".into(),
            self.deadline_ns.to_string(),
            "--wake".into(),
            self.wake.to_string(),
            "--ping-bytes".into(),
            self.ping_bytes.to_string(),
            "--pong-bytes".into(),
            self.pong_bytes.to_string(),
            "--cpu".into(),
            self.cpu.to_string(),
            "--out".into(),
            self.out.display().to_string(),
        ];
        if let Some(p) = self.priority {
            a.extend(["--priority".into(), p.to_string()]);
        }
        if let Some(us) = self.cpu_latency_us {
            a.extend(["--cpu-latency-us".into(), us.to_string()]);
        }
        a
    }
}

/// `flexloop run` as the bench starts it: its loop, measured.
#[derive(Debug, Clone)]
pub struct RunCommand {
    /// `--scenario`, or (none) `--case paper-case3`.
    pub scenario: Option<PathBuf>,
    /// Run length, s.
    pub duration_s: f64,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// The plant's deadline after each release, µs.
    pub deadline_us: f64,
    /// How each process waits for the other.
    pub wake: WakeStrategy,
    /// iceoryx2 instance name (unique per loop).
    pub instance: String,
    /// Seconds either process waits for its peer.
    pub liveness_s: f64,
    /// CPUs PLANT,CONTROLLER.
    pub cpus: [usize; 2],
    /// Output directory.
    pub out: PathBuf,
    /// `--no-plots`.
    pub no_plots: bool,
    /// SCHED_FIFO priority; 0: the normal scheduler.
    pub priority: i32,
    /// PM QoS CPU latency target, µs, or `off` (none).
    pub cpu_latency_us: Option<u32>,
    /// The controller sends zero torque instead of running its law.
    pub null_law: bool,
}

impl ChildCommand for RunCommand {
    fn args(&self) -> Vec<String> {
        let mut a: Vec<String> = vec!["run".into()];
        match &self.scenario {
            Some(p) => a.extend(["--scenario".into(), p.display().to_string()]),
            None => a.extend(["--case".into(), "paper-case3".into()]),
        }
        a.extend([
            "--duration".into(),
            self.duration_s.to_string(),
            "--rate".into(),
            self.rate_hz.to_string(),
            "--deadline-us".into(),
            self.deadline_us.to_string(),
            "--wake".into(),
            self.wake.to_string(),
            "--instance".into(),
            self.instance.clone(),
            "--liveness-s".into(),
            self.liveness_s.to_string(),
            "--cpus".into(),
            format!("{},{}", self.cpus[0], self.cpus[1]),
            "--out".into(),
            self.out.display().to_string(),
        ]);
        if self.no_plots {
            a.push("--no-plots".into());
        }
        a.extend([
            "--priority".into(),
            self.priority.to_string(),
            "--cpu-latency-us".into(),
            self.cpu_latency_us
                .map_or("off".to_string(), |us| us.to_string()),
        ]);
        if self.null_law {
            a.push("--null-law".into());
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peer_renders_its_role_by_name() {
        let p = PeerCommand {
            role: PeerRole::UdsPong,
            name: "n".into(),
            period_ns: 1_000_000,
            cycles: 10,
            deadline_ns: 500_000,
            wake: WakeStrategy::Event,
            ping_bytes: 8,
            pong_bytes: 4,
            cpu: 1,
            out: PathBuf::from("/tmp/x"),
            priority: Some(80),
            cpu_latency_us: None,
        };
        let a = p.args();
        assert_eq!(a[..2], ["bench-peer", "uds-pong"]);
        assert_eq!(a[a.len() - 2..], ["--priority", "80"]);
        assert_eq!(p.what(), "`flexloop bench-peer uds-pong`");
    }

    #[test]
    fn the_benchs_run_gets_the_flags_it_always_got_in_their_order() {
        let run = RunCommand {
            scenario: None,
            duration_s: 2.5,
            rate_hz: 1000.0,
            deadline_us: 500.0,
            wake: WakeStrategy::Event,
            instance: "bench-1-loop-3".into(),
            liveness_s: 5.0,
            cpus: [0, 1],
            out: PathBuf::from("/tmp/b/loop"),
            no_plots: true,
            priority: 0,
            cpu_latency_us: None,
            null_law: true,
        };
        let expected = "run --case paper-case3 --duration 2.5 --rate 1000 --deadline-us 500 \
            --wake event --instance bench-1-loop-3 --liveness-s 5 --cpus 0,1 \
            --out /tmp/b/loop --no-plots --priority 0 --cpu-latency-us off --null-law";
        assert_eq!(run.args().join(" "), expected);
        assert_eq!(run.what(), "`flexloop run --case`");
    }

    #[test]
    fn the_recorder_gets_the_live_and_scene_flags() {
        let mut rec = RecorderCommand {
            instance: "lab1".into(),
            out: PathBuf::from("r/run.mcap"),
            live: LiveArgs {
                live: Some("127.0.0.1:8765".parse().unwrap()),
                live_rate_hz: 50.0,
                live_allow_remote: true,
            },
            scene: SceneArgs {
                scene_rate_hz: 25.0,
                no_scene: false,
                encoding: flexloop_recorder::Encoding::Json,
            },
            max_bytes: Some(4096),
            split: flexloop_recorder::Split {
                bytes: Some(1_000_000),
                seconds: Some(600.0),
            },
            keep: flexloop_recorder::Keep {
                pieces: Some(3),
                bytes: None,
            },
        };
        assert_eq!(
            rec.args().join(" "),
            "recorder --instance lab1 --out r/run.mcap --live=127.0.0.1:8765 \
             --live-rate-hz=50 --live-allow-remote --scene-rate-hz=25 --encoding=json --max-bytes=4096 \
             --split-bytes=1000000 --split-seconds=600 --keep-pieces=3"
        );
        rec.live.live = None;
        rec.scene.no_scene = true;
        rec.scene.encoding = flexloop_recorder::Encoding::Protobuf;
        rec.max_bytes = None;
        rec.split = flexloop_recorder::Split::default();
        rec.keep = flexloop_recorder::Keep::default();
        assert_eq!(
            rec.args().join(" "),
            "recorder --instance lab1 --out r/run.mcap --no-scene"
        );
        assert_eq!(rec.what(), "the recorder process");
    }
}
