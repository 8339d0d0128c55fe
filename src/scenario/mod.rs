//! Scenarios: everything a run needs, read from TOML (serde) or taken from
//! the built-in paper presets, and validated into the controller's and the
//! plant's configurations before anything starts.

use crate::arm::{ArmSection, Hub3Choice};
use anyhow::{Context, Result, anyhow, bail};
use flexloop_control::{BoundaryLayer, ControllerConfig, Gains, HelixConfig, RobustConfig};
use flexloop_node::RunConfig;
use flexloop_node::config::UNBOUNDED;
use flexloop_node::safety::{SafetyConfig, WatchdogLimit};
use flexloop_plant::Integrator;
use serde::{Deserialize, Serialize};
use std::path::Path;

mod check;
mod choices;
pub use check::check;
mod name;
pub use name::{NAME_LIMIT, check_name};
mod seconds_or_inf;
pub(crate) use choices::choice;
pub use choices::{BranchChoice, ControlChoice, IntegratorChoice, LayerChoice, TipVelocityChoice};

/// The control rates a scenario may have, Hz (a period of 10 µs to 1 s):
/// [`Scenario::to_config`] refuses others, and a recording that says its
/// run had another is damaged (`flexloop report`).
pub const RATE_HZ: std::ops::RangeInclusive<f64> = 1.0..=100_000.0;

/// The paper's three cases, built in (the same text as `scenarios/*.toml`),
/// on Table 1's arm and on the arm that fits the paper best
/// (`paper-fit-case1|2|3`, docs/results.md).
pub const PRESETS: [(&str, &str); 7] = [
    (
        "paper-case1",
        include_str!("../../scenarios/paper-case1.toml"),
    ),
    (
        "paper-case2",
        include_str!("../../scenarios/paper-case2.toml"),
    ),
    (
        "paper-case3",
        include_str!("../../scenarios/paper-case3.toml"),
    ),
    (
        "paper-case3-fine",
        include_str!("../../scenarios/paper-case3-fine.toml"),
    ),
    (
        "paper-fit-case1",
        include_str!("../../scenarios/paper-fit-case1.toml"),
    ),
    (
        "paper-fit-case2",
        include_str!("../../scenarios/paper-fit-case2.toml"),
    ),
    (
        "paper-fit-case3",
        include_str!("../../scenarios/paper-fit-case3.toml"),
    ),
];

/// The case a command runs when none is named: paper case 3 on the finest
/// plant that runs at least 4x faster than real time on the project's VM
/// (plant NE = 8 with generalized-alpha, about 90 µs per 1 ms period),
/// controller model NE = 2 (docs/results.md, "A plant finer than the
/// model").
pub const DEFAULT_CASE: &str = "paper-case3-fine";

/// A run's description as written in TOML. Every table and key is
/// optional except where noted; unknown keys are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in file names and summaries.
    pub name: String,
    /// One line for humans.
    #[serde(default)]
    pub description: String,
    /// Elements per flexible link: 1, 2, 4 or 8, for the plant and the
    /// controller's model alike unless `plant.elements` or
    /// `controller.elements` says otherwise.
    #[serde(default = "default_elements")]
    pub elements: usize,
    /// Control rate, Hz.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Length of the run, s (the trajectory, then stage II); `inf`: until
    /// a SIGINT or SIGTERM.
    #[serde(default = "default_duration", with = "seconds_or_inf")]
    pub duration_s: f64,
    /// The controller's computed model and switch.
    #[serde(default)]
    pub controller: ControllerSection,
    /// Gains (the paper's by default).
    #[serde(default)]
    pub gains: GainsSection,
    /// The helix (the paper's reconstructed placement by default).
    #[serde(default)]
    pub trajectory: TrajectorySection,
    /// The robust compensator.
    #[serde(default)]
    pub robust: RobustSection,
    /// The plant emulator.
    #[serde(default)]
    pub plant: PlantSection,
    /// The arm's physical parameters (Table 1 where not given), for the
    /// plant and, times the controller's scales, its computed model.
    #[serde(default)]
    pub arm: ArmSection,
}

