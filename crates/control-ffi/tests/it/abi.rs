//! The C ABI's contract, called from Rust: parameters are refused with the
//! right codes, caller memory is checked, nothing allocates after create
//! (and init allocates nothing at all), null pointers and non-finite input
//! are answered, a controller in caller memory steps exactly like one
//! from create, and hold keeps a stopped arm where it is.

// Calling a C ABI is unsafe code by nature (the workspace denies it).
#![allow(unsafe_code)]

use flexloop_control_ffi::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ptr;

/// Counts this thread's allocations (the test harness allocates on others).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(p, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

fn create(p: &FlexloopControllerParams) -> Result<*mut FlexloopController, FlexloopStatus> {
    let mut c = ptr::null_mut();
    // SAFETY: valid pointers.
    match unsafe { flexloop_controller_create(p, &mut c) } {
        FLEXLOOP_OK => Ok(c),
        code => {
            assert!(c.is_null(), "a refused create left a handle");
            Err(code)
        }
    }
}

/// Memory with the controller's alignment, from the test (not the crate).
struct Buffer(Vec<u128>);

impl Buffer {
    fn new() -> Self {
        assert!(flexloop_controller_align() <= align_of::<u128>());
        Self(vec![0; flexloop_controller_size().div_ceil(16) + 1])
    }
    fn ptr(&mut self) -> *mut std::ffi::c_void {
        self.0.as_mut_ptr().cast()
    }
    fn len(&self) -> usize {
        self.0.len() * 16
    }
}

fn start_measurement(c: *mut FlexloopController) -> FlexloopMeasurement {
    let mut r = FlexloopReference::default();
    // SAFETY: live handle, valid out pointer.
    assert_eq!(
        unsafe { flexloop_controller_reference(c, 0.0, &mut r) },
        FLEXLOOP_OK
    );
    let mut m = FlexloopMeasurement::default();
    m.q[..3].copy_from_slice(&r.q);
    m
}

#[test]
fn invalid_parameters_are_refused_with_their_codes() {
    let ok = flexloop_controller_params_default();
    type Edit = fn(&mut FlexloopControllerParams);
    let cases: [(Edit, FlexloopStatus); 8] = [
        (|p| p.paper_case = 0, FLEXLOOP_ERR_PAPER_CASE),
        (|p| p.paper_case = 4, FLEXLOOP_ERR_PAPER_CASE),
        (|p| p.period = 0.0, FLEXLOOP_ERR_PERIOD),
        (|p| p.period = f64::NAN, FLEXLOOP_ERR_PERIOD),
        (|p| p.period = f64::INFINITY, FLEXLOOP_ERR_PERIOD),
        (|p| p.torque_limit[1] = 0.0, FLEXLOOP_ERR_TORQUE_LIMIT),
        (|p| p.torque_limit[2] = f64::NAN, FLEXLOOP_ERR_TORQUE_LIMIT),
        (|p| p.switch_time = -1.0, FLEXLOOP_ERR_SWITCH_TIME),
    ];
    for (edit, code) in cases {
        let mut p = ok;
        edit(&mut p);
        assert_eq!(create(&p), Err(code), "{p:?}");
        let mut buf = Buffer::new();
        let mut c = ptr::null_mut();
        // SAFETY: valid pointers; buf outlives the (refused) handle.
        let status = unsafe { flexloop_controller_init(buf.ptr(), buf.len(), &p, &mut c) };
        assert_eq!((status, c.is_null()), (code, true), "{p:?}");
    }
    for case in 1..=3 {
        let c = create(&FlexloopControllerParams {
            paper_case: case,
            ..ok
        })
        .unwrap();
        // SAFETY: from create, not used again.
        unsafe { flexloop_controller_destroy(c) };
    }
}

