//! The offline simulation: the same plant and controller code the two
//! processes run, stepped in turn with no transport between them.

use anyhow::{Context, Result, anyhow};
use flexloop_control::{Command, Controller, Real};
use flexloop_model::{Measurement, MeshMap};
use flexloop_node::{RunConfig, Sample, build, fill_sample, with_meshes};
use flexloop_plant::{Plant, PlantError};

/// The scalar the controller's law steps in (docs/embedding.md). The plant
/// is f64 whatever the law's scalar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scalar {
    /// `Controller<NE, D, N>`: the project's law.
    #[default]
    F64,
    /// `Controller<NE, D, N, f32>`, cast from the f64 one: the law for a
    /// single-precision FPU.
    F32,
}

/// How an offline run is set up beyond its configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Setup {
    start: Start,
    scalar: Scalar,
}

/// What an offline run produced.
#[derive(Debug, Clone)]
pub struct SimOutput {
    /// One sample per control period.
    pub samples: Vec<Sample>,
    /// Largest Phi (eq. 19) the compensator used, rad/s^2 (0 without one).
    pub phi_max: f64,
    /// Largest |Delta u| it applied, rad/s^2.
    pub delta_u_max: f64,
    /// Boundary-layer width in use at the largest Phi (0 without one).
    pub layer_width: f64,
    /// OR of every step's flags.
    pub flags: u32,
    /// Plant integration steps per period (RK4 substeps or implicit
    /// steps).
    pub substeps: usize,
    /// The plant's estimated stiffest frequency, rad/s.
    pub omega_max: f64,
}

/// Runs a scenario offline. `progress` is called with the fraction done
/// (a few dozen times per run).
/// The controller's model and the plant may have different meshes (the
/// plant's a multiple of the controller's): the controller then reads the
/// plant's state at its own nodes, as the controller process does.
pub fn simulate(cfg: &RunConfig, progress: &mut dyn FnMut(f64)) -> Result<SimOutput> {
    simulate_from(cfg, Start::StaticDeflection, progress)
}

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

/// [`simulate`] with the plant's start chosen.
pub fn simulate_from(
    cfg: &RunConfig,
    start: Start,
    progress: &mut dyn FnMut(f64),
) -> Result<SimOutput> {
    unwatched(
        cfg,
        Setup {
            start,
            ..Setup::default()
        },
        progress,
    )
}

/// A run no watcher ends: an early end (the plant's) is an error.
fn unwatched(cfg: &RunConfig, setup: Setup, progress: &mut dyn FnMut(f64)) -> Result<SimOutput> {
    let (out, stop) = simulate_sized_any(cfg, setup, progress, &mut |_| false)?;
    match stop {
        None => Ok(out),
        Some(Stop { t_s, cause }) => Err(anyhow!("at t = {t_s:.3} s: {cause}")),
    }
}

/// Why [`simulate_watched`] ended a run before its last period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopCause {
    /// The watcher asked to stop after this sample.
    Watcher,
    /// The plant refused the step (its integration diverged, or the
    /// controller's torque was not finite).
    Plant(PlantError),
}

impl std::fmt::Display for StopCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Watcher => write!(f, "stopped by the watcher"),
            Self::Plant(e) => write!(f, "{e}"),
        }
    }
}

/// Where and why a watched run ended early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Time of the last sample recorded, s.
    pub t_s: f64,
    /// What ended it.
    pub cause: StopCause,
}

/// [`simulate`], with `watch` shown every sample as soon as it is recorded:
/// when it returns `true` the run ends there, and so does it when the plant
/// refuses a step; both are a [`Stop`], not an error, and the output holds
/// the samples up to and including the last one recorded.
///
/// The watcher only reads: a run it never stops is [`simulate`]'s, bit for
/// bit (the same loop; lockstep = sim is unaffected).
///
/// ```no_run
/// # fn main() -> anyhow::Result<()> {
/// use flexloop::{scenario::Scenario, sim::simulate_watched};
/// let cfg = Scenario::preset("paper-case2")?.to_config()?;
/// // End the run as soon as link 2's tip deflects by more than 10 cm.
/// let (out, stop) = simulate_watched(&cfg, &mut |_| {}, &mut |s| s.link2_tip_v.abs() > 0.1)?;
/// println!("{} samples, stopped early: {}", out.samples.len(), stop.is_some());
/// # Ok(())
/// # }
/// ```
///
/// # Errors
/// A configuration the crates refuse, or a measurement the controller's
/// mesh cannot read.
pub fn simulate_watched(
    cfg: &RunConfig,
    progress: &mut dyn FnMut(f64),
    watch: &mut dyn FnMut(&Sample) -> bool,
) -> Result<(SimOutput, Option<Stop>)> {
    simulate_sized_any(cfg, Setup::default(), progress, watch)
}

