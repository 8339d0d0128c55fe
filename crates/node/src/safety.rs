//! The plant side's protection of the arm: what it does when torques stop
//! coming or come wrong (docs/reliability.md).
//!
//! - Every torque is checked: a non-finite one, or one beyond
//!   [`SafetyConfig::reject_factor`] times the actuator limit (no real
//!   law asks for that; it is corrupt), is rejected and the safe torque
//!   applied in its place; an accepted one is clamped to the limits.
//! - [`SafetyConfig::watchdog_misses`] consecutive periods without an
//!   acceptable torque put the plant in safe mode (configured as a time,
//!   20 ms by default, or a count: [`WatchdogLimit`], converted to periods
//!   once, before the loop): [`SafeHold`] holds the
//!   joints where they were with gravity compensation and critically
//!   damped joint PD, computed from the plant's own model.
//! - A fresh torque in safe mode starts the resume: the applied torque
//!   moves from the safe one to the controller's at no more than
//!   [`SafetyConfig::resume_rate`], then control is the controller's again.
//!
//! [`PlantGuard`] is that state machine, one call per period; the plant
//! process (its loop in `crate::plant_loop`) only feeds it the answers.

use flexloop_model::FlexArm;
use flexloop_msgs::{PLANT_RESUMING, PLANT_SAFE, PLANT_STOPPED};
use nalgebra::SVector;
use serde::Serialize;

/// The plant's protection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Actuator limits, N m: every applied torque is clamped to them.
    pub torque_limit: [f64; 3],
    /// A torque beyond this multiple of the limit is corrupt: rejected.
    pub reject_factor: f64,
    /// Consecutive periods without an acceptable torque that put the
    /// plant in safe mode (from a [`WatchdogLimit`] and the period:
    /// [`WatchdogLimit::periods`]; the default, 20, is the default 20 ms
    /// at 1 kHz).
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

/// How long the plant goes without an acceptable torque before it holds
/// the arm itself: a time (the default, 20 ms, whatever the rate) or a
/// count of periods. The loop counts periods: [`WatchdogLimit::periods`]
/// converts once, at configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WatchdogLimit {
    /// This long, ms: ceil(time / period) periods, at least 1.
    Ms(f64),
    /// This many periods in a row.
    Periods(u32),
}

impl Default for WatchdogLimit {
    fn default() -> Self {
        Self::Ms(20.0)
    }
}

impl WatchdogLimit {
    /// The periods in a row that trip the watchdog at `period_s`; an error
    /// names what is out of range (a count of 0, a time that is not
    /// finite and positive, or one beyond an hour).
    pub fn periods(&self, period_s: f64) -> Result<u32, String> {
        match *self {
            Self::Periods(0) => Err("the watchdog needs at least 1 missed period, got 0".into()),
            Self::Periods(n) => Ok(n),
            Self::Ms(ms) => {
                if !(ms.is_finite() && ms > 0.0 && ms <= 3_600_000.0) {
                    return Err(format!(
                        "`plant.watchdog_ms` must be in (0, 3600000] ms, got {ms}"
                    ));
                }
                if !(period_s.is_finite() && period_s > 0.0) {
                    return Err(format!("the period must be positive, got {period_s} s"));
                }
                // Rounded up, less a relative 1e-9: 20 ms at 100 µs is 200
                // periods, not 201 from the quotient's rounding error.
                let ratio = ms * 1e-3 / period_s;
                let n = (ratio * (1.0 - 1e-9)).ceil().max(1.0);
                Ok(if n >= u32::MAX as f64 {
                    u32::MAX
                } else {
                    n as u32
                })
            }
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

/// Who sets the plant's torque.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// The controller (its last accepted torque is held over a miss).
    Normal,
    /// The plant's own safe hold.
    Safe(SafeHold),
    /// A controller took over: its torque is being slewed in.
    Resuming,
}

/// What the guard counted (part of plant.json's counters).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct GuardCounts {
    /// Non-finite or implausible torques, replaced by the safe torque.
    pub rejected_torques: u64,
    /// Torques clamped to the actuator limits.
    pub limited_torques: u64,
    /// Times the watchdog put the plant in safe mode.
    pub safe_mode_entries: u64,
    /// Periods spent in safe mode.
    pub safe_mode_cycles: u64,
    /// Times a controller took over from safe mode.
    pub resumes: u64,
}

/// A change of who sets the torque (in plant.json: "safe_mode",
/// "resume", "resumed").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Transition {
    /// The watchdog tripped: safe mode.
    SafeMode,
    /// A controller answered in safe mode: it takes over.
    Resume,
    /// Its torque is fully slewed in: normal control.
    Resumed,
}