#[test]
fn caller_memory_is_checked_and_init_allocates_nothing() {
    let p = flexloop_controller_params_default();
    let mut buf = Buffer::new();
    let mut c = ptr::null_mut();
    let size = flexloop_controller_size();
    // SAFETY (all calls): valid pointers into buf, within its length.
    unsafe {
        assert_eq!(
            flexloop_controller_init(buf.ptr(), size - 1, &p, &mut c),
            FLEXLOOP_ERR_BUFFER_TOO_SMALL
        );
        let odd = buf.ptr().cast::<u8>().add(1).cast();
        assert_eq!(
            flexloop_controller_init(odd, buf.len() - 1, &p, &mut c),
            FLEXLOOP_ERR_MISALIGNED
        );
        assert_eq!(
            flexloop_controller_init(ptr::null_mut(), size, &p, &mut c),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_init(buf.ptr(), size, ptr::null(), &mut c),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_init(buf.ptr(), size, &p, ptr::null_mut()),
            FLEXLOOP_ERR_NULL_POINTER
        );
    }
    let n = allocations_in(|| {
        // SAFETY: buf is aligned, large enough and outlives the handle.
        let s = unsafe { flexloop_controller_init(buf.ptr(), size, &p, &mut c) };
        assert_eq!(s, FLEXLOOP_OK);
    });
    assert_eq!(n, 0, "init allocated");
    assert_eq!(c.cast(), buf.ptr());
    let n = allocations_in(|| {
        // SAFETY: live handle in caller memory; destroy frees nothing.
        unsafe { flexloop_controller_destroy(c) }
    });
    assert_eq!(n, 0);
}

#[test]
fn nothing_allocates_after_create() {
    // The counter sees an allocation on this thread.
    assert_eq!(
        allocations_in(|| drop(std::hint::black_box(Box::new(1u8)))),
        1
    );
    let p = flexloop_controller_params_default();
    let c = create(&p).unwrap();
    let mut plant = ptr::null_mut();
    // SAFETY: valid out pointer.
    assert_eq!(
        unsafe { flexloop_plant_create(p.period, &mut plant) },
        FLEXLOOP_OK
    );
    let mut r = FlexloopReference::default();
    let n = allocations_in(|| {
        // SAFETY (all calls): live handles, valid in/out pointers.
        unsafe {
            assert_eq!(flexloop_controller_reference(c, 0.0, &mut r), FLEXLOOP_OK);
            assert_eq!(flexloop_plant_rest_at(plant, r.q.as_ptr()), FLEXLOOP_OK);
            let mut m = FlexloopMeasurement::default();
            let mut cmd = FlexloopCommand::default();
            let mut stage = 0;
            // Through the switch at 1 s into stage II.
            for k in 0..1100 {
                let t = f64::from(k) * p.period;
                assert_eq!(flexloop_plant_measure(plant, &mut m), FLEXLOOP_OK);
                assert_eq!(flexloop_controller_step(c, t, &m, &mut cmd), FLEXLOOP_OK);
                assert_eq!(flexloop_controller_stage(c, t, &mut stage), FLEXLOOP_OK);
                assert_eq!(stage, cmd.stage);
                assert_eq!(flexloop_plant_step(plant, cmd.torque.as_ptr()), FLEXLOOP_OK);
            }
            assert_eq!(cmd.stage, FLEXLOOP_STAGE_IMPEDANCE);
            assert_eq!(flexloop_controller_reset(c), FLEXLOOP_OK);
            let _ = flexloop_error_message(FLEXLOOP_ERR_GAIN);
        }
    });
    assert_eq!(n, 0, "allocations after create");
    // SAFETY: from create, not used again.
    unsafe {
        flexloop_plant_destroy(plant);
        flexloop_controller_destroy(c);
    }
}

