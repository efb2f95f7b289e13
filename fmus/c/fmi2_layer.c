/*
 * fmi2_layer.c -- the FMI 2.0 co-simulation functions, written once for every C model of this project.
 *
 * The model supplies config.h (MODEL_GUID, ModelData) and model.c (model_* functions, see fmu_model.h).
 * This file holds no model knowledge: the FMI 2 signatures, argument checks and logger only; the
 * instance, its state machine and the life-cycle rules are fmu_model.c's, shared with fmi3_layer.c.
 *
 * Rules (fmu_model.c):
 *  - an error caused by the model (bad parameters in fmi2ExitInitializationMode, a non-finite state in
 *    fmi2DoStep, a non-finite output found by fmi2Get*: fmu_fail) returns fmi2Error and puts the instance
 *    into the error state: only fmi2Get*, fmi2Reset and fmi2FreeInstance are accepted afterwards, and every
 *    fmi2DoStep is refused with a message quoting the first error;
 *  - the model's memory (fmu_alloc) belongs to the instance and is released by fmi2Reset and
 *    fmi2FreeInstance;
 *  - a call in the wrong state, a bad argument or an unsupported optional function returns fmi2Error
 *    with a log message and leaves the state unchanged;
 *  - error and warning messages always reach the logger callback; other messages only when logging is on.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#include "fmi2_layer.h"

#define MASK_GET (FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE | FMU_TERMINATED | FMU_ERROR)
#define MASK_SET (FMU_INSTANTIATED | FMU_INITIALIZATION_MODE | FMU_STEP_COMPLETE)

/* ------------------------------------------------------------------------------------------------ */
/* logging and helpers                                                                              */
/* ------------------------------------------------------------------------------------------------ */

