"""Input-shaper registry: impulse sequences that cancel the vibration of lightly damped modes.

One short function per shaper maps one mode (wn = undamped natural frequency in rad/s, zeta in [0, 1))
to (amplitudes, times); the registry `SHAPERS` is a list of small records and everything looks a shaper
up by name; `design` convolves one shaper per mode.  Pure numpy with relative imports only, so the
package can be copied into an FMU's resources under another name.

Every number of a design is computed as fmus/shaper/c/shaper_math.c computes it, so the Python and the C
shaper give the same bits on any CPU: scalars with Python floats and the math module (the C library's
exp, pow, sin, sqrt: numpy's own exp and power take SIMD paths that round differently by an ulp in a few
per cent of the cases, and a BLAS matrix product may fuse multiply-adds), in the C's order; numpy only
for the impulse arrays, where its operations are exact IEEE ones or the pairwise sums the C repeats.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import reduce
from math import comb
from typing import Callable, Iterable

import numpy as np

#: impulses closer than this (s) are one impulse
MERGE_TOL = 1e-12
#: default vibration limit of the extra-insensitive shapers (5 %)
DEFAULT_VTOL = 0.05


class ShaperError(ValueError):
    """A bad shaper request or impulse list; the message names the culprit in one line."""


@dataclass(frozen=True, eq=False)
class Shaper:
    """An impulse sequence, kept canonical so shapers compare and convolve simply.

    On construction times are sorted ascending, impulses within MERGE_TOL s merged (at the earliest
    time), exact-zero amplitudes dropped, and the arrays made read-only.  Validated: 1-D, same length,
    finite, times >= 0, non-zero sum.  Designed shapers have amplitudes summing to 1 (unit static gain);
    `from_impulses(..., normalise=False)` may keep another gain.
    """

    times: np.ndarray
    amplitudes: np.ndarray

    def __post_init__(self):
        t = np.array(self.times, dtype=float).reshape(-1)
        a = np.array(self.amplitudes, dtype=float).reshape(-1)
        if t.shape != a.shape:
            raise ShaperError(f"times and amplitudes differ in length ({t.size} vs {a.size})")
        if t.size == 0:
            raise ShaperError("a shaper needs at least one impulse")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a))):
            raise ShaperError("impulse times and amplitudes must be finite")
        if np.any(t < 0):
            raise ShaperError(f"impulse times must be >= 0, got {float(t.min())!r}")
        order = np.argsort(t, kind="stable")
        t, a = t[order], a[order]
        # merge clusters: a new impulse starts when it lies more than MERGE_TOL after the cluster's start
        starts = [0]
        for i in range(1, t.size):
            if t[i] - t[starts[-1]] > MERGE_TOL:
                starts.append(i)
        t = t[starts]
        a = np.add.reduceat(a, starts)
        keep = a != 0.0
        t, a = t[keep], a[keep]
        if t.size == 0 or abs(a.sum()) <= 1e-12 * np.abs(a).sum():
            raise ShaperError("impulse amplitudes must have a non-zero sum")
        t.flags.writeable = False
        a.flags.writeable = False
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "amplitudes", a)

    @property
    def duration(self) -> float:
        """Time of the last impulse (s): how much the shaper lengthens any command that starts at 0."""
        return float(self.times[-1])

    @property
    def gain(self) -> float:
        """Sum of the amplitudes (1 for designed shapers): the static gain."""
        return float(self.amplitudes.sum())

    def __len__(self) -> int:
        return int(self.times.size)

    def __repr__(self) -> str:
        pairs = ", ".join(f"{t:.6g}:{a:.6g}" for t, a in zip(self.times, self.amplitudes))
        return f"Shaper({pairs})"


# --------------------------------------------------------------------------- validation helpers

def _finite(x) -> bool:
    try:
        return bool(np.isfinite(float(x)))
    except (TypeError, ValueError):
        return False


def check_mode(wn, zeta, index: int | None = None) -> tuple[float, float]:
    """Validate one mode; errors name the parameter ('zeta1 must be in [0, 1), got 1.2')."""
    sfx = "" if index is None else str(index)
    if not (_finite(wn) and float(wn) > 0):
        raise ShaperError(f"wn{sfx} must be finite and > 0 rad/s, got {wn!r}")
    if not (_finite(zeta) and 0.0 <= float(zeta) < 1.0):
        raise ShaperError(f"zeta{sfx} must be in [0, 1), got {zeta!r}")
    return float(wn), float(zeta)


def check_modes(modes) -> list[tuple[float, float]]:
    """Validate a list of (wn, zeta) pairs (modes numbered from 1 in error messages)."""
    try:
        pairs = [tuple(m) for m in modes]
    except TypeError:
        raise ShaperError("modes must be a list of (wn, zeta) pairs") from None
    if not pairs:
        raise ShaperError("modes must contain at least one (wn, zeta) pair")
    for m in pairs:
        if len(m) != 2:
            raise ShaperError(f"modes must be a list of (wn, zeta) pairs, got item {m!r}")
    return [check_mode(wn, z, i) for i, (wn, z) in enumerate(pairs, start=1)]


def _check_vtol(vtol) -> float:
    if not (_finite(vtol) and 0.0 < float(vtol) < 1.0):
        raise ShaperError(f"vtol must be in (0, 1), got {vtol!r}")
    return float(vtol)


# --------------------------------------------------------------------------- one function per shaper
# Each returns (amplitudes, times) for ONE mode; wn is the undamped natural frequency (rad/s).

def _divide(a: float, b: float) -> float:
    """a / b as the C computes it: inf or nan for b = 0 (where Python raises).  Only a wn so small that
    wd underflows to 0 divides by zero; the impulse check then refuses the result, as in C."""
    try:
        return a / b
    except ZeroDivisionError:
        return math.nan if a == 0.0 or math.isnan(a) else math.copysign(math.inf, a) * math.copysign(1.0, b)


def _damped(wn: float, zeta: float) -> tuple[float, float]:
    """(wd, K): damped frequency and the per-half-period decay K = exp(-zeta pi / sqrt(1 - zeta^2))."""
    df = math.sqrt(1.0 - zeta * zeta)
    return wn * df, math.exp(-zeta * math.pi / df)


def zvn(wn: float, zeta: float, n: int):
    """ZV^n family (n=1 ZV, 2 ZVD, 3 ZVDD): A_i = C(n,i) K^i / (1+K)^n at t_i = i pi / wd.

    Each extra 'D' sets one more derivative of the vibration with respect to frequency to zero at wn,
    buying robustness for one more half period of delay."""
    wd, K = _damped(wn, zeta)
    amps = [comb(n, i) * math.pow(K, i) / math.pow(1.0 + K, n) for i in range(n + 1)]
    return np.array(amps), np.array([_divide(i * math.pi, wd) for i in range(n + 1)])


def zv(wn, zeta):
    """Smith's two-impulse shaper, eqs. (16)-(19): 1/(1+K), K/(1+K) at 0, pi/wd."""
    return zvn(wn, zeta, 1)


