//! C ABI of `flexloop-control`, for a drive written in C.
//!
//! One element count is exposed: NE = 2 elements per flexible link (the
//! paper's and the scenarios' default), so D = [`FLEXLOOP_D`] = 19
//! generalized coordinates. The controller is an opaque handle:
//!
//! - [`flexloop_controller_create`] allocates it once and validates the
//!   parameters, or [`flexloop_controller_init`] builds it in memory the
//!   caller provides ([`flexloop_controller_size`], [`flexloop_controller_align`])
//!   and allocates nothing at all;
//! - [`flexloop_controller_step`] takes a measurement of plain arrays and
//!   returns the torque; it allocates nothing, locks nothing, reads no clock
//!   and does constant work;
//! - [`flexloop_controller_destroy`] releases it.
//!
//! Every function returns a status code (`FLEXLOOP_OK` = 0, or an
//! `FLEXLOOP_ERR_*`; [`flexloop_error_message`] names it) and catches any
//! panic, which therefore never unwinds into C: a caught panic is
//! `FLEXLOOP_ERR_PANIC`, and none is reachable on finite input. Built with
//! `panic = "abort"` a panic would abort instead.
//!
//! The `flexloop_plant_*` functions expose the plant emulator, so that C
//! test and bench rigs can close the loop on an emulated arm.
//!
//! The C header is `include/flexloop_control.h`, written by hand and kept
//! in sync with this file by `tests/header.rs`.
//!
//! ```
//! use flexloop_control_ffi::*;
//! use core::ptr;
//!
//! let params = flexloop_controller_params_default();
//! let mut ctrl = ptr::null_mut();
//! // SAFETY: valid pointers to a parameter block and a handle slot.
//! assert_eq!(unsafe { flexloop_controller_create(&params, &mut ctrl) }, FLEXLOOP_OK);
//! let mut r = FlexloopReference::default();
//! // SAFETY: ctrl is live; r is writable.
//! assert_eq!(unsafe { flexloop_controller_reference(ctrl, 0.0, &mut r) }, FLEXLOOP_OK);
//! let mut m = FlexloopMeasurement::default();
//! m.q[..3].copy_from_slice(&r.q);
//! let mut cmd = FlexloopCommand::default();
//! // SAFETY: ctrl is live; m and cmd are valid.
//! assert_eq!(unsafe { flexloop_controller_step(ctrl, 0.0, &m, &mut cmd) }, FLEXLOOP_OK);
//! assert_eq!(cmd.stage, FLEXLOOP_STAGE_TRACKING);
//! // SAFETY: ctrl came from flexloop_controller_create and is not used again.
//! unsafe { flexloop_controller_destroy(ctrl) };
//! ```

// An FFI crate is unsafe code by nature (the workspace denies it): every
// unsafe block says why it holds, and the crate forbids the rest.
#![allow(unsafe_code)]
#![deny(missing_docs, clippy::undocumented_unsafe_blocks)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

use core::ffi::{c_char, c_void};
use core::ptr;
use flexloop_control::{Command, ConfigError, Controller, Measurement, PaperCase, Stage};
use flexloop_plant::{Plant, PlantConfig, PlantError};
use std::alloc::{Layout, alloc, dealloc};
use std::panic::{AssertUnwindSafe, catch_unwind};

// docs/embedding.md's Rust examples run as this crate's doctests, so they
// keep matching the API.
#[cfg(doctest)]
#[doc = include_str!("../../../docs/embedding.md")]
mod embedding_md {}

/// Elements per flexible link of the exposed controller and plant.
pub const FLEXLOOP_NE: usize = 2;
/// Generalized coordinates: 3 joint angles, then 16 flexible coordinates.
pub const FLEXLOOP_D: usize = 19;
/// Flexible coordinates (D - 3).
const FLEXLOOP_N: usize = 16;

