"""The planar two-link flexible arm: assumed clamped-mass modes, the nonlinear Lagrangian model and its
fixed-step integrator (pure math, no FMI).

Bundled into arm.fmu (smsi_arm_lib/arm/): relative imports only (params.py, which reads
plant/params.py, bundled too). numpy only for small dense arrays (no scipy), so the C twin is plain
loops over the same formulas.

Kinematics (horizontal plane; conventions of params.py)
-------------------------------------------------------
Coordinates q = [theta1, theta2, d1_1..d1_n1, d2_1..d2_n2] (n = 2 + n1 + n2): hub angle 1 (absolute),
hub angle 2 RELATIVE to link 1's tip tangent, and the modal coordinates of each link. In link i's frame
(origin at its hub, x along the hub's tangent) a point of the neutral axis at abscissa x is at
(x, w_i(x)), w_i = sum_k phi_ik(x) d_ik. Link 1's frame is at angle theta1. Link 1's tip (the elbow) is
at E = R(theta1) (L1, w1(L1)); link 2's frame is at E, angle psi2 = theta1 + alpha1 + theta2 with
alpha1 = w1'(L1) the tip slope. The elbow housing (point mass elbow_mass at E, inertia elbow_inertia)
turns with link 1's tip tangent (theta1 + alpha1); the payload is a point at link 2's tip.

Energies. T = 1/2 hub_inertia1 theta1'^2 + 1/2 hub_inertia2 theta2'^2
            + 1/2 elbow_inertia (theta1' + alpha1')^2 + 1/2 sum over mass elements dm |r'|^2,
          V = 1/2 sum_i integral EI_i w_i''^2 dx = 1/2 d^T K d.
T = 1/2 q'^T M(q) q' is EXACT for these kinematics: every term, including those of second order in the
deflections (the deflections' own inertia about the hub, d^T Mq d theta', and the centrifugal
softening -psi'^2 Mq d), is kept. So the model is one Lagrangian and conserves energy and angular
momentum exactly (tests/test_arm_plant.py checks both against sums over mass elements).

What is neglected, and why:
* axial shortening (foreshortening: a point keeps its abscissa x when the link bends) and with it the
  geometric (centrifugal) stiffening of a rotating beam: both are second order in the deflections; at
  this arm's rates (about 1 rad/s beside 14-200 rad/s modes) they shift frequencies by
  ~ (rate / omega)^2 < 1e-3, and the kept softening term is of the same small order;
* the link's rotary inertia and shear (Euler-Bernoulli), the tip slope taken as an angle (alpha1 =
  w1'(L1), not atan), the elbow motor's rotor rotating with the housing (the reduced geared-motor
  model of params.py: hub_inertia2 acts on theta2' alone and carries no angular momentum about the base);
* gravity (horizontal plane).
This is De Luca and Siciliano's closed-form structure of the planar multilink lightweight robot (the
mass matrix in rigid, rigid-flexible and flexible blocks, each a few modal integrals per link, the
modal stiffness diagonal), with the second-order deflection terms of T kept rather than dropped.

Modes (assumed clamped-mass modes)
----------------------------------
Link i's shapes are the modes of a uniform beam clamped at its hub with a point mass Mt and a rotary
inertia Jt at its tip (mu = Mt / (rhoA L), iota = Jt / (rhoA L^3), z = beta L):
    W(xi) = C1 (cosh z xi - cos z xi) + C2 (sinh z xi - sin z xi),   xi = x / L
    tip conditions W'' = iota z^4 W', W''' = -mu z^4 W, so det [[a11, a12], [a21, a22]] = 0 with
    a11 = (ch + c) - iota z^3 (sh + s), a12 = (sh + s) - iota z^3 (ch - c),
    a21 = (sh - s) + mu z (ch - c),     a22 = (ch + c) + mu z (sh - s)     (ch = cosh z, c = cos z, ...)
    roots by a scan of det / cosh(z)^2 in steps of 0.01 and bisection; (C1, C2) = (a22, -a21) or
    (a12, -a11), whichever row is larger; shapes evaluated in exponential form (no cancellation);
    normalised to integral_0^L phi^2 dx = L with phi(L) of sign (-1)^(k+1), as the single-link plant.
The tip loads are a choice of basis (the coupling itself is in M(q)):
    link 1: Mt = elbow_mass + link 2's mass + payload_mass, Jt = elbow_inertia + link 2 and payload
            about the elbow (m2 L2^2 / 3 + payload L2^2): link 2 locked to link 1's tip, which its large
            reflected hub inertia (hub_inertia2, on the relative rate) nearly makes it;
    link 2: Mt = payload_mass, Jt = 0 (with no payload: the clamped-free modes of the single-link plant).
Integrals by a 40-point Gauss-Legendre rule on [0, L] (exact to rounding for these shapes).
Stiffness K_kk = omega_k^2 m_k (clamped-mass orthogonality), m_k = integral rhoA phi_k^2 + Mt phi_k(L)^2
+ Jt phi_k'(L)^2; structural damping D_kk = 2 zeta_k sqrt(K_kk m_k) (the single-link plant's rule);
viscous hub friction on each joint's own rate; inputs: hub torques motor_gain_i * torque_i on theta_i.

Equations and integrator
------------------------
    M(q) q'' + h(q, q') + D q' + K q = B u
h is evaluated from the accelerations of the mass elements (Kane's form, exact; the test checks it
against the Christoffel symbols of M by finite differences). The FMU integrates by the two-stage
Gauss-Legendre method (order 4, symplectic, A-stable: no numerical damping or energy drift on lightly
damped modes; on a linear oscillator its amplitude is exact and its frequency error (h w)^4 / 720)
with the stage equations solved by simplified Newton on the two stage accelerations (the Jacobian of
the linear part, frozen per sub-step size and elbow angle; the residual always in full; about 3 residual
evaluations per sub-step, each both stages at once), started from the previous sub-step's stage line
extrapolated. The sub-step
h = H / ceil(H / h_max), h_max = SUBSTEP_OMEGA / omega_max, omega_max the highest flexible frequency
linearised at the initial pose: the frequency error of the fastest mode is then <= 5.4e-6 (SUBSTEP_OMEGA
= 0.25; the first modes' far less, (h w)^4 / 720 ~ 1e-10 at 14 rad/s and h = 1 ms), and results depend on
the host's step H only through h, to that accuracy. Measured (tests/test_arm_plant.py): energy constant
to 5e-10 relative and angular momentum to 2e-12 over 10 s without damping (7 sub-steps of 1.43 ms per
10 ms host step); outputs with host steps of 1 and 2.5 ms agree with 0.5 ms to 3.8e-7 of their range (tip_deflection2;
the hub angles and rates to 4e-10).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import ArmParameterError, ArmParams, DEFAULTS

__all__ = ["ArmModel", "ArmError", "LinkModes", "OUTPUT_NAMES", "clamped_mass_roots", "link_modes",
           "gauss_legendre", "GL2Stepper", "SUBSTEP_OMEGA"]

OUTPUT_NAMES = ("hub_angle1", "hub_angle2", "hub_rate1", "hub_rate2", "tip_deflection1", "tip_deflection2",
                "tip_x", "tip_y", "energy")
QUADRATURE_POINTS = 40
ROOT_SCAN_STEP = 0.01
SUBSTEP_OMEGA = 0.25         # h_max * omega_max: fastest mode's frequency error (0.25)^4 / 720 = 5.4e-6
MAX_ITERATIONS = 50
ITERATION_TOL = 1e-10        # relative stage residual that ends the iteration, after its Newton update (which
                             # contracts it by ~1e-5 more: the stages end converged to ~1e-15)
NEWTON_REFRESH = 0.05        # rad of elbow motion before the simplified-Newton matrix is recomputed
STALL_TOL = 1e-9             # ...or below this when rounding stops the decrease


class ArmError(ArmParameterError):
    """The model cannot be built or stepped; the message names the parameter or says when."""


# ------------------------------------------------------------------------------------------- quadrature

def gauss_legendre(n: int) -> tuple[list[float], list[float]]:
    """Nodes and weights of the n-point Gauss-Legendre rule on [0, 1] (Newton on P_n, as a C twin would)."""
    nodes, weights = [], []
    for i in range(1, n + 1):
        x = math.cos(math.pi * (i - 0.25) / (n + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, n + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = n * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) <= 1e-16:
                break
        p0, p1 = 1.0, x
        for k in range(2, n + 1):
            p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
        dp = n * (x * p1 - p0) / (x * x - 1.0)
        nodes.append(0.5 * (1.0 - x))
        weights.append(1.0 / ((1.0 - x * x) * dp * dp))
    return nodes, weights


# ------------------------------------------------------------------------------------ clamped-mass modes

def _rows(z: float, mu: float, iota: float) -> tuple[float, float, float, float, float, float]:
    """a11, a12, a21, a22 divided by cosh z, and (a12 - a11), (a22 - a21) likewise, free of cancellation."""
    ch = math.cosh(z)
    c, s, th, e = math.cos(z) / ch, math.sin(z) / ch, math.tanh(z), math.exp(-z) / ch
    z3 = z * z * z
    a11 = 1.0 + c - iota * z3 * (th + s)
    a12 = th + s - iota * z3 * (1.0 - c)
    a21 = th - s + mu * z * (1.0 - c)
    a22 = 1.0 + c + mu * z * (th - s)
    d1 = -e + s - c - iota * z3 * (e - c - s)          # a12 - a11 (ch - sh = e^-z)
    d2 = e * (1.0 - mu * z) + c + s + mu * z * (c - s)  # a22 - a21
    return a11, a12, a21, a22, d1, d2


def _det(z: float, mu: float, iota: float) -> float:
    a11, a12, a21, a22, _, _ = _rows(z, mu, iota)
    return a11 * a22 - a12 * a21


def clamped_mass_roots(n: int, mu: float, iota: float) -> list[float]:
    """The first n roots z = beta L of the clamped-mass frequency equation (module docstring)."""
    roots = []
    z0 = 1e-3
    f0 = _det(z0, mu, iota)
    k = 1
    while len(roots) < n:
        z1 = 1e-3 + k * ROOT_SCAN_STEP
        f1 = _det(z1, mu, iota)
        if f0 == 0.0:
            roots.append(z0)
        elif f0 * f1 < 0.0:
            a, b, fa = z0, z1, f0
            for _ in range(200):
                m = 0.5 * (a + b)
                if m <= a or m >= b:
                    break
                fm = _det(m, mu, iota)
                if fm == 0.0:
                    a = b = m
                    break
                if (fm < 0.0) == (fa < 0.0):
                    a, fa = m, fm
                else:
                    b = m
            roots.append(0.5 * (a + b))
        z0, f0 = z1, f1
        k += 1
        if k > 100000:
            raise ArmError(f"clamped-mass modes: found {len(roots)} of {n} roots (mu={mu!r}, iota={iota!r})")
    return roots


def _shape_coefficients(z: float, mu: float, iota: float) -> tuple[float, float, float]:
    """(C1, C2, C1 + C2) of a root, from the larger row (scaled by 1 / cosh z)."""
    a11, a12, a21, a22, d1, d2 = _rows(z, mu, iota)
    if math.hypot(a21, a22) >= math.hypot(a11, a12):
        return a22, -a21, d2
    return a12, -a11, d1


def _shape(z: float, co: tuple[float, float, float], xi: float) -> tuple[float, float, float]:
    """(W, W_xi, W_xixi) at xi, exponential form: the cosh and sinh terms as e^y (C1 + C2) / 2 and
    e^-y (C1 - C2) / 2."""
    c1, c2, s12 = co
    y = z * xi
    ep = 0.5 * math.exp(y) * s12          # s12 = (C1 + C2) / cosh z is O(e^-z): no cancellation
    em = 0.5 * math.exp(-y) * (c1 - c2)
    cy, sy = math.cos(y), math.sin(y)
    w = ep + em - c1 * cy - c2 * sy
    w1 = z * (ep - em + c1 * sy - c2 * cy)
    w2 = z * z * (ep + em + c1 * cy + c2 * sy)
    return w, w1, w2


@dataclass(frozen=True)
class LinkModes:
    """Modal data of one link (arrays of length n_modes), integrals over its mass measure
    rhoA dx + point_mass at its tip (link 1: the elbow mass; link 2: the payload)."""
    length: float
    rhoA: float
    EI: float
    tip_mass: float           # Mt of the basis
    tip_inertia: float        # Jt of the basis
    point_mass: float         # mass at the tip that moves with this link's frame (in the integrals below)
    z: np.ndarray             # beta_k L
    coefficients: tuple       # (C1, C2, C1 + C2) per mode, scaled, before normalisation
    scale: np.ndarray         # normalisation factor per mode
    phi_tip: np.ndarray       # phi_k(L)
    slope_tip: np.ndarray     # phi_k'(L)
    omega: np.ndarray         # clamped-mass natural frequencies (rad/s)
    modal_mass: np.ndarray    # m_k of the basis (with Mt, Jt)
    stiffness: np.ndarray     # K_kk = omega_k^2 m_k
    mass: float               # integral dm
    first: float              # integral x dm
    inertia: float            # integral x^2 dm
    v: np.ndarray             # integral phi_k dm
    c: np.ndarray             # integral x phi_k dm
    Mq: np.ndarray            # integral phi_k phi_l dm

    @property
    def n(self) -> int:
        return len(self.z)

    def shape(self, x):
        """(phi_k(x), phi_k'(x), phi_k''(x)) as arrays (n_modes, len(x)) for x in [0, L]."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        out = np.zeros((3, self.n, len(x)))
        L = self.length
        for k in range(self.n):
            for j, xx in enumerate(x):
                w, w1, w2 = _shape(float(self.z[k]), self.coefficients[k], xx / L)
                out[0, k, j] = self.scale[k] * w
                out[1, k, j] = self.scale[k] * w1 / L
                out[2, k, j] = self.scale[k] * w2 / (L * L)
        return out


def link_modes(n: int, length: float, rhoA: float, EI: float, tip_mass: float, tip_inertia: float,
               point_mass: float) -> LinkModes:
    """Clamped-mass modes of one link and its modal integrals (module docstring)."""
    L = length
    mu, iota = tip_mass / (rhoA * L), tip_inertia / (rhoA * L * L * L)
    z = clamped_mass_roots(n, mu, iota) if n else []
    xs, ws = gauss_legendre(QUADRATURE_POINTS)
    coefficients, scale, W = [], [], []
    for k, zk in enumerate(z):
        co = _shape_coefficients(zk, mu, iota)
        vals = [_shape(zk, co, xi) for xi in xs]
        norm = math.sqrt(sum(w * v[0] * v[0] for w, v in zip(ws, vals)))
        tip = _shape(zk, co, 1.0)[0]
        sign = 1.0 if (tip > 0) == (k % 2 == 0) else -1.0
        coefficients.append(co)
        scale.append(sign / norm)
        W.append([sign / norm * v[0] for v in vals])
    W = np.array(W).reshape(n, len(xs))
    xs_a, ws_a = np.array(xs), np.array(ws)
    tips = [_shape(zk, co, 1.0) for zk, co in zip(z, coefficients)]
    phi_tip = np.array([s * t[0] for s, t in zip(scale, tips)])
    slope_tip = np.array([s * t[1] / L for s, t in zip(scale, tips)])
    z = np.array(z)
    omega = (z / L) ** 2 * math.sqrt(EI / rhoA)
    Mq_link = rhoA * L * (W * ws_a) @ W.T
    modal_mass = np.diag(Mq_link) + tip_mass * phi_tip ** 2 + tip_inertia * slope_tip ** 2
    P = point_mass
    return LinkModes(
        length=L, rhoA=rhoA, EI=EI, tip_mass=tip_mass, tip_inertia=tip_inertia, point_mass=P, z=z,
        coefficients=tuple(coefficients), scale=np.array(scale), phi_tip=phi_tip, slope_tip=slope_tip,
        omega=omega, modal_mass=modal_mass, stiffness=omega ** 2 * modal_mass,
        mass=rhoA * L + P, first=rhoA * L * L / 2 + P * L, inertia=rhoA * L ** 3 / 3 + P * L * L,
        v=rhoA * L * (W @ ws_a) + P * phi_tip, c=rhoA * L * L * (W @ (ws_a * xs_a)) + P * L * phi_tip,
        Mq=Mq_link + P * np.outer(phi_tip, phi_tip))


# ------------------------------------------------------------------------------------------------ model

class ArmModel:
    """The arm's equations for one parameter set: M(q), h(q, q'), K, D, B, energy, outputs."""

    def __init__(self, params: ArmParams = DEFAULTS):
        p = params.validated()
        self.params = p
        n1, n2 = int(p.n_modes1), int(p.n_modes2)
        self.n1, self.n2 = n1, n2
        self.n = 2 + n1 + n2
        self.i1, self.i2 = 2, 2 + n1                       # first modal index of each link
        rhoA1 = p.density1 * p.width1 * p.thickness1
        rhoA2 = p.density2 * p.width2 * p.thickness2
        EI1 = p.youngs_modulus1 * p.width1 * (p.thickness1 ** 3) / 12.0
        EI2 = p.youngs_modulus2 * p.width2 * (p.thickness2 ** 3) / 12.0
        m2 = rhoA2 * p.length2
        self.link1 = link_modes(n1, p.length1, rhoA1, EI1,
                                tip_mass=p.elbow_mass + m2 + p.payload_mass,
                                tip_inertia=p.elbow_inertia + (m2 / 3.0 + p.payload_mass) * p.length2 ** 2,
                                point_mass=p.elbow_mass)
        self.link2 = link_modes(n2, p.length2, rhoA2, EI2, tip_mass=p.payload_mass, tip_inertia=0.0,
                                point_mass=p.payload_mass)
        n = self.n
        K = np.zeros((n, n))
        D = np.zeros((n, n))
        D[0, 0], D[1, 1] = p.hub_friction1, p.hub_friction2
        for link, i0, zetas in ((self.link1, self.i1, p.zetas1), (self.link2, self.i2, p.zetas2)):
            for k in range(link.n):
                K[i0 + k, i0 + k] = link.stiffness[k]
                D[i0 + k, i0 + k] = 2.0 * zetas[k] * math.sqrt(link.stiffness[k] * link.modal_mass[k])
        self.K, self.D = K, D
        self.B = np.zeros((n, 2))
        self.B[0, 0], self.B[1, 1] = p.motor_gain1, p.motor_gain2
        # constant velocity rows
        self.e1 = np.zeros(n); self.e1[0] = 1.0
        self.e2 = np.zeros(n); self.e2[1] = 1.0
        self.a1 = np.zeros(n); self.a1[self.i1:self.i2] = self.link1.slope_tip     # alpha1' row
        self.tip1 = np.zeros(n); self.tip1[self.i1:self.i2] = self.link1.phi_tip  # w1e' row
        self.g = self.e1 + self.e2 + self.a1                                     # psi2' row
        self.rJ = self.e1 + self.a1                                              # elbow housing rate
        self.c1 = np.zeros(n); self.c1[self.i1:self.i2] = self.link1.c
        self.c2 = np.zeros(n); self.c2[self.i2:] = self.link2.c
        self.v2 = np.zeros(n); self.v2[self.i2:] = self.link2.v
        self.Ey = p.length1 * self.e1 + self.tip1                                # elbow velocity, frame 1, y
        self.const_M = (p.hub_inertia1 * np.outer(self.e1, self.e1) + p.hub_inertia2 * np.outer(self.e2, self.e2)
                        + p.elbow_inertia * np.outer(self.rJ, self.rJ)
                        + self.link1.inertia * np.outer(self.e1, self.e1)
                        + np.outer(self.e1, self.c1) + np.outer(self.c1, self.e1)
                        + self.link2.inertia * np.outer(self.g, self.g)
                        + np.outer(self.g, self.c2) + np.outer(self.c2, self.g))
        self.const_M[self.i1:self.i2, self.i1:self.i2] += self.link1.Mq
        self.const_M[self.i2:, self.i2:] += self.link2.Mq
        self.const_M += self.link2.mass * np.outer(self.Ey, self.Ey)
        self._S = self._variable_parts()
        self._S_flat = self._S.reshape(len(self._S), n * n)
        self._check_mass_matrix(np.array([p.theta1_0, p.theta2_0] + [0.0] * (n - 2)))

    # -- pieces of q
    def _split(self, q):
        d1, d2 = q[self.i1:self.i2], q[self.i2:]
        w1e = float(self.link1.phi_tip @ d1)
        gamma = float(q[1] + self.link1.slope_tip @ d1)
        return d1, d2, w1e, gamma

    def _variable_parts(self):
        """The fixed symmetric matrices S_j of mass_matrix."""
        e1, g, tip1 = self.e1, self.g, self.tip1
        w2 = self.link2.first * g + self.v2
        sym = lambda a, b: np.outer(a, b) + np.outer(b, a)   # noqa: E731
        return np.array([np.outer(e1, e1), np.outer(g, g), sym(e1, g), sym(tip1, g), sym(e1, w2), sym(tip1, w2)])

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), assembled from the velocity rows of the mass elements:
        M = const_M + (Q1 + m2 w1e^2) e1 e1' + Q2 g g' - nu2 (Vx g' + g Vx') + Vy w2' + w2 Vy'
        with Ex = -w1e e1, Ey = L1 e1 + tip1 the elbow's velocity rows (frame 1), (Vx, Vy) = R(-gamma) (Ex, Ey)
        its rows in frame 2, g the row of psi2', w2 = first2 g + v2, Q_i = d_i' Mq_i d_i, nu2 = v2 . d2,
        and const_M the hub, elbow-housing, link-inertia, m2 Ey Ey' and modal blocks."""
        q = np.asarray(q, dtype=float)[None]
        return self._terms(q, np.zeros_like(q))[0][0]

    def velocity_terms(self, q, qd) -> np.ndarray:
        """h(q, q'): the Coriolis and centripetal generalised forces, from the mass elements' accelerations
        (Kane's form: the sum over mass elements of (dr'/dq')^T r'' with q'' = 0)."""
        return self._terms(np.asarray(q, dtype=float)[None], np.asarray(qd, dtype=float)[None])[1][0]

    def acceleration(self, q, qd, u) -> np.ndarray:
        """q'' = M(q)^-1 (B u - h - D q' - K q); u = (torque1, torque2)."""
        return self.accelerations(np.asarray(q, dtype=float)[None], np.asarray(qd, dtype=float)[None], u)[0]

    def accelerations(self, Q, V, u) -> np.ndarray:
        """acceleration() of a stack of states Q, V (shape (m, n)): the integrator's two stages in one go."""
        M, h = self._terms(Q, V)
        rhs = self.Bu(u) - h - V @ self.D.T - Q @ self.K.T
        return np.linalg.solve(M, rhs[:, :, None])[:, :, 0]

    def _terms(self, Q, V):
        """(M, h) of a stack of states (the one place of both formulas; see mass_matrix, velocity_terms).
        h: link 2's mass elements accelerate, in frame 2, by a(x) = A + psi2'' S (x, w) - psi2'^2 (x, w)
        + 2 psi2' S (0, w') + (0, w''), A the elbow's acceleration; link 1's likewise about the base."""
        i1, i2 = self.i1, self.i2
        l1, l2 = self.link1, self.link2
        L1 = self.params.length1
        d1, d2, dd1, dd2 = Q[:, i1:i2], Q[:, i2:], V[:, i1:i2], V[:, i2:]
        w1e = d1 @ l1.phi_tip
        gamma = Q[:, 1] + d1 @ l1.slope_tip
        cg, sg = np.cos(gamma), np.sin(gamma)
        alpha, beta = -cg * w1e + sg * L1, sg * w1e + cg * L1     # Vx = alpha e1 + sg tip1, Vy = beta e1 + cg tip1
        Mq1d1, Mq2d2 = d1 @ l1.Mq, d2 @ l2.Mq
        Q1 = np.einsum("ij,ij->i", d1, Mq1d1)
        Q2 = np.einsum("ij,ij->i", d2, Mq2d2)
        nu2, nu2_d = d2 @ l2.v, dd2 @ l2.v
        s = np.stack((Q1 + l2.mass * w1e * w1e, Q2, -nu2 * alpha, -nu2 * sg, beta, cg), axis=1)
        M = self.const_M + (s @ self._S_flat).reshape(len(Q), self.n, self.n)
        th1 = V[:, 0]
        Om = V @ self.g
        aex = -2.0 * th1 * (dd1 @ l1.phi_tip) - th1 * th1 * L1     # elbow acceleration, velocity part, frame 1
        aey = -th1 * th1 * w1e
        Ax, Ay = cg * aex + sg * aey, -sg * aex + cg * aey         # ... in frame 2
        Fx = l2.mass * Ax - 2.0 * Om * nu2_d - Om * Om * l2.first  # integral a_x dm2
        Fy = l2.mass * Ay - Om * Om * nu2                          # integral a_y dm2
        Fr = -Ax * nu2 + Ay * l2.first + 2.0 * Om * np.einsum("ij,ij->i", Mq2d2, dd2)   # integral (-w a_x + x a_y)
        h = (np.outer(alpha * Fx + beta * Fy + 2.0 * th1 * np.einsum("ij,ij->i", Mq1d1, dd1), self.e1)
             + np.outer(sg * Fx + cg * Fy, self.tip1) + np.outer(Fr, self.g))
        h[:, i2:] += np.outer(Ay, l2.v) - (Om * Om)[:, None] * Mq2d2   # integral phi a_y dm2
        h[:, i1:i2] -= (th1 * th1)[:, None] * Mq1d1                    # link 1: -theta1'^2 Mq1 d1
        return M, h

    def Bu(self, u) -> np.ndarray:
        f = np.zeros(self.n)
        f[0], f[1] = self.params.motor_gain1 * u[0], self.params.motor_gain2 * u[1]
        return f

    def _check_mass_matrix(self, q):
        M = self.mass_matrix(q)
        scale = float(np.max(np.diag(M)))
        try:
            Lc = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            Lc = None
        if (Lc is None or not np.all(np.isfinite(M)) or not scale > 0
                or float(np.min(np.diag(Lc))) ** 2 <= 1e-13 * scale):
            raise ArmError("the mass matrix is singular: check parameters 'hub_inertia1', 'hub_inertia2', "
                           "'density1', 'density2', 'length1', 'length2', 'elbow_mass', 'payload_mass'")

    # -- outputs
    def kinetic_energy(self, q, qd) -> float:
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def energy(self, q, qd) -> float:
        q = np.asarray(q, dtype=float)
        return self.kinetic_energy(q, qd) + 0.5 * float(q @ self.K @ q)

    def tip_position(self, q) -> tuple[float, float]:
        q = np.asarray(q, dtype=float)
        d1, d2, w1e, gamma = self._split(q)
        p = self.params
        th1 = q[0]
        psi2 = th1 + gamma
        w2e = float(self.link2.phi_tip @ d2)
        c1, s1, c2, s2 = math.cos(th1), math.sin(th1), math.cos(psi2), math.sin(psi2)
        return (c1 * p.length1 - s1 * w1e + c2 * p.length2 - s2 * w2e,
                s1 * p.length1 + c1 * w1e + s2 * p.length2 + c2 * w2e)

    def outputs(self, q, qd) -> list[float]:
        """Values in OUTPUT_NAMES order."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        x, y = self.tip_position(q)
        return [float(q[0]), float(q[1]), float(qd[0]), float(qd[1]),
                float(self.link1.phi_tip @ q[self.i1:self.i2]), float(self.link2.phi_tip @ q[self.i2:]),
                x, y, self.energy(q, qd)]

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        q = np.zeros(self.n)
        q[0], q[1] = self.params.theta1_0, self.params.theta2_0
        return q, np.zeros(self.n)

    # -- linearisation
    def linear_modes(self, theta2: float) -> list[tuple[float, float]]:
        """(wn, zeta) of the flexible modes linearised at rest at elbow angle theta2 (theta1 is cyclic),
        sorted by wn: eigenvalues of [[0, I], [-M^-1 K, -M^-1 D]] with M = M([0, theta2, 0...])."""
        q = np.zeros(self.n)
        q[1] = theta2
        M = self.mass_matrix(q)
        n = self.n
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.linalg.solve(M, self.K)
        A[n:, n:] = -np.linalg.solve(M, self.D)
        out = []
        for lam in np.linalg.eigvals(A):
            if lam.imag > 1e-9 * max(1.0, abs(lam)):
                out.append((float(abs(lam)), float(-lam.real / abs(lam))))
        return sorted(out)

    def highest_frequency(self, theta2: float) -> float:
        """The highest undamped flexible frequency at rest at theta2 (0 for a rigid arm)."""
        if self.n1 + self.n2 == 0:
            return 0.0
        q = np.zeros(self.n)
        q[1] = theta2
        Lc = np.linalg.cholesky(self.mass_matrix(q))
        Li = np.linalg.inv(Lc)
        lam = np.linalg.eigvalsh(Li @ self.K @ Li.T)
        return math.sqrt(max(float(lam[-1]), 0.0))


# ------------------------------------------------------------------------------------------- integrator

_S3 = math.sqrt(3.0)
GL2_A = ((0.25, 0.25 - _S3 / 6.0), (0.25 + _S3 / 6.0, 0.25))
GL2_B = (0.5, 0.5)
GL2_C = (0.5 - _S3 / 6.0, 0.5 + _S3 / 6.0)


class GL2Stepper:
    """Two-stage Gauss-Legendre steps of the arm with u held over each host step (module docstring)."""

    def __init__(self, model: ArmModel, substep_omega: float = SUBSTEP_OMEGA):
        self.model = model
        w = model.highest_frequency(model.params.theta2_0)
        self.h_max = substep_omega / w if w > 0 else math.inf
        self.iterations = 0          # total Newton iterations (for the benchmark)
        self._last = None            # (h, stage accelerations, u) of the previous sub-step: the next guess
        self._newton = self._newton_key = self._MiB = None

    def substeps(self, H: float) -> int:
        return 1 if not math.isfinite(self.h_max) else max(1, math.ceil(H / self.h_max - 1e-12))

    def step(self, q, v, u, H: float) -> tuple[np.ndarray, np.ndarray]:
        """The state after H with u = (torque1, torque2) held."""
        if H == 0.0:
            return q, v
        u = np.asarray(u, dtype=float)
        n_sub = self.substeps(H)
        h = H / n_sub
        for _ in range(n_sub):
            q, v = self._substep(q, v, u, h, self._newton_matrix(q, h))
        return q, v

    def _newton_matrix(self, q, h):
        """The inverse Jacobian of the stage equations with the linear part frozen:
        (I + A^2 (x) h^2 M^-1 K + A (x) h M^-1 D)^-1 (simplified Newton; the residual is evaluated in full,
        so this matrix only sets the speed of convergence). Recomputed when h changes or the elbow has
        turned NEWTON_REFRESH rad since (M depends on theta2 and, a little, the deflections)."""
        key = self._newton_key
        if key is not None and key[0] == h and abs(q[1] - key[1]) <= NEWTON_REFRESH:
            return self._newton
        m = self.model
        Mi = np.linalg.inv(m.mass_matrix(q))
        A = np.array(GL2_A)
        J = np.eye(2 * m.n) + np.kron(A @ A, h * h * (Mi @ m.K)) + np.kron(A, h * (Mi @ m.D))
        self._newton, self._newton_key, self._MiB = np.linalg.inv(J), (h, float(q[1])), Mi @ m.B
        return self._newton

    def _guess(self, q, v, u, h):
        """Stage accelerations to start from: the previous sub-step's stage line extrapolated (plus the
        jump of M^-1 B u when the input changed), or the acceleration at the start on the first one."""
        if self._last is None or self._last[0] != h:
            A0 = self.model.accelerations(q[None], v[None], u)[0]
            return np.stack((A0, A0))
        _, L, u_last = self._last
        c1, c2 = GL2_C
        slope = (L[1] - L[0]) / (c2 - c1)
        guess = np.stack((L[0] + slope * (1.0 + c1 - c1), L[0] + slope * (1.0 + c2 - c1)))
        if not np.array_equal(u, u_last):
            guess += self._MiB @ (u - u_last)
        return guess

    def _substep(self, q, v, u, h, J):
        """One sub-step: simplified Newton on the two stage accelerations."""
        acc = self.model.accelerations
        n = self.model.n
        A = np.array(GL2_A)
        L = self._guess(q, v, u, h)
        last = math.inf
        for _ in range(MAX_ITERATIONS):
            V = v + h * (A @ L)
            Q = q + h * (A @ V)
            R = L - acc(Q, V, u)
            change = float(np.max(np.abs(R)))
            L = L - (J @ R.reshape(2 * n)).reshape(2, n)
            scale = max(float(np.max(np.abs(L))), 1e-300)
            self.iterations += 1
            if change <= ITERATION_TOL * scale or (change >= last and change <= STALL_TOL * scale):
                break
            last = change
        else:
            raise ArmError(f"the Gauss-Legendre stages did not converge in {MAX_ITERATIONS} iterations "
                           f"(sub-step {h!r} s)")
        self._last = (h, L, u.copy())
        V = v + h * (A @ L)
        return q + h * 0.5 * (V[0] + V[1]), v + h * 0.5 * (L[0] + L[1])
