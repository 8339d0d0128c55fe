//! Accuracy of the generalized-α plant against things it did not compute:
//! a finer RK4, the conservation of energy, and the linearised arm's
//! natural frequencies. The measured numbers are printed (run with
//! `--nocapture`) and recorded in docs/control.md.

use flexloop_control::{Controller, PaperCase};
use flexloop_model::{ArmParams, Hub3};
use flexloop_plant::{Integrator, Plant, PlantConfig};
use nalgebra::{DMatrix, SVector, Vector3};

/// The scenarios' plant: Table 1 with the joint-rate hub 3.
fn scenario_arm() -> ArmParams {
    let arm = PaperCase::arm();
    assert_eq!(arm.hub3, Hub3::JointRate);
    arm
}

const START: [f64; 3] = [0.0, 0.5, -1.0];

/// Joint angles and tip position after every period of paper case `case`
/// (the controller of flexloop-control at its own mesh, sampled at 1 kHz
/// with the torque held), 3 s: the helix, then stage II.
fn paper_run<const NE: usize, const D: usize, const N: usize>(
    case: PaperCase,
    mut plant: Plant<NE, D, N>,
) -> Vec<([f64; 3], Vector3<f64>)> {
    let mut ctrl = Controller::<NE, D, N>::new(case.config()).unwrap();
    plant
        .rest_at(&ctrl.trajectory().at(0.0).unwrap().q)
        .unwrap();
    let mut out = Vec::with_capacity(3000);
    for k in 0..3000 {
        let cmd = ctrl.step(k as f64 * 1e-3, &plant.measurement());
        plant.step(&cmd.torque).unwrap();
        let q = plant.q();
        out.push(([q[0], q[1], q[2]], plant.arm().tip_position(q)));
    }
    out
}

/// Largest joint-angle and tip-position differences of two runs.
fn max_diff(a: &[([f64; 3], Vector3<f64>)], b: &[([f64; 3], Vector3<f64>)]) -> (f64, f64) {
    a.iter().zip(b).fold((0.0f64, 0.0f64), |(j, t), (x, y)| {
        let dj = (0..3).map(|i| (x.0[i] - y.0[i]).abs()).fold(0.0, f64::max);
        (j.max(dj), t.max((x.1 - y.1).norm()))
    })
}

/// The paper case with the default generalized-α against RK4 with
/// `refine` times the automatic substeps: (joint error, tip error).
fn against_fine_rk4<const NE: usize, const D: usize, const N: usize>(
    case: PaperCase,
    refine: usize,
) -> (f64, f64) {
    let cfg = PlantConfig::default();
    let auto = Plant::<NE, D, N>::new(PaperCase::arm(), cfg)
        .unwrap()
        .substeps();
    let fine = Plant::<NE, D, N>::new(
        PaperCase::arm(),
        PlantConfig {
            substeps: Some(auto * refine),
            ..cfg
        },
    )
    .unwrap();
    let integrator = Integrator::generalized_alpha();
    let ga = Plant::<NE, D, N>::with_integrator(PaperCase::arm(), cfg, integrator).unwrap();
    let (j, t) = max_diff(&paper_run(case, ga), &paper_run(case, fine));
    eprintln!(
        "NE = {NE}, case {}: {integrator:?} against RK4 with {} substeps over 3 s: \
         joints {j:.2e} rad, tip {:.2e} mm",
        case.number(),
        auto * refine,
        t * 1e3
    );
    (j, t)
}

/// NE = 2, the three paper cases; the reference is RK4 with 16x the
/// automatic substeps (160 per period).
#[test]
fn paper_cases_follow_a_16x_finer_rk4_at_ne2() {
    for case in PaperCase::ALL {
        let (joint, tip) = against_fine_rk4::<2, 19, 16>(case, 16);
        // Measured up to 9.9e-6 rad and 24 um (case 3; docs/control.md).
        assert!(
            joint < 1e-4,
            "case {}: joint error {joint:e} rad",
            case.number()
        );
        assert!(tip < 1e-4, "case {}: tip error {tip:e} m", case.number());
    }
}

