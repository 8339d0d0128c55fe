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

mod queries;

/// Largest number of flexible coordinates the tools handle (NE = 8): the
/// size of the fixed arrays in records and samples.
pub const MAX_FLEX: usize = 64;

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
