//! The offline simulation: the plant's and the controller's tasks, the
//! two processes' own, stepped in turn with no transport between them
//! ([`flexloop_node::task::Lockstep`]), guard included.

use anyhow::{Result, anyhow};
use flexloop_node::safety::GuardCounts;
use flexloop_node::task::{Law, Lockstep};
use flexloop_node::{PeriodRecord, RunConfig};
use flexloop_plant::PlantError;

pub use flexloop_node::task::Start;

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

/// What an offline run found beside its records.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimStats {
    /// Periods run.
    pub periods: usize,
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
    /// What the plant's guard counted: torques rejected or limited, safe
    /// mode (as in the plant process's plant.json).
    pub guard: GuardCounts,
}

/// What an offline run produced, its records kept (the caller asked: for
/// files, [`simulate_streaming`] keeps none).
#[derive(Debug, Clone)]
pub struct SimOutput {
    /// One sample per control period.
    pub samples: Vec<PeriodRecord>,
    /// What it found beside them.
    pub stats: SimStats,
}

/// Runs a scenario offline. `progress` is called with the fraction done
/// (a few dozen times per run).
/// The controller's model and the plant may have different meshes (the
/// plant's a multiple of the controller's): the controller then reads the
/// plant's state at its own nodes, as the controller process does.
pub fn simulate(cfg: &RunConfig, progress: &mut dyn FnMut(f64)) -> Result<SimOutput> {
    simulate_from(cfg, Start::StaticDeflection, progress)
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
    watch: &mut dyn FnMut(&PeriodRecord) -> bool,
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
    watch: &mut dyn FnMut(&PeriodRecord) -> bool,
) -> Result<(SimOutput, Option<Stop>)> {
    let mut samples = Vec::new();
    let (stats, stop) = streaming(cfg, setup, progress, &mut |r| {
        samples.push(*r);
        Ok(watch(r))
    })?;
    Ok((SimOutput { samples, stats }, stop))
}

/// [`simulate_from`] that keeps no record: `each` takes every record as
/// it is made (trajectory.csv, the measures: `crate::record_stream`), and
/// an error of its ends the run. Memory stays the same however long the
/// run. The law in `scalar`.
pub fn simulate_streaming(
    cfg: &RunConfig,
    start: Start,
    scalar: Scalar,
    progress: &mut dyn FnMut(f64),
    each: &mut dyn FnMut(&PeriodRecord) -> Result<()>,
) -> Result<SimStats> {
    let setup = Setup { start, scalar };
    let (stats, stop) = streaming(cfg, setup, progress, &mut |r| each(r).map(|()| false))?;
    match stop {
        None => Ok(stats),
        Some(Stop { t_s, cause }) => Err(anyhow!("at t = {t_s:.3} s: {cause}")),
    }
}

/// An offline run needs an end ([`crate::BadInput`] if it has none).
pub fn bounded(cfg: &RunConfig) -> Result<()> {
    match cfg.cycles == flexloop_node::config::UNBOUNDED {
        true => Err(crate::BadInput::wrap(anyhow!(
            "an offline run needs an end: `duration_s` is inf (that is for `flexloop run`)"
        ))),
        false => Ok(()),
    }
}

/// The offline loop: `each` takes every record and says whether to stop.
fn streaming(
    cfg: &RunConfig,
    setup: Setup,
    progress: &mut dyn FnMut(f64),
    each: &mut dyn FnMut(&PeriodRecord) -> Result<bool>,
) -> Result<(SimStats, Option<Stop>)> {
    bounded(cfg)?;
    let law = match setup.scalar {
        Scalar::F64 => Law::F64,
        Scalar::F32 => Law::F32,
    };
    let mut run = Lockstep::new(cfg, setup.start, law)?;
    let mut out = SimStats {
        substeps: run.plant().substeps(),
        omega_max: run.plant().omega_max(),
        ..SimStats::default()
    };
    let report_every = (cfg.cycles / 50).max(1);
    let mut stop = None;
    let mut rec = PeriodRecord::default();
    for k in 0..cfg.cycles {
        let p = run.settle(k as u64, &mut rec);
        if let Some(cmd) = p.command {
            if cmd.phi > out.phi_max {
                out.phi_max = cmd.phi;
                out.layer_width = run.controller().layer_width(cmd.phi);
            }
            let du = cmd.delta_u.iter().map(|v| v * v).sum::<f64>().sqrt();
            out.delta_u_max = out.delta_u_max.max(du);
            out.flags |= cmd.flags.0;
        }
        out.periods = k + 1;
        if each(&rec)? {
            stop = Some(Stop {
                t_s: rec.t,
                cause: StopCause::Watcher,
            });
        } else if let Err(e) = run.advance() {
            stop = Some(Stop {
                t_s: rec.t,
                cause: StopCause::Plant(e),
            });
        }
        if stop.is_some() {
            break;
        }
        if k % report_every == 0 {
            progress(k as f64 / cfg.cycles as f64);
        }
    }
    out.guard = run.plant().guard_counts();
    if stop.is_none() {
        progress(1.0);
    }
    Ok((out, stop))
}
