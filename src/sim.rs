//! The offline simulation: the same plant and controller code the two
//! processes run, stepped in turn with no transport between them.

use anyhow::{Context, Result, anyhow};
use flexloop_control::{Command, Controller, Real};
use flexloop_model::{Measurement, MeshMap};
use flexloop_node::{RunConfig, Sample, build, fill_sample, with_meshes};
use flexloop_plant::Plant;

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
    simulate_as(cfg, Scalar::F64, progress)
}

/// [`simulate`] with the controller's law in the given scalar (the plant
/// is f64 in both).
pub fn simulate_as(
    cfg: &RunConfig,
    scalar: Scalar,
    progress: &mut dyn FnMut(f64),
) -> Result<SimOutput> {
    cfg.validate()?;
    with_meshes!(
        cfg.controller_elements,
        cfg.plant_elements,
        simulate_sized(cfg, scalar, progress)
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
    scalar: Scalar,
    progress: &mut dyn FnMut(f64),
) -> Result<SimOutput> {
    let (ctrl, map, plant) = build::<CNE, CD, CN, PNE, PD, PN>(cfg)?;
    match scalar {
        Scalar::F64 => run_loop(cfg, ctrl, map, plant, progress),
        Scalar::F32 => run_loop(cfg, ctrl.cast::<f32>(), map, plant, progress),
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
) -> Result<SimOutput> {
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
        stepped.map_err(|e| anyhow!("at t = {t:.3} s: {e}"))?;
        if k % report_every == 0 {
            progress(k as f64 / cfg.cycles as f64);
        }
    }
    progress(1.0);
    Ok(out)
}
