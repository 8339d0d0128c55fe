//! The paper's own numbers as a fingerprint of the arm it simulated: for
//! an arm and a helix, every number of the paper's section 5.1 that the
//! model determines (the peak joint speeds v_i, λ_l and λ_u of M⁻¹(q) over
//! the path, the mass-error bound α0 of case 3) and the model numbers the
//! paper leaves out but its bounds rest on (λ(K), candidates for α2, the
//! natural frequencies), beside the paper's value where it prints one.
//!
//! ```
//! use flexloop::fingerprint::Fingerprint;
//! use flexloop::scenario::Scenario;
//! let s = Scenario::preset("paper-case1").unwrap();
//! let f = Fingerprint::of_scenario(&s, None, 20).unwrap();
//! assert!((f.v_i_deg_s[0] - 580.39).abs() < 0.01);
//! assert!(f.lambda_u > f.lambda_l);
//! ```

use crate::arm::Hub3Choice;
use crate::scenario::Scenario;
use anyhow::{Context, Result, bail};
use flexloop_control::{Helix, RobustConfig};
use flexloop_model::{
    ArmParams, FlexArm, RigidArm, generalized_frequencies, symmetric_eigenvalues,
};
use nalgebra::{Cholesky, Matrix3, SMatrix, SVector};
use serde::Serialize;

/// The paper's case 3 model error, the case its bounds are for: mass
/// scale and stiffness scale of the computed model.
pub const CASE3_SCALES: (f64, f64) = (0.75, 1.25);

/// How many natural frequencies are listed.
const FREQUENCIES: usize = 6;

/// One printed quantity: ours, the paper's, their ratio.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// What it is.
    pub quantity: String,
    /// Ours.
    pub ours: f64,
    /// The paper's, where it prints one.
    pub paper: Option<f64>,
    /// ours / paper.
    pub ratio: Option<f64>,
}

/// The fingerprint of one arm on one helix.
#[derive(Debug, Clone, Serialize)]
pub struct Fingerprint {
    /// Elements per flexible link of the model evaluated.
    pub elements_per_link: usize,
    /// Hub 3's form.
    pub hub3: Hub3Choice,
    /// The arm's hub inertias, kg m².
    pub hub_inertia: [f64; 3],
    /// Points of the path at which M(q) was evaluated (q_f = 0).
    pub path_samples: usize,
    /// Peak |q_r^d'| per joint, deg/s (the paper's v_i).
    pub v_i_deg_s: [f64; 3],
    /// min over the path of λmin(M⁻¹) = 1 / max λmax(M).
    pub lambda_l: f64,
    /// max over the path of λmax(M⁻¹) = 1 / min λmin(M).
    pub lambda_u: f64,
    /// λmin(K), N/m or N m/rad (mixed coordinates).
    pub lambda_min_k: f64,
    /// λmax(K).
    pub lambda_max_k: f64,
    /// max over the path of |1 − μ|, μ the eigenvalues of M⁻¹ M̂ for case
    /// 3's computed model M̂ (the paper's α0).
    pub alpha0_case3: f64,
    /// α2 candidate: ‖K̂ − K‖ = (1.25 − 1) λmax(K), the stiffness error of
    /// case 3 acting on q_f.
    pub alpha2_stiffness_error: f64,
    /// α2 candidate: max over the path of ‖M_rfᵀ M_ff⁻¹ (K̂ − K)‖₂, the
    /// stiffness error as it reaches the joints through eq. 12.
    pub alpha2_joint_coupling: f64,
    /// Lowest natural frequencies with joints held at the path's start,
    /// rad/s.
    pub frequencies_start_rad_s: Vec<f64>,
    /// The same at the path's end.
    pub frequencies_end_rad_s: Vec<f64>,
    /// Every number above beside the paper's.
    pub rows: Vec<Row>,
}

impl Fingerprint {
    /// The fingerprint of a scenario's plant arm on its helix, at
    /// `elements` per link (default: the computed model's mesh, as the
    /// paper's bounds are for its model), over `samples` + 1 points of the
    /// path.
    pub fn of_scenario(s: &Scenario, elements: Option<usize>, samples: usize) -> Result<Self> {
        let (plant, _) = s.arms()?;
        let cfg = s.to_config()?;
        let helix = Helix::new(cfg.controller.trajectory, RigidArm::from_params(&plant))?;
        Self::of(
            &plant,
            &helix,
            elements.unwrap_or(cfg.controller_elements),
            samples,
        )
    }

