//! The plant side's protection of the arm: what it does when torques stop
//! coming or come wrong (docs/reliability.md).
//!
//! - Every torque is checked: a non-finite one, or one beyond
//!   [`SafetyConfig::reject_factor`] times the actuator limit (no real
//!   law asks for that; it is corrupt), is rejected and the safe torque
//!   applied in its place; an accepted one is clamped to the limits.
//! - [`SafetyConfig::watchdog_misses`] consecutive periods without an
//!   acceptable torque put the plant in safe mode: [`SafeHold`] holds the
//!   joints where they were with gravity compensation and critically
//!   damped joint PD, computed from the plant's own model.
//! - A fresh torque in safe mode starts the resume: the applied torque
//!   moves from the safe one to the controller's at no more than
//!   [`SafetyConfig::resume_rate`], then control is the controller's again.

use flexloop_model::FlexArm;
use nalgebra::SVector;

/// The plant's protection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Actuator limits, N m: every applied torque is clamped to them.
    pub torque_limit: [f64; 3],
    /// A torque beyond this multiple of the limit is corrupt: rejected.
    pub reject_factor: f64,
    /// Consecutive periods without an acceptable torque that put the
    /// plant in safe mode.
    pub watchdog_misses: u32,
    /// Largest torque change per second while resuming, N m/s.
    pub resume_rate: f64,
    /// Natural frequency of the safe hold, rad/s (critically damped).
    pub hold_omega: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            // Well above the paper's cases (peaks of 82-125, 114-124 and
            // 378-423 N m at the three joints, all at the start).
            torque_limit: [1000.0; 3],
            reject_factor: 2.0,
            watchdog_misses: 20,
            resume_rate: 2000.0,
            hold_omega: 10.0,
        }
    }
}

/// What a received torque turned out to be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Checked {
    /// Within the limits.
    Accepted([f64; 3]),
    /// Finite and plausible, clamped to the limits.
    Limited([f64; 3]),
    /// Non-finite or implausibly large: not to be applied.
    Rejected,
}

impl SafetyConfig {
    /// Checks, and clamps, a torque a controller sent.
    pub fn check(&self, torque: &[f64; 3]) -> Checked {
        let mut out = *torque;
        let mut limited = false;
        for i in 0..3 {
            let (v, lim) = (torque[i], self.torque_limit[i]);
            if !v.is_finite() || v.abs() > self.reject_factor * lim {
                return Checked::Rejected;
            }
            if v.abs() > lim {
                out[i] = v.clamp(-lim, lim);
                limited = true;
            }
        }
        if limited {
            Checked::Limited(out)
        } else {
            Checked::Accepted(out)
        }
    }

    /// `torque` clamped to the actuator limits (NaN stays NaN): what the
    /// offline simulation applies, as the plant process does.
    pub fn clamp(&self, torque: &[f64; 3]) -> [f64; 3] {
        let mut out = *torque;
        for (v, lim) in out.iter_mut().zip(self.torque_limit) {
            *v = v.clamp(-lim, lim);
        }
        out
    }

    /// Moves `applied` toward `target` by at most `resume_rate` times the
    /// period; true once it has arrived.
    pub fn slew(&self, applied: &mut [f64; 3], target: &[f64; 3], period: f64) -> bool {
        let step = self.resume_rate * period;
        let mut arrived = true;
        for i in 0..3 {
            let d = target[i] - applied[i];
            if d.abs() <= step {
                applied[i] = target[i];
            } else {
                applied[i] += step.copysign(d);
                arrived = false;
            }
        }
        arrived
    }

    /// The settings' own range check; names the key at fault.
    pub fn validate(&self) -> Result<(), String> {
        if self
            .torque_limit
            .iter()
            .any(|l| !(l.is_finite() && *l > 0.0))
        {
            return Err(format!(
                "`plant.torque_limit` must be finite and positive, got {:?}",
                self.torque_limit
            ));
        }
        if !(self.reject_factor.is_finite() && self.reject_factor >= 1.0) {
            return Err(format!(
                "`plant.reject_factor` must be at least 1, got {}",
                self.reject_factor
            ));
        }
        if !(self.resume_rate.is_finite() && self.resume_rate > 0.0) {
            return Err(format!(
                "`plant.resume_rate_nm_s` must be finite and positive, got {}",
                self.resume_rate
            ));
        }
        if self.watchdog_misses == 0 {
            return Err("the watchdog needs at least 1 missed period, got 0".into());
        }
        Ok(())
    }
}

