//! `flexloop bench --scaling`: control step and plant period cost for
//! NE = 1, 2, 4, 8, and the highest loop rate at which the loop misses
//! deadlines no more often than the bare timer wakes up late.

use super::plan::Plan;
use super::report::Section;
use super::runner::Runner;
use super::{StepCosts, measure_costs};
use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow};
use flexloop_ipc::WakeStrategy;
use flexloop_rt::RtRequest;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// Rates the scaling study tries, Hz, lowest first.
const SCALING_RATES: [f64; 6] = [250.0, 500.0, 1000.0, 2000.0, 5000.0, 10_000.0];

/// Misses of a loop run counted for the scaling rule: deadline misses plus
/// periods skipped after overruns.
fn missed(s: &Section) -> u64 {
    s.deadline_misses + s.skipped_periods
}

/// The scaling rule: whether loop run `l` missed deadlines no more often
/// than the timer `floor` woke up late; with the periods and both ratios.
fn passes(l: &Section, floor: &Section) -> (bool, u64, f64, f64) {
    let periods = (l.cycles + l.skipped_periods).max(1);
    let loop_ratio = missed(l) as f64 / periods as f64;
    let floor_ratio = missed(floor) as f64 / floor.cycles.max(1) as f64;
    // One miss of grace: a short run cannot resolve ratios finer than one
    // period in `periods`.
    let pass = loop_ratio <= floor_ratio + 1.0 / periods as f64;
    (pass, periods, loop_ratio, floor_ratio)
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
    let mut floors: BTreeMap<u64, Section> = BTreeMap::new();
    let mut rows = Vec::new();
    // Each integrator's rows over the same floors (one per rate).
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
            let p = plan.at_rate(rate);
            let key = rate as u64;
            if let std::collections::btree_map::Entry::Vacant(e) = floors.entry(key) {
                e.insert(runner.timer(&p, &format!("scaling/timer-{key}"))?);
            }
            let floor = &floors[&key];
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
            let mut result = runner.flexloop(&p, wake, false, Some(&path), &sub);
            // A failure is confirmed by a second run: one stall of the VM
            // should not decide the rate.
            if result.as_ref().is_ok_and(|l| !passes(l, floor).0) {
                result = runner.flexloop(&p, wake, false, Some(&path), &sub);
            }
            let (pass, entry) = match result {
                Ok(l) => {
                    let (pass, periods, loop_ratio, floor_ratio) = passes(&l, floor);
                    (
                        pass,
                        json!({"rate_hz": rate, "deadline_us": p.deadline_ns as f64 / 1e3,
                            "loop_misses": missed(&l), "loop_periods": periods,
                            "floor_late": missed(floor), "floor_periods": floor.cycles,
                            "loop_miss_ratio": loop_ratio, "floor_miss_ratio": floor_ratio,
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
        "rule": "a rate passes when (deadline misses + skipped periods) / periods <= the bare timer's (wake-ups later than the deadline) / wake-ups at the same rate and deadline (half the period), plus one miss of grace; a failing run is repeated once; every rate is tried and the highest that passed is reported; a rate whose control step + plant period exceed the period is not run (nor any higher one)",
        "rows": rows,
    }))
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
    println!("\nrates tried (loop misses / periods vs timer late / wake-ups):");
    for r in s["rows"].as_array().into_iter().flatten() {
        let parts: Vec<String> = r["tried"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|t| match t.get("error") {
                Some(e) => format!("{} Hz failed: {}", t["rate_hz"], e.as_str().unwrap_or("?")),
                None => format!(
                    "{} Hz {}/{} vs {}/{} {}",
                    t["rate_hz"],
                    t["loop_misses"],
                    t["loop_periods"],
                    t["floor_late"],
                    t["floor_periods"],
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
