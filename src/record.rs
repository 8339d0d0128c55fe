//! What a run records each control period, in a fixed-size form that can
//! be preallocated (no allocation while recording).

use flexloop_model::MAX_FLEX;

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