/// NE = 4, case 3 (the largest errors at NE = 2); the reference is RK4
/// with 2x the automatic substeps (84 per period, ~4 s of CPU per
/// simulated second). RK4 at the automatic 42 differs from it by
/// 1.5e-12 rad in a 3 s joint move, so its own error is far below what is
/// measured here.
#[test]
fn paper_case3_follows_a_finer_rk4_at_ne4() {
    let case = PaperCase::MassLowStiffHighRobust;
    let (joint, tip) = against_fine_rk4::<4, 35, 32>(case, 2);
    assert!(joint < 1e-4, "joint error {joint:e} rad");
    assert!(tip < 1e-4, "tip error {tip:e} m");
}

/// Largest |E(t) - E(0)| over 1 s of free motion (no torque, gravity on,
/// no material damping) from the links' static deflection with the joints
/// set moving, relative to the largest kinetic energy on the way.
fn energy_drift<const NE: usize, const D: usize, const N: usize>(
    params: ArmParams,
    integrator: Integrator,
) -> f64 {
    let mut plant =
        Plant::<NE, D, N>::with_integrator(params, PlantConfig::default(), integrator).unwrap();
    plant.rest_at(&Vector3::from(START)).unwrap();
    let mut qd = SVector::<f64, D>::zeros();
    qd[0] = 2.0;
    qd[1] = -1.0;
    qd[2] = 3.0;
    let q = *plant.q();
    plant.set_state(&q, &qd);
    let e0 = plant.arm().energy(plant.q(), plant.qd()).total();
    let (mut drift, mut ke_max) = (0.0f64, 0.0f64);
    for _ in 0..1000 {
        plant.step(&[0.0; 3]).unwrap();
        let e = plant.arm().energy(plant.q(), plant.qd());
        drift = drift.max((e.total() - e0).abs());
        ke_max = ke_max.max(e.kinetic);
    }
    drift / ke_max
}

/// The scenarios' arm (joint-rate hub). With the design notes' coupled hub
/// 3 the scheme is not this well behaved: see docs/control.md.
#[test]
fn free_undamped_motion_keeps_its_energy() {
    let ga = Integrator::generalized_alpha();
    let params = scenario_arm();
    let d2 = energy_drift::<2, 19, 16>(params, ga);
    let d4 = energy_drift::<4, 35, 32>(params, ga);
    let r2 = energy_drift::<2, 19, 16>(params, Integrator::Rk4);
    eprintln!(
        "energy drift over 1 s / max kinetic energy: generalized-α NE = 2 {d2:.2e}, \
         NE = 4 {d4:.2e}; RK4 NE = 2 {r2:.2e}"
    );
    // Measured 4.5e-7 and 5.0e-7 (RK4: 1.1e-9).
    assert!(d2 < 1e-5 && d4 < 1e-5, "drift {d2:e}, {d4:e}");
}

/// The design notes' coupled hub 3, for the record (docs/control.md,
/// limits): measured 2.8e-4 at NE = 2 and 2.6e-2 at NE = 4 (RK4 7e-5 and
/// 4e-5); at NE = 8 the plant diverges.
#[test]
fn free_motion_with_the_coupled_hub_drifts_more() {
    let ga = Integrator::generalized_alpha();
    let params = ArmParams::table1();
    assert_eq!(params.hub3, Hub3::Coupled);
    let d2 = energy_drift::<2, 19, 16>(params, ga);
    let d4 = energy_drift::<4, 35, 32>(params, ga);
    let r4 = energy_drift::<4, 35, 32>(params, Integrator::Rk4);
    eprintln!(
        "coupled hub: energy drift over 1 s / max kinetic energy: generalized-α NE = 2 \
         {d2:.2e}, NE = 4 {d4:.2e}; RK4 NE = 4 {r4:.2e}"
    );
    assert!(d2 < 1e-3, "drift {d2:e}");
    assert!(d4 < 0.1, "drift {d4:e}");
}

/// Mass-normalised mode shapes (columns, ascending frequency) of the
/// linearised flexible block at q: M_ff x = omega^-2 K x, from nalgebra's
/// symmetric eigensolver (not the model's Jacobi).
fn mode_shapes<const NE: usize, const D: usize, const N: usize>(
    plant: &Plant<NE, D, N>,
    q: &SVector<f64, D>,
) -> (Vec<f64>, DMatrix<f64>, DMatrix<f64>) {
    let m = plant.arm().mass_matrix(q);
    let mff = DMatrix::from_fn(N, N, |i, j| m[(i + 3, j + 3)]);
    let k = plant.arm().stiffness_matrix();
    let k = DMatrix::from_fn(N, N, |i, j| k[(i, j)]);
    let l = mff.clone().cholesky().unwrap().l();
    let li = l.clone().try_inverse().unwrap();
    let a = &li * &k * li.transpose();
    let eig = nalgebra::SymmetricEigen::new((a.clone() + a.transpose()) * 0.5);
    let mut order: Vec<usize> = (0..N).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let omega = order.iter().map(|&i| eig.eigenvalues[i].sqrt()).collect();
    let x = DMatrix::from_fn(N, N, |r, c| {
        (li.transpose() * eig.eigenvectors.column(order[c]))[r]
    });
    (omega, x, mff)
}

