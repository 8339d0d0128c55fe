//! The controller's loop: wait for the plant's state, judge it, compute
//! the torque, publish it. Every state is judged before it counts
//! ([`crate::judge::StateJudge`]): a refused one is counted and moves
//! nothing, so a corrupt or foreign sample cannot end the run, switch it
//! to another plant or make the genuine states after it look stale. It
//! counts gaps, repeats and out-of-order samples, picks up a restarted
//! plant (a new epoch at its handshake), and declares the plant gone
//! after the liveness time. The work on a state (mesh map, law, the hold
//! after a safe-mode stop) is the controller's task
//! ([`crate::task::ControllerTask`]), the offline simulation's.

use crate::announce;
use crate::config::{LoopSettings, RunConfig};
use crate::inject::Injector;
use crate::judge::{Refusal, StateJudge, Verdict};
use crate::outputs::{ControllerCounters, ControllerEnd, ControllerOutput, LoopAllocations};
use crate::sleep_ns;
use crate::task::{ControllerTask, Law, answer_of, controller_task};
use anyhow::Result;
use flexloop_control::Stage;
use flexloop_ipc::{Anticipation, ControllerPorts, Wakeup, monotonic_ns};
use flexloop_msgs::{PlantState, SOURCE_CONTROLLER, event_kind};
use flexloop_rt::{AllocProbe, LatencyHistogram};

/// Sections of the controller's loop body, for [`LoopAllocations`].
const SECTIONS: [&str; 3] = ["wait_state", "control_law", "publish_torque"];
const WAIT: usize = 0;
const LAW: usize = 1;
const PUBLISH: usize = 2;

/// The link's hops, with the law on a board (`flexloop run --pil`): the
/// state's way out, the law on the board, the torque's way back. The
/// board's own work beside the law (decoding, encoding) is the round
/// trip's rest.
pub const LINK_HOPS: [&str; 3] = [
    "pil_bridge_to_board",
    "pil_board_law",
    "pil_board_to_bridge",
];

/// The longest single wait, so that a stop request is seen, ns.
const WAIT_SLICE_NS: u64 = 100_000_000;

/// Runs the controller until the plant's last period is answered, the
/// plant is gone, or a signal stops it.
pub fn run_controller(cfg: &RunConfig, set: &LoopSettings) -> Result<ControllerOutput> {
    ControllerLoop::new(cfg, set)?.run()
}

/// What a wait came to.
// The state is moved by value, once a period; boxing it would allocate.
#[allow(clippy::large_enum_variant)]
enum Received {
    /// A state to judge, and how the wait caught it.
    Answer(PlantState, Wakeup),
    /// The loop is over.
    End(ControllerEnd),
}

/// What a judged state came to.
enum Accepted {
    /// Answer it.
    Serve,
    /// Refused: counted, nothing else moved.
    Refused,
    /// The plant run served is over.
    Done,
}

/// Everything the controller's loop owns, allocated before its first
/// state.
struct ControllerLoop<'a> {
    set: &'a LoopSettings,
    /// The work on a state: mesh map, plausibility, law, hold.
    task: Box<dyn ControllerTask>,
    ports: ControllerPorts,
    /// State latency, control law, total; with the law on a board, the
    /// link's hops ([`LINK_HOPS`]).
    hist: Vec<LatencyHistogram>,
    inj: Injector,
    n: ControllerCounters,
    /// The plant run served and its last accepted state.
    judge: StateJudge,
    /// When the last accepted state was received, ns.
    last_seen: u64,
    /// No state for the liveness time, waiting for a new plant.
    gone: bool,
    probe: AllocProbe<3>,
    last_seq: u64,
    /// The stage of the last torque (announced when it changes).
    stage: u32,
    /// Holds the CPU latency request until the loop ends.
    rt: flexloop_rt::RtSetup,
    /// When states come ([`flexloop_ipc::WakeStrategy::Timed`]), learned
    /// from the accepted ones; the last one's release.
    anticipation: Anticipation,
    period_ns: u64,
    last_release_ns: Option<u64>,
}

