//! Behaviour of the plant and controller ports within one process.

use crate::common;

use std::sync::Barrier;

use common::{guard, state, torque, torque_for, unique_instance, want};
use flexloop_ipc::{ControllerPorts, IpcError, PlantPorts, Role, WakeStrategy, monotonic_ns};
use flexloop_msgs::{PlantState, TorqueCommand};
use iceoryx2::prelude::{NodeBuilder, ZeroCopySend, ipc};

const STRATEGIES: [WakeStrategy; 5] = [
    WakeStrategy::Spin,
    WakeStrategy::Event,
    WakeStrategy::HYBRID,
    // Spins for no time: goes straight to the event path.
    WakeStrategy::Hybrid { spin_ns: 0 },
    // Without a plan (no Wait given), the event path too.
    WakeStrategy::Timed,
];

#[test]
fn round_trip_in_sequence_for_each_wake_strategy() {
    for wake in STRATEGIES {
        let instance = unique_instance("seq");
        // Either side may come first: here the controller does.
        let controller = ControllerPorts::create(&instance).unwrap();
        let plant = PlantPorts::create(&instance).unwrap();
        assert_eq!(plant.instance(), instance);
        assert_eq!(controller.instance(), instance);

        let s0 = state(0);
        plant.publish_state(&s0).unwrap();
        let got = controller.wait_state(None, guard(), wake).unwrap().state;
        assert_eq!(got, Some(s0), "{wake}");

        let t0 = torque(&s0);
        controller.publish_torque(&t0).unwrap();
        let answer = plant.wait_torque(want(0), guard(), wake).unwrap();
        assert_eq!(answer.torque, Some(t0), "{wake}");
        assert_eq!(answer.stale, 0);

        // And a second period, waiting for a state after 0.
        let s1 = state(1);
        plant.publish_state(&s1).unwrap();
        assert_eq!(
            controller
                .wait_state(Some((0, 0)), guard(), wake)
                .unwrap()
                .state,
            Some(s1)
        );
        let t1 = torque(&s1);
        controller.publish_torque(&t1).unwrap();
        assert_eq!(
            plant.wait_torque(want(1), guard(), wake).unwrap().torque,
            Some(t1)
        );
        drop(plant);
        drop(controller);
    }
}

#[test]
fn round_trip_between_two_threads_for_each_wake_strategy() {
    const ROUNDS: u64 = 200;
    for wake in STRATEGIES {
        let instance = unique_instance("threads");
        // Both port sets exist before the first sample is sent (history 0:
        // a sample sent before the subscriber exists is lost).
        let ready = Barrier::new(2);
        std::thread::scope(|scope| {
            let plant = scope.spawn(|| {
                let plant = PlantPorts::create(&instance).unwrap();
                ready.wait();
                for seq in 0..ROUNDS {
                    plant.publish_state(&state(seq)).unwrap();
                    let answer = plant.wait_torque(want(seq), guard(), wake).unwrap();
                    let t = answer.torque.expect("the controller answers every state");
                    assert_eq!(t.seq, seq);
                    assert_eq!(t.torque[0], seq as f64);
                    assert_eq!(answer.stale, 0);
                }
                plant.stale_torques()
            });
            let controller = scope.spawn(|| {
                let controller = ControllerPorts::create(&instance).unwrap();
                ready.wait();
                let mut last = None;
                for seq in 0..ROUNDS {
                    let s = controller
                        .wait_state(last, guard(), wake)
                        .unwrap()
                        .state
                        .expect("the plant publishes every state");
                    assert_eq!(s.seq, seq);
                    assert_eq!(s.q[0], seq as f64);
                    last = Some((s.epoch, s.seq));
                    controller.publish_torque(&torque(&s)).unwrap();
                }
            });
            controller.join().unwrap();
            assert_eq!(plant.join().unwrap(), 0);
        });
    }
}

