//! Rigid limit of the flexible arm against an independent closed form.
//!
//! With every flexible coordinate and rate at zero, the joint block of the
//! finite-element model (`M[0..3, 0..3]`, `h[0..3]`, `c[0..3]`) must be the
//! rigid 3R elbow arm. This file derives that rigid arm by hand and never calls
//! into `flexloop-model` to build it (it only reads the `ArmParams` numbers):
//!
//! * Kinetic energy. In cylindrical coordinates about z0 (radius r, azimuth
//!   q1, height z) a point moves with |v|^2 = r'^2 + z'^2 + r^2 q1'^2. Link 2
//!   has r = s c2, z = a1 + s s2; link 3 has r = a2 c2 + s c23,
//!   z = a1 + a2 s2 + s s23; the payload is link 3's point at s = a3. Both
//!   links are uniform rods of point masses, so the arc-length integrals are
//!   polynomials done in closed form. The hubs add I_h1 q1'^2 + I_h2 q2'^2 +
//!   I_h3 (q2' + q3')^2 (over 2), and link 1, on the z0 axis, adds nothing.
//!   The result is M(q) written out in cos/sin ([`Reference::mass`]).
//! * h(q, q') from the Christoffel symbols of the first kind of that M, with
//!   its partial derivatives written out analytically
//!   ([`Reference::mass_partials`]).
//! * c(q) = dV/dq, the analytic gradient of the gravity potential.
//!
//! The reference is pinned on its own before it judges the model: hand-worked
//! values at two configurations, symmetric positive-definiteness, finite
//! differences of its own M and V (for the partials, for h through Lagrange's
//! equations, and for c), and an exact Gauss quadrature of J^T J over the
//! links' points (for M). The model is then compared at 200 pseudo-random
//! joint states plus a few special ones, for NE = 1, 2 and 4, with Table 1 and
//! with a lopsided parameter set in which every mass, length and inertia
//! differs, so that swapped links or hubs cannot cancel out.

use core::f64::consts::{FRAC_PI_2, PI};

use flexloop_model::{ArmNe1, ArmNe2, ArmNe4, ArmParams};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Allowed disagreement, relative to the largest entry of each quantity.
const TOL: f64 = 1e-9;

/// The rigid arm, in the symbols of the derivation.
struct Reference {
    a1: f64,
    a2: f64,
    a3: f64,
    /// rho A of link 2 and of link 3.
    rho2: f64,
    rho3: f64,
    /// Payload at the tip of link 3.
    mp: f64,
    ih: [f64; 3],
    g: f64,
    /// Mass of link 1: only a constant in V, kept to show it drops out.
    m1: f64,
}

/// The three constants of the in-plane (joints 2 and 3) inertia.
struct PlaneInertia {
    /// About joint 2 of what turns with q2' alone (link 3 lumped at joint 3).
    a: f64,
    /// About joint 3 of what turns with q2' + q3' (link 3, payload, hub 3).
    b: f64,
    /// Coupling, multiplying cos q3.
    c: f64,
}

impl Reference {
    fn from_params(p: &ArmParams) -> Self {
        Self {
            a1: p.lengths[0],
            a2: p.lengths[1],
            a3: p.lengths[2],
            rho2: p.rho_a[0],
            rho3: p.rho_a[1],
            mp: p.payload_mass,
            ih: p.hub_inertia,
            g: p.gravity,
            m1: p.link1_mass,
        }
    }

    fn plane(&self) -> PlaneInertia {
        let (a2, a3, r2, r3, mp) = (self.a2, self.a3, self.rho2, self.rho3, self.mp);
        PlaneInertia {
            a: self.ih[1] + r2 * a2.powi(3) / 3.0 + r3 * a2 * a2 * a3 + mp * a2 * a2,
            b: self.ih[2] + r3 * a3.powi(3) / 3.0 + mp * a3 * a3,
            c: r3 * a2 * a3 * a3 / 2.0 + mp * a2 * a3,
        }
    }

