//! The measured state of the arm, as the plant's sensors report it and the
//! controller consumes it: plain arrays, so that it crosses a process or a
//! C boundary unchanged.

/// Joint and flexible coordinates with their rates, plus the end point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement<const D: usize> {
    /// Generalized coordinates q (joint angles, then flexible coordinates).
    pub q: [f64; D],
    /// Their rates.
    pub qd: [f64; D],
    /// End-point position z_n (deformed tip of link 3), m.
    pub tip: [f64; 3],
    /// End-point velocity, m/s.
    pub tip_vel: [f64; 3],
}

impl<const D: usize> Measurement<D> {
    /// All zeros.
    pub const fn zeros() -> Self {
        Self {
            q: [0.0; D],
            qd: [0.0; D],
            tip: [0.0; 3],
            tip_vel: [0.0; 3],
        }
    }

    /// True if every value is finite.
    pub fn is_finite(&self) -> bool {
        self.q
            .iter()
            .chain(self.qd.iter())
            .chain(self.tip.iter())
            .chain(self.tip_vel.iter())
            .all(|v| v.is_finite())
    }
}