    /// The fingerprint of `arm` on `helix` at `elements` (1, 2, 4 or 8)
    /// per link.
    pub fn of(arm: &ArmParams, helix: &Helix, elements: usize, samples: usize) -> Result<Self> {
        if samples < 1 {
            bail!("the path needs at least 2 points");
        }
        let m = flexloop_model::with_mesh!(elements, measure(arm, helix, samples))?;
        let v = helix.peak_joint_speed().map(f64::to_degrees);
        let mut f = Self {
            elements_per_link: elements,
            hub3: arm.hub3.into(),
            hub_inertia: arm.hub_inertia,
            path_samples: samples + 1,
            v_i_deg_s: v,
            lambda_l: m.lambda_l,
            lambda_u: m.lambda_u,
            lambda_min_k: m.lambda_k.0,
            lambda_max_k: m.lambda_k.1,
            alpha0_case3: m.alpha0,
            alpha2_stiffness_error: (CASE3_SCALES.1 - 1.0) * m.lambda_k.1,
            alpha2_joint_coupling: m.alpha2_coupling,
            frequencies_start_rad_s: m.frequencies.0,
            frequencies_end_rad_s: m.frequencies.1,
            rows: Vec::new(),
        };
        f.rows = f.rows();
        Ok(f)
    }

    fn rows(&self) -> Vec<Row> {
        let paper = RobustConfig::paper();
        let row = |quantity: &str, ours: f64, paper: Option<f64>| Row {
            quantity: quantity.into(),
            ours,
            paper,
            ratio: paper.map(|p| ours / p),
        };
        let mut rows = Vec::new();
        for i in 0..3 {
            rows.push(row(
                &format!("v{} (deg/s)", i + 1),
                self.v_i_deg_s[i],
                Some(paper.speed_bounds[i].to_degrees()),
            ));
        }
        rows.push(row(
            "lambda_l = min eig M^-1",
            self.lambda_l,
            Some(paper.lambda_l),
        ));
        rows.push(row(
            "lambda_u = max eig M^-1",
            self.lambda_u,
            Some(paper.lambda_u),
        ));
        rows.push(row(
            "alpha0 (case 3 mass error)",
            self.alpha0_case3,
            Some(paper.alpha0),
        ));
        rows.push(row(
            "alpha2? 0.25 lambda_max(K)",
            self.alpha2_stiffness_error,
            Some(paper.alpha2),
        ));
        rows.push(row(
            "alpha2? |M_rf' M_ff^-1 dK|",
            self.alpha2_joint_coupling,
            Some(paper.alpha2),
        ));
        rows.push(row("lambda_min(K)", self.lambda_min_k, None));
        rows.push(row("lambda_max(K)", self.lambda_max_k, None));
        for (at, w) in [
            ("start", &self.frequencies_start_rad_s),
            ("end", &self.frequencies_end_rad_s),
        ] {
            for (i, w) in w.iter().enumerate() {
                rows.push(row(&format!("omega{} at {at} (rad/s)", i + 1), *w, None));
            }
        }
        rows
    }

    /// The rows as a plain-text table.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "Fingerprint: NE = {}, hub 3 {}, hub inertias [{}, {}, {}] kg m^2, M(q) at {} points of the path (q_f = 0)\n",
            self.elements_per_link,
            self.hub3,
            self.hub_inertia[0],
            self.hub_inertia[1],
            self.hub_inertia[2],
            self.path_samples
        );
        s += &format!(
            "{:<30} {:>12} {:>12} {:>9}\n",
            "quantity", "ours", "paper", "ratio"
        );
        for r in &self.rows {
            let (p, q) = match (r.paper, r.ratio) {
                (Some(p), Some(q)) => (sig(p), format!("{q:.4}")),
                _ => ("-".into(), "-".into()),
            };
            s += &format!(
                "{:<30} {:>12} {:>12} {:>9}\n",
                r.quantity,
                sig(r.ours),
                p,
                q
            );
        }
        s
    }
}