    /// M11 = I_h1 + integral of rho r^2 + m_p r_tip^2 (the links' moment of
    /// inertia about z0).
    fn m11(&self, q: &Vector3<f64>) -> f64 {
        let (a2, a3, r2, r3, mp) = (self.a2, self.a3, self.rho2, self.rho3, self.mp);
        let c2 = q[1].cos();
        let c23 = (q[1] + q[2]).cos();
        self.ih[0]
            + r2 * a2.powi(3) / 3.0 * c2 * c2
            + r3 * (a2 * a2 * a3 * c2 * c2 + a2 * a3 * a3 * c2 * c23 + a3.powi(3) / 3.0 * c23 * c23)
            + mp * (a2 * c2 + a3 * c23).powi(2)
    }

    fn mass(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        let PlaneInertia { a, b, c } = self.plane();
        let c3 = q[2].cos();
        // Azimuth does not couple to the in-plane joints: r'^2 + z'^2 has no
        // q1' and r^2 q1'^2 no q2', q3'.
        Matrix3::new(
            self.m11(q),
            0.0,
            0.0,
            0.0,
            a + b + 2.0 * c * c3,
            b + c * c3,
            0.0,
            b + c * c3,
            b,
        )
    }

    /// dM/dq_k for k = 1, 2, 3, differentiated by hand.
    fn mass_partials(&self, q: &Vector3<f64>) -> [Matrix3<f64>; 3] {
        let (a2, a3, r2, r3, mp) = (self.a2, self.a3, self.rho2, self.rho3, self.mp);
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let s3 = q[2].sin();
        let s223 = (2.0 * q[1] + q[2]).sin(); // = s2 c23 + c2 s23
        let r_tip = a2 * c2 + a3 * c23;
        let dm11_dq2 = -2.0 * r2 * a2.powi(3) / 3.0 * c2 * s2
            + r3 * (-2.0 * a2 * a2 * a3 * c2 * s2
                - a2 * a3 * a3 * s223
                - 2.0 * a3.powi(3) / 3.0 * c23 * s23)
            - 2.0 * mp * r_tip * (a2 * s2 + a3 * s23);
        let dm11_dq3 = r3 * (-a2 * a3 * a3 * c2 * s23 - 2.0 * a3.powi(3) / 3.0 * c23 * s23)
            - 2.0 * mp * r_tip * a3 * s23;
        let cs3 = self.plane().c * s3;
        let mut d2 = Matrix3::zeros();
        d2[(0, 0)] = dm11_dq2;
        let mut d3 = Matrix3::zeros();
        d3[(0, 0)] = dm11_dq3;
        d3[(1, 1)] = -2.0 * cs3;
        d3[(1, 2)] = -cs3;
        d3[(2, 1)] = -cs3;
        // M does not depend on q1 (the arm is symmetric about z0).
        [Matrix3::zeros(), d2, d3]
    }

