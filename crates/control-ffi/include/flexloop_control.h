/*
 * flexloop_control.h: C ABI of flexloop-control, the two-stage robust
 * controller of Theodore and Ghosal for the flexible elbow arm.
 *
 * Link against libflexloop_control_ffi.a (cargo build -p
 * flexloop-control-ffi --release) and, on Linux, -lpthread -ldl -lm -lrt
 * -lutil -lgcc_s -lc.
 *
 * Element count: this ABI exposes NE = 2 elements per flexible link (the
 * paper's and the scenarios' default), so a measurement has
 * FLEXLOOP_D = 19 generalized coordinates.
 *
 * Contract: every function returns FLEXLOOP_OK (0) or an FLEXLOOP_ERR_*
 * code (flexloop_error_message names it), except where noted. No panic
 * unwinds into C. flexloop_controller_step allocates nothing, locks
 * nothing, reads no clock and does constant work; a non-finite input there
 * is answered with the last good torque and a flag, not an error.
 * flexloop_controller_init builds a controller in caller memory with no
 * allocation at all. Handles are not thread-safe: one thread at a time.
 *
 * Written by hand; crates/control-ffi/tests/header.rs fails if it and
 * src/lib.rs disagree on any function, struct, type or constant.
 */
#ifndef FLEXLOOP_CONTROL_H
#define FLEXLOOP_CONTROL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Elements per flexible link. */
#define FLEXLOOP_NE 2
/* Generalized coordinates: 3 joint angles, then 16 flexible coordinates. */
#define FLEXLOOP_D 19

/* Status codes. */
typedef int32_t FlexloopStatus;
#define FLEXLOOP_OK 0
#define FLEXLOOP_ERR_NULL_POINTER 1
#define FLEXLOOP_ERR_PAPER_CASE 2            /* paper_case not 1, 2 or 3 */
#define FLEXLOOP_ERR_BUFFER_TOO_SMALL 3      /* len < flexloop_controller_size() */
#define FLEXLOOP_ERR_MISALIGNED 4            /* mem not aligned to flexloop_controller_align() */
#define FLEXLOOP_ERR_OUT_OF_MEMORY 5
#define FLEXLOOP_ERR_PERIOD 6                /* not finite and positive */
#define FLEXLOOP_ERR_TORQUE_LIMIT 7          /* a limit not positive */
#define FLEXLOOP_ERR_SWITCH_TIME 8           /* negative */
#define FLEXLOOP_ERR_MODEL 9                 /* arm or model parameters */
#define FLEXLOOP_ERR_TRAJECTORY 10
#define FLEXLOOP_ERR_GAIN 11
#define FLEXLOOP_ERR_ROBUST 12
#define FLEXLOOP_ERR_STATIC_DEFLECTION 13
#define FLEXLOOP_ERR_NON_FINITE_TORQUE 14    /* plant: did not advance */
#define FLEXLOOP_ERR_DIVERGED 15             /* plant: did not advance */
#define FLEXLOOP_ERR_NO_EQUILIBRIUM 16       /* plant: rest_at failed */
#define FLEXLOOP_ERR_NON_FINITE_ARGUMENT 17
#define FLEXLOOP_ERR_REFERENCE 18
#define FLEXLOOP_ERR_PANIC 19                /* internal error: a bug */

/* FlexloopCommand.stage */
#define FLEXLOOP_STAGE_TRACKING 1            /* stage I: joint inversion */
#define FLEXLOOP_STAGE_IMPEDANCE 2           /* stage II: end-point impedance */

/* FlexloopCommand.flags (bitwise or) */
#define FLEXLOOP_FLAG_NON_FINITE_INPUT 1     /* last good torque held */
#define FLEXLOOP_FLAG_MODEL_FAILED 2         /* last good torque held */
#define FLEXLOOP_FLAG_TORQUE_LIMITED 4       /* a torque was clamped */
#define FLEXLOOP_FLAG_REFERENCE_FAILED 8     /* last good torque held */

/* What the caller chooses of the controller. */
typedef struct FlexloopControllerParams {
    /* 1: exact model; 2: masses -25 %, no compensator;
     * 3: masses -25 %, stiffness +25 %, robust compensator. */
    uint32_t paper_case;
    /* Control period, s. */
    double period;
    /* |torque_i| <= torque_limit[i], N m; INFINITY for none. */
    double torque_limit[3];
    /* Switch to stage II at this time, s; NAN: the trajectory's end (1 s);
     * INFINITY: stay in stage I. */
    double switch_time;
} FlexloopControllerParams;

