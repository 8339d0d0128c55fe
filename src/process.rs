//! The loops of the two processes: the plant emulator (clock master) and
//! the controller, exchanging samples over iceoryx2 (`flexloop-ipc`). The
//! plant and controller code is the offline simulation's; only the
//! transport differs, so a lockstep run reproduces it bit for bit.

use crate::record::Sample;
use crate::scenario::RunConfig;
use crate::sim::{build, fill_sample};
use anyhow::{Context, Result, anyhow, bail};
use flexloop_control::{Command, Controller, Stage, StepFlags};
use flexloop_ipc::{ControllerPorts, PlantPorts, WakeStrategy, monotonic_ns};
use flexloop_model::Measurement;
use flexloop_msgs::{MAX_COORDS, PlantState, TorqueCommand};
use flexloop_rt::{LatencyHistogram, MonotonicClock, PeriodicTimer, RtReport, RtRequest};

/// How the two processes run, shared by both (the launcher passes the
/// same values to each).
#[derive(Debug, Clone)]
pub struct LoopSettings {
    /// iceoryx2 instance: services live under `flexloop/<instance>/`.
    pub instance: String,
    /// The plant waits for torque k until release k + deadline, ns.
    pub deadline_ns: u64,
    /// How each process waits for the other's sample.
    pub wake: WakeStrategy,
    /// No deadline: the plant waits for every torque (a deterministic run).
    pub lockstep: bool,
    /// How long either waits for its peer before declaring it gone, ns.
    pub liveness_ns: u64,
    /// Real-time setup of the loop thread.
    pub rt: RtRequest,
    /// The controller answers every state with zero torque instead of
    /// running the control law (`flexloop bench`: the loop's cost without
    /// the law's).
    pub null_law: bool,
}

/// What the plant process measured and recorded.
#[derive(Debug)]
pub struct PlantOutput {
    /// One record per period.
    pub samples: Vec<Sample>,
    /// Wake-up latency against the scheduled release (coordinated-omission
    /// corrected), state-publish to torque-receive round trip, and
    /// integration time of one period.
    pub histograms: [LatencyHistogram; 3],
    /// Periods whose torque missed the deadline (the last one was held).
    pub deadline_misses: u64,
    /// Torques for older periods, discarded.
    pub stale_samples: u64,
    /// Periods the timer skipped after overruns.
    pub skipped_periods: u64,
    /// Allocations made inside the loop (counting allocator; 0 expected).
    pub allocations_in_loop: u64,
    /// What the real-time setup got.
    pub rt: RtReport,
    /// A SIGINT or SIGTERM ended the run before its last period.
    pub stopped_early: bool,
}

/// What the controller process measured.
#[derive(Debug)]
pub struct ControllerOutput {
    /// State latency (plant publish to controller receive), control law
    /// time, and controller total (receive to torque publish).
    pub histograms: [LatencyHistogram; 3],
    /// States answered.
    pub cycles: u64,
    /// Allocations made inside the loop.
    pub allocations_in_loop: u64,
    /// What the real-time setup got.
    pub rt: RtReport,
}

/// Runs the plant emulator for `cfg.cycles` periods.
pub fn run_plant(cfg: &RunConfig, set: &LoopSettings) -> Result<PlantOutput> {
    match cfg.elements {
        1 => plant_sized::<1, 11, 8>(cfg, set),
        2 => plant_sized::<2, 19, 16>(cfg, set),
        4 => plant_sized::<4, 35, 32>(cfg, set),
        8 => plant_sized::<8, 67, 64>(cfg, set),
        n => Err(anyhow!("unsupported element count {n}")),
    }
}

/// Runs the controller until the plant's last period is answered.
pub fn run_controller(cfg: &RunConfig, set: &LoopSettings) -> Result<ControllerOutput> {
    match cfg.elements {
        1 => controller_sized::<1, 11, 8>(cfg, set),
        2 => controller_sized::<2, 19, 16>(cfg, set),
        4 => controller_sized::<4, 35, 32>(cfg, set),
        8 => controller_sized::<8, 67, 64>(cfg, set),
        n => Err(anyhow!("unsupported element count {n}")),
    }
}

