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
    for substeps in [0, flexloop_plant::MAX_SUBSTEPS + 1, 1 << 60] {
        let e = err(&format!(
            "[plant]\nintegrator = \"rk4\"\nsubsteps = {substeps}\n"
        ));
        assert!(e.contains("`plant.substeps` must be 1 to"), "{e}");
    }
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
    // A choice's bad value is refused as the text is read.
    let err = Scenario::from_toml("name = \"x\"\n[trajectory]\nbranch = \"sideways\"\n", "t")
        .unwrap_err();
    assert!(format!("{err:#}").contains("trajectory.branch"), "{err:#}");
}

/// Every named choice: its table, its key and its spellings (the default
/// first), as scenarios have always written them.
const CHOICES: [(&str, &str, [&str; 2]); 8] = [
    ("controller", "tip_velocity", ["rigid-jacobian", "measured"]),
    ("trajectory", "branch", ["up", "down"]),
    ("robust", "layer", ["sampled", "paper"]),
    ("plant", "integrator", ["generalized-alpha", "rk4"]),
    ("plant", "control", ["sampled", "continuous"]),
    ("plant", "hub3", ["joint-rate", "coupled"]),
    ("arm", "hub3", ["joint-rate", "coupled"]),
    ("controller.arm", "hub3", ["joint-rate", "coupled"]),
];

/// The spelling of the choice at `table.key` in `s` (None: not set).
fn choice_name(s: &Scenario, table: &str, key: &str) -> Option<&'static str> {
    Some(match (table, key) {
        ("controller", "tip_velocity") => s.controller.tip_velocity.name(),
        ("trajectory", "branch") => s.trajectory.branch.name(),
        ("robust", "layer") => s.robust.layer.name(),
        ("plant", "integrator") => s.plant.integrator.name(),
        ("plant", "control") => s.plant.control.name(),
        ("plant", "hub3") => s.plant.hub3.name(),
        ("arm", "hub3") => s.arm.hub3?.name(),
        ("controller.arm", "hub3") => s.controller.arm.hub3?.name(),
        other => panic!("no choice at {other:?}"),
    })
}

#[test]
fn a_bad_choice_is_one_line_that_names_its_key() {
    for (table, key, [a, b]) in CHOICES {
        let text = format!("name = \"x\"\n[{table}]\n{key} = \"bogus\"\n");
        let e = format!("{:#}", Scenario::from_toml(&text, "t.toml").unwrap_err());
        assert_eq!(
            e,
            format!(
                "t.toml, line 3: `{table}.{key}`: unknown variant `bogus`, expected `{a}` or `{b}`"
            )
        );
        // Not a string at all: the key is named too.
        let text = format!("name = \"x\"\n[{table}]\n{key} = 3\n");
        let e = format!("{:#}", Scenario::from_toml(&text, "t.toml").unwrap_err());
        assert!(
            e.starts_with(&format!("t.toml, line 3: `{table}.{key}`: ")),
            "{e}"
        );
        assert_eq!(e.lines().count(), 1, "{e}");
    }
}

