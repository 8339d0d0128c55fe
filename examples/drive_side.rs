//! A drive-side cyclic task that embeds the controller directly: no
//! flexloop processes, no iceoryx2, no allocation in the cycle. The plant
//! crate stands in for the drive's arm; the controller is constructed once
//! from a validated configuration and stepped every period.
//!
//! Run: `cargo run --release --example drive_side`

use flexloop_control::{Controller, PaperCase};
use flexloop_plant::{Plant, PlantConfig};

fn main() {
    // The arm as the scenarios model it, and a controller whose model is
    // off by the paper's case 3 errors, with the robust compensator (the
    // same configuration as scenarios/paper-case3.toml).
    let arm = PaperCase::arm();
    let cfg = PaperCase::MassLowStiffHighRobust.config();
    let mut ctrl = match Controller::<2, 19, 16>::new(cfg) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("drive_side: controller configuration refused: {e}");
            std::process::exit(2);
        }
    };
    let mut plant = match Plant::<2, 19, 16>::new(arm, PlantConfig::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("drive_side: plant refused: {e}");
            std::process::exit(2);
        }
    };
    let start = ctrl.trajectory().at(0.0).map(|r| r.q).unwrap_or_default();
    if let Err(e) = plant.rest_at(&start) {
        eprintln!("drive_side: {e}");
        std::process::exit(2);
    }
    // The drive's cyclic task: measure, step, apply. 3 s at 1 kHz.
    let period = 1e-3;
    let mut peak_tip_error: f64 = 0.0;
    for k in 0..3000 {
        let t = k as f64 * period;
        let m = plant.measurement();
        let cmd = ctrl.step(t, &m);
        if let Some(r) = ctrl.trajectory().at(t) {
            let e = (0..3)
                .map(|i| (m.tip[i] - r.tip[i]).abs())
                .fold(0.0, f64::max);
            peak_tip_error = peak_tip_error.max(e);
        }
        if let Err(e) = plant.step(&cmd.torque) {
            eprintln!("drive_side: at t = {t:.3} s: {e}");
            std::process::exit(1);
        }
    }
    let end = ctrl.trajectory().end().tip;
    let m = plant.measurement();
    let final_error = (0..3)
        .map(|i| (m.tip[i] - end[i]).abs())
        .fold(0.0, f64::max);
    println!("drive-side loop, paper case 3 model errors, 3000 cycles at 1 kHz");
    println!(
        "peak tip error {:.2} cm, final {:.2} cm",
        peak_tip_error * 100.0,
        final_error * 100.0
    );
}
