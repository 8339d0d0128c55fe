//! Axes: data ranges, ticks, number formats with a power of ten in the
//! title, and thinning long series to the pixels they cover.

use super::*;

// ------------------------------------------------------------------- axes

/// Whether `v` can be drawn.
pub(super) fn plottable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_PLOTTED
}

/// The range of the plottable `values`, widened by `pad` of its span on
/// each side; a sensible range when they are constant or there are none.
pub(super) fn data_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|&v| plottable(v))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let mag = lo.abs().max(hi.abs());
    if mag < 1e-200 {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-9 * mag {
        // Constant (to rounding): a range of ±5 % around it.
        let half = 0.05 * mag;
        return (lo - half, hi + half);
    }
    (lo - pad * span, hi + pad * span)
}

/// Widens one of the two ranges so that `x span / y span == aspect`.
pub(super) fn equalise(xr: &mut (f64, f64), yr: &mut (f64, f64), aspect: f64) {
    let (dx, dy) = (xr.1 - xr.0, yr.1 - yr.0);
    if dx / dy < aspect {
        let grow = (dy * aspect - dx) / 2.0;
        *xr = (xr.0 - grow, xr.1 + grow);
    } else {
        let grow = (dx / aspect - dy) / 2.0;
        *yr = (yr.0 - grow, yr.1 + grow);
    }
}

/// How tick labels of one axis are written: a common power of ten moved
/// into the axis title when the values are very small or large, and enough
/// decimals to tell ticks apart.
pub(super) struct AxisFormat {
    /// Power of ten moved into the axis description (0: none).
    pub(super) exp: i32,
    /// Decimals of the scaled tick labels.
    pub(super) decimals: usize,
}

impl AxisFormat {
    pub(super) fn new(lo: f64, hi: f64) -> Self {
        let mag = lo.abs().max(hi.abs());
        let exp = if mag > 0.0 && !(1e-2..1e4).contains(&mag) {
            mag.log10().floor() as i32
        } else {
            0
        };
        let scale = 10f64.powi(exp);
        // Ticks are about a tenth of the span apart.
        let step = (hi - lo) / scale / 10.0;
        let decimals = if step > 0.0 && step.is_finite() {
            (-step.log10().floor()).clamp(0.0, 8.0) as usize
        } else {
            2
        };
        Self { exp, decimals }
    }

    pub(super) fn format(&self, v: f64) -> String {
        let scaled = v / 10f64.powi(self.exp);
        let text = format!("{scaled:.*}", self.decimals);
        // No "-0.00".
        if text
            .trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            text.trim_start_matches('-').to_string()
        } else {
            text
        }
    }

    /// `desc` with the common factor in its unit, e.g. "v (m)" →
    /// "v (10⁻⁴ m)" (or appended when `desc` has no unit in parentheses).
    pub(super) fn describe(&self, desc: &str) -> String {
        if self.exp == 0 {
            return desc.to_string();
        }
        let power = format!("10{}", superscript(self.exp));
        match (desc.rfind('('), desc.ends_with(')')) {
            (Some(open), true) => {
                format!("{}{power} {}", &desc[..=open], &desc[open + 1..])
            }
            _ => format!("{desc} (×{power})"),
        }
    }
}

/// `n` in superscript digits, e.g. -4 → "⁻⁴".
pub(super) fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let sign = if n < 0 { "⁻" } else { "" };
    let digits: String = n
        .unsigned_abs()
        .to_string()
        .bytes()
        .map(|b| DIGITS[usize::from(b - b'0')])
        .collect();
    format!("{sign}{digits}")
}

/// Cuts a time series down to at most four points (first, lowest, highest,
/// last) per `buckets`-th of the time range: the same picture at that
/// resolution, with far fewer points for long runs.
pub(super) fn decimate(
    points: &[(f64, f64)],
    (t0, t1): (f64, f64),
    buckets: usize,
) -> Vec<(f64, f64)> {
    let width = (t1 - t0) / buckets as f64;
    if points.len() <= 2 * buckets || !width.is_finite() || width <= 0.0 {
        return points.to_vec();
    }
    let bucket = |t: f64| ((t - t0) / width).floor() as i64;
    let mut out = Vec::with_capacity(4 * buckets);
    let mut i = 0;
    while i < points.len() {
        let b = bucket(points[i].0);
        let (start, mut lo, mut hi) = (i, i, i);
        while i < points.len() && bucket(points[i].0) == b {
            if points[i].1 < points[lo].1 {
                lo = i;
            }
            if points[i].1 > points[hi].1 {
                hi = i;
            }
            i += 1;
        }
        let mut keep = [start, lo, hi, i - 1];
        keep.sort_unstable();
        let mut last = None;
        for k in keep {
            if last != Some(k) {
                out.push(points[k]);
                last = Some(k);
            }
        }
    }
    out
}

/// Time buckets for [`decimate`]: about two per pixel column.
pub(super) const TIME_BUCKETS: usize = 3000;
