//! The controller's work done by the law's firmware on an emulated board
//! (processor in the loop): the same [`ControllerTask`] as the host's law,
//! so the controller's loop, the plant's safe mode and takeover, and the
//! recording work unchanged, but each state, mapped to the law's mesh as
//! the host's law sees it, goes over a serial link ([`flexloop_link`]) to
//! `crates/firmware`'s image under QEMU, and the torque is the board's
//! answer.
//!
//! At construction (the handshake, where allocation is allowed) it starts
//! `qemu-system-arm` with the board's UART0 on a Unix socket in the run's
//! owner-only runtime directory, connects, and sends the `Start` frame:
//! the board validates the configuration as `Controller::new` does and
//! says `Ready` or why not. QEMU stops with this process (killed on drop,
//! and by the kernel if the process dies: `PR_SET_PDEATHSIG`).
//!
//! Each step then writes one frame and reads until the torque of its
//! period comes, from fixed buffers: no allocation. A board that does not
//! answer within [`PilSettings::answer`], or a dead one, answers nothing: the
//! plant's watchdog takes over as with a dead controller. Frames the link
//! damaged are refused by the decoder and counted ([`PilCounts`]).

use super::controller::{ControllerTask, sense};
use crate::config::RunConfig;
use anyhow::{Result, anyhow, bail};
use flexloop_control::{Command, Compensator, Controller, Stage, StepFlags};
use flexloop_ipc::monotonic_ns;
use flexloop_link::host::{HostLink, Line};
use flexloop_link::{BoardClock, Counts, Hops, Payload, Precision, Start, State, Status, Torque};
use flexloop_model::{Measurement, MeshMap};
use flexloop_msgs::{PLANT_STOPPED, PlantState};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

/// The law's mesh on the board (the image holds the NE = 2 law).
const NE: usize = 2;
const D: usize = 19;
const N: usize = 16;

/// How long a lockstep step waits for the board's torque before it gives
/// up on the period (in real time: the deadline, [`PilSettings::answer`]).
pub const LOCKSTEP_ANSWER: Duration = Duration::from_secs(10);

/// How long the board may take to build its law from the Start (the M4F
/// builds it in soft double precision: about a second under QEMU).
pub const START_TIMEOUT: Duration = Duration::from_secs(30);

/// An emulated board the law runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Board {
    /// QEMU's mps2-an500: Cortex-M7, double-precision FPU, the f64 law.
    CortexM7,
    /// QEMU's mps2-an386: Cortex-M4F, single-precision FPU, the f32 law.
    CortexM4,
}

impl Board {
    /// `cortex-m7` or `cortex-m4`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "cortex-m7" => Ok(Self::CortexM7),
            "cortex-m4" | "cortex-m4f" => Ok(Self::CortexM4),
            _ => bail!("`{s}` is not a board of the firmware: cortex-m7 or cortex-m4"),
        }
    }

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::CortexM7 => "cortex-m7",
            Self::CortexM4 => "cortex-m4",
        }
    }

    /// QEMU's machine.
    pub fn machine(self) -> &'static str {
        match self {
            Self::CortexM7 => "mps2-an500",
            Self::CortexM4 => "mps2-an386",
        }
    }

    /// The law's arithmetic on it.
    pub fn precision(self) -> Precision {
        match self {
            Self::CortexM7 => Precision::F64,
            Self::CortexM4 => Precision::F32,
        }
    }
}

/// Where and how the board runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PilSettings {
    /// The board.
    pub board: Board,
    /// The firmware image (an ELF built for the board).
    pub image: PathBuf,
    /// The owner-only directory the UART's socket goes in.
    pub dir: PathBuf,
    /// The board's own watchdog, µs of its clock.
    pub watchdog_us: u32,
    /// How long a step waits for the board's torque: the plant's deadline
    /// in real time (a later torque is no use to it), [`LOCKSTEP_ANSWER`]
    /// in lockstep.
    pub answer: Duration,
    /// A fault for tests: the probability that a frame, either way, has
    /// one byte changed on the link (0: none).
    pub corrupt: f64,
    /// Send a state again when its torque has not come this long after
    /// (the board answers a repeated state with the torque it gave, without
    /// stepping again): a frame the link lost or damaged costs a resend,
    /// not the period. `None`: never (real time: no time for it).
    pub resend: Option<Duration>,
}