#[test]
fn a_torque_for_an_older_state_is_discarded_and_counted() {
    for wake in STRATEGIES {
        let instance = unique_instance("stale");
        let plant = PlantPorts::create(&instance).unwrap();
        let controller = ControllerPorts::create(&instance).unwrap();

        // The controller answers state 0 late, when the plant already waits
        // for the torque of state 1.
        controller.publish_torque(&torque_for(0)).unwrap();
        let past = Some(monotonic_ns());
        let answer = plant.wait_torque(want(1), past, wake).unwrap();
        assert_eq!(answer.torque, None, "{wake}");
        assert_eq!(answer.stale, 1, "{wake}");
        assert_eq!(plant.stale_torques(), 1);

        controller.publish_torque(&torque_for(1)).unwrap();
        let answer = plant.wait_torque(want(1), guard(), wake).unwrap();
        assert_eq!(answer.torque.map(|t| t.seq), Some(1));
        assert_eq!(answer.stale, 0);
        assert_eq!(plant.stale_torques(), 1);
    }
}

#[test]
fn the_latest_sample_replaces_an_unread_one() {
    let instance = unique_instance("latest");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();

    // Buffer 1 with safe overflow: the unread torque 4 is replaced by 5, so
    // nothing stale is ever seen.
    controller.publish_torque(&torque_for(4)).unwrap();
    controller.publish_torque(&torque_for(5)).unwrap();
    let answer = plant
        .wait_torque(want(5), guard(), WakeStrategy::Event)
        .unwrap();
    assert_eq!(answer.torque.map(|t| t.seq), Some(5));
    assert_eq!(answer.stale, 0);

    for seq in 7..10 {
        plant.publish_state(&state(seq)).unwrap();
    }
    let got = controller
        .wait_state(None, guard(), WakeStrategy::Spin)
        .unwrap()
        .state;
    assert_eq!(got.map(|s| s.seq), Some(9));
    // Nothing is left.
    let past = Some(monotonic_ns());
    assert_eq!(
        controller
            .wait_state(None, past, WakeStrategy::Spin)
            .unwrap()
            .state,
        None
    );
}