fn default_elements() -> usize {
    2
}
fn default_rate() -> f64 {
    1000.0
}
fn default_duration() -> f64 {
    3.0
}

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Elements per link of the computed model (default: the top-level
    /// `elements`); the plant's count must be a multiple of it.
    pub elements: Option<usize>,
    /// Scale of every mass and inertia in the controller's model.
    pub mass_scale: f64,
    /// Scale of both EI in the controller's model.
    pub stiffness_scale: f64,
    /// Switch to stage II at this time, s (default: the trajectory's end).
    pub switch_time_s: Option<f64>,
    /// The controller's torque limits, N m (default: the plant's
    /// `plant.torque_limit`).
    pub torque_limit: Option<[f64; 3]>,
    /// Stage II's damped velocity: "rigid-jacobian" (default: J_r q_r',
    /// collocated) or "measured" (eq. 5 as written, which destabilises
    /// this arm; docs/control.md).
    pub tip_velocity: TipVelocityChoice,
    /// `[controller.arm]`: the computed model's arm where it differs from
    /// the plant's `[arm]` (before `mass_scale` and `stiffness_scale`).
    pub arm: ArmSection,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            elements: None,
            mass_scale: 1.0,
            stiffness_scale: 1.0,
            switch_time_s: None,
            torque_limit: None,
            tip_velocity: TipVelocityChoice::RigidJacobian,
            arm: ArmSection::default(),
        }
    }
}

/// `[gains]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainsSection {
    /// G_p, 1/s^2.
    pub gp: [f64; 3],
    /// G_v, 1/s.
    pub gv: [f64; 3],
    /// G-hat_p, N/m.
    pub gp_tip: [f64; 3],
    /// G-hat_v, N s/m.
    pub gv_tip: [f64; 3],
}

impl Default for GainsSection {
    fn default() -> Self {
        let g = Gains::paper();
        Self {
            gp: g.gp,
            gv: g.gv,
            gp_tip: g.gp_tip,
            gv_tip: g.gv_tip,
        }
    }
}

/// `[trajectory]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySection {
    /// Axis point at the start height, m.
    pub centre: [f64; 3],
    /// Radius, m.
    pub radius: f64,
    /// Rise per turn, m.
    pub pitch: f64,
    /// Turns (1.5 = the paper's 3 pi rad).
    pub turns: f64,
    /// Start angle about the axis, rad.
    pub start_angle: f64,
    /// Traverse time, s.
    pub duration_s: f64,
    /// "up" (q3 < 0, the paper's) or "down".
    pub branch: BranchChoice,
    /// Run the helix forth and back for ever instead of holding its end
    /// point (a long run's arm keeps moving); stage I throughout unless
    /// `controller.switch_time_s` says otherwise. Table 2's measures are
    /// then reported per cycle of `2 duration_s` too (cycles.csv).
    pub repeat: bool,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        let h = HelixConfig::paper();
        Self {
            centre: h.centre,
            radius: h.radius,
            pitch: h.pitch,
            turns: h.turns,
            start_angle: h.start_angle,
            duration_s: h.duration,
            branch: BranchChoice::Up,
            repeat: false,
        }
    }
}

/// `[robust]`: the compensator; the paper's constants unless overridden.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustSection {
    /// Whether the compensator is on.
    pub enabled: bool,
    /// alpha0 (must be < 1).
    pub alpha0: f64,
    /// alpha1 (not given in the paper).
    pub alpha1: f64,
    /// alpha2.
    pub alpha2: f64,
    /// lambda_l.
    pub lambda_l: f64,
    /// lambda_u.
    pub lambda_u: f64,
    /// v_i, deg/s as in the paper.
    pub speed_bounds_deg_s: [f64; 3],
    /// V_f,max, J (not given in the paper).
    pub vf_max: f64,
    /// epsilon.
    pub epsilon: f64,
    /// "sampled" (default) or "paper".
    pub layer: LayerChoice,
    /// Velocity-error fraction corrected per sample in the sampled layer.
    pub kappa: f64,
}

impl Default for RobustSection {
    fn default() -> Self {
        let r = RobustConfig::paper();
        let kappa = match r.layer {
            BoundaryLayer::Sampled { kappa } => kappa,
            BoundaryLayer::Paper => 0.5,
        };
        Self {
            enabled: false,
            alpha0: r.alpha0,
            alpha1: r.alpha1,
            alpha2: r.alpha2,
            lambda_l: r.lambda_l,
            lambda_u: r.lambda_u,
            speed_bounds_deg_s: r.speed_bounds.map(f64::to_degrees),
            vf_max: r.vf_max,
            epsilon: r.epsilon,
            layer: match r.layer {
                BoundaryLayer::Sampled { .. } => LayerChoice::Sampled,
                BoundaryLayer::Paper => LayerChoice::Paper,
            },
            kappa,
        }
    }
}

