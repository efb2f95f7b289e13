/*
 * config.h -- model-specific configuration of the C arm plant FMU `arm_c`.
 *
 * The planar two-link flexible arm of fmus/arm (the Python twin: smsi_arm_fmu.py). The shared layers
 * (fmus/c/fmu_model.c, fmi2_layer.c or fmi3_layer.c) include this file for MODEL_IDENTIFIER, MODEL_GUID
 * and ModelData; the math is arm_model.c, the FMI side model.c. vr.h and guid.h are generated at build
 * time from fmus/arm/interface.py.
 */
#ifndef ARM_C_CONFIG_H
#define ARM_C_CONFIG_H

#include "guid.h"
#include "vr.h"
#include "arm_model.h"

#define MODEL_IDENTIFIER arm_c
#define MODEL_IDENTIFIER_STRING "arm_c"

typedef struct {
    double v[N_VARIABLES];      /* every Real input and parameter, by value reference (outputs unused) */
    int n_modes[2];             /* n_modes1, n_modes2 */

    int built;                  /* fmi2ExitInitializationMode built the model */
    ArmModel model;
    ArmStepper stepper;
    double q[ARM_MAX_N], qd[ARM_MAX_N];   /* the state */
    double y[ARM_N_OUTPUTS];    /* the outputs of the state (model.py OUTPUT_NAMES order) */
} ModelData;

#endif /* ARM_C_CONFIG_H */
