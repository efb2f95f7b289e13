"""The centralised sliding-mode law of the two-link arm: the paper's eq. (13) on its rigid model (eq. 2).

Model (fmus/arm/rigid.py, conventions of fmus/arm/params.py: theta2 relative to link 1):
    M(theta) theta'' + C(theta, theta') theta' + F theta' = tau,   tau_i = motor_gain_i u_i.
Surfaces, one per joint (S2 = I, S1 = diag(lambda1, lambda2)), for a reference r held between samples
(r' = 0, as the single-link controller's x_ref = [r, 0]):
    sigma = S1 (theta - r) + theta'.
Law (13), written for this model:
    tau = M(theta) (-S1 theta' - reach(sigma)) + C(theta, theta') theta' + F theta',   u_i = tau_i / motor_gain_i,
so that, unsaturated and with the model exact, sigma' = -reach(sigma) for each joint on its own at any
pose: the computed torque cancels the inertial coupling, Coriolis, centripetal and friction terms. The
reaching term is the single-link controller's (fmus/controller/laws.py reaching_term): eps_i sigma_i
(law 'linear', the paper's) or eps_i phi_i sat(sigma_i / phi_i) (law 'boundary_layer', phi_i =
boundary_layer_i: the paper's law inside the layer, a constant reaching rate eps_i phi_i outside).
Then |u_i| <= torque_limit_i (0 = no limit), each command clipped on its own: while a limit is active
the joints are no longer decoupled (the price of a limit; the boundary-layer law keeps the reaching
torque bounded without one).

Plain floats (no numpy arrays): a few dozen operations per sample, in the order the C twin (c/arm_smc.c)
repeats them for the same bits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..arm import rigid
from ..arm.params import DEFAULTS as ARM_DEFAULTS, ArmParameterError, ArmParams
from ..controller.laws import reaching_term
from .interface import PAPER_EPS, PAPER_LAMBDA

LAWS = ("linear", "boundary_layer")
#: the arm parameters the controller's rigid model reads (the plant's names, so one .ssv sets both)
RIGID_PARAMETERS = ("length1", "length2", "width1", "width2", "thickness1", "thickness2", "density1",
                    "density2", "hub_inertia1", "hub_inertia2", "hub_friction1", "hub_friction2",
                    "motor_gain1", "motor_gain2", "elbow_mass", "elbow_inertia", "payload_mass")


class ArmControllerError(ValueError):
    """A bad controller parameter; the message names it."""


@dataclass(frozen=True)
class ArmSlidingMode:
    """The designed law; call it with the references, hub angles and hub rates of both joints."""
    arm: ArmParams
    lambdas: tuple[float, float]
    eps: tuple[float, float]
    boundary_layers: tuple[float, float] | None = None     # None: the linear law
    torque_limits: tuple[float, float] = (0.0, 0.0)        # 0: no limit

    def sigma(self, references, angles, rates) -> tuple[float, float]:
        """sigma_i = lambda_i (theta_i - r_i) + theta_i'."""
        return tuple(self.lambdas[i] * (angles[i] - references[i]) + rates[i] for i in (0, 1))

    def desired_acceleration(self, sigma, rates) -> tuple[float, float]:
        """theta'' that gives sigma' = -reach(sigma): -lambda_i theta_i' - reach_i(sigma_i)."""
        out = []
        for i in (0, 1):
            layer = None if self.boundary_layers is None else self.boundary_layers[i]
            out.append(-self.lambdas[i] * rates[i] - float(reaching_term(self.eps[i], sigma[i], layer)))
        return tuple(out)

    def hub_torques(self, angles, rates, acceleration) -> tuple[float, float]:
        """tau = M(theta) a + C(theta, theta') theta' + F theta' (N.m): the rigid model's inverse dynamics."""
        (m11, m12), (m21, m22) = rigid.mass_matrix(self.arm, angles[1])
        c1, c2 = rigid.velocity_terms(self.arm, angles[1], rates[0], rates[1])
        f1, f2 = rigid.friction(self.arm, rates[0], rates[1])
        a1, a2 = acceleration
        return (m11 * a1 + m12 * a2 + c1 + f1, m21 * a1 + m22 * a2 + c2 + f2)

    def __call__(self, references, angles, rates):
        """((u1, u2), (sigma1, sigma2)): the motor commands (hub torque / motor_gain, limited) and sigma."""
        sigma = self.sigma(references, angles, rates)
        tau = self.hub_torques(angles, rates, self.desired_acceleration(sigma, rates))
        gains = (self.arm.motor_gain1, self.arm.motor_gain2)
        u = []
        for i in (0, 1):
            v = tau[i] / gains[i]
            limit = self.torque_limits[i]
            u.append(min(max(v, -limit), limit) if limit > 0.0 else v)
        return tuple(u), sigma


def _positive(name: str, value) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ArmControllerError(f"parameter '{name}' must be positive and finite, got {value!r}")
    return v


def _non_negative(name: str, value) -> float:
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ArmControllerError(f"parameter '{name}' must be non-negative and finite, got {value!r}")
    return v


def design(law: str = "linear", lambda1: float = PAPER_LAMBDA, lambda2: float = PAPER_LAMBDA,
           eps1: float = PAPER_EPS, eps2: float = PAPER_EPS, boundary_layer1: float = 5.0,
           boundary_layer2: float = 5.0, torque_limit1: float = 0.0, torque_limit2: float = 0.0,
           **rigid_parameters) -> ArmSlidingMode:
    """The law from the FMU's parameters (its names), checked in this order; ArmControllerError naming the
    first bad one. ``rigid_parameters``: any of RIGID_PARAMETERS (the rest keep fmus/arm/params.py's
    defaults)."""
    if law not in LAWS:
        raise ArmControllerError(f"parameter 'law' must be one of {', '.join(LAWS)}, got {law!r}")
    lambdas = (_positive("lambda1", lambda1), _positive("lambda2", lambda2))
    eps = (_non_negative("eps1", eps1), _non_negative("eps2", eps2))
    layers = None
    if law == "boundary_layer":
        layers = (_positive("boundary_layer1", boundary_layer1), _positive("boundary_layer2", boundary_layer2))
    limits = []
    for name, value in (("torque_limit1", torque_limit1), ("torque_limit2", torque_limit2)):
        v = float(value)
        if not (math.isfinite(v) and v >= 0.0):
            raise ArmControllerError(f"parameter '{name}' must be finite and >= 0 (0 = no limit), got {value!r}")
        limits.append(v)
    unknown = sorted(set(rigid_parameters) - set(RIGID_PARAMETERS))
    if unknown:
        raise ArmControllerError(f"unknown arm controller parameter '{unknown[0]}'")
    values = {k: float(v) for k, v in rigid_parameters.items()}
    # ArmParams fills a NaN motor_gain1 or hub_friction1 with its eq. (20) default: a NaN given here is an error
    if math.isnan(values.get("hub_friction1", 0.0)):
        raise ArmControllerError("parameter 'hub_friction1' must be non-negative and finite, got nan")
    if math.isnan(values.get("motor_gain1", 0.0)):
        raise ArmControllerError("parameter 'motor_gain1' must be finite and non-zero, got nan")
    try:
        arm = ARM_DEFAULTS.with_values(**values).validated()
    except ArmParameterError as error:
        raise ArmControllerError(str(error)) from None
    return ArmSlidingMode(arm, lambdas, eps, layers, tuple(limits))
