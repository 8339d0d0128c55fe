//! A synthetic helix for trying the live view in Foxglove without a run.
//!
//! ```text
//! cargo run --release -p flexloop-live --example live_demo [ADDR]
//! ```
//!
//! then in Foxglove: Open connection → Foxglove WebSocket →
//! `ws://localhost:8765` (or the address given). It stamps messages as a
//! 1 kHz loop would (log time advances 1 ms per step) and lets the live view
//! thin them to 50 Hz:
//!
//! - `/tip` (`flexloop.demo.Tip`): time, tip and desired tip position, m,
//!   and the deflection, mm: plot `/tip.x` and `/tip.desired.x`.
//! - `/tip_path` (`foxglove.PosesInFrame`): the tip's last 2 s; in a 3D
//!   panel, show it as a line.
//! - `/desired_path` (`foxglove.PosesInFrame`): the whole helix, once a
//!   second (a panel opened later still gets it).
//! - `/events` (`flexloop.demo.Event`, unthinned): one per pass.
//!
//! The path is the paper's helix (radius 0.25 m, pitch 0.025 m, 1.5
//! turns about an axis through (0.68315, 0) m), slowed to 3 s a pass and
//! repeated, with a 5 mm, 4 Hz ringing after each start as a flexible arm
//! would show. Stop it with Ctrl-C.

use std::collections::VecDeque;
use std::f64::consts::TAU;
use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use flexloop_live::{DEFAULT_ADDR, LiveOptions, LiveView};

const CENTRE: [f64; 3] = [0.68315, 0.0, 0.04453];
const RADIUS: f64 = 0.25;
const PITCH: f64 = 0.025;
const TURNS: f64 = 1.5;
const PASS_S: f64 = 3.0;
const STEP_NS: u64 = 1_000_000;
/// Poses kept in `/tip_path`: 2 s at the 50 Hz they are sampled at.
const PATH_POSES: usize = 100;

const TIP_SCHEMA: &str = r#"{
  "title": "flexloop.demo.Tip",
  "type": "object",
  "properties": {
    "t": { "type": "number", "description": "time in the pass, s" },
    "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" },
    "desired": {
      "type": "object",
      "properties": { "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } }
    },
    "deflection_mm": { "type": "number" }
  }
}"#;
const EVENT_SCHEMA: &str = r#"{
  "title": "flexloop.demo.Event",
  "type": "object",
  "properties": { "kind": { "type": "string" }, "pass": { "type": "integer" } }
}"#;
/// Foxglove's own schema of the type (MIT, from foxglove/foxglove-sdk
/// `schemas/jsonschema/PosesInFrame.json`); its name lets the 3D panel
/// draw the message.
const POSES_SCHEMA: &str = include_str!("poses_in_frame.schema.json");

/// The desired tip at time `t` into a pass, m.
fn helix(t: f64) -> [f64; 3] {
    let s = (t / PASS_S).clamp(0.0, 1.0);
    let angle = TAU * TURNS * s;
    [
        CENTRE[0] + RADIUS * angle.cos(),
        CENTRE[1] + RADIUS * angle.sin(),
        CENTRE[2] + PITCH * TURNS * s,
    ]
}

/// The tip's ringing at time `t` into a pass, m (radial).
fn deflection(t: f64) -> f64 {
    0.005 * (-1.5 * t).exp() * (TAU * 4.0 * t).cos()
}

fn point_json([x, y, z]: [f64; 3]) -> String {
    format!(r#"{{"x":{x},"y":{y},"z":{z}}}"#)
}

fn poses_json(log_time_ns: u64, points: impl Iterator<Item = [f64; 3]>) -> String {
    let poses: Vec<String> = points
        .map(|p| {
            format!(
                r#"{{"position":{},"orientation":{{"x":0,"y":0,"z":0,"w":1}}}}"#,
                point_json(p)
            )
        })
        .collect();
    format!(
        r#"{{"timestamp":{{"sec":{},"nsec":{}}},"frame_id":"world","poses":[{}]}}"#,
        log_time_ns / 1_000_000_000,
        log_time_ns % 1_000_000_000,
        poses.join(",")
    )
}

fn main() -> ExitCode {
    let addr: SocketAddr = match std::env::args().nth(1).map(|a| a.parse()) {
        None => DEFAULT_ADDR,
        Some(Ok(addr)) => addr,
        Some(Err(e)) => {
            eprintln!("live_demo: ADDR must be an address like 127.0.0.1:8765: {e}");
            return ExitCode::from(2);
        }
    };
    match run(addr) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("live_demo: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(addr: SocketAddr) -> Result<(), flexloop_live::LiveError> {
    let live = LiveView::start(addr, LiveOptions::default())?;
    let tip = live.channel("/tip", "flexloop.demo.Tip", TIP_SCHEMA)?;
    let tip_path = live.channel("/tip_path", "foxglove.PosesInFrame", POSES_SCHEMA)?;
    let desired_path =
        live.channel_unthinned("/desired_path", "foxglove.PosesInFrame", POSES_SCHEMA)?;
    let events = live.channel_unthinned("/events", "flexloop.demo.Event", EVENT_SCHEMA)?;
    let addr = live.local_addr();
    eprintln!(
        "live_demo: serving on ws://{addr}; in Foxglove: Open connection → Foxglove WebSocket → ws://{addr}"
    );

    let start_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let start = Instant::now();
    let steps_per_pass = (PASS_S * 1e9) as u64 / STEP_NS;
    let desired_points: Vec<[f64; 3]> = (0..=300)
        .map(|k| helix(k as f64 * PASS_S / 300.0))
        .collect();
    let mut path: VecDeque<[f64; 3]> = VecDeque::with_capacity(PATH_POSES);
    let mut step = 0u64;
    // Runs until the process is stopped (Ctrl-C).
    loop {
        let log_time_ns = start_ns + step * STEP_NS;
        let (pass, in_pass) = (step / steps_per_pass, step % steps_per_pass);
        let t = in_pass as f64 * STEP_NS as f64 * 1e-9;
        if in_pass == 0 {
            let event = format!(r#"{{"kind":"pass start","pass":{pass}}}"#);
            live.log(&events, log_time_ns, event.as_bytes());
        }
        if step.is_multiple_of(1000) {
            let json = poses_json(log_time_ns, desired_points.iter().copied());
            live.log(&desired_path, log_time_ns, json.as_bytes());
        }

        let desired = helix(t);
        let d = deflection(t);
        let angle = TAU * TURNS * (t / PASS_S);
        let actual = [
            desired[0] + d * angle.cos(),
            desired[1] + d * angle.sin(),
            desired[2],
        ];
        let json = format!(
            r#"{{"t":{t},"x":{},"y":{},"z":{},"desired":{},"deflection_mm":{}}}"#,
            actual[0],
            actual[1],
            actual[2],
            point_json(desired),
            d * 1e3
        );
        live.log(&tip, log_time_ns, json.as_bytes());

        // The path is sampled at the display rate, so the 1 kHz loop does
        // not build a 100-pose message every step.
        if step.is_multiple_of(20) {
            if path.len() == PATH_POSES {
                path.pop_front();
            }
            path.push_back(actual);
            let json = poses_json(log_time_ns, path.iter().copied());
            live.log(&tip_path, log_time_ns, json.as_bytes());
        }

        // Keep log time and wall time together (absolute deadlines).
        let due = start + Duration::from_nanos((step + 1) * STEP_NS);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        step += 1;
    }
}
