//! The plant emulator's C functions, for C test and bench rigs.

use super::*;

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
/// cbindgen:ptrs-as-arrays=[[q; 3]]
// `*const f64` for `const double q[3]` in C: see flexloop_controller_hold.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_rest_at(
    plant: *mut FlexloopPlant,
    q: *const f64,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(p), Some(q)) = (unsafe { plant.as_mut() }, unsafe {
            q.cast::<[f64; 3]>().as_ref()
        }) else {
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
/// cbindgen:ptrs-as-arrays=[[torque; 3]]
// `*const f64` for `const double torque[3]` in C: see flexloop_controller_hold.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn flexloop_plant_step(
    plant: *mut FlexloopPlant,
    torque: *const f64,
) -> FlexloopStatus {
    guarded(|| {
        // SAFETY: each pointer is null or valid (contract).
        let (Some(p), Some(torque)) = (unsafe { plant.as_mut() }, unsafe {
            torque.cast::<[f64; 3]>().as_ref()
        }) else {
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