/// Five significant figures, in exponent form outside [0.01, 1e5).
pub fn sig(v: f64) -> String {
    if v != 0.0 && !(0.01..1e5).contains(&v.abs()) {
        format!("{v:.4e}")
    } else {
        let digits = (4 - v.abs().log10().floor().max(0.0) as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

struct Measured {
    lambda_l: f64,
    lambda_u: f64,
    lambda_k: (f64, f64),
    alpha0: f64,
    alpha2_coupling: f64,
    frequencies: (Vec<f64>, Vec<f64>),
}

fn measure<const NE: usize, const D: usize, const N: usize>(
    arm: &ArmParams,
    helix: &Helix,
    samples: usize,
) -> Result<Measured> {
    let flex = FlexArm::<NE, D, N>::new(*arm).context("arm parameters")?;
    let (ms, ks) = CASE3_SCALES;
    let model = FlexArm::<NE, D, N>::new(arm.scaled(ms, ks)).context("case 3's model")?;
    let k = flex.stiffness_matrix();
    let dk = model.stiffness_matrix() - k;
    let eig_k = symmetric_eigenvalues(&k);
    let mut out = Measured {
        lambda_l: f64::INFINITY,
        lambda_u: 0.0,
        lambda_k: (eig_k[0], eig_k[N - 1]),
        alpha0: 0.0,
        alpha2_coupling: 0.0,
        frequencies: (Vec::new(), Vec::new()),
    };
    let duration = helix.config().duration;
    let at = |t: f64| -> Result<SVector<f64, D>> {
        let r = helix.at(t).context("the helix has no inverse kinematics")?;
        let mut q = SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from(&r.q);
        Ok(q)
    };
    for i in 0..=samples {
        let t = duration * i as f64 / samples as f64;
        let q = at(t)?;
        let m = flex.mass_matrix(&q);
        let eig = symmetric_eigenvalues(&m);
        if eig[0] <= 0.0 {
            bail!(
                "M(q) is not positive definite at t = {t:.3} s (smallest eigenvalue {:e})",
                eig[0]
            );
        }
        out.lambda_l = out.lambda_l.min(1.0 / eig[D - 1]);
        out.lambda_u = out.lambda_u.max(1.0 / eig[0]);
        let mu = generalized_frequencies(m, model.mass_matrix(&q))
            .context("M̂ is not positive definite")?;
        for w in mu.iter() {
            out.alpha0 = out.alpha0.max((1.0 - w * w).abs());
        }
        let mff: SMatrix<f64, N, N> = m.fixed_view::<N, N>(3, 3).into_owned();
        let mrf: SMatrix<f64, N, 3> = m.fixed_view::<N, 3>(3, 0).into_owned();
        let solved = Cholesky::new(mff)
            .context("M_ff is not positive definite")?
            .solve(&dk);
        let b: SMatrix<f64, 3, N> = mrf.transpose() * solved;
        let bbt: Matrix3<f64> = b * b.transpose();
        out.alpha2_coupling = out
            .alpha2_coupling
            .max(symmetric_eigenvalues(&bbt)[2].max(0.0).sqrt());
    }
    let lowest = |q: SVector<f64, D>| -> Result<Vec<f64>> {
        let w = flex
            .natural_frequencies(&q)
            .context("M_ff is not positive definite")?;
        Ok(w.iter().take(FREQUENCIES.min(N)).copied().collect())
    };
    out.frequencies = (lowest(at(0.0)?)?, lowest(at(duration)?)?);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case1_with(extra: &str) -> Scenario {
        let text = crate::scenario::PRESETS[0].1;
        Scenario::from_toml(&format!("{text}\n{extra}"), "t").unwrap()
    }

    #[test]
    fn the_helix_and_the_bounds_of_table1s_arm() {
        let f = Fingerprint::of_scenario(&case1_with(""), Some(2), 50).unwrap();
        // The design notes' reconstruction of the helix: 580.39, 102.88,
        // 282.87 deg/s (the paper's 580.23, 102.89, 281.92).
        for (v, want) in f.v_i_deg_s.iter().zip([580.39, 102.88, 282.87]) {
            assert!((v - want).abs() < 0.01, "{v} vs {want}");
        }
        // Uniform mass scaling: M̂ = 0.75 M exactly, so alpha0 = 0.25.
        assert!((f.alpha0_case3 - 0.25).abs() < 1e-9, "{}", f.alpha0_case3);
        // 1/lambda_l is the largest eigenvalue of M: at least the hubs'
        // 3.275 kg m^2 (Cauchy interlacing with M's diagonal).
        assert!(1.0 / f.lambda_l >= 3.275);
        assert!(f.lambda_u > 1e3 && f.lambda_min_k > 0.0);
        assert_eq!(f.frequencies_start_rad_s.len(), FREQUENCIES);
        assert!(f.rows.iter().any(|r| r.quantity.starts_with("lambda_u")));
    }

    #[test]
    fn lighter_hubs_raise_lambda_l_and_zero_hubs_stay_well_posed() {
        let table1 = Fingerprint::of_scenario(&case1_with(""), Some(2), 20).unwrap();
        let zero = case1_with("[arm]\nhub_inertia = [0.0, 0.0, 0.0]\n");
        let zero = Fingerprint::of_scenario(&zero, Some(2), 20).unwrap();
        // 1 / lambda_max(M) = 0.26 with Table 1's hubs, 0.98 with none.
        assert!(zero.lambda_l > 3.0 * table1.lambda_l);
        assert!(zero.lambda_u.is_finite() && zero.lambda_u >= table1.lambda_u);
        // K does not depend on the hubs.
        assert_eq!(zero.lambda_min_k, table1.lambda_min_k);
    }
}
