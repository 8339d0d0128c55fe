//! The flexible arm: kinematics with deformation, and the Lagrangian
//! dynamics M(q) q'' + h(q, q') + c(q) + [0; K q_f] = [Gamma; 0].
//!
//! # How the terms are formed
//! Each flexible link j is a floating frame B_j (origin o_j, rotation R_j)
//! plus its deflection p(x) = (x, v(x), w(x)). With the frame's body-frame
//! velocity u_j and angular velocity Omega_j, a material point moves with
//! v = u + Omega x p + p', and accelerates with
//! a = (u' + Omega x u) + Omega' x p + Omega x (Omega x p) + 2 Omega x p' + p''.
//! The generalized inertia force of a point is (dv/dq')^T a (Kane's form of
//! Lagrange's equations, exact for these holonomic coordinates). Because R_j
//! does not depend on x, the integrals over a link reduce to a handful of
//! constant shape integrals ([`LinkInertia`]) contracted with q_f and q_f':
//! first and second moments, int N dm, int x N dm, and the element mass
//! matrices. Nothing is linearised: the frames use the exact rotations
//! Rz(v') Ry(-w'), and every quadratic term in q_f is kept. The cost is
//! O(NE) for the integrals plus O(NE^2) for filling M.

use crate::beam::{LinkInertia, dof_index};
use crate::params::{ArmParams, Hub3, ParamError};
use crate::real::Real;
use crate::rigid::{ElbowBranch, IkError, RigidArm};
// libm-backed float functions in no_std (shadowed by std's in unit tests).
#[allow(unused_imports)]
use nalgebra::ComplexField;
use nalgebra::{ArrayStorage, Cholesky, Matrix3, SMatrix, SVector, Vector3};

type V3<T = f64> = Vector3<T>;
type M3<T = f64> = Matrix3<T>;

/// M(q), h(q, q') and c(q) at one state, in the scalar `T` (f64 or f32).
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics<const D: usize, T: Real = f64> {
    /// Generalized mass matrix M(q), symmetric positive definite.
    pub mass: SMatrix<T, D, D>,
    /// Coriolis and centrifugal vector h(q, q'), with every rigid/flexible
    /// coupling.
    pub coriolis: SVector<T, D>,
    /// Gravity vector c(q) = dV_g/dq.
    pub gravity: SVector<T, D>,
}

impl<const D: usize, T: Real> Dynamics<D, T> {
    /// All zeros; a buffer for [`FlexArm::dynamics_into`].
    pub fn zeros() -> Self {
        Self {
            mass: SMatrix::zeros(),
            coriolis: SVector::zeros(),
            gravity: SVector::zeros(),
        }
    }
}

/// Kinetic, elastic and gravitational energy at one state, J.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Energy {
    /// (1/2) q'^T M q'.
    pub kinetic: f64,
    /// (1/2) q_f^T K q_f.
    pub elastic: f64,
    /// Gravity potential, zero at z = 0 of the base.
    pub gravity: f64,
}

impl Energy {
    /// The sum of the three.
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity
    }
}

/// One of the two flexible links.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlexLink {
    /// Link 2, the upper arm, from joint 2 to joint 3.
    Link2,
    /// Link 3, the forearm, from joint 3 to the payload.
    Link3,
}

/// The 3R elbow arm with flexible links 2 and 3, NE Hermite elements each.
///
/// `D = 3 + 8 NE` generalized coordinates, `N = 8 NE` of them flexible; the
/// aliases [`ArmNe1`], [`ArmNe2`], [`ArmNe4`], [`ArmNe8`] fix all three.
/// Coordinate order: q1, q2, q3, then link 2 nodes 1..NE (v, v', w, w'),
/// then link 3 nodes 1..NE.
///
/// `T` is the scalar of the per-state evaluation (M, h, c, K q, the
/// kinematics): `f64` by default, `f32` for a single-precision FPU
/// ([`Real`]). Construction computes in f64 and rounds once; the methods
/// that solve or iterate (static deflection, frequencies, energy, the
/// point and frame queries) are f64's alone.
#[derive(Debug, Clone, PartialEq)]
pub struct FlexArm<const NE: usize, const D: usize, const N: usize, T: Real = f64> {
    params: ArmParams,
    rigid: RigidArm,
    links: [LinkInertia<NE, T>; 2],
    /// The constant part of M: the hub inertias on the joint diagonal and
    /// the links' assembled element mass matrices (int N N^T dm) on the
    /// flexible block. `dynamics_into` starts from a copy of it and adds
    /// only the configuration-dependent frame terms.
    mass_const: SMatrix<T, D, D>,
}

