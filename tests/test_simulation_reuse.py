"""A Simulation reused through fmi2Reset gives the same results as a fresh one, bit for bit.

Studies (sweeps, Monte Carlo) keep one instance set per process and reset it between samples; this is
only sound if nothing of one run leaks into the next. Checked on the project's FMUs (Python FMUs and the
C plant), with a changed parameter in between, so a reset that kept the old value would show.
"""
from __future__ import annotations

import pytest

from smsi.orchestrate.configure import apply_overrides, configure
from smsi.orchestrate.loop import Simulation
from smsi.orchestrate.plan import Plan
from smsi.orchestrate.scenarios import scenario_path
from smsi.orchestrate.sinks import MemorySink
from smsi.orchestrate.ssd import read_ssd
from smsi.orchestrate.timegrid import make_schedule


def _run(sim: Simulation, system) -> dict:
    sink = MemorySink()
    sink.open(system, sim.plan.facts())
    sim.run({n: c.parameters for n, c in system.components.items()}, sinks=[sink])
    return sink.arrays()


@pytest.mark.parametrize("plant", ["plant", "plant_c"])
def test_reset_reuse_equals_fresh_runs(fmu_dir, plant):
    system = read_ssd(scenario_path("smsi"), [fmu_dir])
    system, mds = configure(system, replace={"plant": fmu_dir / f"{plant}.fmu"}, stop_time=0.5)
    heavier, _ = configure(system, sets=["plant.tip_mass=0.05"])
    plan = Plan(system, mds, make_schedule(system))

    with Simulation(plan) as reused:
        first = _run(reused, system)
        second = _run(reused, heavier)       # after fmi2Reset, with another tip mass
        third = _run(reused, system)         # and back
    with Simulation(Plan(system, mds, make_schedule(system))) as fresh:
        fresh_default = _run(fresh, system)
    with Simulation(Plan(heavier, mds, make_schedule(heavier))) as fresh:
        fresh_heavier = _run(fresh, heavier)

    for name in first:
        assert first[name].tobytes() == fresh_default[name].tobytes(), name
        assert third[name].tobytes() == fresh_default[name].tobytes(), name
        assert second[name].tobytes() == fresh_heavier[name].tobytes(), name
    # the tip mass really changed the run (so the comparison above can fail)
    assert abs(second["plant.tip_deflection"] - first["plant.tip_deflection"]).max() > 1e-4


def test_apply_overrides_checks_values_by_name(fmu_dir):
    system = read_ssd(scenario_path("smsi"), [fmu_dir])
    system, mds = configure(system)
    apply_overrides(system, mds, values={"plant.tip_mass": 0.03})
    assert system.components["plant"].parameters["tip_mass"] == 0.03
    with pytest.raises(Exception, match="no variable 'tip_mas'"):
        apply_overrides(system, mds, values={"plant.tip_mas": 0.03})
