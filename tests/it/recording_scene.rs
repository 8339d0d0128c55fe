//! The 3D scene through the real binaries: `flexloop run` records the arm
//! for Foxglove's 3D panel as `foxglove.SceneUpdate` (protobuf, the
//! Foxglove SDK's schema) on `/flexloop/scene/*`, drawn from the plant's
//! announced scenario with the plant's own kinematics. What is drawn is
//! checked against what the plant recorded: the drawn tip is the plant's
//! tip, the drawn desired tip the controller's reference, the drawn helix
//! passes through every reference the controller followed.

use crate::common;

use common::{TempDir, instance, run};
use foxglove::Decode;
use foxglove::messages::{Point3, SceneEntity, SceneUpdate};
use serde_json::Value;
use std::collections::BTreeMap;

/// The run's messages: the states by log time, and every scene message
/// (topic, log time, its one entity).
struct Recorded {
    states: BTreeMap<u64, Value>,
    scene: Vec<(String, u64, SceneEntity)>,
}

fn read(path: &std::path::Path) -> Recorded {
    let buf = std::fs::read(path).unwrap();
    let mut rec = Recorded {
        states: BTreeMap::new(),
        scene: Vec::new(),
    };
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        if topic == "/flexloop/state" {
            rec.states.insert(m.log_time, common::message_json(&m));
        } else if topic.starts_with("/flexloop/scene/") {
            assert_eq!(m.channel.message_encoding, "protobuf", "{topic}");
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.name, "foxglove.SceneUpdate");
            assert_eq!(schema.encoding, "protobuf");
            let sdk = <SceneUpdate as foxglove::Encode>::get_schema().unwrap();
            assert_eq!(
                schema.data.as_ref(),
                sdk.data.as_ref(),
                "the SDK's descriptor"
            );
            let u = SceneUpdate::decode(m.data.as_ref()).unwrap();
            assert_eq!(u.entities.len(), 1, "{topic}: one whole entity");
            let e = u.entities.into_iter().next().unwrap();
            assert_eq!(e.frame_id, "world");
            rec.scene.push((topic, m.log_time, e));
        }
    }
    rec
}

