/*
 * source_host.c -- two of our FMUs compiled from their sources into one executable (FMI 2.0.4 section
 * 2.1, source FMUs): plant_c and controller_c, built with -DFMI2_FUNCTION_PREFIX=plant_c_ and
 * controller_c_, called here by their prefixed names in a closed loop.  Used by
 * tests/test_native_host.py, which compares the rows with the same loop through fmpy on the binaries.
 *
 *   source_host PLANT_GUID CONTROLLER_GUID STEPS H REFERENCE
 *
 * At t = k H, k = 0..STEPS-1: the controller's inputs from the plant's outputs, its torque into the plant,
 * a row "t hub_angle hub_rate torque" (C99 hex floats), then both doStep(t, H).  Exit status 0, 1 on an
 * FMI error, 2 on bad usage.
 */
#include <stdio.h>
#include <stdlib.h>

#include "fmi2TypesPlatform.h"
#include "fmi2FunctionTypes.h"

/* the prefixed entry points (declared from the standard's function types) */
#define DECLARE(prefix)                                                                 \
    extern fmi2InstantiateTYPE prefix##fmi2Instantiate;                                 \
    extern fmi2FreeInstanceTYPE prefix##fmi2FreeInstance;                               \
    extern fmi2SetupExperimentTYPE prefix##fmi2SetupExperiment;                         \
    extern fmi2EnterInitializationModeTYPE prefix##fmi2EnterInitializationMode;         \
    extern fmi2ExitInitializationModeTYPE prefix##fmi2ExitInitializationMode;           \
    extern fmi2GetRealTYPE prefix##fmi2GetReal;                                         \
    extern fmi2SetRealTYPE prefix##fmi2SetReal;                                         \
    extern fmi2DoStepTYPE prefix##fmi2DoStep;                                           \
    extern fmi2TerminateTYPE prefix##fmi2Terminate;                                     \
    extern fmi2GetVersionTYPE prefix##fmi2GetVersion;
DECLARE(plant_c_)
DECLARE(controller_c_)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name, (int)status, category, message);
}

#define CHECK(call)                                                                     \
    do {                                                                                \
        if ((call) != fmi2OK) {                                                         \
            fprintf(stderr, "source_host: %s failed\n", #call);                        \
            return 1;                                                                   \
        }                                                                               \
    } while (0)

int main(int argc, char **argv)
{
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    const fmi2ValueReference plant_out[2] = {1, 2}, plant_in[1] = {0};     /* hub_angle, hub_rate; torque */
    const fmi2ValueReference ctrl_in[3] = {0, 1, 2}, ctrl_out[1] = {3};   /* reference, hub_angle, hub_rate; torque */
    fmi2Component plant, ctrl;
    long steps, k;
    double h, reference;

    if (argc != 6) {
        fprintf(stderr, "usage: source_host PLANT_GUID CONTROLLER_GUID STEPS H REFERENCE\n");
        return 2;
    }
    steps = strtol(argv[3], NULL, 10);
    h = strtod(argv[4], NULL);
    reference = strtod(argv[5], NULL);
    printf("check versions %s %s\n", plant_c_fmi2GetVersion(), controller_c_fmi2GetVersion());
    plant = plant_c_fmi2Instantiate("plant", fmi2CoSimulation, argv[1], NULL, &callbacks, fmi2False, fmi2False);
    ctrl = controller_c_fmi2Instantiate("controller", fmi2CoSimulation, argv[2], NULL, &callbacks, fmi2False,
                                        fmi2False);
    if (plant == NULL || ctrl == NULL) {
        fprintf(stderr, "source_host: instantiate failed\n");
        return 1;
    }
    CHECK(plant_c_fmi2SetupExperiment(plant, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(controller_c_fmi2SetupExperiment(ctrl, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(plant_c_fmi2EnterInitializationMode(plant));
    CHECK(controller_c_fmi2EnterInitializationMode(ctrl));
    CHECK(plant_c_fmi2ExitInitializationMode(plant));
    CHECK(controller_c_fmi2ExitInitializationMode(ctrl));
    for (k = 0; k < steps; k++) {
        const double t = (double)k * h;
        double y[2], u[3], torque;
        CHECK(plant_c_fmi2GetReal(plant, plant_out, 2, y));
        u[0] = reference;
        u[1] = y[0];
        u[2] = y[1];
        CHECK(controller_c_fmi2SetReal(ctrl, ctrl_in, 3, u));
        CHECK(controller_c_fmi2GetReal(ctrl, ctrl_out, 1, &torque));
        CHECK(plant_c_fmi2SetReal(plant, plant_in, 1, &torque));
        printf("%a %a %a %a\n", t, y[0], y[1], torque);
        CHECK(plant_c_fmi2DoStep(plant, t, h, fmi2True));
        CHECK(controller_c_fmi2DoStep(ctrl, t, h, fmi2True));
    }
    CHECK(plant_c_fmi2Terminate(plant));
    CHECK(controller_c_fmi2Terminate(ctrl));
    plant_c_fmi2FreeInstance(plant);
    controller_c_fmi2FreeInstance(ctrl);
    return 0;
}