type Ctrl = Controller<FLEXLOOP_NE, FLEXLOOP_D, FLEXLOOP_N>;
type Arm = Plant<FLEXLOOP_NE, FLEXLOOP_D, FLEXLOOP_N>;

/// A status code: `FLEXLOOP_OK` or one of the `FLEXLOOP_ERR_*`.
pub type FlexloopStatus = i32;

/// Success.
pub const FLEXLOOP_OK: FlexloopStatus = 0;
/// A required pointer was null.
pub const FLEXLOOP_ERR_NULL_POINTER: FlexloopStatus = 1;
/// `paper_case` is not 1, 2 or 3.
pub const FLEXLOOP_ERR_PAPER_CASE: FlexloopStatus = 2;
/// The caller's memory is smaller than `flexloop_controller_size()`.
pub const FLEXLOOP_ERR_BUFFER_TOO_SMALL: FlexloopStatus = 3;
/// The caller's memory is not aligned to `flexloop_controller_align()`.
pub const FLEXLOOP_ERR_MISALIGNED: FlexloopStatus = 4;
/// The allocation in a `*_create` failed.
pub const FLEXLOOP_ERR_OUT_OF_MEMORY: FlexloopStatus = 5;
/// The period is not finite and positive.
pub const FLEXLOOP_ERR_PERIOD: FlexloopStatus = 6;
/// A torque limit is not positive (or is NaN).
pub const FLEXLOOP_ERR_TORQUE_LIMIT: FlexloopStatus = 7;
/// The switch time is negative.
pub const FLEXLOOP_ERR_SWITCH_TIME: FlexloopStatus = 8;
/// The computed model's or the arm's parameters are invalid.
pub const FLEXLOOP_ERR_MODEL: FlexloopStatus = 9;
/// The trajectory is invalid or leaves the workspace.
pub const FLEXLOOP_ERR_TRAJECTORY: FlexloopStatus = 10;
/// A gain is not finite and positive.
pub const FLEXLOOP_ERR_GAIN: FlexloopStatus = 11;
/// A robust compensator constant is out of range.
pub const FLEXLOOP_ERR_ROBUST: FlexloopStatus = 12;
/// The computed model has no static equilibrium at the end point.
pub const FLEXLOOP_ERR_STATIC_DEFLECTION: FlexloopStatus = 13;
/// A plant torque was not finite: the plant did not advance.
pub const FLEXLOOP_ERR_NON_FINITE_TORQUE: FlexloopStatus = 14;
/// The plant integration diverged: the plant did not advance.
pub const FLEXLOOP_ERR_DIVERGED: FlexloopStatus = 15;
/// The arm has no static equilibrium at the requested joint angles.
pub const FLEXLOOP_ERR_NO_EQUILIBRIUM: FlexloopStatus = 16;
/// A time or joint angle argument was NaN or infinite.
pub const FLEXLOOP_ERR_NON_FINITE_ARGUMENT: FlexloopStatus = 17;
/// The reference could not be evaluated at that time.
pub const FLEXLOOP_ERR_REFERENCE: FlexloopStatus = 18;
/// An internal error (a caught panic): a bug, please report it.
pub const FLEXLOOP_ERR_PANIC: FlexloopStatus = 19;

/// Stage I: model-based joint inversion.
pub const FLEXLOOP_STAGE_TRACKING: u32 = 1;
/// Stage II: impedance control with end-point sensing.
pub const FLEXLOOP_STAGE_IMPEDANCE: u32 = 2;

/// Command flag: a non-finite input; the last good torque was held.
pub const FLEXLOOP_FLAG_NON_FINITE_INPUT: u32 = 1;
/// Command flag: the computed model failed; the last good torque was held.
pub const FLEXLOOP_FLAG_MODEL_FAILED: u32 = 2;
/// Command flag: a torque was clamped to its limit.
pub const FLEXLOOP_FLAG_TORQUE_LIMITED: u32 = 4;
/// Command flag: the reference failed; the last good torque was held.
pub const FLEXLOOP_FLAG_REFERENCE_FAILED: u32 = 8;

