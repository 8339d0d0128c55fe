//! Helpers shared by the model's integration tests.
#![allow(dead_code)]

use flexloop_model::{ArmParams, FlexArm, FlexLink};
use nalgebra::{Matrix3, SVector, Vector3};

/// A tiny deterministic generator (xorshift64*), so failures reproduce.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// A random state: joint angles anywhere, deflections up to `defl` (m or
/// rad), joint rates up to 3 rad/s, deflection rates up to `defl_rate`.
pub fn random_state<const D: usize>(
    rng: &mut Rng,
    defl: f64,
    defl_rate: f64,
) -> (SVector<f64, D>, SVector<f64, D>) {
    let mut q = SVector::<f64, D>::zeros();
    let mut qd = SVector::<f64, D>::zeros();
    for i in 0..D {
        if i < 3 {
            q[i] = rng.uniform(-3.1, 3.1);
            qd[i] = rng.uniform(-3.0, 3.0);
        } else {
            q[i] = rng.uniform(-defl, defl);
            qd[i] = rng.uniform(-defl_rate, defl_rate);
        }
    }
    (q, qd)
}

/// A deliberately lopsided parameter set, so that swapped terms show.
pub fn odd_params() -> ArmParams {
    ArmParams {
        link1_mass: 2.0,
        rho_a: [0.5, 0.21],
        payload_mass: 0.37,
        lengths: [0.2, 0.8, 1.3],
        hub_inertia: [0.7, 1.9, 0.6],
        ei: [900.0, 1500.0],
        gravity: 9.0,
        damping_beta: 0.0,
        hub3: flexloop_model::Hub3::Coupled,
    }
}

/// Gauss-Legendre, 5 points on [-1, 1] (the model uses 4: this is an
/// independent rule, exact to degree 9).
pub const GAUSS5: [(f64, f64); 5] = [
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.0, 0.568_888_888_888_888_9),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// Quadrature points (link, x, weight * rho A) over both flexible links,
/// `per` sub-intervals per link.
pub fn mass_points(p: &ArmParams, per: usize) -> Vec<(FlexLink, f64, f64)> {
    let mut pts = Vec::new();
    for (j, link) in [FlexLink::Link2, FlexLink::Link3].into_iter().enumerate() {
        let len = p.lengths[j + 1];
        let h = len / per as f64;
        for e in 0..per {
            for (xi, w) in GAUSS5 {
                pts.push((
                    link,
                    (e as f64 + 0.5 * (xi + 1.0)) * h,
                    0.5 * h * w * p.rho_a[j],
                ));
            }
        }
    }
    pts
}

/// Kinetic energy from positions alone: material-point velocities and the
/// hub rates by central differences of positions and frames along q'.
pub fn kinetic_energy_from_positions<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    q: &SVector<f64, D>,
    qd: &SVector<f64, D>,
) -> f64 {
    let p = arm.params();
    let eps = 1e-6;
    let (qp, qm) = (q + qd * eps, q - qd * eps);
    let vel = |link, x| {
        (arm.point_position(&qp, link, x) - arm.point_position(&qm, link, x)) / (2.0 * eps)
    };
    let mut t = 0.0;
    for (link, x, dm) in mass_points(p, 8 * NE) {
        t += 0.5 * dm * vel(link, x).norm_squared();
    }
    let tip = (arm.tip_position(&qp) - arm.tip_position(&qm)) / (2.0 * eps);
    t += 0.5 * p.payload_mass * tip.norm_squared();
    // Hub j turns with frame B_j: omega . z_j from R^T dR/dt.
    let spin = |link| {
        let (_, r) = arm.link_frame(q, link);
        let rd: Matrix3<f64> =
            (arm.link_frame(&qp, link).1 - arm.link_frame(&qm, link).1) / (2.0 * eps);
        let w = r.transpose() * rd; // skew: body angular velocity
        w[(1, 0)]
    };
    let h = p.hub_inertia;
    let hub3_rate = match p.hub3 {
        flexloop_model::Hub3::Coupled => spin(FlexLink::Link3),
        flexloop_model::Hub3::JointRate => qd[2],
    };
    t + 0.5 * h[0] * qd[0] * qd[0]
        + 0.5 * h[1] * spin(FlexLink::Link2).powi(2)
        + 0.5 * h[2] * hub3_rate.powi(2)
}

/// Gravity potential from positions alone.
pub fn gravity_potential_from_positions<const NE: usize, const D: usize, const N: usize>(
    arm: &FlexArm<NE, D, N>,
    q: &SVector<f64, D>,
) -> f64 {
    let p = arm.params();
    let mut z = p.link1_mass * p.lengths[0] / 2.0 + p.payload_mass * arm.tip_position(q)[2];
    for (link, x, dm) in mass_points(p, 8 * NE) {
        z += dm * arm.point_position(q, link, x)[2];
    }
    p.gravity * z
}

/// Largest |a_i - b_i| relative to the largest |b_i| (and `floor`).
pub fn rel_err<const D: usize>(a: &SVector<f64, D>, b: &SVector<f64, D>, floor: f64) -> f64 {
    (a - b).amax() / b.amax().max(floor)
}

/// z0 as a vector.
pub fn ez() -> Vector3<f64> {
    Vector3::z()
}
