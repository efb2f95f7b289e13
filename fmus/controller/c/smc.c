/*
 * smc.c -- design and evaluation of the controller's law (see smc.h).  Pure C99 and libm, no FMI.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "pyrepr.h"
#include "smc.h"
#include "vr.h"

#define MESSAGE_SIZE 512

/* above this condition number the controllability matrix counts as singular (design.py _SB_COND_LIMIT) */
#define COND_LIMIT 1e12

static void reportf(SmcReport report, void *context, const char *fmt, const char *name, double value)
{
    char msg[MESSAGE_SIZE], num[PY_REPR_SIZE];

    snprintf(msg, sizeof msg, fmt, name, py_repr_float(num, value));
    if (report != NULL) {
        report(context, msg);
    }
}

static int positive(SmcReport report, void *context, const char *name, double v)
{
    if (isfinite(v) && v > 0.0) {
        return 0;
    }
    reportf(report, context, "parameter '%s' must be positive and finite, got %s", name, v);
    return 1;
}

static int non_negative(SmcReport report, void *context, const char *name, double v)
{
    if (isfinite(v) && v >= 0.0) {
        return 0;
    }
    reportf(report, context, "parameter '%s' must be non-negative and finite, got %s", name, v);
    return 1;
}

static int require_finite(SmcReport report, void *context, const char *name, double v)
{
    if (isfinite(v)) {
        return 0;
    }
    reportf(report, context, "parameter '%s' must be finite, got %s", name, v);
    return 1;
}

static int choice(SmcReport report, void *context, const char *name, int code, const char *known, int valid)
{
    char msg[MESSAGE_SIZE];

    if (valid) {
        return 0;
    }
    snprintf(msg, sizeof msg, "parameter '%s' must be one of %s, got %d", name, known, code);
    if (report != NULL) {
        report(context, msg);
    }
    return 1;
}

int smc_zoh(double a21, double a22, double b2, double T, double Phi[4], double Gamma[2])
{
    /* expm([[A, B], [0, 0]] T) = [[Phi, Gamma], [0, 1]], the product A T formed entry by entry as numpy's */
    double aug[9], e[9];

    aug[0] = 0.0 * T; aug[1] = 1.0 * T; aug[2] = 0.0 * T;
    aug[3] = a21 * T; aug[4] = a22 * T; aug[5] = b2 * T;
    aug[6] = 0.0;     aug[7] = 0.0;     aug[8] = 0.0;
    if (la_expm(3, aug, e) != 0) {
        return -1;
    }
    Phi[0] = e[0]; Phi[1] = e[1];
    Phi[2] = e[3]; Phi[3] = e[4];
    Gamma[0] = e[2];
    Gamma[1] = e[5];
    return 0;
}

/* 2-norm condition number of a 2 x 2 matrix (from its Frobenius norm and determinant) */
static double cond2(double a, double b, double c, double d)
{
    double det = fabs(a * d - b * c);
    double f = a * a + b * b + c * c + d * d;
    double s2max;

    if (det == 0.0 || !isfinite(det) || !isfinite(f)) {
        return INFINITY;
    }
    s2max = 0.5 * (f + sqrt(fmax(f * f - 4.0 * det * det, 0.0)));
    return s2max / det; /* sigma_max / sigma_min = sigma_max^2 / |det| */
}

int smc_ackermann(const double Phi[4], const double Gamma[2], double z1, double z2, double K[2])
{
    /* K = e2^T Wc^-1 p(Phi), Wc = [Gamma, Phi Gamma], p(z) = z^2 + c1 z + c2 = (z - z1)(z - z2) */
    const double g0 = Gamma[0], g1 = Gamma[1];
    const double h0 = Phi[0] * g0 + Phi[1] * g1, h1 = Phi[2] * g0 + Phi[3] * g1;
    const double c1 = -(z1 + z2), c2 = z1 * z2;
    double det, y0, y1, P[4];

    if (!(cond2(g0, h0, g1, h1) <= COND_LIMIT)) {
        return -1;
    }
    det = g0 * h1 - h0 * g1;
    y0 = -g1 / det; /* Wc^-T e2 */
    y1 = g0 / det;
    /* p(Phi) by Horner: (Phi + c1 I) Phi + c2 I */
    {
        const double q0 = Phi[0] + c1, q1 = Phi[1], q2 = Phi[2], q3 = Phi[3] + c1;
        P[0] = q0 * Phi[0] + q1 * Phi[2] + c2;
        P[1] = q0 * Phi[1] + q1 * Phi[3];
        P[2] = q2 * Phi[0] + q3 * Phi[2];
        P[3] = q2 * Phi[1] + q3 * Phi[3] + c2;
    }
    K[0] = y0 * P[0] + y1 * P[2];
    K[1] = y0 * P[1] + y1 * P[3];
    return 0;
}