def zvd(wn, zeta):
    """Table 1 of the paper (Singer and Seering): 1, 2K, K^2 over (1+K)^2 at 0, T/2, T."""
    return zvn(wn, zeta, 2)


def zvdd(wn, zeta):
    """Four impulses 1, 3K, 3K^2, K^3 over (1+K)^3: ZV convolved with itself three times."""
    return zvn(wn, zeta, 3)


def _ei_fit(zeta: float, vtol: float):
    """Singhose's curve fits for the damped EI shaper (as in Klipper's shaper_defs), in fractions of the
    damped period, with the constant terms replaced by the exact undamped solution
    ((1+V)/4, 1/2, (1+V)/4) so that zeta = 0 is exact; the fitted damping terms are kept."""
    z, v = zeta, vtol
    a1 = (1 + v) / 4 + ((0.80008 + 1.23328 * v) + (0.49599 + 3.17316 * v) * z) * z
    a3 = (1 + v) / 4 + ((-0.83249 + 1.41498 * v) + (0.85181 - 4.90094 * v) * z) * z
    t2 = 0.5 + (((0.46159 + 8.57843 * v) * v)
                + (((4.26169 - 108.644 * v) * v) + ((1.75601 + 336.989 * v) * v) * z) * z) * z
    return a1, a3, t2


