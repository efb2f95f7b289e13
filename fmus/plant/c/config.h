/*
 * config.h -- model-specific configuration of the C plant FMU `plant_c`.
 *
 * One flexible link on a motor hub (see fmus/plant/build_c.py and the Python plant FMU).  The generic
 * FMI 2.0 co-simulation layer (fmi2_layer.c) includes this file for MODEL_IDENTIFIER, MODEL_GUID and
 * the ModelData struct; everything else about the model lives in model.c.
 *
 * The value-reference enum below is the single source of truth: build_c.py parses it to write the
 * value references into modelDescription.xml (one `vr_<name> = <number>,` per line).  FMI 2.0 value
 * references are per base type; the numbers are nevertheless unique across types here.
 *
 * defaults.h is generated at build time from fmus.plant.params.DEFAULTS (start values, GUID).
 */
#ifndef PLANT_C_CONFIG_H
#define PLANT_C_CONFIG_H

#include "defaults.h"

#define MODEL_IDENTIFIER plant_c
#define MODEL_IDENTIFIER_STRING "plant_c"
#define MODEL_GUID PLANT_DEFAULT_GUID

/* sizes */
#define MAX_MODES 8                              /* q1..q8 */
#define MAX_COORDS (1 + MAX_MODES)               /* theta, q1..qN */
#define MAX_STATES (2 * MAX_COORDS)              /* 18 */
#define MODEL_NAME_MAX 64                        /* buffer for the String parameter `model` */

/* value references (stable; the orchestrator matches variables by name) */
typedef enum {
    /* outputs, Real */
    vr_hub_angle = 0,
    vr_hub_rate = 1,
    vr_tip_deflection = 2,
    vr_tip_arc = 3,
    vr_q1 = 4,
    vr_q2 = 5,
    vr_q3 = 6,
    vr_q4 = 7,
    vr_q5 = 8,
    vr_q6 = 9,
    vr_q7 = 10,
    vr_q8 = 11,
    /* input, Real */
    vr_torque = 20,
    /* parameters, Real */
    vr_length = 100,
    vr_width = 101,
    vr_thickness = 102,
    vr_youngs_modulus = 103,
    vr_density = 104,
    vr_hub_inertia = 105,
    vr_tip_mass = 106,
    vr_motor_gain = 107,
    vr_hub_friction = 108,
    vr_theta0 = 109,
    vr_zeta1 = 110,
    vr_zeta2 = 111,
    vr_zeta3 = 112,
    vr_zeta4 = 113,
    vr_zeta5 = 114,
    vr_zeta6 = 115,
    vr_zeta7 = 116,
    vr_zeta8 = 117,
    /* parameter, Integer */
    vr_n_modes = 200,
    /* parameter, String */
    vr_model = 300
} ValueReference;

/* which linear model is active (parameter `model`) */
typedef enum {
    PLANT_PHYSICAL = 0,     /* "physical": assumed modes, clamped-free shapes */
    PLANT_RIGID_EQ20 = 1,   /* "rigid-eq20": the paper's rigid model, eq. (20) */
    PLANT_PRINTED_EQ24 = 2  /* "printed-eq24": the paper's eq. (24) exactly as printed (likely corrupted) */
} PlantKind;

typedef struct {
    /* parameters (causality parameter, variability fixed) */
    double length, width, thickness, youngs_modulus, density;
    double hub_inertia, tip_mass, motor_gain, hub_friction, theta0;
    double zeta[MAX_MODES];
    int n_modes;
    char model[MODEL_NAME_MAX];

    /* input */
    double torque;

    /* the linear model, built in fmi2ExitInitializationMode:  x' = A x + B u,
       x = [theta, q_1..q_nq, theta', q_1'..q_nq'] */
    int built;
    PlantKind kind;
    int nq;                     /* number of modal coordinates in the state (0 for rigid-eq20) */
    int nx;                     /* 2 * (1 + nq) */
    double A[MAX_STATES * MAX_STATES];
    double B[MAX_STATES];
    double tip_coef[MAX_MODES]; /* tip_deflection = sum tip_coef[i] * q_i */

    /* state */
    double x[MAX_STATES];

    /* exact zero-order-hold discretisation cached for the last step size */
    int have_zoh;
    double zoh_h;
    double Phi[MAX_STATES * MAX_STATES];
    double Gamma[MAX_STATES];
} ModelData;

#endif /* PLANT_C_CONFIG_H */
