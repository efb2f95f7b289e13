/*
 * arm_model.h -- the planar two-link flexible arm in C, no FMI: the twin of fmus/arm/model.py (clamped-mass
 * modes, the exact Lagrangian M(q) and velocity terms h(q, q'), two-stage Gauss-Legendre sub-steps with
 * simplified Newton) and of fmus/arm/params.py's checks (same order, same texts).
 *
 * The same formulas in the same order as the Python model; numpy's matrix products, LAPACK's solves and
 * eigenvalues are replaced by plain loops, LU (linalg.c) and Jacobi rotations, so the twins agree to
 * rounding (about 1e-14 of each signal's range), not bit for bit.
 */
#ifndef SMSI_ARM_MODEL_H
#define SMSI_ARM_MODEL_H

#include <stddef.h>

#define ARM_MAX_MODES 4                       /* per link (params.py MAX_MODES_PER_LINK) */
#define ARM_MAX_N (2 + 2 * ARM_MAX_MODES)     /* theta1, theta2, d1_k, d2_k */
#define ARM_N_OUTPUTS 9                       /* model.py OUTPUT_NAMES */

/* the parameters, as the FMU holds them */
typedef struct {
    double length[2], width[2], thickness[2], youngs_modulus[2], density[2];
    int n_modes[2];
    double zeta[2][ARM_MAX_MODES];
    double hub_inertia[2], hub_friction[2], motor_gain[2];
    double elbow_mass, elbow_inertia, payload_mass;
    double theta0[2];
} ArmParameters;

/* model.py LinkModes */
typedef struct {
    int n;
    double length, rhoA, EI, tip_mass, tip_inertia, point_mass;
    double z[ARM_MAX_MODES], co[ARM_MAX_MODES][3], scale[ARM_MAX_MODES];
    double phi_tip[ARM_MAX_MODES], slope_tip[ARM_MAX_MODES], omega[ARM_MAX_MODES];
    double modal_mass[ARM_MAX_MODES], stiffness[ARM_MAX_MODES];
    double mass, first, inertia;
    double v[ARM_MAX_MODES], c[ARM_MAX_MODES], Mq[ARM_MAX_MODES][ARM_MAX_MODES];
} ArmLink;

/* model.py ArmModel (K and D are diagonal) */
typedef struct {
    ArmParameters p;
    ArmLink link1, link2;
    int n, i1, i2;
    double K[ARM_MAX_N], D[ARM_MAX_N];
    double e1[ARM_MAX_N], g[ARM_MAX_N], tip1[ARM_MAX_N];
    double const_M[ARM_MAX_N * ARM_MAX_N];
    double S[6][ARM_MAX_N * ARM_MAX_N];
} ArmModel;

/* model.py GL2Stepper */
typedef struct {
    double h_max;                              /* INFINITY for a rigid arm */
    long iterations;                           /* total Newton iterations */
    int has_last;                              /* the previous sub-step's stages: the next guess */
    double last_h, last_L[2][ARM_MAX_N], last_u[2];
    int has_newton;                            /* LU of the stage Jacobian, for (key_h, key_theta2) */
    double key_h, key_theta2;
    double J[4 * ARM_MAX_N * ARM_MAX_N];
    int piv[2 * ARM_MAX_N];
    double MiB[ARM_MAX_N][2];
} ArmStepper;

/* Check the parameters (ArmParams.validated's order and texts) and build the model and its stepper.
   0, or 1 with the one-line message in msg. */
int arm_build(const ArmParameters *p, ArmModel *m, ArmStepper *st, char *msg, size_t size);

/* the state after H with u held (GL2Stepper.step): 0, or 1 with the message (no "doStep at" prefix) */
int arm_step(const ArmModel *m, ArmStepper *st, double *q, double *v, const double u[2], double H,
             char *msg, size_t size);

/* model.py ArmModel.outputs, in OUTPUT_NAMES order */
void arm_outputs(const ArmModel *m, const double *q, const double *v, double y[ARM_N_OUTPUTS]);

#endif /* SMSI_ARM_MODEL_H */