/// What the C side chooses of the controller.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexloopControllerParams {
    /// The paper's case, 1 to 3: 1 exact model; 2 masses -25 %, no
    /// compensator; 3 masses -25 %, stiffness +25 %, robust compensator.
    pub paper_case: u32,
    /// Control period, s.
    pub period: f64,
    /// Actuator limits |torque_i| <= limit_i, N m; INFINITY for none.
    pub torque_limit: [f64; 3],
    /// Time of the switch to stage II, s; NaN for the trajectory's end
    /// (1 s), INFINITY to stay in stage I.
    pub switch_time: f64,
}

/// The arm's measured state, as the sensors report it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlexloopMeasurement {
    /// Generalized coordinates: joint angles q1..q3 (rad), then the
    /// flexible coordinates (link 2's nodes, then link 3's: v, v', w, w').
    pub q: [f64; FLEXLOOP_D],
    /// Their rates.
    pub qd: [f64; FLEXLOOP_D],
    /// End-point position, m.
    pub tip: [f64; 3],
    /// End-point velocity, m/s.
    pub tip_vel: [f64; 3],
}

/// What one control step returns.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlexloopCommand {
    /// Joint torques, N m; always finite.
    pub torque: [f64; 3],
    /// The compensator's Delta u, rad/s^2 (0 without one).
    pub delta_u: [f64; 3],
    /// The compensator's Phi, rad/s^2 (0 without one).
    pub phi: f64,
    /// `FLEXLOOP_STAGE_TRACKING` or `FLEXLOOP_STAGE_IMPEDANCE`.
    pub stage: u32,
    /// Bitwise or of `FLEXLOOP_FLAG_*`; 0 if nothing was rejected or clamped.
    pub flags: u32,
}

/// The desired motion at one time.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlexloopReference {
    /// Desired joint angles, rad.
    pub q: [f64; 3],
    /// Desired joint rates, rad/s.
    pub qd: [f64; 3],
    /// Desired joint accelerations, rad/s^2.
    pub qdd: [f64; 3],
    /// Desired end-point position, m.
    pub tip: [f64; 3],
    /// Desired end-point velocity, m/s.
    pub tip_vel: [f64; 3],
}

/// The controller behind a C handle (opaque to C).
pub struct FlexloopController {
    ctrl: Ctrl,
    /// Allocated by `flexloop_controller_create` (else the caller's memory).
    owned: bool,
}

/// The plant emulator behind a C handle (opaque to C).
pub struct FlexloopPlant {
    plant: Arm,
}

/// Runs `f`, turning a panic into `FLEXLOOP_ERR_PANIC` so that none unwinds
/// into C. No cost and no allocation unless a panic happens.
fn guarded(f: impl FnOnce() -> FlexloopStatus) -> FlexloopStatus {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(FLEXLOOP_ERR_PANIC)
}

fn config_status(e: ConfigError) -> FlexloopStatus {
    match e {
        ConfigError::Model(_) => FLEXLOOP_ERR_MODEL,
        ConfigError::Trajectory(_) => FLEXLOOP_ERR_TRAJECTORY,
        ConfigError::Gain(_) => FLEXLOOP_ERR_GAIN,
        ConfigError::Robust(_) => FLEXLOOP_ERR_ROBUST,
        ConfigError::Timing("period") => FLEXLOOP_ERR_PERIOD,
        ConfigError::Timing("torque_limit") => FLEXLOOP_ERR_TORQUE_LIMIT,
        ConfigError::Timing(_) => FLEXLOOP_ERR_SWITCH_TIME,
        ConfigError::StaticDeflection => FLEXLOOP_ERR_STATIC_DEFLECTION,
    }
}

