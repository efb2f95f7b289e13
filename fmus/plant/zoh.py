"""Exact zero-order-hold stepping of x' = A x + B u, scalar u (pure math, no FMI).

Bundled into the plant FMU's resources: no imports from other project packages.

Over a step of length h with u held constant:

    x(t + h) = Phi(h) x(t) + Gamma(h) u,    [[Phi, Gamma], [0, 1]] = expm([[A, B], [0, 0]] h)

The exponential is linalg.expm (degree-13 Pade with scaling and squaring, the twin of fmus/c/linalg.c's
la_expm) of the matrix with entries A_ij h and B_i h, and the step is, per state i,
s = Gamma_i u, then s += Phi_ij x_j for j in order: plant_c's update_zoh and model_do_step, operation for
operation, so both plants give the same bits.  Phi and Gamma are computed once per distinct step size
(a dict keyed by float(h), cleared if it reaches 256 sizes); h = 0 gives Phi = I, Gamma = 0.

The step runs every millisecond, so for each step size it is compiled into one Python function with
Phi and Gamma written in as constants and each row's sum unrolled (``compile_step``): the same float
operations in the same order as the loop above (Python evaluates ``a + b * c + ...`` left to right and
never fuses), three to four times faster than that loop (about 0.6 vs 2.8 us for 6 states, 4.8 vs 14 us
for 18; tests/test_plant_math.py checks the two agree bit for bit).
"""
from __future__ import annotations

import math

import numpy as np

from . import linalg

__all__ = ["ZohStepper", "ZohError", "compile_step", "zoh_matrices"]


class ZohError(ValueError):
    """The matrix exponential of a step failed (linalg.expm: not finite, or a singular Pade denominator)."""


def _as_lists(A, B) -> tuple[list[list[float]], list[float]]:
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, got shape {A.shape}")
    B = np.asarray(B, dtype=float)
    if B.shape not in ((n,), (n, 1)):
        raise ValueError(f"B must be one column of {n} rows (a scalar input), got shape {B.shape}")
    return A.tolist(), B.reshape(n).tolist()


def _exact(A: list[list[float]], B: list[float], h: float) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """(Phi rows, Gamma) as tuples of floats, for step h >= 0 (plant_c's update_zoh)."""
    h = float(h)
    if not (math.isfinite(h) and h >= 0):
        raise ValueError(f"step size must be finite and >= 0, got {h!r}")
    n = len(A)
    if h == 0.0:
        return tuple(tuple(1.0 if i == j else 0.0 for j in range(n)) for i in range(n)), (0.0,) * n
    aug = [[a * h for a in row] + [b * h] for row, b in zip(A, B)] + [[0.0] * (n + 1)]
    try:
        E = linalg.expm(aug)
    except linalg.LinalgError as error:    # the message of plant_c, which cannot say more
        raise ZohError(f"the matrix exponential for step size {h!r} failed") from error
    return tuple(tuple(E[i][:n]) for i in range(n)), tuple(E[i][n] for i in range(n))


def compile_step(Phi, Gamma):
    """The function (x, u) -> [Gamma_i u + Phi_i0 x_0 + Phi_i1 x_1 + ... for each i], a new list, with
    Phi and Gamma inlined.  A constant is written as its repr, which reads back as the same float (Phi and
    Gamma are finite: linalg.expm checks); a negative one as a negative literal, folded exactly."""
    if not all(math.isfinite(v) for row in (*Phi, Gamma) for v in row):
        raise ValueError("Phi and Gamma must be finite")
    names = [f"x{j}" for j in range(len(Gamma))]
    rows = [" + ".join([f"{float(g)!r} * u"] + [f"{float(a)!r} * {xj}" for a, xj in zip(row, names)])
            for g, row in zip(Gamma, Phi)]
    source = (f"def step(x, u):\n"
              f"    {', '.join(names)}, = x\n"
              f"    return [\n        " + ",\n        ".join(rows) + ",\n    ]\n")
    namespace: dict = {}
    exec(compile(source, "<zoh step>", "exec"), namespace)   # noqa: S102 - our own text: floats and names
    return namespace["step"]


def zoh_matrices(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma), shapes (n, n) and (n, 1), of the zero-order-hold discretisation for step h >= 0."""
    Phi, Gamma = _exact(*_as_lists(A, B), h)
    return np.array(Phi, dtype=float).reshape(len(Gamma), len(Gamma)), np.array(Gamma, dtype=float).reshape(-1, 1)


class ZohStepper:
    """x <- Phi(h) x + Gamma(h) u for a scalar input u, Phi/Gamma cached per step size."""

    MAX_CACHED = 256

    def __init__(self, A, B):
        self._A, self._B = _as_lists(A, B)
        self.n = len(self._B)
        self._cache: dict[float, tuple] = {}    # h -> (Phi rows, Gamma, compiled step)

    def _entry(self, h: float):
        key = float(h)
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) >= self.MAX_CACHED:   # variable step sizes: bound the memory
                self._cache.clear()
            Phi, Gamma = _exact(self._A, self._B, key)
            hit = self._cache[key] = (Phi, Gamma, compile_step(Phi, Gamma))
        return hit

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) for step h as arrays, shapes (n, n) and (n, 1)."""
        Phi, Gamma, _ = self._entry(h)
        return np.array(Phi, dtype=float).reshape(self.n, self.n), np.array(Gamma, dtype=float).reshape(-1, 1)

    def step(self, x, u, h: float) -> list[float]:
        """x(t + h) for u held over the step, a new list (x: a list or array of n floats).

        Per state i: Gamma_i u + Phi_i0 x_0 + Phi_i1 x_1 + ..., summed left to right (plant_c's
        model_do_step)."""
        step = self._entry(h)[2]
        if isinstance(x, np.ndarray):
            x = x.tolist()
        return step(x, float(u))

    def clear_cache(self) -> None:
        self._cache.clear()
