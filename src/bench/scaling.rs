//! `flexloop bench --scaling`: control step and plant period cost for
//! NE = 1, 2, 4, 8, and the highest loop rate at which the loop misses
//! deadlines no more often than the bare timer wakes up late.

use super::plan::Plan;
use super::report::{Section, miss_limit};
use super::runner::Runner;
use super::{StepCosts, measure_costs};
use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow};
use flexloop_ipc::WakeStrategy;
use flexloop_rt::RtRequest;
use serde_json::{Value, json};
use std::path::Path;
use std::time::Duration;

/// Rates the scaling study tries, Hz, lowest first.
const SCALING_RATES: [f64; 6] = [250.0, 500.0, 1000.0, 2000.0, 5000.0, 10_000.0];

/// The fewest periods a scaling run has, whatever `--duration` says: at
/// 1 kHz a 1 s run cannot tell a loop as good as its floor from one twice
/// as bad (a few late wake-ups in a thousand either way); 10,000 periods
/// can, within [`miss_limit`]'s three square roots.
pub const MIN_SCALING_PERIODS: u64 = 10_000;

/// Misses of a loop run counted for the scaling rule: deadline misses plus
/// periods skipped after overruns.
fn missed(s: &Section) -> u64 {
    s.deadline_misses + s.skipped_periods
}

/// The scaling rule: whether loop run `l` missed deadlines no more often
/// than its `floor` (cyclictest where installed, else the bare timer)
/// woke up late, by [`miss_limit`] of the floor's late wake-ups scaled to
/// the loop's periods; with the periods, the floor's scaled count and the
/// limit.
fn passes(l: &Section, floor: &Section) -> (bool, u64, f64, f64) {
    let periods = (l.cycles + l.skipped_periods).max(1);
    let expected = missed(floor) as f64 * periods as f64 / floor.cycles.max(1) as f64;
    let limit = miss_limit(expected);
    (missed(l) as f64 <= limit, periods, expected, limit)
}

/// [`measure_costs`] on a thread pinned to `cpu`.
fn pinned_costs(cpu: usize, cfg: &flexloop_node::RunConfig, budget: Duration) -> Result<StepCosts> {
    std::thread::scope(|s| {
        s.spawn(|| {
            let _ = flexloop_rt::apply(&RtRequest {
                cpu: Some(cpu),
                ..RtRequest::default()
            });
            measure_costs(cfg, budget)
        })
        .join()
        .map_err(|_| anyhow!("the cost measurement panicked"))?
    })
}

