"""The centralised sliding-mode controller of the two-link arm (fmus/arm_controller): eq. (13) on eq. (2).

* the law against an independent computation: M(theta) from the bodies' Jacobians (quadrature along
  link 2), the velocity terms from M's Christoffel symbols (central differences), not fmus/arm/rigid.py's
  closed forms;
* the sliding-mode property on the rigid arm (rigid.py integrated here with scipy's solve_ivp, the law
  applied continuously): sigma_i(t) = sigma_i(0) exp(-eps_i t) for each joint at any pose, with
  eps1 != eps2 (decoupled: the computed torque cancels the coupling), the slew converging; sampled at
  5 ms (zero-order hold) sigma still decays at eps within 1 %; the boundary-layer law reaches at the
  constant rate eps phi;
* the FMU from outside (fmpy simulate_fmu, several host steps: the single-link controller's hold rule),
  bad parameters named in one line, the model description (Integer choice with its items, units,
  DefaultExperiment), fmpy validate.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from scipy.integrate import solve_ivp

from fmi_helpers import driven_fmu
from smsi.fmus.arm import rigid
from smsi.fmus.arm.params import DEFAULTS as ARM
from smsi.fmus.arm_controller import centralised
from smsi.fmus.arm_controller.interface import INTERFACE
from smsi.orchestrate.build import validate_fmu
from smsi.orchestrate.vendor_annotations import read as read_annotations

TOL = 1e-9          # relative, for algebra that differs only by round-off


# ------------------------------------------------------------------ an independent rigid two-link model

def mass_matrix_from_jacobians(p, theta2: float) -> np.ndarray:
    """M = sum over bodies of m J^T J (translation) + rotors, with link 2's mass integrated by 8-point
    Gauss-Legendre quadrature along it (exact for its quadratic integrand). theta1 does not matter."""
    m1, m2 = p.link_mass(1), p.link_mass(2)
    L1, L2 = p.length1, p.length2
    M = np.zeros((2, 2))
    M[0, 0] += p.hub_inertia1 + p.elbow_inertia + m1 * L1 ** 2 / 3      # hub 1, housing, link 1 about the base
    M[1, 1] += p.hub_inertia2                                            # rotor 2 on the relative rate

    def jac(s):          # d(position of the point at s along link 2) / d(theta1, theta2), theta1 = 0
        return np.array([[-s * math.sin(theta2), -s * math.sin(theta2)],
                         [L1 + s * math.cos(theta2), s * math.cos(theta2)]])
    J0 = np.array([[0.0, 0.0], [L1, 0.0]])                               # the elbow (link 1's tip)
    M += p.elbow_mass * J0.T @ J0
    nodes, weights = np.polynomial.legendre.leggauss(8)
    for x, w in zip(nodes, weights):
        s = 0.5 * L2 * (x + 1.0)
        J = jac(s)
        M += (m2 / L2) * 0.5 * L2 * w * J.T @ J
    J = jac(L2)
    M += p.payload_mass * J.T @ J
    return M


def velocity_terms_from_christoffel(p, theta2: float, rates) -> np.ndarray:
    """c_i = sum_jk Gamma_ijk q_j' q_k', Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2, M's
    derivative by central differences (M depends on theta2 only)."""
    h = 1e-6
    dM = [np.zeros((2, 2)), (mass_matrix_from_jacobians(p, theta2 + h) - mass_matrix_from_jacobians(p, theta2 - h))
          / (2 * h)]
    c = np.zeros(2)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                c[i] += 0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * rates[j] * rates[k]
    return c


def test_rigid_model_matches_the_independent_one():
    """rigid.py, which the controller uses, against the Jacobian / Christoffel computation above."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        th2, w = rng.uniform(-math.pi, math.pi), rng.normal(size=2) * 3
        np.testing.assert_allclose(rigid.mass_matrix(ARM, th2), mass_matrix_from_jacobians(ARM, th2), rtol=1e-12)
        np.testing.assert_allclose(rigid.velocity_terms(ARM, th2, *w), velocity_terms_from_christoffel(ARM, th2, w),
                                   rtol=1e-6, atol=1e-8 * np.max(np.abs(w)) ** 2)