fn plant_sized<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
    set: &LoopSettings,
) -> Result<PlantOutput> {
    const { assert!(D <= MAX_COORDS) };
    // The controller built here only supplies the reference for the record.
    let (ctrl, mut plant) = build::<NE, D, N>(cfg)?;
    let helix = *ctrl.trajectory();
    let ports = PlantPorts::create(&set.instance).map_err(|e| anyhow!("{e}"))?;
    // After the ports: iceoryx2 installs signal handlers of its own while
    // creating them, which would swallow SIGINT/SIGTERM.
    flexloop_rt::install_stop_handler();
    let period_ns = (cfg.period * 1e9).round() as u64;
    let mut hist = [
        LatencyHistogram::new("plant_wakeup"),
        LatencyHistogram::new("round_trip"),
        LatencyHistogram::new("plant_integration"),
    ];
    let mut samples = vec![Sample::default(); cfg.cycles];
    let rt = flexloop_rt::apply(&set.rt);
    let mut state = PlantState {
        n_coords: D as u32,
        ..PlantState::default()
    };
    let (mut misses, mut stale) = (0u64, 0u64);
    let mut held = Command {
        torque: [0.0; 3],
        stage: Stage::Tracking,
        flags: StepFlags::default(),
        phi: 0.0,
        delta_u: [0.0; 3],
    };
    let mut timer: Option<PeriodicTimer<MonotonicClock>> = None;
    let mut allocs_before = flexloop_rt::allocations();
    let mut done = cfg.cycles;
    for k in 0..cfg.cycles {
        if flexloop_rt::stop_requested() {
            done = k;
            break;
        }
        // Period 0 is the handshake: no deadline, and the state is
        // published again until the controller, which may start later,
        // answers it. The grid starts one period after.
        let release = match timer.as_mut() {
            Some(tm) => {
                let w = tm.wait();
                hist[0].record_corrected(w.lateness_ns(), period_ns);
                w.release_ns
            }
            None => monotonic_ns(),
        };
        let t = k as f64 * cfg.period;
        let m = plant.measurement();
        state.seq = k as u64;
        state.t = t;
        state.release_ns = release;
        state.q[..D].copy_from_slice(&m.q);
        state.qd[..D].copy_from_slice(&m.qd);
        state.tip = m.tip;
        state.tip_vel = m.tip_vel;
        let handshake = k == 0;
        let answer = loop {
            state.publish_ns = monotonic_ns();
            ports.publish_state(&state).map_err(|e| anyhow!("{e}"))?;
            let deadline = if handshake {
                state.publish_ns + 10_000_000
            } else if set.lockstep {
                state.publish_ns + set.liveness_ns
            } else {
                release + set.deadline_ns
            };
            let w = ports
                .wait_torque(k as u64, Some(deadline), set.wake)
                .map_err(|e| anyhow!("{e}"))?;
            stale += u64::from(w.stale);
            if w.torque.is_some() || !handshake {
                break w.torque;
            }
            if flexloop_rt::stop_requested() {
                bail!("stopped by a signal before the controller answered");
            }
            if monotonic_ns() > release + set.liveness_ns {
                bail!(
                    "no controller answered on instance `{}` within {:.1} s",
                    set.instance,
                    set.liveness_ns as f64 / 1e9
                );
            }
        };
        match answer {
            Some(c) => {
                hist[1].record(monotonic_ns().saturating_sub(state.publish_ns));
                held.torque = c.torque;
                held.stage = if c.stage == 2 {
                    Stage::Impedance
                } else {
                    Stage::Tracking
                };
                held.flags = StepFlags(c.flags);
            }
            None if set.lockstep => {
                bail!(
                    "the controller did not answer state {k} within {:.1} s",
                    set.liveness_ns as f64 / 1e9
                )
            }
            // A miss: hold the last torque.
            None => misses += 1,
        }
        let r = helix.at(t).context("reference")?;
        fill_sample::<NE, D, N>(t, &m, &r, &held, &mut samples[k]);
        let t0 = monotonic_ns();
        plant
            .step(&held.torque)
            .map_err(|e| anyhow!("at t = {t:.3} s: {e}"))?;
        hist[2].record(monotonic_ns() - t0);
        if handshake {
            // Count from the end of the handshake: iceoryx2 sets up the
            // connection (~100 allocations) on the first samples.
            allocs_before = flexloop_rt::allocations();
        }
        if handshake && !set.lockstep {
            timer = Some(PeriodicTimer::new(
                MonotonicClock,
                monotonic_ns() + period_ns,
                period_ns,
            ));
        }
    }
    let allocations_in_loop = flexloop_rt::allocations() - allocs_before;
    // Stopped early by a signal: keep what was recorded.
    samples.truncate(done);
    Ok(PlantOutput {
        stopped_early: done < cfg.cycles,
        samples,
        deadline_misses: misses,
        stale_samples: stale,
        skipped_periods: timer.as_ref().map_or(0, |t| t.skipped_total()),
        histograms: hist,
        allocations_in_loop,
        rt,
    })
}

