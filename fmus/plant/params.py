"""Physical parameters of one flexible link on a motor hub (SI units), with validation.

Single source of truth for the default parameter set: the plant's interface declaration
(fmus/plant/interface.py) takes its start values from here, so the Python plant FMU, the C plant FMU (its
vr.h is generated from the declaration at build time) and the orchestrator all read it.

The defaults are link 2 of the paper's rig (50 x 2.54 x 0.1587 cm aluminium, geared E350 motor),
calibrated by ``python -m smsi.fmus.plant.calibrate`` (design time; values pasted here at full precision so no
FMU calibrates at run time) so that the ``physical`` model (models.py) reproduces the paper's data:

* rigid part = eq. (20): motor_gain / M00 = 0.0528 and hub_friction / M00 = 0.0599, M00 = hub_inertia +
  rhoA L^3/3 + tip_mass L^2 the total inertia about the hub (2.0045348525 kg m^2 here);
* under the paper's sliding-mode gain K = [798.587, 246.487] (u = -K [theta - r, theta'] on hub angle and
  rate), the closed-loop poles are
      -7.29595, -5.78087                       (rigid; the design model gives -7.2919, -5.7825)
      -0.0164682 +/- 31.0720i   zeta 5.3000e-4 (paper: -0.0165 +/- 31.072i, zeta 5.3e-4; fitted)
      -0.0165832 +/- 194.543i   zeta 8.5242e-5 (paper: -0.0166 +/- 194.74i; damping fitted, frequency
                                                 follows from the model, 0.10 % below the paper's)

Why each value:
* length, width, thickness, density: the paper's link 2 and handbook aluminium.
* youngs_modulus: an EFFECTIVE modulus, 0.9083 x the handbook 69e9 Pa, solved so that the first
  closed-loop mode is at 31.072 rad/s; it absorbs clamp compliance at the hub and the effective bending
  stiffness of the real strip (with 69e9 the bare clamped-free modes are 32.57 and 204.1 rad/s).
* hub_inertia: chosen, not fitted: the reflected rotor + gear-train inertia of the geared motor.  The
  paper's two frequencies are in the clamped-free ratio 6.267, so the hub must act nearly clamped, and the
  hub's rate feedback alone damps mode 1 by about 8.5e-4 / hub_inertia, more than the paper's 5.3e-4 unless
  hub_inertia > ~1.6 kg m^2.  2.0 kg m^2 (400x the link's own 4.5e-3 kg m^2) leaves structural damping
  ratios of 1.06e-4 and 8.3e-5, nearly equal and of the order of aluminium's material damping.
* tip_mass: 0; a tip mass (e.g. the IR LED) would pull the frequency ratio below the clamped-free one.
* motor_gain, hub_friction: 0.0528 * M00 and 0.0599 * M00, so the rigid part is eq. (20); the input u is
  in the paper's controller units, motor_gain converts it to N m at the hub.
* zetas[0], zetas[1]: structural modal damping ratios solved for the closed-loop damping ratios above;
  zetas[2:] (used only with n_modes > 2) are a nominal light 1e-3, not calibrated.
* n_modes: 2, as the paper's sixth-order model (rigid + two flexible modes).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import numbers

MAX_MODES = 8


class ParameterError(ValueError):
    """A bad plant parameter; the message names it."""


def check_positive(name: str, v) -> None:
    """ParameterError naming `name` unless v is positive and finite (plant_c's check_positive)."""
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"parameter '{name}' must be positive and finite, got {v!r}")


def check_theta0(theta0) -> None:
    """ParameterError unless the initial hub angle is finite (plant_c's check_theta0)."""
    if not math.isfinite(theta0):
        raise ParameterError(f"parameter 'theta0' must be finite, got {theta0!r}")


@dataclass(frozen=True)
class PhysicalParams:
    length: float = 0.50            # m        link 2 of the paper's rig, 50 cm
    width: float = 0.0254           # m        2.54 cm
    thickness: float = 0.001587     # m        0.1587 cm
    # Effective modulus (calibrated: 1st closed-loop mode at 31.072 rad/s); the handbook value is
    # 69e9 Pa, this is 0.9083 x 69e9 and absorbs clamp compliance / the effective bending stiffness.
    youngs_modulus: float = 62671765511.58294   # Pa
    density: float = 2700.0         # kg/m^3   aluminium
    # Reflected motor + gear inertia: >~1.6 kg m^2 needed for the paper's light closed-loop damping.
    hub_inertia: float = 2.0        # kg m^2
    tip_mass: float = 0.0           # kg       none: a tip mass would break the clamped-free ratio 6.267
    motor_gain: float = 0.105839440212      # N m per unit input = 0.0528 * M00 (eq. 20)
    hub_friction: float = 0.12007163766475  # N m s/rad          = 0.0599 * M00 (eq. 20)
    n_modes: int = 2                # rigid + 2 flexible modes, as eq. (24)
    # Structural modal damping ratios; the first two calibrated to the paper's closed-loop damping
    # (5.3e-4 and 0.0166/194.74), the rest nominal.
    zetas: tuple = field(default=(0.00010571321872769834, 8.335636535505443e-05,
                                  1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3))

    def validated(self) -> "PhysicalParams":
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            check_positive(name, getattr(self, name))
        for name in ("hub_inertia", "tip_mass", "hub_friction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"parameter '{name}' must be non-negative and finite, got {v!r}")
        if not (math.isfinite(self.motor_gain) and self.motor_gain != 0):
            raise ParameterError(f"parameter 'motor_gain' must be finite and non-zero, got {self.motor_gain!r}")
        n = self.n_modes
        if (isinstance(n, bool) or not isinstance(n, numbers.Real) or not math.isfinite(n) or n != int(n)
                or not (1 <= n <= MAX_MODES)):
            raise ParameterError(f"parameter 'n_modes' must be an integer in 1..{MAX_MODES}, got {n!r}")
        if len(self.zetas) < int(n):
            raise ParameterError(f"parameter 'zetas' needs at least n_modes={int(n)} entries, got {len(self.zetas)}")
        for i, z in enumerate(self.zetas[: int(n)], start=1):
            if not (math.isfinite(z) and 0 <= z < 1):
                raise ParameterError(f"parameter 'zeta{i}' must be in [0, 1), got {z!r}")
        return self


DEFAULTS = PhysicalParams()
