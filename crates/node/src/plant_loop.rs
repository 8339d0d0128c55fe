//! The plant emulator's loop, the clock master. Each period k: wait for
//! the release t_k, publish state k, wait for torque k until the deadline,
//! let the guard check it (or hold the last one over a miss), record,
//! integrate one period. Period 0 is the handshake: no deadline, the state
//! published again until the controller, which may start later, answers;
//! the timer grid starts one period after it.
//!
//! The period's work is the plant's task ([`crate::task::PlantTask`]),
//! the offline simulation's; this loop adds the clock, the ports, the
//! timing fields and the announcements, so a lockstep run reproduces the
//! simulation bit for bit.

use crate::announce;
use crate::config::{LoopSettings, RunConfig};
use crate::inject::{Fault, Injector};
use crate::outputs::{Event, LoopAllocations, MAX_EVENTS, PlantCounters, PlantOutput};
use crate::sink::RecordSink;
use crate::sleep_ns;
use crate::task::{PlantTask, Start, plant_task};
use anyhow::{Context, Result, bail};
use flexloop_ipc::{Anticipation, AwaitedTorque, PlantPorts, monotonic_ns, release_timer};
use flexloop_msgs::{
    PLANT_DONE, PeriodRecord, PlantState, SOURCE_PLANT, TorqueCommand, event_kind,
};
use flexloop_rt::{AllocProbe, LatencyHistogram, MonotonicClock, PeriodicTimer};

/// Sections of the plant's loop body, for [`LoopAllocations`], in order.
const SECTIONS: [&str; 7] = [
    "timer",
    "publish_state",
    "wait_torque",
    "guard",
    "record",
    "plant_step",
    "publish_record",
];
const TIMER: usize = 0;
const PUBLISH: usize = 1;
const WAIT: usize = 2;
const GUARD: usize = 3;
const RECORD: usize = 4;
const PLANT_STEP: usize = 5;
const PUBLISH_RECORD: usize = 6;

/// How long the handshake waits for an answer before publishing state 0
/// again, ns.
const HANDSHAKE_RETRY_NS: u64 = 10_000_000;

/// Runs the plant emulator for `cfg.cycles` periods (with
/// [`crate::config::UNBOUNDED`], until a signal), or until a SIGINT or
/// SIGTERM (then `stopped_early`), handing each period's record to `sink`
/// as it is complete: the loop keeps none.
pub fn run_plant(
    cfg: &RunConfig,
    set: &LoopSettings,
    sink: &mut dyn RecordSink,
) -> Result<PlantOutput> {
    PlantLoop::new(cfg, set, sink)?.run()
}

/// Everything the plant's loop owns, allocated before its first period.
struct PlantLoop<'a> {
    cfg: &'a RunConfig,
    set: &'a LoopSettings,
    /// The period's work: plant, guard, reference, record (only the
    /// plant's mesh matters here: the controller maps the published state
    /// to its own nodes).
    task: Box<dyn PlantTask>,
    ports: PlantPorts,
    period_ns: u64,
    epoch: u64,
    /// Wake-up, round trip, integration.
    hist: [LatencyHistogram; 3],
    /// This period's record (one, reused: the sink takes each).
    record: PeriodRecord,
    sink: &'a mut dyn RecordSink,
    events: Vec<Event>,
    inj: Injector,
    /// The state being published (reused every period).
    state: PlantState,
    n: PlantCounters,
    /// None during the handshake and in lockstep.
    timer: Option<PeriodicTimer<MonotonicClock>>,
    probe: AllocProbe<7>,
    /// Holds the CPU latency request until the loop ends.
    rt: flexloop_rt::RtSetup,
    /// This period's wake-up lateness, round trip and integration time,
    /// ns, for its record.
    timing: (u64, u64, u64),
    /// The previous period's torque missed its deadline.
    missing: bool,
    /// When torques come after a state's publish
    /// ([`flexloop_ipc::WakeStrategy::Timed`]).
    anticipation: Anticipation,
}

