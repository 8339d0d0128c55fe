//! What `flexloop bench` reports: every measured loop as a [`Section`],
//! the ratios of flexloop's figures to their floors, and the performance
//! targets of docs/performance.md checked against them. Plain data with
//! serde, so the terminal tables and `--json` say the same.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Percentiles of one histogram, µs (the keys of `percentiles_json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pct {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    #[serde(rename = "p99.9")]
    pub p999: f64,
    /// 99.99th percentile.
    #[serde(rename = "p99.99")]
    pub p9999: f64,
    /// Largest value.
    pub max: f64,
    /// Values recorded.
    pub count: u64,
}

/// Column names of [`Pct::values`].
pub const PCT_NAMES: [&str; 6] = ["p50", "p90", "p99", "p99.9", "p99.99", "max"];

impl Pct {
    /// p50, p90, p99, p99.9, p99.99, max.
    pub fn values(&self) -> [f64; 6] {
        [
            self.p50, self.p90, self.p99, self.p999, self.p9999, self.max,
        ]
    }
}

/// What was measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// The bare periodic timer thread.
    TimerFloor,
    /// cyclictest (rt-tests) with the timer floor's settings.
    Cyclictest,
    /// Raw iceoryx2 ping-pong between two processes.
    Iceoryx2,
    /// The same ping-pong over a Unix datagram socket.
    Uds,
    /// flexloop's plant and controller processes, real control law.
    Flexloop,
    /// flexloop with the controller answering zero torque.
    FlexloopNullLaw,
}

impl Kind {
    /// Its name in the tables.
    pub fn label(self) -> &'static str {
        match self {
            Kind::TimerFloor => "OS timer floor",
            Kind::Cyclictest => "cyclictest",
            Kind::Iceoryx2 => "iceoryx2 ping-pong",
            Kind::Uds => "Unix socket ping-pong",
            Kind::Flexloop => "flexloop",
            Kind::FlexloopNullLaw => "flexloop, null law",
        }
    }
}

/// One measured loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Section {
    /// What it is.
    pub kind: Kind,
    /// Wake-up strategy; for a timer floor, that of the loops measured
    /// right after it (the floor they are compared with).
    pub wake: Option<String>,
    /// Periods run (the handshake included, except for the timer floor,
    /// which has none).
    pub cycles: u64,
    /// Replies later than release + deadline; for the timer floor,
    /// wake-ups later than the deadline.
    pub deadline_misses: u64,
    /// Periods the timer skipped after overruns.
    pub skipped_periods: u64,
    /// Replies to older periods, discarded.
    pub stale: u64,
    /// Histograms by name, µs: `wakeup` or `plant_wakeup`, `round_trip`,
    /// and flexloop's others.
    pub latency_us: BTreeMap<String, Pct>,
    /// What the real-time setup got.
    pub rt: serde_json::Value,
    /// Where its .hgrm files are (relative to the output directory).
    pub dir: String,
    /// With interleaved slices: the spread of each histogram's per-slice
    /// percentiles.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub spread: BTreeMap<String, Spread>,
    /// What the hypervisor stole from the machine's CPUs while it ran, ms,
    /// all CPUs together (/proc/stat; 0 where the kernel does not say).
    #[serde(default)]
    pub steal_ms: f64,
}

/// How one histogram's percentiles varied over the slices it was merged
/// from, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Slices merged.
    pub slices: usize,
    /// Lowest and highest per-slice p50.
    pub p50: [f64; 2],
    /// Lowest and highest per-slice p99.
    pub p99: [f64; 2],
}

impl Section {
    /// The wake-up histogram (the ping's, the plant's or the timer's).
    pub fn wakeup(&self) -> Option<&Pct> {
        self.latency_us
            .get("wakeup")
            .or_else(|| self.latency_us.get("plant_wakeup"))
    }

    /// The round trip histogram.
    pub fn round_trip(&self) -> Option<&Pct> {
        self.latency_us.get("round_trip")
    }

