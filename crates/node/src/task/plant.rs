//! The plant's task: the emulated arm, its guard and the task's reference,
//! one period at a time, with no I/O and no clock.

use crate::config::{RunConfig, build_plant, reference_helix};
use crate::record::fill_record;
use crate::safety::{GuardCounts, PlantGuard, Transition};
use anyhow::Result;
use flexloop_control::{Command, Helix, Reference, Stage, StepFlags};
use flexloop_model::Measurement;
use flexloop_msgs::{MAX_COORDS, PeriodRecord, PlantState, TorqueCommand};
use flexloop_plant::{Plant, PlantError};

/// Where the plant starts, at rest at the trajectory's start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Start {
    /// The links at their static deflection under gravity (what every run
    /// and both processes do).
    #[default]
    StaticDeflection,
    /// The links straight (q_f = 0): an experiment on where the paper's
    /// offsets come from (docs/results.md).
    Undeformed,
}

/// What the guard made of one period's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    /// The torque applied over the period, N m.
    pub torque: [f64; 3],
    /// The answer was accepted (possibly clamped to the limits).
    pub accepted: bool,
    /// Changes of who sets the torque, in order.
    pub transitions: [Option<Transition>; 2],
}

/// The plant's work of one period, whatever runs it (the offline
/// simulation, the plant process's loop, a test): [`PlantTask::state`]
/// gives the state to send, [`PlantTask::settle`] takes the answer (or
/// none) through the guard into the period's record, [`PlantTask::advance`]
/// integrates the period with the applied torque held. No allocation, no
/// I/O, no clock: the runtime owns time, transport and timing fields.
///
/// Built once per run by [`plant_task`], where the plant's mesh is
/// dispatched; behind it every call is one virtual call.
///
/// ```
/// use flexloop_control::PaperCase;
/// use flexloop_msgs::PlantState;
/// use flexloop_node::task::{Start, plant_task};
/// use flexloop_node::{RunConfig, PeriodRecord};
///
/// let cfg = RunConfig::of_case(PaperCase::MassLowStiffHighRobust, 1, 1e-3, 5);
/// let mut plant = plant_task(&cfg, Start::StaticDeflection).unwrap();
/// let (mut st, mut rec) = (PlantState::default(), PeriodRecord::default());
/// for k in 0..5 {
///     plant.state(k, &mut st);
///     // No answer: the guard holds the last torque (zero at first).
///     let settled = plant.settle(k, None, &mut rec);
///     assert!(!settled.accepted);
///     plant.advance().unwrap();
/// }
/// assert_eq!(plant.guard_counts().safe_mode_entries, 0);
/// ```
pub trait PlantTask: Send {
    /// Coordinates of the plant's state (3 + 8 NE).
    fn coords(&self) -> usize;

    /// The state at the start of period `k` (t = k T): its measurement,
    /// the guard's status bits and hold point. Sets `seq`, `t`,
    /// `n_coords`, `flags`, `hold_q`, `q`, `qd`, `tip`, `tip_vel`; the
    /// runtime's fields (epoch, release and publish times) are left alone.
    fn state(&mut self, k: u64, st: &mut PlantState);

    /// Period `k`'s answer (`None`: none in time) through the guard, and
    /// the period's record into `rec`: the measurement at its start, the
    /// reference, the applied torque and who set it.
    fn settle(&mut self, k: u64, answer: Option<&TorqueCommand>, rec: &mut PeriodRecord)
    -> Settled;

    /// Integrates the settled period with its torque held. On error the
    /// state is left as it was.
    fn advance(&mut self) -> Result<(), PlantError>;

    /// [`Self::advance`] with the torque re-evaluated by `law` at every
    /// integrator stage (continuous time, as the paper simulated; offline
    /// only): `law` gets the stage's state, its torque is clamped to the
    /// actuator limits.
    fn advance_continuous(
        &mut self,
        law: &mut dyn FnMut(&PlantState) -> [f64; 3],
    ) -> Result<(), PlantError>;

    /// What the guard counted so far.
    fn guard_counts(&self) -> GuardCounts;

    /// Integration steps per period (RK4 substeps or implicit steps).
    fn substeps(&self) -> usize;

    /// The plant's estimated stiffest frequency, rad/s.
    fn omega_max(&self) -> f64;
}

/// The plant's task for `cfg`, at its mesh, started at `start`.
///
/// # Errors
/// A configuration the crates refuse (meshes, integrator, a trajectory
/// with no start).
pub fn plant_task(cfg: &RunConfig, start: Start) -> Result<Box<dyn PlantTask>> {
    cfg.validate()?;
    fn build<const NE: usize, const D: usize, const N: usize>(
        cfg: &RunConfig,
        start: Start,
    ) -> Result<Box<dyn PlantTask>> {
        Ok(Box::new(PlantSide::<NE, D, N>::new(cfg, start)?))
    }
    flexloop_model::with_mesh!(cfg.plant_elements, build(cfg, start))
}

