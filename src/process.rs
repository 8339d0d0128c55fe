//! The loops of the two processes: the plant emulator (clock master) and
//! the controller, exchanging samples over iceoryx2 (`flexloop-ipc`). The
//! plant and controller code is the offline simulation's; only the
//! transport differs, so a lockstep run reproduces it bit for bit.
//!
//! Faults (docs/reliability.md): the plant checks every torque, holds the
//! last one over a missed deadline, and after
//! [`SafetyConfig::watchdog_misses`](crate::safety::SafetyConfig) misses in
//! a row holds the arm itself ([`crate::safety`]) while it keeps stepping,
//! publishing and recording; the trajectory is abandoned there. A
//! controller that answers again takes over: the states say where the arm
//! was stopped (`PLANT_STOPPED`, `hold_q`), the controller holds it there
//! ([`Controller::hold`]) and the plant slews its torque in. The
//! controller checks every state, counts gaps, repeats and
//! out-of-order samples, picks up a restarted plant (a new epoch), and
//! declares the plant gone after the liveness time.

use crate::inject::{Fault, FaultSpec, Injector};
use crate::record::Sample;
use crate::safety::{GuardCounts, PlantGuard, Transition};
use crate::scenario::RunConfig;
use crate::sim::{build, fill_sample};
use anyhow::{Context, Result, anyhow, bail};
use flexloop_control::{Command, Controller, Stage, StepFlags};
use flexloop_ipc::{AwaitedTorque, ControllerPorts, PlantPorts, WakeStrategy, monotonic_ns};
use flexloop_model::Measurement;
use flexloop_msgs::{MAX_COORDS, PLANT_DONE, PLANT_STOPPED, PlantState, TorqueCommand};
use flexloop_rt::{
    AllocProbe, LatencyHistogram, MonotonicClock, PeriodicTimer, RtReport, RtRequest,
};
use serde::Serialize;

/// How the two processes run, shared by both (the launcher passes the
/// same values to each).
#[derive(Debug, Clone)]
pub struct LoopSettings {
    /// iceoryx2 instance: services live under `flexloop/<instance>/`.
    pub instance: String,
    /// The plant waits for each torque until release k + deadline, ns.
    pub deadline_ns: u64,
    /// How each process waits for the other's sample.
    pub wake: WakeStrategy,
    /// No deadline: the plant waits for every torque (a deterministic run).
    pub lockstep: bool,
    /// How long either waits for its peer before declaring it gone, ns.
    pub liveness_ns: u64,
    /// Real-time setup of the loop thread.
    pub rt: RtRequest,
    /// Faults to inject into what this process publishes.
    pub inject: FaultSpec,
    /// Controller: when the plant is gone, wait for a new one instead of
    /// exiting.
    pub wait_for_plant: bool,
    /// The controller answers every state with zero torque instead of
    /// running the control law (`flexloop bench`: the loop's cost without
    /// the law's).
    pub null_law: bool,
}

/// Something that happened to the loop, at period `cycle`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Event {
    /// The period.
    pub cycle: u64,
    /// Its simulated time, s.
    pub t: f64,
    /// What happened.
    pub kind: Transition,
}

/// Events kept per run; later ones are counted, not kept (the buffer is
/// allocated before the loop).
pub const MAX_EVENTS: usize = 256;

/// The plant's counters, as written to plant.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PlantCounters {
    /// Periods whose torque missed the deadline.
    pub deadline_misses: u64,
    /// Late torques for older periods, discarded.
    pub stale_samples: u64,
    /// Repeats of an accepted torque, discarded.
    pub repeated_samples: u64,
    /// Torques for future periods or another plant run, discarded.
    pub out_of_order_samples: u64,
    /// Rejected and limited torques, safe mode and takeovers.
    #[serde(flatten)]
    pub guard: GuardCounts,
    /// The last period a torque was accepted for.
    pub last_accepted_cycle: Option<u64>,
    /// Faults injected here: dropped, delayed, corrupted states, stalls.
    pub injected: [u64; 4],
    /// Events beyond [`MAX_EVENTS`], not kept.
    pub events_dropped: u64,
}

