//! The physics part of a period's record ([`PeriodRecord`], the one
//! record: flexloop-msgs), filled the same way by every runtime.

use flexloop_control::{Command, Reference};
use flexloop_model::Measurement;
use flexloop_msgs::{MAX_FLEX, PeriodRecord};

/// Fills period `k`'s record from the measurement at its start, the
/// reference and the command applied over it: everything but the
/// runtime's fields (epoch, timing, missed), which it leaves alone.
pub fn fill_record<const NE: usize, const D: usize, const N: usize>(
    k: u64,
    t: f64,
    m: &Measurement<D>,
    r: &Reference,
    cmd: &Command,
    s: &mut PeriodRecord,
) {
    s.seq = k;
    s.t = t;
    s.q.copy_from_slice(&m.q[..3]);
    s.qd.copy_from_slice(&m.qd[..3]);
    s.q_des = r.q.into();
    s.qd_des = r.qd.into();
    s.tip = m.tip;
    s.tip_vel = m.tip_vel;
    s.tip_des = r.tip.into();
    s.tip_vel_des = r.tip_vel.into();
    s.torque = cmd.torque;
    s.stage = cmd.stage as u32;
    let t2 = 3 + 4 * (NE - 1);
    let t3 = 3 + 8 * NE - 4;
    s.link2_tip_v = m.q[t2];
    s.link2_tip_v_rate = m.qd[t2];
    s.link3_tip_slope = m.q[t3 + 1];
    s.link3_tip_slope_rate = m.qd[t3 + 1];
    s.n_flex = N.min(MAX_FLEX) as u32;
    s.qf[..N].copy_from_slice(&m.q[3..]);
    s.qfd[..N].copy_from_slice(&m.qd[3..]);
}