/// The joints locked by hub inertias of 1e6 kg m^2 (joint-rate hub 3, so
/// that the flexible block's inertia is the arm's), no gravity: the arm
/// vibrates about q_f = 0 in the joints-held modes of paper eq. 10.
fn locked_plant<const NE: usize, const D: usize, const N: usize>() -> Plant<NE, D, N> {
    let params = ArmParams {
        hub_inertia: [1e6; 3],
        gravity: 0.0,
        ..scenario_arm()
    };
    Plant::with_integrator(
        params,
        PlantConfig::default(),
        Integrator::generalized_alpha(),
    )
    .unwrap()
}

/// Starts the locked arm in mode `k` (largest flexible coordinate 1 um or 1 urad: linear) and
/// returns the modal coordinate and its rate after each of `steps` periods.
fn ring<const NE: usize, const D: usize, const N: usize>(
    k: usize,
    steps: usize,
) -> (f64, Vec<(f64, f64)>) {
    let mut plant = locked_plant::<NE, D, N>();
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(START));
    let (omega, x, mff) = mode_shapes(&plant, &q);
    let shape = x.column(k);
    let scale = 1e-6 / shape.amax();
    for i in 0..N {
        q[3 + i] = scale * shape[i];
    }
    plant.set_state(&q, &SVector::zeros());
    let modal = |v: &SVector<f64, D>| {
        let f = DMatrix::from_fn(N, 1, |i, _| v[3 + i]);
        (shape.transpose() * &mff * f)[(0, 0)] / scale
    };
    let mut out = vec![(modal(plant.q()), modal(plant.qd()))];
    for i in 0..steps {
        if let Err(e) = plant.step(&[0.0; 3]) {
            panic!(
                "mode {}: {e} at step {i}, q_r {:?} |q_f| {:e} |qd| {:e}",
                k + 1,
                plant.q().fixed_rows::<3>(0),
                plant.q().fixed_rows::<N>(3).amax(),
                plant.qd().amax()
            );
        }
        out.push((modal(plant.q()), modal(plant.qd())));
    }
    (omega[k], out)
}

/// The period from the zero crossings of the modal coordinate (sampled at
/// 1 ms, linear interpolation between samples).
fn period_from_crossings(eta: &[(f64, f64)]) -> f64 {
    let mut crossings = Vec::new();
    for (i, w) in eta.windows(2).enumerate() {
        let (a, b) = (w[0].0, w[1].0);
        if a != 0.0 && a.signum() != b.signum() {
            crossings.push((i as f64 + a / (a - b)) * 1e-3);
        }
    }
    let n = crossings.len();
    assert!(n >= 5, "{n} zero crossings");
    2.0 * (crossings[n - 1] - crossings[0]) / (n - 1) as f64
}

fn first_two_periods<const NE: usize, const D: usize, const N: usize>() {
    let plant = locked_plant::<NE, D, N>();
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(START));
    let model = plant.arm().natural_frequencies(&q).unwrap();
    for k in 0..2 {
        let (omega, eta) = ring::<NE, D, N>(k, 3000);
        // The model's own (Jacobi) frequency and nalgebra's agree.
        assert!((omega / model[k] - 1.0).abs() < 1e-9);
        let exact = 2.0 * core::f64::consts::PI / omega;
        let measured = period_from_crossings(&eta);
        let err = measured / exact - 1.0;
        eprintln!(
            "NE = {NE}, mode {}: omega {omega:.2} rad/s, period {:.4} ms, measured {:.4} ms \
             ({:+.2e})",
            k + 1,
            exact * 1e3,
            measured * 1e3,
            err
        );
        assert!(err.abs() < 0.01, "mode {}: period error {err:e}", k + 1);
    }
}

#[test]
fn first_two_modes_keep_their_period_at_ne2() {
    first_two_periods::<2, 19, 16>();
}