/// An R x C matrix of zeros, built without nalgebra's element-by-element
/// iterator (a `fill(0.0)` of a 19 x 19 matrix cost ~1400 instructions
/// through it).
#[inline]
fn zeros<T: Real, const R: usize, const C: usize>() -> SMatrix<T, R, C> {
    SMatrix::from_data(ArrayStorage([[T::zero(); R]; C]))
}

/// The arm with one element per link (D = 11).
pub type ArmNe1 = FlexArm<1, 11, 8>;
/// The arm with two elements per link (D = 19).
pub type ArmNe2 = FlexArm<2, 19, 16>;
/// The arm with four elements per link (D = 35).
pub type ArmNe4 = FlexArm<4, 35, 32>;
/// The arm with eight elements per link (D = 67).
pub type ArmNe8 = FlexArm<8, 67, 64>;

/// Frame kinematics of one configuration.
struct Frames<T: Real> {
    s2: T,
    c2: T,
    r2: M3<T>,
    r3: M3<T>,
    /// A = Rz(v2') Ry(-w2') Rz(q3): frame 3 relative to frame 2.
    a: M3<T>,
    o3: V3<T>,
    /// o3 - o2 in frame 2: (a2, v2(a2), w2(a2)).
    e: V3<T>,
    /// R2^T z0: frame 2's angular velocity per unit q1' (and the direction
    /// of gravity in frame 2).
    om2_q1: V3<T>,
    /// Frame 3's body (u, Omega) per unit rate of each coordinate in `idx3`.
    cols3: [(V3<T>, V3<T>); 7],
    idx3: [usize; 7],
    /// Payload position in frame 3.
    pt: V3<T>,
}

/// Configuration-dependent integrals of one link: int p dm, int p p^T dm,
/// int p' dm, int p p'^T dm (frame components).
struct LinkState<T: Real> {
    s1: V3<T>,
    p2: M3<T>,
    s1d: V3<T>,
    p2d: M3<T>,
}

fn ey<T: Real>() -> V3<T> {
    V3::y()
}

fn ez<T: Real>() -> V3<T> {
    V3::z()
}

fn rot_z<T: Real>(t: T) -> M3<T> {
    let (s, c) = t.sin_cos();
    let (o, i) = (T::zero(), T::one());
    M3::new(c, -s, o, s, c, o, o, o, i)
}

fn rot_y<T: Real>(t: T) -> M3<T> {
    let (s, c) = t.sin_cos();
    let (o, i) = (T::zero(), T::one());
    M3::new(c, o, s, o, i, o, -s, o, c)
}

impl<const NE: usize, const D: usize, const N: usize, T: Real> FlexArm<NE, D, N, T> {
    /// Compile-time check that the three sizes agree.
    const SIZES_AGREE: () = assert!(NE >= 1 && N == 8 * NE && D == 3 + N);
    /// First coordinate of link 2's and link 3's flexible block.
    const OFF: [usize; 2] = [3, 3 + 4 * NE];
    /// Index of the tip node's v coordinate of link 2 and link 3.
    const TIP: [usize; 2] = [3 + 4 * (NE - 1), 3 + 8 * NE - 4];

    /// Number of elements per link.
    pub const ELEMENTS: usize = NE;

    /// The parameters the arm was built from.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// The rigid arm with the same link lengths.
    pub fn rigid(&self) -> &RigidArm {
        &self.rigid
    }

    /// Shape integrals of link 2 (index 0) and link 3 (index 1, payload
    /// included).
    pub fn link_inertia(&self) -> &[LinkInertia<NE, T>; 2] {
        &self.links
    }

    fn frames(&self, q: &SVector<T, D>) -> Frames<T> {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        // R2 = Rz(q1) Rx(pi/2) Rz(q2): columns x2, y2, z2.
        let r2 = M3::new(
            c1 * c2,
            -c1 * s2,
            s1,
            s1 * c2,
            -s1 * s2,
            -c1,
            s2,
            c2,
            T::zero(),
        );
        let t2 = Self::TIP[0];
        let e = V3::new(T::of(self.rigid.a2), q[t2], q[t2 + 2]);
        let c = rot_z(q[2]);
        let b2 = rot_y(-q[t2 + 3]) * c;
        let a = rot_z(q[t2 + 1]) * b2;
        let at = a.transpose();
        let om2_q1 = V3::new(s2, c2, T::zero());
        let zero = V3::zeros();
        let (ey, ez) = (ey::<T>(), ez::<T>());
        let cols3 = [
            (at * om2_q1.cross(&e), at * om2_q1),
            (at * ez.cross(&e), at * ez),
            (zero, ez),
            (at * ey, zero),
            (zero, b2.transpose() * ez),
            (at * ez, zero),
            (zero, -(c.transpose() * ey)),
        ];
        let t3 = Self::TIP[1];
        Frames {
            s2,
            c2,
            r2,
            r3: r2 * a,
            a,
            o3: V3::new(T::zero(), T::zero(), T::of(self.rigid.a1)) + r2 * e,
            e,
            om2_q1,
            cols3,
            idx3: [0, 1, 2, t2, t2 + 1, t2 + 2, t2 + 3],
            pt: V3::new(T::of(self.rigid.a3), q[t3], q[t3 + 2]),
        }
    }