/// How long a lockstep step waits before it sends the state again.
pub const LOCKSTEP_RESEND: Duration = Duration::from_millis(250);

/// What the link and the board have done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PilCounts {
    /// The decoder's counts of the board's frames.
    pub link: Counts,
    /// Periods the board did not answer in time (or at all).
    pub unanswered: u64,
    /// Torques that came for an earlier period (after a timeout).
    pub stale: u64,
    /// The board's watchdog holds.
    pub holds: u64,
    /// Frames the fault option damaged on their way to the board.
    pub corrupted_out: u64,
    /// Frames the fault option damaged on their way from the board.
    pub corrupted_in: u64,
    /// States sent again (their torque had not come).
    pub resent: u64,
}

/// Kills QEMU when the task goes.
struct Qemu(Child);

impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The fault option's line (`--pil-corrupt P`): each frame sent has one
/// byte changed with probability `p` (never its closing 0), each frame
/// received its first byte. Off (`p` = 0) until the board is up, so the
/// handshake is clean.
struct Corrupt {
    p: f64,
    rng: oorandom::Rand64,
    /// Frames damaged: sent, received.
    damaged: [u64; 2],
    /// The next byte read begins a frame.
    frame_start: bool,
}

impl Line for Corrupt {
    fn outgoing(&mut self, wire: &mut [u8]) {
        if self.p > 0.0 && !wire.is_empty() && self.rng.rand_float() < self.p {
            let at = self.rng.rand_range(0..wire.len() as u64) as usize;
            wire[at] ^= 0x5a;
            self.damaged[0] += 1;
        }
    }

    fn incoming(&mut self, byte: u8) -> u8 {
        let mut b = byte;
        if self.p > 0.0 && self.frame_start && b != 0 {
            self.frame_start = false;
            if self.rng.rand_float() < self.p {
                b ^= 0x5a;
                self.damaged[1] += 1;
            }
        }
        self.frame_start |= b == 0;
        b
    }
}

type Link = HostLink<Corrupt>;

/// [`ControllerTask`] whose law runs on the board.
struct PilSide {
    link: Link,
    _qemu: Qemu,
    map: MeshMap<D>,
    plant_coords: usize,
    m: Measurement<D>,
    /// The host's copy of the law, for what the loop asks of the law's
    /// configuration alone (the compensator's layer width).
    host: Controller<NE, D, N>,
    k: u64,
    counts: PilCounts,
    answer: Duration,
    resend: Option<Duration>,
    /// The board's clock on ours, and the last answer's hops on it.
    clock: BoardClock,
    hops: Option<Hops>,
}

fn start_qemu(pil: &PilSettings, socket: &std::path::Path) -> Result<Child> {
    let mut cmd = Process::new("qemu-system-arm");
    cmd.args([
        "-M",
        pil.board.machine(),
        "-display",
        "none",
        "-monitor",
        "none",
    ])
    .args(["-semihosting-config", "enable=on,target=native"])
    .arg("-chardev")
    .arg(format!(
        "socket,id=uart0,path={},server=on,wait=off",
        socket.display()
    ))
    .args(["-serial", "chardev:uart0", "-kernel"])
    .arg(&pil.image)
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::inherit());
    // QEMU dies with this process, however it ends.
    // SAFETY: prctl is async-signal-safe; nothing else runs between fork
    // and exec.
    #[allow(unsafe_code)]
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn()
        .map_err(|e| anyhow!("cannot start qemu-system-arm (Debian package qemu-system-arm): {e}"))
}

