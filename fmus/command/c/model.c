/*
 * model.c -- the FMI side of the C command generator `command_c`: start values, building the profile
 * from the parameters in fmi2ExitInitializationMode (the table text parsed in C), the output
 * command = offset + profile(t) at the FMU's current time (after a failure: the last value a read gave,
 * 0 before any, nothing computed), get/set by value reference.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"
#include "pyrepr.h"

void model_set_start_values(ModelInstance *comp)
{
    ModelData *m = &comp->data;

    memset(m, 0, sizeof *m);    /* the layer has released every fmu_alloc block before this */
    m->p.kind = START_profile;
    m->p.interpolation = START_interpolation;
    m->p.amplitude = START_amplitude;
    m->p.start_time = START_start_time;
    m->p.duration = START_duration;
    m->p.offset = START_offset;
    m->table = NULL;            /* START_table is "" */
    m->built = 0;
}

static void report_error(void *context, const char *message)
{
    fmu_log((ModelInstance *)context, fmi2Error, LOG_STATUS_ERROR, "%s", message);
}

static const char *table_text(const ModelData *m)
{
    return m->table != NULL ? m->table : START_table;
}

/* Check the parameters and parse the table into *p (its arrays from fmu_alloc, returned in *times and
   *values for the caller to keep or free).  Returns 0, or -1 after logging every problem. */
static int build_profile(ModelInstance *comp, Profile *p, double **times, double **values)
{
    ModelData *m = &comp->data;
    const char *text = table_text(m);
    int bad;

    *p = m->p;
    p->n = 0;
    p->times = p->values = NULL;
    *times = *values = NULL;
    bad = profile_check_choices(p, report_error, comp);
    if (bad == 0 && p->kind == CommandProfile_table) {
        const size_t cap = profile_table_capacity(text);
        char *scratch = (char *)fmu_alloc(comp, strlen(text) + 3);
        *times = (double *)fmu_alloc(comp, cap * sizeof(double));
        *values = (double *)fmu_alloc(comp, cap * sizeof(double));
        if (scratch == NULL || *times == NULL || *values == NULL) {
            fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "parameter 'table': out of memory");
            bad++;
        } else if (profile_parse_table(text, *times, *values, &p->n, scratch, report_error, comp) != 0) {
            bad++;
        }
        fmu_free(comp, scratch);
        p->times = *times;
        p->values = *values;
    }
    if (bad == 0) {
        bad += profile_check_values(p, report_error, comp);
    }
    if (bad != 0) {
        fmu_free(comp, *times);
        fmu_free(comp, *values);
        *times = *values = NULL;
        return -1;
    }
    return 0;
}

fmi2Status model_exit_initialization(ModelInstance *comp)
{
    ModelData *m = &comp->data;

    fmu_free(comp, m->times);
    fmu_free(comp, m->values);
    m->times = m->values = NULL;
    m->built = 0;
    if (build_profile(comp, &m->p, &m->times, &m->values) != 0) {
        return fmi2Error;
    }
    m->built = 1;
    fmu_log(comp, fmi2OK, LOG_EVENTS, "profile '%s' built (%u table points)", CommandProfile_name(m->p.kind),
            (unsigned)m->p.n);
    return fmi2OK;
}

fmi2Status model_do_step(ModelInstance *comp, double h)
{
    (void)h; /* a pure function of time: the layer advances the time */
    if (!comp->data.built) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "doStep: the profile is not built");
        return fmi2Error;
    }
    return fmi2OK;
}