    /// M, h and c at (q, q').
    pub fn dynamics(&self, q: &SVector<T, D>, qd: &SVector<T, D>) -> Dynamics<D, T> {
        let mut out = Dynamics::zeros();
        self.dynamics_into(q, qd, &mut out);
        out
    }

    /// M, h and c at (q, q'), written into `out` (no allocation, constant
    /// work).
    pub fn dynamics_into(&self, q: &SVector<T, D>, qd: &SVector<T, D>, out: &mut Dynamics<D, T>) {
        let f = self.frames(q);
        let (qs, qds) = (q.as_slice(), qd.as_slice());
        let mut mq = zeros::<T, D, 1>();
        let mut mqd = zeros::<T, D, 1>();
        for (link, &off) in self.links.iter().zip(Self::OFF.iter()) {
            link.add_mass_times_pair(qs, qds, off, mq.as_mut_slice(), mqd.as_mut_slice());
        }
        let (mq, mqd) = (mq.as_slice(), mqd.as_slice());
        let st = [
            link_state(&self.links[0], qs, qds, mq, mqd, Self::OFF[0]),
            link_state(&self.links[1], qs, qds, mq, mqd, Self::OFF[1]),
        ];
        let ez = ez::<T>();
        let cols2 = [(V3::zeros(), f.om2_q1), (V3::zeros(), ez)];
        let idx2 = [0, 1];
        // Hub 3 as a rigid body turning with frame 3 (JointRate: a constant
        // inertia on q3 alone, in `mass_const`).
        let hub3 = match self.params.hub3 {
            Hub3::Coupled => T::of(self.params.hub_inertia[2]),
            Hub3::JointRate => T::zero(),
        };

        // Mass matrix: the constant part, then the frame terms.
        out.mass = self.mass_const;
        self.add_link_mass(0, &st[0], T::zero(), &cols2, &idx2, mq, &mut out.mass);
        self.add_link_mass(1, &st[1], hub3, &f.cols3, &f.idx3, mq, &mut out.mass);

        // Velocities and velocity-product ("bias") accelerations of the
        // frames, i.e. their accelerations with q'' = 0.
        let om2 = f.om2_q1 * qd[0] + ez * qd[1];
        let beta2 = V3::new(f.c2 * qd[0] * qd[1], -f.s2 * qd[0] * qd[1], T::zero());
        let (mut u3, mut om3) = (V3::zeros(), V3::zeros());
        for ((cu, cw), &i) in f.cols3.iter().zip(f.idx3.iter()) {
            u3 += cu * qd[i];
            om3 += cw * qd[i];
        }
        let t2 = Self::TIP[0];
        let e_dot = V3::new(T::zero(), qd[t2], qd[t2 + 2]);
        let w_theta = f.cols3[4].1 * qd[t2 + 1];
        let w_phi = f.cols3[6].1 * qd[t2 + 3];
        let w_q3 = ez * qd[2];
        // omega_A: angular velocity of frame 3 relative to frame 2, in frame 3.
        let om_a = w_theta + w_phi + w_q3;
        let om_a_dot = -(w_phi + w_q3).cross(&w_theta) - w_q3.cross(&w_phi);
        let at = f.a.transpose();
        let beta3 = at * beta2 - om_a.cross(&(at * om2)) + om_a_dot;
        let u3_dot = -om_a.cross(&u3) + at * (beta2.cross(&f.e) + om2.cross(&e_dot));
        let alpha3 = u3_dot + om3.cross(&u3);

        out.coriolis = zeros();
        let h = out.coriolis.as_mut_slice();
        let (fo, mo) = field_force(
            &self.links[0],
            &st[0],
            &V3::zeros(),
            &beta2,
            &om2,
            mq,
            mqd,
            Self::OFF[0],
            h,
        );
        project(&cols2, &idx2, &fo, &mo, h);
        let (fo, mut mo) = field_force(
            &self.links[1],
            &st[1],
            &alpha3,
            &beta3,
            &om3,
            mq,
            mqd,
            Self::OFF[1],
            h,
        );
        // Hub 3: a rigid body with inertia diag(0, 0, I_h3) in frame 3.
        mo += ez * (hub3 * beta3[2]) + om3.cross(&(ez * (hub3 * om3[2])));
        project(&f.cols3, &f.idx3, &fo, &mo, h);

        // Gravity: the same projection of a uniform field g z0 (Omega = 0).
        out.gravity = zeros();
        let c = out.gravity.as_mut_slice();
        let g = T::of(self.params.gravity);
        let ag2 = f.om2_q1 * g;
        let (fo, mo) = gravity_force(&self.links[0], &st[0], &ag2, Self::OFF[0], c);
        project(&cols2, &idx2, &fo, &mo, c);
        let ag3 = at * ag2;
        let (fo, mo) = gravity_force(&self.links[1], &st[1], &ag3, Self::OFF[1], c);
        project(&f.cols3, &f.idx3, &fo, &mo, c);
    }

