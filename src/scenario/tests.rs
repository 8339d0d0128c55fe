//! The scenario's unit tests: presets, TOML files and their errors.

use super::*;
use flexloop_model::{ArmParams, Hub3};

fn preset_config(name: &str) -> RunConfig {
    Scenario::preset(name).unwrap().to_config().unwrap()
}

#[test]
fn presets_parse_and_differ_as_the_paper_says() {
    let c1 = preset_config("paper-case1");
    let c2 = preset_config("paper-case2");
    let c3 = preset_config("paper-case3");
    let arm = ArmParams {
        hub3: Hub3::JointRate,
        ..ArmParams::table1()
    };
    assert_eq!(c1.plant, arm);
    assert_eq!(c1.controller.model, arm);
    assert_eq!(c2.controller.model, arm.scaled(0.75, 1.0));
    assert_eq!(c3.controller.model, arm.scaled(0.75, 1.25));
    assert!(c1.controller.robust.is_none() && c2.controller.robust.is_none());
    assert!(c3.controller.robust.is_some());
    assert_eq!(
        (c3.cycles, c3.plant_elements, c3.controller_elements),
        (3000, 2, 2)
    );
    assert_eq!(c3.integrator, Integrator::generalized_alpha());
    assert!(Scenario::preset("paper-case4").is_err());
}

#[test]
fn presets_equal_the_control_crates_paper_cases() {
    // Embedders (examples/drive_side.rs, the C ABI) take the cases from
    // flexloop_control::PaperCase, not from these files: they must agree.
    for case in flexloop_control::PaperCase::ALL {
        let name = format!("paper-case{}", case.number());
        let rc = Scenario::preset(&name).unwrap().to_config().unwrap();
        // The scenarios add the actuator limits (the plant's, far above
        // what the cases ask for); the embedder chooses its own.
        let limited = ControllerConfig {
            torque_limit: rc.safety.torque_limit,
            ..case.config()
        };
        assert_eq!(rc.controller, limited, "{name}");
        assert_eq!(rc.plant, flexloop_control::PaperCase::arm(), "{name}");
        assert_eq!(rc.period, 1e-3, "{name}");
    }
}

#[test]
fn the_watchdog_is_a_time_by_default_or_a_count_of_periods() {
    let cfg = |extra: &str| {
        Scenario::from_toml(&format!("name = \"x\"\n{extra}"), "t")
            .unwrap()
            .to_config()
    };
    assert_eq!(cfg("").unwrap().safety.watchdog_misses, 20);
    assert_eq!(
        cfg("rate_hz = 10000.0\n").unwrap().safety.watchdog_misses,
        200
    );
    let ms = "rate_hz = 10000.0\n[plant]\nwatchdog_ms = 5.0\n";
    assert_eq!(cfg(ms).unwrap().safety.watchdog_misses, 50);
    let n = "rate_hz = 10000.0\n[plant]\nwatchdog_misses = 7\n";
    assert_eq!(cfg(n).unwrap().safety.watchdog_misses, 7);
    let both = "[plant]\nwatchdog_ms = 5.0\nwatchdog_misses = 7\n";
    assert!(format!("{:#}", cfg(both).unwrap_err()).contains("watchdog_ms"));
    let zero = "[plant]\nwatchdog_ms = 0.0\n";
    assert!(format!("{:#}", cfg(zero).unwrap_err()).contains("watchdog_ms"));
}

#[test]
fn meshes_and_integrator_keys() {
    let fine = preset_config("paper-case3-fine");
    let c3 = preset_config("paper-case3");
    assert_eq!((fine.plant_elements, fine.controller_elements), (8, 2));
    assert_eq!(fine.integrator, Integrator::generalized_alpha());
    // Case 3's errors, unchanged: only the plant's mesh differs.
    assert_eq!(fine.controller, c3.controller);
    assert_eq!(fine.plant, c3.plant);
    assert_eq!(
        Scenario::choose(None, None).unwrap().name,
        "paper-case3-fine"
    );
    let cfg =
        |extra: &str| Scenario::from_toml(&format!("name = \"x\"\n{extra}"), "t")?.to_config();
    let c = cfg("elements = 4\n[plant]\nelements = 8\n").unwrap();
    assert_eq!((c.plant_elements, c.controller_elements), (8, 4));
    let c = cfg("elements = 8\n[controller]\nelements = 1\n").unwrap();
    assert_eq!((c.plant_elements, c.controller_elements), (8, 1));
    let err = |extra: &str| format!("{:#}", cfg(extra).unwrap_err());
    for bad in [
        "[plant]\nelements = 2\n[controller]\nelements = 8\n",
        "[plant]\nelements = 1\n",
    ] {
        let e = err(bad);
        assert!(
            e.contains("plant.elements") && e.contains("controller.elements"),
            "{e}"
        );
    }
    assert!(err("[plant]\nelements = 3\n").contains("plant.elements"));
    let c = cfg("[plant]\nintegrator = \"rk4\"\nsubsteps = 20\n").unwrap();
    assert_eq!((c.integrator, c.substeps), (Integrator::Rk4, Some(20)));
    let c = cfg("[plant]\nrho_inf = 0.5\nsteps_per_period = 4\n").unwrap();
    assert_eq!(
        c.integrator,
        Integrator::GeneralizedAlpha {
            rho_inf: 0.5,
            steps_per_period: 4,
            newton_iterations: 2
        }
    );
    assert!(err("[plant]\nintegrator = \"rk4\"\nrho_inf = 0.5\n").contains("plant.rho_inf"));
    assert!(err("[plant]\nsubsteps = 20\n").contains("plant.substeps"));
    assert!(err("[plant]\nrho_inf = 1.5\n").contains("plant.rho_inf"));
    assert!(err("[plant]\nintegrator = \"euler\"\n").contains("plant.integrator"));
    let e = err("[plant]\nhub3 = \"coupled\"\n");
    assert!(
        e.contains("plant.integrator") && e.contains("plant.hub3"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1);
    assert!(cfg("[plant]\nhub3 = \"coupled\"\nintegrator = \"rk4\"\n").is_ok());
}

#[test]
fn wrong_keys_and_values_are_named() {
    let err = Scenario::from_toml("name = \"x\"\nrate = 5\n", "t.toml").unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("rate") && msg.contains("t.toml, line 2"),
        "{msg}"
    );
    let err = Scenario::from_toml("name = \"x\"\n[gains]\ngp = \"fast\"\n", "t.toml").unwrap_err();
    assert!(format!("{err:#}").contains("line 3"), "{err:#}");
    let s = Scenario::from_toml("name = \"x\"\nelements = 3\n", "t").unwrap();
    assert!(format!("{:#}", s.to_config().unwrap_err()).contains("elements"));
    let s =
        Scenario::from_toml("name = \"x\"\n[trajectory]\nbranch = \"sideways\"\n", "t").unwrap();
    assert!(format!("{:#}", s.to_config().unwrap_err()).contains("trajectory.branch"));
}
