//! cyclictest (Debian package rt-tests) as a second timer floor: when it is
//! on PATH, the bench runs it with the timer floor's CPU, priority,
//! interval, length and CPU latency request, and reads its histogram
//! (`-h`, 1 µs buckets) into the same percentile form as the other rows.
//!
//! It runs as many timer threads as the loops sleep on timers each period
//! ([`loop_timers`]), on the loops' CPUs: a loop whose two threads each
//! wake on a timer can be late through either, so its floor counts the
//! late wake-ups of two timers over the same number of periods.

use super::plan::Plan;
use super::report::{Kind, Pct, Section};
use anyhow::{Context, Result, bail};
use flexloop_ipc::WakeStrategy;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The executable's name.
pub const NAME: &str = "cyclictest";

/// What the report says about cyclictest's resolution.
pub const BUCKETS_NOTE: &str = "cyclictest's histogram (-h) has 1 µs buckets: its percentiles are whole µs, \
     truncated (a value up to 1 µs below the same wake-up in flexloop's rows)";

/// `name` in a directory of PATH, if it is an executable file there.
pub fn find_on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// cyclictest's histogram of one thread.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Histogram {
    /// (latency µs, count) for every non-empty bucket, ascending; bucket
    /// `v` holds the wake-ups of `v` to `v + 1` µs.
    pub buckets: Vec<(u64, u64)>,
    /// Wake-ups beyond the histogram's last bucket.
    pub overflows: u64,
    /// The largest wake-up latency, µs (also of the overflows).
    pub max_us: u64,
}

