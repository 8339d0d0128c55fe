//! After `create` (and the first exchange, when iceoryx2 connects the
//! peers), neither waiting nor publishing allocates: the pooled service
//! (`src/pooled.rs`) recycles what iceoryx2 0.10's loan would allocate.
//! A counting global allocator counts the allocations made by the
//! measuring thread.

#![allow(unsafe_code)]

use crate::common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::{guard, state, torque, torque_for, unique_instance, want};
use flexloop_ipc::{ControllerPorts, Plan, PlantPorts, Wait, WakeStrategy, monotonic_ns};

struct Counting;

thread_local! {
    // Both per thread: the tests run in parallel, and one of them makes
    // allocations on purpose while it measures.
    static MEASURING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    if MEASURING.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations `f` makes on this thread.
fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    MEASURING.with(|m| m.set(true));
    f();
    MEASURING.with(|m| m.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn neither_waits_nor_publishes_allocate() {
    let instance = unique_instance("noalloc");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    // Warm-up: the first exchange connects the ports (iceoryx2 maps the
    // peer's segments lazily, and allocates doing it).
    for (seq, wake) in [(0, WakeStrategy::Event), (1, WakeStrategy::Spin)] {
        plant.publish_state(&state(seq)).unwrap();
        let s = controller
            .wait_state(None, guard(), wake)
            .unwrap()
            .state
            .unwrap();
        controller.publish_torque(&torque(&s)).unwrap();
        plant.wait_torque(want(seq), guard(), wake).unwrap();
    }

    let (mut in_publish, mut in_wait, mut publishes) = (0, 0, 0);
    let mut seq = 2;
    // The timed wait with a plan: its timer in the past and a late
    // window of 1 ms (so polling, or the state there at once).
    let timed = || {
        let now = monotonic_ns();
        Wait {
            strategy: WakeStrategy::Timed,
            plan: Some(Plan {
                due_ns: now,
                wake_ns: now,
                spin_until_ns: now + 1_000_000,
            }),
        }
    };
    for wake in [
        Wait::from(WakeStrategy::Spin),
        WakeStrategy::Event.into(),
        WakeStrategy::HYBRID.into(),
        WakeStrategy::Timed.into(),
        timed(),
    ] {
        for _ in 0..50 {
            let s = state(seq);
            in_publish += allocations_in(|| plant.publish_state(&s).unwrap());
            let mut got = None;
            in_wait +=
                allocations_in(|| got = controller.wait_state(None, guard(), wake).unwrap().state);
            let t = torque(&got.unwrap());
            in_publish += allocations_in(|| controller.publish_torque(&t).unwrap());
            let mut answer = None;
            in_wait += allocations_in(|| {
                answer = Some(plant.wait_torque(want(seq), guard(), wake).unwrap())
            });
            assert_eq!(answer.unwrap().torque.map(|t| t.seq), Some(seq));
            publishes += 2;
            seq += 1;
        }
    }

    // Deadlines, stale torques and errors allocate nothing either.
    let past = Some(monotonic_ns());
    in_wait += allocations_in(|| {
        assert!(
            controller
                .wait_state(None, past, WakeStrategy::Event)
                .unwrap()
                .state
                .is_none()
        );
        let soon = Some(monotonic_ns() + 1_000_000);
        assert!(
            plant
                .wait_torque(want(seq), soon, WakeStrategy::Event)
                .unwrap()
                .torque
                .is_none()
        );
        // A timed wait through its three phases to the deadline: asleep
        // to its timer, polling, asleep on the event.
        let now = monotonic_ns();
        let through = Wait {
            strategy: WakeStrategy::Timed,
            plan: Some(Plan {
                due_ns: now + 200_000,
                wake_ns: now + 200_000,
                spin_until_ns: now + 300_000,
            }),
        };
        let w = plant
            .wait_torque(want(seq), Some(now + 1_000_000), through)
            .unwrap();
        assert!(w.torque.is_none());
        assert_eq!(w.wakeup.woke, flexloop_ipc::Woke::Late);
    });
    controller.publish_torque(&torque_for(seq - 1)).unwrap();
    in_wait += allocations_in(|| {
        assert_eq!(
            plant
                .wait_torque(want(seq), past, WakeStrategy::Spin)
                .unwrap()
                .stale,
            1
        );
    });
    controller.publish_torque(&torque_for(seq + 5)).unwrap();
    in_wait += allocations_in(|| {
        assert_eq!(
            plant
                .wait_torque(want(seq), past, WakeStrategy::Spin)
                .unwrap()
                .out_of_order,
            1
        );
    });

    assert_eq!(in_wait, 0, "{in_wait} allocations in the waits");
    assert_eq!(
        in_publish, 0,
        "{in_publish} allocations in {publishes} publishes"
    );
}

/// The handshake case that once cost the plant ~90 allocations in its
/// first real-time period: a peer's ports appear after this side has
/// already published. iceoryx2 connects to them lazily, on the next
/// publish or receive, unless `connect_peers` did it first.
#[test]
fn connect_peers_takes_the_late_connection_out_of_the_next_exchange() {
    for connect in [false, true] {
        let instance = unique_instance("late");
        let plant = PlantPorts::create(&instance).unwrap();
        // Nobody listens yet (it also warms this thread's sample pool).
        plant.publish_state(&state(0)).unwrap();
        let controller = ControllerPorts::create(&instance).unwrap();
        controller.connect_peers().unwrap();
        if connect {
            plant.connect_peers().unwrap();
        }
        let in_publish = allocations_in(|| plant.publish_state(&state(1)).unwrap());
        let s = controller
            .wait_state(None, guard(), WakeStrategy::Event)
            .unwrap()
            .state
            .unwrap();
        assert_eq!(s.seq, 1);
        controller.publish_torque(&torque(&s)).unwrap();
        let mut answer = None;
        let in_wait = allocations_in(|| {
            answer = plant
                .wait_torque(want(1), guard(), WakeStrategy::Event)
                .unwrap()
                .torque
        });
        assert_eq!(answer.map(|t| t.seq), Some(1));
        if connect {
            assert_eq!((in_publish, in_wait), (0, 0), "after connect_peers");
        } else {
            // Without it the connection work lands in the exchange.
            assert!(
                in_publish > 0 && in_wait > 0,
                "lazy connection: {in_publish} in publish, {in_wait} in wait"
            );
        }
    }
}
