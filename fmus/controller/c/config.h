/*
 * config.h -- model-specific configuration of the C controller FMU `controller_c`.
 *
 * The sampled sliding-mode / PD controller of fmus/controller (the Python twin: smsi_controller_fmu.py).
 * The shared FMI 2.0 layer (fmus/c/fmi2_layer.c) includes this file for MODEL_IDENTIFIER, MODEL_GUID
 * and ModelData; the law's math is smc.c, the FMI side (sampling, get/set) model.c.
 *
 * vr.h and guid.h are generated at build time (fmus/c_fmu.py) from fmus/controller/interface.py: the
 * ValueReference enum (vr_<name>, the same numbers as the Python twin), the ControllerMode and
 * SlidingModeLaw items and the start values (START_<name>); variables.h, the table of every variable's
 * ModelData member (the parameters are p.<name>, fmus/c_fmu.py), read by the shared fmu_variables.c.
 */
#ifndef CONTROLLER_C_CONFIG_H
#define CONTROLLER_C_CONFIG_H

#include "guid.h"
#include "vr.h"
#include "smc.h"

#define MODEL_IDENTIFIER controller_c
#define MODEL_IDENTIFIER_STRING "controller_c"

/* model.c brings its own start values (last_k = -1) and notes each new input (fmu_variables.h) */
#define HAS_MODEL_SET_START_VALUES
#define HAS_MODEL_ON_SET

typedef struct {
    SmcParameters p;            /* parameters (causality parameter, variability fixed) */
    double reference, hub_angle, hub_rate;   /* inputs */
    int inputs_set;             /* an input was set since the last fmi2DoStep (or since instantiation) */

    SmcLaw law;                 /* designed in fmi2ExitInitializationMode */
    int built;

    /* sampling: t_k = t0 + k T, k(t) = floor((t - t0) / T + 1e-9) */
    double last_k;              /* index of the last sample latched, -1 before any */
    double held_torque, held_sigma;
    double given[2];            /* the last torque and sigma each read gave (what reads give after a failure) */
} ModelData;

#endif /* CONTROLLER_C_CONFIG_H */
