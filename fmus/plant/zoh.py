"""Exact zero-order-hold stepping of x' = A x + B u (pure numpy/scipy, no FMI).

Bundled into the plant FMU's resources: no imports from other project packages.

Over a step of length h with u held constant:

    x(t + h) = Phi(h) x(t) + Gamma(h) u,    [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h)

(scipy.linalg.expm).  Phi and Gamma are computed once per distinct step size (a dict keyed by float(h)),
so stepping is deterministic (the cache is cleared if it reaches 256 step sizes) and, for a fixed h, one small matrix-vector product.  h = 0 gives Phi = I,
Gamma = 0.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

__all__ = ["ZohStepper", "zoh_matrices"]


def zoh_matrices(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of the zero-order-hold discretisation of (A, B) for step h >= 0."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    if B.ndim == 1:
        B = B.reshape(n, 1)
    m = B.shape[1]
    h = float(h)
    if not (math.isfinite(h) and h >= 0):
        raise ValueError(f"step size must be finite and >= 0, got {h!r}")
    if h == 0.0:
        return np.eye(n), np.zeros((n, m))
    Mbig = np.zeros((n + m, n + m))
    Mbig[:n, :n] = A * h
    Mbig[:n, n:] = B * h
    E = expm(Mbig)
    return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])


class ZohStepper:
    """x <- Phi(h) x + Gamma(h) u for a scalar (or length-m) input u, Phi/Gamma cached per step size."""

    MAX_CACHED = 256

    def __init__(self, A, B):
        self.A = np.array(A, dtype=float)
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {self.A.shape}")
        B = np.array(B, dtype=float)
        self.B = B.reshape(n, 1) if B.ndim == 1 else B
        if self.B.shape[0] != n:
            raise ValueError(f"B must have {n} rows, got shape {self.B.shape}")
        self.n = n
        self.m = self.B.shape[1]
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._tmp = np.empty(n)

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) for step h (cached; Gamma has shape (n, m))."""
        key = float(h)
        hit = self._cache.get(key)
        if hit is None:
            if len(self._cache) >= self.MAX_CACHED:   # variable step sizes: bound the memory
                self._cache.clear()
            hit = zoh_matrices(self.A, self.B, key)
            self._cache[key] = hit
        return hit

    def step(self, x, u, h: float, out: np.ndarray | None = None) -> np.ndarray:
        """x(t + h) for u held over the step.  Writes into ``out`` if given (may not alias x)."""
        Phi, Gamma = self.matrices(h)
        x = np.asarray(x, dtype=float)
        if out is None:
            out = np.empty(self.n)
        np.dot(Phi, x, out=out)
        if self.m == 1:
            np.multiply(Gamma[:, 0], float(u), out=self._tmp)
        else:
            np.dot(Gamma, np.asarray(u, dtype=float).reshape(self.m), out=self._tmp)
        out += self._tmp
        return out

    def step_inplace(self, x: np.ndarray, u, h: float) -> np.ndarray:
        """Advance the float64 array x in place (no allocation) and return it."""
        Phi, Gamma = self.matrices(h)
        np.dot(Phi, x, out=self._tmp)
        x[:] = self._tmp
        if self.m == 1:
            np.multiply(Gamma[:, 0], float(u), out=self._tmp)
        else:
            np.dot(Gamma, np.asarray(u, dtype=float).reshape(self.m), out=self._tmp)
        x += self._tmp
        return x

    def clear_cache(self) -> None:
        self._cache.clear()
