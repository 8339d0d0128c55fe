//! The firmware in the loop, in lockstep, without iceoryx2: QEMU runs the
//! image with the board's UART0 on a Unix socket; this program is the
//! plant (paper case 3's arm, NE = 2) and the bridge, sends the Start and
//! each period's state, waits for the board's torque, and applies it. The
//! same law steps in this process beside it, and every torque the board
//! answers must equal the host's bit for bit (f64 on the Cortex-M7, f32 on
//! the Cortex-M4F). Prints the round trip per period (state sent to torque
//! taken), the law's cost on the board and the board's stack high-water
//! mark (asked for at the end); exits 0 when every torque matched. Run by `.ci/on-target`:
//!
//! ```text
//! cargo run --release -p flexloop-firmware --example lockstep -- \
//!     ELF mps2-an500 f64 [PERIODS]
//! ```

use flexloop_control::{Controller, PaperCase};
use flexloop_link::host::{Clean, HostLink};
use flexloop_link::{Frame, Payload, Precision, Start, State, Status};
use flexloop_plant::{Plant, PlantConfig};
use std::os::unix::net::UnixStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// When the law switches to stage II, s.
const SWITCH_S: f64 = 0.1;

/// Stops QEMU however the run ends.
struct Qemu(Child);
impl Drop for Qemu {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// How long the board has for each answer.
const ANSWER: Duration = Duration::from_secs(10);

/// The link: the host's end, each frame to come within [`ANSWER`].
struct Link(HostLink<Clean>);

impl Link {
    fn send(&mut self, payload: Payload) -> Result<usize, String> {
        self.0
            .send(payload)
            .map_err(|e| format!("cannot write to the board: {e}"))
    }