/// What one period came to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period {
    /// The torque to apply over it, N m.
    pub torque: [f64; 3],
    /// The answer was accepted (possibly clamped).
    pub accepted: bool,
    /// Changes in this period, in order (a resume can complete in the
    /// period it starts).
    pub transitions: [Option<Transition>; 2],
}

/// The plant side's protection, period by period: checks the answer,
/// holds the last torque over a miss, runs the watchdog and safe mode,
/// and the takeover handshake with its torque slew. No allocation.
#[derive(Debug, Clone)]
pub struct PlantGuard {
    cfg: SafetyConfig,
    mode: Mode,
    misses_in_a_row: u32,
    /// The last accepted (clamped) torque.
    commanded: [f64; 3],
    applied: [f64; 3],
    /// Where the arm was stopped; from then on the controller holds it.
    stopped: Option<[f64; 3]>,
    /// Where a controller first took over: later safe modes offer the
    /// same point again, so that every takeover holds the arm where the
    /// first stopped it (each hold law has a static offset from the model
    /// error; re-offering where the arm had sunk to would let it sink by
    /// that offset at every takeover).
    taken_over_at: Option<[f64; 3]>,
    /// What it counted.
    pub counts: GuardCounts,
}

impl PlantGuard {
    /// A guard in normal mode with no torque yet (zero).
    pub fn new(cfg: SafetyConfig) -> Self {
        Self {
            cfg,
            mode: Mode::Normal,
            misses_in_a_row: 0,
            commanded: [0.0; 3],
            applied: [0.0; 3],
            stopped: None,
            taken_over_at: None,
            counts: GuardCounts::default(),
        }
    }

    /// The status bits for the next state (`flexloop_msgs::PLANT_*`).
    pub fn flags(&self) -> u32 {
        let mode = match self.mode {
            Mode::Normal => 0,
            Mode::Safe(_) => PLANT_SAFE,
            Mode::Resuming => PLANT_RESUMING,
        };
        mode | if self.stopped.is_some() {
            PLANT_STOPPED
        } else {
            0
        }
    }

    /// The hold point for the next state: in safe mode where the arm is
    /// (`q`), which a controller taking over is to hold, or, after a
    /// first takeover, where that one held it; once one has, that point,
    /// latched.
    pub fn hold_q(&self, q: &[f64]) -> [f64; 3] {
        match self.mode {
            Mode::Safe(_) => self.taken_over_at.unwrap_or([q[0], q[1], q[2]]),
            _ => self.stopped.unwrap_or([0.0; 3]),
        }
    }

    /// For the record: 0 the controller, 1 safe mode, 2 resuming.
    pub fn mode_code(&self) -> u8 {
        match self.mode {
            Mode::Normal => 0,
            Mode::Safe(_) => 1,
            Mode::Resuming => 2,
        }
    }