impl<'a> PlantLoop<'a> {
    fn new(
        cfg: &'a RunConfig,
        set: &'a LoopSettings,
        sink: &'a mut dyn RecordSink,
    ) -> Result<Self> {
        let task = plant_task(cfg, Start::StaticDeflection)?;
        let ports = PlantPorts::create(&set.instance)?;
        announce::config(ports.events(), SOURCE_PLANT, &set.announce);
        // After the ports: iceoryx2 installs signal handlers of its own
        // while creating them, which would swallow SIGINT/SIGTERM.
        flexloop_rt::install_stop_handler();
        let hist = [
            LatencyHistogram::new("plant_wakeup"),
            LatencyHistogram::new("round_trip"),
            LatencyHistogram::new("plant_integration"),
        ];
        let events = Vec::with_capacity(MAX_EVENTS);
        let rt = flexloop_rt::apply_scoped(&set.rt);
        let epoch = monotonic_ns();
        let period_ns = (cfg.period * 1e9).round() as u64;
        Ok(Self {
            cfg,
            set,
            task,
            ports,
            period_ns,
            epoch,
            hist,
            record: PeriodRecord::default(),
            sink,
            events,
            inj: Injector::new(set.inject),
            state: PlantState {
                epoch,
                ..PlantState::default()
            },
            n: PlantCounters::default(),
            timer: None,
            probe: AllocProbe::new(SECTIONS),
            rt,
            timing: (0, 0, 0),
            missing: false,
            anticipation: Anticipation::new(period_ns / 4),
        })
    }

    fn run(mut self) -> Result<PlantOutput> {
        let mut done = self.cfg.cycles;
        for k in 0..self.cfg.cycles {
            if flexloop_rt::stop_requested() {
                done = k;
                break;
            }
            self.period(k)?;
        }
        Ok(self.finish(done))
    }

    /// One period, step by step.
    fn period(&mut self, k: usize) -> Result<()> {
        let release = self.wait_release();
        let t = k as f64 * self.cfg.period;
        let fault = self.fault(k, t);
        self.probe.mark(k as u64, TIMER);
        self.fill_state(k, release, fault.nan);
        let answer = self.publish_and_await(k, release, &fault)?;
        self.settle(k, t, answer);
        // The guard and the record are one call of the task: the record
        // section is the guard's.
        self.probe.mark(k as u64, GUARD);
        self.probe.mark(k as u64, RECORD);
        self.step_plant(t)?;
        self.probe.mark(k as u64, PLANT_STEP);
        self.publish_record(release);
        self.probe.mark(k as u64, PUBLISH_RECORD);
        if k == 0 {
            self.end_handshake()?;
        }
        Ok(())
    }

    /// Sleeps to the next release and records how late it woke; during
    /// the handshake (and in lockstep) there is no grid: now.
    fn wait_release(&mut self) -> u64 {
        match self.timer.as_mut() {
            Some(tm) => {
                let w = tm.wait();
                self.hist[0].record_corrected(w.lateness_ns(), self.period_ns);
                self.timing.0 = w.lateness_ns();
                w.release_ns
            }
            None => {
                self.timing.0 = 0;
                monotonic_ns()
            }
        }
    }

    /// This period's injected fault (none in the handshake); an `exit`
    /// dies here, a stall sleeps here.
    fn fault(&mut self, k: usize, t: f64) -> Fault {
        let fault = if k == 0 {
            Fault::default()
        } else {
            self.inj.next(k as u64, t)
        };
        if fault.exit {
            flexloop_rt::kill_self();
        }
        sleep_ns(fault.stall_ns);
        fault
    }

    fn fill_state(&mut self, k: usize, release: u64, nan: bool) {
        self.task.state(k as u64, &mut self.state);
        self.state.release_ns = release;
        if nan {
            self.state.q[..self.task.coords()].fill(f64::NAN);
        }
    }

