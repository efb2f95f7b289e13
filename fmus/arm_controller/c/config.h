/*
 * config.h -- model-specific configuration of the C arm controller FMU `arm_controller_c`.
 *
 * The centralised sliding-mode controller of fmus/arm_controller (the Python twin:
 * smsi_arm_controller_fmu.py). The shared layers (fmus/c/fmu_model.c, fmi2_layer.c or fmi3_layer.c)
 * include this file for MODEL_IDENTIFIER, MODEL_GUID and ModelData; the law is arm_smc.c, the FMI side
 * (sampling, get/set) model.c. vr.h and guid.h are generated at build time from fmus/arm_controller/interface.py.
 */
#ifndef ARM_CONTROLLER_C_CONFIG_H
#define ARM_CONTROLLER_C_CONFIG_H

#include "guid.h"
#include "vr.h"
#include "arm_smc.h"

#define MODEL_IDENTIFIER arm_controller_c
#define MODEL_IDENTIFIER_STRING "arm_controller_c"

/* fmu_variables.c: this model sets last_k after the table's start values and notes new inputs */
#define HAS_MODEL_SET_START_VALUES
#define HAS_MODEL_ON_SET

typedef struct {
    double v[N_VARIABLES];      /* every Real input and parameter, by value reference (outputs unused) */
    int law_code;               /* the law choice (its item code) */
    int inputs_set;             /* an input was set since the last fmi2DoStep (or since instantiation) */

    ArmLaw law;                 /* designed in fmi2ExitInitializationMode */
    int built;

    /* sampling: t_k = t0 + k T, k(t) = floor((t - t0) / T + 1e-9) (fmus/controller/laws.py sample_index) */
    double last_k;              /* index of the last sample latched, -1 before any */
    double held[4];             /* torque1, torque2, sigma1, sigma2 of the last sample */
    double given[4];            /* what each output's last read gave (what reads give after a failure) */
} ModelData;

#endif /* ARM_CONTROLLER_C_CONFIG_H */
