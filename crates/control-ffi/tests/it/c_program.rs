//! A C program (tests/c/drive_loop.c) built with the system C compiler
//! against the header and the staticlib, run as a drive-side loop on the
//! emulated arm; its torques must equal, bit for bit, the same loop run
//! here on the Rust crates directly.
//!
//! The staticlib is the one `cargo test` built with the rlib (see
//! `find_staticlib`). Needs a C compiler: `$CC`, else `cc`.

use flexloop_control::{Controller, PaperCase, Real};
use flexloop_control_ffi::{
    FLEXLOOP_ERR_PERIOD, FlexloopCommand, FlexloopControllerParams, FlexloopMeasurement,
    FlexloopReference,
};
use flexloop_plant::{Plant, PlantConfig};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The staticlib cargo built for this test run. The library target has
/// crate-type staticlib as well as rlib, so building the rlib this test
/// links also wrote `libflexloop_control_ffi-<hash>.a` beside this test
/// executable (target/<profile>/deps). Older builds (other profiles or
/// feature sets) may have left others; the newest is from this run's
/// build or later, so it is current with the sources. Any current build
/// gives the same bits: Rust never contracts or reorders float operations
/// whatever the optimisation level, and this crate turns on nalgebra's
/// `std` in every build (Cargo.toml), so the math library is the same.
fn find_staticlib() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("the deps directory");
    let newest = std::fs::read_dir(deps)
        .expect("read the deps directory")
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("libflexloop_control_ffi-") && name.ends_with(".a")
        })
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .max();
    match newest {
        Some((_, path)) => path,
        None => panic!(
            "no libflexloop_control_ffi-*.a in {}: is crate-type staticlib gone from Cargo.toml?",
            deps.display()
        ),
    }
}

/// The compiled C program, built once per test run.
fn drive_loop() -> &'static Path {
    static EXE: OnceLock<PathBuf> = OnceLock::new();
    EXE.get_or_init(|| {
        let lib = find_staticlib();
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
        let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join("drive_loop");
        let cc = std::env::var_os("CC").unwrap_or_else(|| "cc".into());
        let mut cmd = Command::new(&cc);
        cmd.args([
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-O2",
            "-I",
        ])
        .arg(dir.join("include"))
        .arg(dir.join("tests/c/drive_loop.c"))
        .arg(&lib)
        .arg("-o")
        .arg(&exe);
        // What rustc's --print native-static-libs lists for a std staticlib.
        if cfg!(target_os = "linux") {
            cmd.args([
                "-lgcc_s",
                "-lutil",
                "-lrt",
                "-lpthread",
                "-lm",
                "-ldl",
                "-lc",
            ]);
        } else {
            cmd.args(["-lpthread", "-lm"]);
        }
        let out = cmd.output().unwrap_or_else(|e| panic!("run {cc:?}: {e}"));
        assert!(
            out.status.success(),
            "compiling drive_loop.c failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        exe
    })
}

fn run_c(case: u32, cycles: usize) -> String {
    run_c_law(case, cycles, &[])
}

/// `law`: `[]` for the f64 law, `["f32"]` for the f32 one.
fn run_c_law(case: u32, cycles: usize, law: &[&str]) -> String {
    let out = Command::new(drive_loop())
        .args([case.to_string(), cycles.to_string()])
        .args(law)
        .output()
        .expect("run drive_loop");
    assert!(
        out.status.success(),
        "drive_loop failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// One `step` line's values, or the values of a named line.
fn record<'a>(out: &'a str, key: &str) -> Vec<Vec<&'a str>> {
    out.lines()
        .filter_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix(' ')))
        .map(|r| r.split(' ').collect())
        .collect()
}

fn bits(s: &str) -> u64 {
    // %.17g round-trips every double exactly.
    s.parse::<f64>().expect("a number").to_bits()
}

struct RustRun {
    steps: Vec<([f64; 3], u32, u32)>,
    peak: f64,
    final_tip: [f64; 3],
}

/// The C program's loop, on the crates directly.
fn run_rust(case: PaperCase, cycles: usize) -> RustRun {
    run_rust_with(Controller::<2, 19, 16>::new(case.config()).unwrap(), cycles)
}