#[test]
fn wait_state_skips_states_that_are_not_newer() {
    let instance = unique_instance("after");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    plant.publish_state(&state(3)).unwrap();
    let past = Some(monotonic_ns());
    assert_eq!(
        controller
            .wait_state(Some((0, 3)), past, WakeStrategy::Event)
            .unwrap()
            .state,
        None
    );
    plant.publish_state(&state(4)).unwrap();
    assert_eq!(
        controller
            .wait_state(Some((0, 3)), guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .map(|s| s.seq),
        Some(4)
    );
}

#[test]
fn discarded_torques_are_counted_by_kind() {
    let instance = unique_instance("kinds");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    let awaited = flexloop_ipc::AwaitedTorque {
        seq: 5,
        epoch: 0,
        last_accepted: Some(4),
    };
    let other_epoch = TorqueCommand {
        plant_epoch: 9,
        ..torque_for(5)
    };
    // One at a time (latest-value buffer), each with a past deadline.
    for (t, kind) in [
        (torque_for(8), "out_of_order"),
        (other_epoch, "out_of_order"),
        (torque_for(4), "repeated"),
        (torque_for(2), "stale"),
    ] {
        controller.publish_torque(&t).unwrap();
        let w = plant
            .wait_torque(awaited, Some(monotonic_ns()), WakeStrategy::Spin)
            .unwrap();
        assert_eq!(w.torque, None, "{kind}");
        let got = [
            ("out_of_order", w.out_of_order),
            ("repeated", w.repeated),
            ("stale", w.stale),
        ];
        for (k, n) in got {
            assert_eq!(n, u32::from(k == kind), "{kind}: {k} = {n}");
        }
    }
    assert_eq!(plant.stale_torques(), 4);
    controller.publish_torque(&torque_for(5)).unwrap();
    let w = plant
        .wait_torque(awaited, guard(), WakeStrategy::Spin)
        .unwrap();
    assert_eq!(w.torque.map(|t| t.seq), Some(5));
}

#[test]
fn states_are_counted_as_repeated_or_out_of_order_and_a_new_epoch_is_taken() {
    let instance = unique_instance("state-kinds");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    let past = || Some(monotonic_ns());
    plant.publish_state(&state(6)).unwrap();
    let w = controller
        .wait_state(Some((0, 6)), past(), WakeStrategy::Spin)
        .unwrap();
    assert_eq!((w.state, w.repeated, w.out_of_order), (None, 1, 0));
    plant.publish_state(&state(3)).unwrap();
    let w = controller
        .wait_state(Some((0, 6)), past(), WakeStrategy::Spin)
        .unwrap();
    assert_eq!((w.state, w.repeated, w.out_of_order), (None, 0, 1));
    // A restarted plant: another epoch, seq 0 again.
    let restarted = PlantState {
        epoch: 77,
        ..state(0)
    };
    plant.publish_state(&restarted).unwrap();
    let w = controller
        .wait_state(Some((0, 6)), guard(), WakeStrategy::Spin)
        .unwrap();
    assert_eq!(w.state.map(|s| (s.epoch, s.seq)), Some((77, 0)));
}

#[test]
fn a_second_plant_is_refused_while_the_first_lives() {
    let instance = unique_instance("second-plant");
    let first = PlantPorts::create(&instance).unwrap();
    let e = PlantPorts::create(&instance).unwrap_err();
    match &e {
        IpcError::AlreadyRunning {
            role, instance: i, ..
        } => {
            assert_eq!(*role, Role::Plant);
            assert_eq!(*i, instance);
        }
        other => panic!("expected AlreadyRunning, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains(&format!(
            "another plant already publishes on instance `{instance}`"
        )),
        "{msg}"
    );
    // The refused attempt did not disturb the first plant.
    let controller = ControllerPorts::create(&instance).unwrap();
    first.publish_state(&state(0)).unwrap();
    assert!(
        controller
            .wait_state(None, guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .is_some()
    );

    drop(first);
    let second = PlantPorts::create(&instance).unwrap();
    second.publish_state(&state(1)).unwrap();
    assert_eq!(
        controller
            .wait_state(None, guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .map(|s| s.seq),
        Some(1)
    );
}

#[test]
fn a_second_controller_is_refused_while_the_first_lives() {
    let instance = unique_instance("second-controller");
    let first = ControllerPorts::create(&instance).unwrap();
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
    assert!(
        e.to_string()
            .contains("another controller already publishes on instance"),
        "{e}"
    );
    drop(first);
    ControllerPorts::create(&instance).unwrap();
}

#[test]
fn waits_return_none_when_the_deadline_passes_with_nothing_sent() {
    for wake in STRATEGIES {
        let instance = unique_instance("deadline");
        let plant = PlantPorts::create(&instance).unwrap();
        let controller = ControllerPorts::create(&instance).unwrap();

        // A deadline in the past: one check, then None.
        let past = Some(monotonic_ns().saturating_sub(1));
        assert_eq!(controller.wait_state(None, past, wake).unwrap().state, None);
        let answer = plant.wait_torque(want(0), past, wake).unwrap();
        assert_eq!((answer.torque, answer.stale), (None, 0));

        // A deadline ahead: None, and not before the deadline.
        let deadline = monotonic_ns() + 20_000_000;
        assert_eq!(
            controller
                .wait_state(None, Some(deadline), wake)
                .unwrap()
                .state,
            None,
            "{wake}"
        );
        assert!(monotonic_ns() >= deadline, "{wake} returned early");

        let deadline = monotonic_ns() + 20_000_000;
        let answer = plant.wait_torque(want(0), Some(deadline), wake).unwrap();
        assert_eq!((answer.torque, answer.stale), (None, 0), "{wake}");
        assert!(monotonic_ns() >= deadline, "{wake} returned early");
    }
}

#[test]
fn a_wait_without_a_peer_times_out_too() {
    let instance = unique_instance("alone");
    let plant = PlantPorts::create(&instance).unwrap();
    let deadline = monotonic_ns() + 5_000_000;
    let answer = plant
        .wait_torque(want(0), Some(deadline), WakeStrategy::Event)
        .unwrap();
    assert_eq!(answer.torque, None);
    // Publishing with nobody listening is fine: the sample is dropped.
    plant.publish_state(&state(0)).unwrap();
}

#[test]
fn bad_instance_names_are_refused() {
    for bad in ["", "a/b", "with space", "ä"] {
        let e = PlantPorts::create(bad).unwrap_err();
        assert!(
            matches!(e, IpcError::InvalidInstance { .. }),
            "{bad}: {e:?}"
        );
        let e = ControllerPorts::create(bad).unwrap_err();
        assert!(
            e.to_string().starts_with("invalid instance name"),
            "{bad}: {e}"
        );
    }
}

/// A sample with another layout version, as a peer built from another
/// flexloop-msgs would publish.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("flexloop::PlantState::v0")]
struct OldPlantState {
    seq: u64,
    q: [f64; 8],
}

#[test]
fn a_peer_with_another_sample_type_is_named_in_the_error() {
    let instance = unique_instance("types");
    let service = format!("flexloop/{instance}/state");
    // The "old peer" creates the state service with its type.
    let node = NodeBuilder::new()
        .config(flexloop_ipc::iceoryx2_config().unwrap())
        .create::<ipc::Service>()
        .unwrap();
    let _old = node
        .service_builder(&service.as_str().try_into().unwrap())
        .publish_subscribe::<OldPlantState>()
        .max_publishers(1)
        .max_subscribers(1)
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .enable_safe_overflow(true)
        .create()
        .unwrap();

    for e in [
        ControllerPorts::create(&instance).unwrap_err(),
        PlantPorts::create(&instance).unwrap_err(),
    ] {
        match &e {
            IpcError::IncompatibleType {
                service: s,
                ours,
                theirs,
                ..
            } => {
                assert_eq!(*s, service);
                assert_eq!(ours, "flexloop::PlantState::v3");
                let (theirs, size) = theirs.as_ref().expect("their type is read back");
                assert_eq!(theirs, "flexloop::PlantState::v0");
                assert_eq!(*size, core::mem::size_of::<OldPlantState>());
            }
            other => panic!("expected IncompatibleType, got {other:?}"),
        }
        let msg = e.to_string();
        assert!(
            msg.contains("flexloop::PlantState::v0") && msg.contains("flexloop::PlantState::v3"),
            "{msg}"
        );
    }
}

#[test]
fn ports_are_debug_printable() {
    let instance = unique_instance("debug");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    assert!(format!("{plant:?}").contains(&instance));
    assert!(format!("{controller:?}").contains(&instance));
}

/// A recorder subscribing after the loops' publishers exist knows it: if
/// their loops had begun, their next publish connects to it inside the
/// loop (`flexloop-recorder` says so).
#[test]
fn a_recorder_knows_whether_the_loops_published_before_it() {
    let instance = unique_instance("late-recorder");
    let first = flexloop_ipc::RecorderPorts::create(&instance).unwrap();
    assert!(!first.joined_running_loops(), "before any loop");
    drop(first);
    let plant = PlantPorts::create(&instance).unwrap();
    let late = flexloop_ipc::RecorderPorts::create(&instance).unwrap();
    assert!(late.joined_running_loops(), "after the plant");
    drop((late, plant));
    let controller = ControllerPorts::create(&instance).unwrap();
    let late = flexloop_ipc::RecorderPorts::create(&instance).unwrap();
    assert!(late.joined_running_loops(), "after the controller");
    drop((late, controller));
}
