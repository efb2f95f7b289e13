"""Apply a shaper to a command: the shaped command is the command convolved with the impulse train,
r(t) = sum_i A_i c(t - t_i).  Steps become staircases (the paper's Tables 2 and 3), ramps stay ramps.
"""
from __future__ import annotations

import numpy as np

from .shapers import Shaper, ShaperError

#: a command event within this many seconds of an evaluation time counts as having happened
TIME_TOL = 1e-9


def step_levels(shaper: Shaper, amplitude: float) -> np.ndarray:
    """Command level just after each impulse time of a shaped step (cumulative sums of the amplitudes
    times the step): with shaper.times, the paper's Table 2/3 format."""
    return amplitude * np.cumsum(shaper.amplitudes)


def shaped_step(shaper: Shaper, amplitude: float, t, tol: float = TIME_TOL):
    """Shaped step of size `amplitude` applied at t = 0, at times t (the level at t_i includes impulse i)."""
    tt = np.asarray(t, dtype=float)
    on = (tt[..., None] >= shaper.times - tol)
    r = amplitude * np.sum(shaper.amplitudes * on, axis=-1)
    return float(r) if r.ndim == 0 else r


def shaped_ramp(shaper: Shaper, slope: float, t, t0: float = 0.0):
    """Shaped ramp slope * max(0, t - t0): piecewise linear, reaching slope (t - t0 - sum A_i t_i) once the
    last impulse has passed (a delay of the shaper's mean time)."""
    tt = np.asarray(t, dtype=float)
    r = slope * np.sum(shaper.amplitudes * np.maximum(0.0, tt[..., None] - t0 - shaper.times), axis=-1)
    return float(r) if r.ndim == 0 else r


def shape_sampled(shaper: Shaper, t_grid, values, t_eval=None, tol: float = TIME_TOL) -> np.ndarray:
    """Shape a sampled, zero-order-held command: c(t) = values[k] for t_grid[k] <= t < t_grid[k+1]
    (values[-1] after the last sample, values[0] before the first), r(t) = sum_i A_i c(t - t_i).

    Evaluated at t_eval (default the grid itself) exactly, with no resampling, so it stays exact when the
    impulse times are not multiples of the grid step.  Between grid points r is still piecewise
    constant, but it may change at the off-grid instants t_k + t_i.  `values` may have trailing
    dimensions (one signal per column)."""
    tg = np.asarray(t_grid, dtype=float).reshape(-1)
    vals = np.asarray(values, dtype=float)
    if tg.size == 0 or vals.shape[:1] != tg.shape:
        raise ShaperError(f"t_grid and values must have the same (non-zero) length, got {tg.size} and "
                          f"{vals.shape[:1]}")
    if not np.all(np.isfinite(tg)) or np.any(np.diff(tg) <= 0):
        raise ShaperError("t_grid must be finite and strictly increasing")
    te = tg if t_eval is None else np.asarray(t_eval, dtype=float).reshape(-1)
    tau = te[:, None] - shaper.times[None, :]
    idx = np.searchsorted(tg, tau + tol, side="right") - 1
    idx = np.clip(idx, 0, tg.size - 1)
    return np.einsum("j,ij...->i...", shaper.amplitudes, vals[idx])


__all__ = ["TIME_TOL", "step_levels", "shaped_step", "shaped_ramp", "shape_sampled"]
