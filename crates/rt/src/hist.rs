//! Latency histograms with fixed bounds: created before the loop, recorded
//! with saturation (no allocation, no resize), written out after it.

use hdrhistogram::Histogram;
use std::fmt::Write as _;

/// Largest trackable value: 10 s in ns. Larger values saturate.
pub const MAX_NS: u64 = 10_000_000_000;

/// A named latency histogram in nanoseconds (3 significant figures).
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    name: &'static str,
    h: Histogram<u64>,
}

/// The percentiles every report gives, in µs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th.
    pub p90: f64,
    /// 99th.
    pub p99: f64,
    /// 99.9th.
    pub p999: f64,
    /// 99.99th.
    pub p9999: f64,
    /// Largest.
    pub max: f64,
    /// Number of samples.
    pub count: u64,
}

impl LatencyHistogram {
    /// A histogram for 1 ns .. [`MAX_NS`]; allocates once, here.
    pub fn new(name: &'static str) -> Self {
        // Bounds are constants that new_with_bounds accepts.
        #[allow(clippy::unwrap_used)]
        let h = Histogram::new_with_bounds(1, MAX_NS, 3).unwrap();
        Self { name, h }
    }

    /// Its name (file stem and summary key).
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Records one value, ns (saturating at the bounds). No allocation.
    pub fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns.max(1));
    }

    /// Records a value with coordinated-omission correction for an
    /// expected interval: a stall of several periods also counts the
    /// releases it hid. No allocation (bounds are fixed).
    pub fn record_corrected(&mut self, ns: u64, interval_ns: u64) {
        let v = ns.clamp(1, MAX_NS);
        if self.h.record_correct(v, interval_ns).is_err() {
            self.h.saturating_record(v);
        }
    }

    /// Forgets every value (a window's histogram, reused). No allocation.
    pub fn reset(&mut self) {
        self.h.reset();
    }

    /// Number of values recorded.
    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// The standard percentiles, µs.
    pub fn percentiles(&self) -> Percentiles {
        let q = |p: f64| self.h.value_at_quantile(p) as f64 / 1e3;
        Percentiles {
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: self.h.max() as f64 / 1e3,
            count: self.h.len(),
        }
    }

    /// Every recorded bucket as (value, count), value in ns (the bucket's
    /// highest equivalent value), ascending: a mergeable form, which
    /// [`LatencyHistogram::add_counts`] records back into the same buckets.
    /// Allocates: after the loop only.
    pub fn counts(&self) -> Vec<(u64, u64)> {
        self.h
            .iter_recorded()
            .map(|v| (v.value_iterated_to(), v.count_at_value()))
            .collect()
    }

    /// Adds (value ns, count) pairs, as [`LatencyHistogram::counts`] gives
    /// them (saturating at the bounds): merges another histogram's counts.
    pub fn add_counts(&mut self, counts: &[(u64, u64)]) {
        for &(v, n) in counts {
            self.h.saturating_record_n(v.clamp(1, MAX_NS), n);
        }
    }

    /// Adds every value of `other`: the merge of two histograms (a run's
    /// windows into a longer one). No allocation: both have the same fixed
    /// bounds.
    pub fn add(&mut self, other: &Self) {
        if self.h.add(&other.h).is_err() {
            // Not reached with equal bounds; kept exact all the same.
            self.add_counts(&other.counts());
        }
    }

    /// HdrHistogram's percentile-distribution text (.hgrm), values in µs,
    /// as HistogramLogProcessor prints it. Allocates: after the loop only.
    pub fn to_hgrm(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>12} {:>14} {:>10} {:>14}\n",
            "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
        );
        let mut total = 0u64;
        for v in self.h.iter_quantiles(5) {
            total += v.count_since_last_iteration();
            let q = v.quantile_iterated_to();
            let value = v.value_iterated_to() as f64 / 1e3;
            if q < 1.0 {
                let _ = writeln!(
                    s,
                    "{value:12.3} {q:2.12} {total:10} {:14.2}",
                    1.0 / (1.0 - q)
                );
            } else {
                let _ = writeln!(s, "{value:12.3} {q:2.12} {total:10}");
            }
        }
        let _ = writeln!(
            s,
            "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
            self.h.mean() / 1e3,
            self.h.stdev() / 1e3
        );
        let _ = writeln!(
            s,
            "#[Max     = {:12.3}, Total count    = {:12}]",
            self.h.max() as f64 / 1e3,
            self.h.len()
        );
        let _ = writeln!(
            s,
            "#[Buckets = {:12}, SubBuckets     = {:12}]",
            self.h.buckets(),
            self.h.distinct_values()
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_saturation() {
        let mut h = LatencyHistogram::new("x");
        for v in 1..=1000u64 {
            h.record(v * 1000); // 1 .. 1000 us
        }
        h.record(u64::MAX); // saturates, does not fail
        let p = h.percentiles();
        assert_eq!(p.count, 1001);
        // Three significant figures: within 0.5 % of the true median.
        assert!((p.p50 - 500.0).abs() < 2.5, "{p:?}");
        assert!(p.max >= 9.9e6, "saturated at 10 s: {p:?}");
    }

    #[test]
    fn counts_merge_into_the_same_histogram() {
        let (mut a, mut b, mut both) = (
            LatencyHistogram::new("a"),
            LatencyHistogram::new("b"),
            LatencyHistogram::new("both"),
        );
        for v in 1..=500u64 {
            a.record(v * 997);
            both.record(v * 997);
        }
        for v in 1..=300u64 {
            b.record(v * 5003 + 17);
            both.record(v * 5003 + 17);
        }
        let mut merged = LatencyHistogram::new("m");
        merged.add_counts(&a.counts());
        merged.add_counts(&b.counts());
        assert_eq!(merged.percentiles(), both.percentiles());
        assert_eq!(merged.counts(), both.counts());
        assert_eq!(merged.count(), 800);
    }

    #[test]
    fn coordinated_omission_fills_in_hidden_releases() {
        let mut h = LatencyHistogram::new("x");
        h.record_corrected(5_000_000, 1_000_000); // a 5 ms stall at 1 kHz
        assert_eq!(h.count(), 5, "the stall hid 4 more late releases");
    }

    #[test]
    fn hgrm_has_the_header_rows_and_footer() {
        let mut h = LatencyHistogram::new("x");
        for v in 1..=100u64 {
            h.record(v * 10_000);
        }
        let text = h.to_hgrm();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].contains("Value") && lines[0].contains("1/(1-Percentile)"));
        assert!(text.contains("#[Max     =") && text.contains("Total count    =          100]"));
        // Rows parse: value, percentile, count.
        let rows: Vec<Vec<f64>> = lines[2..]
            .iter()
            .take_while(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        assert!(rows.len() > 10);
        assert!(
            rows.windows(2)
                .all(|w| w[0][1] <= w[1][1] && w[0][0] <= w[1][0])
        );
        assert_eq!(rows.last().unwrap()[2], 100.0);
    }
}
