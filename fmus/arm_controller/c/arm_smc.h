/*
 * arm_smc.h -- the centralised sliding-mode law of the two-link arm in C, no FMI: the twin of
 * fmus/arm_controller/centralised.py (design: the parameter checks, in its order and with its texts;
 * evaluation: the same operations in the same order, so the same bits).
 *
 *   sigma_i = lambda_i (theta_i - r_i) + theta_i'
 *   a_i     = -lambda_i theta_i' - reach_i(sigma_i),  reach = eps sigma | eps (phi sat(sigma / phi))
 *   tau     = M(theta2) a + C(theta, theta') theta' + F theta'   (fmus/arm/rigid.py, constants of
 *             fmus/arm/params.py rigid_constants)
 *   u_i     = tau_i / motor_gain_i, clipped to [-torque_limit_i, torque_limit_i] when torque_limit_i > 0
 */
#ifndef SMSI_ARM_SMC_H
#define SMSI_ARM_SMC_H

#include <stddef.h>

typedef struct {
    double lambda[2], eps[2], layer[2], limit[2];
    int has_layer;
    double b1, b2, a3, h2;          /* M = [[b1 + b2 + 2 a3 c2, b2 + a3 c2], [b2 + a3 c2, b2 + h2]] */
    double friction[2], gain[2];
} ArmLaw;

/* Check the parameters (v: the Real variables by value reference, law_code: the law choice) and design
   the law.  0 on success; else 1 with the one-line message of the first bad parameter in msg, the one
   the Python twin gives. */
int arm_design(const double *v, int law_code, ArmLaw *law, char *msg, size_t size);

/* in: r1, r2, theta1, theta2, rate1, rate2; out: torque1, torque2, sigma1, sigma2 */
void arm_evaluate(const ArmLaw *law, const double in[6], double out[4]);

#endif /* SMSI_ARM_SMC_H */