/// Parses `cyclictest -q -h N` output (or its `--histfile`): the bucket
/// lines `VALUE COUNT [COUNT ...]` (one count per thread), and the `# Max
/// Latencies` and `# Histogram Overflows` comments; the threads' wake-ups
/// are added into one histogram, its max the largest thread's.
pub fn parse(text: &str) -> Result<Histogram> {
    let mut h = Histogram::default();
    let mut seen_max = false;
    let columns = |rest: &str| -> Option<Vec<u64>> {
        let v: Option<Vec<u64>> = rest.split_whitespace().map(|w| w.parse().ok()).collect();
        v.filter(|v| !v.is_empty())
    };
    for line in text.lines() {
        let line = line.trim();
        if let Some(c) = line.strip_prefix('#') {
            let c = c.trim();
            if let Some(rest) = c.strip_prefix("Max Latencies:") {
                let all = columns(rest).context("cyclictest: unreadable `# Max Latencies`")?;
                h.max_us = all.into_iter().max().unwrap_or(0);
                seen_max = true;
            } else if let Some(rest) = c.strip_prefix("Histogram Overflows:") {
                let all =
                    columns(rest).context("cyclictest: unreadable `# Histogram Overflows`")?;
                h.overflows = all
                    .iter()
                    .try_fold(0u64, |a, &n| a.checked_add(n))
                    .context("cyclictest: `# Histogram Overflows` beyond any count of wake-ups")?;
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let Some(counts) = columns(line).filter(|c| c.len() >= 2) else {
            bail!("cyclictest: unexpected histogram line `{line}`");
        };
        let v = counts[0];
        let Some(n) = counts[1..].iter().try_fold(0u64, |a, &n| a.checked_add(n)) else {
            bail!("cyclictest: histogram line `{line}` beyond any count of wake-ups");
        };
        if n > 0 {
            h.buckets.push((v, n));
        }
    }
    if !seen_max {
        bail!("cyclictest printed no histogram (no `# Max Latencies` line)");
    }
    h.buckets.sort_unstable();
    if let Some(&(v, _)) = h.buckets.last() {
        h.max_us = h.max_us.max(v);
    }
    Ok(h)
}

/// Reads the histogram cyclictest wrote into `root/sub` ([`run`]).
pub fn read(root: &Path, sub: &str) -> Result<Histogram> {
    let path = root.join(sub).join("cyclictest.txt");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    parse(&text)
}

impl Histogram {
    /// Adds another run's wake-ups.
    pub fn merge(&mut self, other: &Histogram) {
        let mut all: BTreeMap<u64, u64> = self.buckets.iter().copied().collect();
        for &(v, n) in &other.buckets {
            *all.entry(v).or_default() += n;
        }
        self.buckets = all.into_iter().collect();
        self.overflows += other.overflows;
        self.max_us = self.max_us.max(other.max_us);
    }

    /// Wake-ups counted, the overflows included.
    pub fn count(&self) -> u64 {
        self.buckets.iter().map(|b| b.1).sum::<u64>() + self.overflows
    }

    /// The latency at quantile `q` (0 to 1), µs: the lowest bucket whose
    /// cumulative count reaches ceil(q × count); an overflow is the max.
    pub fn quantile(&self, q: f64) -> u64 {
        let total = self.count();
        if total == 0 {
            return 0;
        }
        let rank = ((q * total as f64).ceil() as u64).clamp(1, total);
        let mut cum = 0;
        for &(v, n) in &self.buckets {
            cum += n;
            if cum >= rank {
                return v;
            }
        }
        self.max_us
    }

    /// Wake-ups later than `deadline_us` (every bucket from the deadline's
    /// whole µs on, and the overflows).
    pub fn later_than(&self, deadline_us: f64) -> u64 {
        let from = deadline_us.max(0.0).floor() as u64;
        self.buckets
            .iter()
            .filter(|b| b.0 >= from)
            .map(|b| b.1)
            .sum::<u64>()
            + self.overflows
    }

    /// In the bench's percentile form.
    pub fn pct(&self) -> Pct {
        let q = |x: f64| self.quantile(x) as f64;
        Pct {
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p999: q(0.999),
            p9999: q(0.9999),
            max: self.max_us as f64,
            count: self.count(),
        }
    }
}

/// How many timers the loops sleep on each period with strategy `wake`:
/// the plant's period timer, and with [`WakeStrategy::Timed`] the
/// controller's own timer before the state is due (the other strategies'
/// controllers wait on the state's event or spin, no timer).
pub fn loop_timers(wake: Option<WakeStrategy>) -> usize {
    match wake {
        Some(WakeStrategy::Timed) => 2,
        _ => 1,
    }
}

/// The command line for `plan` with `timers` timer threads (without the
/// histogram file): one timer on the plant's CPU, two on the plant's and
/// the controller's.
pub fn words(plan: &Plan, timers: usize) -> Vec<String> {
    let interval_us = (plan.period_ns as f64 / 1e3).round().max(1.0) as u64;
    // Buckets up to one period, at least 1 ms, at most 100 ms.
    let max_us = interval_us.clamp(1000, 100_000);
    let mut w = vec![
        "-m".to_string(),
        format!("-p{}", plan.priority.unwrap_or(0)),
        format!("-i{interval_us}"),
        format!("-l{}", plan.cycles),
        "-q".into(),
        "-h".into(),
        max_us.to_string(),
    ];
    if timers > 1 {
        // Round-robin over the loops' CPUs; with -h the threads' intervals
        // are all -i (cyclictest sets the distance -d to 0 itself).
        let cpus: Vec<String> = (0..timers).map(|i| plan.cpus[i % 2].to_string()).collect();
        w.push(format!("-t{timers}"));
        w.push(format!("-a{}", cpus.join(",")));
    } else {
        w.push(format!("-a{}", plan.cpus[0]));
    }
    // cyclictest holds /dev/cpu_dma_latency at 0 unless told otherwise:
    // the same request as the bench's loops, or none.
    match plan.cpu_latency_us {
        Some(us) => w.push(format!("--latency={us}")),
        None => w.push("--laptop".into()),
    }
    w
}

/// What came of trying cyclictest.
pub enum Outcome {
    /// It ran: its row.
    Row(Section),
    /// Not on PATH, or it failed: one line saying so.
    Missing(String),
}

/// Runs cyclictest as `plan` says, with the timers of the loops' strategy
/// `wake` ([`loop_timers`]), its output into `root/sub`. The row's
/// `cycles` are periods (each thread's wake-ups), its misses all threads'
/// late wake-ups over them.
pub fn run(plan: &Plan, root: &Path, sub: &str, wake: Option<WakeStrategy>) -> Result<Outcome> {
    let Some(exe) = find_on_path(NAME) else {
        return Ok(Outcome::Missing(
            "cyclictest: not found on PATH (Debian package rt-tests); the wake-up floor is flexloop's own timer floor"
                .into(),
        ));
    };
    let dir = root.join(sub);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let out_path = dir.join("cyclictest.txt");
    let err_path = dir.join("cyclictest.stderr");
    let timers = loop_timers(wake);
    let words = words(plan, timers);
    let mut child = Command::new(&exe)
        .args(&words)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path)?)
        .stderr(std::fs::File::create(&err_path)?)
        .spawn()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let limit = Duration::from_secs_f64(plan.duration * 1.5 + 20.0);
    let status = crate::supervise::wait_for(&mut child, limit, "cyclictest")?;
    let command = format!("{} {}", exe.display(), words.join(" "));
    if !status.success() {
        let err = std::fs::read_to_string(&err_path).unwrap_or_default();
        let last = err
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("");
        return Ok(Outcome::Missing(format!(
            "cyclictest failed ({status}): {last}; the wake-up floor is flexloop's own timer floor"
        )));
    }
    let text = std::fs::read_to_string(&out_path)?;
    let h = parse(&text)?;
    let pm_qos = text
        .lines()
        .find(|l| l.contains("cpu_dma_latency"))
        .map(|l| l.trim_start_matches('#').trim().to_string());
    let mut latency_us = BTreeMap::new();
    latency_us.insert("wakeup".to_string(), h.pct());
    Ok(Outcome::Row(Section {
        kind: Kind::Cyclictest,
        wake: wake.map(|w| w.to_string()),
        cycles: h.count() / timers as u64,
        deadline_misses: h.later_than(plan.deadline_ns as f64 / 1e3),
        skipped_periods: 0,
        stale: 0,
        latency_us,
        rt: json!({
            "command": command,
            "cpu_latency": pm_qos.unwrap_or_else(|| "no request (--laptop)".into()),
            "histogram": "1 µs buckets",
            "overflows": h.overflows,
            "timers": timers,
            "wakeups": h.count(),
        }),
        dir: sub.to_string(),
        spread: BTreeMap::new(),
        steal_ms: 0.0,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000000 000000\n\
        000010 000002\n000011 000005\n000012 000002\n000030 000001\n000031 000000\n\
        # Total: 000000010\n# Min Latencies: 00010\n# Avg Latencies: 00013\n\
        # Max Latencies: 00250\n# Histogram Overflows: 00001\n# Histogram Overflow at cycle number:\n\
        # Thread 0:  00007\n";

    #[test]
    fn the_histogram_is_read_into_percentiles() {
        let h = parse(SAMPLE).unwrap();
        assert_eq!(h.buckets, vec![(10, 2), (11, 5), (12, 2), (30, 1)]);
        assert_eq!((h.overflows, h.max_us, h.count()), (1, 250, 11));
        let p = h.pct();
        // Rank ceil(0.5 × 11) = 6: the sixth wake-up is in the 11 µs bucket.
        assert_eq!((p.p50, p.p90, p.p99, p.max), (11.0, 30.0, 250.0, 250.0));
        assert_eq!(p.count, 11);
        assert_eq!(h.later_than(12.0), 4);
        assert_eq!(h.later_than(500.0), 1);
        let mut two = h.clone();
        two.merge(&parse("000011 000003\n000040 000001\n# Max Latencies: 00041\n").unwrap());
        assert_eq!(
            two.buckets,
            vec![(10, 2), (11, 8), (12, 2), (30, 1), (40, 1)]
        );
        assert_eq!((two.count(), two.max_us), (15, 250));
        // Two threads (-t2): their columns added, the larger max.
        let two_threads = parse(
            "000010 000002\t000001\n000600 000000\t000003\n\
             # Max Latencies: 00640 00700\n# Histogram Overflows: 00001 00002\n",
        )
        .unwrap();
        assert_eq!(two_threads.buckets, vec![(10, 3), (600, 3)]);
        assert_eq!((two_threads.overflows, two_threads.max_us), (3, 700));
        assert_eq!(two_threads.later_than(500.0), 6);
        assert!(parse("# Histogram\n000001 000002\n").is_err());
        assert!(parse("# Max Latencies: 00010\nfoo bar\n").is_err());
        assert!(parse("# Max Latencies: 00010\n000001\n").is_err());
        let huge = format!("000001 {m} {m}\n# Max Latencies: 1\n", m = u64::MAX);
        assert!(parse(&huge).is_err());
    }

    #[test]
    fn the_floor_has_as_many_timers_as_the_loops_on_their_cpus() {
        let plan = Plan {
            rate: 1000.0,
            duration: 1.0,
            cycles: 1000,
            period_ns: 1_000_000,
            deadline_ns: 500_000,
            wakes: vec![WakeStrategy::Timed],
            ping_bytes: 8,
            pong_bytes: 8,
            cpus: [0, 1],
            priority: Some(80),
            cpu_latency_us: Some(0),
            rounds: 1,
            integrators: Vec::new(),
        };
        let one = words(&plan, loop_timers(Some(WakeStrategy::Event)));
        assert!(one.contains(&format!("-a{}", plan.cpus[0])), "{one:?}");
        assert!(!one.iter().any(|w| w.starts_with("-t")), "{one:?}");
        let two = words(&plan, loop_timers(Some(WakeStrategy::Timed)));
        assert!(two.contains(&"-t2".to_string()), "{two:?}");
        let cpus = format!("-a{},{}", plan.cpus[0], plan.cpus[1]);
        assert!(two.contains(&cpus), "{two:?}");
    }
}
