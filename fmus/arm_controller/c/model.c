/*
 * model.c -- the FMI side of the C arm controller `arm_controller_c`: start values, sampling, get/set by
 * value reference.  The law is arm_smc.c.
 *
 * Sampling, as the single-link controller_c and the Python twins (fmus/controller/laws.py SampleHold):
 *   - a sample is due when k(t) > last_k (always in initialization mode);
 *   - reading an output while a sample is due and an input has been set since the last fmi2DoStep
 *     computes the law from the current inputs (not latched); otherwise the read returns the held value
 *     (the last sample's; 0 before the first);
 *   - fmi2DoStep(t, h) first latches (if a sample is due: held = law(current inputs), last_k = k(t)),
 *     then the time becomes t + h.  fmi2ExitInitializationMode designs the law and does not latch;
 *   - after a failure a read gives the last value it gave (0 before any), computing nothing.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2_layer.h"
#include "pyrepr.h"

#define SAMPLE_TOLERANCE 1e-9
#define MESSAGE_SIZE 512

static const char *const OUTPUT_NAMES[4] = {"torque1", "torque2", "sigma1", "sigma2"};

void model_set_start_values(ModelInstance *comp)
{
    ModelData *m = &comp->data;
    double *v = m->v;

    memset(m, 0, sizeof *m);
    v[vr_reference1] = START_reference1;
    v[vr_reference2] = START_reference2;
    v[vr_hub_angle1] = START_hub_angle1;
    v[vr_hub_angle2] = START_hub_angle2;
    v[vr_hub_rate1] = START_hub_rate1;
    v[vr_hub_rate2] = START_hub_rate2;
    m->law_code = START_law;
    v[vr_sample_time] = START_sample_time;
    v[vr_lambda1] = START_lambda1;
    v[vr_lambda2] = START_lambda2;
    v[vr_eps1] = START_eps1;
    v[vr_eps2] = START_eps2;
    v[vr_boundary_layer1] = START_boundary_layer1;
    v[vr_boundary_layer2] = START_boundary_layer2;
    v[vr_torque_limit1] = START_torque_limit1;
    v[vr_torque_limit2] = START_torque_limit2;
    v[vr_length1] = START_length1;
    v[vr_length2] = START_length2;
    v[vr_width1] = START_width1;
    v[vr_width2] = START_width2;
    v[vr_thickness1] = START_thickness1;
    v[vr_thickness2] = START_thickness2;
    v[vr_density1] = START_density1;
    v[vr_density2] = START_density2;
    v[vr_hub_inertia1] = START_hub_inertia1;
    v[vr_hub_inertia2] = START_hub_inertia2;
    v[vr_hub_friction1] = START_hub_friction1;
    v[vr_hub_friction2] = START_hub_friction2;
    v[vr_motor_gain1] = START_motor_gain1;
    v[vr_motor_gain2] = START_motor_gain2;
    v[vr_elbow_mass] = START_elbow_mass;
    v[vr_elbow_inertia] = START_elbow_inertia;
    v[vr_payload_mass] = START_payload_mass;
    m->last_k = -1.0;
}

fmi2Status model_exit_initialization(ModelInstance *comp)
{
    ModelData *m = &comp->data;
    char msg[MESSAGE_SIZE];

    m->built = 0;
    if (arm_design(m->v, m->law_code, &m->law, msg, sizeof msg) != 0) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "%s", msg);
        return fmi2Error;
    }
    m->built = 1;
    m->last_k = -1.0;
    return fmi2OK;
}

static double sample_index(const ModelInstance *comp, double t)
{
    return floor((t - comp->start_time) / comp->data.v[vr_sample_time] + SAMPLE_TOLERANCE);
}

static int sample_due(const ModelInstance *comp)
{
    if (fmu_initializing(comp)) {
        return 1;
    }
    return comp->data.built && sample_index(comp, comp->time) > comp->data.last_k;
}

static void inputs(const ModelData *m, double in[6])
{
    in[0] = m->v[vr_reference1];
    in[1] = m->v[vr_reference2];
    in[2] = m->v[vr_hub_angle1];
    in[3] = m->v[vr_hub_angle2];
    in[4] = m->v[vr_hub_rate1];
    in[5] = m->v[vr_hub_rate2];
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
        double in[6], out[4];
        char v[PY_REPR_SIZE], at[PY_REPR_SIZE];
        int i;
        inputs(m, in);
        arm_evaluate(&m->law, in, out);
        for (i = 0; i < 4; i++) {
            if (!isfinite(out[i])) {
                fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output '%s' is not finite (%s) at t=%s", OUTPUT_NAMES[i],
                        py_repr_float(v, out[i]), py_repr_float(at, t));
                return fmi2Error;
            }
        }
        memcpy(m->held, out, sizeof m->held);
        m->last_k = k;
    }
    m->inputs_set = 0;
    return fmi2OK;
}

/* output `which` (0..3: torque1, torque2, sigma1, sigma2) at the current time, by the rules above */
static fmi2Status output(ModelInstance *comp, int which, fmi2Real *value)
{
    ModelData *m = &comp->data;
    double in[6], out[4];

    if (comp->failed) {
        *value = m->given[which];
        return fmi2OK;
    }
    if (!(m->inputs_set && sample_due(comp))) {
        *value = m->given[which] = m->held[which];
        return fmi2OK;
    }
    inputs(m, in);
    if (m->built) {
        arm_evaluate(&m->law, in, out);
    } else {
        /* initialization mode: the law of the parameters as they are now (they may still change) */
        ArmLaw law;
        char msg[MESSAGE_SIZE];
        if (arm_design(m->v, m->law_code, &law, msg, sizeof msg) != 0) {
            fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "%s", msg);
            return fmi2Error;
        }
        arm_evaluate(&law, in, out);
    }
    if (!isfinite(out[which])) {
        char v[PY_REPR_SIZE], at[PY_REPR_SIZE];
        *value = m->given[which];
        fmu_fail(comp, "output '%s' is not finite (%s) at t=%s", OUTPUT_NAMES[which], py_repr_float(v, out[which]),
                 py_repr_float(at, comp->time));
        return fmi2Error;
    }
    *value = m->given[which] = out[which];
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------------ */
/* get and set                                                                                      */
/* ------------------------------------------------------------------------------------------------ */

