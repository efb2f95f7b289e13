"""A study leaves no waste on its workers: the FMU copies and their extractions live in the dask
worker's own local directory, so a worker that is killed (no exit handler runs) leaves nothing in the
temporary folder, and dask purges its directory when the nanny starts the next worker.

A real LocalCluster of one worker process on loopback, started here with a private temporary folder
(TMPDIR, inherited by the spawned worker), and closed also when the test fails.
"""
from __future__ import annotations

import logging
import os
import signal
import time
from pathlib import Path

import pytest

from smsi.orchestrate.scenarios import scenario_path
from smsi.orchestrate.ssd import read_ssd
from smsi.orchestrate.studies.montecarlo import prepare_montecarlo, run_montecarlo

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def files(folder: Path, pattern: str) -> list[Path]:
    return sorted(folder.rglob(pattern)) if folder.exists() else []


def test_a_killed_worker_leaves_no_fmu_copies(fmu_dir, tmp_path, monkeypatch):
    from distributed import Client, LocalCluster

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    scratch = tmp_path / "dask"
    monkeypatch.setenv("TMPDIR", str(tmp))
    system = read_ssd(scenario_path("smsi"), [fmu_dir])
    study = prepare_montecarlo(system, samples=2, vary=["plant.tip_mass=0.02:0.08"], seed=3, stop_time=0.2)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL,
                      local_directory=str(scratch)) as cluster, Client(cluster) as client:
        result = run_montecarlo(study, client)
        assert len(result.records) == 2 and not result.failures
        (workdir,) = client.run(lambda dask_worker: dask_worker.local_directory).values()
        workdir = Path(workdir)
        copies = files(workdir, "*.fmu")
        assert len(copies) == len(system.components), copies        # the copies are in the worker's folder
        assert files(workdir, "modelDescription.xml"), "the instances extracted their FMUs elsewhere"
        assert not files(tmp, "smsi-study-*") and not files(tmp, "modelDescription.xml")

        (pid,) = client.run(os.getpid).values()
        os.kill(pid, signal.SIGKILL)                                  # no atexit, no close
        deadline = time.monotonic() + 120
        while workdir.exists() and time.monotonic() < deadline:      # the nanny's new worker purges it
            time.sleep(0.2)
        assert not workdir.exists(), "dask did not purge the killed worker's directory"
        client.wait_for_workers(1, timeout=120)
        assert run_montecarlo(study, client).records == result.records   # the new worker runs it again
    assert not files(tmp, "*.fmu") and not files(tmp, "modelDescription.xml"), list(tmp.rglob("*"))
    assert not files(scratch, "*.fmu") and not files(scratch, "modelDescription.xml")