    /// Adds link `j`'s configuration-dependent kinetic-energy terms,
    /// projected through its frame columns, to `m` (its element mass
    /// matrices are in `mass_const`).
    #[allow(clippy::too_many_arguments)]
    fn add_link_mass(
        &self,
        j: usize,
        st: &LinkState<T>,
        hub: T,
        cols: &[(V3<T>, V3<T>)],
        idx: &[usize],
        mq: &[T],
        m: &mut SMatrix<T, D, D>,
    ) {
        let link = &self.links[j];
        let off = Self::OFF[j];
        let u_om = -st.s1.cross_matrix();
        let mut om_om = M3::identity() * st.p2.trace() - st.p2;
        om_om[(2, 2)] += hub;
        for (a, (ua, wa)) in cols.iter().enumerate() {
            let pu = ua * link.mass + u_om * wa;
            let pw = u_om.tr_mul(ua) + om_om * wa;
            for b in a..cols.len() {
                let v = cols[b].0.dot(&pu) + cols[b].1.dot(&pw);
                m[(idx[a], idx[b])] += v;
                if b != a {
                    m[(idx[b], idx[a])] += v;
                }
            }
            let ia = idx[a];
            for n in 0..NE {
                for k in 0..2 {
                    let iv = off + 4 * n + k;
                    let iw = iv + 2;
                    let (n1, nx) = (link.node_n1[n][k], link.node_nx[n][k]);
                    let vv = ua[1] * n1 - wa[0] * mq[iw] + wa[2] * nx;
                    let vw = ua[2] * n1 + wa[0] * mq[iv] - wa[1] * nx;
                    m[(ia, iv)] += vv;
                    m[(iv, ia)] += vv;
                    m[(ia, iw)] += vw;
                    m[(iw, ia)] += vw;
                }
            }
        }
    }

    /// The mass matrix alone.
    pub fn mass_matrix(&self, q: &SVector<T, D>) -> SMatrix<T, D, D> {
        self.dynamics(q, &SVector::zeros()).mass
    }

    /// The gravity vector c(q) alone.
    pub fn gravity_vector(&self, q: &SVector<T, D>) -> SVector<T, D> {
        self.dynamics(q, &SVector::zeros()).gravity
    }

    /// Adds the elastic and damping forces [0; K q_f + beta K q_f'] to `out`.
    pub fn add_elastic_forces(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        out: &mut SVector<T, D>,
    ) {
        let beta = self.params.damping_beta;
        let mut x = *q;
        if beta != 0.0 {
            x += qd * T::of(beta);
        }
        for (link, &off) in self.links.iter().zip(Self::OFF.iter()) {
            link.add_stiffness_times(x.as_slice(), off, out.as_mut_slice());
        }
    }

    /// The flexural stiffness matrix K (N x N, block diagonal).
    pub fn stiffness_matrix(&self) -> SMatrix<T, N, N> {
        let mut k = SMatrix::<T, N, N>::zeros();
        for (j, link) in self.links.iter().enumerate() {
            let off = Self::OFF[j] - 3;
            for e in 0..NE {
                for plane in 0..2 {
                    for a in 0..4 {
                        for b in 0..4 {
                            if let (Some(i), Some(l)) =
                                (dof_index(e, a, plane), dof_index(e, b, plane))
                            {
                                k[(off + i, off + l)] += link.element_stiffness[a][b];
                            }
                        }
                    }
                }
            }
        }
        k
    }

    /// Accelerations q'' under joint torques `tau` (paper eqs. 1-2), or
    /// `None` if M(q) is not positive definite (a non-finite state).
    pub fn accelerations(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        tau: &Vector3<T>,
    ) -> Option<SVector<T, D>> {
        self.accelerations_into(q, qd, tau, &mut Dynamics::zeros())
    }