# The EI constraints are solved by the same arithmetic in Python and in C (fmus/shaper/c/shaper_math.c
# ei_solve): plain IEEE doubles and the C library's exp/sin/cos/sqrt/acos (which Python's math module
# calls), explicit loops in a fixed order (no numpy reductions, no builtin sum: Python 3.12 made it
# compensated), no complex type, so both give the same bits.
#: continuation in zeta from the exact undamped solution, at most this much per level
_EI_ZETA_STEP = 0.05
#: Newton iterations per continuation level, and step halvings per iteration
_EI_MAX_ITERATIONS = 50
_EI_MAX_HALVINGS = 30


def _ei_terms(r: float, a, g, h, zeta: float, s: float):
    """The phasor W(r) = sum a_i exp(r mu_i), mu_i = g_i + j h_i, its r-derivative Wr = sum a_i mu_i
    exp(r mu_i), and the derivatives of W and Wr with respect to (b1, b3, t2, t3); complex numbers as
    (re, im) pairs.  a = (b1, 1 - b1 - b3, b3) at t = (0, t2, t3), g_i = zeta (t_i - t3), h_i = s t_i."""
    e_re, e_im, m_re, m_im = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3
    w_re = w_im = wr_re = wr_im = 0.0
    for i in range(3):
        m = math.exp(r * g[i])
        e_re[i] = m * math.cos(r * h[i])
        e_im[i] = m * math.sin(r * h[i])
        m_re[i] = g[i] * e_re[i] - h[i] * e_im[i]          # mu_i E_i
        m_im[i] = g[i] * e_im[i] + h[i] * e_re[i]
        w_re += a[i] * e_re[i]
        w_im += a[i] * e_im[i]
        wr_re += a[i] * m_re[i]
        wr_im += a[i] * m_im[i]
    # d mu_i / d t2 = (zeta + j s) for i = 1; d mu_i / d t3 = -zeta (i = 0, 1), j s (i = 2)
    c = a[1] * r
    w_t2 = (c * zeta * e_re[1] - c * s * e_im[1], c * zeta * e_im[1] + c * s * e_re[1])
    w_t3 = (r * (-zeta * (a[0] * e_re[0] + a[1] * e_re[1]) - a[2] * s * e_im[2]),
            r * (-zeta * (a[0] * e_im[0] + a[1] * e_im[1]) + a[2] * s * e_re[2]))
    dw = ((e_re[0] - e_re[1], e_im[0] - e_im[1]), (e_re[2] - e_re[1], e_im[2] - e_im[1]), w_t2, w_t3)
    # (1 + r mu_i) E_i, for the derivatives of Wr
    p_re = [e_re[i] + r * m_re[i] for i in range(3)]
    p_im = [e_im[i] + r * m_im[i] for i in range(3)]
    wr_t2 = (a[1] * (zeta * p_re[1] - s * p_im[1]), a[1] * (zeta * p_im[1] + s * p_re[1]))
    wr_t3 = (-zeta * (a[0] * p_re[0] + a[1] * p_re[1]) - a[2] * s * p_im[2],
             -zeta * (a[0] * p_im[0] + a[1] * p_im[1]) + a[2] * s * p_re[2])
    dwr = ((m_re[0] - m_re[1], m_im[0] - m_im[1]), (m_re[2] - m_re[1], m_im[2] - m_im[1]), wr_t2, wr_t3)
    return (w_re, w_im), (wr_re, wr_im), dw, dwr