/// `[plant]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSection {
    /// Elements per link of the emulated arm (default: the top-level
    /// `elements`).
    pub elements: Option<usize>,
    /// "generalized-alpha" (default; implicit, for the joint-rate hub 3)
    /// or "rk4" (explicit, as fine as the stiffest mode needs).
    pub integrator: IntegratorChoice,
    /// Generalized-alpha's spectral radius at infinite frequency, [0, 1]
    /// (default from `Integrator::generalized_alpha()`).
    pub rho_inf: Option<f64>,
    /// Generalized-alpha's implicit steps per control period.
    pub steps_per_period: Option<usize>,
    /// Generalized-alpha's Newton iterations per step.
    pub newton_iterations: Option<usize>,
    /// RK4 substeps per period (default: sized from the stiffest mode).
    pub substeps: Option<usize>,
    /// Stiffness-proportional damping of the plant, s (the paper: 0); the
    /// older spelling of `arm.damping_beta`.
    pub damping_beta: f64,
    /// "sampled" (default): torque computed once per period and held;
    /// "continuous": the law evaluated at every integrator stage (RK4; with
    /// generalized-alpha at the start of each implicit step, held over it).
    pub control: ControlChoice,
    /// Hub 3's inertia, for the plant and the controller's model alike:
    /// "joint-rate" (default; the form the paper's results point to) or
    /// "coupled" (the design notes' convention). docs/model.md, "Hub 3".
    /// The older spelling of `arm.hub3`.
    pub hub3: Hub3Choice,
    /// Actuator limits the plant clamps every torque to, N m.
    pub torque_limit: [f64; 3],
    /// A torque beyond this multiple of the limit is rejected as corrupt.
    pub reject_factor: f64,
    /// Time without an acceptable torque that puts the plant in safe
    /// mode, ms (default 20 ms, whatever the rate; converted to periods,
    /// rounded up, at least 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub watchdog_ms: Option<f64>,
    /// Instead of `watchdog_ms`: missed periods in a row that put the
    /// plant in safe mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub watchdog_misses: Option<u32>,
    /// Largest torque change while a controller takes over from safe
    /// mode, N m/s.
    pub resume_rate_nm_s: f64,
}

impl Default for PlantSection {
    fn default() -> Self {
        Self {
            elements: None,
            integrator: Integrator::generalized_alpha().into(),
            rho_inf: None,
            steps_per_period: None,
            newton_iterations: None,
            substeps: None,
            damping_beta: 0.0,
            control: ControlChoice::Sampled,
            hub3: Hub3Choice::JointRate,
            torque_limit: SafetyConfig::default().torque_limit,
            reject_factor: SafetyConfig::default().reject_factor,
            watchdog_ms: None,
            watchdog_misses: None,
            resume_rate_nm_s: SafetyConfig::default().resume_rate,
        }
    }
}

impl PlantSection {
    /// The watchdog as configured: `watchdog_misses` periods if given,
    /// else `watchdog_ms` (default 20 ms); both at once is refused.
    pub fn watchdog_limit(&self) -> Result<WatchdogLimit> {
        match (self.watchdog_ms, self.watchdog_misses) {
            (Some(_), Some(_)) => bail!(
                "set one of `plant.watchdog_ms` (a time) and `plant.watchdog_misses` (periods), not both"
            ),
            (_, Some(n)) => Ok(WatchdogLimit::Periods(n)),
            (Some(ms), None) => Ok(WatchdogLimit::Ms(ms)),
            (None, None) => Ok(WatchdogLimit::default()),
        }
    }

