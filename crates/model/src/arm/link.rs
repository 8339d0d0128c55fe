//! One link's configuration-dependent integrals and the generalized forces
//! they give, projected onto the coordinates that move its frame.

use super::*;

pub(super) fn link_state<const NE: usize, T: Real>(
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
pub(super) fn field_force<const NE: usize, T: Real>(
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
pub(super) fn gravity_force<const NE: usize, T: Real>(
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
pub(super) fn project<T: Real>(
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