/* The arm's measured state. */
typedef struct FlexloopMeasurement {
    /* Joint angles q1..q3 (rad), then flexible coordinates (link 2's
     * nodes, then link 3's: v, v', w, w'). */
    double q[FLEXLOOP_D];
    /* Their rates. */
    double qd[FLEXLOOP_D];
    /* End-point position, m. */
    double tip[3];
    /* End-point velocity, m/s. */
    double tip_vel[3];
} FlexloopMeasurement;

/* What one control step returns. */
typedef struct FlexloopCommand {
    double torque[3];     /* joint torques, N m; always finite */
    double delta_u[3];    /* robust compensator's Delta u, rad/s^2 */
    double phi;           /* robust compensator's Phi, rad/s^2 */
    uint32_t stage;       /* FLEXLOOP_STAGE_* */
    uint32_t flags;       /* FLEXLOOP_FLAG_* */
} FlexloopCommand;

/* The desired motion at one time. */
typedef struct FlexloopReference {
    double q[3];          /* rad */
    double qd[3];         /* rad/s */
    double qdd[3];        /* rad/s^2 */
    double tip[3];        /* m */
    double tip_vel[3];    /* m/s */
} FlexloopReference;

/* Opaque handles. */
typedef struct FlexloopController FlexloopController;
typedef struct FlexloopPlant FlexloopPlant;

/* Paper case 3, 1 kHz, no torque limits, switch at the trajectory's end. */
FlexloopControllerParams flexloop_controller_params_default(void);

/* Bytes and alignment a controller needs in caller memory. */
size_t flexloop_controller_size(void);
size_t flexloop_controller_align(void);

/* Builds a controller in len bytes at mem (no allocation); *out = mem on
 * success, NULL on error. The memory stays the caller's. */
FlexloopStatus flexloop_controller_init(void *mem, size_t len, const FlexloopControllerParams *params, FlexloopController **out);

/* Allocates a controller (its only allocation); *out = NULL on error. */
FlexloopStatus flexloop_controller_create(const FlexloopControllerParams *params, FlexloopController **out);

/* Frees a created controller; ends one in caller memory. NULL is ignored. */
void flexloop_controller_destroy(FlexloopController *ctrl);

/* One control step at time t (s since the trajectory's start). */
FlexloopStatus flexloop_controller_step(FlexloopController *ctrl, double t, const FlexloopMeasurement *m, FlexloopCommand *out);

/* One step that holds the joints at q_hold (rad) instead of following the
 * trajectory (after the drive stopped the arm); guarantees as step. */
FlexloopStatus flexloop_controller_hold(FlexloopController *ctrl, const double q_hold[3], const FlexloopMeasurement *m, FlexloopCommand *out);

/* Forgets the held torque. */
FlexloopStatus flexloop_controller_reset(FlexloopController *ctrl);

/* The stage in force at time t (FLEXLOOP_STAGE_*). */
FlexloopStatus flexloop_controller_stage(const FlexloopController *ctrl, double t, uint32_t *stage);

/* The desired motion at time t; rest the arm at reference(0).q. */
FlexloopStatus flexloop_controller_reference(const FlexloopController *ctrl, double t, FlexloopReference *out);

/* The emulated arm of the paper's cases (Table 1, NE = 2) at q = 0 at rest,
 * advancing period seconds per step. */
FlexloopStatus flexloop_plant_create(double period, FlexloopPlant **out);
void flexloop_plant_destroy(FlexloopPlant *plant);
FlexloopStatus flexloop_plant_rest_at(FlexloopPlant *plant, const double q[3]);
FlexloopStatus flexloop_plant_step(FlexloopPlant *plant, const double torque[3]);
FlexloopStatus flexloop_plant_measure(const FlexloopPlant *plant, FlexloopMeasurement *out);

/* A static, NUL-terminated description of a status code; never NULL. */
const char *flexloop_error_message(FlexloopStatus status);

#ifdef __cplusplus
}
#endif

#endif /* FLEXLOOP_CONTROL_H */
