"""The compiled tick loop (orchestrate/compiled_loop.py, orchestrate/c/tick_loop.c) against the Python loop.

Bit-identical results (results.csv and results.mcap bytes) over every bundled scenario on the native set,
both algorithms; the same errors, points and steps on the toy FMUs' injected failures (forced with
loop="c", which runs any FMI 2 FMU); chunks that still let a signal or a pacer end the run; the reasons
the Python loop runs instead."""
from __future__ import annotations

import ctypes
import json
import math
import os
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))
from toyfmus import toy_system  # noqa: E402

from fast_subset import one_fast  # noqa: E402
from smsi.orchestrate import compiled_loop  # noqa: E402
from smsi.orchestrate.errors import SimulationError, SmsiError  # noqa: E402
from smsi.orchestrate.master import run_master  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402
from smsi.orchestrate.scenarios import scenario_names  # noqa: E402
from smsi.orchestrate.sinks import MemorySink  # noqa: E402

SCENARIOS = scenario_names()


def test_there_are_bundled_scenarios():
    assert len(SCENARIOS) >= 6 and "smsi" in SCENARIOS


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("scenario", one_fast(SCENARIOS, "smsi"))
def test_bundled_scenario_results_are_bit_identical_in_c_and_python(fmu_dir, tmp_path, scenario, algorithm):
    replace = with_native(scenario, fmu_dir=fmu_dir)
    out = {}
    for loop in ("c", "python"):
        result = run(scenario, tmp_path / loop, fmu_dirs=[fmu_dir], replace=replace, algorithm=algorithm,
                     progress=False, plots=False, loop=loop)
        assert result.summary["loop"] == loop
        out[loop] = tmp_path / loop
    for name in ("results.csv", "results.mcap"):
        assert (out["c"] / name).read_bytes() == (out["python"] / name).read_bytes(), name
    c, py = (json.loads((out[k] / "summary.json").read_text()) for k in ("c", "python"))
    assert c["metrics"] == py["metrics"] and c["steps"] == py["steps"]
    assert c["metrics"] or scenario.startswith("arm-")      # the two-link arm has no single-link metrics


def test_auto_runs_the_c_loop_for_the_native_set(fmu_dir, tmp_path):
    result = run("smsi", tmp_path, fmu_dirs=[fmu_dir], replace=with_native("smsi", fmu_dir=fmu_dir), log=False,
                 progress=False)
    assert result.summary["loop"] == "c" and "loop_note" not in result.summary


def test_auto_keeps_the_python_loop_for_a_python_fmu():
    result = run_master(toy_system("chain"))
    assert result.loop == "python"
    assert result.loop_note.startswith("component 'src' is a Python FMU")


def _both(system_of, **kw):
    """(MasterResult or the error, sink) for loop c and python."""
    out = {}
    for loop in ("c", "python"):
        sink = MemorySink()
        try:
            result = run_master(system_of(), sinks=[sink], loop=loop, **kw)
        except SmsiError as e:
            result = e
        out[loop] = (result, sink)
    return out


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("kind, periods", [("chain", None), ("delay", None), ("loop", None),
                                           ("delay", {"gain": 0.3}), ("chain", {"integ": 0.3})])
def test_toy_systems_agree_bit_for_bit_with_multi_rate(kind, periods, algorithm):
    given = {"integ__x0": 1.0} if kind != "delay" else {}
    out = _both(lambda: toy_system(kind, algorithm=algorithm, periods=periods, stop_time=2.1, gain__k=-0.7,
                                   **given))
    (rc, sc), (rp, sp) = out["c"], out["python"]
    assert rc.loop == "c" and rp.loop == "python"
    assert sc.times == sp.times and len(sc.times) == 22
    assert np.array(sc.rows).tobytes() == np.array(sp.rows).tobytes()
    assert (rc.steps_done, rc.points_logged) == (rp.steps_done, rp.points_logged) == (21, 22)


def test_integer_and_boolean_outputs_keep_their_type(tmp_path):
    out = _both(lambda: toy_system("delay", src__count=3))
    assert out["c"][1].rows == out["python"][1].rows


@pytest.mark.parametrize("parameters, message", [
    ({"src__fail_at": 0.5}, "component 'src' returned fmi2Discard in doStep at t=0.5 s: injected failure at t=0.5"),
    ({"src__nan_at": 0.3}, "component 'src' output 'y' is NaN at t=0.3 s"),
])
def test_failures_give_the_python_loops_error_points_and_rows(parameters, message):
    out = _both(lambda: toy_system("chain", **parameters))
    for loop in ("c", "python"):
        error, sink = out[loop]
        assert isinstance(error, SimulationError) and str(error) == message, loop
    (ec, sc), (ep, sp) = out["c"], out["python"]
    assert sc.times == sp.times and sc.rows == sp.rows
    assert (ec.result.steps_done, ec.result.points_logged) == (ep.result.steps_done, ep.result.points_logged)


class _StopAtCall:
    """A pacer (paces=False, as SignalStop) that ends the run at its n-th call."""
    paces = False

    def __init__(self, n):
        self.n, self.calls = n, 0

    def wait_until(self, t):
        self.calls += 1
        if self.calls == self.n:
            raise SimulationError(f"stopped at t={t:g}")


