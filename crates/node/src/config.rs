//! What a run is (the arm, the controller, the timing) and how its loops
//! run (transport, deadline, real-time setup), as the loops take them.
//! The application builds both: [`RunConfig`] from a scenario,
//! [`LoopSettings`] from the command line.

use crate::inject::FaultSpec;
use crate::safety::SafetyConfig;
use anyhow::{Context, Result, anyhow};
use flexloop_control::{Controller, ControllerConfig};
use flexloop_ipc::WakeStrategy;
use flexloop_model::ArmParams;
use flexloop_plant::{Plant, PlantConfig};
use flexloop_rt::RtRequest;

/// A scenario turned into the configurations the crates take.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig {
    /// Elements per link.
    pub elements: usize,
    /// Control period, s.
    pub period: f64,
    /// Number of control periods.
    pub cycles: usize,
    /// The plant's parameters (Table 1 plus damping).
    pub plant: ArmParams,
    /// Plant substeps override.
    pub substeps: Option<usize>,
    /// The controller.
    pub controller: ControllerConfig,
    /// Evaluate the control law at every integrator stage (continuous
    /// time, as the paper simulated) instead of once per period.
    pub continuous: bool,
    /// The plant side's torque checks, limits and watchdog.
    pub safety: SafetyConfig,
}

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

/// The controller and plant of a run, built and placed at rest at the
/// trajectory's start (links at their static deflection). The offline
/// simulation and both loops start from here, so they start alike.
pub fn build<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
) -> Result<(Controller<NE, D, N>, Plant<NE, D, N>)> {
    // Kept typed: the scenario check names the key behind a ConfigError.
    let ctrl = Controller::<NE, D, N>::new(cfg.controller).map_err(anyhow::Error::new)?;
    let mut plant = Plant::<NE, D, N>::new(
        cfg.plant,
        PlantConfig {
            period: cfg.period,
            substeps: cfg.substeps,
        },
    )
    .map_err(|e| anyhow!("{e}"))?;
    let start = ctrl
        .trajectory()
        .at(0.0)
        .context("the trajectory's start has no inverse kinematics")?;
    plant.rest_at(&start.q).map_err(|e| anyhow!("{e}"))?;
    Ok((ctrl, plant))
}