    /// The name of the wake-up histogram's file stem.
    pub fn wakeup_name(&self) -> &'static str {
        if self.latency_us.contains_key("plant_wakeup") {
            "plant_wakeup"
        } else {
            "wakeup"
        }
    }

    /// A timer floor: flexloop's own or cyclictest.
    pub fn is_floor(&self) -> bool {
        matches!(self.kind, Kind::TimerFloor | Kind::Cyclictest)
    }

    /// Its name and wake-up strategy, for a table row.
    pub fn title(&self) -> String {
        match &self.wake {
            Some(w) => format!("{} [{w}]", self.kind.label()),
            None => self.kind.label().to_string(),
        }
    }
}

/// A figure divided by its floor's, percentile by percentile.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Ratio {
    /// What over what.
    pub what: String,
    /// Wake-up strategy of both.
    pub wake: Option<String>,
    /// p50, p90, p99, p99.9, p99.99 and max ratios.
    pub ratios: BTreeMap<String, f64>,
}

/// One performance target of issue 5, checked.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Target {
    /// The target in words.
    pub target: String,
    /// Wake-up strategy.
    pub wake: String,
    /// The measured ratio (or count).
    pub value: f64,
    /// Its limit.
    pub limit: f64,
    /// Whether it was met.
    pub met: bool,
}

/// The wake-up floor of strategy `wake`: of the timer floor and
/// cyclictest measured with it, the one with the lower wake-up p99 (the
/// timer floor on a tie or without cyclictest).
pub fn wake_floor<'a>(sections: &'a [Section], wake: &Option<String>) -> Option<&'a Section> {
    let p99 = |s: &Section| s.wakeup().map_or(f64::INFINITY, |p| p.p99);
    let mut best: Option<&Section> = None;
    for s in sections.iter().filter(|s| s.is_floor() && &s.wake == wake) {
        if best.is_none_or(|b| p99(s) < p99(b)) {
            best = Some(s);
        }
    }
    best
}

/// The floor of strategy `wake`'s deadline misses: cyclictest with as many
/// timers as the loops sleep on (issue 24's rule), where it ran; else
/// none, and the wake-up floor serves.
pub fn miss_floor<'a>(sections: &'a [Section], wake: &Option<String>) -> Option<&'a Section> {
    sections
        .iter()
        .find(|s| s.kind == Kind::Cyclictest && &s.wake == wake)
}

/// Which floor each strategy's wake-ups are compared with, and why.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FloorChoice {
    /// Wake-up strategy.
    pub wake: Option<String>,
    /// The floor chosen.
    pub floor: Kind,
    /// Its wake-up p99, µs.
    pub p99: f64,
    /// The other floors' wake-up p99, µs, by kind.
    pub others_p99: BTreeMap<String, f64>,
}

/// The floors chosen, one per strategy with a floor.
pub fn floor_choices(sections: &[Section]) -> Vec<FloorChoice> {
    let mut out: Vec<FloorChoice> = Vec::new();
    for s in sections.iter().filter(|s| s.is_floor()) {
        if out.iter().any(|c| c.wake == s.wake) {
            continue;
        }
        let Some(f) = wake_floor(sections, &s.wake) else {
            continue;
        };
        let others_p99 = sections
            .iter()
            .filter(|o| o.is_floor() && o.wake == s.wake && o.kind != f.kind)
            .filter_map(|o| Some((o.kind.label().to_string(), o.wakeup()?.p99)))
            .collect();
        out.push(FloorChoice {
            wake: s.wake.clone(),
            floor: f.kind,
            p99: f.wakeup().map_or(f64::NAN, |p| p.p99),
            others_p99,
        });
    }
    out
}

/// One line per choice: which floor, by what p99.
pub fn floor_lines(choices: &[FloorChoice]) -> String {
    let mut s = String::new();
    for c in choices {
        let wake = c.wake.as_deref().unwrap_or("-");
        let others: Vec<String> = c
            .others_p99
            .iter()
            .map(|(k, v)| format!("{k} {v:.1}"))
            .collect();
        let _ = writeln!(
            s,
            "wake-up floor [{wake}]: {} (p99 {:.1} µs{}{})",
            c.floor.label(),
            c.p99,
            if others.is_empty() { "" } else { "; " },
            others.join(", ")
        );
    }
    s
}

fn ratio_of(what: String, wake: &Option<String>, a: &Pct, b: &Pct) -> Ratio {
    let ratios = PCT_NAMES
        .iter()
        .zip(a.values().iter().zip(b.values()))
        .map(|(n, (x, y))| (n.to_string(), if y > 0.0 { x / y } else { f64::NAN }))
        .collect();
    Ratio {
        what,
        wake: wake.clone(),
        ratios,
    }
}