fn run_rust_with<T: Real>(mut ctrl: Controller<2, 19, 16, T>, cycles: usize) -> RustRun {
    let period = 1e-3;
    let cfg = PlantConfig {
        period,
        substeps: None,
    };
    let mut plant = Plant::<2, 19, 16>::new(PaperCase::arm(), cfg).unwrap();
    plant
        .rest_at(&ctrl.trajectory().at(0.0).unwrap().q)
        .unwrap();
    let mut run = RustRun {
        steps: Vec::with_capacity(cycles),
        peak: 0.0,
        final_tip: [0.0; 3],
    };
    for k in 0..cycles {
        let t = k as f64 * period;
        let m = plant.measurement();
        let cmd = ctrl.step(t, &m);
        run.steps.push((cmd.torque, cmd.stage as u32, cmd.flags.0));
        let r = ctrl.trajectory().at(t).unwrap();
        for i in 0..3 {
            let e = (m.tip[i] - r.tip[i]).abs();
            if e > run.peak {
                run.peak = e;
            }
        }
        plant.step(&cmd.torque).unwrap();
    }
    run.final_tip = plant.measurement().tip;
    run
}

fn assert_same(case: PaperCase, cycles: usize) -> RustRun {
    let c = run_c(case.number(), cycles);
    let rust = run_rust(case, cycles);
    assert_outputs_equal(case, cycles, &c, rust)
}

fn assert_outputs_equal(case: PaperCase, cycles: usize, c: &str, rust: RustRun) -> RustRun {
    let steps = record(c, "step");
    assert_eq!(steps.len(), cycles, "C printed {} steps", steps.len());
    for (k, (line, (torque, stage, flags))) in steps.iter().zip(&rust.steps).enumerate() {
        assert_eq!(line[0], k.to_string());
        for i in 0..3 {
            assert_eq!(
                bits(line[1 + i]),
                torque[i].to_bits(),
                "{case:?}, k = {k}, torque {i}: C {} vs Rust {:e}",
                line[1 + i],
                torque[i]
            );
        }
        assert_eq!(line[4], stage.to_string(), "{case:?}, k = {k}: stage");
        assert_eq!(line[5], flags.to_string(), "{case:?}, k = {k}: flags");
    }
    assert_eq!(bits(record(c, "peak_tip_error")[0][0]), rust.peak.to_bits());
    let tip = &record(c, "final_tip")[0];
    for i in 0..3 {
        assert_eq!(bits(tip[i]), rust.final_tip[i].to_bits(), "final tip {i}");
    }
    rust
}

#[test]
fn the_c_loop_equals_the_rust_loop_bit_for_bit_in_case_3() {
    // 3 s: stage I through the helix, the switch at 1 s, stage II.
    let run = assert_same(PaperCase::MassLowStiffHighRobust, 3000);
    assert!(run.steps.iter().any(|s| s.1 == 1) && run.steps.iter().any(|s| s.1 == 2));
    // What examples/drive_side.rs prints for this case: 1.10 cm, 0.24 cm.
    assert!((run.peak - 0.0110).abs() < 5e-4, "peak {}", run.peak);
}

#[test]
fn the_c_loop_with_the_f32_law_equals_the_rust_loop_bit_for_bit() {
    // flexloop_controller_f32_create / _f32_init against
    // Controller::new(..).cast::<f32>(): the same torques to the bit, 1.5 s
    // of case 3 (stage I with the compensator, the switch, stage II).
    let case = PaperCase::MassLowStiffHighRobust;
    let c = run_c_law(case.number(), 1500, &["f32"]);
    let ctrl = Controller::<2, 19, 16>::new(case.config()).unwrap();
    let rust = assert_outputs_equal(case, 1500, &c, run_rust_with(ctrl.cast::<f32>(), 1500));
    assert!(rust.steps.iter().any(|s| s.1 == 2), "reaches stage II");
    // The f32 law tracks like the f64 one (1.10 cm peak tip error).
    assert!((rust.peak - 0.0110).abs() < 5e-4, "peak {}", rust.peak);
}

#[test]
fn the_c_loop_equals_the_rust_loop_in_cases_1_and_2() {
    for case in [PaperCase::ExactModel, PaperCase::MassLow] {
        assert_same(case, 400);
    }
}

#[test]
fn c_sees_the_rust_layout_and_the_error_codes() {
    let c = run_c(3, 1);
    let layout: Vec<usize> = record(&c, "layout")[0]
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(
        layout,
        [
            size_of::<FlexloopControllerParams>(),
            size_of::<FlexloopMeasurement>(),
            size_of::<FlexloopCommand>(),
            size_of::<FlexloopReference>(),
            std::mem::offset_of!(FlexloopCommand, stage),
        ]
    );
    let refused = &record(&c, "refused")[0];
    assert_eq!(refused[0], FLEXLOOP_ERR_PERIOD.to_string());
    assert_eq!(
        refused[1..].join(" "),
        "the period must be finite and positive (a plant: 1 us to 1 s)"
    );
}
