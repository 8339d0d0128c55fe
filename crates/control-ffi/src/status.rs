//! What each status code means, in English (the last functions of the header).

use super::*;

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
        FLEXLOOP_ERR_PERIOD => c"the period must be finite and positive (a plant: 1 us to 1 s)",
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
