/*
 * Drive-side loop in C through flexloop_control.h: the "drive code" runs
 * the controller against the emulated arm (flexloop_plant_*), one period
 * per cycle, and prints what tests/c_program.rs compares with the same
 * loop in Rust.
 *
 * Usage: drive_loop PAPER_CASE CYCLES [f32]
 *   f32: both controllers step the single-precision law
 *   (flexloop_controller_f32_create, flexloop_controller_f32_init).
 * Output, one record a line:
 *   layout <sizeof params> <sizeof measurement> <sizeof command> <sizeof reference> <offsetof command.stage>
 *   refused <status> <message>          (a zero period, refused)
 *   step <k> <torque0> <torque1> <torque2> <stage> <flags>
 *   peak_tip_error <m>
 *   final_tip <x> <y> <z>
 * Exit status 0 on success; 1 with a message on stderr otherwise.
 */
#include <stdalign.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "flexloop_control.h"

/* Caller memory for the second controller: static, so the whole loop runs
 * on memory the drive owns and neither controller allocates in it. */
#define MEMORY_ALIGN 64
static alignas(MEMORY_ALIGN) unsigned char controller_memory[16384];

static int fail(const char *what, FlexloopStatus s) {
    fprintf(stderr, "drive_loop: %s: %s (%d)\n", what, flexloop_error_message(s), (int)s);
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 3 && !(argc == 4 && strcmp(argv[3], "f32") == 0)) {
        fprintf(stderr, "usage: drive_loop PAPER_CASE CYCLES [f32]\n");
        return 2;
    }
    const unsigned paper_case = (unsigned)strtoul(argv[1], NULL, 10);
    const long cycles = strtol(argv[2], NULL, 10);
    /* The same handle and calls for either law; only construction differs. */
    const int single = argc == 4;
    FlexloopStatus (*const create)(const FlexloopControllerParams *, FlexloopController **) =
        single ? flexloop_controller_f32_create : flexloop_controller_create;
    FlexloopStatus (*const init)(void *, size_t, const FlexloopControllerParams *,
                                 FlexloopController **) =
        single ? flexloop_controller_f32_init : flexloop_controller_init;

    printf("layout %zu %zu %zu %zu %zu\n", sizeof(FlexloopControllerParams),
           sizeof(FlexloopMeasurement), sizeof(FlexloopCommand), sizeof(FlexloopReference),
           offsetof(FlexloopCommand, stage));

    FlexloopControllerParams params = flexloop_controller_params_default();
    params.paper_case = paper_case;

    FlexloopControllerParams bad = params;
    bad.period = 0.0;
    FlexloopController *refused = NULL;
    FlexloopStatus s = create(&bad, &refused);
    printf("refused %d %s\n", (int)s, flexloop_error_message(s));
    if (refused != NULL) {
        fprintf(stderr, "drive_loop: a refused create left a handle\n");
        return 1;
    }

    FlexloopController *heap = NULL;
    s = create(&params, &heap);
    if (s != FLEXLOOP_OK) {
        return fail("create", s);
    }
    if (flexloop_controller_size() > sizeof controller_memory ||
        flexloop_controller_align() > MEMORY_ALIGN) {
        fprintf(stderr, "drive_loop: controller_memory is too small (%zu bytes needed)\n",
                flexloop_controller_size());
        return 1;
    }
    FlexloopController *own = NULL;
    s = init(controller_memory, sizeof controller_memory, &params, &own);
    if (s != FLEXLOOP_OK) {
        return fail("init", s);
    }

    FlexloopPlant *plant = NULL;
    s = flexloop_plant_create(params.period, &plant);
    if (s != FLEXLOOP_OK) {
        return fail("plant_create", s);
    }
    FlexloopReference ref;
    s = flexloop_controller_reference(heap, 0.0, &ref);
    if (s != FLEXLOOP_OK) {
        return fail("reference", s);
    }
    s = flexloop_plant_rest_at(plant, ref.q);
    if (s != FLEXLOOP_OK) {
        return fail("rest_at", s);
    }

    /* The cyclic task: measure, step, apply. */
    double peak = 0.0;
    FlexloopMeasurement m;
    for (long k = 0; k < cycles; k++) {
        const double t = (double)k * params.period;
        s = flexloop_plant_measure(plant, &m);
        if (s != FLEXLOOP_OK) {
            return fail("measure", s);
        }
        FlexloopCommand a, b;
        s = flexloop_controller_step(heap, t, &m, &a);
        if (s != FLEXLOOP_OK) {
            return fail("step", s);
        }
        s = flexloop_controller_step(own, t, &m, &b);
        if (s != FLEXLOOP_OK) {
            return fail("step (caller memory)", s);
        }
        if (memcmp(a.torque, b.torque, sizeof a.torque) != 0 || a.flags != b.flags) {
            fprintf(stderr, "drive_loop: the two controllers differ at k = %ld\n", k);
            return 1;
        }
        printf("step %ld %.17g %.17g %.17g %u %u\n", k, a.torque[0], a.torque[1], a.torque[2],
               (unsigned)a.stage, (unsigned)a.flags);
        s = flexloop_controller_reference(heap, t, &ref);
        if (s != FLEXLOOP_OK) {
            return fail("reference", s);
        }
        for (int i = 0; i < 3; i++) {
            double e = m.tip[i] - ref.tip[i];
            e = e < 0.0 ? -e : e;
            if (e > peak) {
                peak = e;
            }
        }
        s = flexloop_plant_step(plant, a.torque);
        if (s != FLEXLOOP_OK) {
            return fail("plant_step", s);
        }
    }
    s = flexloop_plant_measure(plant, &m);
    if (s != FLEXLOOP_OK) {
        return fail("measure", s);
    }
    printf("peak_tip_error %.17g\n", peak);
    printf("final_tip %.17g %.17g %.17g\n", m.tip[0], m.tip[1], m.tip[2]);

    flexloop_plant_destroy(plant);
    flexloop_controller_destroy(own);
    flexloop_controller_destroy(heap);
    return 0;
}