fn plant_status(e: PlantError) -> FlexloopStatus {
    match e {
        PlantError::Param(_) => FLEXLOOP_ERR_MODEL,
        PlantError::Timing(_) => FLEXLOOP_ERR_PERIOD,
        PlantError::NonFiniteTorque => FLEXLOOP_ERR_NON_FINITE_TORQUE,
        PlantError::Diverged => FLEXLOOP_ERR_DIVERGED,
        PlantError::NoEquilibrium => FLEXLOOP_ERR_NO_EQUILIBRIUM,
    }
}

fn stage_code(s: Stage) -> u32 {
    match s {
        Stage::Tracking => FLEXLOOP_STAGE_TRACKING,
        Stage::Impedance => FLEXLOOP_STAGE_IMPEDANCE,
    }
}

/// Validates `*params` and builds the controller it describes.
///
/// # Safety
/// `params` must be null (refused) or point to a parameter block.
unsafe fn build(params: *const FlexloopControllerParams) -> Result<Ctrl, FlexloopStatus> {
    // SAFETY: null or a parameter block (contract).
    let p = unsafe { params.as_ref() }.ok_or(FLEXLOOP_ERR_NULL_POINTER)?;
    let case = PaperCase::from_number(p.paper_case).ok_or(FLEXLOOP_ERR_PAPER_CASE)?;
    let mut cfg = case.config();
    cfg.period = p.period;
    cfg.torque_limit = p.torque_limit;
    cfg.switch_time = (!p.switch_time.is_nan()).then_some(p.switch_time);
    Ctrl::new(cfg).map_err(config_status)
}

/// Nulls the handle slot `out`, so that it is null on every error path;
/// false if `out` itself is null.
///
/// # Safety
/// `out` must be null or writable.
unsafe fn clear<T>(out: *mut *mut T) -> bool {
    if out.is_null() {
        return false;
    }
    // SAFETY: non-null and writable (contract).
    unsafe { out.write(ptr::null_mut()) };
    true
}

/// Moves `value` to a fresh heap block and stores its handle in `*out`;
/// an allocation failure is a code, not an abort as in `Box::new`.
///
/// # Safety
/// `out` must be non-null and writable.
unsafe fn hand_out<T>(value: T, out: *mut *mut T) -> FlexloopStatus {
    // SAFETY: T is a non-zero-sized struct here, so the layout is not empty.
    let p = unsafe { alloc(Layout::new::<T>()) }.cast::<T>();
    if p.is_null() {
        return FLEXLOOP_ERR_OUT_OF_MEMORY;
    }
    // SAFETY: p is non-null, aligned and sized for T by `alloc`; out is
    // writable (contract).
    unsafe {
        p.write(value);
        out.write(p);
    }
    FLEXLOOP_OK
}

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

/// Bytes a controller needs in caller memory.
#[unsafe(no_mangle)]
pub extern "C" fn flexloop_controller_size() -> usize {
    size_of::<FlexloopController>()
}