    /// Christoffel symbols of the first kind,
    /// gamma[i][j][k] = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2.
    fn christoffel(&self, q: &Vector3<f64>) -> [[[f64; 3]; 3]; 3] {
        let dm = self.mass_partials(q);
        let mut gamma = [[[0.0; 3]; 3]; 3];
        for (i, gi) in gamma.iter_mut().enumerate() {
            for (j, gij) in gi.iter_mut().enumerate() {
                for (k, gijk) in gij.iter_mut().enumerate() {
                    *gijk = 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]);
                }
            }
        }
        gamma
    }

    /// h_i = sum_jk gamma_ijk q'_j q'_k.
    fn coriolis(&self, q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
        let gamma = self.christoffel(q);
        Vector3::from_fn(|i, _| {
            let mut hi = 0.0;
            for j in 0..3 {
                for k in 0..3 {
                    hi += gamma[i][j][k] * qd[j] * qd[k];
                }
            }
            hi
        })
    }

    /// Gravity potential. Link 1's centre of mass is put at a1 / 2; any height
    /// would do, as it is a constant.
    fn potential(&self, q: &Vector3<f64>) -> f64 {
        let (a1, a2, a3) = (self.a1, self.a2, self.a3);
        let s2 = q[1].sin();
        let s23 = (q[1] + q[2]).sin();
        self.g
            * (self.m1 * a1 / 2.0
                + self.rho2 * (a1 * a2 + a2 * a2 / 2.0 * s2)
                + self.rho3 * (a3 * (a1 + a2 * s2) + a3 * a3 / 2.0 * s23)
                + self.mp * (a1 + a2 * s2 + a3 * s23))
    }

    /// c = dV/dq, differentiated by hand.
    fn gravity(&self, q: &Vector3<f64>) -> Vector3<f64> {
        let (a2, a3) = (self.a2, self.a3);
        let c2 = q[1].cos();
        let c23 = (q[1] + q[2]).cos();
        let c3_arm = self.rho3 * a3 * a3 / 2.0 * c23 + self.mp * a3 * c23;
        Vector3::new(
            0.0,
            self.g
                * (self.rho2 * a2 * a2 / 2.0 * c2
                    + self.rho3 * a3 * a2 * c2
                    + self.mp * a2 * c2
                    + c3_arm),
            self.g * c3_arm,
        )
    }

    /// Inertia of links 2, 3 and the payload about z0 with the arm stretched
    /// out: the natural scale of the Christoffel symbols.
    fn inertia_scale(&self) -> f64 {
        self.m11(&Vector3::zeros()) - self.ih[0]
    }

    /// Largest |c_2| over all configurations (arm straight and horizontal):
    /// the natural scale for gravity torques, used where c happens to vanish.
    fn gravity_scale(&self) -> f64 {
        let (a2, a3) = (self.a2, self.a3);
        self.g
            * (self.rho2 * a2 * a2 / 2.0 + self.rho3 * a3 * (a2 + a3 / 2.0) + self.mp * (a2 + a3))
    }
}

/// Deterministic xorshift64* so the states are the same on every run.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 53) as f64
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// 200 pseudo-random joint states, plus special ones where terms vanish or the
/// arm folds: straight up, elbow at a right angle, folded back, qd = 0.
fn joint_states() -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut states = vec![
        (Vector3::zeros(), Vector3::zeros()),
        (Vector3::zeros(), Vector3::new(1.0, -2.0, 3.0)),
        (
            Vector3::new(0.0, FRAC_PI_2, 0.0),
            Vector3::new(2.0, 1.0, -1.0),
        ),
        (
            Vector3::new(0.3, FRAC_PI_2, -FRAC_PI_2),
            Vector3::new(-1.5, 0.5, 2.5),
        ),
        (
            Vector3::new(1.0, -FRAC_PI_2, PI),
            Vector3::new(0.7, -3.0, 1.1),
        ),
        (Vector3::new(-2.0, 0.4, PI), Vector3::new(3.0, 3.0, -3.0)),
    ];
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for _ in 0..200 {
        let q = Vector3::from_fn(|_, _| rng.uniform(-PI, PI));
        let qd = Vector3::from_fn(|_, _| rng.uniform(-4.0, 4.0));
        states.push((q, qd));
    }
    states
}

/// A parameter set in which the two links, the three hubs and everything else
/// differ, so a swapped rho_a, length or hub inertia shows up. Hub inertias are
/// small so that the links' own inertia dominates M.
fn lopsided() -> ArmParams {
    let mut p = ArmParams::table1();
    p.link1_mass = 7.5;
    p.rho_a = [0.52, 0.19];
    p.payload_mass = 0.37;
    p.lengths = [0.31, 0.83, 0.57];
    p.hub_inertia = [0.05, 0.21, 0.08];
    p.ei = [900.0, 410.0];
    p.gravity = 3.7;
    p
}

/// Builds a fresh parameter set (so `ArmParams` need not be `Clone`).
type MakeParams = fn() -> ArmParams;

