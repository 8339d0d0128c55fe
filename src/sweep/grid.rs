//! The grid of a sweep: two axes of scales (`LO:HI:N`, N evenly spaced
//! values from LO to HI) and the compensator settings, and the points in
//! the order they are run and tabled.

use super::point::Point;
use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// N evenly spaced scales from `lo` to `hi` inclusive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// First value.
    pub lo: f64,
    /// Last value.
    pub hi: f64,
    /// Number of values (1: `lo`, which then equals `hi`).
    pub count: usize,
}

impl Axis {
    /// Checks the axis: finite, positive scales, `lo < hi` with at least
    /// two values, or one value (`lo == hi`, count 1). `name` names it in
    /// the message.
    pub fn validate(&self, name: &str) -> Result<()> {
        let Self { lo, hi, count } = *self;
        if !(lo.is_finite() && hi.is_finite()) {
            bail!("{name} {self}: the scales must be finite numbers");
        }
        if !(lo > 0.0) {
            bail!("{name} {self}: a scale must be positive, got {lo}");
        }
        if count == 0 {
            bail!("{name} {self}: the range is empty (0 values)");
        }
        if hi < lo {
            bail!(
                "{name} {self}: the range is inverted (from {lo} down to {hi}); write LO:HI:N with LO < HI"
            );
        }
        if count == 1 && hi != lo {
            bail!(
                "{name} {self}: one value cannot span {lo} to {hi}; write {lo} alone or give N >= 2"
            );
        }
        if count > 1 && hi == lo {
            bail!(
                "{name} {self}: the range is empty ({count} values from {lo} to itself); write {lo} alone"
            );
        }
        if count > 10_000 {
            bail!("{name} {self}: at most 10000 values per axis");
        }
        Ok(())
    }

    /// The values, rounded to 12 decimals so that a grid through 0.75
    /// holds 0.75 itself (the paper's case, bit for bit), not 0.75 plus a
    /// rounding error of the step.
    pub fn values(&self) -> Vec<f64> {
        if self.count == 1 {
            return vec![self.lo];
        }
        let n = (self.count - 1) as f64;
        (0..self.count)
            .map(|i| {
                let (a, b) = ((n - i as f64) / n, i as f64 / n);
                let v = a * self.lo + b * self.hi;
                // Exactly the parsed decimal when v is one to 12 places.
                (v * 1e12).round() / 1e12
            })
            .collect()
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.count == 1 && self.lo == self.hi {
            write!(f, "{}", self.lo)
        } else {
            write!(f, "{}:{}:{}", self.lo, self.hi, self.count)
        }
    }
}

impl FromStr for Axis {
    type Err = anyhow::Error;

    /// `LO:HI:N`, or a single scale `X` (= `X:X:1`). Only the syntax is
    /// checked here; [`Axis::validate`] checks the values.
    fn from_str(s: &str) -> Result<Self> {
        let num = |t: &str| {
            t.trim().parse::<f64>().map_err(|_| {
                anyhow::anyhow!("`{s}`: `{t}` is not a number (write LO:HI:N, e.g. 0.3:1.7:29)")
            })
        };
        let parts: Vec<&str> = s.split(':').collect();
        match parts.as_slice() {
            [x] => {
                let v = num(x)?;
                Ok(Self { lo: v, hi: v, count: 1 })
            }
            [lo, hi, n] => Ok(Self {
                lo: num(lo)?,
                hi: num(hi)?,
                count: n.trim().parse().map_err(|_| {
                    anyhow::anyhow!("`{s}`: the count `{n}` is not a whole number (write LO:HI:N, e.g. 0.3:1.7:29)")
                })?,
            }),
            _ => bail!("`{s}` is not a range: write LO:HI:N (e.g. 0.3:1.7:29) or one scale"),
        }
    }
}

/// Which compensator settings a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compensator {
    /// Without the robust compensator only.
    Off,
    /// With it only.
    On,
    /// Both: every (mass, stiffness) twice.
    Both,
}