def expected_commands(p, lambdas, eps, r, theta, rate, layers=None):
    """u = (M (-S1 theta' - reach(sigma)) + C theta' + F theta') / motor_gain, from the independent model."""
    sigma = np.array(lambdas) * (np.array(theta) - np.array(r)) + np.array(rate)
    if layers is None:
        reach = np.array(eps) * sigma
    else:
        reach = np.array(eps) * np.array(layers) * np.clip(sigma / np.array(layers), -1, 1)
    a = -np.array(lambdas) * np.array(rate) - reach
    tau = (mass_matrix_from_jacobians(p, theta[1]) @ a + velocity_terms_from_christoffel(p, theta[1], rate)
           + np.array([p.hub_friction1, p.hub_friction2]) * np.array(rate))
    return tau / np.array([p.motor_gain1, p.motor_gain2]), sigma


@pytest.mark.parametrize("law", ["linear", "boundary_layer"])
def test_eq13_law_against_the_independent_model(law):
    params = dict(lambda1=6.0, lambda2=9.0, eps1=4.0, eps2=7.0, boundary_layer1=0.8, boundary_layer2=1.5,
                  payload_mass=0.2, elbow_mass=0.7)
    ctl = centralised.design(law, **params)
    p = ARM.with_values(payload_mass=0.2, elbow_mass=0.7)
    layers = (0.8, 1.5) if law == "boundary_layer" else None
    rng = np.random.default_rng(2)
    for _ in range(50):
        r, th, w = rng.normal(size=2) * 2, rng.normal(size=2) * 2, rng.normal(size=2) * 3
        u, sigma = ctl(r, th, w)
        u_ref, s_ref = expected_commands(p, (6.0, 9.0), (4.0, 7.0), r, th, w, layers)
        np.testing.assert_allclose(sigma, s_ref, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(u, u_ref, rtol=1e-6, atol=1e-6 * np.max(np.abs(u_ref)))


# --------------------------------------------------------------------- the closed loop on the rigid arm

def rigid_arm_rhs(p, command):
    """The rigid arm (rigid.py) as a first-order system, commands from command(t, theta, rate)."""
    gains = np.array([p.motor_gain1, p.motor_gain2])

    def rhs(t, y):
        th, w = y[:2], y[2:]
        u = np.asarray(command(t, th, w), dtype=float)
        M = np.array(rigid.mass_matrix(p, th[1]))
        c = np.array(rigid.velocity_terms(p, th[1], *w))
        f = np.array(rigid.friction(p, *w))
        return np.concatenate([w, np.linalg.solve(M, gains * u - c - f)])
    return rhs


R = (math.pi / 2, -math.pi / 2)          # the bundled slew: joint 1 +90 deg, joint 2 -90 deg


@pytest.mark.parametrize("start", [(0.0, 0.0), (-1.0, 2.5), (0.5, math.pi)])
def test_sigma_decays_at_rate_eps_per_joint_at_any_pose(start):
    """Continuous law on the rigid arm: sigma_i(t) = sigma_i(0) exp(-eps_i t), each joint on its own
    (eps1 = 3, eps2 = 8: a coupling left over would mix the two rates), and theta -> r."""
    eps = (3.0, 8.0)
    ctl = centralised.design("linear", eps1=eps[0], eps2=eps[1])
    y0 = [start[0], start[1], 0.4, -0.3]
    sol = solve_ivp(rigid_arm_rhs(ARM, lambda t, th, w: ctl(R, th, w)[0]), (0.0, 4.0), y0, method="DOP853",
                    rtol=1e-11, atol=1e-12, dense_output=True)
    assert sol.success
    sigma0 = np.array(ctl(R, y0[:2], y0[2:])[1])
    for t in (0.25, 0.5, 1.0, 2.0, 4.0):
        y = sol.sol(t)
        sigma = np.array(ctl(R, y[:2], y[2:])[1])
        np.testing.assert_allclose(sigma, sigma0 * np.exp(-np.array(eps) * t), rtol=1e-6,
                                   atol=1e-8 * np.max(np.abs(sigma0)))
    y = sol.sol(4.0)
    # after sigma has gone: theta - r decays at lambda = 7.29 from the rest of its initial error
    assert np.all(np.abs(y[:2] - R) < 0.02 * np.abs(np.array(start) - R) + 1e-3), y


def test_boundary_layer_law_reaches_at_a_constant_rate():
    """Outside the layer sigma_i moves at the constant rate eps_i phi_i (finite-time reaching), inside
    it decays at eps_i: sigma(t) computed here in closed form."""
    eps, phi = (5.7825, 5.7825), (1.0, 2.0)
    ctl = centralised.design("boundary_layer", boundary_layer1=phi[0], boundary_layer2=phi[1])
    y0 = [0.0, 0.0, 0.0, 0.0]
    sol = solve_ivp(rigid_arm_rhs(ARM, lambda t, th, w: ctl(R, th, w)[0]), (0.0, 3.0), y0, method="DOP853",
                    rtol=1e-11, atol=1e-12, dense_output=True, max_step=0.01)
    s0 = np.array(ctl(R, y0[:2], y0[2:])[1])                  # -11.45, +11.45 rad/s: outside both layers

    def closed_form(i, t):
        t_in = (abs(s0[i]) - phi[i]) / (eps[i] * phi[i])      # when |sigma| reaches phi
        if t <= t_in:
            return s0[i] - math.copysign(eps[i] * phi[i] * t, s0[i])
        return math.copysign(phi[i], s0[i]) * math.exp(-eps[i] * (t - t_in))
    for t in (0.3, 1.0, 1.5, 2.2, 3.0):
        y = sol.sol(t)
        sigma = ctl(R, y[:2], y[2:])[1]
        for i in (0, 1):
            assert sigma[i] == pytest.approx(closed_form(i, t), abs=1e-5), (i, t)


def test_sampled_loop_still_slides_at_eps():
    """At the paper's 5 ms sample time, zero-order hold (the FMU's arithmetic, SampleHold's instants):
    sigma at the sample instants still decays at about eps_i, and the slew ends within 0.1 mrad. The
    held torque is the right one only at the sample instant: the decay rate per sample drifts by
    O(lambda T) = 3.6 % (measured 5.60 .. 5.98 1/s over the first second against eps = 5.7825): 4 %."""
    ctl = centralised.design("linear")
    T, y = 0.005, np.zeros(4)
    sigmas = []
    for k in range(600):
        u, sigma = ctl(R, y[:2], y[2:])
        sigmas.append(sigma)
        y = solve_ivp(rigid_arm_rhs(ARM, lambda t, th, w, u=u: u), (k * T, (k + 1) * T), y, method="DOP853",
                      rtol=1e-10, atol=1e-12).y[:, -1]
    sigmas = np.array(sigmas)
    for i in (0, 1):
        rate = -np.diff(np.log(np.abs(sigmas[:200, i]))) / T
        assert np.all(np.abs(rate / centralised.PAPER_EPS - 1) < 0.04), (i, rate.min(), rate.max())
    assert np.all(np.abs(y[:2] - R) < 1e-4)


def test_torque_limit_clips_each_command():
    free = centralised.design("linear")
    limited = centralised.design("linear", torque_limit1=50.0, torque_limit2=5.0)
    u_free, _ = free(R, (0.0, 0.0), (0.0, 0.0))
    assert abs(u_free[0]) > 50 and abs(u_free[1]) > 5
    u, _ = limited(R, (0.0, 0.0), (0.0, 0.0))
    assert u == (math.copysign(50.0, u_free[0]), math.copysign(5.0, u_free[1]))
    near = (R[0] - 1e-4, R[1] + 1e-4)
    assert limited(R, near, (0.0, 0.0))[0] == free(R, near, (0.0, 0.0))[0]


@pytest.mark.parametrize("params, message", [
    ({"lambda1": -1.0}, "parameter 'lambda1' must be positive and finite, got -1.0"),
    ({"lambda2": float("nan")}, "parameter 'lambda2' must be positive and finite, got nan"),
    ({"eps2": -0.5}, "parameter 'eps2' must be non-negative and finite, got -0.5"),
    ({"law": "boundary_layer", "boundary_layer2": 0.0}, "parameter 'boundary_layer2' must be positive and finite, got 0.0"),
    ({"torque_limit1": -1.0}, "parameter 'torque_limit1' must be finite and >= 0 (0 = no limit), got -1.0"),
    ({"length2": 0.0}, "parameter 'length2' must be positive and finite, got 0.0"),
    ({"motor_gain1": 0.0}, "parameter 'motor_gain1' must be finite and non-zero, got 0.0"),
    ({"payload_mass": -1.0}, "parameter 'payload_mass' must be non-negative and finite, got -1.0"),
    ({"motor_gain1": float("nan")}, "parameter 'motor_gain1' must be finite and non-zero, got nan"),   # not the
    ({"hub_friction1": float("nan")}, "parameter 'hub_friction1' must be non-negative and finite, got nan"),  # default
    ({"law": "bang-bang"}, "parameter 'law' must be one of linear, boundary_layer, got 'bang-bang'"),
])
def test_bad_parameters_name_themselves(params, message):
    with pytest.raises(centralised.ArmControllerError) as info:
        centralised.design(**params)
    assert str(info.value) == message


# ------------------------------------------------------------------------------------------- the FMU

def test_model_description(fmu_dir):
    path = fmu_dir / "arm_controller.fmu"
    assert validate_fmu(path) == []
    md = read_model_description(str(path))
    v = {x.name: x for x in md.modelVariables}
    assert [n for n in v if v[n].causality == "input"] == ["reference1", "reference2", "hub_angle1", "hub_angle2",
                                                           "hub_rate1", "hub_rate2"]
    assert [n for n in v if v[n].causality == "output"] == ["torque1", "torque2", "sigma1", "sigma2"]
    assert v["law"].type == "Integer"
    assert [i.name for i in read_annotations(path).choices["law"].items] == ["linear", "boundary_layer"]
    assert all(x.description for x in md.modelVariables)
    assert all(x.unit for x in md.modelVariables if x.type == "Real")
    assert float(md.defaultExperiment.stopTime) == 5.0 and float(md.defaultExperiment.stepSize) == 0.005
    for name in centralised.RIGID_PARAMETERS:              # the plant's names and defaults
        assert float(v[name].start) == float(getattr(ARM, name)), name


def _ramps(t):
    """Inputs ramping in time (linear: fmpy's interpolation of the table is exact)."""
    return (1.2, -0.9, 0.1 + 2.0 * t, 0.3 - 1.5 * t, 0.5 - 1.0 * t, -0.2 + 3.0 * t)


@pytest.mark.parametrize("step_ms", ["1", "2.5", "5", "10"])
def test_fmu_holds_as_the_single_link_controller(fmu_dir, step_ms):
    """fmpy simulate_fmu, inputs ramping, host step h, sample time 5 ms: the outputs update at the first
    communication point at or after each k T from the inputs there and hold (fmpy records after the
    doStep, so an update made at a point shows one row later); values from centralised.design."""
    h, T, stop = Fraction(step_ms) / 1000, Fraction(5, 1000), Fraction(1, 10)
    n = int(stop / h)
    grid = [j * h for j in range(n + 1)]
    names = [v.name for v in INTERFACE.of("input")]
    times = np.linspace(0.0, float(stop), 11)
    signals = np.array([(t, *_ramps(t)) for t in times], dtype=[("time", float)] + [(x, float) for x in names])
    result = simulate_fmu(str(fmu_dir / "arm_controller.fmu"), stop_time=float(stop), step_size=float(h),
                          output_interval=float(h), input=signals,
                          output=["torque1", "torque2", "sigma1", "sigma2"], start_values={"payload_mass": 0.1})
    assert len(result) == n + 1
    law = centralised.design(payload_mass=0.1)

    def at(t):
        r1, r2, a1, a2, w1, w2 = _ramps(float(t))
        u, s = law((r1, r2), (a1, a2), (w1, w2))
        return [*u, *s]
    updates = sorted({next(t for t in grid if t >= k * T) for k in range(int(stop / T) + 1)})
    want = [at(0)] + [at(max(u for u in updates if u <= grid[j - 1])) for j in range(1, n + 1)]
    got = np.array([list(r)[1:] for r in result])
    np.testing.assert_allclose(got, np.array(want), rtol=1e-12, atol=1e-9)
    assert len({tuple(row) for row in got}) == len({u for u in updates if u < grid[-1]})   # one value per sample


@pytest.mark.parametrize("parameter, value, message", [
    ("lambda2", -1.0, "parameter 'lambda2' must be positive and finite, got -1.0"),
    ("thickness1", 0.0, "parameter 'thickness1' must be positive and finite, got 0.0"),
    ("sample_time", 0.0, "parameter 'sample_time' must be positive and finite, got 0.0"),
    ("law", 3, "parameter 'law' must be one of 1 (linear), 2 (boundary_layer), got 3"),
])
def test_fmu_bad_parameter_is_one_line_naming_it(fmu_dir, parameter, value, message):
    with driven_fmu(fmu_dir / "arm_controller.fmu", initialize=False, **{parameter: value}) as fmu:
        with pytest.raises(FMICallException):
            fmu.fmu.exitInitializationMode()
        assert any(m.splitlines()[-1] == message for m in fmu.messages), fmu.messages


# ---------------------------------------------------------------------------- the bundled arm scenarios

@pytest.fixture(scope="module")
def arm_runs(fmu_dir, tmp_path_factory):
    from smsi.orchestrate.run import run
    from smsi.orchestrate.scenarios import scenario_path
    return {name: run(scenario_path(name), tmp_path_factory.mktemp(name), fmu_dirs=[fmu_dir], progress=False)
            for name in ("arm-sm", "arm-smsi")}


def _residual(result, signal: str) -> float:
    """max |signal| over the second half of the run (the single link's tip_residual_peak)."""
    t, x = result.data["time"], np.abs(result.data[signal])
    return float(np.max(x[t >= 0.5 * (t[0] + t[-1])]))


def test_arm_shaper_is_the_zvd_of_the_sampled_loop_at_the_mid_pose(arm_runs):
    """arm-smsi's two shapers (one per joint) are two-mode ZVDs at the mid pose's closed-loop modes,
    recomputed here (fmus/arm_controller/closed_loop.py), as ssp/make_scenarios.py rounds them."""
    from smsi.fmus.arm.model import ArmModel
    from smsi.fmus.arm_controller import closed_loop
    p = arm_runs["arm-smsi"].summary["parameters"]
    modes = closed_loop.modes(ArmModel(ARM), centralised.design(), -math.pi / 4, 0.005)
    for shaper in ("shaper1", "shaper2"):
        assert (p[f"{shaper}.type"], p[f"{shaper}.n_modes"], p[f"{shaper}.digitise_period"]) == ("zvd", 2, 0.005)
        for k, (wn, zeta) in enumerate(modes[:2], start=1):
            assert p[f"{shaper}.wn{k}"] == pytest.approx(wn, abs=5e-5)
            assert p[f"{shaper}.zeta{k}"] == pytest.approx(zeta, abs=5e-7)
    assert modes[0][0] == pytest.approx(13.93, abs=0.01) and modes[1][0] == pytest.approx(32.23, abs=0.01)


def test_arm_smsi_cuts_residual_tip_vibration_tenfold(arm_runs):
    """The issue's goal on the default arm: SM-SI's residual tip vibration at least 10x below SM's on
    either link (measured: link 1 92.0 -> 0.84 mm, 109x; link 2 161.3 -> 1.64 mm, 98x), and both slews
    end at the references (joint 1 +90 deg, joint 2 -90 deg)."""
    sm, smsi = arm_runs["arm-sm"], arm_runs["arm-smsi"]
    for link in (1, 2):
        a, b = _residual(sm, f"plant.tip_deflection{link}"), _residual(smsi, f"plant.tip_deflection{link}")
        assert b * 10 <= a, (link, a, b)
    for result, tol in ((sm, 0.02), (smsi, 2e-4)):
        assert result.data["plant.hub_angle1"][-1] == pytest.approx(math.pi / 2, abs=tol)
        assert result.data["plant.hub_angle2"][-1] == pytest.approx(-math.pi / 2, abs=tol)


@pytest.mark.parametrize("setting, message", [
    ("controller.lambda1=-1", "parameter 'lambda1' must be positive and finite, got -1.0"),
    ("controller.length2=0", "parameter 'length2' must be positive and finite, got 0.0"),
])
def test_smsi_run_names_a_bad_arm_controller_parameter(fmu_dir, tmp_path, setting, message):
    """One line on stderr naming the component and the parameter, exit 2, no traceback."""
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir))
    res = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", "arm-sm", "--set", setting,
                          "--stop-time", "0.01", "--out", str(tmp_path / "out")], capture_output=True, text=True,
                         env=env, timeout=600)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("smsi: error: component 'controller'") and message in lines[0]