fn v3(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn p3(p: &Point3) -> [f64; 3] {
    [p.x, p.y, p.z]
}

fn sphere_at(e: &SceneEntity, i: usize) -> [f64; 3] {
    let p = e.spheres[i].pose.unwrap().position.unwrap();
    [p.x, p.y, p.z]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// Distance from `p` to the polyline `line`.
fn to_polyline(p: [f64; 3], line: &[[f64; 3]]) -> f64 {
    line.windows(2)
        .map(|w| {
            let d: Vec<f64> = (0..3).map(|i| w[1][i] - w[0][i]).collect();
            let len2: f64 = d.iter().map(|x| x * x).sum();
            let s = if len2 > 0.0 {
                ((0..3).map(|i| (p[i] - w[0][i]) * d[i]).sum::<f64>() / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            dist(p, [0, 1, 2].map(|i| w[0][i] + s * d[i]))
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_run_draws_the_arm_the_plant_recorded_and_the_path_the_controller_followed() {
    let dir = TempDir::new("scene");
    let inst = instance("scene");
    // A real-time run, so that the arm frames are thinned in real time
    // (50 Hz of 1 kHz); its plant has another mesh than the default case's.
    let o = run(
        &inst,
        &dir.path("run"),
        &["--case", "paper-case1", "--duration", "1"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = read(&dir.0.join("run/run.mcap"));
    assert_eq!(rec.states.len(), 1000);
    let of = |t: &'static str| rec.scene.iter().filter(move |(topic, ..)| topic == t);

    // The arm: each frame is one recorded period, drawn with its own
    // state: the tip sphere is the plant's tip, the green one the
    // reference, the centreline ends at the tip and its link 2 at the
    // elbow joint. At most one frame per 20 ms of log time.
    let arms: Vec<_> = of("/flexloop/scene/arm").collect();
    for (_, t, e) in &arms {
        let state = &rec.states[t];
        assert_eq!(e.id, "arm");
        assert_eq!(e.spheres.len(), 5, "three joints, the tip, the desired tip");
        assert!(dist(sphere_at(e, 3), v3(&state["tip"])) < 1e-12);
        assert!(dist(sphere_at(e, 4), v3(&state["tip_des"])) < 1e-12);
        let line: Vec<[f64; 3]> = e.lines[0].points.iter().map(p3).collect();
        assert_eq!(line.len(), 2 + 2 * 13, "base, shoulder, 13 points a link");
        assert!(dist(*line.last().unwrap(), v3(&state["tip"])) < 1e-12);
        assert!(
            dist(line[2 + 12], sphere_at(e, 2)) < 1e-12,
            "link 2 ends at joint 3"
        );
        assert!(
            dist(line[2 + 13], sphere_at(e, 2)) < 1e-12,
            "where link 3 starts"
        );
        assert_eq!(line[1], [0.0, 0.0, 0.12], "link 1 is rigid, Table 1's a1");
    }
    let times: Vec<u64> = arms.iter().map(|(_, t, _)| *t).collect();
    // The first period of each 20 ms slot of log time is drawn, and the
    // last period at the end even if its slot had a frame.
    let mut firsts: Vec<u64> = Vec::new();
    for t in rec.states.keys() {
        if firsts
            .last()
            .is_none_or(|f| f / 20_000_000 != t / 20_000_000)
        {
            firsts.push(*t);
        }
    }
    let mut drawn = times.clone();
    if drawn.len() == firsts.len() + 1 {
        drawn.pop();
    }
    assert_eq!(drawn, firsts, "one frame per slot, its first period");
    assert_eq!(times.last(), rec.states.keys().last(), "the last period");
    // The links deflect: the exaggerated line leaves the true one.
    let bent = arms.iter().any(|(_, _, e)| {
        let a = p3(e.lines[0].points.last().unwrap());
        let b = p3(e.lines[1].points.last().unwrap());
        dist(a, b) > 1e-3
    });
    assert!(bent, "the exaggerated deflection shows");

    // The desired path: the helix the controller followed; every recorded
    // reference lies on it (within the chord of its 400 segments).
    let desired: Vec<_> = of("/flexloop/scene/desired").collect();
    assert!(!desired.is_empty());
    let helix: Vec<[f64; 3]> = desired[0].2.lines[0].points.iter().map(p3).collect();
    assert_eq!(helix.len(), 401);
    for s in rec.states.values() {
        let d = to_polyline(v3(&s["tip_des"]), &helix);
        assert!(d < 1e-4, "a reference {d} m off the drawn helix");
    }
    assert!(
        dist(
            helix[0],
            v3(&rec.states.values().next().unwrap()["tip_des"])
        ) < 1e-12
    );

    // The tip's path: the last one is every arm frame's tip, in order.
    let last = of("/flexloop/scene/tip_path").next_back().unwrap();
    let path: Vec<[f64; 3]> = last.2.lines[0].points.iter().map(p3).collect();
    let tips: Vec<[f64; 3]> = arms.iter().map(|(_, _, e)| sphere_at(e, 3)).collect();
    assert_eq!(path, tips);
}

#[test]
fn no_scene_leaves_the_scene_out_and_everything_else_in() {
    let dir = TempDir::new("no-scene");
    let inst = instance("no-scene");
    let o = run(
        &inst,
        &dir.path("run"),
        &[
            "--case",
            "paper-case1",
            "--lockstep",
            "--duration",
            "0.3",
            "--no-scene",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = read(&dir.0.join("run/run.mcap"));
    assert_eq!(rec.states.len(), 300);
    assert!(rec.scene.is_empty(), "{} scene messages", rec.scene.len());
    // A rate that is not one is refused, in one line.
    let o = run(&inst, &dir.path("bad"), &["--scene-rate-hz", "0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--scene-rate-hz"), "{err}");
}