def _ei_equations(x, zeta: float, vtol: float):
    """Residuals F (6) and Jacobian J (6 x 6) of the EI constraints at x = (b1, b3, t2, t3, r_lo, r_hi),
    or None when they are not finite: W(r_lo) = 0, W(r_hi) = 0 (real and imaginary parts),
    |W(1)|^2 = vtol^2 and Re(conj(W(1)) Wr(1)) = 0 (the hump of V sits on wn)."""
    b1, b3, t2, t3, rl, rh = x
    s = math.sqrt(1.0 - zeta * zeta)
    a = (b1, 1.0 - b1 - b3, b3)
    t = (0.0, t2, t3)
    g = tuple(zeta * (t[i] - t3) for i in range(3))
    h = tuple(s * t[i] for i in range(3))
    F, J = [], []
    try:
        for r, column in ((rl, 4), (rh, 5)):
            w, wr, dw, _ = _ei_terms(r, a, g, h, zeta, s)
            for part in (0, 1):
                row = [dw[0][part], dw[1][part], dw[2][part], dw[3][part], 0.0, 0.0]
                row[column] = wr[part]
                F.append(w[part])
                J.append(row)
        w, wr, dw, dwr = _ei_terms(1.0, a, g, h, zeta, s)
    except OverflowError:      # math.exp overflowed (C: inf, caught by the finiteness test below)
        return None
    F.append((w[0] * w[0] + w[1] * w[1]) - vtol * vtol)
    J.append([2.0 * (w[0] * dw[k][0] + w[1] * dw[k][1]) for k in range(4)] + [0.0, 0.0])
    F.append(w[0] * wr[0] + w[1] * wr[1])
    J.append([(dw[k][0] * wr[0] + dw[k][1] * wr[1]) + (w[0] * dwr[k][0] + w[1] * dwr[k][1])
              for k in range(4)] + [0.0, 0.0])
    if not all(math.isfinite(v) for v in F) or not all(math.isfinite(v) for row in J for v in row):
        return None
    return F, J


def _solve_linear(J, F):
    """dx with J dx = -F by Gaussian elimination with partial pivoting (first largest pivot), or None
    if J is singular."""
    n = len(F)
    m = [list(J[i]) + [-F[i]] for i in range(n)]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(m[i][k]) > abs(m[p][k]):
                p = i
        if m[p][k] == 0.0:
            return None
        m[k], m[p] = m[p], m[k]
        for i in range(k + 1, n):
            f = m[i][k] / m[k][k]
            for j in range(k, n + 1):
                m[i][j] = m[i][j] - f * m[k][j]
    dx = [0.0] * n
    for i in range(n - 1, -1, -1):
        acc = m[i][n]
        for j in range(i + 1, n):
            acc = acc - m[i][j] * dx[j]
        dx[i] = acc / m[i][i]
    return dx


def _norm(v) -> float:
    acc = 0.0
    for x in v:
        acc += x * x
    return math.sqrt(acc)


def _ei_inside(x, td: float) -> bool:
    """The region the EI branch lives in (keeps exp finite): amplitudes below 2, times in (0, 4 td),
    zero frequencies in (0, 4) wn."""
    return (abs(x[0]) < 2.0 and abs(x[1]) < 2.0 and 0.0 < x[2] < 4.0 * td and 0.0 < x[3] < 4.0 * td
            and 0.0 < x[4] < 4.0 and 0.0 < x[5] < 4.0)


