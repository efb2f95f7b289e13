"""Small dense linear algebra in plain Python floats, operation for operation as fmus/c/linalg.c.

Why not numpy/scipy: LAPACK's solve, scipy's expm (which picks its own Pade degree) and BLAS products
(fused multiply-adds, blocked sums) round differently from the C twin, so the Python plant and plant_c
would differ in the last bits, and the plant's small modal signals by up to 1e-10 of their range. Every
function here repeats the C function of the same name: the same loops in the same order, the same
skipped zero terms, the same grouping of each sum, so both give the same bits (CPython never fuses a
multiply-add; linalg.c is compiled without contraction). The only library calls are fabs, log2, ceil
and ldexp, and both sides take them from the same C library.

Matrices are lists of rows (lists of floats); results are new lists. Bundled into the plant FMU: no
imports beyond the standard library.
"""
from __future__ import annotations

import math

__all__ = ["LA_MAX_N", "LinalgError", "lu_factor", "lu_solve", "solve", "matmul", "norm1", "expm"]

LA_MAX_N = 24          # linalg.h

# Pade(13) coefficients and the 1-norm bound theta_13 of Higham (2005), Table 2.3 (linalg.c PADE13, THETA13)
PADE13 = (
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0,
    1323241920.0, 40840800.0, 960960.0, 16380.0,
    182.0, 1.0)
THETA13 = 5.371920351148152


class LinalgError(ArithmeticError):
    """A singular (or non-finite) pivot, a matrix out of range, or an exponential that is not finite."""


def lu_factor(a: list[list[float]]) -> tuple[list[list[float]], list[int]]:
    """(LU, piv): partial pivoting, P a = L U with unit lower L, both factors in LU (la_lu_factor)."""
    n = len(a)
    lu = [list(row) for row in a]
    piv = []
    for k in range(n):
        p = k
        amax = abs(lu[k][k])
        for i in range(k + 1, n):
            v = abs(lu[i][k])
            if v > amax:
                amax = v
                p = i
        piv.append(p)
        if not (amax > 0.0) or not math.isfinite(amax):
            raise LinalgError(f"singular matrix: pivot {k} is {amax!r}")
        if p != k:
            lu[k], lu[p] = lu[p], lu[k]
        rk = lu[k]
        akk = rk[k]
        for i in range(k + 1, n):
            ri = lu[i]
            m = ri[k] / akk
            ri[k] = m
            if m != 0.0:
                for j in range(k + 1, n):
                    ri[j] -= m * rk[j]
    return lu, piv


def lu_solve(lu: list[list[float]], piv: list[int], b: list[list[float]]) -> list[list[float]]:
    """X with (P^T L U) X = B, B given as rows (la_lu_solve)."""
    n = len(lu)
    x = [list(row) for row in b]
    for k in range(n):                      # the row interchanges
        if piv[k] != k:
            x[k], x[piv[k]] = x[piv[k]], x[k]
    for i in range(1, n):                   # forward substitution, unit lower triangle
        xi, li = x[i], lu[i]
        for k in range(i):
            m = li[k]
            if m != 0.0:
                x[i] = xi = [v - m * w for v, w in zip(xi, x[k])]
    for i in range(n - 1, -1, -1):          # back substitution
        xi, ui = x[i], lu[i]
        for k in range(i + 1, n):
            m = ui[k]
            if m != 0.0:
                xi = [v - m * w for v, w in zip(xi, x[k])]
        d = ui[i]
        x[i] = [v / d for v in xi]
    return x


def solve(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    """X with a X = b (b: n rows of nrhs columns), by lu_factor + lu_solve (la_solve)."""
    n = len(a)
    if not 1 <= n <= LA_MAX_N:
        raise LinalgError(f"matrix size {n} is outside 1..{LA_MAX_N}")
    lu, piv = lu_factor(a)
    return lu_solve(lu, piv, b)


def matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    """a b for square matrices, row by row: c_i += a_ik b_k for k in order, zero a_ik skipped (la_matmul)."""
    n = len(b[0])
    c = []
    for ai in a:
        ci = [0.0] * n
        for aik, bk in zip(ai, b):
            if aik != 0.0:
                ci = [v + aik * w for v, w in zip(ci, bk)]
        c.append(ci)
    return c


def norm1(a: list[list[float]]) -> float:
    """The 1-norm, the largest absolute column sum; a NaN sum wins (la_norm1)."""
    best = 0.0
    for j in range(len(a[0])):
        s = 0.0
        for row in a:
            s += abs(row[j])
        if s > best or math.isnan(s):
            best = s
    return best


def _combine(c: tuple[float, float, float], a6, a4, a2) -> list[list[float]]:
    """c0 a6 + c1 a4 + c2 a2, entry by entry, summed left to right."""
    return [[c[0] * x + c[1] * y + c[2] * z for x, y, z in zip(r6, r4, r2)] for r6, r4, r2 in zip(a6, a4, a2)]


def expm(a: list[list[float]]) -> list[list[float]]:
    """expm(a): scaling and squaring with the degree-13 Pade approximant (Higham 2005), its denominator
    solved by LU with partial pivoting (la_expm). LinalgError where la_expm returns -1."""
    n = len(a)
    if not 1 <= n <= LA_MAX_N:
        raise LinalgError(f"matrix size {n} is outside 1..{LA_MAX_N}")
    if not all(math.isfinite(v) for row in a for v in row):
        raise LinalgError("the matrix is not finite")
    norm = norm1(a)
    s = 0
    if norm > THETA13:
        if not math.isfinite(norm):
            raise LinalgError("the matrix's norm is not finite")
        s = max(math.ceil(math.log2(norm / THETA13)), 0)
        if s > 1000:
            raise LinalgError(f"the matrix's norm {norm!r} is too large")
    scale = math.ldexp(1.0, -s)
    b = PADE13
    a1 = [[v * scale for v in row] for row in a]
    a2 = matmul(a1, a1)
    a4 = matmul(a2, a2)
    a6 = matmul(a2, a4)

    # U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I]
    p = matmul(a6, _combine((b[13], b[11], b[9]), a6, a4, a2))
    p = [[v + w for v, w in zip(rp, rt)] for rp, rt in zip(p, _combine((b[7], b[5], b[3]), a6, a4, a2))]
    for i in range(n):
        p[i][i] += b[1]
    u = matmul(a1, p)

    # V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I
    v = matmul(a6, _combine((b[12], b[10], b[8]), a6, a4, a2))
    v = [[x + w for x, w in zip(rv, rt)] for rv, rt in zip(v, _combine((b[6], b[4], b[2]), a6, a4, a2))]
    for i in range(n):
        v[i][i] += b[0]

    # (V - U) R = (V + U)
    q = [[x - y for x, y in zip(rv, ru)] for rv, ru in zip(v, u)]
    r = solve(q, [[x + y for x, y in zip(rv, ru)] for rv, ru in zip(v, u)])

    for _ in range(s):                      # undo the scaling by repeated squaring
        r = matmul(r, r)
    if not all(math.isfinite(x) for row in r for x in row):
        raise LinalgError("the matrix exponential is not finite")
    return r
