//! `flexloop sim` and `flexloop table2`: offline runs of scenarios.

use crate::cli::parse_elements;
use anyhow::{Context, Result};
use clap::Args;
use flexloop::record_stream::Streamed;
use flexloop::results::write_json;
use flexloop::scenario::Scenario;
use flexloop::sim::{Scalar, SimStats};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

/// `flexloop sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// A built-in case: paper-case1, paper-case2, paper-case3 or
    /// paper-case3-fine (default: plant NE = 8, model NE = 2).
    #[arg(long, conflicts_with = "scenario")]
    pub case: Option<String>,
    /// A scenario TOML file instead of a built-in case.
    #[arg(long)]
    pub scenario: Option<std::path::PathBuf>,
    /// Output directory (default: results/<case>).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// The controller's arithmetic: f64, or the law cast to f32 (what a
    /// single-precision FPU runs: `flexloop run --pil cortex-m4` equals
    /// `flexloop sim --law f32`).
    #[arg(long, default_value = "f64", value_parser = ["f64", "f32"])]
    pub law: String,
}

/// `flexloop table2`.
#[derive(Debug, Args)]
pub struct Table2Args {
    /// Output directory (default: results/table2).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Elements per link of the plant (the emulated arm) in every case; the
    /// controller's model keeps the cases' NE = 2. 2 (default) or 4 or 8.
    #[arg(long, default_value_t = 2, value_parser = parse_elements)]
    pub plant_elements: usize,
    /// Also run the `paper-fit-case1|2|3` presets (the arm that fits the
    /// paper best, docs/results.md) and print both tables.
    #[arg(long)]
    pub fit: bool,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// A progress line on stderr when it is a terminal.
pub fn progress_printer(label: &str) -> impl FnMut(f64) + '_ {
    let tty = std::io::stderr().is_terminal();
    move |f: f64| {
        if tty {
            eprint!("\r{label}: {:3.0} %", f * 100.0);
            if f >= 1.0 {
                eprintln!();
            }
            let _ = std::io::stderr().flush();
        }
    }
}

/// Runs one scenario, streaming trajectory.csv, then summary.json and
/// plots.
pub fn run_and_write(
    s: &Scenario,
    dir: &Path,
    plots: bool,
    scalar: Scalar,
) -> Result<(SimStats, Streamed)> {
    let cfg = s.to_config().map_err(flexloop::BadInput::wrap)?;
    flexloop::offline_files::run_to_dir(
        s,
        &cfg,
        scalar,
        dir,
        plots,
        &mut progress_printer(&format!("simulating {}", s.name)),
    )
}

pub fn run_sim(args: &SimArgs) -> Result<()> {
    let s = Scenario::choose(args.case.as_deref(), args.scenario.as_deref())
        .map_err(flexloop::BadInput::wrap)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&s.name));
    let scalar = match args.law.as_str() {
        "f32" => Scalar::F32,
        _ => Scalar::F64,
    };
    let (out, streamed) = run_and_write(&s, &dir, !args.no_plots, scalar)?;
    println!(
        "{}: {} ({} cycles at {} Hz, {})",
        s.name,
        s.description,
        out.periods,
        s.rate_hz,
        mesh_line(&s)
    );
    flexloop::summary::print_errors(&streamed.errors);
    if let Some(c) = &streamed.cycles {
        flexloop::summary::print_cycles(c);
    }
    if s.robust.enabled {
        println!(
            "robust compensator: Phi up to {:.3e} rad/s^2, boundary layer {:.3e}, |Delta u| up to {:.3e} rad/s^2",
            out.phi_max, out.layer_width, out.delta_u_max
        );
    }
    if out.flags != 0 {
        println!("controller flags seen: {:#x}", out.flags);
    }
    println!("results in {}", dir.display());
    Ok(())
}

pub fn run_table2(args: &Table2Args) -> Result<()> {
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join("table2"));
    let mut progress = |name: &str, f: f64| progress_printer(&format!("simulating {name}"))(f);
    let mut sets = vec![("table2", flexloop::table2::CASES)];
    if args.fit {
        sets.push(("table2-fit", flexloop::table2::FIT_CASES));
    }
    let mut all_pass = true;
    for (file, cases) in sets {
        let table = flexloop::table2::run_cases(
            cases,
            args.plant_elements,
            flexloop::sim::Scalar::F64,
            &mut progress,
            &mut |s, out| {
                flexloop::offline_files::write_kept(s, out, &dir.join(&s.name), !args.no_plots)
                    .map(|_| ())
            },
        )?;
        write_json(&dir.join(format!("{file}.json")), &table)?;
        let md = dir.join(format!("{file}.md"));
        flexloop_files::write(&md, table.to_markdown().as_bytes())
            .with_context(|| format!("cannot write {}", md.display()))?;
        print_table(&table);
        // The shape checks are the Table 1 presets'; the fit is reported.
        all_pass &= file != "table2" || table.checks.iter().all(|c| c.pass);
        println!(
            "written: {}/{file}.json, {file}.md, and one folder per case\n",
            dir.display()
        );
    }
    if all_pass {
        Ok(())
    } else {
        anyhow::bail!("the reproduction fails a check of Table 2's shape (see above)")
    }
}

fn print_table(table: &flexloop::table2::Table2) {
    println!(
        "Table 2 ({}): joint and tip errors, ours (paper's in parentheses); 3 s runs, 1 kHz, {}",
        table.cases.join(", "),
        table.meshes
    );
    print!("{:<24}{:<5}", "", "");
    for c in 1..=3 {
        print!(
            "{:>19}{:>19}",
            format!("case {c} peak"),
            format!("case {c} final")
        );
    }
    println!();
    for (label, prec, names, get) in flexloop::table2::rows() {
        for (axis, name) in names.iter().enumerate() {
            print!("{:<24}{:<5}", if axis == 0 { label } else { "" }, name);
            for c in 0..3 {
                let (o, p) = (get(&table.ours[c]), get(&table.paper[c]));
                print!(
                    "{:>19}{:>19}",
                    format!("{:.prec$} ({:.prec$})", o.peak[axis], p.peak[axis]),
                    format!("{:.prec$} ({:.prec$})", o.r#final[axis], p.r#final[axis])
                );
            }
            println!();
        }
    }
    let d = &table.distance;
    println!(
        "distance from the paper (mean |ln(ours/paper)|): {:.3} over all 72 numbers, {:.3} over the peaks, {:.3} over the finals",
        d.all, d.peak, d.r#final
    );
    for c in &table.checks {
        println!(
            "{} {}: {:.4}",
            if c.pass { "ok  " } else { "FAIL" },
            c.what,
            c.value
        );
    }
}

/// "NE = 2" for equal meshes, else "plant NE = 8, controller NE = 2",
/// with the plant's integrator.
pub fn mesh_line(s: &Scenario) -> String {
    let (p, c) = s.meshes();
    let ne = if p == c {
        format!("NE = {p}")
    } else {
        format!("plant NE = {p}, controller NE = {c}")
    };
    format!("{ne}, plant {}", s.plant.integrator)
}
