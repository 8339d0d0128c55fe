//! The two tasks stepped in turn in one thread, with no transport: the
//! offline runtime (`flexloop sim`, `flexloop table2`, the sweep, Python)
//! and what a lockstep run of the two processes equals.

use super::controller::{ControllerTask, Law, controller_task};
use super::plant::{PlantTask, Settled, Start, plant_task};
use crate::config::RunConfig;
use anyhow::Result;
use flexloop_control::Command;
use flexloop_msgs::PeriodRecord;
use flexloop_msgs::{PlantState, TorqueCommand};
use flexloop_plant::PlantError;

/// What one period came to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepped {
    /// The controller's command (`None`: it rejected the state).
    pub command: Option<Command>,
    /// What the plant's guard made of it.
    pub settled: Settled,
}

/// The answer a controller sends for state `st`: the command's torque,
/// stage and flags; the runtime adds its timestamps.
pub fn answer_of(st: &PlantState, cmd: &Command) -> TorqueCommand {
    TorqueCommand {
        seq: st.seq,
        plant_epoch: st.epoch,
        torque: cmd.torque,
        stage: cmd.stage as u32,
        flags: cmd.flags.0,
        ..TorqueCommand::default()
    }
}

/// Plant and controller tasks of one run, stepped in turn: each period
/// the plant's state goes to the controller and its answer through the
/// plant's guard, as between the two processes, only with no transport
/// (so no deadline: every answer comes).
///
/// ```
/// use flexloop_control::PaperCase;
/// use flexloop_node::task::{Law, Lockstep, Start};
/// use flexloop_node::{RunConfig, PeriodRecord};
///
/// let cfg = RunConfig::of_case(PaperCase::MassLowStiffHighRobust, 1, 1e-3, 10);
/// let mut run = Lockstep::new(&cfg, Start::StaticDeflection, Law::F64).unwrap();
/// let mut rec = PeriodRecord::default();
/// for k in 0..cfg.cycles as u64 {
///     let p = run.settle(k, &mut rec);
///     assert!(p.settled.accepted);
///     run.advance().unwrap();
/// }
/// assert!(rec.t > 0.0);
/// ```
pub struct Lockstep {
    plant: Box<dyn PlantTask>,
    ctrl: Box<dyn ControllerTask>,
    /// The state handed over (reused).
    state: PlantState,
    /// The law at every integrator stage instead of once per period.
    continuous: bool,
    /// The last torque a continuous law gave, for a stage state it
    /// rejects.
    last_torque: [f64; 3],
}

impl Lockstep {
    /// The run's two tasks, the plant started at `start`, the controller
    /// computing `law`.
    ///
    /// # Errors
    /// A configuration the crates refuse.
    pub fn new(cfg: &RunConfig, start: Start, law: Law) -> Result<Self> {
        // The controller first: its errors name the scenario's keys.
        let ctrl = controller_task(cfg, law)?;
        Ok(Self {
            plant: plant_task(cfg, start)?,
            ctrl,
            state: PlantState::default(),
            continuous: cfg.continuous,
            last_torque: [0.0; 3],
        })
    }

    /// The plant's task (for what it reports: guard counts, substeps).
    pub fn plant(&self) -> &dyn PlantTask {
        &*self.plant
    }

    /// The controller's task.
    pub fn controller(&self) -> &dyn ControllerTask {
        &*self.ctrl
    }

    /// Period `k` up to its integration: the state to the controller,
    /// its answer through the guard, the record into `rec`.
    pub fn settle(&mut self, k: u64, rec: &mut PeriodRecord) -> Stepped {
        self.plant.state(k, &mut self.state);
        let command = self.ctrl.step(&self.state);
        let answer = command.map(|c| answer_of(&self.state, &c));
        let settled = self.plant.settle(k, answer.as_ref(), rec);
        self.last_torque = settled.torque;
        Stepped { command, settled }
    }

    /// Integrates the settled period (in continuous mode with the law at
    /// every stage, clamped to the limits).
    ///
    /// # Errors
    /// The plant's, when its integration fails.
    pub fn advance(&mut self) -> Result<(), PlantError> {
        if !self.continuous {
            return self.plant.advance();
        }
        let (ctrl, last) = (&mut self.ctrl, &mut self.last_torque);
        self.plant.advance_continuous(&mut |st| {
            if let Some(c) = ctrl.step(st) {
                *last = c.torque;
            }
            *last
        })
    }
}