    fn receive(&mut self) -> Result<Frame, String> {
        self.0.receive(Instant::now() + ANSWER).ok_or_else(|| {
            let why = if self.0.is_dead() {
                "the board closed the link"
            } else {
                "none came"
            };
            format!(
                "no frame from the board within {} s: {why}",
                ANSWER.as_secs()
            )
        })
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[i]
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [elf, machine, precision, rest @ ..] = &args[..] else {
        return Err("usage: lockstep ELF MACHINE f64|f32 [PERIODS]".into());
    };
    let precision = match precision.as_str() {
        "f64" => Precision::F64,
        "f32" => Precision::F32,
        p => return Err(format!("precision `{p}` is not f64 or f32")),
    };
    let periods: u64 = match rest.first() {
        Some(p) => p
            .parse()
            .map_err(|_| format!("`{p}` is not a count of periods"))?,
        None => 200,
    };
    let dir = std::env::temp_dir().join(format!("flexloop-pil-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
    }
    let sock = dir.join("uart0.sock");
    let qemu = Command::new("qemu-system-arm")
        .args(["-M", machine, "-display", "none", "-monitor", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .arg("-chardev")
        .arg(format!(
            "socket,id=uart0,path={},server=on,wait=off",
            sock.display()
        ))
        .args(["-serial", "chardev:uart0", "-kernel", elf])
        .stdin(Stdio::null())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| format!("cannot start qemu-system-arm: {e}"))?;
    let _qemu = Qemu(qemu);
    let t0 = Instant::now();
    let stream = loop {
        match UnixStream::connect(&sock) {
            Ok(s) => break s,
            Err(_) if t0.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => {
                return Err(format!(
                    "cannot reach the board's UART at {}: {e}",
                    sock.display()
                ));
            }
        }
    };
    let mut link = Link(HostLink::new(stream, Clean));

    // Stage II after 0.1 s instead of at the path's end (1 s): a short run
    // steps both stages, as crates/target's does.
    let mut cfg = PaperCase::MassLowStiffHighRobust.config();
    cfg.switch_time = Some(SWITCH_S);
    link.send(Payload::Start(Start {
        config: cfg,
        elements: 2,
        precision,
        watchdog_us: 2_000_000,
    }))?;
    let t_start = Instant::now();
    match link.receive()?.payload {
        Payload::Status(Status::Ready { .. }) => {}
        other => return Err(format!("the board did not take the start: {other:?}")),
    }
    let build_s = t_start.elapsed().as_secs_f64();
    let law = Controller::<2, 19, 16>::new(cfg).map_err(|e| e.to_string())?;
    let mut law32: Controller<2, 19, 16, f32> = law.cast();
    let mut law64 = law;
    let mut plant = Plant::<2, 19, 16>::new(PaperCase::arm(), PlantConfig::default())
        .map_err(|e| format!("{e:?}"))?;
    let q0 = law64.trajectory().at(0.0).ok_or("no reference at 0")?.q;
    plant.rest_at(&q0).map_err(|e| format!("{e:?}"))?;
    let mut round_us = Vec::with_capacity(periods as usize);
    let mut law_ticks = Vec::with_capacity(periods as usize);
    let mut stages = [0u64; 3];
    let mut state_bytes = 0;
    for k in 0..periods {
        let m = plant.measurement();
        let t = k as f64 * cfg.period;
        let sent = Instant::now();
        state_bytes = link.send(Payload::State(State {
            k,
            t,
            q: m.q.iter().copied().collect(),
            qd: m.qd.iter().copied().collect(),
            tip: m.tip,
            tip_vel: m.tip_vel,
            hold: None,
        }))?;
        let got = match link.receive()?.payload {
            Payload::Torque(tq) => tq,
            other => return Err(format!("period {k}: {other:?} instead of a torque")),
        };
        round_us.push(sent.elapsed().as_secs_f64() * 1e6);
        let want = match precision {
            Precision::F64 => law64.step(t, &m),
            Precision::F32 => law32.step(t, &m),
        };
        if got.k != k || got.torque.map(f64::to_bits) != want.torque.map(f64::to_bits) {
            return Err(format!(
                "period {k}: the board answered {:?} for period {}, the host's law {:?}",
                got.torque, got.k, want.torque
            ));
        }
        stages[usize::from(got.stage.min(2))] += 1;
        law_ticks.push(f64::from(got.law_ticks));
        plant
            .step(&got.torque)
            .map_err(|e| format!("period {k}: {e:?}"))?;
    }
    let c = link.0.counts();
    if c.bad + c.lost + c.overlong > 0 {
        return Err(format!("the link lost or damaged frames: {c:?}"));
    }
    // Off the loop: the board's stack high-water mark and its counts.
    link.send(Payload::Query)?;
    let (stack_bytes, stack_size) = match link.receive()?.payload {
        Payload::Status(Status::Usage {
            stack_bytes,
            stack_size,
            stepped,
            refused,
            holds,
        }) => {
            if stepped != periods || refused + holds > 0 {
                return Err(format!(
                    "the board stepped {stepped} states of {periods}, refused {refused}, held {holds} times"
                ));
            }
            (stack_bytes, stack_size)
        }
        other => return Err(format!("{other:?} instead of the board's usage")),
    };
    round_us.sort_by(f64::total_cmp);
    law_ticks.sort_by(f64::total_cmp);
    let tip = plant.measurement().tip;
    println!(
        "pil {machine} {precision:?}: {periods} periods, every torque the host's bit for bit (stage I {}, stage II {}); law built on the board in {build_s:.3} s",
        stages[1], stages[2]
    );
    println!(
        "pil {machine} round trip (state sent to torque taken, µs): p50 {:.1} p90 {:.1} p99 {:.1} max {:.1}",
        percentile(&round_us, 0.5),
        percentile(&round_us, 0.9),
        percentile(&round_us, 0.99),
        percentile(&round_us, 1.0)
    );
    println!(
        "pil {machine} state frame {state_bytes} bytes on the wire: {:.1} µs a byte at the p50",
        percentile(&round_us, 0.5) / state_bytes.max(1) as f64
    );
    println!(
        "pil {machine} law on the board (SysTick ticks of 40 ns): p50 {} p99 {} max {}",
        percentile(&law_ticks, 0.5),
        percentile(&law_ticks, 0.99),
        percentile(&law_ticks, 1.0)
    );
    println!("pil {machine} stack high-water {stack_bytes} B of {stack_size} B");
    println!(
        "pil {machine} tip {:e} {:e} {:e} {:016x} {:016x} {:016x}",
        tip[0],
        tip[1],
        tip[2],
        tip[0].to_bits(),
        tip[1].to_bits(),
        tip[2].to_bits()
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("lockstep: FAIL: {e}");
        std::process::exit(1);
    }
}