/// The ratios of every wake-up strategy's figures to their floors.
pub fn ratios(sections: &[Section]) -> Vec<Ratio> {
    let mut out = Vec::new();
    let find = |k: Kind, w: &Option<String>| sections.iter().find(|s| s.kind == k && &s.wake == w);
    let mut wakes: Vec<&Option<String>> = Vec::new();
    for s in sections {
        if !wakes.contains(&&s.wake) {
            wakes.push(&s.wake);
        }
    }
    for w in wakes {
        let timer = wake_floor(sections, w);
        let Some(iox) = find(Kind::Iceoryx2, w).and_then(Section::round_trip) else {
            continue;
        };
        for k in [Kind::Flexloop, Kind::FlexloopNullLaw, Kind::Uds] {
            if let Some(rt) = find(k, w).and_then(Section::round_trip) {
                let what = format!("{} round trip / iceoryx2's", k.label());
                out.push(ratio_of(what, w, rt, iox));
            }
        }
        if let (Some(f), Some(t)) = (
            find(Kind::Flexloop, w).and_then(Section::wakeup),
            timer.and_then(Section::wakeup),
        ) {
            let floor = timer.map_or("timer floor", |t| t.kind.label());
            out.push(ratio_of(
                format!("flexloop plant wake-up / {floor}'s"),
                w,
                f,
                t,
            ));
        }
    }
    out
}

/// The targets (issue 14's, tighter than issue 5's 1.3x and 1.2x now
/// that the floors hold the PM QoS request): round trip p50 and p99
/// within [`ROUND_TRIP_LIMIT`] of the raw iceoryx2 ping-pong's, plant
/// wake-up p99 within [`WAKEUP_LIMIT`] of the wake-up floor's
/// ([`wake_floor`]: the timer floor or cyclictest, whichever has the lower
/// p99), and no more deadline misses than [`miss_limit`] of the wake-ups
/// later than the deadline of [`miss_floor`] (cyclictest with the loops'
/// timers, else the wake-up floor); for each wake-up strategy measured.
pub fn targets(sections: &[Section]) -> Vec<Target> {
    let (rt, wk) = (ROUND_TRIP_LIMIT, WAKEUP_LIMIT);
    let mut out = Vec::new();
    for f in sections.iter().filter(|s| s.kind == Kind::Flexloop) {
        let wake = f.wake.clone().unwrap_or_default();
        let Some(timer) = wake_floor(sections, &f.wake) else {
            continue;
        };
        let floor = timer.kind.label();
        let iox = sections
            .iter()
            .find(|s| s.kind == Kind::Iceoryx2 && s.wake == f.wake)
            .and_then(Section::round_trip);
        if let (Some(a), Some(b)) = (f.round_trip(), iox) {
            for (name, x, y) in [("p50", a.p50, b.p50), ("p99", a.p99, b.p99)] {
                let value = x / y;
                out.push(Target {
                    target: format!("round trip {name} <= {rt}x raw iceoryx2 ping-pong"),
                    wake: wake.clone(),
                    value,
                    limit: rt,
                    met: value <= rt,
                });
            }
        }
        if let (Some(a), Some(b)) = (f.wakeup(), timer.wakeup()) {
            let value = a.p99 / b.p99;
            out.push(Target {
                target: format!("plant wake-up p99 <= {wk}x wake-up floor ({floor})"),
                wake: wake.clone(),
                value,
                limit: wk,
                met: value <= wk,
            });
        }
        let misses = f.deadline_misses as f64;
        let late = miss_floor(sections, &f.wake).unwrap_or(timer);
        let limit = miss_limit(late.deadline_misses as f64);
        let floor = late.kind.label();
        out.push(Target {
            target: format!(
                "deadline misses <= {floor} wake-ups later than the deadline + 3 sqrt(them)"
            ),
            wake,
            value: misses,
            limit,
            met: misses <= limit,
        });
    }
    out
}

/// The share of a slice's CPU time (all CPUs) the hypervisor may steal
/// for the slice to count as quiet in [`quiet_miss_target`].
pub const QUIET_STEAL: f64 = 0.01;