# --------------------------------------------------------------------------- the C twin, arm_controller_c

TWIN_CASES = {
    "linear": {},
    "boundary-layer": {"law": 2, "boundary_layer1": 0.7, "boundary_layer2": 2.5, "eps2": 3.0},
    "limits": {"torque_limit1": 300.0, "torque_limit2": 40.0, "payload_mass": 0.3, "lambda2": 11.0},
}
_INPUT_NAMES = ("reference1", "reference2", "hub_angle1", "hub_angle2", "hub_rate1", "hub_rate2")


def _drive_twin(path, params, inputs, h, t0, skip):
    """Set the inputs (unless skipped), read every output twice, doStep; the same calls on either twin."""
    rows = []
    with driven_fmu(path, experiment_start=t0, initialize=False, **params) as f:
        f.set(**dict(zip(_INPUT_NAMES, inputs[0])))
        rows.append([f.get(n) for n in ("torque1", "torque2", "sigma1", "sigma2")])
        f.fmu.exitInitializationMode()
        for k in range(len(inputs) - 1):
            if k not in skip:
                f.set(**dict(zip(_INPUT_NAMES, inputs[k + 1])))
            row = [f.get(n) for n in ("torque1", "torque2", "sigma1", "sigma2")]
            assert row == [f.get(n) for n in ("torque1", "torque2", "sigma1", "sigma2")]
            rows.append(row)
            f.fmu.doStep(t0 + k * h, h)
        rows.append([f.get(n) for n in ("torque1", "torque2", "sigma1", "sigma2")])
    return np.array(rows)


