"""A swap needs what the system uses of a component (configure.apply_replacements): the connected
connectors and the bound parameters, same name, kind, type and unit; the rest is dropped with a note.
"""
from __future__ import annotations

import copy
import zipfile

import pytest

from smsi.orchestrate.configure import configure
from smsi.orchestrate.errors import SmsiError
from smsi.orchestrate.scenarios import scenario_path
from smsi.orchestrate.ssd import read_ssd


@pytest.fixture
def smsi_system(fmu_dir):
    return read_ssd(scenario_path("smsi"), [fmu_dir])


def test_hil_replaces_the_plant_without_faking_its_modal_coordinates(smsi_system, fmu_dir):
    system, mds = configure(smsi_system, replace={"plant": fmu_dir / "hil.fmu"})
    plant = system.components["plant"]
    names = [c.name for c in plant.connectors]
    for used in ("torque", "hub_angle", "hub_rate", "tip_deflection", "tip_arc"):
        assert used in names
    assert not any(n in names for n in ("q1", "q8", "formulation", "n_modes"))
    assert {"rig_time", "measurement_age", "adapter_sent", "rig_bad_tag"} <= set(names)   # logged too
    assert plant.parameters == {}
    notes = system.replacement_notes
    assert len(notes) == 3
    assert "connectors q1, q2, q3, q4, q5, q6, q7, q8, formulation, n_modes of 'plant'" in notes[0]
    assert "bindings formulation=" in notes[1] and "n_modes=2" in notes[1] and "defaults of plant.fmu" in notes[1]
    assert "outputs rig_time, measurement_age" in notes[2]
    assert smsi_system.components["plant"].connectors[5].name == "q1"       # the input is never changed


@pytest.mark.needs_gcc
def test_the_c_plant_swap_keeps_everything(smsi_system, fmu_dir):
    system, _ = configure(smsi_system, replace={"plant": fmu_dir / "plant_c.fmu"})
    assert system.replacement_notes == []
    assert [c.name for c in system.components["plant"].connectors] == \
        [c.name for c in smsi_system.components["plant"].connectors]


def test_a_binding_the_replacement_cannot_honour_is_an_error(smsi_system, fmu_dir):
    system = copy.deepcopy(smsi_system)
    system.components["plant"].parameters["n_modes"] = 3        # not plant.fmu's default: an experiment
    with pytest.raises(SmsiError, match=r"--replace plant=.*hil.fmu: component 'plant': connector 'n_modes' "
                                        r"\(parameter Integer\) is not a variable of hil.fmu \(it is bound in the SSD\)"):
        configure(system, replace={"plant": fmu_dir / "hil.fmu"})


def test_a_connected_connector_in_another_unit_is_an_error(smsi_system, fmu_dir, tmp_path):
    source = fmu_dir / "hil.fmu"
    degrees = tmp_path / "hil_deg.fmu"
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(degrees, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                at = text.index('name="hub_angle"')
                end = text.index("</ScalarVariable>", at)
                text = text[:at] + text[at:end].replace('unit="rad"', 'unit="deg"') + text[end:]
                data = text.encode()
            zout.writestr(info, data)
    with pytest.raises(SmsiError, match=r"connector 'hub_angle' is in rad in the SSD but in deg in hil_deg.fmu "
                                        r"\(it is connected\); declare the conversion in the SSD"):
        configure(smsi_system, replace={"plant": degrees})


def test_pack_keeps_the_ssd_as_written_so_it_needs_every_declared_connector(smsi_system, fmu_dir, tmp_path):
    from smsi.orchestrate.configure import apply_replacements
    with pytest.raises(SmsiError, match=r"component 'plant': connector 'q1' \(output Real\) is not a variable of "
                                        r"hil.fmu \(the SSD declares it, and an archive keeps its SSD as written: "
                                        r"only smsi run --replace drops what the system does not use\)"):
        apply_replacements(copy.deepcopy(smsi_system), {"plant": fmu_dir / "hil.fmu"}, allow_dropping=False)
    import hil_harness as h
    done = h.run_smsi(["pack", "smsi", "--replace", f"plant={fmu_dir / 'hil.fmu'}", "--out", tmp_path / "x.ssp"],
                      h.env_for(fmu_dir))
    assert done.returncode == 2 and "the SSD declares it" in done.stderr and not (tmp_path / "x.ssp").exists()