def _ei_newton(x, zeta: float, vtol: float):
    """Damped Newton from x to the EI solution at this zeta (halving the step until the residual norm
    falls), run until a full step is below 1e-13 of the unknowns: machine precision, since the
    convergence is quadratic.  None if it leaves the region, stalls or does not converge."""
    td = 2.0 * math.pi / math.sqrt(1.0 - zeta * zeta)
    if not _ei_inside(x, td):
        return None
    fj = _ei_equations(x, zeta, vtol)
    if fj is None:
        return None
    F, J = fj
    for _ in range(_EI_MAX_ITERATIONS):
        dx = _solve_linear(J, F)
        if dx is None:
            return None
        f0 = _norm(F)
        lam = 1.0
        for _ in range(_EI_MAX_HALVINGS):
            trial = [x[i] + lam * dx[i] for i in range(6)]
            fj = _ei_equations(trial, zeta, vtol) if _ei_inside(trial, td) else None
            if fj is not None and (_norm(fj[0]) <= (1.0 - 1e-4 * lam) * f0 or f0 < 1e-13):
                break
            lam = 0.5 * lam
        else:
            return None
        x, (F, J) = trial, fj
        big = 1.0
        step = 0.0
        for i in range(6):
            big = max(big, abs(x[i]))
            step = max(step, abs(dx[i]))
        if lam == 1.0 and step <= 1e-13 * big:
            return x
    return None


def _ei_solve(zeta: float, vtol: float, a1: float, a3: float, t2: float):
    """Solve the EI constraints (Singhose, Seering, Singer 1994) to machine precision.

    Unknowns b1 = A1, b3 = A3, t2, t3 and the two zero frequencies r_lo, r_hi (units: wn = 1); the
    equations are _ei_equations'.  Continuation in zeta (levels of at most _EI_ZETA_STEP) from the
    exact undamped solution ((1+V)/4, (1+V)/4, pi, 2 pi, r0, 2 - r0), Newton at each level.  Accepted
    only on the branch of Singhose's fits (a1, a3, t2: amplitudes within 0.1, times within 10 % of the
    period), with residuals below 1e-10, positive amplitudes, 0 < t2 < t3 and r_lo < 1 < r_hi.  Returns (amplitudes, times)
    with times in units of 1/wn, or None."""
    r0 = math.acos(-(1.0 - vtol) / (1.0 + vtol)) / math.pi  # undamped zero below wn
    x = [(1.0 + vtol) / 4.0, (1.0 + vtol) / 4.0, math.pi, 2.0 * math.pi, r0, 2.0 - r0]
    levels = max(1, math.ceil(zeta / _EI_ZETA_STEP))
    for k in range(1, levels + 1):
        x = _ei_newton(x, zeta if k == levels else zeta * k / levels, vtol)
        if x is None:
            return None
    b1, b3, t2_, t3_, rl, rh = x
    td = 2.0 * math.pi / math.sqrt(1.0 - zeta * zeta)
    amps = (b1, 1.0 - b1 - b3, b3)
    fits = (a1, 1.0 - a1 - a3, a3)
    near = (max(abs(amps[i] - fits[i]) for i in range(3)) < 0.1
            and abs(t2_ - t2 * td) < 0.1 * td and abs(t3_ - td) < 0.1 * td)  # the fits' branch
    fj = _ei_equations(x, zeta, vtol)
    residual = 0.0 if fj is None else max(abs(f) for f in fj[0])
    if not (fj is not None and residual < 1e-10 and near and min(amps) > 0.0 and 0.0 < t2_ < t3_
            and rl < 1.0 < rh):
        return None
    return np.array(amps), np.array([0.0, t2_, t3_])


def ei(wn, zeta, vtol: float = DEFAULT_VTOL, exact: bool = True):
    """Singhose's extra-insensitive shaper: vibration held at vtol on wn (a hump with zero slope there),
    zero on either side, so the <= vtol band is much wider than ZVD's for the same duration.

    zeta = 0: exactly (1+V)/4, (1-V)/2, (1+V)/4 at 0, T/2, T.  Damped, with exact=True: the EI constraints
    solved to machine precision (_ei_solve, bit for bit what the C shaper computes) on the branch of
    Singhose's curve fits, so that V(wn) = vtol exactly (needed for a clean 5 % band); where that branch
    has no solution (large zeta with large vtol: _ei_limits) a ShaperError.  exact=False returns the fits
    (anchored at the exact undamped values) as they are."""
    vtol = _check_vtol(vtol)
    if zeta == 0.0:
        T = 2.0 * math.pi / wn
        return np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4]), np.array([0.0, T / 2, T])
    a1, a3, t2 = _ei_fit(zeta, vtol)
    if exact:
        sol = _ei_solve(zeta, vtol, a1, a3, t2)
        if sol is None:
            raise ShaperError(f"ei: cannot solve the EI constraints for zeta={zeta!r}, vtol={vtol!r}; "
                              "use exact=False for the curve fits")
        amps, tau = sol
        return amps, np.array([t / wn for t in tau.tolist()])
    td = _divide(2.0 * math.pi, wn * math.sqrt(1.0 - zeta * zeta))
    return np.array([a1, 1.0 - a1 - a3, a3]), np.array([0.0, t2 * td, td])