/// The misses target over the rounds in which neither the loop's slice
/// nor its floor's (cyclictest's, same round) lost more than
/// [`QUIET_STEAL`] of `slice_cpu_ms` (a slice's wall time times the
/// CPUs) to the hypervisor; `None` if no round was quiet. On a VM a
/// pause of the whole machine misses a deadline each period it lasts,
/// for the loop and not for a floor measured a minute later: such rounds
/// say what the host did, not the loop.
pub fn quiet_miss_target(
    loop_slices: &[Section],
    floor_slices: &[Section],
    slice_cpu_ms: f64,
) -> Option<Target> {
    let quiet = |s: &Section| s.steal_ms <= QUIET_STEAL * slice_cpu_ms;
    let rounds: Vec<(&Section, &Section)> = loop_slices
        .iter()
        .zip(floor_slices)
        .filter(|(l, f)| quiet(l) && quiet(f))
        .collect();
    let first = rounds.first()?;
    let misses: u64 = rounds.iter().map(|(l, _)| l.deadline_misses).sum();
    let late: u64 = rounds.iter().map(|(_, f)| f.deadline_misses).sum();
    let limit = miss_limit(late as f64);
    Some(Target {
        target: format!(
            "deadline misses <= cyclictest's late wake-ups + 3 sqrt(them), over the {} of {} rounds the hypervisor stole <= {} % of the CPU time in",
            rounds.len(),
            loop_slices.len().min(floor_slices.len()),
            QUIET_STEAL * 100.0
        ),
        wake: first.0.wake.clone().unwrap_or_default(),
        value: misses as f64,
        limit,
        met: misses as f64 <= limit,
    })
}

/// The most deadline misses a loop may have where its floor, over as many
/// periods, woke up later than the deadline `late` times: `late` and three
/// times its square root, the spread of a count of rare events (issue
/// 24's rule), so that a loop as good as its floor passes in all but a
/// few runs in a thousand.
pub fn miss_limit(late: f64) -> f64 {
    late + 3.0 * late.sqrt()
}

/// Round trip against the raw iceoryx2 ping-pong's, as a ratio.
pub const ROUND_TRIP_LIMIT: f64 = 1.1;
/// Plant wake-up p99 against the wake-up floor's, as a ratio.
pub const WAKEUP_LIMIT: f64 = 1.1;

fn row(out: &mut String, name: &str, values: [f64; 6], tail: &str) {
    let _ = write!(out, "{name:<56}");
    for v in values {
        let _ = write!(out, " {v:>8.1}");
    }
    let _ = writeln!(out, " {tail}");
}

/// The latency table: one row per histogram of interest.
pub fn latency_table(sections: &[Section]) -> String {
    let mut s = String::new();
    let _ = write!(s, "{:<56}", "latency (µs)");
    for n in PCT_NAMES {
        let _ = write!(s, " {n:>8}");
    }
    let _ = writeln!(s, " {:>7} {:>7}", "count", "misses");
    let mut emit = |sec: &Section, key: &str, label: &str, misses: bool| {
        if let Some(p) = sec.latency_us.get(key) {
            let m = if misses {
                format!("{:>7}", sec.deadline_misses)
            } else {
                format!("{:>7}", "")
            };
            row(
                &mut s,
                &format!("{} {label}", sec.title()),
                p.values(),
                &format!("{:>7} {m}", p.count),
            );
        }
    };
    for sec in sections {
        if sec.is_floor() {
            emit(sec, "wakeup", "wake-up", true);
            continue;
        }
        emit(sec, "round_trip", "round trip", true);
        emit(sec, sec.wakeup_name(), "wake-up", false);
        if sec.kind == Kind::Flexloop {
            emit(sec, "control_law", "control law", false);
        }
    }
    s
}

