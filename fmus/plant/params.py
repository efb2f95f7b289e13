"""Physical parameters of one flexible link on a motor hub (SI units), with validation.

Single source of truth for the default parameter set: the Python plant FMU, the C plant FMU (its
defaults.h is generated from here at build time) and the orchestrator all read it.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math

MAX_MODES = 8


class ParameterError(ValueError):
    """A bad plant parameter; the message names it."""


@dataclass(frozen=True)
class PhysicalParams:
    length: float = 0.50            # m        link 2 of the paper's rig
    width: float = 0.0254           # m
    thickness: float = 0.001587     # m
    youngs_modulus: float = 69e9    # Pa       PLACEHOLDER: calibrated value set in calibration step
    density: float = 2700.0         # kg/m^3
    hub_inertia: float = 0.5        # kg m^2   PLACEHOLDER
    tip_mass: float = 0.0           # kg
    motor_gain: float = 0.0528      # N m per unit input  PLACEHOLDER
    hub_friction: float = 0.0599    # N m s/rad           PLACEHOLDER
    n_modes: int = 2
    zetas: tuple = field(default=(5.3e-4, 8.5e-5, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3))

    def validated(self) -> "PhysicalParams":
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"parameter '{name}' must be positive and finite, got {v!r}")
        for name in ("hub_inertia", "tip_mass", "hub_friction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"parameter '{name}' must be non-negative and finite, got {v!r}")
        if not (math.isfinite(self.motor_gain) and self.motor_gain != 0):
            raise ParameterError(f"parameter 'motor_gain' must be finite and non-zero, got {self.motor_gain!r}")
        if not (1 <= int(self.n_modes) <= MAX_MODES):
            raise ParameterError(f"parameter 'n_modes' must be in 1..{MAX_MODES}, got {self.n_modes!r}")
        for i, z in enumerate(self.zetas[: self.n_modes], start=1):
            if not (math.isfinite(z) and 0 <= z < 1):
                raise ParameterError(f"parameter 'zeta{i}' must be in [0, 1), got {z!r}")
        return self


DEFAULTS = PhysicalParams()
