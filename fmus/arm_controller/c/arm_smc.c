/*
 * arm_smc.c -- design and evaluation of the arm's centralised law (see arm_smc.h).  C99 and libm.
 */
#include <math.h>
#include <stdio.h>

#include "arm_smc.h"
#include "pyrepr.h"
#include "vr.h"

static int bad(char *msg, size_t size, const char *name, const char *rule, double value)
{
    char num[PY_REPR_SIZE];

    snprintf(msg, size, "parameter '%s' must be %s, got %s", name, rule, py_repr_float(num, value));
    return 1;
}

#define POSITIVE "positive and finite"
#define NON_NEGATIVE "non-negative and finite"

int arm_design(const double *v, int law_code, ArmLaw *law, char *msg, size_t size)
{
    static const struct { int vr; const char *name; } positive[] = {
        {vr_length1, "length1"}, {vr_width1, "width1"}, {vr_thickness1, "thickness1"}, {vr_density1, "density1"},
        {vr_length2, "length2"}, {vr_width2, "width2"}, {vr_thickness2, "thickness2"}, {vr_density2, "density2"},
    };
    static const struct { int vr; const char *name; } non_negative[] = {
        {vr_hub_inertia1, "hub_inertia1"}, {vr_hub_inertia2, "hub_inertia2"}, {vr_hub_friction1, "hub_friction1"},
        {vr_hub_friction2, "hub_friction2"}, {vr_elbow_mass, "elbow_mass"}, {vr_elbow_inertia, "elbow_inertia"},
        {vr_payload_mass, "payload_mass"},
    };
    size_t k;
    int i;

    /* the wrapper's checks (smsi_arm_controller_fmu.py), then centralised.design's, then ArmParams.validated's */
    if (!(v[vr_sample_time] > 0.0 && v[vr_sample_time] < INFINITY)) {
        return bad(msg, size, "sample_time", POSITIVE, v[vr_sample_time]);
    }
    if (ArmSlidingModeLaw_name(law_code) == NULL) {
        snprintf(msg, size, "parameter 'law' must be one of %s, got %d", ArmSlidingModeLaw_ITEMS, law_code);
        return 1;
    }
    for (i = 0; i < 2; i++) {
        const double x = v[vr_lambda1 + i];
        if (!(isfinite(x) && x > 0.0)) {
            return bad(msg, size, i == 0 ? "lambda1" : "lambda2", POSITIVE, x);
        }
        law->lambda[i] = x;
    }
    for (i = 0; i < 2; i++) {
        const double x = v[vr_eps1 + i];
        if (!(isfinite(x) && x >= 0.0)) {
            return bad(msg, size, i == 0 ? "eps1" : "eps2", NON_NEGATIVE, x);
        }
        law->eps[i] = x;
    }
    law->has_layer = law_code == ArmSlidingModeLaw_boundary_layer;
    for (i = 0; i < 2; i++) {
        const double x = v[vr_boundary_layer1 + i];
        if (law->has_layer && !(isfinite(x) && x > 0.0)) {
            return bad(msg, size, i == 0 ? "boundary_layer1" : "boundary_layer2", POSITIVE, x);
        }
        law->layer[i] = x;
    }
    for (i = 0; i < 2; i++) {
        const double x = v[vr_torque_limit1 + i];
        if (!(isfinite(x) && x >= 0.0)) {
            return bad(msg, size, i == 0 ? "torque_limit1" : "torque_limit2", "finite and >= 0 (0 = no limit)", x);
        }
        law->limit[i] = x;
    }
    if (isnan(v[vr_hub_friction1])) {
        return bad(msg, size, "hub_friction1", NON_NEGATIVE, v[vr_hub_friction1]);
    }
    if (isnan(v[vr_motor_gain1])) {
        return bad(msg, size, "motor_gain1", "finite and non-zero", v[vr_motor_gain1]);
    }
    for (k = 0; k < sizeof positive / sizeof positive[0]; k++) {
        const double x = v[positive[k].vr];
        if (!(isfinite(x) && x > 0.0)) {
            return bad(msg, size, positive[k].name, POSITIVE, x);
        }
    }
    for (k = 0; k < sizeof non_negative / sizeof non_negative[0]; k++) {
        const double x = v[non_negative[k].vr];
        if (!(isfinite(x) && x >= 0.0)) {
            return bad(msg, size, non_negative[k].name, NON_NEGATIVE, x);
        }
    }
    for (i = 0; i < 2; i++) {
        const double x = v[vr_motor_gain1 + i];
        if (!(isfinite(x) && x != 0.0)) {
            return bad(msg, size, i == 0 ? "motor_gain1" : "motor_gain2", "finite and non-zero", x);
        }
        law->gain[i] = x;
    }
    {
        /* ArmParams.rigid_constants, operation by operation */
        const double L1 = v[vr_length1], L2 = v[vr_length2];
        const double m1 = v[vr_density1] * L1 * v[vr_width1] * v[vr_thickness1];
        const double m2 = v[vr_density2] * L2 * v[vr_width2] * v[vr_thickness2];
        const double mp = v[vr_payload_mass];
        law->b1 = v[vr_hub_inertia1] + v[vr_elbow_inertia] + m1 * L1 * L1 / 3 + (v[vr_elbow_mass] + m2 + mp) * L1 * L1;
        law->b2 = m2 * L2 * L2 / 3 + mp * L2 * L2;
        law->a3 = L1 * L2 * (m2 / 2 + mp);
        law->h2 = v[vr_hub_inertia2];
    }
    law->friction[0] = v[vr_hub_friction1];
    law->friction[1] = v[vr_hub_friction2];
    return 0;
}

static double clip(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);   /* np.clip; NaN passes through */
}

void arm_evaluate(const ArmLaw *law, const double in[6], double out[4])
{
    const double r[2] = {in[0], in[1]}, th[2] = {in[2], in[3]}, w[2] = {in[4], in[5]};
    const double c2 = cos(th[1]), s2 = sin(th[1]);
    double sigma[2], a[2], tau[2], m11, m12, m22, v1, v2;
    int i;

    for (i = 0; i < 2; i++) {
        double reach;
        sigma[i] = law->lambda[i] * (th[i] - r[i]) + w[i];
        reach = law->has_layer ? law->eps[i] * (law->layer[i] * clip(sigma[i] / law->layer[i], -1.0, 1.0))
                               : law->eps[i] * sigma[i];
        a[i] = -law->lambda[i] * w[i] - reach;
    }
    m12 = law->b2 + law->a3 * c2;                       /* rigid.mass_matrix */
    m11 = law->b1 + law->b2 + 2 * law->a3 * c2;
    m22 = law->b2 + law->h2;
    v1 = -law->a3 * s2 * (2 * w[0] * w[1] + w[1] * w[1]);   /* rigid.velocity_terms */
    v2 = law->a3 * s2 * w[0] * w[0];
    tau[0] = m11 * a[0] + m12 * a[1] + v1 + law->friction[0] * w[0];
    tau[1] = m12 * a[0] + m22 * a[1] + v2 + law->friction[1] * w[1];
    for (i = 0; i < 2; i++) {
        const double u = tau[i] / law->gain[i];
        const double l = law->limit[i];
        out[i] = l > 0.0 ? (u > -l ? u : -l) < l ? (u > -l ? u : -l) : l : u;   /* min(max(u, -l), l) */
        out[2 + i] = sigma[i];
    }
}