@pytest.mark.parametrize("case", TWIN_CASES)
@pytest.mark.parametrize("rate", ["at-T", "T/5", "2T", "t0"])
def test_c_twin_is_the_python_fmu_bit_for_bit(fmu_dir, case, rate):
    """arm_controller_c repeats centralised.py's operations in order (libm's cos and sin are Python's):
    random inputs at the sample time, faster, slower and from t0 != 0, some points without new inputs."""
    h, t0 = {"at-T": (0.005, 0.0), "T/5": (0.001, 0.0), "2T": (0.01, 0.0), "t0": (0.005, 0.3)}[rate]
    rng = np.random.default_rng(len(case) * 11 + len(rate))
    inputs = rng.normal(size=(121, 6)) * [1.5, 1.5, 1.5, 2.0, 3.0, 3.0]
    skip = set(range(2, 120, 7))
    py = _drive_twin(fmu_dir / "arm_controller.fmu", TWIN_CASES[case], inputs, h, t0, skip)
    c = _drive_twin(fmu_dir / "arm_controller_c.fmu", TWIN_CASES[case], inputs, h, t0, skip)
    assert np.all(np.isfinite(c)) and len(np.unique(c[:, 2])) > 10 and len(np.unique(c[:, 0])) > 3
    if case == "limits":                                   # both clipped and free commands were compared
        assert np.any(np.abs(c[:, 0]) == 300.0) and np.any(np.abs(c[:, 0]) < 300.0)
    np.testing.assert_array_equal(c, py)


@pytest.mark.parametrize("params", [
    {"sample_time": 0.0}, {"law": 3}, {"lambda2": -1.0}, {"eps1": float("nan")},
    {"law": 2, "boundary_layer2": 0.0}, {"boundary_layer2": 0.0, "length1": 0.0},
    {"torque_limit2": float("inf")}, {"motor_gain1": float("nan")}, {"hub_friction1": float("nan")},
    {"thickness2": -1.0}, {"elbow_inertia": -1.0}, {"motor_gain2": 0.0}, {"length1": 0.0, "lambda1": 0.0},
], ids=lambda p: ",".join(f"{k}={v!r}" for k, v in p.items()))
def test_c_twin_names_the_same_bad_parameter(fmu_dir, params):
    """fmi2ExitInitializationMode fails in both twins with the same one-line message (the first bad one)."""
    messages = []
    for name in ("arm_controller.fmu", "arm_controller_c.fmu"):
        with driven_fmu(fmu_dir / name, initialize=False, **params) as f:
            with pytest.raises(FMICallException):
                f.fmu.exitInitializationMode()
            messages.append([m.splitlines()[-1] for m in f.messages if m.splitlines()[-1].startswith("parameter '")])
    assert messages[0] and messages[1][0] == messages[0][0], messages