/// The safe mode's law: hold the joints at `q_hold` with gravity
/// compensation and critically damped joint PD whose gains follow the
/// joint inertias at entry. Collocated joint feedback with the model's
/// own gravity: it cannot excite the links, and their vibration decays by
/// itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeHold {
    q_hold: [f64; 3],
    kp: [f64; 3],
    kd: [f64; 3],
}

impl SafeHold {
    /// Holds the joints where they are in state `q`.
    pub fn at<const NE: usize, const D: usize, const N: usize>(
        arm: &FlexArm<NE, D, N>,
        q: &SVector<f64, D>,
        omega: f64,
    ) -> Self {
        let m = arm.mass_matrix(q);
        let mut hold = Self {
            q_hold: [q[0], q[1], q[2]],
            kp: [0.0; 3],
            kd: [0.0; 3],
        };
        for i in 0..3 {
            hold.kp[i] = m[(i, i)] * omega * omega;
            hold.kd[i] = 2.0 * m[(i, i)] * omega;
        }
        hold
    }

    /// The joints it holds, rad.
    pub fn q_hold(&self) -> [f64; 3] {
        self.q_hold
    }

    /// The safe torque at state (q, q'), clamped to the limits.
    pub fn torque<const NE: usize, const D: usize, const N: usize>(
        &self,
        arm: &FlexArm<NE, D, N>,
        q: &SVector<f64, D>,
        qd: &SVector<f64, D>,
        limit: &[f64; 3],
    ) -> [f64; 3] {
        let g = arm.gravity_vector(q);
        let mut t = [0.0; 3];
        for i in 0..3 {
            let v = g[i] + self.kp[i] * (self.q_hold[i] - q[i]) - self.kd[i] * qd[i];
            t[i] = v.clamp(-limit[i], limit[i]);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexloop_model::{ArmNe2, ArmParams};
    use flexloop_plant::{Plant, PlantConfig};
    use nalgebra::Vector3;

    #[test]
    fn torques_are_accepted_clamped_or_rejected() {
        let s = SafetyConfig {
            torque_limit: [10.0, 20.0, 30.0],
            ..SafetyConfig::default()
        };
        assert_eq!(
            s.check(&[1.0, -2.0, 3.0]),
            Checked::Accepted([1.0, -2.0, 3.0])
        );
        assert_eq!(
            s.check(&[15.0, -2.0, 3.0]),
            Checked::Limited([10.0, -2.0, 3.0])
        );
        assert_eq!(s.check(&[21.0, -2.0, 3.0]), Checked::Rejected);
        assert_eq!(s.check(&[1.0, f64::NAN, 3.0]), Checked::Rejected);
        assert_eq!(s.check(&[1.0, 2.0, f64::INFINITY]), Checked::Rejected);
    }

    #[test]
    fn slewing_never_steps_more_than_the_rate_allows() {
        let s = SafetyConfig {
            resume_rate: 1000.0,
            ..SafetyConfig::default()
        };
        let mut applied = [0.0, 5.0, -5.0];
        let target = [3.5, 5.0, -4.9];
        let mut n = 0;
        while !s.slew(&mut applied, &target, 1e-3) {
            n += 1;
            assert!(applied[0] <= 3.5 && n < 10);
        }
        assert_eq!((applied, n), (target, 3));
    }

    #[test]
    fn the_safe_hold_keeps_the_arm_where_it_was() {
        // Hold a moving arm: it stops near where safe mode began and stays.
        // The runs' hub-3 form (scenario default).
        let params = ArmParams {
            hub3: flexloop_model::Hub3::JointRate,
            ..ArmParams::table1()
        };
        let arm = ArmNe2::new(params).unwrap();
        let mut plant = Plant::<2, 19, 16>::new(
            params,
            PlantConfig {
                period: 1e-3,
                substeps: None,
            },
        )
        .unwrap();
        plant.rest_at(&Vector3::new(0.3, 0.4, -1.0)).unwrap();
        let mut qd = *plant.qd();
        qd[0] = 0.5;
        qd[1] = -0.3;
        let q0 = *plant.q();
        plant.set_state(&q0, &qd);
        let hold = SafeHold::at(&arm, plant.q(), 10.0);
        let limit = [1000.0; 3];
        for _ in 0..3000 {
            let t = hold.torque(&arm, plant.q(), plant.qd(), &limit);
            plant.step(&t).unwrap();
        }
        for i in 0..3 {
            // Critically damped at 10 rad/s: it settles within
            // |q'(0)| / (omega e) of the hold point.
            assert!(
                (plant.q()[i] - q0[i]).abs() < 0.03,
                "joint {i}: {}",
                plant.q()[i]
            );
            assert!(plant.qd()[i].abs() < 1e-3, "joint {i} still moves");
        }
    }
}