    /// One period. `answer` is the torque received for it (`None`: none
    /// in time), `hold_q` what the state of this period published
    /// ([`Self::hold_q`]), the arm and its state the plant's.
    pub fn period<const NE: usize, const D: usize, const N: usize>(
        &mut self,
        answer: Option<&[f64; 3]>,
        hold_q: [f64; 3],
        arm: &FlexArm<NE, D, N>,
        q: &SVector<f64, D>,
        qd: &SVector<f64, D>,
        period_s: f64,
    ) -> Period {
        let mut out = Period {
            torque: self.applied,
            accepted: false,
            transitions: [None; 2],
        };
        let fresh = match answer.map(|t| self.cfg.check(t)) {
            Some(Checked::Accepted(t)) => Some(t),
            Some(Checked::Limited(t)) => {
                self.counts.limited_torques += 1;
                Some(t)
            }
            Some(Checked::Rejected) => {
                self.counts.rejected_torques += 1;
                None
            }
            None => None,
        };
        let rejected = answer.is_some() && fresh.is_none();
        match fresh {
            Some(t) => {
                out.accepted = true;
                self.misses_in_a_row = 0;
                self.commanded = t;
                if let Mode::Safe(_) = self.mode {
                    // The controller answered a state that said where the
                    // arm is: it holds it there from now on; slew it in.
                    self.stopped = Some(hold_q);
                    self.taken_over_at.get_or_insert(hold_q);
                    self.mode = Mode::Resuming;
                    self.counts.resumes += 1;
                    out.transitions[0] = Some(Transition::Resume);
                }
            }
            None => {
                self.misses_in_a_row = self.misses_in_a_row.saturating_add(1);
                if self.misses_in_a_row >= self.cfg.watchdog_misses
                    && !matches!(self.mode, Mode::Safe(_))
                {
                    let hold = SafeHold::at(arm, q, self.cfg.hold_omega);
                    self.stopped = Some(hold.q_hold());
                    self.mode = Mode::Safe(hold);
                    self.counts.safe_mode_entries += 1;
                    out.transitions[0] = Some(Transition::SafeMode);
                }
            }
        }
        let limit = &self.cfg.torque_limit;
        match self.mode {
            Mode::Safe(hold) => {
                self.counts.safe_mode_cycles += 1;
                self.applied = hold.torque(arm, q, qd, limit);
            }
            Mode::Resuming => {
                if self.cfg.slew(&mut self.applied, &self.commanded, period_s) {
                    self.mode = Mode::Normal;
                    out.transitions[1] = Some(Transition::Resumed);
                }
            }
            // A rejected torque: hold the arm where it is for this period.
            Mode::Normal if rejected => {
                self.applied = SafeHold::at(arm, q, self.cfg.hold_omega).torque(arm, q, qd, limit);
            }
            // The fresh torque, or the last one held over a miss.
            Mode::Normal => self.applied = self.commanded,
        }
        out.torque = self.applied;
        out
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
        let (arm, mut plant) = arm_at_rest();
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

    /// The arm at rest at (0.3, 0.4, -1.0) rad, in the runs' hub-3 form
    /// (the scenarios' default).
    fn arm_at_rest() -> (ArmNe2, Plant<2, 19, 16>) {
        let params = ArmParams {
            hub3: flexloop_model::Hub3::JointRate,
            ..ArmParams::table1()
        };
        let mut plant = Plant::<2, 19, 16>::new(
            params,
            PlantConfig {
                period: 1e-3,
                substeps: None,
            },
        )
        .unwrap();
        plant.rest_at(&Vector3::new(0.3, 0.4, -1.0)).unwrap();
        (ArmNe2::new(params).unwrap(), plant)
    }

    #[test]
    fn a_watchdog_time_is_the_same_time_at_any_rate() {
        let ms = WatchdogLimit::default();
        assert_eq!(ms, WatchdogLimit::Ms(20.0));
        assert_eq!(ms.periods(1e-4), Ok(200)); // 10 kHz
        assert_eq!(ms.periods(1.0 / 10_000.0), Ok(200));
        assert_eq!(ms.periods(1e-3), Ok(20)); // 1 kHz
        assert_eq!(ms.periods(1.0 / 3000.0), Ok(60));
        // Rounded up, and never below one period.
        assert_eq!(WatchdogLimit::Ms(2.5).periods(1e-3), Ok(3));
        assert_eq!(WatchdogLimit::Ms(0.1).periods(1e-3), Ok(1));
        assert_eq!(WatchdogLimit::Ms(20.0).periods(0.1), Ok(1));
        // A count stays a count.
        assert_eq!(WatchdogLimit::Periods(20).periods(1e-4), Ok(20));
        assert!(WatchdogLimit::Periods(0).periods(1e-3).is_err());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = WatchdogLimit::Ms(bad).periods(1e-3).unwrap_err();
            assert!(e.contains("watchdog_ms"), "{e}");
        }
        assert_eq!(SafetyConfig::default().watchdog_misses, 20);
    }

