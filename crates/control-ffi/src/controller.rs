//! The controller's C functions: parameters, sizes, construction in caller
//! or heap memory, the period's step and hold, reset, stage and reference.

use super::*;

/// The parameters of paper case 3 at 1 kHz with no torque limits and the
/// switch at the trajectory's end (the defaults of the `flexloop` commands).
#[unsafe(no_mangle)]
pub extern "C" fn flexloop_controller_params_default() -> FlexloopControllerParams {
    FlexloopControllerParams {
        paper_case: 3,
        period: 1e-3,
        torque_limit: [f64::INFINITY; 3],
        switch_time: f64::NAN,
    }
}

/// Bytes a controller needs in caller memory (`flexloop_controller_init`,
/// `flexloop_controller_f32_init`).
#[unsafe(no_mangle)]
pub extern "C" fn flexloop_controller_size() -> usize {
    size_of::<FlexloopController>()
}

/// Alignment, in bytes, a controller needs in caller memory
/// (`flexloop_controller_init`).
#[unsafe(no_mangle)]
pub extern "C" fn flexloop_controller_align() -> usize {
    align_of::<FlexloopController>()
}

/// Builds a controller in `len` bytes at `mem`, allocating nothing, and
/// stores its handle (equal to `mem`) in `*out`. On error `*out` is null
/// and `mem` is left unused.
///
/// # Safety
/// `params` must point to a parameter block, `out` to a writable handle
/// slot, and `mem` to `len` writable bytes that outlive the handle and are
/// used for nothing else meanwhile. Destroying the handle releases nothing:
/// the memory stays the caller's.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_init(
    mem: *mut c_void,
    len: usize,
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
) -> FlexloopStatus {
    // SAFETY: the caller's contract is init_as's.
    unsafe { init_as(mem, len, params, out, false) }
}

/// `flexloop_controller_init` with the law stepping in single precision
/// (construction in double precision, its constants rounded once): for a
/// processor whose FPU is single precision. The same contract; the handle
/// takes every `flexloop_controller_*` function.
///
/// # Safety
/// As `flexloop_controller_init`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_f32_init(
    mem: *mut c_void,
    len: usize,
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
) -> FlexloopStatus {
    // SAFETY: the caller's contract is init_as's.
    unsafe { init_as(mem, len, params, out, true) }
}

/// `flexloop_controller_init`, the law's precision chosen.
///
/// # Safety
/// As `flexloop_controller_init`.
unsafe fn init_as(
    mem: *mut c_void,
    len: usize,
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
    single: bool,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: out is null or writable (contract).
        if !unsafe { clear(out) } {
            return FLEXLOOP_ERR_NULL_POINTER;
        }
        let slot = mem.cast::<FlexloopController>();
        if slot.is_null() {
            return FLEXLOOP_ERR_NULL_POINTER;
        }
        if len < size_of::<FlexloopController>() {
            return FLEXLOOP_ERR_BUFFER_TOO_SMALL;
        }
        if !slot.is_aligned() {
            return FLEXLOOP_ERR_MISALIGNED;
        }
        // SAFETY: params is null or a parameter block (contract).
        let ctrl = match unsafe { build(params, single) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        // SAFETY: slot is non-null, aligned (checked) and has room for a
        // FlexloopController (len checked; writable by contract).
        unsafe {
            slot.write(FlexloopController { ctrl, owned: false });
            out.write(slot);
        }
        FLEXLOOP_OK
    })
}

/// Validates `params`, allocates a controller (the only allocation in its
/// life) and stores its handle in `*out`; on error `*out` is null.
///
/// # Safety
/// `params` must point to a parameter block and `out` to a writable handle
/// slot.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_create(
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
) -> FlexloopStatus {
    // SAFETY: the caller's contract is create_as's.
    unsafe { create_as(params, out, false) }
}

/// `flexloop_controller_create` with the law stepping in single precision
/// (construction in double precision, its constants rounded once): for a
/// processor whose FPU is single precision. The same contract; the handle
/// takes every `flexloop_controller_*` function.
///
/// # Safety
/// As `flexloop_controller_create`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_f32_create(
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
) -> FlexloopStatus {
    // SAFETY: the caller's contract is create_as's.
    unsafe { create_as(params, out, true) }
}

/// `flexloop_controller_create`, the law's precision chosen.
///
/// # Safety
/// As `flexloop_controller_create`.
unsafe fn create_as(
    params: *const FlexloopControllerParams,
    out: *mut *mut FlexloopController,
    single: bool,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: out is null or writable (contract).
        if !unsafe { clear(out) } {
            return FLEXLOOP_ERR_NULL_POINTER;
        }
        // SAFETY: params is null or a parameter block (contract).
        let ctrl = match unsafe { build(params, single) } {
            Ok(c) => c,
            Err(code) => return code,
        };
        // SAFETY: out is non-null (cleared above) and writable (contract).
        unsafe { hand_out(FlexloopController { ctrl, owned: true }, out) }
    })
}

