/*
 * model.c -- the FMI side of the C controller `controller_c`: start values, the sampling semantics of
 * the README ("FMU semantics"), get/set by value reference.  The law itself is smc.c.
 *
 * Sampling (the same as the Python twin): sample instants t_k = t0 + k T (t0 = setupExperiment's
 * startTime, T = sample_time), the index of a communication point t is k(t) = floor((t - t0) / T + 1e-9);
 * last_k is the index of the last sample latched (-1 before any).  At the FMU's current time t:
 *   - a sample is due when k(t) > last_k (always in initialization mode: t = t0);
 *   - reading torque/sigma while a sample is due and an input has been set since the last fmi2DoStep
 *     computes the law from the current inputs (not latched: reading twice gives the same value);
 *     otherwise the read returns the held value (the last sample's; 0 before the first);
 *   - fmi2DoStep(t, h) first latches (if a sample is due: held = law(current inputs), last_k = k(t)),
 *     then the time becomes t + h.  fmi2ExitInitializationMode does not latch;
 *   - after a failure a read gives the last value it gave (0 before any), computing nothing.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"
#include "pyrepr.h"

#define SAMPLE_TOLERANCE 1e-9

void model_set_start_values(ModelInstance *comp)
{
    ModelData *m = &comp->data;

    memset(m, 0, sizeof *m);
    m->p.mode = START_mode;
    m->p.law = START_law;
    m->p.sample_time = START_sample_time;
    m->p.lambda1 = START_lambda1;
    m->p.eps1 = START_eps1;
    m->p.inertia = START_inertia;
    m->p.damping = START_damping;
    m->p.stiffness = START_stiffness;
    m->p.coulomb_friction = START_coulomb_friction;
    m->p.eta = START_eta;
    m->p.phi = START_phi;
    m->p.torque_limit = START_torque_limit;
    m->p.kp = START_kp;
    m->p.kd = START_kd;
    m->reference = START_reference;
    m->hub_angle = START_hub_angle;
    m->hub_rate = START_hub_rate;
    m->inputs_set = 0;
    m->built = 0;
    m->last_k = -1.0;
    m->held_torque = 0.0;
    m->held_sigma = 0.0;
}

static void report_error(void *context, const char *message)
{
    fmu_log((ModelInstance *)context, fmi2Error, LOG_STATUS_ERROR, "%s", message);
}

fmi2Status model_exit_initialization(ModelInstance *comp)
{
    ModelData *m = &comp->data;

    m->built = 0;
    if (smc_design(&m->p, &m->law, report_error, comp) != 0) {
        return fmi2Error;
    }
    m->built = 1;
    m->last_k = -1.0;
    fmu_log(comp, fmi2OK, LOG_EVENTS, "law designed (kind %d)", (int)m->law.kind);
    return fmi2OK;
}

/* k(t), as a double (an integer value; exact while below 2^53) */
static double sample_index(const ModelInstance *comp, double t)
{
    return floor((t - comp->start_time) / comp->data.p.sample_time + SAMPLE_TOLERANCE);
}

static int sample_due(const ModelInstance *comp)
{
    if (fmu_initializing(comp)) {
        return 1;
    }
    return comp->data.built && sample_index(comp, comp->time) > comp->data.last_k;
}

static fmi2Status not_finite(ModelInstance *comp, const char *output, double value, double t, int fail)
{
    char v[PY_REPR_SIZE], when[PY_REPR_SIZE];

    if (fail) {
        fmu_fail(comp, "output '%s' is not finite (%s) at t=%s", output, py_repr_float(v, value),
                 py_repr_float(when, t));
    } else {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output '%s' is not finite (%s) at t=%s", output,
                py_repr_float(v, value), py_repr_float(when, t));
    }
    return fmi2Error;
}

fmi2Status model_do_step(ModelInstance *comp, double h)
{
    ModelData *m = &comp->data;
    const double t = comp->time;
    double k;

    (void)h;
    if (!m->built) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "doStep: the law is not designed");
        return fmi2Error;
    }
    k = sample_index(comp, t);
    if (k > m->last_k) {
        double u, sigma;
        smc_evaluate(&m->law, m->reference, m->hub_angle, m->hub_rate, &u, &sigma);
        if (!isfinite(u)) {
            return not_finite(comp, "torque", u, t, 0);
        }
        if (!isfinite(sigma)) {
            return not_finite(comp, "sigma", sigma, t, 0);
        }
        m->held_torque = u;
        m->held_sigma = sigma;
        m->last_k = k;
    }
    m->inputs_set = 0;
    return fmi2OK;
}

