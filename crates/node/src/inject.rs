//! Fault injection for tests and demonstrations (`--inject`, off by
//! default): each process can drop, delay or corrupt what it publishes,
//! stall once, or die at a given period as `kill -9` would.
//!
//! ```text
//! --inject drop=0.1,delay=0.05:2ms,nan=0.01,stall=1s:300ms,exit=1500,seed=7
//! ```
//!
//! - `drop=P`: a fraction P of the samples is not published;
//! - `delay=P:D`: a fraction P is published D late (`us`, `ms` or `s`);
//! - `nan=P`: a fraction P carries NaN in place of its values;
//! - `stall=T:D`: at simulated time T the process stops for D, once;
//! - `exit=K`: the process kills itself with SIGKILL at period K (or at
//!   the first period after K that it sees: a controller that fell behind
//!   reads only the newest state and may never see K itself);
//! - `seed=N`: the random choices' seed (default 1), so runs repeat.

use anyhow::{Result, bail};
use std::str::FromStr;

/// What to inject, parsed from `--inject`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultSpec {
    /// Fraction of samples not published.
    pub drop: f64,
    /// Fraction of samples published late, and by how much (ns).
    pub delay: (f64, u64),
    /// Fraction of samples corrupted with NaN.
    pub nan: f64,
    /// Stall once at this simulated time (s) for this long (ns).
    pub stall: Option<(f64, u64)>,
    /// Kill this process at this period.
    pub exit_at: Option<u64>,
    /// Seed of the random choices.
    pub seed: u64,
}

fn duration_ns(text: &str, key: &str) -> Result<u64> {
    let (num, scale) = if let Some(v) = text.strip_suffix("us") {
        (v, 1e3)
    } else if let Some(v) = text.strip_suffix("ms") {
        (v, 1e6)
    } else if let Some(v) = text.strip_suffix('s') {
        (v, 1e9)
    } else {
        bail!("--inject {key}: `{text}` needs a unit (us, ms or s)")
    };
    match num.parse::<f64>() {
        Ok(v) if (0.0..=3600.0).contains(&v) => Ok((v * scale) as u64),
        _ => bail!("--inject {key}: `{text}` is not a duration of 0 to 3600 s"),
    }
}

fn fraction(text: &str, key: &str) -> Result<f64> {
    match text.parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => bail!("--inject {key}: `{text}` is not a fraction in [0, 1]"),
    }
}

fn pair<'a>(text: &'a str, key: &str) -> Result<(&'a str, &'a str)> {
    text.split_once(':')
        .ok_or_else(|| anyhow::anyhow!("--inject {key}: expected {key}=A:B, got `{text}`"))
}

impl FromStr for FaultSpec {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        let mut spec = FaultSpec {
            seed: 1,
            ..FaultSpec::default()
        };
        for item in s.split(',').filter(|i| !i.is_empty()) {
            let Some((key, value)) = item.split_once('=') else {
                bail!("--inject: expected key=value, got `{item}`");
            };
            match key {
                "drop" => spec.drop = fraction(value, key)?,
                "nan" => spec.nan = fraction(value, key)?,
                "delay" => {
                    let (p, d) = pair(value, key)?;
                    spec.delay = (fraction(p, key)?, duration_ns(d, key)?);
                }
                "stall" => {
                    let (t, d) = pair(value, key)?;
                    let at = duration_ns(t, key)? as f64 / 1e9;
                    spec.stall = Some((at, duration_ns(d, key)?));
                }
                "exit" => match value.parse::<u64>() {
                    Ok(k) => spec.exit_at = Some(k),
                    Err(_) => bail!("--inject exit: `{value}` is not a period number"),
                },
                "seed" => match value.parse::<u64>() {
                    Ok(n) => spec.seed = n,
                    Err(_) => bail!("--inject seed: `{value}` is not an unsigned integer"),
                },
                other => bail!(
                    "--inject: unknown fault `{other}` (known: drop, delay, nan, stall, exit, seed)"
                ),
            }
        }
        Ok(spec)
    }
}

