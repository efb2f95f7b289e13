"""The rigid two-link arm (both links rigid): M(theta), the velocity terms and friction, in closed form.

Written once for the centralised sliding-mode controller's model (the paper's eq. 2) and as the limit the
flexible plant must reach with n_modes1 = n_modes2 = 0. Parameters and conventions: fmus/arm/params.py
(theta2 relative to link 1; hub_inertia2 on the relative rate). Plain floats, no numpy: the controller's
per-sample arithmetic stays cheap and identical in C.

With b1, b2, a3, h2 = ArmParams.rigid_constants():
    M(theta)  = [[b1 + b2 + 2 a3 c2,  b2 + a3 c2],
                 [b2 + a3 c2,          b2 + h2  ]],           c2 = cos(theta2)
    C(theta, theta') theta' = [-a3 s2 (2 theta1' theta2' + theta2'^2),  a3 s2 theta1'^2],   s2 = sin(theta2)
    friction = [hub_friction1 theta1', hub_friction2 theta2']
    M theta'' + C theta' + friction = [motor_gain1 u1, motor_gain2 u2]
"""
from __future__ import annotations

import math

from .params import ArmParams


def mass_matrix(p: ArmParams, theta2: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """M(theta) of the rigid arm (depends on theta2 only)."""
    b1, b2, a3, h2 = p.rigid_constants()
    c2 = math.cos(theta2)
    m12 = b2 + a3 * c2
    return ((b1 + b2 + 2 * a3 * c2, m12), (m12, b2 + h2))


def velocity_terms(p: ArmParams, theta2: float, rate1: float, rate2: float) -> tuple[float, float]:
    """C(theta, theta') theta': the Coriolis and centripetal generalised forces."""
    _, _, a3, _ = p.rigid_constants()
    s2 = math.sin(theta2)
    return (-a3 * s2 * (2 * rate1 * rate2 + rate2 * rate2), a3 * s2 * rate1 * rate1)


def friction(p: ArmParams, rate1: float, rate2: float) -> tuple[float, float]:
    """Viscous hub friction on each joint's own rate."""
    return (p.hub_friction1 * rate1, p.hub_friction2 * rate2)


def kinetic_energy(p: ArmParams, theta2: float, rate1: float, rate2: float) -> float:
    """1/2 theta'^T M theta' (the rigid arm's whole energy: no gravity, no springs)."""
    (m11, m12), (_, m22) = mass_matrix(p, theta2)
    return 0.5 * (m11 * rate1 * rate1 + 2 * m12 * rate1 * rate2 + m22 * rate2 * rate2)


def tip_position(p: ArmParams, theta1: float, theta2: float) -> tuple[float, float]:
    """The end effector of the rigid arm in the base frame."""
    return (p.length1 * math.cos(theta1) + p.length2 * math.cos(theta1 + theta2),
            p.length1 * math.sin(theta1) + p.length2 * math.sin(theta1 + theta2))
