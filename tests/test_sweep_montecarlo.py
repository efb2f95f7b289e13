"""`smsi sweep montecarlo` on a real dask cluster: a `dask scheduler` and two `dask worker` processes
on loopback, started here (random ports, one thread each, no dashboards) and always stopped.

Everything listens on 127.0.0.1 only (the HTTP routes too, on free ports). The workers run in an
empty folder without SMSI_FMU_DIR, so they can only run the FMU bytes they are sent. Results must equal an in-process serial run bit for bit (the CSV holds repr-exact floats), a
sample's metrics must be the numbers `smsi run` writes to summary.json, failing samples are reported
while the rest finish, and killing a worker mid-study still completes it (dask reruns its batches).
Short runs (stop time 1 s) and few samples keep this to well under a minute of simulation.
"""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smsi.orchestrate.errors import SmsiError
from smsi.orchestrate.scenarios import scenario_path
from smsi.orchestrate.ssd import read_ssd
from smsi.orchestrate.studies.montecarlo import prepare_montecarlo, run_montecarlo
from smsi.orchestrate.studies.results import read_table, write_outputs

pytestmark = pytest.mark.timeout(600)

VARY = ["plant.youngs_modulus=+-10%", "plant.tip_mass=0.02:0.08"]
STOP = 1.0
START_TIMEOUT = 180.0


class Cluster:
    def __init__(self, address: str, client, workers: dict[str, subprocess.Popen], procs: list):
        self.address, self.client, self.workers, self.procs = address, client, workers, procs

    def kill_worker(self, name: str) -> None:
        """SIGKILL the `dask worker` process group (nanny and worker): a machine lost mid-study."""
        os.killpg(self.workers[name].pid, signal.SIGKILL)
        self.workers[name].wait(30)


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 20
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)


@contextlib.contextmanager
def dask_cluster(folder: Path, n_workers: int = 2):
    from distributed import Client

    folder.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SMSI_")}
    scheduler_file = folder / "scheduler.json"
    procs: list[subprocess.Popen] = []
    workers: dict[str, subprocess.Popen] = {}
    client = None
    try:
        log = open(folder / "scheduler.log", "w")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)],
            cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        deadline = time.monotonic() + START_TIMEOUT
        address = None
        while address is None:
            assert procs[0].poll() is None, (folder / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the dask scheduler did not start"
            with contextlib.suppress(OSError, ValueError, KeyError):
                address = json.loads(scheduler_file.read_text())["address"]
            time.sleep(0.2)
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(n_workers):
            name = f"w{i}"
            home = folder / name
            home.mkdir(exist_ok=True)
            wlog = open(folder / f"{name}.log", "w")
            workers[name] = subprocess.Popen(
                [sys.executable, "-m", "dask", "worker", address, "--name", name, "--nthreads", "1",
                 "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--host", "127.0.0.1",
                 "--local-directory", str(home)],
                cwd=home, env=env, stdout=wlog, stderr=subprocess.STDOUT, start_new_session=True)
            procs.append(workers[name])
        client = Client(address, timeout=60)
        client.wait_for_workers(n_workers, timeout=START_TIMEOUT)
        yield Cluster(address, client, workers, procs)
    finally:
        if client is not None:
            client.close()
        _stop(procs)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with dask_cluster(tmp_path_factory.mktemp("dask")) as c:
        yield c


@pytest.fixture(scope="module")
def system(fmu_dir):
    return read_ssd(scenario_path("smsi"), [fmu_dir])


def _comparable(summary: dict) -> dict:
    """A summary without what depends on where and how fast it ran."""
    drop = {"wall_time_s", "worker_time", "workers", "scheduler", "batches", "runs_per_worker", "files"}
    return {k: v for k, v in summary.items() if k not in drop}


@pytest.mark.slow
def test_sample_metrics_equal_smsi_run(system, tmp_path):
    """Each run's metrics are the numbers `smsi run --set ...` writes to summary.json, bit for bit."""
    from smsi.orchestrate.run import run

    study = prepare_montecarlo(system, samples=2, vary=VARY, seed=11, compare_shapers=["zv", "ei"], stop_time=STOP)
    result = run_montecarlo(study, None)
    assert len(result.records) == 4 and not result.failures
    index, values = result.samples[1]
    for shaper in ("zv", "ei"):
        sets = [f"{name}={value!r}" for name, value in values.items()] + [f"shaper.type={shaper}"]
        summary = run(system, tmp_path / shaper, sets=sets, stop_time=STOP, plots=False).summary
        record = next(r for r in result.records if r["index"] == index and r["variant"] == shaper)
        assert record["metrics"] == summary["metrics"]
        assert set(record["metrics"]) >= {"tip_residual_peak", "settling_time", "torque_min", "torque_max"}
    zv, ei = (next(r for r in result.records if r["index"] == index and r["variant"] == s) for s in ("zv", "ei"))
    assert zv["metrics"]["torque_max"] != ei["metrics"]["torque_max"]     # the shaper type really changed


@pytest.mark.slow
def test_montecarlo_through_the_scheduler_equals_a_serial_run(cluster, system, fmu_dir, tmp_path):
    out = tmp_path / "dask"
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir))
    p = subprocess.run(
        [sys.executable, "-m", "smsi.orchestrate.cli", "sweep", "montecarlo", "smsi", "--samples", "6",
         *(a for v in VARY for a in ("--vary", v)), "--seed", "3", "--compare-shapers", "zv,zvd,ei",
         "--stop-time", str(STOP), "--batch-size", "1", "--scheduler", cluster.address, "--out", str(out), "--json"],
        capture_output=True, text=True, env=env, timeout=400)
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["workers"] == 2 and data["scheduler"] == cluster.address
    assert len(data["runs_per_worker"]) == 2, data["runs_per_worker"]       # both workers ran batches
    assert data["failed"] == 0 and data["runs"] == 18 and data["shapers"] == ["zv", "zvd", "ei"]
    for shaper, r in data["results"].items():
        tip = r["metrics"]["tip_residual_peak"]
        assert r["completed"] == 6 and tip["n"] == 6 and tip["min"] <= tip["p50"] <= tip["max"], shaper

    study = prepare_montecarlo(system, samples=6, vary=VARY, seed=3, compare_shapers=["zv", "zvd", "ei"],
                               stop_time=STOP)
    serial = write_outputs(run_montecarlo(study, None, batch_size=4), tmp_path / "serial", plot=False)
    assert (out / "samples.csv").read_bytes() == (tmp_path / "serial" / "samples.csv").read_bytes()
    assert _comparable(data) | {"source": None} == _comparable(serial) | {"source": None}
    assert (out / "distributions.png").stat().st_size > 10_000
    assert json.loads((out / "summary.json").read_text()) == data