fn controller_sized<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
    set: &LoopSettings,
) -> Result<ControllerOutput> {
    let mut ctrl = Controller::<NE, D, N>::new(cfg.controller).map_err(|e| anyhow!("{e}"))?;
    let ports = ControllerPorts::create(&set.instance).map_err(|e| anyhow!("{e}"))?;
    // After the ports: see run_plant.
    flexloop_rt::install_stop_handler();
    let mut hist = [
        LatencyHistogram::new("controller_state_latency"),
        LatencyHistogram::new("control_law"),
        LatencyHistogram::new("controller_total"),
    ];
    let rt = flexloop_rt::apply(&set.rt);
    let mut m = Measurement::<D>::zeros();
    let mut last: Option<u64> = None;
    let mut cycles = 0u64;
    let mut allocs_before = flexloop_rt::allocations();
    let last_seq = cfg.cycles as u64 - 1;
    'run: loop {
        // Wait in slices of at most 100 ms so that a stop request is seen.
        let give_up = monotonic_ns() + set.liveness_ns;
        let st = loop {
            if flexloop_rt::stop_requested() {
                break 'run;
            }
            let slice = (monotonic_ns() + 100_000_000).min(give_up);
            if let Some(st) = ports
                .wait_state(last, Some(slice), set.wake)
                .map_err(|e| anyhow!("{e}"))?
            {
                break st;
            }
            if monotonic_ns() >= give_up {
                bail!(
                    "no state from the plant on instance `{}` for {:.1} s",
                    set.instance,
                    set.liveness_ns as f64 / 1e9
                );
            }
        };
        let received = monotonic_ns();
        if st.n_coords as usize != D {
            bail!(
                "the plant sends {} coordinates, this controller expects {D} (different NE)",
                st.n_coords
            );
        }
        m.q.copy_from_slice(&st.q[..D]);
        m.qd.copy_from_slice(&st.qd[..D]);
        m.tip = st.tip;
        m.tip_vel = st.tip_vel;
        let cmd = if set.null_law {
            Command {
                torque: [0.0; 3],
                stage: Stage::Tracking,
                flags: StepFlags::default(),
                phi: 0.0,
                delta_u: [0.0; 3],
            }
        } else {
            ctrl.step(st.t, &m)
        };
        let computed = monotonic_ns();
        let out = TorqueCommand {
            seq: st.seq,
            state_publish_ns: st.publish_ns,
            receive_ns: received,
            computed_ns: computed,
            publish_ns: monotonic_ns(),
            torque: cmd.torque,
            stage: cmd.stage as u32,
            flags: cmd.flags.0,
        };
        ports.publish_torque(&out).map_err(|e| anyhow!("{e}"))?;
        hist[0].record(received.saturating_sub(st.publish_ns));
        hist[1].record(computed - received);
        hist[2].record(out.publish_ns - received);
        if cycles == 0 {
            // As the plant: count from the end of the handshake period.
            allocs_before = flexloop_rt::allocations();
        }
        cycles += 1;
        last = Some(st.seq);
        if st.seq >= last_seq {
            break;
        }
    }
    Ok(ControllerOutput {
        histograms: hist,
        cycles,
        allocations_in_loop: flexloop_rt::allocations() - allocs_before,
        rt,
    })
}