static fmi2Status command(ModelInstance *comp, fmi2Real *value)
{
    ModelData *m = &comp->data;
    char v[PY_REPR_SIZE], when[PY_REPR_SIZE];

    if (comp->failed) {                  /* after a failure: the last value given, nothing computed */
        *value = m->given;
        return fmi2OK;
    }
    if (m->built) {
        *value = profile_value(&m->p, comp->time);
    } else if (fmu_initializing(comp)) {
        /* initialization mode: the profile of the parameters as they are now (they may still change) */
        Profile p;
        double *times, *values;
        if (build_profile(comp, &p, &times, &values) != 0) {
            return fmi2Error;
        }
        *value = profile_value(&p, comp->time);
        fmu_free(comp, times);
        fmu_free(comp, values);
    } else {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output 'command' is not available: the profile was not built");
        return fmi2Error;
    }
    if (!isfinite(*value)) {
        fmu_fail(comp, "output 'command' is not finite (%s) at t=%s", py_repr_float(v, *value),
                 py_repr_float(when, comp->time));
        *value = m->given;
        return fmi2Error;
    }
    m->given = *value;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------------ */
/* get and set                                                                                      */
/* ------------------------------------------------------------------------------------------------ */

static double *real_parameter(ModelData *m, fmi2ValueReference vr, const char **name)
{
    switch (vr) {
    case vr_amplitude: *name = "amplitude"; return &m->p.amplitude;
    case vr_start_time: *name = "start_time"; return &m->p.start_time;
    case vr_duration: *name = "duration"; return &m->p.duration;
    case vr_offset: *name = "offset"; return &m->p.offset;
    default: *name = NULL; return NULL;
    }
}

fmi2Status model_get_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real *value)
{
    const char *name;
    double *slot;

    if (vr == vr_command) {
        return command(comp, value);
    }
    slot = real_parameter(&comp->data, vr, &name);
    if (slot == NULL) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    *value = *slot;
    return fmi2OK;
}

fmi2Status model_set_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real value)
{
    const char *name;
    double *slot;

    if (vr == vr_command) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output 'command' cannot be set");
        return fmi2Error;
    }
    slot = real_parameter(&comp->data, vr, &name);
    if (slot == NULL) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    if (fmu_check_settable(comp, name) != fmi2OK) {
        return fmi2Error;
    }
    *slot = value; /* checked in fmi2ExitInitializationMode */
    return fmi2OK;
}

fmi2Status model_get_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer *value)
{
    switch (vr) {
    case vr_profile: *value = comp->data.p.kind; return fmi2OK;
    case vr_interpolation: *value = comp->data.p.interpolation; return fmi2OK;
    default: return fmu_unknown_vr(comp, "Integer", vr);
    }
}

fmi2Status model_set_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer value)
{
    int *target;
    const char *name;

    switch (vr) {
    case vr_profile: target = &comp->data.p.kind; name = "profile"; break;
    case vr_interpolation: target = &comp->data.p.interpolation; name = "interpolation"; break;
    default: return fmu_unknown_vr(comp, "Integer", vr);
    }
    if (fmu_check_settable(comp, name) != fmi2OK) {
        return fmi2Error;
    }
    *target = value; /* checked in fmi2ExitInitializationMode */
    return fmi2OK;
}

fmi2Status model_get_boolean(ModelInstance *comp, fmi2ValueReference vr, fmi2Boolean *value)
{
    (void)value;
    return fmu_unknown_vr(comp, "Boolean", vr);
}

fmi2Status model_set_boolean(ModelInstance *comp, fmi2ValueReference vr, fmi2Boolean value)
{
    (void)value;
    return fmu_unknown_vr(comp, "Boolean", vr);
}

fmi2Status model_get_string(ModelInstance *comp, fmi2ValueReference vr, fmi2String *value)
{
    if (vr != vr_table) {
        return fmu_unknown_vr(comp, "String", vr);
    }
    *value = table_text(&comp->data);
    return fmi2OK;
}

fmi2Status model_set_string(ModelInstance *comp, fmi2ValueReference vr, fmi2String value)
{
    if (vr != vr_table) {
        return fmu_unknown_vr(comp, "String", vr);
    }
    return fmu_set_string_parameter(comp, "table", &comp->data.table, value);
}