@pytest.mark.slow
def test_failing_samples_are_reported_and_the_rest_finish(cluster, system):
    """A negative tip mass is refused by the plant at initialisation: those runs fail with the
    plant's message and their parameters; the others complete, and equal a serial run's (the
    instances dropped after a failure leave nothing behind)."""
    study = prepare_montecarlo(system, samples=8, vary=["plant.tip_mass=-0.04:0.06"], seed=2, stop_time=STOP)
    result = run_montecarlo(study, cluster.client, batch_size=2)
    values = dict(result.samples)
    negative = {i for i, v in values.items() if v["plant.tip_mass"] < 0}
    assert 0 < len(negative) < 8                                   # the seed gives both kinds
    assert {r["index"] for r in result.failures} == negative
    for r in result.failures:
        assert "tip_mass" in r["error"] and "plant" in r["error"], r["error"]
    assert all("metrics" in r for r in result.records if r["index"] not in negative)

    from smsi.orchestrate.studies.results import summary
    data = summary(result)
    assert data["failed"] == len(negative) == data["results"]["zvd"]["failed"]
    assert {f["sample"] for f in data["failures"]} == negative
    assert all(f["parameters"]["plant.tip_mass"] < 0 and f["shaper"] == "zvd" for f in data["failures"])
    assert result.records == run_montecarlo(study, None).records


@pytest.mark.slow
def test_killing_a_worker_mid_study_still_completes(system, tmp_path):
    study = prepare_montecarlo(system, samples=10, vary=VARY, seed=5, stop_time=STOP)
    serial = run_montecarlo(study, None)
    with dask_cluster(tmp_path / "dask") as c:
        killed: dict = {}

        def kill_one(number, out):
            if killed:
                return
            deadline = time.monotonic() + 120
            while True:                   # a worker with batches in flight
                busy = {w: set(keys) for w, keys in c.client.processing().items() if keys}
                if busy or time.monotonic() > deadline:
                    break
                time.sleep(0.02)
            assert busy, "no worker had a batch in flight"
            victim = sorted(busy)[0]
            name = c.client.scheduler_info()["workers"][victim]["name"]
            c.kill_worker(name)
            killed.update(address=victim, in_flight=busy[victim], name=name)

        result = run_montecarlo(study, c.client, batch_size=1, on_batch=kill_one)
        assert killed
        assert killed["address"] not in c.client.scheduler_info()["workers"]
    assert result.records == serial.records and not result.failures
    by_key = {b["key"]: b["worker"] for b in result.batches}
    reran = [k for k in killed["in_flight"] if k in by_key and by_key[k] != killed["address"]]
    assert reran, (killed, by_key)          # a batch in flight on the lost worker was rerun elsewhere