static void vlog_message(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, fmi2String instance_name,
                         fmi2Status status, const char *category, const char *message)
{
    char escaped[2 * FMU_MESSAGE_SIZE];
    size_t i, j = 0;

    if (logger == NULL) {
        return;
    }
    /* the logger's message argument is itself a format string: escape '%' */
    for (i = 0; message[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') {
            escaped[j++] = '%';
        }
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    logger(env, instance_name != NULL ? instance_name : "", status, category, escaped);
}

/* the instance's FmuLogMessage: to the fmi2CallbackLogger it was instantiated with */
static void log_message(const ModelInstance *comp, fmi2Status status, const char *category, const char *message)
{
    vlog_message((fmi2CallbackLogger)comp->logger, comp->environment, comp->instance_name, status, category,
                 message);
}


#define CHECK_ARRAYS(comp, function, vr, nvr, value)                                                   \
    do {                                                                                               \
        if ((nvr) > 0 && ((vr) == NULL || (value) == NULL)) {                                          \
            fmu_log((comp), fmi2Error, LOG_STATUS_ERROR, "%s: NULL value reference or value array.", \
                    (function));                                                                       \
            return fmi2Error;                                                                          \
        }                                                                                              \
    } while (0)

/* ------------------------------------------------------------------------------------------------ */
/* inquire platform and version, logging                                                           */
/* ------------------------------------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return fmu_set_debug_logging((ModelInstance *)c, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

/* ------------------------------------------------------------------------------------------------ */
/* creation and destruction                                                                        */
/* ------------------------------------------------------------------------------------------------ */

static void log_callback(const fmi2CallbackFunctions *functions, fmi2String instanceName, fmi2Status status,
                         const char *fmt, ...)
{
    char buf[FMU_MESSAGE_SIZE];
    va_list ap;

    if (functions == NULL || functions->logger == NULL) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    vlog_message(functions->logger, functions->componentEnvironment, instanceName, status,
                 fmu_category_name(LOG_STATUS_ERROR), buf);
}

static void *default_allocate(size_t n, size_t size)
{
    return calloc(n, size);
}

static void default_free(void *p)
{
    free(p);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    ModelInstance *comp;
    fmi2CallbackAllocateMemory allocate_memory;
    fmi2CallbackFreeMemory free_memory;

    (void)fmuResourceLocation; /* no resources */
    (void)visible;             /* no user interface */

    if (functions == NULL) {
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_callback(functions, "", fmi2Error, "fmi2Instantiate: missing instance name.");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        log_callback(functions, instanceName, fmi2Error,
                     "fmi2Instantiate: this FMU supports co-simulation (fmi2CoSimulation) only.");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_callback(functions, instanceName, fmi2Error,
                     "fmi2Instantiate: wrong GUID '%s', expected '%s'.", fmuGUID != NULL ? fmuGUID : "(null)",
                     MODEL_GUID);
        return NULL;
    }
    allocate_memory = functions->allocateMemory != NULL ? functions->allocateMemory : default_allocate;
    free_memory = functions->freeMemory != NULL ? functions->freeMemory : default_free;

    comp = fmu_new_instance("fmi2", instanceName, log_message, (void (*)(void))functions->logger,
                            functions->componentEnvironment, allocate_memory, free_memory, loggingOn);
    if (comp == NULL) {
        log_callback(functions, instanceName, fmi2Error, "fmi2Instantiate: out of memory.");
        return NULL;
    }
    fmu_log(comp, fmi2OK, LOG_EVENTS, "fmi2Instantiate: instance '%s' of %s created.", instanceName,
            MODEL_IDENTIFIER_STRING);
    return (fmi2Component)comp;
}

void fmi2FreeInstance(fmi2Component c)
{
    ModelInstance *comp = (ModelInstance *)c;

    if (comp == NULL) {
        return;
    }
    fmu_log(comp, fmi2OK, LOG_EVENTS, "fmi2FreeInstance");
    fmu_free_instance(comp);
}

/* ------------------------------------------------------------------------------------------------ */
/* initialization, termination, reset                                                              */
/* ------------------------------------------------------------------------------------------------ */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ModelInstance *comp = (ModelInstance *)c;

    (void)toleranceDefined; /* exact discretisation: no tolerance */
    (void)tolerance;
    if (!fmu_check_state(comp, "fmi2SetupExperiment", FMU_INSTANTIATED)) {
        return fmi2Error;
    }
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "fmi2SetupExperiment: bad startTime %g / stopTime %g.",
                startTime, stopTime);
        return fmi2Error;
    }
    comp->start_time = startTime;
    comp->time = startTime;
    fmu_log(comp, fmi2OK, LOG_EVENTS, "fmi2SetupExperiment: startTime = %g", startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return fmu_enter_initialization((ModelInstance *)c, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return fmu_exit_initialization((ModelInstance *)c, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return fmu_terminate((ModelInstance *)c, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c)
{
    return fmu_reset((ModelInstance *)c, "fmi2Reset");
}

/* ------------------------------------------------------------------------------------------------ */
/* getting and setting variable values                                                             */
/* ------------------------------------------------------------------------------------------------ */

#define GETTER(fname, ctype, model_fn)                                                                  \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[])         \
    {                                                                                                   \
        ModelInstance *comp = (ModelInstance *)c;                                                       \
        fmi2Status status = fmi2OK;                                                                     \
        size_t i;                                                                                       \
        if (!fmu_check_state(comp, #fname, MASK_GET)) {                                                     \
            return fmi2Error;                                                                           \
        }                                                                                               \
        CHECK_ARRAYS(comp, #fname, vr, nvr, value);                                                     \
        for (i = 0; i < nvr; i++) {                                                                     \
            fmi2Status s = model_fn(comp, vr[i], &value[i]);                                            \
            if (s > status) {                                                                           \
                status = s;                                                                             \
            }                                                                                           \
            if (status >= fmi2Error) {                                                                  \
                return status;                                                                          \
            }                                                                                           \
        }                                                                                               \
        return status;                                                                                  \
    }

#define SETTER(fname, ctype, model_fn)                                                                  \
    fmi2Status fname(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[])   \
    {                                                                                                   \
        ModelInstance *comp = (ModelInstance *)c;                                                       \
        fmi2Status status = fmi2OK;                                                                     \
        size_t i;                                                                                       \
        if (!fmu_check_state(comp, #fname, MASK_SET)) {                                                     \
            return fmi2Error;                                                                           \
        }                                                                                               \
        CHECK_ARRAYS(comp, #fname, vr, nvr, value);                                                     \
        for (i = 0; i < nvr; i++) {                                                                     \
            fmi2Status s = model_fn(comp, vr[i], value[i]);                                             \
            if (s > status) {                                                                           \
                status = s;                                                                             \
            }                                                                                           \
            if (status >= fmi2Error) {                                                                  \
                return status;                                                                          \
            }                                                                                           \
        }                                                                                               \
        return status;                                                                                  \
    }

GETTER(fmi2GetReal, fmi2Real, model_get_real)
GETTER(fmi2GetInteger, fmi2Integer, model_get_integer)
GETTER(fmi2GetBoolean, fmi2Boolean, model_get_boolean)
GETTER(fmi2GetString, fmi2String, model_get_string)
SETTER(fmi2SetReal, fmi2Real, model_set_real)
SETTER(fmi2SetInteger, fmi2Integer, model_set_integer)
SETTER(fmi2SetBoolean, fmi2Boolean, model_set_boolean)
SETTER(fmi2SetString, fmi2String, model_set_string)

/* ------------------------------------------------------------------------------------------------ */
/* FMU state and directional derivatives: not supported (canGetAndSetFMUstate="false")             */
/* ------------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return fmu_not_supported((ModelInstance *)c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return fmu_not_supported((ModelInstance *)c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return fmu_not_supported((ModelInstance *)c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return fmu_not_supported((ModelInstance *)c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return fmu_not_supported((ModelInstance *)c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetDirectionalDerivative");
}

/* ------------------------------------------------------------------------------------------------ */
/* co-simulation                                                                                    */
/* ------------------------------------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmu_not_supported((ModelInstance *)c, "fmi2SetRealInputDerivatives (canInterpolateInputs=\"false\")");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=\"0\")");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return fmu_do_step((ModelInstance *)c, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fmu_not_supported((ModelInstance *)c, "fmi2CancelStep (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetStatus (fmi2DoStep never returns fmi2Pending)");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ModelInstance *comp = (ModelInstance *)c;

    if (!fmu_check_state(comp, "fmi2GetRealStatus", MASK_GET)) {
        return fmi2Error;
    }
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = comp->time;
        return fmi2OK;
    }
    return fmu_not_supported(comp, "fmi2GetRealStatus (only fmi2LastSuccessfulTime)");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ModelInstance *comp = (ModelInstance *)c;

    if (!fmu_check_state(comp, "fmi2GetBooleanStatus", MASK_GET)) {
        return fmi2Error;
    }
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* the FMU never asks to stop the simulation */
        return fmi2OK;
    }
    return fmu_not_supported(comp, "fmi2GetBooleanStatus (only fmi2Terminated)");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fmu_not_supported((ModelInstance *)c, "fmi2GetStringStatus");
}