/// The controller's task with its law on `pil`'s board.
///
/// # Errors
/// The law's mesh is not the image's (NE = 2); the image or QEMU is
/// missing; the board does not come up, or refuses the configuration.
pub fn pil_task(cfg: &RunConfig, pil: &PilSettings) -> Result<Box<dyn ControllerTask>> {
    cfg.validate()?;
    if cfg.controller_elements != NE {
        bail!(
            "the firmware holds the NE = {NE} law; this run's controller has `controller.elements` = {}",
            cfg.controller_elements
        );
    }
    if !pil.image.is_file() {
        bail!(
            "no firmware image at {} (build it: {})",
            pil.image.display(),
            build_hint(pil.board)
        );
    }
    let (host, map) = crate::config::build_controller::<NE, D, N>(cfg)?;
    let socket = pil.dir.join(format!(
        "pil-{}-{}.sock",
        pil.board.name(),
        std::process::id()
    ));
    let _ = std::fs::remove_file(&socket);
    let qemu = Qemu(start_qemu(pil, &socket)?);
    let t0 = Instant::now();
    let stream = loop {
        match UnixStream::connect(&socket) {
            Ok(s) => break s,
            Err(_) if t0.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => bail!(
                "the board's UART did not come up at {}: {e}",
                socket.display()
            ),
        }
    };
    // QEMU holds the connection; the name is not needed any more.
    let _ = std::fs::remove_file(&socket);
    let line = Corrupt {
        p: 0.0,
        rng: oorandom::Rand64::new(0x5eed_f1e4),
        damaged: [0; 2],
        frame_start: true,
    };
    let mut link = Link::new(stream, line);
    let start = Start {
        config: cfg.controller,
        elements: NE as u8,
        precision: pil.board.precision(),
        watchdog_us: pil.watchdog_us,
    };
    if let Err(e) = link.send(Payload::Start(start)) {
        bail!("cannot write the start frame to the board: {e}");
    }
    let deadline = Instant::now() + START_TIMEOUT;
    let clock = loop {
        match link.receive(deadline).map(|f| f.payload) {
            Some(Payload::Status(Status::Ready { ticks_per_us })) => {
                break BoardClock::new(ticks_per_us);
            }
            Some(Payload::Status(Status::Refused { reason })) => {
                bail!("the board refused the configuration: {reason}")
            }
            Some(_) => {}
            None => bail!(
                "the board ({} under QEMU) did not answer the start frame within {} s (an image built from another version of the link refuses every frame: rebuild it with {})",
                pil.board.machine(),
                START_TIMEOUT.as_secs(),
                build_hint(pil.board)
            ),
        }
    };
    // The fault option acts once the board is up: the handshake is clean.
    link.line_mut().p = pil.corrupt;
    Ok(Box::new(PilSide {
        link,
        answer: pil.answer,
        resend: pil.resend,
        _qemu: qemu,
        map,
        plant_coords: cfg.plant_coords(),
        m: Measurement::zeros(),
        host,
        k: 0,
        counts: PilCounts::default(),
        clock,
        hops: None,
    }))
}

/// How to build the image for `board`.
pub fn build_hint(board: Board) -> &'static str {
    match board {
        Board::CortexM7 => {
            "RUSTFLAGS=\"-C target-cpu=cortex-m7\" cargo build --release --target thumbv7em-none-eabihf -p flexloop-firmware --target-dir target/cortex-m7"
        }
        Board::CortexM4 => {
            "cargo build --release --target thumbv7em-none-eabihf -p flexloop-firmware"
        }
    }
}

fn command(t: &Torque) -> Command {
    Command {
        torque: t.torque,
        stage: if t.stage == Stage::Impedance as u8 {
            Stage::Impedance
        } else {
            Stage::Tracking
        },
        flags: StepFlags(t.flags),
        // Not sent over the link: the compensator's figures stay on the
        // board.
        phi: 0.0,
        delta_u: [0.0; 3],
    }
}