def _ei_limits(zeta: float, vtol: float):
    """Where the (exact) EI of one mode does not exist: (argument, requirement) or None.  The EI solve is
    the test (the branch ends at a zeta that depends on vtol: 0.5 < zeta_max < 0.6 for 5 %)."""
    if zeta != 0.0 and _ei_solve(zeta, vtol, *_ei_fit(zeta, vtol)) is None:
        return "zeta", (f"must be small enough for a damped EI shaper with vtol={vtol!r} (its constraints have "
                        f"no solution on the branch of Singhose's fits), got {zeta!r}")
    return None


# Singhose's fits for the two-hump EI (V_tol = 5 %), as in Klipper's get_2hump_ei_shaper: each row is
# the cubic in zeta (constant first) for one impulse; times in undamped periods 2 pi / wn.
_EI2_T = ((0.0, 0.0, 0.0, 0.0),
          (0.49890, 0.16270, -0.54262, 6.16180),
          (0.99748, 0.18382, -1.58270, 8.17120),
          (1.49920, -0.09297, -0.28338, 1.85710))
_EI2_A = ((0.16054, 0.76699, 2.26560, -1.22750),
          (0.33911, 0.45081, -2.58080, 1.73650),
          (0.34089, -0.61533, -0.68765, 0.42261),
          (0.15997, -0.60246, 1.00280, -0.93145))

#: The damped two-hump EI (Singhose's cubic fits) holds for zeta up to this.  Measured (tests/
#: test_shaper_math.py): on [0, 0.3] V(wn) <= 0.34 % and both humps within 8 % of 5 %; beyond, the fits
#: drift off the shaper (zeta 0.35: V(wn) 0.7 %; 0.4: V(wn) 2.5 %, humps 3.7 %) and then stop being one:
#: from zeta = 0.41150 the third amplitude is negative, from 0.47043 the last two impulse times cross.
EI2_MAX_ZETA = 0.3


def ei2_undamped(vtol: float = DEFAULT_VTOL):
    """Exact undamped two-hump EI (Singhose): A1 = (3X^2 + 2X + 3V^2) / (16X), X = (V^2 (sqrt(1-V^2)+1))^(1/3),
    amplitudes A1, 1/2 - A1, 1/2 - A1, A1 at 0, 1/2, 1, 3/2 periods (returned in periods)."""
    v2 = math.pow(vtol, 2.0)
    X = math.pow(v2 * (math.sqrt(1.0 - v2) + 1.0), 1.0 / 3.0)
    a1 = (3.0 * X * X + 2.0 * X + 3.0 * v2) / (16.0 * X)
    return np.array([a1, 0.5 - a1, 0.5 - a1, a1]), np.array([0.0, 0.5, 1.0, 1.5])


def _ei2_limits(zeta: float, vtol: float):
    """Where the two-hump EI of one mode does not exist: (argument, requirement) or None.  Undamped it is
    exact for any vtol; damped it is Singhose's fits, made for vtol = 5 % and holding up to EI2_MAX_ZETA."""
    if zeta == 0.0:
        return None
    if abs(vtol - DEFAULT_VTOL) > 1e-12:
        return "vtol", (f"must be {DEFAULT_VTOL} for a damped mode (Singhose's fits exist for vtol = 0.05 only), "
                        f"got {vtol!r} with zeta={zeta!r}")
    if not zeta <= EI2_MAX_ZETA:
        return "zeta", (f"must be at most {EI2_MAX_ZETA} (the range of Singhose's fits: beyond it V(wn) and the "
                        f"humps drift off, and from 0.4115 an amplitude is negative), got {zeta!r}")
    return None