/// Ends a controller: frees it if `flexloop_controller_create` allocated
/// it; one in caller memory just stops being a controller. Null is ignored.
///
/// # Safety
/// `ctrl` must be null or a live handle, not used again afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_destroy(ctrl: *mut FlexloopController) {
    // Nothing here can panic: no guard needed.
    if ctrl.is_null() {
        return;
    }
    // SAFETY: ctrl is a live handle (contract), so it points to a valid,
    // initialised FlexloopController.
    let owned = unsafe { (*ctrl).owned };
    // SAFETY: as above; it is not used again (contract).
    unsafe { ptr::drop_in_place(ctrl) };
    if owned {
        // SAFETY: owned handles come from `hand_out` with this layout.
        unsafe { dealloc(ctrl.cast(), Layout::new::<FlexloopController>()) };
    }
}

/// One control step at time `t` (s since the trajectory's start) with the
/// measurement `*m`; writes the command to `*out`. Allocates nothing, locks
/// nothing, reads no clock and does constant work: the call for the cyclic
/// task. A non-finite `t` or measurement is not an error: the command holds
/// the last good torque and carries a flag.
///
/// # Safety
/// `ctrl` must be a live handle; `m` and `out` must be valid for reading
/// and writing one struct each (or null, refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_step(
    ctrl: *mut FlexloopController,
    t: f64,
    m: *const FlexloopMeasurement,
    out: *mut FlexloopCommand,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid and unaliased (contract).
        let (Some(c), Some(m), Some(out)) =
            (unsafe { ctrl.as_mut() }, unsafe { m.as_ref() }, unsafe {
                out.as_mut()
            })
        else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        *out = command_out(c.ctrl.step(t, &measurement_in(m)));
        FLEXLOOP_OK
    })
}

/// One step that holds the arm at the joints `q_hold` (rad) instead of
/// following the trajectory: stage II's law on the rigid arm's end point
/// at the measured joints, what a drive runs after it stopped the arm (a
/// fault, a safe mode) and wants to keep it there (the joints settle off
/// `q_hold` by the model error's static offset; `Controller::hold` says
/// why this law). The same guarantees as `flexloop_controller_step`; a
/// non-finite `q_hold` is flagged like a non-finite measurement.
///
/// # Safety
/// `ctrl` must be a live handle; `q_hold` must point to 3 doubles, `m` and
/// `out` be valid for reading and writing one struct each (or null,
/// refused).
/// cbindgen:ptrs-as-arrays=[[q_hold; 3]]
// `*const f64`, not `*const [f64; 3]`: with the annotation above cbindgen
// declares it `const double q_hold[3]` in C (an array argument such as
// `ref.q` decays to that pointer); a `*const [f64; 3]` would be
// `const double (*q_hold)[3]`, which C callers passing an array reject.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_hold(
    ctrl: *mut FlexloopController,
    q_hold: *const f64,
    m: *const FlexloopMeasurement,
    out: *mut FlexloopCommand,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid and unaliased (contract).
        let (Some(c), Some(q_hold), Some(m), Some(out)) = (
            unsafe { ctrl.as_mut() },
            unsafe { q_hold.cast::<[f64; 3]>().as_ref() },
            unsafe { m.as_ref() },
            unsafe { out.as_mut() },
        ) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        *out = command_out(c.ctrl.hold(q_hold, &measurement_in(m)));
        FLEXLOOP_OK
    })
}

fn measurement_in(m: &FlexloopMeasurement) -> Measurement<FLEXLOOP_D> {
    Measurement {
        q: m.q,
        qd: m.qd,
        tip: m.tip,
        tip_vel: m.tip_vel,
    }
}

fn command_out(cmd: Command) -> FlexloopCommand {
    FlexloopCommand {
        torque: cmd.torque,
        delta_u: cmd.delta_u,
        phi: cmd.phi,
        stage: stage_code(cmd.stage),
        flags: cmd.flags.0,
    }
}

/// Forgets the held torque (the only state carried between steps).
///
/// # Safety
/// `ctrl` must be null (refused) or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_reset(
    ctrl: *mut FlexloopController,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: ctrl is null or a live, unaliased handle (contract).
        let Some(c) = (unsafe { ctrl.as_mut() }) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        c.ctrl.reset();
        FLEXLOOP_OK
    })
}

/// Writes the stage in force at time `t` (`FLEXLOOP_STAGE_*`) to `*stage`.
///
/// # Safety
/// `ctrl` must be a live handle and `stage` writable (or null, refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_stage(
    ctrl: *const FlexloopController,
    t: f64,
    stage: *mut u32,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(c), Some(stage)) = (unsafe { ctrl.as_ref() }, unsafe { stage.as_mut() }) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        *stage = stage_code(c.ctrl.stage(t));
        FLEXLOOP_OK
    })
}

/// Writes the desired motion at time `t` to `*out`: `q` at t = 0 is where
/// the arm should rest before the first step.
///
/// # Safety
/// `ctrl` must be a live handle and `out` writable (or null, refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_reference(
    ctrl: *const FlexloopController,
    t: f64,
    out: *mut FlexloopReference,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(c), Some(out)) = (unsafe { ctrl.as_ref() }, unsafe { out.as_mut() }) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        if !t.is_finite() {
            return FLEXLOOP_ERR_NON_FINITE_ARGUMENT;
        }
        let Some(r) = c.ctrl.trajectory().at(t) else {
            return FLEXLOOP_ERR_REFERENCE;
        };
        *out = FlexloopReference {
            q: r.q.into(),
            qd: r.qd.into(),
            qdd: r.qdd.into(),
            tip: r.tip.into(),
            tip_vel: r.tip_vel.into(),
        };
        FLEXLOOP_OK
    })
}