/// The allocations a loop made after its handshake period (0 expected),
/// charged to the section of the loop body where they happened.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoopAllocations {
    /// All of them.
    pub total: u64,
    /// Per section of the loop body, in the body's order.
    pub by_section: Vec<(&'static str, u64)>,
    /// The cycle and section of the first one, if any.
    pub first: Option<(u64, &'static str)>,
}

impl LoopAllocations {
    fn of<const S: usize>(probe: &AllocProbe<S>) -> Self {
        Self {
            total: probe.total(),
            by_section: probe.by_section().collect(),
            first: probe.first(),
        }
    }
}

/// Sections of the plant's loop body, for [`LoopAllocations`].
const PLANT_SECTIONS: [&str; 6] = [
    "timer",
    "publish_state",
    "wait_torque",
    "guard",
    "record",
    "plant_step",
];

/// Sections of the controller's loop body, for [`LoopAllocations`].
const CONTROLLER_SECTIONS: [&str; 3] = ["wait_state", "control_law", "publish_torque"];

/// What the plant process measured and recorded.
#[derive(Debug)]
pub struct PlantOutput {
    /// One record per period.
    pub samples: Vec<Sample>,
    /// Wake-up latency against the scheduled release (coordinated-omission
    /// corrected), state-publish to torque-receive round trip, and
    /// integration time of one period.
    pub histograms: [LatencyHistogram; 3],
    /// Misses, rejections, safe mode.
    pub counters: PlantCounters,
    /// Safe-mode entries and resumes, in order.
    pub events: Vec<Event>,
    /// Periods the timer skipped after overruns.
    pub skipped_periods: u64,
    /// Allocations made inside the loop (counting allocator; 0 expected).
    pub allocations: LoopAllocations,
    /// What the real-time setup got.
    pub rt: RtReport,
    /// A SIGINT or SIGTERM ended the run before its last period.
    pub stopped_early: bool,
}

/// Why the controller's loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerEnd {
    /// It answered the plant's last period.
    Finished,
    /// No state came for the liveness time.
    PlantGone,
    /// SIGINT or SIGTERM.
    Stopped,
}

/// The controller's counters, as written to controller.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ControllerCounters {
    /// States answered with a torque.
    pub answered: u64,
    /// States skipped: sequence numbers never seen (a late controller or
    /// a dropped state).
    pub gaps: u64,
    /// Repeats of the last state, discarded.
    pub repeated_samples: u64,
    /// States older than the last one, discarded.
    pub out_of_order_samples: u64,
    /// Non-finite or out-of-range states, not answered.
    pub rejected_states: u64,
    /// Plant runs (epochs) served; more than 1 after a plant restart.
    pub plants_seen: u64,
    /// The last state received: (plant epoch, period, simulated time s).
    pub last_state: Option<(u64, u64, f64)>,
    /// Faults injected here: dropped, delayed, corrupted torques, stalls.
    pub injected: [u64; 4],
}

