//! The real-time paths allocate nothing: a counting global allocator over
//! thousands of control steps and plant periods finds zero allocations.

// A global allocator is unsafe to implement; this one only counts and
// forwards to the system allocator.
#![allow(unsafe_code)]

use flexloop_control::{Controller, ControllerConfig, RobustConfig};
use flexloop_model::ArmParams;
use flexloop_plant::{Plant, PlantConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_step_and_plant_period_do_not_allocate() {
    let model = ArmParams::table1().scaled(0.75, 1.25);
    let mut ctrl =
        Controller::<2, 19, 16>::new(ControllerConfig::paper(model, Some(RobustConfig::paper())))
            .unwrap();
    let mut plant = Plant::<2, 19, 16>::new(ArmParams::table1(), PlantConfig::default()).unwrap();
    let start = ctrl.trajectory().at(0.0).unwrap();
    plant.rest_at(&start.q).unwrap();
    // A torque that keeps the arm near rest, so the plant stays finite
    // whatever the controller's command does on this plant.
    let hold = plant.arm().gravity_vector(plant.q());
    let hold = [hold[0], hold[1], hold[2]];
    let mut sink = 0.0;
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let m = plant.measurement();
        // Both stages: tracking until 1 s, impedance after.
        let cmd = ctrl.step(t, &m);
        sink += cmd.torque[0];
        plant.step(&hold).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(sink.is_finite());
    assert_eq!(after - before, 0, "allocations in 3000 cycles");
}