/// Runs the study.
pub fn run(plan: &Plan, runner: &mut Runner) -> Result<Value> {
    let wake = plan.wakes.first().copied().unwrap_or(WakeStrategy::Event);
    let wake = if plan.wakes.len() > 1 {
        WakeStrategy::default()
    } else {
        wake
    };
    let mut rows = Vec::new();
    for (integrator, ne) in plan
        .integrators
        .iter()
        .flat_map(|i| [1usize, 2, 4, 8].map(|ne| (i, ne)))
    {
        let mut sc = Scenario::preset("paper-case3")?;
        sc.elements = ne;
        sc.plant.integrator = *integrator;
        sc.rate_hz = plan.rate;
        sc.duration_s = plan.duration;
        let cfg = sc.to_config()?;
        runner.say(&format!("costs at NE = {ne}, {integrator}"));
        let costs = pinned_costs(plan.cpus[0], &cfg, Duration::from_millis(400))?;
        let mut tried = Vec::new();
        let mut best: Option<f64> = None;
        for rate in SCALING_RATES {
            let p = plan.at_rate(rate).with_at_least(MIN_SCALING_PERIODS);
            let key = rate as u64;
            let mut s = sc.clone();
            s.rate_hz = rate;
            // A rate whose control step and plant period alone take longer
            // than the period cannot pass: not run.
            let c = pinned_costs(plan.cpus[0], &s.to_config()?, Duration::from_millis(50))?;
            let busy_us = c.control_step.p50 + c.plant_period.p50;
            if busy_us > 1e6 / rate {
                tried.push(json!({"rate_hz": rate, "pass": false,
                    "error": format!("not run: control step + plant period take {busy_us:.0} µs, more than the period")}));
                break;
            }
            let path = runner
                .root
                .join(format!("scaling/{integrator}-ne{ne}-{key}.toml"));
            std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))?;
            flexloop_files::write(
                &path,
                toml::to_string(&s).context("scenario to TOML")?.as_bytes(),
            )?;
            let sub = format!("scaling/{integrator}-ne{ne}-{key}");
            // Each loop run right after its own floor, over as many
            // periods: the two share the minute, as the main bench's
            // interleaved slices do.
            let mut floor = floor_at(runner, &p, wake, &sub)?;
            let mut result = runner.flexloop(&p, wake, false, Some(&path), &sub);
            // A failure is confirmed by a second pair: one stall of the VM
            // should not decide the rate.
            if result.as_ref().is_ok_and(|l| !passes(l, &floor).0) {
                let again = format!("{sub}-again");
                floor = floor_at(runner, &p, wake, &again)?;
                result = runner.flexloop(&p, wake, false, Some(&path), &again);
            }
            let (pass, entry) = match result {
                Ok(l) => {
                    let (pass, periods, expected, limit) = passes(&l, &floor);
                    (
                        pass,
                        json!({"rate_hz": rate, "deadline_us": p.deadline_ns as f64 / 1e3,
                            "loop_misses": missed(&l), "loop_periods": periods,
                            "floor": floor.kind.label(),
                            "floor_late": missed(&floor), "floor_periods": floor.cycles,
                            "floor_late_scaled": expected, "miss_limit": limit,
                            "round_trip_us": l.round_trip(), "pass": pass}),
                    )
                }
                Err(e) => (
                    false,
                    json!({"rate_hz": rate, "pass": false, "error": format!("{e:#}")}),
                ),
            };
            tried.push(entry);
            // Every rate is tried: on a shared VM a low rate can fail on a
            // noisy moment while a higher one passes; the highest that
            // passed is reported, with every try.
            if pass {
                best = Some(rate);
            }
        }
        rows.push(json!({
            "integrator": integrator,
            "elements": ne,
            "control_step_us": pct_json(&costs.control_step),
            "plant_period_us": pct_json(&costs.plant_period),
            "plant_substeps": costs.substeps,
            "max_rate_hz": best,
            "tried": tried,
        }));
    }
    Ok(json!({
        "wake": wake.to_string(),
        "cost_rate_hz": plan.rate,
        "rates_hz": SCALING_RATES,
        "rule": format!("a rate passes when deadline misses + skipped periods <= f + 3 sqrt(f), f being the floor's wake-ups later than the deadline (half the period) scaled to the loop's periods; the floor is cyclictest where installed (as many timer threads as the loops sleep on, on their CPUs), else the bare timer, at the same rate and over as many periods, measured right before each loop run; each run at least {MIN_SCALING_PERIODS} periods; a failing pair (floor, run) is repeated once and the second decides; every rate is tried and the highest that passed is reported; a rate whose control step + plant period exceed the period is not run (nor any higher one)"),
        "rows": rows,
    }))
}

/// The floor of the scaling rule for the loop run `sub` at `p`'s rate
/// and periods: cyclictest where it is installed (the reference tool, as
/// the main bench takes it), else the bare timer.
fn floor_at(runner: &mut Runner, p: &Plan, wake: WakeStrategy, sub: &str) -> Result<Section> {
    runner.say(&format!(
        "cyclictest at {} Hz, {} wake-ups, before {sub}",
        p.rate, p.cycles
    ));
    let root = runner.root.clone();
    match super::cyclictest::run(p, &root, &format!("{sub}-cyclictest"), Some(wake))? {
        super::cyclictest::Outcome::Row(s) => Ok(s),
        super::cyclictest::Outcome::Missing(line) => {
            runner.say(&line);
            runner.timer(p, &format!("{sub}-timer"))
        }
    }
}

fn pct_json(p: &flexloop_rt::Percentiles) -> Value {
    json!({"p50": p.p50, "p90": p.p90, "p99": p.p99, "p99.9": p.p999, "p99.99": p.p9999, "max": p.max, "count": p.count})
}