const PARAMETER_SETS: [(&str, MakeParams); 2] =
    [("table1", ArmParams::table1), ("lopsided", lopsided)];

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
}

// ---------------------------------------------------------------------------
// The reference on its own.

#[test]
fn table1_parameters_are_the_papers() {
    let p = ArmParams::table1();
    let got = [
        p.link1_mass,
        p.rho_a[0],
        p.rho_a[1],
        p.payload_mass,
        p.lengths[0],
        p.lengths[1],
        p.lengths[2],
        p.hub_inertia[0],
        p.hub_inertia[1],
        p.hub_inertia[2],
        p.ei[0],
        p.ei[1],
        p.gravity,
    ];
    let paper = [
        3.66, 0.331, 0.331, 0.1, 0.12, 1.0, 1.0, 0.4, 3.275, 3.275, 1165.4916, 1165.4916, 9.81,
    ];
    for (i, (g, w)) in got.iter().zip(paper).enumerate() {
        assert!(close(*g, w, 1e-12), "Table 1 entry {i}: {g} != {w}");
    }
}

/// Hand-worked with Table 1 (rho A = 0.331, m_p = 0.1, a2 = a3 = 1,
/// I_h = 0.4, 3.275, 3.275, g = 9.81).
#[test]
fn reference_matches_hand_worked_values() {
    let r = Reference::from_params(&ArmParams::table1());
    let rho = 0.331;

    // q = 0, arm straight and horizontal along x0.
    // M11 = I_h1 + rho/3 + rho (1 + 1 + 1/3) + m_p 2^2 = 0.8 + 8 rho / 3.
    // A = 3.275 + rho/3 + rho + 0.1, B = 3.275 + rho/3 + 0.1, C = rho/2 + 0.1.
    let q = Vector3::zeros();
    let (a, b, c) = (3.375 + 4.0 * rho / 3.0, 3.375 + rho / 3.0, rho / 2.0 + 0.1);
    assert!(close(b, 3.485_333_333_333_333, 1e-14)); // design doc's tip inertia
    let m = r.mass(&q);
    let want = Matrix3::new(
        0.8 + 8.0 * rho / 3.0,
        0.0,
        0.0,
        0.0,
        a + b + 2.0 * c,
        b + c,
        0.0,
        b + c,
        b,
    );
    assert!(close(m[(0, 0)], 1.682_666_666_666_667, 1e-14));
    assert!(close(m[(1, 1)], 7.832_666_666_666_667, 1e-14));
    assert!((m - want).abs().max() < 1e-14, "M(0) = {m}, want {want}");
    // c2 = g (rho/2 + rho (1 + 1/2) + 2 m_p) = 9.81 * 0.862; c3 = g (rho/2 + m_p).
    let cg = r.gravity(&q);
    assert!(close(cg[1], 8.456_22, 1e-13), "c2 = {}", cg[1]);
    assert!(close(cg[2], 2.604_555, 1e-13), "c3 = {}", cg[2]);
    assert_eq!(cg[0], 0.0);

    // Link 2 straight up, link 3 horizontal, spinning about z0 at 1 rad/s.
    // M11 = I_h1 + rho/3 + m_p (link 3 alone is off the axis); cos q3 = 0.
    let q = Vector3::new(0.3, FRAC_PI_2, -FRAC_PI_2);
    let m = r.mass(&q);
    assert!(close(m[(0, 0)], 0.5 + rho / 3.0, 1e-14));
    assert!(close(m[(1, 1)], a + b, 1e-14));
    assert!(close(m[(1, 2)], b, 1e-14));
    // Gravity pulls only on link 3 and the payload, with lever a3 for both
    // joints: c2 = c3 = g (rho/2 + m_p).
    let cg = r.gravity(&q);
    assert!(close(cg[1], 2.604_555, 1e-13) && close(cg[2], 2.604_555, 1e-13));
    // Centrifugal forces on link 3 and the payload point out along link 3, at
    // height a2 above joint 2: they tip link 2 outwards (towards lower q2)
    // with torque rho/2 + m_p, and pass through joint 3. h is minus the
    // generalized force, so h = (0, rho/2 + m_p, 0).
    let h = r.coriolis(&q, &Vector3::new(1.0, 0.0, 0.0));
    assert!(h[0].abs() < 1e-15 && h[2].abs() < 1e-15, "h = {h}");
    assert!(close(h[1], 0.2655, 1e-13), "h2 = {}", h[1]);
}

