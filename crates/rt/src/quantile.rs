//! A running quantile in two integers ([`QuantileTracker`]).

/// The least step, in the samples' unit (ns for times): a tracker of
/// samples that are all alike still moves.
const MIN_STEP: i64 = 250;

/// A running quantile of a heavy-tailed quantity (a wake-up's lateness, a
/// sample's arrival) in two integers: no buffer, no allocation.
///
/// Each sample moves the estimate towards the quantile by a step of a
/// quarter of the samples' mean distance from it, up for a sample above
/// by `percent` of the step, down for one below by the rest, so it
/// settles where `percent` of the samples lie below. One wild sample moves
/// it by one step only: where a VM's jitter has a heavy tail, a mean would
/// be pulled late by it and a mean plus deviations would be far too wide.
///
/// ```
/// use flexloop_rt::QuantileTracker;
/// let mut p90 = QuantileTracker::new(90, 0);
/// for k in 0..2_000i64 {
///     p90.observe((k * 37) % 100 * 1_000); // 0 ..= 99 us, evenly, in ns
/// }
/// assert!((80_000..=98_000).contains(&p90.value()), "{}", p90.value());
/// ```
///
/// Small and `Copy`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QuantileTracker {
    value: i64,
    spread: i64,
    percent: i64,
}

impl QuantileTracker {
    /// A tracker of the `percent` quantile (clamped to 1..=99) starting
    /// at `start`.
    pub const fn new(percent: i64, start: i64) -> Self {
        let percent = if percent < 1 {
            1
        } else if percent > 99 {
            99
        } else {
            percent
        };
        Self {
            value: start,
            spread: 0,
            percent,
        }
    }

    /// Starts again at `value`, the spread forgotten.
    pub fn reset(&mut self, value: i64) {
        self.value = value;
        self.spread = 0;
    }

    /// The estimate.
    pub const fn value(&self) -> i64 {
        self.value
    }

    /// The samples' mean distance from the estimate.
    pub const fn spread(&self) -> i64 {
        self.spread
    }

    /// One step towards the quantile on sample `x`.
    pub fn observe(&mut self, x: i64) {
        let step = (self.spread / 4).max(MIN_STEP);
        if x > self.value {
            self.value = self
                .value
                .saturating_add(step.saturating_mul(self.percent) / 100);
        } else {
            self.value = self
                .value
                .saturating_sub(step.saturating_mul(100 - self.percent) / 100);
        }
        let distance = x.saturating_sub(self.value).saturating_abs();
        self.spread += (distance - self.spread) / 8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_settles_at_the_median_and_a_wild_sample_moves_it_one_step() {
        let mut m = QuantileTracker::new(50, 0);
        for k in 0..4_000i64 {
            m.observe(10_000 + (k % 11 - 5) * 1_000);
        }
        assert!((9_000..=11_000).contains(&m.value()), "{}", m.value());
        let before = m.value();
        m.observe(1_000_000_000);
        assert!(m.value() - before <= m.spread().max(4 * MIN_STEP), "{m:?}");
    }

    #[test]
    fn a_high_quantile_sits_in_the_tail() {
        let mut p90 = QuantileTracker::new(90, 0);
        // 9 of 10 at 10 us, 1 of 10 at 100 us: the p90 is near 10 us,
        // the p95 would be in the tail.
        for k in 0..4_000i64 {
            p90.observe(if k % 10 == 9 { 100_000 } else { 10_000 });
        }
        assert!(p90.value() < 60_000, "{p90:?}");
        assert!(p90.value() > 9_000, "{p90:?}");
        // Extreme samples saturate, never wrap.
        let mut t = QuantileTracker::new(99, i64::MAX - 1);
        t.observe(i64::MIN);
        t.observe(i64::MAX);
        assert!(t.value() > 0);
    }
}
