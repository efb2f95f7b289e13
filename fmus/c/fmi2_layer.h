/*
 * fmi2_layer.h -- generic FMI 2.0 co-simulation layer shared by the C model FMUs of this project.
 *
 * fmi2_layer.c implements every fmi2* function of the FMI 2.0 co-simulation interface once: instance
 * life cycle, the state machine, argument checks and logging.  A model provides config.h (the
 * MODEL_GUID string and a ModelData struct); the model_* functions declared below are the contract
 * between any FMI layer and the model: model.c writes model_exit_initialization and model_do_step,
 * fmu_variables.c provides the others from the generated variable table unless config.h says the model
 * brings its own (fmu_variables.h, docs/c-layer.md).  The layer never looks inside ModelData.  It lives once in fmus/c/ and is shipped unchanged
 * into every C FMU's sources/ by fmus/c_fmu.py (the Modelica Reference-FMUs layout).
 */
#ifndef FMI2_LAYER_H
#define FMI2_LAYER_H

#include <stddef.h>
#include "fmi2Functions.h"
#include "config.h"

/* instance states (bit masks, so that the allowed states of a call are a mask) */
typedef enum {
    FMU_INSTANTIATED = 1 << 0,
    FMU_INITIALIZATION_MODE = 1 << 1,
    FMU_STEP_COMPLETE = 1 << 2,
    FMU_TERMINATED = 1 << 3,
    FMU_ERROR = 1 << 4,
    FMU_FATAL = 1 << 5
} FmuState;

/* log categories, in the order of <LogCategories> in modelDescription.xml */
typedef enum {
    LOG_EVENTS = 0,          /* "logEvents": life-cycle events and model set-up */
    LOG_STATUS_WARNING = 1,  /* "logStatusWarning" */
    LOG_STATUS_ERROR = 2,    /* "logStatusError": always reported */
    LOG_N_CATEGORIES = 3
} LogCategory;

#define FMU_MESSAGE_SIZE 1024

/* a block the model allocated through fmu_alloc: linked into its instance, so fmi2Reset and
   fmi2FreeInstance release every block (through the host's freeMemory callback) */
typedef struct FmuBlock {
    struct FmuBlock *next, *prev;
    double align; /* the payload follows, aligned for any scalar */
} FmuBlock;

typedef struct ModelInstance {
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocate_memory;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment environment;
    fmi2Boolean logging_on;
    int log_category_on[LOG_N_CATEGORIES];
    FmuState state;
    double start_time;
    double time;
    int failed;                          /* the instance failed (fmu_fail, or a failed model call):
                                            every later fmi2DoStep is refused */
    char first_error[FMU_MESSAGE_SIZE];  /* the error that failed the instance (quoted by fmi2DoStep) */
    char call_error[FMU_MESSAGE_SIZE];   /* the first error logged during the current model call */
    FmuBlock blocks;                     /* list head of the model's fmu_alloc blocks */
    ModelData data;
} ModelInstance;

/* ---- provided by the layer, for use in model.c ---- */

/* Report through the logger callback (printf-style).  Errors are always reported; other messages only
   if logging is on for the category. */
void fmu_log(ModelInstance *comp, fmi2Status status, LogCategory category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Log an error that makes the instance unusable (e.g. an output that would be non-finite, found by a
   fmi2Get call): the message is recorded as the instance's first error and every later fmi2DoStep is
   refused, quoting it.  (Errors returned by model_exit_initialization and model_do_step do the same
   through the layer; use plain fmu_log for them.) */
void fmu_fail(ModelInstance *comp, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* non-zero while parameters (causality parameter, variability fixed) may be set:
   after fmi2Instantiate and before fmi2ExitInitializationMode */
int fmu_parameters_settable(const ModelInstance *comp);

/* non-zero in initialization mode (between fmi2EnterInitializationMode and fmi2ExitInitializationMode) */
int fmu_initializing(const ModelInstance *comp);

/* Memory owned by the instance, through the host's allocateMemory/freeMemory callbacks: zeroed, freed
   by fmu_free or, at the latest, by fmi2Reset (before model_set_start_values) and fmi2FreeInstance, so a
   model never leaks and never needs a clean-up function.  fmu_alloc returns NULL when out of memory;
   fmu_free(comp, NULL) does nothing. */
void *fmu_alloc(ModelInstance *comp, size_t size);
void fmu_free(ModelInstance *comp, void *p);

/* A copy of `s` in fmu_alloc memory (NULL when out of memory). */
char *fmu_strdup(ModelInstance *comp, const char *s);

/* ---- the variable access rules every model shares (its model_get_* and model_set_* use these) ---- */

/* Log and return fmi2Error: "unknown <type> value reference <vr>" (type "Real", "Integer", ...). */
fmi2Status fmu_unknown_vr(ModelInstance *comp, const char *type, fmi2ValueReference vr);

/* fmi2OK while parameters may be set (fmu_parameters_settable); otherwise log and return fmi2Error:
   "parameter 'NAME' is fixed: it can only be set before fmi2ExitInitializationMode". */
fmi2Status fmu_check_settable(ModelInstance *comp, const char *name);

/* Set the String parameter NAME: *slot becomes a copy of value in fmu_alloc memory (the previous copy
   freed).  fmi2Error, naming the parameter, when it is fixed by now, when value is NULL or when out of
   memory; *slot is then unchanged. */
fmi2Status fmu_set_string_parameter(ModelInstance *comp, const char *name, char **slot, fmi2String value);

/* ---- the model: model.c (model_exit_initialization, model_do_step) and fmu_variables.c (the rest,
        unless config.h defines HAS_MODEL_<NAME>) ---- */

/* set every variable to its start value (called by fmi2Instantiate and fmi2Reset) */
void model_set_start_values(ModelInstance *comp);

/* check the parameters, build the model, set the initial state (fmi2ExitInitializationMode) */
fmi2Status model_exit_initialization(ModelInstance *comp);

/* advance from comp->time by h > 0; must not change the state when it returns an error */
fmi2Status model_do_step(ModelInstance *comp, double h);

fmi2Status model_get_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real *value);
fmi2Status model_set_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real value);
fmi2Status model_get_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer *value);
fmi2Status model_set_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer value);
fmi2Status model_get_boolean(ModelInstance *comp, fmi2ValueReference vr, fmi2Boolean *value);
fmi2Status model_set_boolean(ModelInstance *comp, fmi2ValueReference vr, fmi2Boolean value);
/* the returned string must stay valid until the next call on this instance */
fmi2Status model_get_string(ModelInstance *comp, fmi2ValueReference vr, fmi2String *value);
fmi2Status model_set_string(ModelInstance *comp, fmi2ValueReference vr, fmi2String value);

#endif /* FMI2_LAYER_H */