def test_a_signal_ends_the_compiled_run_at_the_next_chunk_with_every_point_logged(fmu_dir):
    replace = with_native("smsi", fmu_dir=fmu_dir)
    from smsi.orchestrate.fmu_store import open_system
    full, stopped = MemorySink(), MemorySink()
    with open_system("smsi", [fmu_dir]) as system:
        run_master(system, sinks=[full], replace=replace)
        pacer = _StopAtCall(2)
        with pytest.raises(SimulationError) as e:
            run_master(system, sinks=[stopped], replace=replace, pacer=pacer)
    chunk = compiled_loop.CHUNK_TICKS
    assert str(e.value) == f"stopped at t={chunk * 0.001:g}"
    assert e.value.result.loop == "c"
    assert (e.value.result.points_logged, e.value.result.steps_done) == (chunk + 1, chunk)
    assert stopped.times == full.times[:chunk + 1] and stopped.rows == full.rows[:chunk + 1]


def test_a_pacer_that_paces_is_asked_before_every_point():
    class Counting:
        paces = True

        def __init__(self):
            self.times = []

        def wait_until(self, t):
            self.times.append(t)
    pacers = {}
    for loop in ("c", "python"):
        pacers[loop] = Counting()
        run_master(toy_system("chain"), pacer=pacers[loop], loop=loop)
    assert pacers["c"].times == pacers["python"].times and len(pacers["c"].times) == 11


def test_progress_reaches_the_end():
    seen = []
    run_master(toy_system("chain", stop_time=5.0), loop="c", progress=lambda k, n: seen.append((k, n)))
    assert seen[0] == (0, 50) and seen[-1] == (50, 50)


def test_without_gcc_the_python_loop_runs_with_the_reason(monkeypatch, tmp_path):
    from smsi.orchestrate import fmu_store
    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    monkeypatch.setattr(compiled_loop, "library_dir", lambda: tmp_path / "loop")
    monkeypatch.setattr(fmu_store, "c_compiler", lambda: None)
    monkeypatch.setattr(compiled_loop, "native_problem", lambda plan: None)     # as if the toys were native
    result = run_master(toy_system("chain"))
    assert result.loop == "python"
    assert result.loop_note == "no C compiler (gcc) on PATH to build the compiled loop"
    with pytest.raises(SmsiError, match=r"^--loop c: no C compiler \(gcc\) on PATH"):
        run_master(toy_system("chain"), loop="c")


def test_the_library_is_built_once_into_its_own_cache_folder_per_source_version(monkeypatch, tmp_path):
    source = tmp_path / "tick_loop.c"
    source.write_bytes(compiled_loop.SOURCES[0].read_bytes())
    monkeypatch.setattr(compiled_loop, "SOURCES", (source, *compiled_loop.SOURCES[1:]))
    key = compiled_loop.library_key()
    source.write_bytes(source.read_bytes() + b"\n/* an edit */\n")
    assert compiled_loop.library_key() != key
    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    monkeypatch.setattr(compiled_loop, "library_dir", lambda: tmp_path / "loop" / compiled_loop.library_key())
    lib = compiled_loop.library()
    built = tmp_path / "loop" / compiled_loop.library_key() / compiled_loop.LIBRARY_NAME
    assert built.is_file() and lib._name == str(built)


def test_cli_loop_option_and_summary(fmu_dir, tmp_path):
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir))
    for loop, expected in (("auto", "c"), ("python", "python")):
        out = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", "smsi", "--native", "--no-log",
                              "--stop-time", "0.5", "--loop", loop, "--out", str(tmp_path / loop)],
                             capture_output=True, text=True, env=env, timeout=300)
        assert out.returncode == 0, out.stderr
        summary = json.loads((tmp_path / loop / "summary.json").read_text())
        assert summary["loop"] == expected
    bad = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", "smsi", "--loop", "fortran",
                          "--out", str(tmp_path / "x")], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 2 and "invalid choice: 'fortran'" in bad.stderr


def _repr_c(values):
    lib = compiled_loop.library()
    buf = ctypes.create_string_buffer(40)
    out = []
    for x in values:
        lib.smsi_repr_double(buf, x)
        out.append(buf.value.decode())
    return out


