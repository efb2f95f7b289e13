/*
 * config.h -- model-specific configuration of the C command generator FMU `command_c`.
 *
 * The reference profiles of fmus/command (the Python twin: smsi_command_fmu.py).  The shared FMI 2.0
 * layer (fmus/c/fmi2_layer.c) includes this file for MODEL_IDENTIFIER, MODEL_GUID and ModelData; the
 * profiles are profile.c, the FMI side model.c.
 *
 * vr.h and guid.h are generated at build time (fmus/c_fmu.py) from fmus/command/interface.py.
 */
#ifndef COMMAND_C_CONFIG_H
#define COMMAND_C_CONFIG_H

#include "guid.h"
#include "vr.h"
#include "profile.h"

#define MODEL_IDENTIFIER command_c
#define MODEL_IDENTIFIER_STRING "command_c"

typedef struct {
    Profile p;         /* the parameters (p.n, p.times, p.values: the parsed table, once built) */
    char *table;       /* parameter 'table' (fmu_alloc; NULL reads as "") */
    double *times, *values;
    int built;         /* the profile was checked and its table parsed (fmi2ExitInitializationMode) */
    double given;      /* the last value a read gave (what reads give after a failure) */
} ModelData;

#endif /* COMMAND_C_CONFIG_H */
