//! What a run records each control period, in a fixed-size form that can
//! be preallocated (no allocation while recording).

use flexloop_control::{Command, Reference};
use flexloop_model::{MAX_FLEX, Measurement};

/// One control period's record. Angles in rad, lengths in m, SI throughout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time since the start of the trajectory, s.
    pub t: f64,
    /// Joint angles q_r.
    pub q: [f64; 3],
    /// Joint rates.
    pub qd: [f64; 3],
    /// Desired joint angles q_r^d(t).
    pub q_des: [f64; 3],
    /// Desired joint rates.
    pub qd_des: [f64; 3],
    /// Measured (deformed) tip position z_n.
    pub tip: [f64; 3],
    /// Measured tip velocity.
    pub tip_vel: [f64; 3],
    /// Desired tip position z_n^d(t) (the helix; its end point after T).
    pub tip_des: [f64; 3],
    /// Desired tip velocity.
    pub tip_vel_des: [f64; 3],
    /// Joint torques applied over the period that starts at `t`, N m.
    pub torque: [f64; 3],
    /// Controller stage: 1 = tracking (eq. 3/12), 2 = impedance (eq. 5).
    pub stage: u8,
    /// Who set the torque: 0 the controller, 1 the plant's safe mode,
    /// 2 the controller's, slewed in after safe mode (`crate::safety`).
    pub plant_mode: u8,
    /// In-plane deflection v at link 2's tip (paper Fig. 4, "Y-direction,
    /// tip of flexible link 1"), m.
    pub link2_tip_v: f64,
    /// Its rate, m/s.
    pub link2_tip_v_rate: f64,
    /// Tip slope v' of link 3 (paper Fig. 4, "rotation about Z, tip of
    /// flexible link 2"), rad.
    pub link3_tip_slope: f64,
    /// Its rate, rad/s.
    pub link3_tip_slope_rate: f64,
    /// Number of flexible coordinates in use (8 NE).
    pub n_flex: usize,
    /// Flexible coordinates; the first `n_flex` are valid.
    pub qf: [f64; MAX_FLEX],
    /// Their rates.
    pub qfd: [f64; MAX_FLEX],
}

impl Default for Sample {
    fn default() -> Self {
        Self {
            t: 0.0,
            q: [0.0; 3],
            qd: [0.0; 3],
            q_des: [0.0; 3],
            qd_des: [0.0; 3],
            tip: [0.0; 3],
            tip_vel: [0.0; 3],
            tip_des: [0.0; 3],
            tip_vel_des: [0.0; 3],
            torque: [0.0; 3],
            stage: 1,
            plant_mode: 0,
            link2_tip_v: 0.0,
            link2_tip_v_rate: 0.0,
            link3_tip_slope: 0.0,
            link3_tip_slope_rate: 0.0,
            n_flex: 0,
            qf: [0.0; MAX_FLEX],
            qfd: [0.0; MAX_FLEX],
        }
    }
}

/// Fills the record of one period from the measurement, reference and
/// command. Shared by every loop that records (offline and the processes).
pub fn fill_sample<const NE: usize, const D: usize, const N: usize>(
    t: f64,
    m: &Measurement<D>,
    r: &Reference,
    cmd: &Command,
    s: &mut Sample,
) {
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
    s.stage = cmd.stage as u8;
    let t2 = 3 + 4 * (NE - 1);
    let t3 = 3 + 8 * NE - 4;
    s.link2_tip_v = m.q[t2];
    s.link2_tip_v_rate = m.qd[t2];
    s.link3_tip_slope = m.q[t3 + 1];
    s.link3_tip_slope_rate = m.qd[t3 + 1];
    s.n_flex = N.min(MAX_FLEX);
    s.qf[..N].copy_from_slice(&m.q[3..]);
    s.qfd[..N].copy_from_slice(&m.qd[3..]);
}