/// [`PlantTask`] at one mesh.
struct PlantSide<const NE: usize, const D: usize, const N: usize> {
    plant: Plant<NE, D, N>,
    guard: PlantGuard,
    /// The task's reference (the record's q_des, tip_des).
    helix: Helix,
    /// The last reference (the helix has one everywhere: construction
    /// checked the path; kept for a `None` that cannot come).
    reference: Reference,
    period: f64,
    torque_limit: [f64; 3],
    /// The stage and flags of the last accepted torque, for the record.
    commanded: Command,
    /// The measurement at the start of period `measured`.
    m: Measurement<D>,
    measured: Option<u64>,
    /// The torque settled for the next [`PlantTask::advance`].
    applied: [f64; 3],
    /// The state handed to a continuous law (reused).
    stage_state: PlantState,
}

impl<const NE: usize, const D: usize, const N: usize> PlantSide<NE, D, N> {
    fn new(cfg: &RunConfig, start: Start) -> Result<Self> {
        const { assert!(D <= MAX_COORDS) };
        let helix = reference_helix(cfg)?;
        let mut plant = build_plant::<NE, D, N>(cfg, &helix)?;
        if start == Start::Undeformed {
            let mut q = *plant.q();
            q.fixed_rows_mut::<N>(3).fill(0.0);
            plant.set_state(&q, &nalgebra::SVector::zeros());
        }
        let reference = *helix.end();
        Ok(Self {
            plant,
            guard: PlantGuard::new(cfg.safety),
            helix,
            reference,
            period: cfg.period,
            torque_limit: cfg.safety.torque_limit,
            commanded: Command {
                torque: [0.0; 3],
                stage: Stage::Tracking,
                flags: StepFlags::default(),
                phi: 0.0,
                delta_u: [0.0; 3],
            },
            m: Measurement::zeros(),
            measured: None,
            applied: [0.0; 3],
            stage_state: PlantState {
                n_coords: D as u32,
                ..PlantState::default()
            },
        })
    }

    /// The measurement at the start of period `k` (computed once).
    fn measure(&mut self, k: u64) {
        if self.measured != Some(k) {
            self.m = self.plant.measurement();
            self.measured = Some(k);
        }
    }
}

/// Copies a measurement into a state's arrays.
fn write_measurement<const D: usize>(m: &Measurement<D>, st: &mut PlantState) {
    st.n_coords = D as u32;
    st.q[..D].copy_from_slice(m.q.as_slice());
    st.qd[..D].copy_from_slice(m.qd.as_slice());
    st.tip = m.tip;
    st.tip_vel = m.tip_vel;
}

impl<const NE: usize, const D: usize, const N: usize> PlantTask for PlantSide<NE, D, N> {
    fn coords(&self) -> usize {
        D
    }

    fn state(&mut self, k: u64, st: &mut PlantState) {
        self.measure(k);
        st.seq = k;
        // Time from the period count, not by accumulation: every runtime
        // sees the same bits.
        st.t = k as f64 * self.period;
        st.flags = self.guard.flags();
        st.hold_q = self.guard.hold_q(self.m.q.as_slice());
        write_measurement(&self.m, st);
    }

    fn settle(
        &mut self,
        k: u64,
        answer: Option<&TorqueCommand>,
        rec: &mut PeriodRecord,
    ) -> Settled {
        self.measure(k);
        let t = k as f64 * self.period;
        // What the state of this period published (the guard has not
        // moved since).
        let hold_q = self.guard.hold_q(self.m.q.as_slice());
        let p = self.guard.period(
            answer.map(|c| &c.torque),
            hold_q,
            self.plant.arm(),
            self.plant.q(),
            self.plant.qd(),
            self.period,
        );
        if let (true, Some(c)) = (p.accepted, answer) {
            self.commanded.stage = if c.stage == Stage::Impedance as u32 {
                Stage::Impedance
            } else {
                Stage::Tracking
            };
            self.commanded.flags = StepFlags(c.flags);
        }
        if let Some(r) = self.helix.at(t) {
            self.reference = r;
        }
        let record = Command {
            torque: p.torque,
            ..self.commanded
        };
        fill_record::<NE, D, N>(k, t, &self.m, &self.reference, &record, rec);
        rec.plant_mode = u32::from(self.guard.mode_code());
        self.applied = p.torque;
        Settled {
            torque: p.torque,
            accepted: p.accepted,
            transitions: p.transitions,
        }
    }

    fn advance(&mut self) -> Result<(), PlantError> {
        self.plant.step(&self.applied)
    }

    fn advance_continuous(
        &mut self,
        law: &mut dyn FnMut(&PlantState) -> [f64; 3],
    ) -> Result<(), PlantError> {
        let t0 = self.measured.map_or(0.0, |k| k as f64 * self.period);
        let (st, limit) = (&mut self.stage_state, self.torque_limit);
        st.flags = self.guard.flags();
        st.hold_q = self.guard.hold_q(self.m.q.as_slice());
        self.plant.step_continuous(t0, &mut |t, m| {
            st.t = t;
            write_measurement(m, st);
            let mut torque = law(st);
            for (v, lim) in torque.iter_mut().zip(limit) {
                *v = v.clamp(-lim, lim);
            }
            torque
        })
    }

    fn guard_counts(&self) -> GuardCounts {
        self.guard.counts
    }

    fn substeps(&self) -> usize {
        self.plant.substeps()
    }

    fn omega_max(&self) -> f64 {
        self.plant.omega_max()
    }
}
