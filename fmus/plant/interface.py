"""The plant's interface: what plant.fmu (Python) and plant_c.fmu (C) both declare, value references
included. Start values are fmus/plant/params.py DEFAULTS. Plain data (no numpy): see fmus/interface.py.

The input `torque` is the motor command u in the paper's controller units (dimensionless); the hub
torque is motor_gain * u in N.m, so the controller's output and this input are the same quantity.
"""
from __future__ import annotations

from ..interface import (DefaultExperiment, Enumeration, Interface, items, parameter, real_input,
                         real_output)
from .params import DEFAULTS, MAX_MODES

FORMULATION = Enumeration("Formulation", "Which linear model of the link the plant integrates", items(
    ("physical", "Assumed-modes Euler-Bernoulli link clamped to a rigid hub, built from the physical "
                 "parameters (the calibrated default)"),
    ("rigid-eq20", "The paper's rigid design model, eq. (20); tip deflection 0"),
    ("printed-eq24", "The paper's sixth-order model, eq. (24), exactly as printed (very likely corrupted: "
                     "an unstable open-loop eigenvalue); tip deflection q1 + q2"),
))

_N_OUT = 4 + MAX_MODES                 # hub_angle, hub_rate, tip_deflection, tip_arc, q1..q8
_P0 = 1 + _N_OUT                       # first parameter's value reference (after the input)
_Z0 = _P0 + 11                         # zeta1's

INTERFACE = Interface(
    part="plant",
    model_identifier="plant",
    description="Single flexible link on a motor hub: assumed-modes Euler-Bernoulli beam (or the paper's "
                "eq. 20 / eq. 24), stepped by exact zero-order hold; no direct feedthrough",
    default_experiment=DefaultExperiment(0.0, 5.0, 0.001),
    sizes=(("MAX_MODES", MAX_MODES),),
    variables=(
        real_input("torque", 0, "Motor command u (the paper's controller units, dimensionless), held over "
                                "each step; hub torque = motor_gain * u", "1"),
        real_output("hub_angle", 1, "Hub angle theta", "rad", initial_dependencies=["theta0"]),
        real_output("hub_rate", 2, "Hub angular rate theta'", "rad/s"),
        real_output("tip_deflection", 3, "Elastic tip deflection from the rigid-body line, sum of "
                                         "phi_i(L) q_i (what the paper's cameras see)", "m"),
        real_output("tip_arc", 4, "Arc traversed by the tip: length * hub_angle + tip_deflection", "m",
                    initial_dependencies=["length", "theta0"]),
        *[real_output(f"q{i}", 4 + i, f"Modal coordinate {i} of the link (0 beyond the formulation's "
                                      f"modes)", "m") for i in range(1, MAX_MODES + 1)],
        parameter("formulation", _P0, "physical", "Linear model of the link",
                  enumeration=FORMULATION),
        parameter("length", _P0 + 1, DEFAULTS.length, "Link length L", "m"),
        parameter("width", _P0 + 2, DEFAULTS.width, "Link width", "m"),
        parameter("thickness", _P0 + 3, DEFAULTS.thickness, "Link thickness (in the bending plane)", "m"),
        parameter("youngs_modulus", _P0 + 4, DEFAULTS.youngs_modulus,
                  "Effective Young's modulus E of the link (calibrated, see fmus/plant/params.py)", "Pa"),
        parameter("density", _P0 + 5, DEFAULTS.density, "Density of the link material", "kg/m3"),
        parameter("hub_inertia", _P0 + 6, DEFAULTS.hub_inertia,
                  "Hub moment of inertia (reflected motor and gear inertia)", "kg.m2", min=0.0),
        parameter("tip_mass", _P0 + 7, DEFAULTS.tip_mass, "Point mass at the link tip", "kg", min=0.0),
        parameter("motor_gain", _P0 + 8, DEFAULTS.motor_gain,
                  "Hub torque per unit of the motor command: hub torque = motor_gain * torque", "N.m"),
        parameter("hub_friction", _P0 + 9, DEFAULTS.hub_friction, "Viscous friction at the hub",
                  "N.m.s/rad", min=0.0),
        parameter("n_modes", _P0 + 10, int(DEFAULTS.n_modes),
                  "Number of flexible modes of the physical formulation", min=1, max=MAX_MODES),
        *[parameter(f"zeta{i}", _Z0 + i - 1, float(DEFAULTS.zetas[i - 1]),
                    f"Structural damping ratio of flexible mode {i} (physical formulation), in [0, 1)", "1",
                    min=0.0) for i in range(1, MAX_MODES + 1)],
        parameter("theta0", _Z0 + MAX_MODES, 0.0, "Initial hub angle", "rad"),
    ),
)