def test_bad_input_fails_before_any_worker_starts(fmu_dir, tmp_path, capsys, monkeypatch):
    from smsi.orchestrate.cli import main

    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    base = ["sweep", "montecarlo", "smsi", "--samples", "2", "--out", str(tmp_path / "o"),
            "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"]
    cases = [
        (["--vary", "plant.tip_mas=0:1"], "--vary plant.tip_mas=0:1: component 'plant' has no variable 'tip_mas'"),
        (["--vary", "plant.tip_mass=+-10%"], "a per-cent range needs a non-zero configured value"),
        (["--vary", "plant.n_modes=1:3"], "only Real parameters can be varied"),
        (["--vary", "plant.tip_mass=0.1"], "expected NAME=+-P%"),
        (["--vary", "plant.tip_mass=0:1", "--compare-shapers", "zv,zz"], "unknown shaper type 'zz'"),
        (["--vary", "plant.tip_mass=0:1", "--vary", "plant.tip_mass=1:2"], "varied twice"),
        ([], "needs at least one --vary"),
    ]
    for extra, needle in cases:
        assert main(base + extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("smsi: error: ") and needle in err[0], (extra, err)
    assert not (tmp_path / "o").exists()
    # and with good input the unreachable scheduler is the one-line error
    assert main(base + ["--vary", "plant.tip_mass=0:1"]) == 2
    assert "cannot connect to the dask scheduler tcp://127.0.0.1:9" in capsys.readouterr().err


@pytest.mark.slow
def test_every_run_failing_is_an_error_after_writing_the_results(cluster, fmu_dir, tmp_path, capsys,
                                                                  monkeypatch):
    from smsi.orchestrate.cli import main

    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    out = tmp_path / "o"
    code = main(["sweep", "montecarlo", "smsi", "--samples", "2", "--vary", "plant.tip_mass=-1:-0.5",
                 "--stop-time", "0.1", "--scheduler", cluster.address, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "smsi: error: every run failed" in err and "tip_mass" in err, err
    rows = read_table(out / "samples.csv")
    assert len(rows) == 2 and all(r["error"] and not r["tip_residual_peak"] for r in rows)
    assert json.loads((out / "summary.json").read_text())["failed"] == 2


def test_study_arguments_are_checked(system):
    with pytest.raises(SmsiError, match="--samples must be a positive integer"):
        prepare_montecarlo(system, samples=0, vary=VARY)
    study = prepare_montecarlo(system, samples=1, vary=VARY, stop_time=0.1)
    with pytest.raises(SmsiError, match="--batch-size"):
        run_montecarlo(study, None, batch_size=0)


@pytest.mark.slow
def test_a_scheduler_without_workers_is_a_one_line_error(fmu_dir, tmp_path, capsys, monkeypatch):
    from distributed import LocalCluster

    from smsi.orchestrate.cli import main

    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    with LocalCluster(n_workers=0, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0") as empty:
        code = main(["sweep", "montecarlo", "--samples", "1", "--vary", "plant.tip_mass=0:1", "--out",
                     str(tmp_path / "o"), "--scheduler", empty.scheduler_address, "--connect-timeout", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "has no workers" in err[0], err


def test_progress_bar_only_when_asked_or_on_a_terminal(system, capsys):
    study = prepare_montecarlo(system, samples=2, vary=["plant.tip_mass=0:0.05"], stop_time=0.05)
    run_montecarlo(study, None)                     # pytest's stderr is not a terminal: no bar
    assert capsys.readouterr().err == ""
    run_montecarlo(study, None, progress=True)
    err = capsys.readouterr().err
    assert "0/2" in err and "run/s" in err, err       # a bar counting the 2 runs


def test_an_interrupted_study_keeps_what_completed(system, tmp_path):
    study = prepare_montecarlo(system, samples=4, vary=["plant.tip_mass=0:0.05"], stop_time=0.05)

    def interrupt(number, out):
        if number == 1:
            raise KeyboardInterrupt

    result = run_montecarlo(study, None, batch_size=1, on_batch=interrupt)
    assert result.interrupted and [r["index"] for r in result.records] == [0, 1]
    data = write_outputs(result, tmp_path, plot=False)
    assert data["interrupted"] and data["runs"] == 2 and len(read_table(tmp_path / "samples.csv")) == 2