#[test]
fn first_two_modes_keep_their_period_at_ne4() {
    first_two_periods::<4, 35, 32>();
}

/// Spectral radius of generalized-α's amplification matrix for
/// x'' = -omega^2 x at h omega = `hw` (the linear theory, computed here
/// independently of the plant): the factor by which an undamped mode's
/// amplitude shrinks per step.
fn spectral_radius(rho: f64, hw: f64) -> f64 {
    let am = (2.0 * rho - 1.0) / (rho + 1.0);
    let af = rho / (rho + 1.0);
    let gamma = 0.5 - am + af;
    let beta = 0.25 * (gamma + 0.5) * (gamma + 0.5);
    let r = (1.0 - af) / (1.0 - am);
    let w2 = hw * hw;
    // One step (h = 1) of (x, v, a), with x''_n = -w2 x_n.
    let step = |x: f64, v: f64, a: f64| {
        let known = (-af * w2 * x - am * a) / (1.0 - am);
        let x_hat = x + v + (0.5 - beta) * a + beta * known;
        let xdd = -w2 * x_hat / (1.0 + w2 * beta * r);
        let a1 = known + r * xdd;
        (
            x_hat + beta * r * xdd,
            v + (1.0 - gamma) * a + gamma * a1,
            a1,
        )
    };
    let cols = [
        step(1.0, 0.0, 0.0),
        step(0.0, 1.0, 0.0),
        step(0.0, 0.0, 1.0),
    ];
    let m = nalgebra::Matrix3::from_fn(|i, j| match i {
        0 => cols[j].0,
        1 => cols[j].1,
        _ => cols[j].2,
    });
    m.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// The default generalized-α's rho_inf and step, s.
fn default_alpha() -> (f64, usize) {
    match Integrator::generalized_alpha() {
        Integrator::GeneralizedAlpha {
            rho_inf,
            steps_per_period,
            ..
        } => (rho_inf, steps_per_period),
        Integrator::Rk4 => unreachable!(),
    }
}

/// What the modes lose: the amplitude factor per control period (1 ms)
/// and per the mode's own period, from the decay of the modal energy over
/// up to 200 periods, against the linear theory (`spectral_radius`).
fn mode_damping<const NE: usize, const D: usize, const N: usize>() {
    let (rho, steps) = default_alpha();
    let h = 1e-3 / steps as f64;
    let locked = locked_plant::<NE, D, N>();
    let mut q = SVector::<f64, D>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from(&Vector3::from(START));
    let omegas = locked.arm().natural_frequencies(&q).unwrap();
    for k in 0..N {
        let hw = omegas[k] * h;
        let theory = spectral_radius(rho, hw).powi(steps as i32);
        // 200 periods, or fewer where the energy would fall below 1e-3 of
        // its start (below that the other modes' leakage shows).
        let n = if theory < 1.0 {
            ((1e-3f64.ln() / (2.0 * theory.ln())) as usize).clamp(60, 200)
        } else {
            200
        };
        let (omega, eta) = ring::<NE, D, N>(k, n);
        let energy = |(x, v): (f64, f64)| 0.5 * (v * v + omega * omega * x * x);
        // Means over 20 samples (the energy of a discrete oscillation
        // wobbles within a period), from period 5 on (past the start-up of
        // the method's third, spurious root) and at the end.
        let mean = |from: usize| (from..from + 20).map(|i| energy(eta[i])).sum::<f64>() / 20.0;
        let r = (mean(n - 20) / mean(5)).powf(1.0 / (2.0 * (n as f64 - 25.0)));
        let per_own = r.powf(2.0 * core::f64::consts::PI / (omega * 1e-3));
        eprintln!(
            "NE = {NE}, mode {:2}: omega {omega:9.1} rad/s, h omega {hw:7.3}: amplitude x{r:.5} \
             per 1 ms (theory x{theory:.5}), x{per_own:.4} per own period",
            k + 1,
        );
        assert!(
            (r - theory).abs() < 2e-3,
            "mode {}: x{r} against x{theory}",
            k + 1
        );
    }
    // The stiffest modes approach rho_inf per step.
    let limit = spectral_radius(rho, 1e5);
    assert!(
        (limit - rho).abs() < 1e-3,
        "x{limit} per step at h omega = 1e5"
    );
}

#[test]
fn element_modes_lose_what_the_linear_theory_says() {
    mode_damping::<2, 19, 16>();
    mode_damping::<4, 35, 32>();
}
