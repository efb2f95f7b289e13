"""The arm plant's interface: what arm.fmu (Python) declares, value references included (a C twin uses the
same numbers). Start values are fmus/arm/params.py DEFAULTS. Plain data (no numpy): see fmus/interface.py.

The inputs `torque1`, `torque2` are motor commands in the single-link plant's (the paper's controller)
units, dimensionless; the hub torques are motor_gain1 * torque1 on hub 1 (absolute angle) and
motor_gain2 * torque2 between link 1's tip and hub 2 (relative angle).
"""
from __future__ import annotations

from ..interface import DefaultExperiment, Interface, parameter, real_input, real_output
from .params import DEFAULTS, MAX_MODES_PER_LINK

_OUT = (
    ("hub_angle1", "Hub 1 angle theta1: link 1's root tangent from the base x axis", "rad", ["theta1_0"]),
    ("hub_angle2", "Hub 2 angle theta2, RELATIVE: link 2's root tangent from link 1's TIP tangent (the "
                   "elbow joint angle; link 2's absolute root angle is theta1 + w1'(L1) + theta2)", "rad",
     ["theta2_0"]),
    ("hub_rate1", "Hub 1 rate theta1'", "rad/s", []),
    ("hub_rate2", "Hub 2 rate theta2' (relative, as hub_angle2)", "rad/s", []),
    ("tip_deflection1", "Elastic deflection of link 1's tip (the elbow) from link 1's hub tangent line, "
                        "sum phi1_k(L1) q1_k", "m", []),
    ("tip_deflection2", "Elastic deflection of link 2's tip from link 2's hub tangent line, "
                        "sum phi2_k(L2) q2_k", "m", []),
    ("tip_x", "End effector (link 2's tip) x in the base frame, deflections included", "m",
     ["length1", "length2", "theta1_0", "theta2_0"]),
    ("tip_y", "End effector (link 2's tip) y in the base frame, deflections included", "m",
     ["length1", "length2", "theta1_0", "theta2_0"]),
    ("energy", "Kinetic plus strain energy of the arm (no gravity: horizontal plane)", "J", []),
)
_P0 = 2 + len(_OUT)


def _link_parameters(i: int, vr: int) -> list:
    d = DEFAULTS
    return [
        parameter(f"length{i}", vr, getattr(d, f"length{i}"), f"Length of link {i}", "m"),
        parameter(f"width{i}", vr + 1, getattr(d, f"width{i}"), f"Width of link {i}", "m"),
        parameter(f"thickness{i}", vr + 2, getattr(d, f"thickness{i}"),
                  f"Thickness of link {i} (in the bending plane)", "m"),
        parameter(f"youngs_modulus{i}", vr + 3, getattr(d, f"youngs_modulus{i}"),
                  f"Young's modulus of link {i}" + (" (effective, the single-link plant's calibration)"
                                                    if i == 2 else ""), "Pa"),
        parameter(f"density{i}", vr + 4, getattr(d, f"density{i}"), f"Density of link {i}'s material", "kg/m3"),
        parameter(f"n_modes{i}", vr + 5, int(getattr(d, f"n_modes{i}")),
                  f"Number of assumed clamped-mass modes of link {i} (0: link {i} is rigid)",
                  min=0, max=MAX_MODES_PER_LINK),
    ]


_Z0 = _P0 + 12
_H0 = _Z0 + 2 * MAX_MODES_PER_LINK

INTERFACE = Interface(
    part="arm",
    model_identifier="arm",
    description="Planar two-link flexible arm (horizontal plane): Euler-Bernoulli links with assumed "
                "clamped-mass modes, the full nonlinear Lagrangian coupling, structural damping, viscous "
                "hub friction; two-stage Gauss-Legendre integration with sub-steps; no direct feedthrough",
    default_experiment=DefaultExperiment(0.0, 5.0, 0.001),
    variables=(
        real_input("torque1", 0, "Motor 1 command (dimensionless, held over each step); hub 1 torque = "
                                 "motor_gain1 * torque1", "1"),
        real_input("torque2", 1, "Motor 2 command (dimensionless, held over each step); torque of motor 2 "
                                 "on link 2 relative to link 1 = motor_gain2 * torque2", "1"),
        *[real_output(name, 2 + k, text, unit, initial_dependencies=deps)
          for k, (name, text, unit, deps) in enumerate(_OUT)],
        *_link_parameters(1, _P0),
        *_link_parameters(2, _P0 + 6),
        *[parameter(f"zeta{i}_{k}", _Z0 + (i - 1) * MAX_MODES_PER_LINK + k - 1,
                    float(DEFAULTS.zetas(i)[k - 1]),
                    f"Structural damping ratio of link {i}'s clamped-mass mode {k}, in [0, 1)", "1", min=0.0)
          for i in (1, 2) for k in range(1, MAX_MODES_PER_LINK + 1)],
        parameter("hub_inertia1", _H0, DEFAULTS.hub_inertia1,
                  "Hub 1 inertia (motor 1's reflected rotor and gear inertia), on theta1", "kg.m2", min=0.0),
        parameter("hub_inertia2", _H0 + 1, DEFAULTS.hub_inertia2,
                  "Hub 2 inertia (motor 2's reflected rotor and gear inertia), on the relative rate theta2'",
                  "kg.m2", min=0.0),
        parameter("hub_friction1", _H0 + 2, DEFAULTS.hub_friction1, "Viscous friction of joint 1 on theta1'",
                  "N.m.s/rad", min=0.0),
        parameter("hub_friction2", _H0 + 3, DEFAULTS.hub_friction2,
                  "Viscous friction of joint 2 on the relative rate theta2'", "N.m.s/rad", min=0.0),
        parameter("motor_gain1", _H0 + 4, DEFAULTS.motor_gain1,
                  "Hub 1 torque per unit of torque1 (0.0528 x the rigid M11 at theta2 = 0: eq. 20)", "N.m"),
        parameter("motor_gain2", _H0 + 5, DEFAULTS.motor_gain2,
                  "Hub 2 torque per unit of torque2 (the single-link plant's)", "N.m"),
        parameter("elbow_mass", _H0 + 6, DEFAULTS.elbow_mass,
                  "Mass of the elbow motor's housing, a point at link 1's tip", "kg", min=0.0),
        parameter("elbow_inertia", _H0 + 7, DEFAULTS.elbow_inertia,
                  "Inertia of the elbow motor's housing, turning with link 1's tip tangent", "kg.m2", min=0.0),
        parameter("payload_mass", _H0 + 8, DEFAULTS.payload_mass, "Point mass at link 2's tip", "kg", min=0.0),
        parameter("theta1_0", _H0 + 9, DEFAULTS.theta1_0, "Initial hub 1 angle (the arm starts at rest, "
                                                          "undeflected)", "rad"),
        parameter("theta2_0", _H0 + 10, DEFAULTS.theta2_0, "Initial hub 2 angle, relative to link 1's tip "
                                                           "tangent", "rad"),
    ),
)