/* torque (which = 0) or sigma (1) at the current time, by the sampling rules above */
static fmi2Status output(ModelInstance *comp, int which, fmi2Real *value)
{
    ModelData *m = &comp->data;
    const char *name = which == 0 ? "torque" : "sigma";
    double u, sigma;

    if (comp->failed) {                  /* after a failure: the last value given, nothing computed */
        *value = m->given[which];
        return fmi2OK;
    }
    if (!(m->inputs_set && sample_due(comp))) {
        *value = m->given[which] = which == 0 ? m->held_torque : m->held_sigma;
        return fmi2OK;
    }
    if (m->built) {
        smc_evaluate(&m->law, m->reference, m->hub_angle, m->hub_rate, &u, &sigma);
    } else {
        /* initialization mode: the law of the parameters as they are now (they may still change) */
        SmcLaw law;
        if (smc_design(&m->p, &law, report_error, comp) != 0) {
            return fmi2Error;
        }
        smc_evaluate(&law, m->reference, m->hub_angle, m->hub_rate, &u, &sigma);
    }
    if (!isfinite(which == 0 ? u : sigma)) {
        *value = m->given[which];
        return not_finite(comp, name, which == 0 ? u : sigma, comp->time, 1);
    }
    *value = m->given[which] = which == 0 ? u : sigma;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------------ */
/* get and set                                                                                      */
/* ------------------------------------------------------------------------------------------------ */

/* the storage of a Real input or parameter; NULL for an output or an unknown value reference */
static double *real_slot(ModelData *m, fmi2ValueReference vr, const char **name, int *is_input)
{
    *is_input = 0;
    switch (vr) {
    case vr_reference: *name = "reference"; *is_input = 1; return &m->reference;
    case vr_hub_angle: *name = "hub_angle"; *is_input = 1; return &m->hub_angle;
    case vr_hub_rate: *name = "hub_rate"; *is_input = 1; return &m->hub_rate;
    case vr_sample_time: *name = "sample_time"; return &m->p.sample_time;
    case vr_lambda1: *name = "lambda1"; return &m->p.lambda1;
    case vr_eps1: *name = "eps1"; return &m->p.eps1;
    case vr_inertia: *name = "inertia"; return &m->p.inertia;
    case vr_damping: *name = "damping"; return &m->p.damping;
    case vr_stiffness: *name = "stiffness"; return &m->p.stiffness;
    case vr_coulomb_friction: *name = "coulomb_friction"; return &m->p.coulomb_friction;
    case vr_eta: *name = "eta"; return &m->p.eta;
    case vr_phi: *name = "phi"; return &m->p.phi;
    case vr_torque_limit: *name = "torque_limit"; return &m->p.torque_limit;
    case vr_kp: *name = "kp"; return &m->p.kp;
    case vr_kd: *name = "kd"; return &m->p.kd;
    default: *name = NULL; return NULL;
    }
}

fmi2Status model_get_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real *value)
{
    const char *name;
    int is_input;
    double *slot;

    if (vr == vr_torque || vr == vr_sigma) {
        return output(comp, vr == vr_torque ? 0 : 1, value);
    }
    slot = real_slot(&comp->data, vr, &name, &is_input);
    if (slot == NULL) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    *value = *slot;
    return fmi2OK;
}

fmi2Status model_set_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real value)
{
    const char *name;
    int is_input;
    double *slot;
    char v[PY_REPR_SIZE];

    if (vr == vr_torque || vr == vr_sigma) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output '%s' cannot be set", vr == vr_torque ? "torque" : "sigma");
        return fmi2Error;
    }
    slot = real_slot(&comp->data, vr, &name, &is_input);
    if (slot == NULL) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    if (is_input) {
        if (!isfinite(value)) {
            fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "input '%s' must be finite, got %s", name,
                    py_repr_float(v, value));
            return fmi2Error;
        }
        *slot = value;
        comp->data.inputs_set = 1;
        return fmi2OK;
    }
    if (fmu_check_settable(comp, name) != fmi2OK) {
        return fmi2Error;
    }
    *slot = value; /* checked in fmi2ExitInitializationMode */
    return fmi2OK;
}

/* the Integer parameters (the choices, carried as their item codes) */
fmi2Status model_get_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer *value)
{
    switch (vr) {
    case vr_mode: *value = comp->data.p.mode; return fmi2OK;
    case vr_law: *value = comp->data.p.law; return fmi2OK;
    default: return fmu_unknown_vr(comp, "Integer", vr);
    }
}

fmi2Status model_set_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer value)
{
    int *target;
    const char *name;

    switch (vr) {
    case vr_mode: target = &comp->data.p.mode; name = "mode"; break;
    case vr_law: target = &comp->data.p.law; name = "law"; break;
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
    (void)value;
    return fmu_unknown_vr(comp, "String", vr);
}

fmi2Status model_set_string(ModelInstance *comp, fmi2ValueReference vr, fmi2String value)
{
    (void)value;
    return fmu_unknown_vr(comp, "String", vr);
}