#[test]
fn caller_memory_and_heap_controllers_step_alike() {
    let p = FlexloopControllerParams {
        torque_limit: [50.0, 80.0, 30.0],
        ..flexloop_controller_params_default()
    };
    let heap = create(&p).unwrap();
    let mut buf = Buffer::new();
    let mut own = ptr::null_mut();
    // SAFETY: buf is aligned, large enough and outlives the handle.
    let s = unsafe { flexloop_controller_init(buf.ptr(), buf.len(), &p, &mut own) };
    assert_eq!(s, FLEXLOOP_OK);
    let mut m = start_measurement(heap);
    let (mut a, mut b) = (FlexloopCommand::default(), FlexloopCommand::default());
    let mut limited = false;
    for k in 0..50 {
        let t = f64::from(k) * 0.02;
        m.qd[0] = 0.1 * f64::from(k); // a growing error, to reach the limits
        // SAFETY: live handles, valid pointers.
        unsafe {
            assert_eq!(flexloop_controller_step(heap, t, &m, &mut a), FLEXLOOP_OK);
            assert_eq!(flexloop_controller_step(own, t, &m, &mut b), FLEXLOOP_OK);
        }
        assert_eq!(a, b, "k = {k}");
        for i in 0..3 {
            assert!(a.torque[i].abs() <= p.torque_limit[i]);
        }
        limited |= a.flags & FLEXLOOP_FLAG_TORQUE_LIMITED != 0;
    }
    assert!(
        limited,
        "the limits were never reached: the test tests nothing"
    );
    // SAFETY: handles not used again.
    unsafe {
        flexloop_controller_destroy(own);
        flexloop_controller_destroy(heap);
    }
}