/// The spread over slices: per row, the lowest and highest per-slice p50
/// and p99 (empty without slices).
pub fn spread_table(sections: &[Section]) -> String {
    let mut s = String::new();
    let mut rows = Vec::new();
    for sec in sections {
        let keys: &[(&str, &str)] = if sec.is_floor() {
            &[("wakeup", "wake-up")]
        } else if sec.kind == Kind::Flexloop {
            &[("round_trip", "round trip"), ("plant_wakeup", "wake-up")]
        } else {
            &[("round_trip", "round trip")]
        };
        for (key, label) in keys {
            if let Some(sp) = sec.spread.get(*key) {
                rows.push((format!("{} {label}", sec.title()), *sp));
            }
        }
    }
    let Some(n) = rows.first().map(|r| r.1.slices) else {
        return s;
    };
    let _ = writeln!(
        s,
        "{:<56} {:>17} {:>17}",
        format!("spread over {n} slices (µs)"),
        "p50 low-high",
        "p99 low-high"
    );
    for (name, sp) in rows {
        let _ = writeln!(
            s,
            "{name:<56} {:>8.1}-{:<8.1} {:>8.1}-{:<8.1}",
            sp.p50[0], sp.p50[1], sp.p99[0], sp.p99[1]
        );
    }
    s
}

/// The ratio table.
pub fn ratio_table(ratios: &[Ratio]) -> String {
    let mut s = String::new();
    let _ = write!(s, "{:<56}", "ratio to the floor");
    for n in PCT_NAMES {
        let _ = write!(s, " {n:>8}");
    }
    let _ = writeln!(s);
    for r in ratios {
        let name = match &r.wake {
            Some(w) => format!("{} [{w}]", r.what),
            None => r.what.clone(),
        };
        let _ = write!(s, "{name:<56}");
        for n in PCT_NAMES {
            let _ = write!(s, " {:>7.2}x", r.ratios.get(n).copied().unwrap_or(f64::NAN));
        }
        let _ = writeln!(s);
    }
    s
}

/// What the hypervisor stole while each row ran, ms (all CPUs, its
/// slices together).
pub fn steal_table(sections: &[Section]) -> String {
    let mut s = format!(
        "{:<56} {:>8}\n",
        "stolen by the hypervisor (ms, all CPUs)", "ms"
    );
    for sec in sections {
        let name = match &sec.wake {
            Some(w) => format!("{} [{w}]", sec.kind.label()),
            None => sec.kind.label().to_string(),
        };
        let _ = writeln!(s, "{name:<56} {:>8.0}", sec.steal_ms);
    }
    s
}