#[test]
fn reference_mass_is_symmetric_positive_definite() {
    for (name, params) in PARAMETER_SETS {
        let r = Reference::from_params(&params());
        for (q, _) in joint_states() {
            let m = r.mass(&q);
            assert_eq!(m, m.transpose(), "{name}: M not symmetric at q = {q}");
            // Leading principal minors.
            let minor2 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
            assert!(
                m[(0, 0)] > 0.0 && minor2 > 0.0 && m.determinant() > 0.0,
                "{name}: M not positive definite at q = {q}: {m}"
            );
            assert!(m.cholesky().is_some(), "{name}: no Cholesky at q = {q}");
        }
    }
}

/// The hand-written partials of M, and h assembled from them, against central
/// differences of the reference's own M: h_i = (dM/dt q')_i - dT/dq_i with
/// T = q'^T M q' / 2 (Lagrange's equations, without Christoffel bookkeeping).
#[test]
fn reference_derivatives_match_finite_differences() {
    let eps = 1e-6;
    for (name, params) in PARAMETER_SETS {
        let r = Reference::from_params(&params());
        for (q, qd) in joint_states() {
            let dm = r.mass_partials(&q);
            let scale = r.mass(&q).abs().max();
            for (k, dmk) in dm.iter().enumerate() {
                let e = Vector3::ith(k, eps);
                let fd = (r.mass(&(q + e)) - r.mass(&(q - e))) / (2.0 * eps);
                let err = (fd - dmk).abs().max();
                assert!(
                    err < 1e-8 * scale,
                    "{name}: dM/dq{} at q = {q}: {err:e}",
                    k + 1
                );
            }

            let mdot = (r.mass(&(q + eps * qd)) - r.mass(&(q - eps * qd))) / (2.0 * eps);
            let t = |q: Vector3<f64>| 0.5 * qd.dot(&(r.mass(&q) * qd));
            let dt_dq = Vector3::from_fn(|i, _| {
                let e = Vector3::ith(i, eps);
                (t(q + e) - t(q - e)) / (2.0 * eps)
            });
            let h_fd = mdot * qd - dt_dq;
            let h = r.coriolis(&q, &qd);
            let err = (h_fd - h).abs().max();
            assert!(
                err < 1e-7 * scale * qd.norm_squared().max(1.0),
                "{name}: h at q = {q}, qd = {qd}: {h} vs finite differences {h_fd}"
            );
            // Energy balance: q'^T (M' - 2 C) q' = 0, i.e. q'^T h = q'^T M' q' / 2.
            let power = qd.dot(&h) - 0.5 * qd.dot(&(mdot * qd));
            assert!(
                power.abs() <= 1e-7 * scale * qd.norm().powi(3),
                "{name}: q'^T h != q'^T M' q' / 2 at q = {q}, qd = {qd}: {power:e}"
            );

            let c_fd = Vector3::from_fn(|i, _| {
                let e = Vector3::ith(i, eps);
                (r.potential(&(q + e)) - r.potential(&(q - e))) / (2.0 * eps)
            });
            let err = (c_fd - r.gravity(&q)).abs().max();
            assert!(
                err < 1e-8 * r.gravity_scale(),
                "{name}: c at q = {q}: {err:e}"
            );
        }
    }
}

