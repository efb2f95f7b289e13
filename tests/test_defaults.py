"""The FMUs' defaults are the paper's SM-SI experiment: a user who wires the FMUs by hand, without the
bundled `smsi` scenario's bindings, runs what the scenario runs. Read from outside, in each built FMU's
modelDescription.xml (the start values a host sees), for the Python FMUs and their C twins."""
from __future__ import annotations

import pytest
from fmpy import read_model_description

from smsi.orchestrate.scenarios import DEFAULT_SCENARIO, scenario_path
from smsi.orchestrate.ssd import read_ssd


def start_value(variable):
    if variable.type == "Real":
        return float(variable.start)
    if variable.type in ("Integer", "Enumeration"):
        return int(variable.start)
    if variable.type == "Boolean":
        return variable.start in ("true", "1")
    return variable.start


@pytest.mark.parametrize("suffix", ["", pytest.param("_c", marks=pytest.mark.needs_gcc)])
def test_every_default_is_the_value_the_smsi_scenario_binds(fmu_dir, suffix):
    assert DEFAULT_SCENARIO == "smsi"
    system = read_ssd(scenario_path("smsi"), [fmu_dir])
    checked = 0
    for name, component in system.components.items():
        fmu = fmu_dir / f"{name}{suffix}.fmu"
        variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
        for var, value in component.parameters.items():
            assert start_value(variables[var]) == value, (f"{fmu.name}: {var} defaults to {variables[var].start}, "
                                                          f"the smsi scenario binds {value!r}")
            checked += 1
    assert checked >= 20, checked            # the scenario binds every parameter it relies on