/// [`simulate`] with the controller's law in the given scalar (the plant
/// is f64 in both).
pub fn simulate_as(
    cfg: &RunConfig,
    scalar: Scalar,
    progress: &mut dyn FnMut(f64),
) -> Result<SimOutput> {
    unwatched(
        cfg,
        Setup {
            scalar,
            ..Setup::default()
        },
        progress,
    )
}

fn simulate_sized_any(
    cfg: &RunConfig,
    setup: Setup,
    progress: &mut dyn FnMut(f64),
    watch: &mut dyn FnMut(&Sample) -> bool,
) -> Result<(SimOutput, Option<Stop>)> {
    cfg.validate()?;
    with_meshes!(
        cfg.controller_elements,
        cfg.plant_elements,
        simulate_sized(cfg, setup, progress, watch)
    )
}

fn simulate_sized<
    const CNE: usize,
    const CD: usize,
    const CN: usize,
    const PNE: usize,
    const PD: usize,
    const PN: usize,
>(
    cfg: &RunConfig,
    setup: Setup,
    progress: &mut dyn FnMut(f64),
    watch: &mut dyn FnMut(&Sample) -> bool,
) -> Result<(SimOutput, Option<Stop>)> {
    let (ctrl, map, mut plant) = build::<CNE, CD, CN, PNE, PD, PN>(cfg)?;
    if setup.start == Start::Undeformed {
        let mut q = *plant.q();
        q.fixed_rows_mut::<PN>(3).fill(0.0);
        plant.set_state(&q, &nalgebra::SVector::zeros());
    }
    match setup.scalar {
        Scalar::F64 => run_loop(cfg, ctrl, map, plant, progress, watch),
        Scalar::F32 => run_loop(cfg, ctrl.cast::<f32>(), map, plant, progress, watch),
    }
}

/// The offline loop itself, for a controller of either scalar.
fn run_loop<
    T: Real,
    const CNE: usize,
    const CD: usize,
    const CN: usize,
    const PNE: usize,
    const PD: usize,
    const PN: usize,
>(
    cfg: &RunConfig,
    mut ctrl: Controller<CNE, CD, CN, T>,
    map: MeshMap<CD>,
    mut plant: Plant<PNE, PD, PN>,
    progress: &mut dyn FnMut(f64),
    watch: &mut dyn FnMut(&Sample) -> bool,
) -> Result<(SimOutput, Option<Stop>)> {
    // What the controller senses of the plant (its own nodes).
    let sensed = move |m: &Measurement<PD>| -> Result<Measurement<CD>> {
        let mut c = Measurement::<CD>::zeros();
        map.measurement(&m.q, &m.qd, m.tip, m.tip_vel, &mut c)
            .map_err(|e| anyhow!("{e}"))?;
        Ok(c)
    };
    let mut out = SimOutput {
        samples: vec![Sample::default(); cfg.cycles],
        phi_max: 0.0,
        delta_u_max: 0.0,
        layer_width: 0.0,
        flags: 0,
        substeps: plant.substeps(),
        omega_max: plant.omega_max(),
    };
    let report_every = (cfg.cycles / 50).max(1);
    for k in 0..cfg.cycles {
        // Time from the cycle count, not by accumulation: the processes
        // compute it the same way, so both see bit-identical t.
        let t = k as f64 * cfg.period;
        let m = plant.measurement();
        let cmd = ctrl.step(t, &sensed(&m)?);
        let r = ctrl.trajectory().at(t).context("reference")?;
        let applied = Command {
            torque: cfg.safety.clamp(&cmd.torque),
            ..cmd
        };
        fill_sample::<PNE, PD, PN>(t, &m, &r, &applied, &mut out.samples[k]);
        if cmd.phi > out.phi_max {
            out.phi_max = cmd.phi;
            out.layer_width = ctrl
                .compensator()
                .map_or(0.0, |c| c.layer_width(T::of(cmd.phi)).to_f64());
        }
        let du = cmd.delta_u.iter().map(|v| v * v).sum::<f64>().sqrt();
        out.delta_u_max = out.delta_u_max.max(du);
        out.flags |= cmd.flags.0;
        let stopped = |cause| Some(Stop { t_s: t, cause });
        if watch(&out.samples[k]) {
            out.samples.truncate(k + 1);
            return Ok((out, stopped(StopCause::Watcher)));
        }
        // The actuator limits, as the plant process applies them.
        let limit = |c: [f64; 3]| cfg.safety.clamp(&c);
        let stepped = if cfg.continuous {
            plant.step_continuous(t, &mut |ts, ms| {
                // Cannot fail: the map was built for this plant's size.
                let c = sensed(ms).unwrap_or_else(|_| Measurement::zeros());
                limit(ctrl.step(ts, &c).torque)
            })
        } else {
            plant.step(&limit(cmd.torque))
        };
        if let Err(e) = stepped {
            out.samples.truncate(k + 1);
            return Ok((out, stopped(StopCause::Plant(e))));
        }
        if k % report_every == 0 {
            progress(k as f64 / cfg.cycles as f64);
        }
    }
    progress(1.0);
    Ok((out, None))
}
