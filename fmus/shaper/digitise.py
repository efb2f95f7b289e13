"""Put a shaper on a sampled controller's time grid without losing its zero (Murphy and Watanabe, 1992).

Rounding impulse times to the grid leaves about sin(wd dt / 2) of the vibration per time error dt.  The
Murphy-Watanabe split instead replaces an impulse A at t, t_k < t < t_k+1, by two on the neighbouring
samples whose combined response on the mode (wn, zeta) is exactly that of A at t:
    B_k   = A exp(-zeta wn (t_k - t))   sin(phi_1) / sin(phi_0 + phi_1)
    B_k+1 = A exp(-zeta wn (t_k+1 - t)) sin(phi_0) / sin(phi_0 + phi_1),
    phi_0 = wd (t - t_k),  phi_1 = wd (t_k+1 - t).
So V(wn) is unchanged (0 stays 0) and renormalising the amplitudes, a common factor, keeps it.

Several modes: the split is exact for one mode only, so a convolved multi-mode shaper is digitised per
mode (`digitise_design`): each mode's shaper is split with its own (wn, zeta), then they are convolved.
Grid shapers convolve onto the grid, and since V multiplies, every mode keeps V = 0 exactly.

The split's scalars are Python floats and the math module (the C library's exp and sin), in the order of
fmus/shaper/c/shaper_math.c, so the C shaper digitises to the same bits on any CPU (shapers.py says why).
"""
from __future__ import annotations

import math
from functools import reduce

import numpy as np

from .shapers import Shaper, ShaperError, _divide, _finite, check_mode, check_modes, convolve, mode_shapers

#: an impulse within this fraction of a period of a sample is taken to be on it
SNAP_TOL = 1e-9


def damped_frequency(wn: float, zeta: float) -> float:
    """wd = wn sqrt(1 - zeta^2) (rad/s), as digitise computes it."""
    return wn * math.sqrt(1.0 - zeta * zeta)


def period_fits(period: float, wd: float) -> bool:
    """A sample period can digitise a mode of damped frequency wd: it is shorter than half the damped
    period pi/wd (the split's two samples then straddle less than half a cycle)."""
    return wd * period < math.pi * (1 - 1e-9)


def _check_period(period, wd: float) -> float:
    if not (_finite(period) and period > 0):
        raise ShaperError(f"period must be finite and > 0 s, got {period!r}")
    if not period_fits(period, wd):
        raise ShaperError(f"period must be shorter than half the damped period pi/wd = {math.pi / wd:.6g} s "
                          f"to digitise, got {period!r}")
    return float(period)


# The C library's functions where the math module raises instead (the C twin computes on, and its
# impulse check refuses the non-finite result with the same message as Shaper's).
def _exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _sin(x: float) -> float:
    return math.sin(x) if math.isfinite(x) else math.nan


def _floor(x: float) -> float:
    return float(math.floor(x)) if math.isfinite(x) else x


def digitise(shaper: Shaper, wn: float, zeta: float, period: float) -> Shaper:
    """`shaper` moved onto multiples of `period` (s), exact for the mode (wn, zeta): impulses already on
    the grid stay, the others are split onto their two neighbouring samples.  Amplitudes are rescaled to
    the input shaper's sum (1 for designed shapers).  For a multi-mode shaper this keeps only the zero at
    (wn, zeta): use digitise_design."""
    wn, zeta = check_mode(wn, zeta)
    wd = damped_frequency(wn, zeta)
    period = _check_period(period, wd)
    sigma = zeta * wn
    ks, bs = [], []
    for t, a in zip(shaper.times.tolist(), shaper.amplitudes.tolist()):
        x = t / period
        k = _floor(x)
        frac = x - k
        if frac <= SNAP_TOL or frac >= 1.0 - SNAP_TOL:
            ks.append(float(round(x)))          # C's rint: halves to even, as round()
            bs.append(a)
            continue
        tk, tk1 = k * period, (k + 1.0) * period
        phi0, phi1 = wd * (t - tk), wd * (tk1 - t)
        den = _sin(phi0 + phi1)
        ks += [k, k + 1.0]
        bs += [_divide(a * _exp(-sigma * (tk - t)) * _sin(phi1), den),
               _divide(a * _exp(-sigma * (tk1 - t)) * _sin(phi0), den)]
    b = np.array(bs)
    return Shaper(np.array(ks) * period, b * (shaper.gain / b.sum()))


def on_grid(shaper: Shaper, period: float) -> Shaper:
    """The same shaper with each time recomputed as (integer) * period, to remove float drift after
    convolving grid shapers; raises if an impulse is more than SNAP_TOL periods off the grid."""
    x = shaper.times / period
    k = np.rint(x)
    if np.any(np.abs(x - k) > SNAP_TOL):
        raise ShaperError("shaper is not on the sample grid")
    return Shaper(k * period, shaper.amplitudes)


def digitise_design(type: str, modes, period: float, **options) -> Shaper:
    """design() for a sampled controller: each mode's shaper digitised with that mode's (wn, zeta), then
    convolved; all times are multiples of period and V = 0 is kept at every mode whose shaper has it."""
    shapers = mode_shapers(type, modes, **options)
    digital = [digitise(s, wn, z, period) for s, (wn, z) in zip(shapers, check_modes(modes))]
    return on_grid(reduce(convolve, digital), period)


__all__ = ["SNAP_TOL", "damped_frequency", "period_fits", "digitise", "on_grid", "digitise_design"]