    /// [`Self::accelerations`] with a caller-owned buffer for M, h, c: no
    /// allocation, constant work (the plant's inner loop).
    pub fn accelerations_into(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        tau: &Vector3<T>,
        scratch: &mut Dynamics<D, T>,
    ) -> Option<SVector<T, D>> {
        self.dynamics_into(q, qd, scratch);
        let mut load = scratch.coriolis + scratch.gravity;
        self.add_elastic_forces(q, qd, &mut load);
        let mut rhs = -load;
        for i in 0..3 {
            rhs[i] += tau[i];
        }
        Cholesky::new(scratch.mass).map(|ch| ch.solve(&rhs))
    }
}

/// What only f64 computes: energies, static deflection, frequencies, and
/// the kinematic queries of tools and plots.
impl<const NE: usize, const D: usize, const N: usize> FlexArm<NE, D, N> {
    /// Builds the arm after validating `params`.
    pub fn new(params: ArmParams) -> Result<Self, ParamError> {
        let () = Self::SIZES_AGREE;
        params.validate()?;
        let [_, a2, a3] = params.lengths;
        let links = [
            LinkInertia::new(params.rho_a[0], params.ei[0], a2, 0.0),
            LinkInertia::new(params.rho_a[1], params.ei[1], a3, params.payload_mass),
        ];
        // Hub 3 as a rigid body turning with frame 3 (added per state, with
        // the frame), or (JointRate) as a constant inertia on q3 alone.
        let hub3_rate = match params.hub3 {
            Hub3::Coupled => 0.0,
            Hub3::JointRate => params.hub_inertia[2],
        };
        let mut m = zeros::<f64, D, D>();
        m[(0, 0)] = params.hub_inertia[0];
        m[(1, 1)] = params.hub_inertia[1];
        m[(2, 2)] = hub3_rate;
        for (link, &off) in links.iter().zip(Self::OFF.iter()) {
            for (e, me) in link.element_mass.iter().enumerate() {
                for plane in 0..2 {
                    for (a, row) in me.iter().enumerate() {
                        let Some(i) = dof_index(e, a, plane) else {
                            continue;
                        };
                        for (b, val) in row.iter().enumerate() {
                            if let Some(k) = dof_index(e, b, plane) {
                                m[(off + i, off + k)] += val;
                            }
                        }
                    }
                }
            }
        }
        Ok(Self {
            params,
            rigid: RigidArm::from_params(&params),
            links,
            mass_const: m,
        })
    }

    /// The same arm evaluated in the scalar `T`, its constants rounded once
    /// (a copy for f64): `FlexArm::new(params)?.cast::<f32>()`.
    pub fn cast<T: Real>(&self) -> FlexArm<NE, D, N, T> {
        FlexArm {
            params: self.params,
            rigid: self.rigid,
            links: self.links.map(|l| l.cast()),
            mass_const: self.mass_const.map(T::of),
        }
    }

    /// Kinetic, elastic and gravitational energy.
    pub fn energy(&self, q: &SVector<f64, D>, qd: &SVector<f64, D>) -> Energy {
        let m = self.mass_matrix(q);
        let mut kq = SVector::<f64, D>::zeros();
        for (link, &off) in self.links.iter().zip(Self::OFF.iter()) {
            link.add_stiffness_times(q.as_slice(), off, kq.as_mut_slice());
        }
        let f = self.frames(q);
        let qs = q.as_slice();
        let first = |j: usize| {
            let link = &self.links[j];
            let off = Self::OFF[j];
            let mut s1 = V3::new(link.first_moment, 0.0, 0.0);
            for n in 0..NE {
                for k in 0..2 {
                    let iv = off + 4 * n + k;
                    s1[1] += link.node_n1[n][k] * qs[iv];
                    s1[2] += link.node_n1[n][k] * qs[iv + 2];
                }
            }
            s1
        };
        let a1 = self.rigid.a1;
        let z_moment = self.params.link1_mass * a1 / 2.0
            + self.links[0].mass * a1
            + (f.r2 * first(0))[2]
            + self.links[1].mass * f.o3[2]
            + (f.r3 * first(1))[2];
        Energy {
            kinetic: 0.5 * qd.dot(&(m * qd)),
            elastic: 0.5 * q.dot(&kq),
            gravity: self.params.gravity * z_moment,
        }
    }

    /// Position of the deformed tip of link 3 (the end point z_n).
    pub fn tip_position(&self, q: &SVector<f64, D>) -> Vector3<f64> {
        let f = self.frames(q);
        f.o3 + f.r3 * f.pt
    }