impl<'a> ControllerLoop<'a> {
    fn new(cfg: &RunConfig, set: &'a LoopSettings) -> Result<Self> {
        let law = if set.null_law { Law::Null } else { Law::F64 };
        let task = match &set.pil {
            Some(pil) => crate::task::pil::pil_task(cfg, pil)?,
            None => controller_task(cfg, law)?,
        };
        let ports = ControllerPorts::create(&set.instance)?;
        announce::config(ports.events(), SOURCE_CONTROLLER, &set.announce);
        // After the ports: see the plant's loop.
        flexloop_rt::install_stop_handler();
        let mut names = vec![
            "controller_state_latency",
            "control_law",
            "controller_total",
        ];
        if set.pil.is_some() {
            names.extend(LINK_HOPS);
        }
        let hist = names.into_iter().map(LatencyHistogram::new).collect();
        let inj = Injector::new(set.inject);
        let rt = flexloop_rt::apply_scoped(&set.rt);
        let period_ns = (cfg.period * 1e9).round() as u64;
        Ok(Self {
            set,
            task,
            ports,
            hist,
            inj,
            n: ControllerCounters::default(),
            judge: StateJudge::new(cfg.period, cfg.plant_coords()),
            last_seen: monotonic_ns(),
            gone: false,
            probe: AllocProbe::new(SECTIONS),
            last_seq: (cfg.cycles as u64).saturating_sub(1),
            stage: Stage::Tracking as u32,
            rt,
            anticipation: Anticipation::new(period_ns / 4),
            period_ns,
            last_release_ns: None,
        })
    }

    fn run(mut self) -> Result<ControllerOutput> {
        let ended = loop {
            let (st, wakeup) = match self.wait_state()? {
                Received::Answer(st, wakeup) => (st, wakeup),
                Received::End(end) => break end,
            };
            let received = monotonic_ns();
            self.probe.mark(st.seq, WAIT);
            match self.accept(&st, received, &wakeup) {
                Accepted::Serve => {}
                Accepted::Refused => continue,
                Accepted::Done => break ControllerEnd::Finished,
            }
            // A rejected last state is not the end: the goodbye is.
            if self.answer(&st, received)? && st.seq >= self.last_seq {
                break ControllerEnd::Finished;
            }
        };
        Ok(self.finish(ended))
    }

    /// The next state, waiting in slices so that a stop request is seen;
    /// the end on a stop, or when the plant is gone (unless waiting for a
    /// new one).
    fn wait_state(&mut self) -> Result<Received> {
        loop {
            if flexloop_rt::stop_requested() {
                return Ok(Received::End(ControllerEnd::Stopped));
            }
            let now = monotonic_ns();
            let give_up = self.last_seen.saturating_add(self.set.liveness_ns);
            let slice = if self.gone {
                now + WAIT_SLICE_NS
            } else {
                (now + WAIT_SLICE_NS).min(give_up)
            };
            // The next state is due a period after the last one's
            // release, and of use until its torque's deadline.
            let next = self
                .last_release_ns
                .filter(|_| !self.gone)
                .map(|r| r.saturating_add(self.period_ns));
            let wait = self.anticipation.wait(
                self.set.wake,
                next,
                next.map(|r| r.saturating_add(self.set.deadline_ns)),
            );
            let w = self
                .ports
                .wait_state(self.judge.last(), Some(slice), wait)?;
            self.n.repeated_samples += u64::from(w.repeated);
            self.n.out_of_order_samples += u64::from(w.out_of_order);
            if let Some(st) = w.state {
                return Ok(Received::Answer(st, w.wakeup));
            }
            if !self.gone && monotonic_ns() >= give_up {
                if !self.set.wait_for_plant {
                    return Ok(Received::End(ControllerEnd::PlantGone));
                }
                // Once per loss; the loop is idle until a plant returns.
                eprintln!(
                    "flexloop-controller: no state from the plant for {:.1} s; waiting for a new plant",
                    self.set.liveness_ns as f64 / 1e9
                );
                self.gone = true;
            }
        }
    }

    /// Judges a received state and, if it counts, books it: the goodbye,
    /// a new plant run, gaps. A refused state is counted and announced,
    /// and moves nothing else (not even the plant's liveness).
    fn accept(&mut self, st: &PlantState, received: u64, wakeup: &Wakeup) -> Accepted {
        let verdict = self.judge.judge(st, received, self.gone);
        match verdict {
            Verdict::Refused(why) => {
                self.refuse(st, why);
                return Accepted::Refused;
            }
            Verdict::Done => return Accepted::Done,
            Verdict::Same { gap } => {
                self.n.gaps = self.n.gaps.saturating_add(gap);
                if gap > 0 {
                    self.event(event_kind::STATE_GAP, st, gap as f64);
                }
            }
            Verdict::NewPlant => {
                self.n.plants_seen += 1;
                self.event(event_kind::NEW_PLANT, st, st.epoch as f64);
                if self.n.plants_seen > 1 {
                    eprintln!(
                        "flexloop-controller: a new plant run (epoch {}) on instance `{}`; serving it",
                        st.epoch, self.set.instance
                    );
                }
            }
        }
        self.judge.book(st, received);
        self.anticipation
            .observe(st.release_ns, st.publish_ns, wakeup);
        self.last_release_ns = Some(st.release_ns);
        self.last_seen = received;
        self.gone = false;
        self.n.last_state = Some((st.epoch, st.seq, st.t));
        Accepted::Serve
    }