/// M again, from M = sum over points of m J^T J + hubs, with the points'
/// Jacobians written in Cartesian form. The integrand is quadratic in arc
/// length, so 3-point Gauss-Legendre is exact.
#[test]
fn reference_mass_matches_quadrature_of_point_jacobians() {
    let gauss = [
        (-(0.6f64).sqrt(), 5.0 / 9.0),
        (0.0, 8.0 / 9.0),
        ((0.6f64).sqrt(), 5.0 / 9.0),
    ];
    for (name, params) in PARAMETER_SETS {
        let r = Reference::from_params(&params());
        for (q, _) in joint_states() {
            let (s1, c1) = q[0].sin_cos();
            let (s2, c2) = q[1].sin_cos();
            let (s23, c23) = (q[1] + q[2]).sin_cos();
            // Columns d p / d q_j of p = (c1 rad, s1 rad, z), given the radius
            // and the in-plane partials of (rad, z).
            let jac = |rad: f64, drad: [f64; 2], dz: [f64; 2]| {
                Matrix3::new(
                    -s1 * rad,
                    c1 * drad[0],
                    c1 * drad[1],
                    c1 * rad,
                    s1 * drad[0],
                    s1 * drad[1],
                    0.0,
                    dz[0],
                    dz[1],
                )
            };
            let link2 = |s: f64| jac(s * c2, [-s * s2, 0.0], [s * c2, 0.0]);
            let link3 = |s: f64| {
                jac(
                    r.a2 * c2 + s * c23,
                    [-r.a2 * s2 - s * s23, -s * s23],
                    [r.a2 * c2 + s * c23, s * c23],
                )
            };
            let mut m = Matrix3::zeros();
            for (x, w) in gauss {
                let j = link2(r.a2 * (1.0 + x) / 2.0);
                m += r.rho2 * w * r.a2 / 2.0 * j.transpose() * j;
                let j = link3(r.a3 * (1.0 + x) / 2.0);
                m += r.rho3 * w * r.a3 / 2.0 * j.transpose() * j;
            }
            let j = link3(r.a3);
            m += r.mp * j.transpose() * j;
            let z2 = Vector3::new(0.0, 1.0, 0.0); // hub 2 turns with q2'
            let z3 = Vector3::new(0.0, 1.0, 1.0); // hub 3 with q2' + q3'
            m[(0, 0)] += r.ih[0];
            m += r.ih[1] * z2 * z2.transpose() + r.ih[2] * z3 * z3.transpose();

            let want = r.mass(&q);
            let err = (m - want).abs().max();
            assert!(
                err < 1e-13 * want.abs().max(),
                "{name}: q = {q}: {m} vs {want}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// The model against the reference.

/// The model's (M, h, c) over all D coordinates.
type Full<const D: usize> = (SMatrix<f64, D, D>, SVector<f64, D>, SVector<f64, D>);
/// Their joint (rigid) block.
type Rigid = (Matrix3<f64>, Vector3<f64>, Vector3<f64>);

/// The joint block of the model's (M, h, c) at q_f = 0, q_f' = 0.
fn model_rigid_block<const D: usize>(
    dynamics: &impl Fn(&SVector<f64, D>, &SVector<f64, D>) -> Full<D>,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
) -> Rigid {
    let mut q_full = SVector::<f64, D>::zeros();
    let mut qd_full = SVector::<f64, D>::zeros();
    q_full.fixed_rows_mut::<3>(0).copy_from(q);
    qd_full.fixed_rows_mut::<3>(0).copy_from(qd);
    let (m, h, c) = dynamics(&q_full, &qd_full);
    (
        m.fixed_view::<3, 3>(0, 0).into_owned(),
        h.fixed_rows::<3>(0).into_owned(),
        c.fixed_rows::<3>(0).into_owned(),
    )
}

/// Worst relative discrepancy of one quantity, and where it occurred.
#[derive(Default)]
struct Worst {
    rel: f64,
    at: String,
}

impl Worst {
    fn update(&mut self, rel: f64, at: impl FnOnce() -> String) {
        if rel > self.rel || self.at.is_empty() {
            self.rel = rel;
            self.at = at();
        }
    }
}

/// Compares the model's joint block with the reference at every state; panics
/// with the worst case of each quantity if any exceeds [`TOL`].
fn compare_with_reference<const D: usize>(
    ne: usize,
    name: &str,
    params: &ArmParams,
    dynamics: impl Fn(&SVector<f64, D>, &SVector<f64, D>) -> Full<D>,
) {
    let r = Reference::from_params(params);
    let (mut wm, mut wh, mut wc) = (Worst::default(), Worst::default(), Worst::default());
    let mut failures = 0;
    for (q, qd) in joint_states() {
        let (m, h, c) = model_rigid_block(&dynamics, &q, &qd);
        let (m_ref, h_ref, c_ref) = (r.mass(&q), r.coriolis(&q, &qd), r.gravity(&q));

        let rel_m = (m - m_ref).abs().max() / m_ref.abs().max();
        // h and c vanish at some states (q' = 0, arm upright), where rounding
        // alone would be a large relative error; there a thousandth of their
        // typical size (links' inertia times q'^2, peak gravity torque) is the
        // scale instead.
        let h_floor = 1e-3 * r.inertia_scale() * qd.abs().max().powi(2);
        let h_scale = h_ref.abs().max().max(h_floor);
        let rel_h = if h_scale > 0.0 {
            (h - h_ref).abs().max() / h_scale
        } else {
            h.abs().max()
        };
        let c_scale = c_ref.abs().max().max(1e-3 * r.gravity_scale());
        let rel_c = (c - c_ref).abs().max() / c_scale;

        let at = |what: &str, model: String, reference: String| {
            format!(
                "q = {:?}, qd = {:?}\n  model {what} = {model}\n  closed-form {what} = {reference}",
                q.as_slice(),
                qd.as_slice(),
            )
        };
        wm.update(rel_m, || at("M", format!("{m}"), format!("{m_ref}")));
        wh.update(rel_h, || {
            at(
                "h",
                format!("{:?}", h.as_slice()),
                format!("{:?}", h_ref.as_slice()),
            )
        });
        wc.update(rel_c, || {
            at(
                "c",
                format!("{:?}", c.as_slice()),
                format!("{:?}", c_ref.as_slice()),
            )
        });
        if rel_m > TOL || rel_h > TOL || rel_c > TOL || !(rel_m + rel_h + rel_c).is_finite() {
            failures += 1;
        }
    }
    eprintln!(
        "NE = {ne}, {name}: worst relative error M {:.2e}, h {:.2e}, c {:.2e}",
        wm.rel, wh.rel, wc.rel
    );
    assert!(
        failures == 0,
        "NE = {ne}, {name}: {failures} states disagree beyond {TOL:e}.\n\
         worst M ({:.3e}): {}\nworst h ({:.3e}): {}\nworst c ({:.3e}): {}",
        wm.rel,
        wm.at,
        wh.rel,
        wh.at,
        wc.rel,
        wc.at
    );
}

#[test]
fn rigid_limit_ne1_matches_closed_form() {
    for (name, params) in PARAMETER_SETS {
        let arm = ArmNe1::new(params()).expect("valid parameters");
        compare_with_reference(1, name, &params(), |q, qd| {
            let dy = arm.dynamics(q, qd);
            (dy.mass, dy.coriolis, dy.gravity)
        });
    }
}

#[test]
fn rigid_limit_ne2_matches_closed_form() {
    for (name, params) in PARAMETER_SETS {
        let arm = ArmNe2::new(params()).expect("valid parameters");
        compare_with_reference(2, name, &params(), |q, qd| {
            let dy = arm.dynamics(q, qd);
            (dy.mass, dy.coriolis, dy.gravity)
        });
    }
}

#[test]
fn rigid_limit_ne4_matches_closed_form() {
    for (name, params) in PARAMETER_SETS {
        let arm = ArmNe4::new(params()).expect("valid parameters");
        compare_with_reference(4, name, &params(), |q, qd| {
            let dy = arm.dynamics(q, qd);
            (dy.mass, dy.coriolis, dy.gravity)
        });
    }
}