    /// Velocity of the deformed tip of link 3.
    pub fn tip_velocity(&self, q: &SVector<f64, D>, qd: &SVector<f64, D>) -> Vector3<f64> {
        let f = self.frames(q);
        let (mut u3, mut om3) = (V3::zeros(), V3::zeros());
        for ((cu, cw), &i) in f.cols3.iter().zip(f.idx3.iter()) {
            u3 += cu * qd[i];
            om3 += cw * qd[i];
        }
        let t3 = Self::TIP[1];
        let pt_dot = V3::new(0.0, qd[t3], qd[t3 + 2]);
        f.r3 * (u3 + om3.cross(&f.pt) + pt_dot)
    }

    /// What the plant's sensors report at (q, q'): the state itself and the
    /// deformed end point's position and velocity.
    pub fn measure(&self, q: &SVector<f64, D>, qd: &SVector<f64, D>) -> crate::Measurement<D> {
        crate::Measurement {
            q: q.data.0[0],
            qd: qd.data.0[0],
            tip: self.tip_position(q).into(),
            tip_vel: self.tip_velocity(q, qd).into(),
        }
    }

    /// Origin and rotation (columns x, y, z) of a flexible link's body frame.
    pub fn link_frame(&self, q: &SVector<f64, D>, link: FlexLink) -> (Vector3<f64>, Matrix3<f64>) {
        let f = self.frames(q);
        match link {
            FlexLink::Link2 => (V3::new(0.0, 0.0, self.rigid.a1), f.r2),
            FlexLink::Link3 => (f.o3, f.r3),
        }
    }

    /// World position of the material point at arc length `x` of `link`.
    pub fn point_position(&self, q: &SVector<f64, D>, link: FlexLink, x: f64) -> Vector3<f64> {
        let j = match link {
            FlexLink::Link2 => 0,
            FlexLink::Link3 => 1,
        };
        let (o, r) = self.link_frame(q, link);
        let (d, _) = self.links[j].deflection_at(q.as_slice(), Self::OFF[j], x);
        o + r * V3::new(x, d[0], d[1])
    }

    /// The rigid Jacobian J_r(q_r) = d tip / d q_r at q_f = 0.
    pub fn rigid_jacobian(&self, qr: &Vector3<f64>) -> Matrix3<f64> {
        self.rigid.jacobian(qr)
    }

    /// Inverse kinematics of the rigid arm.
    pub fn inverse_kinematics(
        &self,
        p: &Vector3<f64>,
        branch: ElbowBranch,
    ) -> Result<Vector3<f64>, IkError> {
        self.rigid.inverse_kinematics(p, branch)
    }

    /// Static deflection under gravity with the joints held at `qr`:
    /// q_f = -K^-1 c_f(q_r, q_f), solved by fixed-point iteration (c_f
    /// depends on q_f only through the small rotation of link 3). `None` if
    /// it does not converge in 100 iterations.
    pub fn static_deflection(&self, qr: &Vector3<f64>) -> Option<SVector<f64, N>> {
        let k = Cholesky::new(self.stiffness_matrix())?;
        let mut q = SVector::<f64, D>::zeros();
        q.fixed_rows_mut::<3>(0).copy_from(qr);
        let mut qf = SVector::<f64, N>::zeros();
        for _ in 0..100 {
            q.fixed_rows_mut::<N>(3).copy_from(&qf);
            let c = self.gravity_vector(&q);
            let next = -k.solve(&c.fixed_rows::<N>(3).into_owned());
            let step = (next - qf).norm();
            qf = next;
            if step <= 1e-14 * qf.norm() || qf.norm() == 0.0 {
                return Some(qf);
            }
        }
        None
    }

    /// Natural frequencies omega_i (rad/s, ascending) at configuration q:
    /// omega_i^2 are the eigenvalues of M_ff(q)^-1 K (paper eq. 10).
    pub fn natural_frequencies(&self, q: &SVector<f64, D>) -> Option<SVector<f64, N>> {
        let m = self.mass_matrix(q);
        generalized_frequencies(
            m.fixed_view::<N, N>(3, 3).into_owned(),
            self.stiffness_matrix(),
        )
    }
}

/// sqrt of the eigenvalues of M^-1 K for symmetric M > 0 and K > 0,
/// ascending; `None` if either is not positive definite.
///
/// Solved as the symmetric problem L^-1 M L^-T (K = L L^T), whose
/// eigenvalues are 1/omega^2: the low modes are then the large eigenvalues
/// and keep full relative accuracy even when omega_max/omega_1 is 1e4.
pub fn generalized_frequencies<const N: usize>(
    m: SMatrix<f64, N, N>,
    k: SMatrix<f64, N, N>,
) -> Option<SVector<f64, N>> {
    let inv_sq = symmetric_eigenvalues(&whitened(k, m)?);
    // Ascending omega is descending 1/omega^2.
    let w = SVector::<f64, N>::from_fn(|i, _| {
        let mu = inv_sq[N - 1 - i];
        if mu > 0.0 {
            1.0 / mu.sqrt()
        } else {
            f64::INFINITY
        }
    });
    Some(w)
}