int smc_design(const SmcParameters *p, SmcLaw *law, SmcReport report, void *context)
{
    int bad = 0, nonlinear, layer;

    memset(law, 0, sizeof *law);
    bad += positive(report, context, "sample_time", p->sample_time);
    if (!(isfinite(p->torque_limit) && p->torque_limit >= 0.0)) {
        reportf(report, context, "parameter '%s' must be finite and >= 0 (0 = no limit), got %s", "torque_limit",
                p->torque_limit);
        bad++;
    }
    bad += choice(report, context, "mode", p->mode, ControllerMode_ITEMS, ControllerMode_name(p->mode) != NULL);
    bad += choice(report, context, "law", p->law, SlidingModeLaw_ITEMS, SlidingModeLaw_name(p->law) != NULL);
    law->saturates = p->torque_limit > 0.0;
    law->u_max = law->saturates ? p->torque_limit : INFINITY;
    if (p->mode == ControllerMode_pd) {
        bad += require_finite(report, context, "kp", p->kp);
        bad += require_finite(report, context, "kd", p->kd);
        law->kind = SMC_LAW_PD;
        law->kp = p->kp;
        law->kd = p->kd;
        return bad;
    }
    if (p->mode != ControllerMode_smc) {
        return bad;
    }
    nonlinear = p->coulomb_friction != 0.0 || p->eta != 0.0;
    layer = p->law == SlidingModeLaw_boundary_layer;
    law->kind = (p->law == SlidingModeLaw_continuous || nonlinear || layer) ? SMC_LAW_CONTINUOUS : SMC_LAW_DISCRETE;
    bad += positive(report, context, "inertia", p->inertia);
    bad += require_finite(report, context, "damping", p->damping);
    bad += require_finite(report, context, "stiffness", p->stiffness);
    if (law->kind == SMC_LAW_CONTINUOUS) {
        bad += non_negative(report, context, "coulomb_friction", p->coulomb_friction);
    }
    bad += positive(report, context, "lambda1", p->lambda1);
    bad += non_negative(report, context, "eps1", p->eps1);
    if (law->kind == SMC_LAW_CONTINUOUS) {
        bad += non_negative(report, context, "eta", p->eta);
        bad += non_negative(report, context, "phi", p->phi);
    }
    if (layer) {
        bad += positive(report, context, "boundary_layer", p->boundary_layer);
    }
    if (bad) {
        return bad;
    }
    /* the linear model and the surface, rounded as design.linear_model_from_mck / sb_inverse */
    law->minv = 1.0 / p->inertia;
    law->minv_c = law->minv * p->damping;
    law->minv_k = law->minv * p->stiffness;
    if (!(isfinite(law->minv) && isfinite(law->minv_c) && isfinite(law->minv_k))) {
        char msg[MESSAGE_SIZE], bi[PY_REPR_SIZE], bc[PY_REPR_SIZE], bk[PY_REPR_SIZE];
        snprintf(msg, sizeof msg, "parameter 'inertia' must be large enough for a finite design model (1/inertia, "
                 "damping/inertia, stiffness/inertia), got %s with damping %s and stiffness %s",
                 py_repr_float(bi, p->inertia), py_repr_float(bc, p->damping), py_repr_float(bk, p->stiffness));
        if (report != NULL) {
            report(context, msg);
        }
        return 1;
    }
    law->sb_inv = 1.0 / law->minv;
    law->lambda1 = p->lambda1;
    law->eps = p->eps1;
    if (law->kind == SMC_LAW_CONTINUOUS) {
        law->eta = p->eta;
        law->phi = p->phi;
        law->coulomb = p->coulomb_friction;
        law->has_coulomb = p->coulomb_friction > 0.0;
        law->switching = p->eta > 0.0;
        law->has_layer = layer;
        law->layer = p->boundary_layer;
        return 0;
    }
    {
        /* eq. (23): the closed-loop poles of eq. (22) are exactly the sliding pole -lambda1 and the
           reaching pole -eps1, placed on the ZOH model at exp(p T) */
        double Phi[4], Gamma[2];
        const double T = p->sample_time;

        if (smc_zoh(-law->minv_k, -law->minv_c, law->minv, T, Phi, Gamma) != 0 ||
            smc_ackermann(Phi, Gamma, exp(-p->lambda1 * T), exp(-p->eps1 * T), law->Kd) != 0 ||
            !isfinite(law->Kd[0]) || !isfinite(law->Kd[1])) {
            reportf(report, context, "parameter '%s' must give a controllable sampled design model: the "
                    "poles cannot be placed at sample_time %s", "sample_time", T);
            return 1;
        }
    }
    return 0;
}

static double sign(double v)
{
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : v); /* np.sign: sgn(0) = 0 */
}

static double clip(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

void smc_evaluate(const SmcLaw *law, double reference, double angle, double rate, double *u, double *sigma)
{
    const double e0 = angle - reference, e1 = rate - 0.0;
    double v;

    switch (law->kind) {
    case SMC_LAW_PD:
        *sigma = e0;
        v = (-law->kp) * e0 - law->kd * rate;
        break;
    case SMC_LAW_CONTINUOUS: {
        double acc = (-law->minv_c) * rate - law->minv_k * angle;
        if (law->has_coulomb) {
            acc = acc - law->minv * (law->coulomb * sign(rate));
        }
        *sigma = law->lambda1 * e0 + e1;
        v = law->lambda1 * rate + acc;
        if (law->has_layer) {   /* laws.SlidingModeLaw.reach, the same operations */
            v = v + law->eps * (law->layer * clip(*sigma / law->layer, -1.0, 1.0));
        } else {
            v = v + law->eps * *sigma;
        }
        if (law->switching) {
            v = v + law->eta * (law->phi > 0.0 ? clip(*sigma / law->phi, -1.0, 1.0) : sign(*sigma));
        }
        v = -(law->sb_inv * v);
        break;
    }
    case SMC_LAW_DISCRETE:
    default:
        *sigma = law->lambda1 * e0 + e1;
        v = -(law->Kd[0] * e0 + law->Kd[1] * e1);
        break;
    }
    *u = law->saturates ? clip(v, -law->u_max, law->u_max) : v;
}
