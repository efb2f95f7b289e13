"""Our FMUs and SSDs in another master: libcosim (libcosimpy) opens the packed .ssp and runs it.

libcosim reads only the OSP annotations (base step, step-size hints) and steps everything before it
transfers (a Jacobi scheme with decimation), so its numbers are not ours bit for bit; the physics must
still come out the same: the slew reaches 90 degrees, and the shaped run rings far less than SM alone.
"""
from __future__ import annotations

import numpy as np
import pytest


def run_in_libcosim(ssp, seconds):
    import libcosimpy.CosimExecution as ce
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = ce.CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    plant = execution.slave_index_from_instance_name("plant")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(plant)}
    for name in ("hub_angle", "tip_deflection"):
        observer.start_time_series(plant, refs[name], CosimVariableType.REAL)
    assert execution.simulate_until(int(round(seconds * 1e9)))
    n = int(round(seconds / 0.001))
    # each series comes back as (step numbers, times in ns, values)
    return {name: np.array(observer.time_series_real_samples(plant, refs[name], 1, n))[-1]
            for name in ("hub_angle", "tip_deflection")}


@pytest.fixture(scope="module")
def libcosim_runs(fmu_dir, tmp_path_factory):
    from smsi.orchestrate.scenarios import scenario_path
    from smsi.orchestrate.ssp_archive import pack
    out = {}
    for name in ("sm", "smsi"):
        archive = pack(scenario_path(name), None, tmp_path_factory.mktemp(name) / f"{name}.ssp", fmu_dirs=[fmu_dir])
        out[name] = run_in_libcosim(archive, 3.0)
    return out


def test_libcosim_runs_the_slew_to_90_degrees(libcosim_runs):
    for name, series in libcosim_runs.items():
        assert len(series["hub_angle"]) > 2500, name
        assert series["hub_angle"][-1] == pytest.approx(np.pi / 2, abs=2e-3), name


def test_libcosim_shows_the_paper_claim_too(libcosim_runs):
    """Residual tip vibration over the last second: SM-SI at least ten times below SM alone."""
    tail = slice(-1000, None)
    sm = np.max(np.abs(libcosim_runs["sm"]["tip_deflection"][tail]))
    smsi = np.max(np.abs(libcosim_runs["smsi"]["tip_deflection"][tail]))
    assert smsi * 10 <= sm, (sm, smsi)
