/*
 * source_host3.c -- source_host.c for FMI 3.0: two of our FMI 3 FMUs compiled from their sources into one
 * executable, plant_c and controller_c built with -DFMI3_FUNCTION_PREFIX=plant_c_ and controller_c_
 * (fmi3Functions.h then names every function plant_c_fmi3...), called here by their prefixed names in
 * the closed loop of source_host.c.  Used by tests/test_fmi3.py, which compares the rows with the FMI 2
 * loop through fmpy on the FMI 2 binaries.
 *
 *   source_host3 PLANT_TOKEN CONTROLLER_TOKEN STEPS H REFERENCE
 *
 * At t = k H, k = 0..STEPS-1: the controller's inputs from the plant's outputs, its torque into the plant,
 * a row "t hub_angle hub_rate torque" (C99 hex floats), then both fmi3DoStep(t, H).  Exit status 0, 1 on
 * an FMI error, 2 on bad usage.
 */
#include <stdio.h>
#include <stdlib.h>

#include "fmi3PlatformTypes.h"
#include "fmi3FunctionTypes.h"

/* the prefixed entry points (declared from the standard's function types) */
#define DECLARE(prefix)                                                                 \
    extern fmi3InstantiateCoSimulationTYPE prefix##fmi3InstantiateCoSimulation;         \
    extern fmi3FreeInstanceTYPE prefix##fmi3FreeInstance;                               \
    extern fmi3EnterInitializationModeTYPE prefix##fmi3EnterInitializationMode;         \
    extern fmi3ExitInitializationModeTYPE prefix##fmi3ExitInitializationMode;           \
    extern fmi3GetFloat64TYPE prefix##fmi3GetFloat64;                                   \
    extern fmi3SetFloat64TYPE prefix##fmi3SetFloat64;                                   \
    extern fmi3DoStepTYPE prefix##fmi3DoStep;                                           \
    extern fmi3TerminateTYPE prefix##fmi3Terminate;                                     \
    extern fmi3GetVersionTYPE prefix##fmi3GetVersion;
DECLARE(plant_c_)
DECLARE(controller_c_)

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    fprintf(stderr, "[%s %d %s] %s\n", (const char *)env, (int)status, category, message);
}

#define CHECK(call)                                                                     \
    do {                                                                                \
        if ((call) != fmi3OK) {                                                         \
            fprintf(stderr, "source_host3: %s failed\n", #call);                       \
            return 1;                                                                   \
        }                                                                               \
    } while (0)

/* one fmi3DoStep that must complete the whole step */
#define STEP(fn, instance, t, h)                                                        \
    do {                                                                                \
        fmi3Boolean event, terminate, early;                                            \
        fmi3Float64 last;                                                               \
        CHECK(fn(instance, t, h, fmi3True, &event, &terminate, &early, &last));         \
        if (event || terminate || early || last != (t) + (h)) {                         \
            fprintf(stderr, "source_host3: %s did not complete the step\n", #fn);      \
            return 1;                                                                   \
        }                                                                               \
    } while (0)

int main(int argc, char **argv)
{
    const fmi3ValueReference plant_out[2] = {1, 2}, plant_in[1] = {0};     /* hub_angle, hub_rate; torque */
    const fmi3ValueReference ctrl_in[3] = {0, 1, 2}, ctrl_out[1] = {3};   /* reference, hub_angle, hub_rate; torque */
    fmi3Instance plant, ctrl;
    long steps, k;
    double h, reference;

    if (argc != 6) {
        fprintf(stderr, "usage: source_host3 PLANT_TOKEN CONTROLLER_TOKEN STEPS H REFERENCE\n");
        return 2;
    }
    steps = strtol(argv[3], NULL, 10);
    h = strtod(argv[4], NULL);
    reference = strtod(argv[5], NULL);
    printf("check versions %s %s\n", plant_c_fmi3GetVersion(), controller_c_fmi3GetVersion());
    plant = plant_c_fmi3InstantiateCoSimulation("plant", argv[1], NULL, fmi3False, fmi3False, fmi3False, fmi3False,
                                                NULL, 0, (fmi3InstanceEnvironment) "plant", logger, NULL);
    ctrl = controller_c_fmi3InstantiateCoSimulation("controller", argv[2], NULL, fmi3False, fmi3False, fmi3False,
                                                    fmi3False, NULL, 0, (fmi3InstanceEnvironment) "controller",
                                                    logger, NULL);
    if (plant == NULL || ctrl == NULL) {
        fprintf(stderr, "source_host3: instantiate failed\n");
        return 1;
    }
    CHECK(plant_c_fmi3EnterInitializationMode(plant, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(controller_c_fmi3EnterInitializationMode(ctrl, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(plant_c_fmi3ExitInitializationMode(plant));
    CHECK(controller_c_fmi3ExitInitializationMode(ctrl));
    for (k = 0; k < steps; k++) {
        const double t = (double)k * h;
        double y[2], u[3], torque;
        CHECK(plant_c_fmi3GetFloat64(plant, plant_out, 2, y, 2));
        u[0] = reference;
        u[1] = y[0];
        u[2] = y[1];
        CHECK(controller_c_fmi3SetFloat64(ctrl, ctrl_in, 3, u, 3));
        CHECK(controller_c_fmi3GetFloat64(ctrl, ctrl_out, 1, &torque, 1));
        CHECK(plant_c_fmi3SetFloat64(plant, plant_in, 1, &torque, 1));
        printf("%a %a %a %a\n", t, y[0], y[1], torque);
        STEP(plant_c_fmi3DoStep, plant, t, h);
        STEP(controller_c_fmi3DoStep, ctrl, t, h);
    }
    CHECK(plant_c_fmi3Terminate(plant));
    CHECK(controller_c_fmi3Terminate(ctrl));
    plant_c_fmi3FreeInstance(plant);
    controller_c_fmi3FreeInstance(ctrl);
    return 0;
}
