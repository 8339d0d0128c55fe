//! Which arm did the paper simulate? Runs the paper's three cases on the
//! grid of `flexloop::paper_fit::grid()` (hub inertias Table 1 to 0, both
//! hub-3 forms, NE = 1, 2, 4, the law continuous and sampled at 1 kHz),
//! ranks the arms by their distance from the paper's Table 2, probes the
//! best one (start undeformed, no gravity compensation, no gravity), and
//! writes every table as Markdown.
//!
//! Run: `cargo run --release --example paper_fit -- --out docs/paper-fit.md
//! [--gains presets|paper|both] [--threads 2] [--limit N]`

use flexloop::arm::Hub3Choice;
use flexloop::fingerprint::sig;
use flexloop::paper_fit::{Outcome, Probe, Variant, VariantResult, grid, run};
use flexloop::table2::{Distance, Table2};
use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let out = value("--out").unwrap_or_else(|| "paper-fit.md".into());
    let threads: usize = match value("--threads").map(|t| t.parse()) {
        None => 1,
        Some(Ok(n)) if n >= 1 => n,
        Some(_) => {
            eprintln!("paper_fit: --threads needs a positive integer");
            std::process::exit(2);
        }
    };
    let started = Instant::now();
    let mut variants = match value("--gains").as_deref() {
        None | Some("both") => [grid(false), grid(true)].concat(),
        Some("presets") => grid(false),
        Some("paper") => grid(true),
        Some(other) => {
            eprintln!("paper_fit: --gains must be presets, paper or both, got {other}");
            std::process::exit(2);
        }
    };
    // A smoke run: the first N arms only.
    if let Some(n) = value("--limit").and_then(|n| n.parse().ok()) {
        variants.truncate(n);
    }
    // Parts of the grid: `--elements 1,2`, `--hub3 joint-rate`.
    if let Some(list) = value("--elements") {
        let keep: Vec<usize> = list.split(',').filter_map(|n| n.parse().ok()).collect();
        variants.retain(|v| keep.contains(&v.elements));
    }
    if let Some(h) = value("--hub3") {
        let h: Hub3Choice = h.parse().unwrap_or_else(|e| {
            eprintln!("paper_fit: --hub3: {e}");
            std::process::exit(2);
        });
        variants.retain(|v| Hub3Choice::from(v.hub3) == h);
    }
    // `--probe no-gravity-compensation`: the whole grid without gravity in
    // the computed model (then the best arm is not probed further).
    let grid_probe = match value("--probe").as_deref() {
        None => Probe::None,
        Some("no-gravity-compensation") => Probe::NoGravityCompensation,
        Some(other) => {
            eprintln!("paper_fit: --probe must be no-gravity-compensation, got {other}");
            std::process::exit(2);
        }
    };
    let jobs: Vec<(Variant, Probe)> = variants.iter().map(|v| (*v, grid_probe)).collect();
    let results = run_all(&jobs, threads);
    let best = results
        .iter()
        .filter_map(|r| r.distance.map(|d| (d.all, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, r)| r.clone())
        .expect("at least one arm runs all three cases");
    // What the best arm leaves unexplained, probed.
    let probes = [
        Probe::Undeformed,
        Probe::NoGravityCompensation,
        Probe::NoGravity,
    ];
    let mut jobs: Vec<(Variant, Probe)> = probes.iter().map(|p| (best.variant, *p)).collect();
    if grid_probe != Probe::None {
        jobs.clear();
    }
    // Is a divergence of the continuous law the integrator's? The first
    // diverging continuous variant, again with 4x the RK4 substeps.
    let diverged = results
        .iter()
        .find(|r| r.variant.continuous && r.distance.is_none() && grid_probe == Probe::None);
    if let Some(d) = diverged {
        jobs.push((d.variant, Probe::FinerIntegration));
    }
    let mut probed = vec![best.clone()];
    probed.extend(run_all(&jobs, threads));
    if let Some(d) = diverged {
        probed.insert(probed.len() - 1, d.clone());
    }
    let presets = flexloop::table2::run(&mut |_, _| {}, &mut |_, _| Ok(())).expect("presets");
    let wall = started.elapsed().as_secs_f64();
    let text = report(&results, &best, &probed, &presets, wall, &args.join(" "));
    std::fs::write(&out, text).unwrap_or_else(|e| {
        eprintln!("paper_fit: cannot write {out}: {e}");
        std::process::exit(1);
    });
    eprintln!(
        "paper_fit: {} arms in {wall:.0} s, written {out}",
        results.len()
    );
}

fn run_all(jobs: &[(Variant, Probe)], threads: usize) -> Vec<VariantResult> {
    let next = Mutex::new(0usize);
    let done = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap();
                        *n += 1;
                        *n - 1
                    };
                    let Some((v, probe)) = jobs.get(i) else { break };
                    let r = run(v, *probe).unwrap_or_else(|e| panic!("{}: {e:#}", v.label()));
                    eprintln!(
                        "[{}/{}] {} {probe:?}: {} ({:.1} s)",
                        i + 1,
                        jobs.len(),
                        v.label(),
                        r.distance.map_or("a case diverged".into(), |d| format!(
                            "distance {:.3}",
                            d.all
                        )),
                        r.wall_s
                    );
                    done.lock().unwrap().push((i, r));
                }
            });
        }
    });
    let mut done = done.into_inner().unwrap();
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// "diverged at t = 0.840 s" from the simulation's error.
fn outcome(o: &Outcome) -> String {
    match o {
        Outcome::Ran(e) => {
            let tip = e.tip_pos_m.peak.iter().fold(0.0f64, |m, x| m.max(*x));
            format!("{:.2}", tip * 100.0)
        }
        Outcome::Diverged(msg) => match msg.split_once("at t = ") {
            Some((_, rest)) => format!("diverged at {} s", rest.split(' ').next().unwrap_or("?")),
            None => format!("failed: {msg}"),
        },
    }
}

