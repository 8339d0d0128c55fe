//! What a run is (the arm, the controller, the timing) and how its loops
//! run (transport, deadline, real-time setup), as the loops take them.
//! The application builds both: [`RunConfig`] from a scenario,
//! [`LoopSettings`] from the command line.

use crate::inject::FaultSpec;
use crate::safety::SafetyConfig;
use anyhow::{Context, Result, anyhow};
use flexloop_control::{Controller, ControllerConfig, Helix};
use flexloop_ipc::WakeStrategy;
use flexloop_model::{ArmParams, Hub3, MeshMap, RigidArm};
use flexloop_plant::{Integrator, Plant, PlantConfig};
use flexloop_rt::RtRequest;

/// [`RunConfig::cycles`] of a run with no end (`duration_s = inf`): it
/// runs until a SIGINT or SIGTERM. No loop keeps anything per period, so
/// nothing grows with it.
pub const UNBOUNDED: usize = usize::MAX;

/// A scenario turned into the configurations the crates take.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig {
    /// Elements per link of the plant (the emulated arm).
    pub plant_elements: usize,
    /// Elements per link of the controller's computed model: the plant's
    /// or a whole fraction of it (the controller senses the plant's state
    /// at its own nodes, [`MeshMap`]).
    pub controller_elements: usize,
    /// Control period, s.
    pub period: f64,
    /// Number of control periods; [`UNBOUNDED`]: until a SIGINT or
    /// SIGTERM.
    pub cycles: usize,
    /// The plant's parameters (Table 1 plus damping).
    pub plant: ArmParams,
    /// Plant RK4 substeps override (RK4 only).
    pub substeps: Option<usize>,
    /// The plant's integration scheme.
    pub integrator: Integrator,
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
    /// The run's configuration as the application describes it (JSON
    /// text), announced on the event service before the handshake for the
    /// recorder; empty: nothing announced.
    pub announce: String,
    /// Controller: run the law on an emulated board over a serial link
    /// instead of in this process ([`crate::task::pil`]).
    pub pil: Option<crate::task::pil::PilSettings>,
}

impl RunConfig {
    /// Checks what no crate checks alone: that the meshes divide and that
    /// the plant's integrator suits its arm. Messages name the scenario
    /// keys.
    pub fn validate(&self) -> Result<()> {
        for (key, ne) in [
            ("plant.elements", self.plant_elements),
            ("controller.elements", self.controller_elements),
        ] {
            if ![1, 2, 4, 8].contains(&ne) {
                return Err(anyhow!("`{key}` must be 1, 2, 4 or 8, got {ne}"));
            }
        }
        if !self.plant_elements.is_multiple_of(self.controller_elements) {
            return Err(anyhow!(
                "`plant.elements` = {} is not a multiple of `controller.elements` = {}: the controller senses the plant at its own nodes, which must be nodes of the plant's mesh",
                self.plant_elements,
                self.controller_elements
            ));
        }
        if matches!(self.integrator, Integrator::GeneralizedAlpha { .. })
            && self.plant.hub3 == Hub3::Coupled
        {
            return Err(anyhow!(
                "`plant.integrator = \"generalized-alpha\"` does not work with `plant.hub3 = \"coupled\"` (it diverges at NE = 8): set `plant.integrator = \"rk4\"` or `plant.hub3 = \"joint-rate\"`"
            ));
        }
        Ok(())
    }

    /// A paper case on one mesh of `elements` per link for plant and
    /// controller (RK4 plant, the law once per period, default safety):
    /// the run tests and examples start from.
    pub fn of_case(
        case: flexloop_control::PaperCase,
        elements: usize,
        period: f64,
        cycles: usize,
    ) -> Self {
        Self {
            plant_elements: elements,
            controller_elements: elements,
            period,
            cycles,
            plant: flexloop_control::PaperCase::arm(),
            substeps: None,
            integrator: Integrator::Rk4,
            controller: case.config(),
            continuous: false,
            safety: SafetyConfig::default(),
        }
    }

    /// Coordinates of the plant's state (3 + 8 NE): what the plant
    /// publishes and the controller expects.
    pub fn plant_coords(&self) -> usize {
        flexloop_model::mesh::coords_of(self.plant_elements)
    }
}

/// The task's reference: the helix of the controller's configuration on
/// the rigid arm of its model (the same one [`Controller::new`] builds,
/// independent of the mesh). The plant's loop records against it.
pub fn reference_helix(cfg: &RunConfig) -> Result<Helix> {
    Ok(Helix::new(
        cfg.controller.trajectory,
        RigidArm::from_params(&cfg.controller.model),
    )?)
}

/// The plant of a run at its mesh (`NE` must be `cfg.plant_elements`),
/// placed at rest at the trajectory's start (links at their static
/// deflection).
pub fn build_plant<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
    helix: &Helix,
) -> Result<Plant<NE, D, N>> {
    cfg.validate()?;
    if NE != cfg.plant_elements {
        return Err(anyhow!(
            "a plant of {NE} elements built for a run of {}",
            cfg.plant_elements
        ));
    }
    let mut plant = Plant::<NE, D, N>::with_integrator(
        cfg.plant,
        PlantConfig {
            period: cfg.period,
            substeps: cfg.substeps,
        },
        cfg.integrator,
    )?;
    let start = helix
        .at(0.0)
        .context("the trajectory's start has no inverse kinematics")?;
    plant.rest_at(&start.q)?;
    Ok(plant)
}

/// The controller of a run at its mesh (`NE` must be
/// `cfg.controller_elements`) and the map from the plant's coordinates to
/// its own. A `ConfigError` stays typed (the scenario check names the key
/// behind it).
pub fn build_controller<const NE: usize, const D: usize, const N: usize>(
    cfg: &RunConfig,
) -> Result<(Controller<NE, D, N>, MeshMap<D>)> {
    cfg.validate()?;
    if NE != cfg.controller_elements {
        return Err(anyhow!(
            "a controller of {NE} elements built for a run of {}",
            cfg.controller_elements
        ));
    }
    let map = MeshMap::<D>::new(cfg.plant_elements, NE)?;
    let ctrl = Controller::<NE, D, N>::new(cfg.controller).map_err(anyhow::Error::new)?;
    Ok((ctrl, map))
}