def test_fast_repr_writes_pythons_repr_of_every_kind_of_double():
    """c/fast_repr.c (results.csv's floats) against Python's repr: random bit patterns (every exponent,
    subnormals), random values of every decade a run logs, every power of two and of ten, decimals of
    1 to 17 digits, the grid k / 1000, decimals of 14 to 17 digits and their halves with their
    neighbours (where the fast path is near a tie or a midpoint and decides exactly) and the edges
    (zeros, infinities, the extremes, 1e16, 1e-4)."""
    rnd = random.Random(16)
    values = [0.0, -0.0, 1.0, -1.0, 0.1, 1e16, 9.999999999999999e15, 1e-4, 9.99999999999e-5, 5e-324, -5e-324,
              2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308, math.inf, -math.inf,
              123456789012345680.0, 1e22, 1e23, 0.3, 2.0 ** 63, 2.0 ** 64]
    values += [struct.unpack("<d", struct.pack("<Q", rnd.getrandbits(64)))[0] for _ in range(100_000)]
    values += [rnd.uniform(-10, 10) * 10.0 ** rnd.randint(-12, 12) for _ in range(100_000)]
    values += [2.0 ** e for e in range(-1074, 1024)] + [-(10.0 ** e) for e in range(-323, 309)]
    values += [float(f"{rnd.randint(1, 10 ** d)}e{rnd.randint(-30, 30)}") for d in range(1, 18) for _ in range(1000)]
    values += [k / 1000 for k in range(20_000)]
    for _ in range(10_000):           # the fast path's undecided cases: decimals, their halves, 1 ulp off
        d, e = rnd.randint(14, 17), rnd.randint(-25, 25)
        for text in (f"{rnd.randint(10 ** (d - 1), 10 ** d)}e{e}", f"{rnd.randint(10 ** (d - 1), 10 ** d)}5e{e}"):
            x = float(text)
            values += [x, math.nextafter(x, math.inf), math.nextafter(x, -math.inf)]
    values = [x for x in values if not math.isnan(x)]
    mismatches = [(x, c) for x, c in zip(values, _repr_c(values)) if c != repr(x)]
    assert mismatches == []
    assert _repr_c([math.nan, -math.nan]) == ["nan", "nan"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_linear_transformation_on_a_connection_is_the_same_arithmetic(algorithm):
    """y * factor + offset, rounded twice (no fused multiply-add) as Python computes it."""
    from smsi.orchestrate.system import Connection

    def system():
        s = toy_system("chain", algorithm=algorithm, src__gain=0.1)
        s.connections[0] = Connection("src", "y", "gain", "u", factor=1 / 3, offset=0.1)
        return s
    out = _both(system)
    (rc, sc), (rp, sp) = out["c"], out["python"]
    assert rc.loop == "c" and sc.rows == sp.rows and sc.times == sp.times
    if algorithm == "gauss-seidel":                                  # gain.y = k u, k = 1: u as transformed
        assert [r[1] for r in sc.rows] == [r[0] * (1 / 3) + 0.1 for r in sc.rows]


def test_sigint_ends_a_compiled_run_at_the_next_chunk_with_its_points_logged(fmu_dir):
    """A real SIGINT (sent from the progress callback, between two chunks) through SignalStop."""
    import signal

    from smsi.orchestrate.fmu_store import open_system
    from smsi.orchestrate.realtime import Interrupted, SignalStop
    sent = []

    def progress(k, n):
        if k > 0 and not sent:
            sent.append(k)
            os.kill(os.getpid(), signal.SIGINT)
    pacer, sink = SignalStop(), MemorySink()
    with open_system("smsi", [fmu_dir]) as system:
        with pytest.raises(Interrupted) as e:
            with pacer.signals():
                run_master(system, sinks=[sink], replace=with_native("smsi", fmu_dir=fmu_dir), pacer=pacer,
                           progress=progress)
    result = e.value.result
    assert str(e.value).startswith(f"interrupted by SIGINT at t={sent[0] * 0.001:g} s") and e.value.exit_status == 130
    assert result.loop == "c" and (result.points_logged, result.steps_done) == (sent[0] + 1, sent[0])
    assert len(sink.times) == sent[0] + 1


def test_an_unwritable_cache_falls_back_to_the_python_loop_with_the_reason(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    monkeypatch.setattr(compiled_loop, "library_dir", lambda: blocker / "loop")
    monkeypatch.setattr(compiled_loop, "native_problem", lambda plan: None)
    result = run_master(toy_system("chain"))
    assert result.loop == "python" and result.loop_note.startswith("cannot build or load the compiled loop in ")


def test_a_study_on_the_native_set_runs_the_compiled_loop_with_the_python_loops_metrics(fmu_dir):
    from smsi.orchestrate.fmu_store import open_system
    from smsi.orchestrate.studies.montecarlo import prepare_montecarlo
    from smsi.orchestrate.studies.runner import FMU_THREAD, SampleRunner

    with open_system("smsi", [fmu_dir]) as system:
        study = prepare_montecarlo(system, samples=3, vary=["plant.tip_mass=0.02:0.08"], seed=1,
                                   replace=with_native("smsi", fmu_dir=fmu_dir), stop_time=1.0)
    task = study.task()
    variant = next(iter(task.variants.values()))
    values = [v for _, v in study.sample_values(range(3))]

    def records(loop):
        runner = SampleRunner(task, study.fmu_bytes)
        if loop:
            runner.simulation.loop = loop
        try:
            out = [runner.run(variant, v) for v in values]
            return out, runner.simulation.loop_ran
        finally:
            runner.close()
    auto, ran = FMU_THREAD.call(records, None)
    python, _ = FMU_THREAD.call(records, "python")
    assert ran == "c" and auto == python and auto[0]["tip_residual_peak"] != auto[1]["tip_residual_peak"]