/// The targets, met or missed.
pub fn target_table(targets: &[Target]) -> String {
    let mut s = String::new();
    for t in targets {
        let verdict = if t.met { "met" } else { "MISSED" };
        let _ = writeln!(
            s,
            "{verdict:<7} [{}] {}: {:.2} (limit {:.2})",
            t.wake, t.target, t.value, t.limit
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pct(v: f64) -> Pct {
        Pct {
            p50: v,
            p90: v,
            p99: 2.0 * v,
            p999: 2.0 * v,
            p9999: 2.0 * v,
            max: 3.0 * v,
            count: 10,
        }
    }

    #[test]
    fn the_quiet_misses_target_counts_only_rounds_neither_side_lost_to_steal() {
        let with = |kind, misses, steal| Section {
            steal_ms: steal,
            ..section(kind, "wakeup", 10.0, misses)
        };
        let loops = [
            with(Kind::Flexloop, 500, 800.0),
            with(Kind::Flexloop, 3, 10.0),
            with(Kind::Flexloop, 4, 0.0),
        ];
        let floors = [
            with(Kind::Cyclictest, 100, 0.0),
            with(Kind::Cyclictest, 2, 20.0),
            with(Kind::Cyclictest, 1, 300.0),
        ];
        // 6,000 ms of CPU a slice: quiet is at most 60 ms stolen.
        let t = quiet_miss_target(&loops, &floors, 6_000.0).unwrap();
        assert_eq!(t.value, 3.0, "round 1 only: {t:?}");
        assert_eq!(t.limit, miss_limit(2.0));
        assert!(t.met);
        assert!(t.target.contains("1 of 3 rounds"), "{}", t.target);
        let loud = [with(Kind::Flexloop, 1, 900.0)];
        assert!(quiet_miss_target(&loud, &floors[..1], 6_000.0).is_none());
    }

    fn section(kind: Kind, key: &str, v: f64, misses: u64) -> Section {
        let mut latency_us = BTreeMap::new();
        latency_us.insert(key.to_string(), pct(v));
        if !matches!(kind, Kind::TimerFloor | Kind::Cyclictest) {
            latency_us.insert("round_trip".into(), pct(v));
        }
        Section {
            kind,
            wake: Some("event".to_string()),
            cycles: 10,
            deadline_misses: misses,
            skipped_periods: 0,
            stale: 0,
            latency_us,
            rt: serde_json::Value::Null,
            dir: String::new(),
            spread: BTreeMap::new(),
            steal_ms: 0.0,
        }
    }

    #[test]
    fn ratios_and_targets_compare_like_with_like() {
        let timer = section(Kind::TimerFloor, "wakeup", 10.0, 2);
        let secs = vec![
            timer,
            section(Kind::Iceoryx2, "wakeup", 57.0, 0),
            // 2 + 3 sqrt(2) = 6.2 allowed.
            section(Kind::Flexloop, "plant_wakeup", 60.0, 7),
        ];
        let r = ratios(&secs);
        assert_eq!(r.len(), 2);
        assert!((r[0].ratios["p50"] - 60.0 / 57.0).abs() < 1e-12);
        assert!((r[1].ratios["p99"] - 6.0).abs() < 1e-12);
        let t = targets(&secs);
        assert_eq!(t.len(), 4);
        assert!(t[0].met && t[1].met, "{t:?}");
        assert!(!t[2].met && !t[3].met, "{t:?}");
        let table = latency_table(&secs);
        assert!(table.contains("flexloop [event] round trip"), "{table}");
        assert!(table.contains("OS timer floor [event] wake-up"), "{table}");
        let json = serde_json::to_value(&secs[2]).unwrap();
        assert_eq!(json["kind"], "flexloop");
        assert!(json["latency_us"]["round_trip"]["p99.9"].is_number());
    }

    #[test]
    fn the_wake_up_floor_is_the_lower_of_the_timer_and_cyclictest_by_p99() {
        let mut secs = vec![
            section(Kind::TimerFloor, "wakeup", 20.0, 5),
            section(Kind::Cyclictest, "wakeup", 10.0, 1),
            section(Kind::Iceoryx2, "wakeup", 50.0, 0),
            section(Kind::Flexloop, "plant_wakeup", 11.0, 1),
        ];
        let w = Some("event".to_string());
        assert_eq!(wake_floor(&secs, &w).unwrap().kind, Kind::Cyclictest);
        let r = ratios(&secs);
        let wake = r.iter().find(|r| r.what.contains("wake-up")).unwrap();
        assert_eq!(wake.what, "flexloop plant wake-up / cyclictest's");
        assert!((wake.ratios["p99"] - 1.1).abs() < 1e-12);
        let t = targets(&secs);
        assert!(t.iter().any(|t| t.target.contains("(cyclictest)") && t.met));
        let misses = t.iter().find(|t| t.target.starts_with("deadline")).unwrap();
        assert_eq!((misses.value, misses.limit, misses.met), (1.0, 4.0, true));
        let c = floor_choices(&secs);
        assert_eq!(c.len(), 1);
        assert_eq!((c[0].floor, c[0].p99), (Kind::Cyclictest, 20.0));
        assert_eq!(c[0].others_p99["OS timer floor"], 40.0);
        assert!(floor_lines(&c).contains("wake-up floor [event]: cyclictest"));
        assert!(latency_table(&secs).contains("cyclictest [event] wake-up"));
        // A slower cyclictest leaves the timer floor the floor.
        secs[1] = section(Kind::Cyclictest, "wakeup", 30.0, 0);
        assert_eq!(wake_floor(&secs, &w).unwrap().kind, Kind::TimerFloor);
        // The misses still count against cyclictest's late wake-ups (none
        // here), not the timer floor's 5.
        let misses = |secs: &[Section]| {
            let t = targets(secs);
            let m = t.into_iter().find(|t| t.target.starts_with("deadline"));
            m.unwrap()
        };
        let m = misses(&secs);
        assert!(m.target.contains("cyclictest wake-ups"), "{}", m.target);
        assert_eq!((m.limit, m.met), (0.0, false));
        secs.remove(1);
        assert_eq!(wake_floor(&secs, &w).unwrap().kind, Kind::TimerFloor);
        let m = misses(&secs);
        assert!(m.target.contains("OS timer floor wake-ups"), "{}", m.target);
        assert!(m.met && (m.limit - (5.0 + 3.0 * 5f64.sqrt())).abs() < 1e-12);
    }
}