#[test]
fn non_finite_input_holds_the_last_torque_and_null_is_refused() {
    let c = create(&flexloop_controller_params_default()).unwrap();
    let m = start_measurement(c);
    let mut good = FlexloopCommand::default();
    let mut cmd = FlexloopCommand::default();
    let mut stage = 0;
    // SAFETY (all calls): live handle, valid or null pointers.
    unsafe {
        assert_eq!(flexloop_controller_step(c, 0.0, &m, &mut good), FLEXLOOP_OK);
        assert_eq!(good.flags, 0);
        let mut bad = m;
        bad.qd[7] = f64::NAN;
        assert_eq!(
            flexloop_controller_step(c, 0.001, &bad, &mut cmd),
            FLEXLOOP_OK
        );
        assert_eq!(cmd.flags, FLEXLOOP_FLAG_NON_FINITE_INPUT);
        assert_eq!(cmd.torque, good.torque);
        assert_eq!(
            flexloop_controller_step(c, f64::INFINITY, &m, &mut cmd),
            FLEXLOOP_OK
        );
        assert_eq!(cmd.torque, good.torque);
        // After reset the held torque is zero.
        assert_eq!(flexloop_controller_reset(c), FLEXLOOP_OK);
        assert_eq!(
            flexloop_controller_step(c, f64::NAN, &m, &mut cmd),
            FLEXLOOP_OK
        );
        assert_eq!(cmd.torque, [0.0; 3]);

        assert_eq!(
            flexloop_controller_step(ptr::null_mut(), 0.0, &m, &mut cmd),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_step(c, 0.0, ptr::null(), &mut cmd),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_step(c, 0.0, &m, ptr::null_mut()),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_stage(c, 0.0, ptr::null_mut()),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(flexloop_controller_stage(c, 2.0, &mut stage), FLEXLOOP_OK);
        assert_eq!(stage, FLEXLOOP_STAGE_IMPEDANCE);
        assert_eq!(
            flexloop_controller_reset(ptr::null_mut()),
            FLEXLOOP_ERR_NULL_POINTER
        );
        let mut r = FlexloopReference::default();
        assert_eq!(
            flexloop_controller_reference(c, f64::NAN, &mut r),
            FLEXLOOP_ERR_NON_FINITE_ARGUMENT
        );
        flexloop_controller_destroy(ptr::null_mut());
        flexloop_controller_destroy(c);
    }
}

#[test]
fn the_plant_refuses_bad_input_and_keeps_its_state() {
    let mut plant = ptr::null_mut();
    // SAFETY (all calls): valid or null pointers; live plant handle.
    unsafe {
        // Negative, not a number, too short or too long to step (1e300
        // once made a step that never returned).
        for period in [-1.0, 0.0, f64::NAN, 1e-9, 2.0, 1e300, f64::INFINITY] {
            assert_eq!(
                flexloop_plant_create(period, &mut plant),
                FLEXLOOP_ERR_PERIOD,
                "{period}"
            );
            assert!(plant.is_null());
        }
        assert_eq!(flexloop_plant_create(1e-3, &mut plant), FLEXLOOP_OK);
        assert_eq!(
            flexloop_plant_rest_at(plant, [f64::NAN, 0.0, 0.0].as_ptr()),
            FLEXLOOP_ERR_NON_FINITE_ARGUMENT
        );
        let mut before = FlexloopMeasurement::default();
        assert_eq!(flexloop_plant_measure(plant, &mut before), FLEXLOOP_OK);
        assert_eq!(
            flexloop_plant_step(plant, [0.0, f64::INFINITY, 0.0].as_ptr()),
            FLEXLOOP_ERR_NON_FINITE_TORQUE
        );
        let mut after = FlexloopMeasurement::default();
        assert_eq!(flexloop_plant_measure(plant, &mut after), FLEXLOOP_OK);
        assert_eq!(before, after);
        assert_eq!(
            flexloop_plant_step(ptr::null_mut(), [0.0; 3].as_ptr()),
            FLEXLOOP_ERR_NULL_POINTER
        );
        // Released at q = 0 under gravity, the arm falls: the state moves.
        assert_eq!(flexloop_plant_step(plant, [0.0; 3].as_ptr()), FLEXLOOP_OK);
        assert_eq!(flexloop_plant_measure(plant, &mut after), FLEXLOOP_OK);
        assert_ne!(before.qd, after.qd);
        flexloop_plant_destroy(plant);
    }
}

#[test]
fn hold_keeps_a_stopped_arm_where_it_is_without_allocating() {
    let p = flexloop_controller_params_default();
    let c = create(&p).unwrap();
    let mut plant = ptr::null_mut();
    let mut r = FlexloopReference::default();
    let mut m = FlexloopMeasurement::default();
    let mut cmd = FlexloopCommand::default();
    // SAFETY (all calls): live handles, valid or null pointers.
    unsafe {
        assert_eq!(flexloop_plant_create(p.period, &mut plant), FLEXLOOP_OK);
        assert_eq!(flexloop_controller_reference(c, 0.0, &mut r), FLEXLOOP_OK);
        assert_eq!(flexloop_plant_rest_at(plant, r.q.as_ptr()), FLEXLOOP_OK);
        // Half a second along the path: the arm moves.
        for k in 0..500 {
            let t = f64::from(k) * p.period;
            assert_eq!(flexloop_plant_measure(plant, &mut m), FLEXLOOP_OK);
            assert_eq!(flexloop_controller_step(c, t, &m, &mut cmd), FLEXLOOP_OK);
            assert_eq!(flexloop_plant_step(plant, cmd.torque.as_ptr()), FLEXLOOP_OK);
        }
        assert!(m.qd[..3].iter().any(|v| v.abs() > 0.1), "{:?}", m.qd);
        // The drive stops the arm here and holds it.
        let mut q_hold = [0.0; 3];
        q_hold.copy_from_slice(&m.q[..3]);
        let n = allocations_in(|| {
            for _ in 0..4000 {
                assert_eq!(flexloop_plant_measure(plant, &mut m), FLEXLOOP_OK);
                assert_eq!(
                    flexloop_controller_hold(c, q_hold.as_ptr(), &m, &mut cmd),
                    FLEXLOOP_OK
                );
                assert_eq!(cmd.stage, FLEXLOOP_STAGE_IMPEDANCE);
                assert_eq!(flexloop_plant_step(plant, cmd.torque.as_ptr()), FLEXLOOP_OK);
            }
        });
        assert_eq!(n, 0, "allocations in hold");
        // Four seconds later the arm stands at the hold point (it coasted
        // some way first), off by the model error's static offset at most,
        // and the links vibrate no more than the stop left them (with the compensator in a joint-space hold
        // law they grew past 30 within 2 s and the plant failed within 5 s).
        for i in 0..3 {
            assert!(
                (m.q[i] - q_hold[i]).abs() < 0.03,
                "joint {i}: {q_hold:?} {m:?}"
            );
            assert!(m.qd[i].abs() < 0.1, "joint {i}: {m:?}");
        }
        let link_rate = m.qd[3..].iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(link_rate < 2.0, "link rates {link_rate}: {m:?}");

        let good = cmd;
        let nan = [f64::NAN, 0.0, 0.0];
        assert_eq!(
            flexloop_controller_hold(c, nan.as_ptr(), &m, &mut cmd),
            FLEXLOOP_OK
        );
        assert_eq!(cmd.flags, FLEXLOOP_FLAG_NON_FINITE_INPUT);
        assert_eq!(cmd.torque, good.torque);
        assert_eq!(
            flexloop_controller_hold(ptr::null_mut(), q_hold.as_ptr(), &m, &mut cmd),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_hold(c, ptr::null(), &m, &mut cmd),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_hold(c, q_hold.as_ptr(), ptr::null(), &mut cmd),
            FLEXLOOP_ERR_NULL_POINTER
        );
        assert_eq!(
            flexloop_controller_hold(c, q_hold.as_ptr(), &m, ptr::null_mut()),
            FLEXLOOP_ERR_NULL_POINTER
        );
        flexloop_plant_destroy(plant);
        flexloop_controller_destroy(c);
    }
}

#[test]
fn the_f32_variants_check_alike_and_step_without_allocating() {
    let p = flexloop_controller_params_default();
    let mut buf = Buffer::new();
    let size = flexloop_controller_size();
    let (mut own, mut heap) = (ptr::null_mut(), ptr::null_mut());
    let mut bad = p;
    bad.period = 0.0;
    // SAFETY (all calls): valid pointers into buf, within its length.
    unsafe {
        assert_eq!(
            flexloop_controller_f32_init(buf.ptr(), size - 1, &p, &mut own),
            FLEXLOOP_ERR_BUFFER_TOO_SMALL
        );
        assert_eq!(
            flexloop_controller_f32_create(&bad, &mut heap),
            FLEXLOOP_ERR_PERIOD
        );
        assert!(heap.is_null());
    }
    let n = allocations_in(|| {
        // SAFETY: buf is aligned, large enough and outlives the handle.
        let s = unsafe { flexloop_controller_f32_init(buf.ptr(), size, &p, &mut own) };
        assert_eq!(s, FLEXLOOP_OK);
    });
    assert_eq!(n, 0, "f32 init allocated");
    let n = allocations_in(|| {
        // SAFETY: valid pointers.
        let s = unsafe { flexloop_controller_f32_create(&p, &mut heap) };
        assert_eq!(s, FLEXLOOP_OK);
    });
    assert_eq!(n, 1, "f32 create allocates the handle once");
    let m = start_measurement(heap);
    let mut a = FlexloopCommand::default();
    let (mut b, mut d) = (a, a);
    let double = create(&p).unwrap();
    let n = allocations_in(|| {
        // SAFETY (all calls): live handles, valid in/out pointers.
        unsafe {
            assert_eq!(flexloop_controller_step(own, 0.0, &m, &mut a), FLEXLOOP_OK);
            assert_eq!(flexloop_controller_step(heap, 0.0, &m, &mut b), FLEXLOOP_OK);
            assert_eq!(
                flexloop_controller_step(double, 0.0, &m, &mut d),
                FLEXLOOP_OK
            );
        }
    });
    assert_eq!(n, 0, "allocations in the f32 step");
    assert_eq!(a, b, "caller memory and heap f32 controllers step alike");
    assert_ne!(a.torque, d.torque, "the f32 law is not the f64 law");
    for i in 0..3 {
        assert!((a.torque[i] - d.torque[i]).abs() < 1e-4 * d.torque[i].abs().max(1.0));
    }
    // SAFETY: handles from init/create, not used again.
    unsafe {
        flexloop_controller_destroy(own);
        flexloop_controller_destroy(heap);
        flexloop_controller_destroy(double);
    }
}