impl Drop for PilSide {
    fn drop(&mut self) {
        // At the run's end, off the loop: what the link and the board did.
        let mut c = self.counts;
        c.link = self.link.counts();
        [c.corrupted_out, c.corrupted_in] = self.link.line().damaged;
        // Asked last, as the loop is over: the scan of its stack takes the
        // board a while.
        match self.usage() {
            Some((stack, size, stepped)) => eprintln!(
                "flexloop-controller: the board's stack high-water {stack} B of {size} B; it stepped {stepped} states"
            ),
            None => {
                eprintln!("flexloop-controller: the board did not say its stack's high-water mark")
            }
        }
        eprintln!(
            "flexloop-controller: board: {} frames taken, {} refused as damaged, {} lost, {} states sent again, {} periods unanswered, {} stale torques, {} watchdog holds; the fault option damaged {} frames sent and {} received",
            c.link.frames,
            c.link.bad,
            c.link.lost,
            c.resent,
            c.unanswered,
            c.stale,
            c.holds,
            c.corrupted_out,
            c.corrupted_in
        );
    }
}

impl PilSide {
    /// The board's stack high-water mark and size (bytes) and the states
    /// it stepped, asked for with a Query; `None` if it did not answer in
    /// [`USAGE_ANSWER`].
    fn usage(&mut self) -> Option<(u32, u32, u64)> {
        if self.link.is_dead() || self.link.send(Payload::Query).is_err() {
            return None;
        }
        let deadline = Instant::now() + USAGE_ANSWER;
        loop {
            // Torques of late periods, a hold: not the answer.
            if let Payload::Status(Status::Usage {
                stack_bytes,
                stack_size,
                stepped,
                ..
            }) = self.link.receive(deadline)?.payload
            {
                return Some((stack_bytes, stack_size, stepped));
            }
        }
    }
}

/// How long the run's end waits for the board's usage.
const USAGE_ANSWER: Duration = Duration::from_secs(2);

impl ControllerTask for PilSide {
    fn plant_coords(&self) -> usize {
        self.plant_coords
    }

    fn step(&mut self, st: &PlantState) -> Option<Command> {
        if !sense(&self.map, st, self.plant_coords, &mut self.m) {
            return None;
        }
        let k = self.k;
        self.k += 1;
        let mut q = heapless::Vec::new();
        let mut qd = heapless::Vec::new();
        // D (19) fits MAX_COORDS (67): these cannot fail.
        let _ = q.extend_from_slice(&self.m.q);
        let _ = qd.extend_from_slice(&self.m.qd);
        let state = State {
            k,
            t: st.t,
            q,
            qd,
            tip: self.m.tip,
            tip_vel: self.m.tip_vel,
            hold: (st.flags & PLANT_STOPPED != 0).then_some(st.hold_q),
        };
        // The first state is the plant's handshake, which waits for its
        // answer however long it takes: no deadline for it.
        let (answer, resend) = match k {
            0 => (LOCKSTEP_ANSWER, Some(LOCKSTEP_RESEND)),
            _ => (self.answer, self.resend),
        };
        let deadline = Instant::now() + answer;
        self.hops = None;
        let mut resent = false;
        loop {
            let sent = monotonic_ns();
            if self.link.send(Payload::State(state.clone())).is_err() {
                self.counts.unanswered += 1;
                return None;
            }
            let wait_until = match resend {
                Some(r) => deadline.min(Instant::now() + r),
                None => deadline,
            };
            loop {
                match self.link.receive(wait_until).map(|f| f.payload) {
                    Some(Payload::Torque(t)) if t.k == k => {
                        // After a resend the answer may be the first
                        // state's: its hops are not known.
                        if !resent {
                            self.hops = self.clock.hops(sent, monotonic_ns(), &t);
                        }
                        return Some(command(&t));
                    }
                    Some(Payload::Torque(_)) => self.counts.stale += 1,
                    Some(Payload::Status(Status::Hold { .. })) => self.counts.holds += 1,
                    Some(_) => {}
                    None => break,
                }
            }
            if self.link.is_dead() || Instant::now() >= deadline {
                self.counts.unanswered += 1;
                return None;
            }
            self.counts.resent += 1;
            resent = true;
        }
    }

    fn link_hops(&self) -> Option<Hops> {
        self.hops
    }

    fn failure(&self) -> Option<&'static str> {
        self.link
            .is_dead()
            .then_some("the board is gone (QEMU ended, or its UART closed)")
    }

    fn layer_width(&self, phi: f64) -> f64 {
        self.host
            .compensator()
            .map_or(0.0, |c: &Compensator<f64>| c.layer_width(phi))
    }
}