impl Compensator {
    /// The switch settings, off first.
    pub fn settings(self) -> &'static [bool] {
        match self {
            Self::Off => &[false],
            Self::On => &[true],
            Self::Both => &[false, true],
        }
    }
}

impl FromStr for Compensator {
    type Err = anyhow::Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "off" => Ok(Self::Off),
            "on" => Ok(Self::On),
            "both" => Ok(Self::Both),
            _ => bail!("`{s}`: the compensator setting must be on, off or both"),
        }
    }
}

/// A sweep's grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// The computed model's mass scales.
    pub mass: Axis,
    /// Its stiffness scales.
    pub stiffness: Axis,
    /// The compensator settings.
    pub compensator: Compensator,
}

impl Grid {
    /// Checks both axes (the messages name `--mass` and `--stiffness`).
    pub fn validate(&self) -> Result<()> {
        self.mass.validate("--mass")?;
        self.stiffness.validate("--stiffness")
    }

    /// Every point: compensator off before on, then stiffness, then mass
    /// (mass varies fastest).
    pub fn points(&self) -> Vec<Point> {
        let (ms, ss) = (self.mass.values(), self.stiffness.values());
        let mut out = Vec::with_capacity(ms.len() * ss.len() * 2);
        for &compensator in self.compensator.settings() {
            for &stiffness_scale in &ss {
                for &mass_scale in &ms {
                    out.push(Point {
                        mass_scale,
                        stiffness_scale,
                        compensator,
                    });
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(s: &str) -> Result<Axis> {
        let a: Axis = s.parse()?;
        a.validate("--mass")?;
        Ok(a)
    }

    #[test]
    fn the_issues_grid_holds_the_paper_cases_exactly() {
        let m = axis("0.3:1.7:29").unwrap().values();
        let s = axis("0.5:1.5:21").unwrap().values();
        assert_eq!((m.len(), s.len()), (29, 21));
        assert_eq!((m[0], m[28], s[0], s[20]), (0.3, 1.7, 0.5, 1.5));
        assert!(m.contains(&0.75) && m.contains(&1.0));
        assert!(s.contains(&1.0) && s.contains(&1.25));
        assert_eq!(m[9], 0.75);
        assert_eq!(axis("0.75").unwrap().values(), [0.75]);
    }

    #[test]
    fn bad_ranges_are_refused_with_the_reason() {
        let err = |s: &str| format!("{:#}", axis(s).unwrap_err());
        assert!(err("1.5:0.5:3").contains("inverted"));
        assert!(err("0.5:1.5:0").contains("empty"));
        assert!(err("1:1:3").contains("empty"));
        assert!(err("0:1:3").contains("positive"));
        assert!(err("-0.5:1:3").contains("positive"));
        assert!(err("0.5:1.5:1").contains("one value"));
        assert!(err("0.5:1.5").contains("LO:HI:N"));
        assert!(err("a:1:3").contains("not a number"));
        assert!(err("0.5:1:x").contains("whole number"));
        assert!(err("nan:1:3").contains("finite"));
        for s in ["1.5:0.5:3", "0:1:3", "0.5:1.5"] {
            assert_eq!(err(s).lines().count(), 1, "{s}");
        }
    }

    #[test]
    fn points_run_off_then_on_with_mass_fastest() {
        let g = Grid {
            mass: "0.5:1:3".parse().unwrap(),
            stiffness: "1:1.25:2".parse().unwrap(),
            compensator: Compensator::Both,
        };
        let p = g.points();
        assert_eq!(p.len(), 12);
        assert_eq!((p[0].mass_scale, p[0].stiffness_scale), (0.5, 1.0));
        assert_eq!((p[1].mass_scale, p[3].stiffness_scale), (0.75, 1.25));
        assert!(!p[5].compensator && p[6].compensator);
        assert_eq!("both".parse::<Compensator>().unwrap(), Compensator::Both);
        assert!("maybe".parse::<Compensator>().is_err());
    }
}
