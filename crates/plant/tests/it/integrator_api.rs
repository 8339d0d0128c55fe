//! The integrator choice: RK4 unchanged bit for bit, generalized-α
//! reproducible bit for bit, its settings checked, `step_continuous`'s
//! contract.

use flexloop_model::ArmParams;
use flexloop_plant::{Integrator, MAX_NEWTON_ITERATIONS, Plant, PlantConfig, PlantError};
use nalgebra::{SVector, Vector3};

/// A moving, deflected start (the unit test's) and 20 periods of a held
/// torque; the bits of q and q' at the end.
fn run<const NE: usize, const D: usize, const N: usize>(plant: &mut Plant<NE, D, N>) -> Vec<u64> {
    plant.rest_at(&Vector3::new(0.0, 1.0, -2.1)).unwrap();
    let q = *plant.q();
    let mut qd = SVector::<f64, D>::zeros();
    qd[0] = 2.0;
    qd[1] = -1.0;
    qd[2] = 3.0;
    plant.set_state(&q, &qd);
    for k in 0..20 {
        let tau = [1.0, 6.0 + 0.1 * k as f64, 2.0];
        plant.step(&tau).unwrap();
    }
    plant
        .q()
        .iter()
        .chain(plant.qd().iter())
        .map(|v| v.to_bits())
        .collect()
}

/// FNV-1a over the bits.
fn fnv(bits: &[u64]) -> u64 {
    bits.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        b.to_le_bytes()
            .iter()
            .fold(h, |h, &x| (h ^ x as u64).wrapping_mul(0x0100_0000_01b3))
    })
}

/// The hash of `run` on `Plant::new` at NE = 2, recorded with the plant
/// of commit cb3e917 (before generalized-α existed).
const RK4_BEFORE: u64 = 0x7e6e_eb69_f824_3a24;

#[test]
fn rk4_is_unchanged_bit_for_bit() {
    let cfg = PlantConfig::default();
    let mut old_api = Plant::<2, 19, 16>::new(ArmParams::table1(), cfg).unwrap();
    let mut new_api =
        Plant::<2, 19, 16>::with_integrator(ArmParams::table1(), cfg, Integrator::Rk4).unwrap();
    let (a, b) = (run(&mut old_api), run(&mut new_api));
    assert_eq!(a, b);
    assert_eq!(old_api.integrator(), Integrator::Rk4);
    eprintln!("RK4 hash {:#018x}", fnv(&a));
    assert_eq!(fnv(&a), RK4_BEFORE);
}

#[test]
fn generalized_alpha_is_reproducible_bit_for_bit() {
    let cfg = PlantConfig::default();
    let ga = Integrator::generalized_alpha();
    let mut a = Plant::<2, 19, 16>::with_integrator(ArmParams::table1(), cfg, ga).unwrap();
    let mut b = Plant::<2, 19, 16>::with_integrator(ArmParams::table1(), cfg, ga).unwrap();
    assert_eq!(run(&mut a), run(&mut b));
    assert_eq!(a.integrator(), ga);
    assert_eq!(a.integrator().name(), "generalized-alpha");
    // A copy taken mid-run goes on exactly as the original.
    let mut c = a.clone();
    for _ in 0..10 {
        a.step(&[0.5, 5.0, 1.0]).unwrap();
        c.step(&[0.5, 5.0, 1.0]).unwrap();
    }
    assert_eq!(a.q(), c.q());
    assert_eq!(a.qd(), c.qd());
    assert_eq!(a.time(), c.time());
}

#[test]
fn out_of_range_settings_are_refused() {
    let cfg = PlantConfig::default();
    let make = |rho_inf, steps_per_period, newton_iterations| {
        Plant::<1, 11, 8>::with_integrator(
            ArmParams::table1(),
            cfg,
            Integrator::GeneralizedAlpha {
                rho_inf,
                steps_per_period,
                newton_iterations,
            },
        )
        .err()
    };
    assert_eq!(make(1.1, 1, 2), Some(PlantError::Timing("rho_inf")));
    assert_eq!(make(-0.1, 1, 2), Some(PlantError::Timing("rho_inf")));
    assert_eq!(make(f64::NAN, 1, 2), Some(PlantError::Timing("rho_inf")));
    assert_eq!(
        make(0.8, 0, 2),
        Some(PlantError::Timing("steps_per_period"))
    );
    assert_eq!(
        make(0.8, 1, 0),
        Some(PlantError::Timing("newton_iterations"))
    );
    assert_eq!(
        make(0.8, 1, MAX_NEWTON_ITERATIONS + 1),
        Some(PlantError::Timing("newton_iterations"))
    );
    assert_eq!(make(0.0, 3, MAX_NEWTON_ITERATIONS), None);
    assert_eq!(make(1.0, 1, 1), None);
}

#[test]
fn step_continuous_holds_the_law_over_each_implicit_step() {
    let cfg = PlantConfig::default();
    let ga = Integrator::GeneralizedAlpha {
        rho_inf: 0.8,
        steps_per_period: 2,
        newton_iterations: 2,
    };
    let mut a = Plant::<1, 11, 8>::with_integrator(ArmParams::table1(), cfg, ga).unwrap();
    a.rest_at(&Vector3::new(0.0, 0.5, -1.0)).unwrap();
    let mut b = a.clone();
    let law = |t: f64, m: &flexloop_model::Measurement<11>| [1.0 + t, 6.0 - m.q[1], 2.0 * m.qd[2]];
    let mut times = Vec::new();
    a.step_continuous(0.0, &mut |t, m| {
        times.push(t);
        law(t, m)
    })
    .unwrap();
    // The law is asked at each implicit step's start, its time and state.
    assert_eq!(times, vec![0.0, 0.5e-3]);
    // With one step per period it is `step` with the law at the period's
    // start.
    let one = Integrator::GeneralizedAlpha {
        rho_inf: 0.8,
        steps_per_period: 1,
        newton_iterations: 2,
    };
    let mut c = Plant::<1, 11, 8>::with_integrator(ArmParams::table1(), cfg, one).unwrap();
    c.rest_at(&Vector3::new(0.0, 0.5, -1.0)).unwrap();
    let mut d = c.clone();
    for k in 0..5 {
        let t0 = k as f64 * 1e-3;
        c.step_continuous(t0, &mut |t, m| law(t, m)).unwrap();
        let tau = law(t0, &d.measurement());
        d.step(&tau).unwrap();
    }
    assert_eq!(c.q(), d.q());
    assert_eq!(c.qd(), d.qd());
    // A non-finite torque from the law is refused and the state kept.
    let before = *b.q();
    assert_eq!(
        b.step_continuous(0.0, &mut |_, _| [f64::NAN, 0.0, 0.0]),
        Err(PlantError::NonFiniteTorque)
    );
    assert_eq!(*b.q(), before);
}