    /// Publishes the state and waits for its torque until the deadline
    /// (none in lockstep; in the handshake, publishing again every 10 ms
    /// until the liveness time). `None` is a missed deadline, counted.
    fn publish_and_await(
        &mut self,
        k: usize,
        release: u64,
        fault: &Fault,
    ) -> Result<Option<TorqueCommand>> {
        let (set, handshake) = (self.set, k == 0);
        let want = AwaitedTorque {
            seq: k as u64,
            epoch: self.epoch,
            last_accepted: self.n.last_accepted_cycle,
        };
        let answer = loop {
            sleep_ns(fault.delay_ns);
            self.state.publish_ns = monotonic_ns();
            if !fault.drop {
                self.ports.publish_state(&self.state)?;
            }
            self.probe.mark(k as u64, PUBLISH);
            let deadline = if handshake {
                self.state.publish_ns + HANDSHAKE_RETRY_NS
            } else if set.lockstep {
                self.state.publish_ns.saturating_add(set.liveness_ns)
            } else {
                release.saturating_add(set.deadline_ns)
            };
            // The torque is due a round trip after the publish.
            let wait = self.anticipation.wait(
                set.wake,
                (!handshake).then_some(self.state.publish_ns),
                Some(deadline),
            );
            let w = self.ports.wait_torque(want, Some(deadline), wait)?;
            if let Some(t) = &w.torque {
                self.anticipation
                    .observe(self.state.publish_ns, t.publish_ns, &w.wakeup);
            }
            self.probe.mark(k as u64, WAIT);
            self.n.stale_samples += u64::from(w.stale);
            self.n.repeated_samples += u64::from(w.repeated);
            self.n.out_of_order_samples += u64::from(w.out_of_order);
            if w.torque.is_some() || !handshake {
                break w.torque;
            }
            if flexloop_rt::stop_requested() {
                bail!("stopped by a signal before the controller answered");
            }
            if monotonic_ns() > release.saturating_add(set.liveness_ns) {
                bail!(
                    "no controller answered on instance `{}` within {:.1} s",
                    set.instance,
                    set.liveness_ns as f64 / 1e9
                );
            }
        };
        match answer {
            Some(_) => {
                let rt = monotonic_ns().saturating_sub(self.state.publish_ns);
                self.hist[1].record(rt);
                self.timing.1 = rt;
                self.missing = false;
            }
            None if set.lockstep => bail!(
                "the controller did not answer state {k} within {:.1} s",
                set.liveness_ns as f64 / 1e9
            ),
            None => {
                self.n.deadline_misses += 1;
                self.timing.1 = u64::MAX;
                // The first miss of a run of them; the record marks each.
                if !self.missing {
                    let total = self.n.deadline_misses as f64;
                    let kind = event_kind::DEADLINE_MISS;
                    let t = k as f64 * self.cfg.period;
                    announce::event(self.ports.events(), SOURCE_PLANT, kind, k as u64, t, total);
                }
                self.missing = true;
            }
        }
        Ok(answer)
    }

    /// The task's verdict on the answer (the guard) and the period's
    /// record; changes of who sets the torque go out as events.
    fn settle(&mut self, k: usize, t: f64, answer: Option<TorqueCommand>) {
        let p = self
            .task
            .settle(k as u64, answer.as_ref(), &mut self.record);
        if p.accepted {
            self.n.last_accepted_cycle = Some(k as u64);
        }
        for kind in p.transitions.into_iter().flatten() {
            let code = match kind {
                crate::safety::Transition::SafeMode => event_kind::SAFE_MODE,
                crate::safety::Transition::Resume => event_kind::RESUME,
                crate::safety::Transition::Resumed => event_kind::RESUMED,
            };
            announce::event(self.ports.events(), SOURCE_PLANT, code, k as u64, t, 0.0);
            let e = Event {
                cycle: k as u64,
                t,
                kind,
            };
            // Never beyond the capacity reserved before the loop.
            if self.events.len() < self.events.capacity() {
                self.events.push(e);
            } else {
                self.n.events_dropped += 1;
            }
        }
    }