/// What to do to this period's sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Fault {
    /// Do not publish it.
    pub drop: bool,
    /// Publish it this late, ns (0: on time).
    pub delay_ns: u64,
    /// Replace its values with NaN.
    pub nan: bool,
    /// Stop for this long before anything else, ns (0: no stall).
    pub stall_ns: u64,
    /// Kill the process now.
    pub exit: bool,
}

/// Draws the faults period by period. No allocation.
#[derive(Debug, Clone)]
pub struct Injector {
    spec: FaultSpec,
    rng: oorandom::Rand64,
    stalled: bool,
    /// Faults injected so far: dropped, delayed, corrupted, stalls.
    pub counts: [u64; 4],
}

impl Injector {
    /// An injector for `spec`.
    pub fn new(spec: FaultSpec) -> Self {
        Self {
            spec,
            rng: oorandom::Rand64::new(u128::from(spec.seed)),
            stalled: false,
            counts: [0; 4],
        }
    }

    /// The faults of period `k` at simulated time `t`.
    pub fn next(&mut self, k: u64, t: f64) -> Fault {
        let mut f = Fault {
            exit: self.spec.exit_at.is_some_and(|at| k >= at),
            ..Fault::default()
        };
        if let Some((at, d)) = self.spec.stall
            && !self.stalled
            && t >= at
        {
            self.stalled = true;
            f.stall_ns = d;
            self.counts[3] += 1;
        }
        // Always three draws, so one fault's rate does not shift another's.
        let (a, b, c) = (
            self.rng.rand_float(),
            self.rng.rand_float(),
            self.rng.rand_float(),
        );
        f.drop = a < self.spec.drop;
        if !f.drop && b < self.spec.delay.0 {
            f.delay_ns = self.spec.delay.1;
        }
        f.nan = !f.drop && c < self.spec.nan;
        self.counts[0] += u64::from(f.drop);
        self.counts[1] += u64::from(f.delay_ns > 0);
        self.counts[2] += u64::from(f.nan);
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_parses_and_bad_items_are_named() {
        let s: FaultSpec = "drop=0.1,delay=0.05:2ms,nan=0.01,stall=1s:300ms,exit=1500,seed=7"
            .parse()
            .unwrap();
        assert_eq!(s.drop, 0.1);
        assert_eq!(s.delay, (0.05, 2_000_000));
        assert_eq!(s.stall, Some((1.0, 300_000_000)));
        assert_eq!((s.exit_at, s.seed), (Some(1500), 7));
        for (bad, word) in [
            ("drop=2", "drop"),
            ("delay=0.1", "delay"),
            ("delay=0.1:5", "unit"),
            ("stall=1s:-1ms", "stall"),
            ("boom=1", "boom"),
            ("exit=x", "exit"),
        ] {
            let e = bad.parse::<FaultSpec>().unwrap_err().to_string();
            assert!(e.contains(word), "{bad}: {e}");
        }
    }

    #[test]
    fn fractions_come_out_near_their_rates_and_repeat_with_the_seed() {
        let spec: FaultSpec = "drop=0.2,nan=0.1,stall=0.5s:1ms".parse().unwrap();
        let run = || {
            let mut inj = Injector::new(spec);
            let v: Vec<Fault> = (0..10_000).map(|k| inj.next(k, k as f64 * 1e-3)).collect();
            (v, inj.counts)
        };
        let (a, counts) = run();
        assert_eq!(a, run().0);
        assert!((1800..2200).contains(&counts[0]), "{counts:?}");
        // NaN only on published samples: 10 % of the 80 %.
        assert!((650..950).contains(&counts[2]), "{counts:?}");
        assert_eq!(counts[3], 1);
        assert_eq!(a.iter().position(|f| f.stall_ns > 0), Some(500));
    }

    #[test]
    fn exit_fires_at_its_period_or_the_first_one_seen_after_it() {
        let spec: FaultSpec = "exit=300".parse().unwrap();
        let exits = |periods: &[u64]| {
            let mut inj = Injector::new(spec);
            periods
                .iter()
                .map(|&k| inj.next(k, k as f64 * 1e-3).exit)
                .collect::<Vec<_>>()
        };
        assert_eq!(exits(&[298, 299, 300]), [false, false, true]);
        // A controller that fell behind skips 300: it exits at 302.
        assert_eq!(exits(&[298, 299, 302]), [false, false, true]);
    }
}