    #[test]
    fn the_guard_holds_over_misses_trips_the_watchdog_and_slews_a_takeover_in() {
        let (arm, plant) = arm_at_rest();
        let cfg = SafetyConfig {
            watchdog_misses: 3,
            resume_rate: 1000.0,
            ..SafetyConfig::default()
        };
        let mut g = PlantGuard::new(cfg);
        let (q, qd) = (*plant.q(), *plant.qd());
        let step = |g: &mut PlantGuard, answer: Option<[f64; 3]>| {
            let hold = g.hold_q(q.as_slice());
            g.period(answer.as_ref(), hold, &arm, &q, &qd, 1e-3)
        };
        let p = step(&mut g, Some([10.0, 20.0, 30.0]));
        assert!(p.accepted && p.torque == [10.0, 20.0, 30.0]);
        // Two misses: the last torque is held.
        for _ in 0..2 {
            let p = step(&mut g, None);
            assert_eq!((p.torque, p.transitions), ([10.0, 20.0, 30.0], [None; 2]));
        }
        assert_eq!(g.flags(), 0);
        // The third: safe mode, the plant's own torque (gravity at rest).
        let p = step(&mut g, None);
        assert_eq!(p.transitions, [Some(Transition::SafeMode), None]);
        let c = arm.gravity_vector(&q);
        for i in 0..3 {
            assert!((p.torque[i] - c[i]).abs() < 1e-9);
        }
        assert_eq!(g.flags(), PLANT_SAFE | PLANT_STOPPED);
        assert_eq!(g.mode_code(), 1);
        // A takeover: the torque moves by at most 1 N m per period.
        let target = [c[0] + 2.5, c[1], c[2]];
        let p = step(&mut g, Some(target));
        assert_eq!(p.transitions, [Some(Transition::Resume), None]);
        assert!((p.torque[0] - (c[0] + 1.0)).abs() < 1e-9);
        assert_eq!(g.flags(), PLANT_RESUMING | PLANT_STOPPED);
        step(&mut g, Some(target));
        let p = step(&mut g, Some(target));
        assert_eq!(p.transitions, [None, Some(Transition::Resumed)]);
        assert_eq!(p.torque, target);
        assert_eq!(g.flags(), PLANT_STOPPED, "the path stays abandoned");
        let n = g.counts;
        assert_eq!(
            (n.safe_mode_entries, n.resumes, n.safe_mode_cycles),
            (1, 1, 1)
        );
    }

    #[test]
    fn a_rejected_torque_is_replaced_by_the_safe_one_and_counts_as_a_miss() {
        let (arm, plant) = arm_at_rest();
        let mut g = PlantGuard::new(SafetyConfig {
            watchdog_misses: 2,
            ..SafetyConfig::default()
        });
        let (q, qd) = (*plant.q(), *plant.qd());
        let p = g.period(Some(&[f64::NAN, 0.0, 0.0]), [0.0; 3], &arm, &q, &qd, 1e-3);
        assert!(!p.accepted && p.torque.iter().all(|v| v.is_finite()));
        assert_eq!(g.counts.rejected_torques, 1);
        let p = g.period(Some(&[1e9, 0.0, 0.0]), [0.0; 3], &arm, &q, &qd, 1e-3);
        assert_eq!(p.transitions[0], Some(Transition::SafeMode));
        let p = g.period(Some(&[1500.0, 0.0, 0.0]), [0.0; 3], &arm, &q, &qd, 1e-3);
        assert!(p.accepted, "clamped, not rejected");
        assert_eq!(g.counts.limited_torques, 1);
    }
}
