//! Stale resources after a SIGKILL: a child process (this test binary run
//! again, see `child_holds_ports`) creates ports and is killed; the
//! instance must be usable again.
//!
//! Alone in its test binary: creating ports in another test of the same
//! process would clean the dead node first (iceoryx2 cleans dead nodes
//! when a node is created) and make the count below race.

#[path = "it/common/mod.rs"]
mod common;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use common::{guard, state, unique_instance};
use flexloop_ipc::{
    ControllerPorts, IpcError, PlantPorts, Role, WakeStrategy, cleanup_stale_nodes,
};

const CHILD_ENV: &str = "FLEXLOOP_IPC_TEST_HOLD_INSTANCE";
const READY: &str = "FLEXLOOP_IPC_CHILD_READY";

/// Child side: only does something when run by `spawn_holder`.
#[test]
fn child_holds_ports() {
    let Ok(instance) = std::env::var(CHILD_ENV) else {
        return;
    };
    let plant = PlantPorts::create(&instance).expect("child: plant ports");
    let controller = ControllerPorts::create(&instance).expect("child: controller ports");
    // Connect the ports to each other, as in a running loop.
    plant.publish_state(&state(0)).unwrap();
    controller
        .wait_state(None, guard(), WakeStrategy::Event)
        .unwrap()
        .state
        .expect("child: state");
    // Never outlive the test: exit when the parent closes our stdin (it
    // died) or after a minute, whichever comes first.
    std::thread::spawn(|| {
        std::thread::sleep(std::time::Duration::from_secs(60));
        std::process::exit(2);
    });
    println!("{READY}");
    let _ = std::io::Read::read(&mut std::io::stdin(), &mut [0u8; 1]);
    std::process::exit(1);
}

/// Kills the child on drop, also when the test fails.
struct Holder(Child);

impl Drop for Holder {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_holder(instance: &str) -> Holder {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_holds_ports",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, instance)
        // The child exits when this pipe closes, i.e. if we die first.
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut holder = Holder(child);
    let ready = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        // libtest may print `test child_holds_ports ... ` before it.
        .any(|line| line.contains(READY));
    if !ready {
        let status = holder.0.wait().unwrap();
        panic!("the child exited before holding the ports: {status}");
    }
    holder
}

fn sigkill(mut holder: Holder) {
    // `Child::kill` is SIGKILL on Unix: no destructor runs in the child.
    holder.0.kill().unwrap();
    let status = holder.0.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(libc::SIGKILL));
}

#[test]
fn ports_of_a_killed_process_are_cleaned_up() {
    let instance = unique_instance("killed");

    // 1. Explicit cleanup.
    let holder = spawn_holder(&instance);
    // While the child lives, its plant holds the instance across processes.
    let e = PlantPorts::create(&instance).unwrap_err();
    assert!(
        matches!(
            e,
            IpcError::AlreadyRunning {
                role: Role::Plant,
                ..
            }
        ),
        "{e:?}"
    );
    let e = ControllerPorts::create(&instance).unwrap_err();
    assert!(
        matches!(
            e,
            IpcError::AlreadyRunning {
                role: Role::Controller,
                ..
            }
        ),
        "{e:?}"
    );
    sigkill(holder);
    let cleaned = cleanup_stale_nodes().unwrap();
    // The child had two nodes (plant and controller).
    assert!(cleaned >= 1, "cleaned {cleaned} nodes");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    plant.publish_state(&state(1)).unwrap();
    assert_eq!(
        controller
            .wait_state(None, guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .map(|s| s.seq),
        Some(1)
    );
    drop(plant);
    drop(controller);

    // 2. No explicit cleanup: creating ports cleans the dead node on the way.
    let holder = spawn_holder(&instance);
    sigkill(holder);
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    plant.publish_state(&state(2)).unwrap();
    assert_eq!(
        controller
            .wait_state(None, guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .map(|s| s.seq),
        Some(2)
    );
}