fn distance(d: Option<Distance>) -> String {
    d.map_or("-".into(), |d| {
        format!("{:.3} ({:.3} / {:.3})", d.all, d.peak, d.r#final)
    })
}

fn summary_row(r: &VariantResult) -> String {
    let v = &r.variant;
    let f = &r.fingerprint;
    format!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
        v.hub_scale,
        Hub3Choice::from(v.hub3),
        v.elements,
        if v.continuous {
            "continuous"
        } else {
            "sampled"
        },
        if v.paper_gains { "paper" } else { "presets'" },
        sig(f.lambda_l),
        sig(f.lambda_u),
        outcome(&r.cases[0]),
        outcome(&r.cases[1]),
        outcome(&r.cases[2]),
        distance(r.distance),
        format_args!("{:.1}", r.wall_s)
    )
}

const SUMMARY_HEAD: &str = "| hubs × Table 1 | hub 3 | NE | law | Ĝ_v | λ_l (paper 1.034) | λ_u (paper 2.708e4) | case 1 peak tip error (cm; paper 4.6) | case 2 (paper 29.9) | case 3 (paper 4.6) | distance: all (peak / final) | wall time (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";

fn report(
    results: &[VariantResult],
    best: &VariantResult,
    probed: &[VariantResult],
    presets: &Table2,
    wall: f64,
    command: &str,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Which arm did the paper simulate? (generated)\n\nGenerated by `cargo run --release --example paper_fit -- {}`: {} arms × 3 cases, 3 s each, plant and computed model on the same arm and mesh, RK4 plant (substeps sized by the plant), gains and constants as in the presets but for stage II's Ĝ_v where the table says \"paper\" (the paper's (40, 40, 80) N s/m instead of the presets' (300, 300, 600)); wall time {wall:.0} s on the project's 2-core VM (Intel(R) Xeon(R) Processor, Linux 6.18, busy: other builds in parallel). Distance: mean |ln(ours/paper)| over the 72 numbers of Table 2 (36 peaks, 36 finals), in brackets over the peaks and the finals alone; \"-\" when a case diverged. Peak tip error: the largest of x, y, z.\n",
        command,
        results.len()
    );
    if results.iter().any(|r| r.probe != Probe::None) {
        let _ = writeln!(
            s,
            "Every arm below is run with the probe {:?} (docs/results.md).\n",
            results[0].probe
        );
    }
    let _ = writeln!(
        s,
        "Today's presets (Table 1's arm, joint-rate hub 3, NE = 2, generalized-α, sampled): distance {}.\n",
        distance(Some(presets.distance))
    );
    s += "## Every arm\n\n";
    s += SUMMARY_HEAD;
    for r in results {
        s += &summary_row(r);
    }
    let mut ranked: Vec<&VariantResult> = results.iter().filter(|r| r.distance.is_some()).collect();
    ranked.sort_by(|a, b| a.distance.unwrap().all.total_cmp(&b.distance.unwrap().all));
    s += "\n## The ten closest\n\n";
    s += SUMMARY_HEAD;
    for r in ranked.iter().take(10) {
        s += &summary_row(r);
    }
    let _ = writeln!(s, "\n## The best fit: {}\n", best.variant.label());
    s += "```\n";
    s += &best.fingerprint.to_text();
    s += "```\n\n";
    if let Some(e) = best.errors() {
        let mut t = Table2::new(e);
        t.meshes = best.variant.label();
        s += &t.to_markdown();
    }
    s += "\n## Probes of what the best fit leaves unexplained\n\n";
    s += "| arm | probe | case 1 peak tip error (cm) | case 2 | case 3 | case 1 final e2 (deg; paper 1.186) | case 1 final ez (m; paper 0.013) | case 1 peak ez (m; paper 0.046) | distance |\n|---|---|---|---|---|---|---|---|---|\n";
    for r in probed {
        let (e2, ez, pz) = match &r.cases[0] {
            Outcome::Ran(e) => (
                format!("{:.3}", e.joint_pos_deg.r#final[1]),
                format!("{:.4}", e.tip_pos_m.r#final[2]),
                format!("{:.4}", e.tip_pos_m.peak[2]),
            ),
            Outcome::Diverged(_) => ("-".into(), "-".into(), "-".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {:?} | {} | {} | {} | {e2} | {ez} | {pz} | {} |",
            r.variant.label(),
            r.probe,
            outcome(&r.cases[0]),
            outcome(&r.cases[1]),
            outcome(&r.cases[2]),
            distance(r.distance)
        );
    }
    s += "\n## Table 2 of every arm that ran all three cases\n\n";
    for r in &ranked {
        let mut t = Table2::new(r.errors().unwrap());
        t.meshes = r.variant.label();
        let _ = writeln!(s, "### {}\n", r.variant.label());
        s += &t.to_markdown();
        s += "\n";
    }
    s += "## Fingerprints (NE and hub 3 decide them; the law does not)\n\n";
    for r in results.iter().filter(|r| r.variant.continuous) {
        let _ = writeln!(s, "```\n{}```\n", r.fingerprint.to_text());
    }
    s
}