#[test]
fn every_choice_round_trips_in_its_old_spelling() {
    let defaults = Scenario::from_toml("name = \"x\"\n", "t").unwrap();
    for (table, key, names) in CHOICES {
        // The default is the first spelling ([arm] and [controller.arm]
        // leave hub 3 to `plant.hub3`).
        let default = choice_name(&defaults, table, key);
        assert!(default.is_none_or(|d| d == names[0]), "{table}.{key}");
        for name in names {
            let text = format!("name = \"x\"\n[{table}]\n{key} = \"{name}\"\n");
            let s = Scenario::from_toml(&text, "t").unwrap();
            assert_eq!(choice_name(&s, table, key), Some(name), "{text}");
            // Written out (TOML dumps, summary.json), it is spelled as read,
            // and reads back the same.
            let dump = toml::to_string(&s).unwrap();
            let value: toml::Value = toml::from_str(&dump).unwrap();
            let at = table
                .split('.')
                .fold(&value, |v, t| &v[t])
                .get(key)
                .and_then(toml::Value::as_str);
            assert_eq!(at, Some(name), "{dump}");
            assert_eq!(Scenario::from_toml(&dump, "dump").unwrap(), s, "{dump}");
            let json = serde_json::to_value(&s).unwrap();
            let at = table.split('.').fold(&json, |v, t| &v[t])[key].as_str();
            assert_eq!(at, Some(name), "{json}");
        }
    }
    // name(), Display and FromStr spell every variant as serde does.
    fn spelled<T>(all: &[T])
    where
        T: Copy + std::fmt::Debug + PartialEq + std::fmt::Display + Serialize,
        T: std::str::FromStr<Err = serde::de::value::Error>,
    {
        for &v in all {
            let name = v.to_string();
            assert_eq!(serde_json::to_value(v).unwrap(), name.as_str());
            assert_eq!(name.parse::<T>().unwrap(), v);
            assert!(CHOICES.iter().any(|(_, _, n)| n.contains(&name.as_str())));
        }
        let e = "bogus".parse::<T>().unwrap_err().to_string();
        assert!(e.starts_with("unknown variant `bogus`, expected `"), "{e}");
    }
    spelled(TipVelocityChoice::ALL);
    spelled(BranchChoice::ALL);
    spelled(LayerChoice::ALL);
    spelled(IntegratorChoice::ALL);
    spelled(ControlChoice::ALL);
    spelled(Hub3Choice::ALL);
    assert_eq!(Hub3Choice::ALL.len(), 2);
    assert_eq!(format!("[{:<8}]", IntegratorChoice::Rk4), "[rk4     ]");
}

#[test]
fn a_structure_read_through_toml_names_the_key_without_a_line() {
    let table: toml::Table =
        toml::from_str("name = \"x\"\n[plant]\nintegrator = \"euler\"\n").unwrap();
    let e = format!(
        "{:#}",
        Scenario::from_structure(&table, "dict").unwrap_err()
    );
    assert!(e.starts_with("dict: `plant.integrator`: "), "{e}");
    assert!(e.contains("euler") && !e.contains("line"), "{e}");
    let good: toml::Table = toml::from_str("name = \"x\"\nelements = 4\n").unwrap();
    assert_eq!(Scenario::from_structure(&good, "dict").unwrap().elements, 4);
}

#[test]
fn a_run_with_no_end_survives_json_and_toml_and_has_unbounded_periods() {
    let s = Scenario::from_toml("name = \"soak\"\nduration_s = inf\n", "t").unwrap();
    assert_eq!(s.duration_s, f64::INFINITY);
    assert_eq!(s.cycles().unwrap(), flexloop_node::config::UNBOUNDED);
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["duration_s"], "inf");
    let back: Scenario = serde_json::from_value(json).unwrap();
    assert_eq!(back, s);
    let text = toml::to_string(&s).unwrap();
    assert_eq!(Scenario::from_toml(&text, "t").unwrap(), s);
    let e = format!(
        "{:#}",
        Scenario::from_toml("name = \"x\"\nduration_s = \"long\"\n", "t").unwrap_err()
    );
    assert!(e.contains("expected seconds or \"inf\""), "{e}");
}

#[test]
fn a_name_that_could_be_more_than_one_directory_entry_is_refused() {
    for good in ["paper-case3", "x", "run_2.b", &"n".repeat(NAME_LIMIT)] {
        let text = format!("name = {}\n", toml::Value::String(good.to_owned()));
        assert!(Scenario::from_toml(&text, "t").is_ok(), "{good}");
    }
    for bad in [
        "",
        "..",
        ".hidden",
        "../up",
        "/etc/x",
        "a/b",
        "a\\b",
        "a b",
        "\u{1b}[2J",
        "é",
        &"n".repeat(NAME_LIMIT + 1),
    ] {
        let text = format!("name = {}\n", toml::Value::String(bad.to_owned()));
        let e = format!("{:#}", Scenario::from_toml(&text, "t.toml").unwrap_err());
        assert!(e.starts_with("t.toml: `name`: "), "{bad:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(!e.contains('\u{1b}'), "the name is shown escaped: {e}");
    }
}
