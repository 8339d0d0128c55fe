//! What only f64 computes: construction, energies, static deflection,
//! frequencies, and the kinematic queries of tools and plots.

use super::*;
use crate::modes::generalized_frequencies;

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

    /// World position and orientation (columns x, y, z) of the cross
    /// section at arc length `x` of `link`: at the deflected centreline
    /// ([`Self::point_position`]), turned by the slopes as link 3's frame
    /// is at link 2's tip, R Rz(v') Ry(-w'), so that at x = L2 it is the
    /// frame link 3 hangs from (before joint 3), and at x = 0 (a clamped
    /// root) the link's own frame.
    pub fn point_frame(
        &self,
        q: &SVector<f64, D>,
        link: FlexLink,
        x: f64,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let j = match link {
            FlexLink::Link2 => 0,
            FlexLink::Link3 => 1,
        };
        let (o, r) = self.link_frame(q, link);
        let (d, slope) = self.links[j].deflection_at(q.as_slice(), Self::OFF[j], x);
        (
            o + r * V3::new(x, d[0], d[1]),
            r * super::rot_z(slope[0]) * super::rot_y(-slope[1]),
        )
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