    /// The integrator the section names, with its settings; a setting of
    /// the other scheme is refused rather than ignored.
    pub fn integrator(&self) -> Result<Integrator> {
        let Integrator::GeneralizedAlpha {
            rho_inf,
            steps_per_period,
            newton_iterations,
        } = Integrator::generalized_alpha()
        else {
            unreachable!("generalized_alpha() is generalized-alpha")
        };
        match self.integrator {
            IntegratorChoice::Rk4 => {
                for (key, set) in [
                    ("rho_inf", self.rho_inf.is_some()),
                    ("steps_per_period", self.steps_per_period.is_some()),
                    ("newton_iterations", self.newton_iterations.is_some()),
                ] {
                    if set {
                        bail!(
                            "`plant.{key}` is a setting of `plant.integrator = \"generalized-alpha\"`, not of \"rk4\""
                        );
                    }
                }
                if let Some(n) = self.substeps
                    && !(1..=flexloop_plant::MAX_SUBSTEPS).contains(&n)
                {
                    bail!(
                        "`plant.substeps` must be 1 to {}, got {n}",
                        flexloop_plant::MAX_SUBSTEPS
                    );
                }
                Ok(Integrator::Rk4)
            }
            IntegratorChoice::GeneralizedAlpha => {
                if self.substeps.is_some() {
                    bail!(
                        "`plant.substeps` is a setting of `plant.integrator = \"rk4\"`; generalized-alpha takes `plant.steps_per_period`"
                    );
                }
                let rho_inf = self.rho_inf.unwrap_or(rho_inf);
                if !(0.0..=1.0).contains(&rho_inf) {
                    bail!("`plant.rho_inf` must be in [0, 1], got {rho_inf}");
                }
                let steps = self.steps_per_period.unwrap_or(steps_per_period);
                if !(1..=1000).contains(&steps) {
                    bail!("`plant.steps_per_period` must be 1 to 1000, got {steps}");
                }
                let newton = self.newton_iterations.unwrap_or(newton_iterations);
                if !(1..=flexloop_plant::MAX_NEWTON_ITERATIONS).contains(&newton) {
                    bail!(
                        "`plant.newton_iterations` must be 1 to {}, got {newton}",
                        flexloop_plant::MAX_NEWTON_ITERATIONS
                    );
                }
                Ok(Integrator::GeneralizedAlpha {
                    rho_inf,
                    steps_per_period: steps,
                    newton_iterations: newton,
                })
            }
        }
    }
}

impl Scenario {
    /// Elements per link of the plant and of the controller's model.
    pub fn meshes(&self) -> (usize, usize) {
        (
            self.plant.elements.unwrap_or(self.elements),
            self.controller.elements.unwrap_or(self.elements),
        )
    }