    /// Counts and announces a state not answered: the event's value is
    /// the [`Refusal::code`].
    fn refuse(&mut self, st: &PlantState, why: Refusal) {
        self.n.rejected_states = self.n.rejected_states.saturating_add(1);
        self.n.refused.count(why);
        self.event(event_kind::STATE_REJECTED, st, f64::from(why.code()));
    }

    /// Computes and publishes the torque for `st`, unless the task
    /// rejects the state; true if it answered.
    fn answer(&mut self, st: &PlantState, received: u64) -> Result<bool> {
        let Some(cmd) = self.task.step(st) else {
            if let Some(why) = self.task.failure() {
                return Err(anyhow::anyhow!(
                    "{why} at period {}: the controller stops, and the plant holds the arm as with a dead controller",
                    st.seq
                ));
            }
            // Not answered (the judge checked the same already): the
            // plant's watchdog takes over if it lasts.
            self.refuse(st, Refusal::Implausible);
            return Ok(false);
        };
        // A stall delays the answer as a slow law would (it counts in the
        // law's time); an exit dies before it is sent.
        let fault = self.inj.next(st.seq, st.t);
        if fault.exit {
            flexloop_rt::kill_self();
        }
        sleep_ns(fault.stall_ns);
        let computed = monotonic_ns();
        self.probe.mark(st.seq, LAW);
        let mut out = answer_of(st, &cmd);
        out.state_publish_ns = st.publish_ns;
        out.receive_ns = received;
        out.computed_ns = computed;
        let hops = self.task.link_hops();
        if let Some(h) = hops {
            out.link_sent_ns = h.sent_ns;
            out.board_received_ns = h.board_received_ns;
            out.board_law_ns = h.board_law_ns;
            out.board_sent_ns = h.board_sent_ns;
            out.link_received_ns = h.received_ns;
        }
        if fault.nan {
            out.torque = [f64::NAN; 3];
        }
        sleep_ns(fault.delay_ns);
        out.publish_ns = monotonic_ns();
        if !fault.drop {
            self.ports.publish_torque(&out)?;
        }
        self.hist[0].record(received.saturating_sub(st.publish_ns));
        self.hist[1].record(computed - received);
        self.hist[2].record(out.publish_ns - received);
        if let (Some(h), [_, _, _, out_hop, law, back]) = (hops, &mut self.hist[..]) {
            out_hop.record(h.out_ns());
            law.record(h.board_law_ns);
            back.record(h.back_ns());
        }
        self.probe.mark(st.seq, PUBLISH);
        if self.n.answered == 0 {
            // As the plant: connect to every port of the plant now (it
            // made them all before publishing) and count from here.
            self.ports.connect_peers()?;
            self.probe.restart();
        }
        self.n.answered += 1;
        if out.stage != self.stage {
            self.stage = out.stage;
            self.event(event_kind::STAGE, st, f64::from(out.stage));
        }
        Ok(true)
    }

    /// Announces `kind` at state `st` (best effort).
    fn event(&self, kind: u32, st: &PlantState, value: f64) {
        let e = self.ports.events();
        announce::event(e, SOURCE_CONTROLLER, kind, st.seq, st.t, value);
    }

    fn finish(mut self, ended: ControllerEnd) -> ControllerOutput {
        self.probe
            .mark(self.judge.last().map_or(0, |(_, s)| s), SECTIONS.len() - 1);
        self.n.injected = self.inj.counts;
        let (cycle, t) = self.n.last_state.map_or((0, 0.0), |(_, k, t)| (k, t));
        let why = match ended {
            ControllerEnd::Finished => 0.0,
            ControllerEnd::PlantGone => 1.0,
            ControllerEnd::Stopped => 2.0,
        };
        let e = self.ports.events();
        announce::event(e, SOURCE_CONTROLLER, event_kind::ENDED, cycle, t, why);
        ControllerOutput {
            histograms: self.hist,
            counters: self.n,
            ended,
            allocations: LoopAllocations::of(&self.probe),
            rt: self.rt.release(),
            wait: self.anticipation,
        }
    }
}