def ei2(wn, zeta, vtol: float = DEFAULT_VTOL):
    """Two-hump EI: V(wn) = 0 between two humps of height vtol, for a wider band still.

    zeta = 0 is the exact solution for any vtol.  Damped uses Singhose's cubic fits (as in Klipper's
    2hump_ei), which exist for vtol = 5 % only, with the constant terms replaced by the exact undamped
    solution and amplitudes renormalised to sum 1, for zeta <= EI2_MAX_ZETA (see there: V(wn) <= 0.34 %,
    humps within 8 % of 5 %).  Damped with another vtol, or beyond EI2_MAX_ZETA, raises ShaperError
    (carrying the 5 % damping terms over to another vtol is off by up to 2x in the humps)."""
    vtol = _check_vtol(vtol)
    a0, t0 = ei2_undamped(vtol)
    if zeta == 0.0:
        return a0, np.array([t * (2.0 * math.pi / wn) for t in t0.tolist()])
    why = _ei2_limits(zeta, vtol)
    if why is not None:
        raise ShaperError(f"ei2: {why[0]} {why[1]}")
    p1, p2, p3 = zeta, math.pow(zeta, 2.0), math.pow(zeta, 3.0)
    a0, t0 = a0.tolist(), t0.tolist()
    amps = [a0[i] + ((_EI2_A[i][1] * p1 + _EI2_A[i][2] * p2) + _EI2_A[i][3] * p3) for i in range(4)]
    tau = [t0[i] + ((_EI2_T[i][1] * p1 + _EI2_T[i][2] * p2) + _EI2_T[i][3] * p3) for i in range(4)]
    total = 0.0
    for a in amps:
        total += a
    return np.array([a / total for a in amps]), np.array([t * (2.0 * math.pi / wn) for t in tau])


def _any_mode(zeta: float, vtol: float):
    """The ZV^n family exists for every zeta in [0, 1)."""
    return None


# --------------------------------------------------------------------------- the registry

@dataclass(frozen=True)
class ShaperDef:
    """One registry entry: name, function (wn, zeta, **options) -> (amplitudes, times), description, the
    options the function takes, and its limits: (zeta, vtol) -> None where the shaper of a mode exists
    (with the default options besides vtol, as the shaper FMU designs it), else (argument, requirement),
    the argument at fault ('zeta' or 'vtol') and what it must be ("must be at most 0.3 ..., got 0.5"), so
    a wrapper can name its own parameter (the function itself raises the same finding as a ShaperError)."""

    name: str
    func: Callable
    description: str
    options: tuple[str, ...] = ()
    limits: Callable = _any_mode


SHAPERS: list[ShaperDef] = [
    ShaperDef("zv", zv, "Smith's two-impulse zero-vibration shaper (eqs. 16-19); half a damped period long"),
    ShaperDef("zvd", zvd, "three-impulse ZVD (Table 1); zero vibration and zero slope at wn; one period"),
    ShaperDef("zvdd", zvdd, "four-impulse ZVDD; zero vibration, slope and curvature at wn; 1.5 periods"),
    ShaperDef("ei", ei, "three-impulse extra-insensitive shaper; V = vtol at wn, zeros either side; "
                        "one period", ("vtol", "exact"), _ei_limits),
    ShaperDef("ei2", ei2, "four-impulse two-hump EI; V = 0 at wn between two vtol humps (damped: "
                          f"vtol 5 % only, zeta <= {EI2_MAX_ZETA}); 1.5 periods", ("vtol",), _ei2_limits),
]


def known_types() -> list[str]:
    """Names of the registered shaper types, in registry order."""
    return [s.name for s in SHAPERS]


