//! The timed wait's phases through the controller's port, each provoked
//! by when the plant's state comes against the plan (with margins of
//! tens of milliseconds, so a loaded machine does not change the phase):
//! there at once, before the timer (by its event), while polling, after
//! the late window (by its event), and not at all by the deadline.

use crate::common::{state, unique_instance};
use flexloop_ipc::{ControllerPorts, Plan, PlantPorts, Wait, WakeStrategy, Woke, monotonic_ns};
use std::time::Duration;

const MS: u64 = 1_000_000;

/// A plan whose timer wakes the waiter at `wake_ms` and whose late window
/// ends at `until_ms`, from now.
fn plan(wake_ms: u64, until_ms: u64) -> Wait {
    let now = monotonic_ns();
    Wait {
        strategy: WakeStrategy::Timed,
        plan: Some(Plan {
            due_ns: now + wake_ms * MS,
            wake_ns: now + wake_ms * MS,
            spin_until_ns: now + until_ms * MS,
        }),
    }
}

#[test]
fn each_phase_of_a_timed_wait_takes_its_sample_and_none_comes_after_the_deadline() {
    let instance = unique_instance("timed");
    let controller = ControllerPorts::create(&instance).unwrap();
    // The plant on a thread of its own (ports stay on their thread):
    // publishes state `seq` `after` ms after it is told to.
    let (tell, told) = std::sync::mpsc::channel::<(u64, u64)>();
    let (ready, plant_up) = std::sync::mpsc::channel();
    let inst = instance.clone();
    let plant = std::thread::spawn(move || {
        let plant = PlantPorts::create(&inst).unwrap();
        ready.send(()).unwrap();
        for (seq, after_ms) in told {
            std::thread::sleep(Duration::from_millis(after_ms));
            plant.publish_state(&state(seq)).unwrap();
        }
    });
    plant_up.recv().unwrap();
    let deadline = || Some(monotonic_ns() + 10_000 * MS);
    // There at once.
    tell.send((0, 0)).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let w = controller
        .wait_state(None, deadline(), plan(500, 600))
        .unwrap();
    assert_eq!(w.state.map(|s| s.seq), Some(0));
    assert_eq!(w.wakeup.woke, Woke::Ready);
    // (seq, after ms, the plan's timer and late window end in ms, how.)
    let cases = [
        (1, 20, (800, 900), Woke::Early),
        (2, 40, (0, 3_000), Woke::OnTime),
        (3, 100, (0, 1), Woke::Late),
    ];
    for (seq, after_ms, (wake_ms, until_ms), how) in cases {
        let wait = plan(wake_ms, until_ms);
        tell.send((seq, after_ms)).unwrap();
        let w = controller
            .wait_state(Some((0, seq - 1)), deadline(), wait)
            .unwrap();
        assert_eq!(w.state.map(|s| s.seq), Some(seq), "{how:?}");
        assert_eq!(w.wakeup.woke, how);
        match how {
            Woke::OnTime => assert!(w.wakeup.spun_ns > 0),
            Woke::Early => assert_eq!(w.wakeup.timer_late_ns, None),
            _ => {}
        }
    }
    drop(tell);
    plant.join().unwrap();
    // Nothing comes: the timer, the late window, then the deadline.
    let w = controller
        .wait_state(Some((0, 3)), Some(monotonic_ns() + 60 * MS), plan(0, 1))
        .unwrap();
    assert_eq!(w.state, None);
    assert_eq!(w.wakeup.woke, Woke::Late);
}
