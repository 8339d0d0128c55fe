//! Starting prints nothing: a child process (this test binary run again)
//! creates both port sets, runs a round trip, drops them and cleans up;
//! its stderr must be empty.

use crate::common;

use std::process::{Command, Stdio};

use common::{guard, state, torque, unique_instance, want};
use flexloop_ipc::{ControllerPorts, PlantPorts, WakeStrategy, cleanup_stale_nodes};

const CHILD_ENV: &str = "FLEXLOOP_IPC_TEST_QUIET_INSTANCE";
const DONE: &str = "FLEXLOOP_IPC_CHILD_DONE";

/// Child side: only does something when run by the test below.
#[test]
fn child_round_trip() {
    let Ok(instance) = std::env::var(CHILD_ENV) else {
        return;
    };
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    for wake in [
        WakeStrategy::Spin,
        WakeStrategy::Event,
        WakeStrategy::HYBRID,
    ] {
        let s = state(0);
        plant.publish_state(&s).unwrap();
        let s = controller
            .wait_state(None, guard(), wake)
            .unwrap()
            .state
            .unwrap();
        controller.publish_torque(&torque(&s)).unwrap();
        plant
            .wait_torque(want(0), guard(), wake)
            .unwrap()
            .torque
            .unwrap();
    }
    drop(plant);
    drop(controller);
    cleanup_stale_nodes().unwrap();
    println!("{DONE}");
}

#[test]
fn creating_and_using_ports_prints_nothing_to_stderr() {
    let instance = unique_instance("quiet");
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "quiet_start::child_round_trip",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &instance)
        // iceoryx2's default log level, as a user has it.
        .env_remove("IOX2_LOG_LEVEL")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{}\n{stdout}\n{stderr}", out.status);
    assert!(stdout.contains(DONE), "{stdout}");
    assert!(stderr.trim().is_empty(), "stderr was not empty:\n{stderr}");
}