    fn step_plant(&mut self, t: f64) -> Result<()> {
        let t0 = monotonic_ns();
        self.task
            .advance()
            .with_context(|| format!("at t = {t:.3} s"))?;
        let dt = monotonic_ns() - t0;
        self.hist[2].record(dt);
        self.timing.2 = dt;
        Ok(())
    }

    /// Period k's record and latency figures, for the recorder (best
    /// effort, never waits: a recorder that is slow or gone loses records,
    /// the loop does not notice), then for the sink.
    fn publish_record(&mut self, release: u64) {
        let o = &mut self.record;
        o.epoch = self.epoch;
        o.release_ns = release;
        o.state_publish_ns = self.state.publish_ns;
        o.missed = u32::from(self.missing);
        (o.wakeup_ns, o.round_trip_ns, o.integration_ns) = self.timing;
        let _ = self.ports.publish_record(o);
        self.sink.take(o);
    }

    /// After period 0 was answered: connect to every port of the
    /// controller, count allocations from here, start the timer grid.
    fn end_handshake(&mut self) -> Result<()> {
        // Before the periodic loop starts: a line for people (and tests)
        // to know both sides are up.
        if self.cfg.cycles == crate::config::UNBOUNDED {
            eprintln!(
                "flexloop-plant: the controller answered on instance `{}`; running until SIGINT or SIGTERM",
                self.set.instance
            );
        } else {
            eprintln!(
                "flexloop-plant: the controller answered on instance `{}`; running {} periods",
                self.set.instance, self.cfg.cycles
            );
        }
        // iceoryx2 would connect lazily (~90 allocations) on the first
        // publish that sees a new port; the controller's listener, made
        // after its subscriber, can appear after state 0 was published.
        self.ports.connect_peers()?;
        self.probe.restart();
        announce::event(
            self.ports.events(),
            SOURCE_PLANT,
            event_kind::STARTED,
            0,
            0.0,
            0.0,
        );
        if !self.set.lockstep {
            let start = monotonic_ns() + self.period_ns;
            self.timer = Some(release_timer(self.set.wake, start, self.period_ns));
        }
        Ok(())
    }

    /// After the loop: the goodbye and what was recorded.
    fn finish(mut self, done: usize) -> PlantOutput {
        self.probe.mark(done as u64, SECTIONS.len() - 1);
        let allocations = LoopAllocations::of(&self.probe);
        // Goodbye: the controller ends now instead of waiting for its
        // liveness time (also when the last states were dropped or a
        // signal ended the run). Best effort: the run is over either way.
        // Its time is its period's, as every state's: the controller
        // refuses a state whose time is not.
        let t = done as f64 * self.cfg.period;
        self.state.seq = done as u64;
        self.state.t = t;
        self.state.flags |= PLANT_DONE;
        self.state.publish_ns = monotonic_ns();
        let _ = self.ports.publish_state(&self.state);
        let kind = event_kind::ENDED;
        announce::event(
            self.ports.events(),
            SOURCE_PLANT,
            kind,
            done as u64,
            t,
            done as f64,
        );
        self.n.injected = self.inj.counts;
        self.n.guard = self.task.guard_counts();
        PlantOutput {
            stopped_early: done < self.cfg.cycles,
            periods: done,
            counters: self.n,
            events: self.events,
            skipped_periods: self.timer.as_ref().map_or(0, |t| t.skipped_total()),
            histograms: self.hist,
            allocations,
            rt: self.rt.release(),
            wait: self.anticipation,
            release_lead: self.timer.as_ref().and_then(|t| t.lead().copied()),
        }
    }
}