/// Alignment, in bytes, a controller needs in caller memory.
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
        let ctrl = match unsafe { build(params) } {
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
    guarded(|| {
        // SAFETY: out is null or writable (contract).
        if !unsafe { clear(out) } {
            return FLEXLOOP_ERR_NULL_POINTER;
        }
        // SAFETY: params is null or a parameter block (contract).
        let ctrl = match unsafe { build(params) } {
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
/// measurement `*m`; writes the command to `*out`. Allocates nothing and
/// does constant work. A non-finite `t` or measurement is not an error: the
/// command holds the last good torque and carries a flag.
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

/// One step that holds the joints at `q_hold` (rad) instead of following
/// the trajectory: stage I's law on a stationary reference, what a drive
/// runs after it stopped the arm (a fault, a safe mode) and wants to keep
/// it there. The same guarantees as `flexloop_controller_step`; a
/// non-finite `q_hold` is flagged like a non-finite measurement.
///
/// # Safety
/// `ctrl` must be a live handle; `q_hold` must point to 3 doubles, `m` and
/// `out` be valid for reading and writing one struct each (or null,
/// refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_controller_hold(
    ctrl: *mut FlexloopController,
    q_hold: *const [f64; 3],
    m: *const FlexloopMeasurement,
    out: *mut FlexloopCommand,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid and unaliased (contract).
        let (Some(c), Some(q_hold), Some(m), Some(out)) = (
            unsafe { ctrl.as_mut() },
            unsafe { q_hold.as_ref() },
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

/// Creates the emulated arm of the paper's cases (Table 1, hub 3 at the
/// joint rate, NE = 2) at q = 0 at rest, integrating `period` seconds per
/// step; stores its handle in `*out` (null on error).
///
/// # Safety
/// `out` must be a writable handle slot.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_create(
    period: f64,
    out: *mut *mut FlexloopPlant,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: out is null or writable (contract).
        if !unsafe { clear(out) } {
            return FLEXLOOP_ERR_NULL_POINTER;
        }
        let cfg = PlantConfig {
            period,
            substeps: None,
        };
        let plant = match Arm::new(PaperCase::arm(), cfg) {
            Ok(p) => p,
            Err(e) => return plant_status(e),
        };
        // SAFETY: out is non-null (cleared above) and writable (contract).
        unsafe { hand_out(FlexloopPlant { plant }, out) }
    })
}

/// Frees a plant. Null is ignored.
///
/// # Safety
/// `plant` must be null or a live plant handle, not used again afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_destroy(plant: *mut FlexloopPlant) {
    if plant.is_null() {
        return;
    }
    // SAFETY: a live handle from `hand_out` with this layout (contract).
    unsafe {
        ptr::drop_in_place(plant);
        dealloc(plant.cast(), Layout::new::<FlexloopPlant>());
    }
}

/// Puts the arm at rest at joint angles `q` (rad), its links at their
/// static deflection.
///
/// # Safety
/// `plant` must be a live plant handle and `q` point to 3 doubles (or
/// null, refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_rest_at(
    plant: *mut FlexloopPlant,
    q: *const [f64; 3],
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(p), Some(q)) = (unsafe { plant.as_mut() }, unsafe { q.as_ref() }) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        if q.iter().any(|v| !v.is_finite()) {
            return FLEXLOOP_ERR_NON_FINITE_ARGUMENT;
        }
        match p.plant.rest_at(&(*q).into()) {
            Ok(()) => FLEXLOOP_OK,
            Err(e) => plant_status(e),
        }
    })
}

/// Advances the arm one period with `torque` (N m) held. Allocates
/// nothing. On error the state is unchanged.
///
/// # Safety
/// `plant` must be a live plant handle and `torque` point to 3 doubles (or
/// null, refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_step(
    plant: *mut FlexloopPlant,
    torque: *const [f64; 3],
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(p), Some(torque)) = (unsafe { plant.as_mut() }, unsafe { torque.as_ref() })
        else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        match p.plant.step(torque) {
            Ok(()) => FLEXLOOP_OK,
            Err(e) => plant_status(e),
        }
    })
}

/// Writes what the arm's sensors report now to `*out`.
///
/// # Safety
/// `plant` must be a live plant handle and `out` writable (or null,
/// refused).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_measure(
    plant: *const FlexloopPlant,
    out: *mut FlexloopMeasurement,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(p), Some(out)) = (unsafe { plant.as_ref() }, unsafe { out.as_mut() }) else {
            return FLEXLOOP_ERR_NULL_POINTER;
        };
        let m = p.plant.measurement();
        *out = FlexloopMeasurement {
            q: m.q,
            qd: m.qd,
            tip: m.tip,
            tip_vel: m.tip_vel,
        };
        FLEXLOOP_OK
    })
}