def shaper_def(type: str) -> ShaperDef:
    """Registry entry by (case-insensitive) name; ShaperError listing the known ones otherwise."""
    name = type.strip().lower() if isinstance(type, str) else type
    for s in SHAPERS:
        if s.name == name:
            return s
    raise ShaperError(f"unknown shaper type {type!r}; known: {', '.join(known_types())}")


def _check_options(d: ShaperDef, options: dict) -> None:
    bad = sorted(set(options) - set(d.options))
    if bad:
        takes = ", ".join(d.options) if d.options else "none"
        raise ShaperError(f"shaper '{d.name}' has no option {', '.join(map(repr, bad))}; its options: {takes}")


def mode_shapers(type: str, modes, **options) -> list[Shaper]:
    """One Shaper per mode (validated), before convolution; digitise_design needs them separately."""
    d = shaper_def(type)
    _check_options(d, options)
    out = []
    for wn, z in check_modes(modes):
        amps, times = d.func(wn, z, **options)
        out.append(from_impulses(times, amps, normalise=True))
    return out


def design(type: str, modes, **options) -> Shaper:
    """Shaper of the given type cancelling every mode in `modes` (list of (wn, zeta)): one shaper per mode,
    convolved, so the residual vibration at each mode is that mode's shaper's (V multiplies)."""
    return reduce(convolve, mode_shapers(type, modes, **options))


def convolve(a: Shaper, b: Shaper) -> Shaper:
    """Convolution of two impulse sequences: every pair of impulses, times added, amplitudes multiplied."""
    t = (a.times[:, None] + b.times[None, :]).ravel()
    amp = (a.amplitudes[:, None] * b.amplitudes[None, :]).ravel()
    return Shaper(t, amp)


def from_impulses(times: Iterable[float], amplitudes: Iterable[float], normalise: bool = True) -> Shaper:
    """Shaper from explicit impulses, validated (non-negative finite times, finite amplitudes, non-zero
    sum); with normalise the amplitudes are scaled to sum 1 (unit static gain)."""
    try:
        t = np.asarray(list(times) if not isinstance(times, np.ndarray) else times, dtype=float).reshape(-1)
        a = np.asarray(list(amplitudes) if not isinstance(amplitudes, np.ndarray) else amplitudes,
                       dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ShaperError(f"impulse times and amplitudes must be numbers ({e})") from None
    s = Shaper(t, a)
    if normalise:
        s = Shaper(s.times, s.amplitudes / s.amplitudes.sum())
    return s


def parse_impulses(text: str) -> tuple[np.ndarray, np.ndarray]:
    """(times, amplitudes) from text 't:a, t:a, ...' (times in s; commas, semicolons or newlines between
    impulses); syntax checked here, values by from_impulses: `from_impulses(*parse_impulses(text))`."""
    if not isinstance(text, str):
        raise ShaperError(f"impulse list must be text 't:a, t:a, ...', got {type(text).__name__}")
    items = [p.strip() for p in text.replace(";", ",").replace("\n", ",").split(",")]
    items = [p for p in items if p]
    if not items:
        raise ShaperError("impulse list is empty; expected 't:a, t:a, ...'")
    times, amps = [], []
    for k, item in enumerate(items, start=1):
        parts = item.split(":")
        try:
            if len(parts) != 2:
                raise ValueError
            t, a = float(parts[0]), float(parts[1])
        except ValueError:
            raise ShaperError(f"impulse {k} {item!r} is not 'time:amplitude'") from None
        times.append(t)
        amps.append(a)
    return np.array(times), np.array(amps)


__all__ = [
    "MERGE_TOL", "DEFAULT_VTOL", "ShaperError", "Shaper", "ShaperDef", "SHAPERS",
    "zvn", "zv", "zvd", "zvdd", "ei", "ei2", "ei2_undamped", "EI2_MAX_ZETA",
    "known_types", "shaper_def", "check_mode", "check_modes", "mode_shapers", "design", "convolve",
    "from_impulses", "parse_impulses",
]