/// L^-1 B L^-T with A = L L^T (Cholesky): symmetric, with the eigenvalues
/// of A^-1 B.
fn whitened<const N: usize>(
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let l = Cholesky::new(a)?.unpack();
    let x = l.solve_lower_triangular(&b)?;
    let y = l.solve_lower_triangular(&x.transpose())?;
    Some((y + y.transpose()) * 0.5)
}

/// Largest number of flexible coordinates the tools handle (NE = 8): the
/// size of the fixed arrays in records and samples.
pub const MAX_FLEX: usize = 64;

/// Eigenvalues (ascending) of a symmetric N x N matrix, by cyclic Jacobi
/// rotations at size N.
///
/// Why not nalgebra's `SymmetricEigen`: it needs type-level arithmetic on
/// the size (`DimSub<U1>`), which a const-generic caller cannot name
/// without pushing that bound onto every user. Embedding the matrix in a
/// fixed 64 x 64 one instead (as this crate once did) cost ~350 KB of
/// stack at any N, too much for `Controller::new` on a drive. Jacobi needs
/// one N x N copy, and its stopping rule (an off-diagonal entry is dropped
/// once it is below eps times the geometric mean of its two diagonal
/// entries) keeps the small eigenvalues of a positive definite matrix to
/// full relative accuracy. The tests check it against nalgebra's solver.
/// Not for real-time use: O(N^3) per sweep, a handful of sweeps.
pub fn symmetric_eigenvalues<const N: usize>(a: &SMatrix<f64, N, N>) -> SVector<f64, N> {
    let mut a = *a;
    for _sweep in 0..100 {
        let mut rotated = false;
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                let (app, aqq) = (a[(p, p)], a[(q, q)]);
                if apq.abs() <= f64::EPSILON * (app * aqq).abs().sqrt() {
                    if apq != 0.0 {
                        a[(p, q)] = 0.0;
                        a[(q, p)] = 0.0;
                    }
                    continue;
                }
                rotated = true;
                // The rotation that zeroes a_pq (Golub & Van Loan, 8.5.2),
                // the smaller of the two angles for stability.
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + theta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    let mut w = SVector::<f64, N>::from_fn(|i, _| a[(i, i)]);
    w.as_mut_slice().sort_unstable_by(f64::total_cmp);
    w
}

/// Natural frequencies (rad/s, ascending) of one clamped-free uniform beam
/// with `NE` elements and a tip mass, in one bending plane (`NS = 2 NE`).
pub fn cantilever_frequencies<const NE: usize, const NS: usize>(
    rho_a: f64,
    ei: f64,
    length: f64,
    tip_mass: f64,
) -> Option<SVector<f64, NS>> {
    let (m, k) = cantilever_matrices::<NE, NS>(rho_a, ei, length, tip_mass);
    generalized_frequencies(m, k)
}

/// Mass and stiffness matrices of one clamped-free beam in one plane.
fn cantilever_matrices<const NE: usize, const NS: usize>(
    rho_a: f64,
    ei: f64,
    length: f64,
    tip_mass: f64,
) -> (SMatrix<f64, NS, NS>, SMatrix<f64, NS, NS>) {
    const { assert!(NS == 2 * NE) };
    let link = LinkInertia::<NE>::new(rho_a, ei, length, tip_mass);
    let mut m = SMatrix::<f64, NS, NS>::zeros();
    let mut k = SMatrix::<f64, NS, NS>::zeros();
    for e in 0..NE {
        for a in 0..4 {
            for b in 0..4 {
                // Plane-0 indices 4(node-1) + kind map to 2(node-1) + kind.
                if let (Some(i), Some(j)) = (dof_index(e, a, 0), dof_index(e, b, 0)) {
                    let (i, j) = (i / 4 * 2 + i % 4, j / 4 * 2 + j % 4);
                    m[(i, j)] += link.element_mass[e][a][b];
                    k[(i, j)] += link.element_stiffness[a][b];
                }
            }
        }
    }
    (m, k)
}

fn link_state<const NE: usize, T: Real>(
    link: &LinkInertia<NE, T>,
    q: &[T],
    qd: &[T],
    mq: &[T],
    mqd: &[T],
    off: usize,
) -> LinkState<T> {
    let mut s = [T::zero(); 15];
    for n in 0..NE {
        for k in 0..2 {
            let iv = off + 4 * n + k;
            let iw = iv + 2;
            let (n1, nx) = (link.node_n1[n][k], link.node_nx[n][k]);
            s[0] += n1 * q[iv];
            s[1] += n1 * q[iw];
            s[2] += nx * q[iv];
            s[3] += nx * q[iw];
            s[4] += n1 * qd[iv];
            s[5] += n1 * qd[iw];
            s[6] += nx * qd[iv];
            s[7] += nx * qd[iw];
            s[8] += q[iv] * mq[iv];
            s[9] += q[iv] * mq[iw];
            s[10] += q[iw] * mq[iw];
            s[11] += q[iv] * mqd[iv];
            s[12] += q[iv] * mqd[iw];
            s[13] += q[iw] * mqd[iv];
            s[14] += q[iw] * mqd[iw];
        }
    }
    let [
        n1v,
        n1w,
        nxv,
        nxw,
        n1vd,
        n1wd,
        nxvd,
        nxwd,
        vmv,
        vmw,
        wmw,
        vmvd,
        vmwd,
        wmvd,
        wmwd,
    ] = s;
    LinkState {
        s1: V3::new(link.first_moment, n1v, n1w),
        p2: M3::new(link.second_moment, nxv, nxw, nxv, vmv, vmw, nxw, vmw, wmw),
        s1d: V3::new(T::zero(), n1vd, n1wd),
        p2d: M3::new(
            T::zero(),
            nxvd,
            nxwd,
            T::zero(),
            vmvd,
            vmwd,
            T::zero(),
            wmvd,
            wmwd,
        ),
    }
}

/// Generalized inertia force of a link whose points accelerate with
/// a(x) = alpha + beta x p + Omega x (Omega x p) + 2 Omega x p' (frame
/// components). Returns the resultant force F = int a dm and moment about
/// the frame origin Mo = int p x a dm; adds the deflection components
/// int N^T a dm into `out` at the link's coordinates.
#[allow(clippy::too_many_arguments)]
fn field_force<const NE: usize, T: Real>(
    link: &LinkInertia<NE, T>,
    st: &LinkState<T>,
    alpha: &V3<T>,
    beta: &V3<T>,
    om: &V3<T>,
    mq: &[T],
    mqd: &[T],
    off: usize,
    out: &mut [T],
) -> (V3<T>, V3<T>) {
    let two = T::of(2.0);
    let w = beta.cross_matrix() + om * om.transpose() - M3::identity() * om.norm_squared();
    let force = alpha * link.mass + w * st.s1 + om.cross(&st.s1d) * two;
    let moment = st.s1.cross(alpha) + beta * st.p2.trace() - st.p2 * beta
        + (st.p2 * om).cross(om)
        + (om * st.p2d.trace() - st.p2d.tr_mul(om)) * two;
    for n in 0..NE {
        for k in 0..2 {
            let iv = off + 4 * n + k;
            let iw = iv + 2;
            let (n1, nx) = (link.node_n1[n][k], link.node_nx[n][k]);
            out[iv] += alpha[1] * n1 + w[(1, 0)] * nx + w[(1, 1)] * mq[iv] + w[(1, 2)] * mq[iw]
                - two * om[0] * mqd[iw];
            out[iw] += alpha[2] * n1
                + w[(2, 0)] * nx
                + w[(2, 1)] * mq[iv]
                + w[(2, 2)] * mq[iw]
                + two * om[0] * mqd[iv];
        }
    }
    (force, moment)
}

/// [`field_force`] of a uniform field alone (beta = Omega = 0: gravity),
/// without the terms that vanish: F = alpha m, Mo = s1 x alpha, and
/// int N^T alpha dm. The same values as `field_force` with zero beta and
/// Omega, in a third of the work.
fn gravity_force<const NE: usize, T: Real>(
    link: &LinkInertia<NE, T>,
    st: &LinkState<T>,
    alpha: &V3<T>,
    off: usize,
    out: &mut [T],
) -> (V3<T>, V3<T>) {
    for n in 0..NE {
        for k in 0..2 {
            let iv = off + 4 * n + k;
            let n1 = link.node_n1[n][k];
            out[iv] += alpha[1] * n1;
            out[iv + 2] += alpha[2] * n1;
        }
    }
    (alpha * link.mass, st.s1.cross(alpha))
}

/// Adds the frame columns' share of a resultant (F, Mo) to `out`.
fn project<T: Real>(
    cols: &[(V3<T>, V3<T>)],
    idx: &[usize],
    force: &V3<T>,
    moment: &V3<T>,
    out: &mut [T],
) {
    for ((cu, cw), &i) in cols.iter().zip(idx.iter()) {
        out[i] += cu.dot(force) + cw.dot(moment);
    }
}