/// Prints the study's tables.
pub fn print(report: &Value) {
    let s = &report["scaling"];
    println!(
        "flexloop bench --scaling: cost at {} Hz; highest rate with the {} wake-up\n",
        s["cost_rate_hz"],
        s["wake"].as_str().unwrap_or("?")
    );
    println!(
        "{:<18} {:>3} {:>9} {:>16} {:>16} {:>16} {:>16} {:>14}",
        "integrator",
        "NE",
        "substeps",
        "control p50 µs",
        "control p99 µs",
        "plant p50 µs",
        "plant p99 µs",
        "max rate Hz"
    );
    for r in s["rows"].as_array().into_iter().flatten() {
        let g = |a: &str, b: &str| r[a][b].as_f64().unwrap_or(f64::NAN);
        let rate = r["max_rate_hz"]
            .as_f64()
            .map_or("none passed".to_string(), |v| format!("{v}"));
        println!(
            "{:<18} {:>3} {:>9} {:>16.1} {:>16.1} {:>16.1} {:>16.1} {:>14}",
            r["integrator"].as_str().unwrap_or("?"),
            r["elements"].to_string(),
            r["plant_substeps"].to_string(),
            g("control_step_us", "p50"),
            g("control_step_us", "p99"),
            g("plant_period_us", "p50"),
            g("plant_period_us", "p99"),
            rate
        );
    }
    println!(
        "\nrates tried (loop misses / periods vs the floor's late wake-ups / wake-ups, limit f + 3 sqrt(f) of them scaled to the loop's periods):"
    );
    for r in s["rows"].as_array().into_iter().flatten() {
        let parts: Vec<String> = r["tried"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|t| match t.get("error") {
                Some(e) => format!("{} Hz failed: {}", t["rate_hz"], e.as_str().unwrap_or("?")),
                None => format!(
                    "{} Hz {}/{} vs {} {}/{} (limit {:.1}) {}",
                    t["rate_hz"],
                    t["loop_misses"],
                    t["loop_periods"],
                    t["floor"].as_str().unwrap_or("floor"),
                    t["floor_late"],
                    t["floor_periods"],
                    t["miss_limit"].as_f64().unwrap_or(f64::NAN),
                    if t["pass"].as_bool() == Some(true) {
                        "pass"
                    } else {
                        "FAIL"
                    }
                ),
            })
            .collect();
        println!(
            "{} NE = {}: {}",
            r["integrator"].as_str().unwrap_or("?"),
            r["elements"],
            parts.join("; ")
        );
    }
    println!("\nrule: {}", s["rule"].as_str().unwrap_or(""));
}

/// Draws the study's figure into `root`, one per integrator: the first
/// as `scaling.png`/`.svg`, each further one in a folder of its name.
pub fn plot(s: &Value, root: &Path) -> Result<()> {
    let rows = s["rows"].as_array().cloned().unwrap_or_default();
    let mut integrators: Vec<&str> = Vec::new();
    for r in &rows {
        let i = r["integrator"].as_str().unwrap_or("?");
        if !integrators.contains(&i) {
            integrators.push(i);
        }
    }
    for (n, integrator) in integrators.iter().enumerate() {
        let points: Vec<crate::plots::ScalingPoint> = rows
            .iter()
            .filter(|r| r["integrator"].as_str().unwrap_or("?") == *integrator)
            .map(|r| crate::plots::ScalingPoint {
                elements: r["elements"].as_u64().unwrap_or(0) as usize,
                control_step_us: r["control_step_us"]["p50"].as_f64().unwrap_or(f64::NAN),
                plant_period_us: r["plant_period_us"]["p50"].as_f64().unwrap_or(f64::NAN),
                max_rate_hz: r["max_rate_hz"].as_f64(),
            })
            .collect();
        let title = format!(
            "{integrator} plant: cost at {} Hz, highest rate with the {} wake-up",
            s["cost_rate_hz"],
            s["wake"].as_str().unwrap_or("?")
        );
        let dir = if n == 0 {
            root.to_path_buf()
        } else {
            root.join(integrator)
        };
        crate::plots::scaling_figure(&points, &title, &dir)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::report::Kind;
    use std::collections::BTreeMap;

    fn run_of(kind: Kind, cycles: u64, misses: u64, skipped: u64) -> Section {
        Section {
            kind,
            wake: None,
            cycles,
            deadline_misses: misses,
            skipped_periods: skipped,
            stale: 0,
            latency_us: BTreeMap::new(),
            rt: Value::Null,
            dir: String::new(),
            spread: BTreeMap::new(),
            steal_ms: 0.0,
        }
    }

    #[test]
    fn a_rate_passes_within_three_square_roots_of_its_floor_scaled_to_its_periods() {
        // The floor: 9 late wake-ups in 10,000; the loop ran 20,000
        // periods: 18 expected, 18 + 3 sqrt(18) = 30.7 allowed.
        let floor = run_of(Kind::Cyclictest, 10_000, 9, 0);
        let (pass, periods, expected, limit) =
            passes(&run_of(Kind::Flexloop, 20_000, 30, 0), &floor);
        assert!(pass);
        assert_eq!(periods, 20_000);
        assert!((expected - 18.0).abs() < 1e-9);
        assert!((limit - (18.0 + 3.0 * 18f64.sqrt())).abs() < 1e-9);
        // Skipped periods count as misses, and as periods.
        assert!(!passes(&run_of(Kind::Flexloop, 19_990, 25, 10), &floor).0);
        // A floor with none late allows none.
        let quiet = run_of(Kind::TimerFloor, 10_000, 0, 0);
        assert!(passes(&run_of(Kind::Flexloop, 10_000, 0, 0), &quiet).0);
        assert!(!passes(&run_of(Kind::Flexloop, 10_000, 1, 0), &quiet).0);
    }
}