static int is_output(fmi2ValueReference vr)
{
    return vr == vr_torque1 || vr == vr_torque2 || vr == vr_sigma1 || vr == vr_sigma2;
}

static int is_input(fmi2ValueReference vr)
{
    return vr <= vr_hub_rate2;
}

static int is_real(fmi2ValueReference vr)
{
    return vr < N_VARIABLES && vr != vr_law;
}

/* the name of a Real variable, for messages */
static const char *real_name(fmi2ValueReference vr)
{
    static const char *const names[N_VARIABLES] = {
        "reference1", "reference2", "hub_angle1", "hub_angle2", "hub_rate1", "hub_rate2", "torque1", "torque2",
        "sigma1", "sigma2", "law", "sample_time", "lambda1", "lambda2", "eps1", "eps2", "boundary_layer1",
        "boundary_layer2", "torque_limit1", "torque_limit2", "length1", "length2", "width1", "width2",
        "thickness1", "thickness2", "density1", "density2", "hub_inertia1", "hub_inertia2", "hub_friction1",
        "hub_friction2", "motor_gain1", "motor_gain2", "elbow_mass", "elbow_inertia", "payload_mass",
    };
    return vr < N_VARIABLES ? names[vr] : "?";
}

fmi2Status model_get_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real *value)
{
    if (is_output(vr)) {
        return output(comp, (int)(vr - vr_torque1), value);
    }
    if (!is_real(vr)) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    *value = comp->data.v[vr];
    return fmi2OK;
}

fmi2Status model_set_real(ModelInstance *comp, fmi2ValueReference vr, fmi2Real value)
{
    char v[PY_REPR_SIZE];

    if (is_output(vr)) {
        fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "output '%s' cannot be set", real_name(vr));
        return fmi2Error;
    }
    if (!is_real(vr)) {
        return fmu_unknown_vr(comp, "Real", vr);
    }
    if (is_input(vr)) {
        if (!isfinite(value)) {
            fmu_log(comp, fmi2Error, LOG_STATUS_ERROR, "input '%s' must be finite, got %s", real_name(vr),
                    py_repr_float(v, value));
            return fmi2Error;
        }
        comp->data.v[vr] = value;
        comp->data.inputs_set = 1;
        return fmi2OK;
    }
    if (fmu_check_settable(comp, real_name(vr)) != fmi2OK) {
        return fmi2Error;
    }
    comp->data.v[vr] = value; /* checked in fmi2ExitInitializationMode */
    return fmi2OK;
}

fmi2Status model_get_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer *value)
{
    if (vr != vr_law) {
        return fmu_unknown_vr(comp, "Integer", vr);
    }
    *value = comp->data.law_code;
    return fmi2OK;
}

fmi2Status model_set_integer(ModelInstance *comp, fmi2ValueReference vr, fmi2Integer value)
{
    if (vr != vr_law) {
        return fmu_unknown_vr(comp, "Integer", vr);
    }
    if (fmu_check_settable(comp, "law") != fmi2OK) {
        return fmi2Error;
    }
    comp->data.law_code = value; /* checked in fmi2ExitInitializationMode */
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