    /// A built-in preset by name.
    pub fn preset(name: &str) -> Result<Self> {
        let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            anyhow!("unknown case `{name}` (built in: {})", names.join(", "))
        })?;
        Self::from_toml(text, name)
    }

    /// The scenario a command names: a file if given, else a built-in case,
    /// else [`DEFAULT_CASE`] (the default of every command).
    pub fn choose(case: Option<&str>, file: Option<&Path>) -> Result<Self> {
        match (case, file) {
            (_, Some(path)) => Self::from_file(path),
            (Some(name), None) => Self::preset(name),
            (None, None) => Self::preset(DEFAULT_CASE),
        }
    }

    /// Parses TOML; `origin` names the source in errors. The name is
    /// checked here, before anything makes a path of it
    /// ([`check_name`]).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self> {
        let s: Self = Self::parse_toml(text, origin)?;
        check_name(&s.name).map_err(|e| anyhow!("{origin}: `name`: {e}"))?;
        Ok(s)
    }

    fn parse_toml(text: &str, origin: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| {
            let at = e.span().map(|s| s.start.min(text.len()));
            let message = e.message().trim();
            match at {
                Some(at) => {
                    let line = text[..at].matches('\n').count() + 1;
                    match key_at(text, at) {
                        // toml names the key of an unknown field, not of a
                        // wrong value: say which key holds it.
                        Some(key) if !message.contains(&key) => {
                            anyhow!("{origin}, line {line}: `{key}`: {message}")
                        }
                        _ => anyhow!("{origin}, line {line}: {message}"),
                    }
                }
                None => anyhow!("{origin}: {message}"),
            }
        })
    }

    /// Reads a scenario from another structure (a Python dict) through its
    /// TOML text, so that a refused value gets the same one-line error as
    /// in a file, naming its key: ``origin: `table.key`: message`` (no
    /// line: nobody wrote that text). A structure TOML cannot hold (a
    /// null, say) is refused by the TOML writer's message.
    pub fn from_structure<T: Serialize>(value: &T, origin: &str) -> Result<Self> {
        let text = toml::to_string(value).map_err(|e| anyhow!("{origin}: {e}"))?;
        Self::from_toml(&text, origin).map_err(|e| {
            let message = format!("{e:#}");
            // "origin, line N: rest" -> "origin: rest".
            match message
                .strip_prefix(origin)
                .and_then(|m| m.strip_prefix(", line "))
                .and_then(|m| m.split_once(": "))
            {
                Some((_, rest)) => anyhow!("{origin}: {rest}"),
                None => e,
            }
        })
    }

    /// Reads and parses a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scenario {}", path.display()))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The run's number of periods: `duration_s` at `rate_hz`, at least
    /// one; [`UNBOUNDED`] for `duration_s = inf` (until a signal). No
    /// bound comes from memory: no process keeps anything per period.
    pub fn cycles(&self) -> Result<usize> {
        let d = self.duration_s;
        if d == f64::INFINITY {
            return Ok(UNBOUNDED);
        }
        if !(d.is_finite() && d > 0.0) {
            bail!("`duration_s` must be positive (inf: until stopped), got {d}");
        }
        let n = (d * self.rate_hz).round();
        if n < 1.0 {
            bail!(
                "`duration_s` = {d} s is not one period at `rate_hz` = {} Hz",
                self.rate_hz
            );
        }
        // Exact in f64 and in a period count: 285 years at 1 MHz.
        if n > 2f64.powi(53) {
            bail!("`duration_s` = {d} s is too long to count its periods; inf runs until stopped");
        }
        Ok(n as usize)
    }

    /// A cycle of the repeated helix (forth and back), s, if it repeats.
    pub fn cycle_s(&self) -> Option<f64> {
        self.trajectory
            .repeat
            .then_some(2.0 * self.trajectory.duration_s)
    }

    /// Checks ranges that the crates do not own and builds their configs;
    /// the crates validate the rest when constructed.
    pub fn to_config(&self) -> Result<RunConfig> {
        if ![1, 2, 4, 8].contains(&self.elements) {
            bail!("`elements` must be 1, 2, 4 or 8, got {}", self.elements);
        }
        let plant_elements = self.plant.elements.unwrap_or(self.elements);
        let controller_elements = self.controller.elements.unwrap_or(self.elements);
        if !(self.rate_hz.is_finite() && RATE_HZ.contains(&self.rate_hz)) {
            bail!(
                "`rate_hz` must be between 1 and 100000, got {}",
                self.rate_hz
            );
        }
        let cycles = self.cycles()?;
        let c = &self.controller;
        let period = 1.0 / self.rate_hz;
        let (plant, model) = self.arms()?;
        let t = &self.trajectory;
        let r = &self.robust;
        let robust = if r.enabled {
            Some(RobustConfig {
                alpha0: r.alpha0,
                alpha1: r.alpha1,
                alpha2: r.alpha2,
                lambda_l: r.lambda_l,
                lambda_u: r.lambda_u,
                speed_bounds: r.speed_bounds_deg_s.map(f64::to_radians),
                accel_bounds: None,
                vf_max: r.vf_max,
                epsilon: r.epsilon,
                q_weight: 1.0,
                layer: r.layer.layer(r.kappa),
            })
        } else {
            None
        };
        let g = &self.gains;
        let controller = ControllerConfig {
            model,
            gains: Gains {
                gp: g.gp,
                gv: g.gv,
                gp_tip: g.gp_tip,
                gv_tip: g.gv_tip,
            },
            trajectory: HelixConfig {
                centre: t.centre,
                radius: t.radius,
                pitch: t.pitch,
                turns: t.turns,
                start_angle: t.start_angle,
                duration: t.duration_s,
                branch: t.branch.into(),
                repeat: t.repeat,
            },
            robust,
            switch_time: c.switch_time_s,
            period,
            // A controller knows its actuators: by default it limits its
            // torque to the plant's (whose check then rejects only what
            // is corrupt, never a saturated command).
            torque_limit: c.torque_limit.unwrap_or(self.plant.torque_limit),
            tip_velocity: c.tip_velocity.into(),
        };
        let p = &self.plant;
        let watchdog_misses = p
            .watchdog_limit()?
            .periods(period)
            .map_err(anyhow::Error::msg)?;
        let safety = SafetyConfig {
            torque_limit: p.torque_limit,
            reject_factor: p.reject_factor,
            watchdog_misses,
            resume_rate: p.resume_rate_nm_s,
            ..SafetyConfig::default()
        };
        safety.validate().map_err(anyhow::Error::msg)?;
        let integrator = self.plant.integrator()?;
        let cfg = RunConfig {
            continuous: self.plant.control.is_continuous(),
            plant_elements,
            controller_elements,
            period,
            cycles,
            plant,
            substeps: self.plant.substeps,
            integrator,
            controller,
            safety,
        };
        check(&cfg)?;
        Ok(cfg)
    }
}

/// The dotted key (`table.key`) whose line holds byte `at` of a TOML
/// text, if that line is a `key = value` line.
fn key_at(text: &str, at: usize) -> Option<String> {
    let start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next()?;
    let (key, _) = line.split_once('=')?;
    let key = key.trim();
    let table = text[..start]
        .lines()
        .rev()
        .find_map(|l| l.trim().strip_prefix('[')?.strip_suffix(']').map(str::trim));
    Some(match table {
        Some(t) => format!("{t}.{key}"),
        None => key.to_owned(),
    })
}

#[cfg(test)]
mod tests;
