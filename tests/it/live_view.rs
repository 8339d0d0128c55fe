//! The live view through the real binaries: `flexloop run --live ADDR`
//! serves the recording's channels over the Foxglove WebSocket protocol
//! while the arm moves. A client on loopback does the protocol's subscribe
//! handshake and state messages of the running loop arrive, and the 3D
//! scene's arm. Behaviour only: no rate or latency is asserted.

use crate::common;

use crate::client;

use common::{TempDir, bin, instance};
use serde_json::Value;
use std::net::{SocketAddr, TcpListener};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A port that was free a moment ago (the server binds it again).
fn free_loopback_addr() -> SocketAddr {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
}

#[test]
fn a_client_subscribes_to_a_running_loop_and_its_states_arrive() {
    let dir = TempDir::new("live-view");
    let inst = instance("live-view");
    let addr = free_loopback_addr();
    let mut run = Command::new(bin("flexloop"))
        .args([
            "run",
            "--case",
            "paper-case3",
            "--duration",
            "6",
            "--no-rt",
            "--no-plots",
            "--instance",
            &inst,
            "--out",
            &dir.path("run"),
            &format!("--live={addr}"),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The recorder starts the server before the loops; retry until it is up.
    let deadline = Instant::now() + client::TIMEOUT;
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
        assert!(Instant::now() < deadline, "no live view on {addr}");
        assert!(run.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut c = client::Client::connect(addr);
    c.expect_op("serverInfo");
    let channels =
        c.expect_advertised(&["/flexloop/state", "/flexloop/events", "/flexloop/scene/arm"]);
    let state = &channels["/flexloop/state"];
    assert_eq!(state.json["schemaName"], "flexloop.State");
    // The per-period channels in protobuf, the recording's default.
    assert_eq!(state.json["encoding"], "protobuf");
    assert_eq!(state.json["schemaEncoding"], "protobuf");
    // The 3D scene: Foxglove's own SceneUpdate, in protobuf.
    let arm = &channels["/flexloop/scene/arm"];
    assert_eq!(arm.json["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(arm.json["encoding"], "protobuf");
    assert_eq!(arm.json["schemaEncoding"], "protobuf");
    c.subscribe(&[(7, state.id), (8, arm.id)]);
    let mut times = Vec::new();
    let mut frames = 0;
    while times.len() < 5 || frames < 2 {
        let d = c.next_data();
        if d.subscription == 8 {
            use foxglove::Decode;
            let u = foxglove::messages::SceneUpdate::decode(d.payload.as_slice())
                .expect("a SceneUpdate");
            assert_eq!(u.entities[0].id, "arm");
            frames += 1;
            continue;
        }
        assert_eq!(d.subscription, 7);
        let proto = flexloop_recorder::proto::Protobuf::shared().unwrap();
        let json = proto.to_json(flexloop_recorder::Channel::State, &d.payload);
        let v: Value = serde_json::from_slice(&json.expect("a state")).unwrap();
        times.push(v["t"].as_f64().expect("the state's time"));
    }
    assert!(
        times.windows(2).all(|w| w[1] > w[0]),
        "states arrive in the loop's order: {times:?}"
    );
    drop(c);
    let out = run.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        dir.0.join("run/run.mcap").exists(),
        "the file is written too"
    );
}

#[test]
fn live_needs_the_recorder_a_positive_rate_and_loopback_unless_allowed() {
    for args in [
        &["run", "--no-record", "--live"][..],
        &["run", "--live", "--live-rate-hz", "0"][..],
        &["run", "--live", "not-an-address"][..],
        // The whole network only when asked for, and never without --live.
        &["run", "--live", "0.0.0.0:8765"][..],
        &["run", "--live-allow-remote"][..],
    ] {
        let o = common::flexloop(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
