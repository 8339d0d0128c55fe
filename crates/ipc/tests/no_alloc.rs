//! After `create` (and the first exchange, when iceoryx2 connects the
//! peers), waiting allocates nothing and publishing allocates only what
//! iceoryx2 0.10's loan does. A counting global allocator counts the
//! allocations made by the measuring thread.

#![allow(unsafe_code)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use common::{guard, state, torque, torque_for, unique_instance};
use flexloop_ipc::{ControllerPorts, PlantPorts, WakeStrategy, monotonic_ns};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if MEASURING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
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
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    MEASURING.with(|m| m.set(true));
    f();
    MEASURING.with(|m| m.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

/// iceoryx2 0.10 allocates one small `Rc` per `Publisher::loan_uninit`
/// (the loaned sample's bookkeeping, freed again at `send`); that is the
/// only allocation a publish may make.
const ICEORYX2_ALLOCATIONS_PER_LOAN: u64 = 1;

#[test]
fn waits_allocate_nothing_and_publishes_only_iceoryx2s_loan() {
    let instance = unique_instance("noalloc");
    let plant = PlantPorts::create(&instance).unwrap();
    let controller = ControllerPorts::create(&instance).unwrap();
    // Warm-up: the first exchange connects the ports (iceoryx2 maps the
    // peer's segments lazily, and allocates doing it).
    for (seq, wake) in [(0, WakeStrategy::Event), (1, WakeStrategy::Spin)] {
        plant.publish_state(&state(seq)).unwrap();
        let s = controller.wait_state(None, guard(), wake).unwrap().unwrap();
        controller.publish_torque(&torque(&s)).unwrap();
        plant.wait_torque(seq, guard(), wake).unwrap();
    }

    let (mut in_publish, mut in_wait, mut publishes) = (0, 0, 0);
    let mut seq = 2;
    for wake in [
        WakeStrategy::Spin,
        WakeStrategy::Event,
        WakeStrategy::HYBRID,
    ] {
        for _ in 0..50 {
            let s = state(seq);
            in_publish += allocations_in(|| plant.publish_state(&s).unwrap());
            let mut got = None;
            in_wait += allocations_in(|| got = controller.wait_state(None, guard(), wake).unwrap());
            let t = torque(&got.unwrap());
            in_publish += allocations_in(|| controller.publish_torque(&t).unwrap());
            let mut answer = None;
            in_wait +=
                allocations_in(|| answer = Some(plant.wait_torque(seq, guard(), wake).unwrap()));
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
                .is_none()
        );
        let soon = Some(monotonic_ns() + 1_000_000);
        assert!(
            plant
                .wait_torque(seq, soon, WakeStrategy::Event)
                .unwrap()
                .torque
                .is_none()
        );
    });
    controller.publish_torque(&torque_for(seq - 1)).unwrap();
    in_wait += allocations_in(|| {
        assert_eq!(
            plant
                .wait_torque(seq, past, WakeStrategy::Spin)
                .unwrap()
                .stale,
            1
        );
    });
    controller.publish_torque(&torque_for(seq + 5)).unwrap();
    in_wait += allocations_in(|| {
        assert!(plant.wait_torque(seq, past, WakeStrategy::Spin).is_err());
    });

    assert_eq!(in_wait, 0, "{in_wait} allocations in the waits");
    assert!(
        in_publish <= publishes * ICEORYX2_ALLOCATIONS_PER_LOAN,
        "{in_publish} allocations in {publishes} publishes"
    );
}
