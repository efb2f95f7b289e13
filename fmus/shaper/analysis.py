"""How well a shaper cancels a mode: residual vibration, the 5 % insensitivity band, the cost of rounding.

Residual vibration (Singer and Seering), for impulses (A_i, t_i) on a mode (wn, zeta), wd = wn sqrt(1-zeta^2):
    V = exp(-zeta wn t_N) sqrt(C^2 + S^2) / sum(A),  C, S = sum A_i exp(zeta wn t_i) (cos, sin)(wd t_i)
i.e. the vibration left after the last impulse t_N as a fraction of that of a single impulse of the same
total size applied at t_N.  Convolved shapers multiply: V(a * b) = V(a) V(b).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .shapers import Shaper, ShaperError, _finite, check_mode


def _check_zeta_array(zeta) -> np.ndarray:
    z = np.asarray(zeta, dtype=float)
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise ShaperError(f"zeta must be in [0, 1), got {zeta!r}")
    return z


def residual_vibration(shaper: Shaper, wn, zeta):
    """V at frequency wn (rad/s, undamped; scalar or array) and damping zeta (broadcast with wn).
    Returns a float for scalar input, else an array of wn's broadcast shape."""
    w = np.asarray(wn, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ShaperError(f"wn must be finite and >= 0, got {wn!r}")
    z = _check_zeta_array(zeta)
    w, z = np.broadcast_arrays(w, z)
    t, a = shaper.times, shaper.amplitudes
    W, Z = w[..., None], z[..., None]
    wd = W * np.sqrt(1.0 - Z * Z)
    decay = np.exp(Z * W * (t - t[-1]))  # exp(-zeta wn t_N) folded in: no overflow for long shapers
    c = np.sum(a * decay * np.cos(wd * t), axis=-1)
    s = np.sum(a * decay * np.sin(wd * t), axis=-1)
    v = np.hypot(c, s) / abs(a.sum())
    return float(v) if v.ndim == 0 else v


def insensitivity_band(shaper: Shaper, wn: float, zeta: float, vlim: float = 0.05,
                       rel_tol: float = 1e-6, max_ratio: float = 100.0) -> tuple[float, float]:
    """Edges (w_lo, w_hi) in rad/s of the contiguous band around wn where V <= vlim (1 + rel_tol).

    The small tolerance is there because EI shapers touch vlim exactly at wn.  Found by a dense scan out
    from wn (step small against 1/duration, so no excursion of V is stepped over) and brentq at the first
    crossing.  If V(wn) itself exceeds the threshold, the band is empty: (wn, wn)."""
    from scipy.optimize import brentq

    wn, zeta = check_mode(wn, zeta)
    if not (_finite(vlim) and 0 < vlim < 1):
        raise ShaperError(f"vlim must be in (0, 1), got {vlim!r}")
    if not (_finite(rel_tol) and rel_tol >= 0):
        raise ShaperError(f"rel_tol must be >= 0, got {rel_tol!r}")
    thr = vlim * (1.0 + rel_tol)

    def f(w):
        return residual_vibration(shaper, w, zeta) - thr

    if f(wn) > 0:
        return wn, wn
    dw = min(1e-3 * wn, 0.02 / max(shaper.duration, 1e-300))
    chunk = 4096

    def edge(direction: int) -> float:
        w0 = wn
        limit = 0.0 if direction < 0 else max_ratio * wn
        while True:
            w = w0 + direction * dw * np.arange(1, chunk + 1)
            w = w[w > 0] if direction < 0 else w[w <= limit]
            if w.size == 0:
                if direction < 0:  # V(0) = 1 > thr, so the crossing is between w0 and 0
                    return brentq(f, 0.0, w0, xtol=1e-13 * wn, rtol=1e-14)
                raise ShaperError(f"V stays below {vlim} up to {max_ratio} wn: no upper band edge")
            over = np.nonzero(residual_vibration(shaper, w, zeta) > thr)[0]
            if over.size:
                k = over[0]
                inside = w0 if k == 0 else w[k - 1]
                return brentq(f, min(inside, w[k]), max(inside, w[k]), xtol=1e-13 * wn, rtol=1e-14)
            w0 = w[-1]

    return edge(-1), edge(+1)


def insensitivity(shaper: Shaper, wn: float, zeta: float, vlim: float = 0.05, rel_tol: float = 1e-6) -> float:
    """Width of the contiguous band around wn where V <= vlim, as a fraction of wn (0 if V(wn) > vlim)."""
    lo, hi = insensitivity_band(shaper, wn, zeta, vlim, rel_tol)
    return (hi - lo) / float(wn)


class RoundingCost(NamedTuple):
    """Residual vibration after rounding impulse times to a sample grid, and the rounded shaper."""

    vibration: float
    shaper: Shaper


def round_to_grid(shaper: Shaper, period: float) -> Shaper:
    """Each impulse moved to the nearest multiple of period (halves round up); amplitudes unchanged."""
    if not (_finite(period) and period > 0):
        raise ShaperError(f"period must be finite and > 0 s, got {period!r}")
    k = np.floor(shaper.times / period + 0.5)
    return Shaper(k * period, shaper.amplitudes)


def rounding_cost(shaper: Shaper, wn: float, zeta: float, period: float) -> RoundingCost:
    """What naive rounding to a sampled controller's grid costs at mode (wn, zeta): V of the rounded
    shaper (about sin(wd dt / 2) per time error dt), with the rounded shaper itself."""
    wn, zeta = check_mode(wn, zeta)
    r = round_to_grid(shaper, period)
    return RoundingCost(residual_vibration(r, wn, zeta), r)


__all__ = ["residual_vibration", "insensitivity_band", "insensitivity", "RoundingCost", "round_to_grid",
           "rounding_cost"]