/// What the controller process measured.
#[derive(Debug)]
pub struct ControllerOutput {
    /// State latency (plant publish to controller receive), control law
    /// time, and controller total (receive to torque publish).
    pub histograms: [LatencyHistogram; 3],
    /// Answers, gaps, rejections.
    pub counters: ControllerCounters,
    /// Why the loop ended.
    pub ended: ControllerEnd,
    /// Allocations made inside the loop (0 expected).
    pub allocations: LoopAllocations,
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

/// Runs the controller until the plant's last period is answered, the
/// plant is gone, or a signal stops it.
pub fn run_controller(cfg: &RunConfig, set: &LoopSettings) -> Result<ControllerOutput> {
    match cfg.elements {
        1 => controller_sized::<1, 11, 8>(cfg, set),
        2 => controller_sized::<2, 19, 16>(cfg, set),
        4 => controller_sized::<4, 35, 32>(cfg, set),
        8 => controller_sized::<8, 67, 64>(cfg, set),
        n => Err(anyhow!("unsupported element count {n}")),
    }
}

/// Sleeps for a fault's stall or delay (fault injection only).
fn sleep_ns(ns: u64) {
    if ns > 0 {
        std::thread::sleep(std::time::Duration::from_nanos(ns));
    }
}

fn push_event(events: &mut Vec<Event>, dropped: &mut u64, e: Event) {
    // Never beyond the capacity reserved before the loop: no allocation.
    if events.len() < events.capacity() {
        events.push(e);
    } else {
        *dropped += 1;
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
    let mut events = Vec::with_capacity(MAX_EVENTS);
    let mut inj = Injector::new(set.inject);
    let rt = flexloop_rt::apply(&set.rt);
    let epoch = monotonic_ns();
    let mut state = PlantState {
        n_coords: D as u32,
        epoch,
        ..PlantState::default()
    };
    let mut n = PlantCounters::default();
    let mut guard = PlantGuard::new(cfg.safety);
    // The stage and flags of the last accepted torque, for the record.
    let mut commanded = Command {
        torque: [0.0; 3],
        stage: Stage::Tracking,
        flags: StepFlags::default(),
        phi: 0.0,
        delta_u: [0.0; 3],
    };
    let mut timer: Option<PeriodicTimer<MonotonicClock>> = None;
    let mut probe = AllocProbe::new(PLANT_SECTIONS);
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
        let handshake = k == 0;
        let fault = if handshake {
            Fault::default()
        } else {
            inj.next(k as u64, t)
        };
        if fault.exit {
            flexloop_rt::kill_self();
        }
        sleep_ns(fault.stall_ns);
        probe.mark(k as u64, 0);
        let m = plant.measurement();
        state.seq = k as u64;
        state.t = t;
        state.flags = guard.flags();
        state.hold_q = guard.hold_q(&m.q);
        state.release_ns = release;
        state.q[..D].copy_from_slice(&m.q);
        state.qd[..D].copy_from_slice(&m.qd);
        state.tip = m.tip;
        state.tip_vel = m.tip_vel;
        if fault.nan {
            state.q[..D].fill(f64::NAN);
        }
        let want = AwaitedTorque {
            seq: k as u64,
            epoch,
            last_accepted: n.last_accepted_cycle,
        };
        let answer = loop {
            sleep_ns(fault.delay_ns);
            state.publish_ns = monotonic_ns();
            if !fault.drop {
                ports.publish_state(&state).map_err(|e| anyhow!("{e}"))?;
            }
            probe.mark(k as u64, 1);
            let deadline = if handshake {
                state.publish_ns + 10_000_000
            } else if set.lockstep {
                state.publish_ns + set.liveness_ns
            } else {
                release + set.deadline_ns
            };
            let w = ports
                .wait_torque(want, Some(deadline), set.wake)
                .map_err(|e| anyhow!("{e}"))?;
            probe.mark(k as u64, 2);
            n.stale_samples += u64::from(w.stale);
            n.repeated_samples += u64::from(w.repeated);
            n.out_of_order_samples += u64::from(w.out_of_order);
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
        if answer.is_some() {
            hist[1].record(monotonic_ns().saturating_sub(state.publish_ns));
        }
        if answer.is_none() {
            if set.lockstep {
                bail!(
                    "the controller did not answer state {k} within {:.1} s",
                    set.liveness_ns as f64 / 1e9
                )
            }
            n.deadline_misses += 1;
        }
        let p = guard.period(
            answer.as_ref().map(|c| &c.torque),
            state.hold_q,
            plant.arm(),
            plant.q(),
            plant.qd(),
            cfg.period,
        );
        if let (true, Some(c)) = (p.accepted, answer) {
            n.last_accepted_cycle = Some(k as u64);
            commanded.stage = if c.stage == 2 {
                Stage::Impedance
            } else {
                Stage::Tracking
            };
            commanded.flags = StepFlags(c.flags);
        }
        for kind in p.transitions.into_iter().flatten() {
            push_event(
                &mut events,
                &mut n.events_dropped,
                Event {
                    cycle: k as u64,
                    t,
                    kind,
                },
            );
        }
        let applied = p.torque;
        probe.mark(k as u64, 3);
        // The record keeps the task's reference even after a stop: its
        // errors then show what abandoning the path cost.
        let r = helix.at(t).context("reference")?;
        let record = Command {
            torque: applied,
            ..commanded
        };
        fill_sample::<NE, D, N>(t, &m, &r, &record, &mut samples[k]);
        samples[k].plant_mode = guard.mode_code();
        probe.mark(k as u64, 4);
        let t0 = monotonic_ns();
        plant
            .step(&applied)
            .map_err(|e| anyhow!("at t = {t:.3} s: {e}"))?;
        hist[2].record(monotonic_ns() - t0);
        probe.mark(k as u64, 5);
        if handshake {
            // Before the periodic loop starts: a line for people (and
            // tests) to know both sides are up.
            eprintln!(
                "flexloop-plant: the controller answered on instance `{}`; running {} periods",
                set.instance, cfg.cycles
            );
            // The controller answered, so all its ports exist: connect to
            // them now. iceoryx2 would do it lazily (~90 allocations) on
            // the first publish that sees one; its listener, created after
            // its subscriber, can appear after state 0 was published.
            ports.connect_peers().map_err(|e| anyhow!("{e}"))?;
            // Count from the end of the handshake.
            probe.restart();
        }
        if handshake && !set.lockstep {
            timer = Some(PeriodicTimer::new(
                MonotonicClock,
                monotonic_ns() + period_ns,
                period_ns,
            ));
        }
    }
    probe.mark(done as u64, PLANT_SECTIONS.len() - 1);
    let allocations = LoopAllocations::of(&probe);
    // Goodbye: the controller ends now instead of waiting for its liveness
    // time (also when the last states were dropped or a signal ended the
    // run). Best effort: the run is over either way.
    state.seq = done as u64;
    state.flags |= PLANT_DONE;
    state.publish_ns = monotonic_ns();
    let _ = ports.publish_state(&state);
    n.injected = inj.counts;
    n.guard = guard.counts;
    // Stopped early by a signal: keep what was recorded.
    samples.truncate(done);
    Ok(PlantOutput {
        stopped_early: done < cfg.cycles,
        samples,
        counters: n,
        events,
        skipped_periods: timer.as_ref().map_or(0, |t| t.skipped_total()),
        histograms: hist,
        allocations,
        rt,
    })
}

/// A state is acceptable if its values are finite and within physical
/// range: angles and deflections of at most 1e3 (rad or m), rates of at
/// most 1e6, the tip within 1e3 m.
fn state_is_plausible<const D: usize>(st: &PlantState) -> bool {
    let ok = |v: &[f64], lim: f64| v.iter().all(|x| x.is_finite() && x.abs() <= lim);
    st.t.is_finite()
        && ok(&st.hold_q, 1e3)
        && ok(&st.q[..D], 1e3)
        && ok(&st.qd[..D], 1e6)
        && ok(&st.tip, 1e3)
        && ok(&st.tip_vel, 1e6)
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
    let mut inj = Injector::new(set.inject);
    let rt = flexloop_rt::apply(&set.rt);
    let mut m = Measurement::<D>::zeros();
    let mut n = ControllerCounters::default();
    let mut last: Option<(u64, u64)> = None;
    let mut last_seen = monotonic_ns();
    let mut gone = false;
    let mut probe = AllocProbe::new(CONTROLLER_SECTIONS);
    let last_seq = cfg.cycles as u64 - 1;
    let ended = 'run: loop {
        // Wait in slices of at most 100 ms so that a stop request is seen.
        let st = loop {
            if flexloop_rt::stop_requested() {
                break 'run ControllerEnd::Stopped;
            }
            let now = monotonic_ns();
            let give_up = last_seen + set.liveness_ns;
            let slice = if gone {
                now + 100_000_000
            } else {
                (now + 100_000_000).min(give_up)
            };
            let w = ports
                .wait_state(last, Some(slice), set.wake)
                .map_err(|e| anyhow!("{e}"))?;
            n.repeated_samples += u64::from(w.repeated);
            n.out_of_order_samples += u64::from(w.out_of_order);
            if let Some(st) = w.state {
                break st;
            }
            if !gone && monotonic_ns() >= give_up {
                if !set.wait_for_plant {
                    break 'run ControllerEnd::PlantGone;
                }
                // Once per loss; the loop is idle until a plant returns.
                eprintln!(
                    "flexloop-controller: no state from the plant for {:.1} s; waiting for a new plant",
                    set.liveness_ns as f64 / 1e9
                );
                gone = true;
            }
        };
        let received = monotonic_ns();
        probe.mark(st.seq, 0);
        last_seen = received;
        gone = false;
        if st.flags & PLANT_DONE != 0 && last.is_none_or(|(e, _)| e == st.epoch) {
            break ControllerEnd::Finished;
        }
        match last {
            Some((epoch, seq)) if epoch == st.epoch => n.gaps += st.seq.saturating_sub(seq + 1),
            _ => {
                n.plants_seen += 1;
                if n.plants_seen > 1 {
                    eprintln!(
                        "flexloop-controller: a new plant run (epoch {}) on instance `{}`; serving it",
                        st.epoch, set.instance
                    );
                }
            }
        }
        last = Some((st.epoch, st.seq));
        n.last_state = Some((st.epoch, st.seq, st.t));
        if st.n_coords as usize != D {
            bail!(
                "the plant sends {} coordinates, this controller expects {D} (different NE)",
                st.n_coords
            );
        }
        if !state_is_plausible::<D>(&st) {
            // Not answered: the plant's watchdog takes over if it lasts.
            n.rejected_states += 1;
            continue;
        }
        let fault = inj.next(st.seq, st.t);
        if fault.exit {
            flexloop_rt::kill_self();
        }
        sleep_ns(fault.stall_ns);
        m.q.copy_from_slice(&st.q[..D]);
        m.qd.copy_from_slice(&st.qd[..D]);
        m.tip = st.tip;
        m.tip_vel = st.tip_vel;
        // After a safe-mode stop the plant says where the arm was
        // stopped: hold it there instead of running on along the path.
        let cmd = if set.null_law {
            Command {
                torque: [0.0; 3],
                stage: Stage::Tracking,
                flags: StepFlags::default(),
                phi: 0.0,
                delta_u: [0.0; 3],
            }
        } else if st.flags & PLANT_STOPPED != 0 {
            ctrl.hold(&st.hold_q, &m)
        } else {
            ctrl.step(st.t, &m)
        };
        let computed = monotonic_ns();
        probe.mark(st.seq, 1);
        let mut out = TorqueCommand {
            seq: st.seq,
            plant_epoch: st.epoch,
            state_publish_ns: st.publish_ns,
            receive_ns: received,
            computed_ns: computed,
            publish_ns: 0,
            torque: cmd.torque,
            stage: cmd.stage as u32,
            flags: cmd.flags.0,
        };
        if fault.nan {
            out.torque = [f64::NAN; 3];
        }
        sleep_ns(fault.delay_ns);
        out.publish_ns = monotonic_ns();
        if !fault.drop {
            ports.publish_torque(&out).map_err(|e| anyhow!("{e}"))?;
        }
        hist[0].record(received.saturating_sub(st.publish_ns));
        hist[1].record(computed - received);
        hist[2].record(out.publish_ns - received);
        probe.mark(st.seq, 2);
        if n.answered == 0 {
            // As the plant: connect to every port of the plant now (it
            // made them all before publishing) and count from here.
            ports.connect_peers().map_err(|e| anyhow!("{e}"))?;
            probe.restart();
        }
        n.answered += 1;
        if st.seq >= last_seq {
            break ControllerEnd::Finished;
        }
    };
    probe.mark(last.map_or(0, |(_, s)| s), CONTROLLER_SECTIONS.len() - 1);
    n.injected = inj.counts;
    Ok(ControllerOutput {
        histograms: hist,
        counters: n,
        ended,
        allocations: LoopAllocations::of(&probe),
        rt,
    })
}
