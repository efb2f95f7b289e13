/*
 * config.h -- model-specific configuration of the C shaper FMU `shaper_c`.
 *
 * The input shaper of fmus/shaper (the Python twin: smsi_shaper_fmu.py): reference = shaper * command,
 * with the impulses designed in fmi2ExitInitializationMode from the same parameters.  The shared FMI
 * 2.0 layer (fmus/c/fmi2_layer.c) includes this file for MODEL_IDENTIFIER, MODEL_GUID and ModelData;
 * the design math is shaper_math.c, the online shaper shaper_online.c, the FMI side model.c.
 *
 * vr.h and guid.h are generated at build time (fmus/c_fmu.py) from fmus/shaper/interface.py: the
 * ValueReference enum (vr_<name>, the same numbers as the Python twin), the ShaperType items (the
 * registry's types, 'none' and 'impulses'), the start values (START_<name>) and MAX_MODES; variables.h,
 * the table of every variable's ModelData member, read by the shared fmu_variables.c.
 */
#ifndef SHAPER_C_CONFIG_H
#define SHAPER_C_CONFIG_H

#include "guid.h"
#include "vr.h"
#include "shaper_online.h"

#define MODEL_IDENTIFIER shaper_c
#define MODEL_IDENTIFIER_STRING "shaper_c"

/* model.c drops its preview shaper when a parameter changes (fmu_variables.h) */
#define HAS_MODEL_ON_SET

#if SHAPER_MAX_MODES != MAX_MODES
#error "shaper_math.h SHAPER_MAX_MODES differs from the declaration's MAX_MODES (fmus/shaper/interface.py)"
#endif

typedef struct {
    /* parameters (causality parameter, variability fixed) */
    int type;                            /* a ShaperType item code */
    int n_modes;
    char *impulses;                      /* fmu_alloc'd copy; NULL: the start value "" */
    double digitise_period, vtol, initial_command;
    double wn[SHAPER_MAX_MODES], zeta[SHAPER_MAX_MODES];

    /* input */
    double command;

    /* output: the last value of `reference` a read gave (0 before any), what reads give after a failure */
    double given;

    /* the shaper, designed in fmi2ExitInitializationMode */
    int built;
    OnlineShaper online;

    /* before that (initialization mode): the shaper of the parameters as they are now, for reading
       `reference`; designed on the first read, discarded when a parameter changes */
    int preview_valid;
    OnlineShaper preview;
} ModelData;

#endif /* SHAPER_C_CONFIG_H */