/// A static, NUL-terminated English description of a status code (never
/// null; an unknown code gets "unknown status code").
#[unsafe(no_mangle)]
pub extern "C" fn flexloop_error_message(status: FlexloopStatus) -> *const c_char {
    let s = match status {
        FLEXLOOP_OK => c"success",
        FLEXLOOP_ERR_NULL_POINTER => c"a required pointer was null",
        FLEXLOOP_ERR_PAPER_CASE => c"paper_case must be 1, 2 or 3",
        FLEXLOOP_ERR_BUFFER_TOO_SMALL => c"the memory is smaller than flexloop_controller_size()",
        FLEXLOOP_ERR_MISALIGNED => c"the memory is not aligned to flexloop_controller_align()",
        FLEXLOOP_ERR_OUT_OF_MEMORY => c"out of memory",
        FLEXLOOP_ERR_PERIOD => c"the period must be finite and positive",
        FLEXLOOP_ERR_TORQUE_LIMIT => c"every torque limit must be positive (INFINITY: none)",
        FLEXLOOP_ERR_SWITCH_TIME => c"the switch time must not be negative",
        FLEXLOOP_ERR_MODEL => c"invalid arm or model parameters",
        FLEXLOOP_ERR_TRAJECTORY => c"the trajectory is invalid or leaves the workspace",
        FLEXLOOP_ERR_GAIN => c"every gain must be finite and positive",
        FLEXLOOP_ERR_ROBUST => c"a robust compensator constant is out of range",
        FLEXLOOP_ERR_STATIC_DEFLECTION => {
            c"the computed model has no static equilibrium at the end point"
        }
        FLEXLOOP_ERR_NON_FINITE_TORQUE => c"a torque was not finite; the plant did not advance",
        FLEXLOOP_ERR_DIVERGED => c"the plant integration diverged; the plant did not advance",
        FLEXLOOP_ERR_NO_EQUILIBRIUM => c"the arm has no static equilibrium at those joint angles",
        FLEXLOOP_ERR_NON_FINITE_ARGUMENT => c"an argument was NaN or infinite",
        FLEXLOOP_ERR_REFERENCE => c"the reference cannot be evaluated at that time",
        FLEXLOOP_ERR_PANIC => c"internal error (caught panic); please report it",
        _ => c"unknown status code",
    };
    s.as_ptr()
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexloop_control::StepFlags;

    #[test]
    fn c_constants_equal_the_crates_values() {
        assert_eq!(FLEXLOOP_STAGE_TRACKING, Stage::Tracking as u32);
        assert_eq!(FLEXLOOP_STAGE_IMPEDANCE, Stage::Impedance as u32);
        assert_eq!(FLEXLOOP_FLAG_NON_FINITE_INPUT, StepFlags::NON_FINITE_INPUT);
        assert_eq!(FLEXLOOP_FLAG_MODEL_FAILED, StepFlags::MODEL_FAILED);
        assert_eq!(FLEXLOOP_FLAG_TORQUE_LIMITED, StepFlags::TORQUE_LIMITED);
        assert_eq!(FLEXLOOP_FLAG_REFERENCE_FAILED, StepFlags::REFERENCE_FAILED);
        assert_eq!(FLEXLOOP_D, FLEXLOOP_N + 3);
        assert_eq!(FLEXLOOP_N, 8 * FLEXLOOP_NE);
    }

    #[test]
    fn every_status_has_its_own_message() {
        let unknown = flexloop_error_message(-1);
        let mut seen = std::collections::HashSet::new();
        for code in FLEXLOOP_OK..=FLEXLOOP_ERR_PANIC {
            let p = flexloop_error_message(code);
            assert_ne!(p, unknown, "code {code} has no message");
            // SAFETY: the function returns static NUL-terminated strings.
            let s = unsafe { core::ffi::CStr::from_ptr(p) };
            assert!(seen.insert(s.to_owned()), "code {code} repeats a message");
        }
        assert_eq!(flexloop_error_message(FLEXLOOP_ERR_PANIC + 1), unknown);
    }
}
