"""Bad input to `smsi run` as a user meets it: one line naming the culprit, exit 2, no traceback, and the
results up to a failure kept (MCAP and CSV finalised)."""
from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SMSI = REPO / "ssp" / "smsi"
CONNECT = '<ssd:Connection startElement="command" startConnector="command" endElement="shaper" endConnector="command"/>'


def smsi(fmu_dir, *args, cwd=None):
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir))
    return subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", *args], capture_output=True, text=True,
                          env=env, cwd=cwd)


def assert_one_line_error(out, *needles):
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert "Traceback" not in out.stderr, out.stderr
    lines = [l for l in out.stderr.strip().splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("smsi: error: "), out.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def edited_scenario(tmp_path, fmu_dir, old=None, new=None, text=None, file="SystemStructure.ssd"):
    """A copy of the smsi scenario with its FMUs under resources/ (a user's folder is not on the
    FMU search path: its SSD must name files that exist), `file` (the SSD, or one of its .ssv) edited:
    `old` replaced by `new`, or its whole `text`; returns the edited file's path."""
    folder = tmp_path / "sys"
    shutil.copytree(SMSI, folder)
    (folder / "resources").mkdir()
    for fmu in fmu_dir.glob("*.fmu"):
        shutil.copy2(fmu, folder / "resources" / fmu.name)
    edited = folder / file
    if text is not None:
        edited.write_text(text)
    else:
        original = edited.read_text()
        assert old in original
        edited.write_text(original.replace(old, new))
    return edited


def test_malformed_ssd(fmu_dir, tmp_path):
    ssd = edited_scenario(tmp_path, fmu_dir, text="<ssd:SystemStructureDescription")
    assert_one_line_error(smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o")), "SystemStructure.ssd")


def test_ssd_breaking_the_schema(fmu_dir, tmp_path):
    ssd = edited_scenario(tmp_path, fmu_dir, "<ssd:Elements>", "<ssd:Elements><ssd:Bogus/>")
    assert_one_line_error(smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o")), "SystemStructure.ssd", "Bogus")


def test_missing_fmu(fmu_dir, tmp_path):
    ssd = edited_scenario(tmp_path, fmu_dir, 'source="resources/plant.fmu"', 'source="resources/no_such_plant.fmu"')
    assert_one_line_error(smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o")), "plant", "no_such_plant.fmu")


def test_connection_to_unknown_connector(fmu_dir, tmp_path):
    ssd = edited_scenario(tmp_path, fmu_dir, 'startConnector="hub_rate" endElement="controller"',
                          'startConnector="hub_speed" endElement="controller"')
    assert_one_line_error(smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o")), "plant", "hub_speed")


def test_connection_across_types(fmu_dir, tmp_path):
    ssd = edited_scenario(tmp_path, fmu_dir, CONNECT, CONNECT.replace('endElement="shaper" endConnector="command"',
                                                             'endElement="shaper" endConnector="n_modes"'))
    out = smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o"))
    assert_one_line_error(out, "n_modes")


def test_algebraic_loop_with_no_break(fmu_dir, tmp_path):
    """controller.torque -> shaper.command -> shaper.reference -> controller.reference: both feed through."""
    ssd = edited_scenario(tmp_path, fmu_dir, CONNECT, CONNECT.replace('startElement="command" startConnector="command"',
                                                             'startElement="controller" startConnector="torque"'))
    line = assert_one_line_error(smsi(fmu_dir, "run", str(ssd), "--out", str(tmp_path / "o")), "loop")
    assert "controller" in line and "shaper" in line


@pytest.mark.parametrize("setting, needle", [
    ("plant.no_such_parameter=1", "plant.no_such_parameter"),
    ("plant.length=abc", "plant.length"),
    ("plant.n_modes=2.5", "plant.n_modes"),
    ("nobody.length=1", "nobody"),
    # an item without "=" is not echoed: it may be a key typed without its name (issue 19)
    ("plantlength", "expected NAME=VALUE, got an item without"),
])
def test_bad_set(fmu_dir, tmp_path, setting, needle):
    assert_one_line_error(smsi(fmu_dir, "run", "smsi", "--set", setting, "--out", str(tmp_path / "o")), needle)


def test_bad_parameter_value_is_refused_by_the_fmu_and_named(fmu_dir, tmp_path):
    out = smsi(fmu_dir, "run", "smsi", "--set", "plant.length=-0.5", "--out", str(tmp_path / "o"))
    assert_one_line_error(out, "component 'plant'", "parameter 'length' must be positive and finite, got -0.5")


def test_replace_with_an_fmu_lacking_a_connector(fmu_dir, tmp_path):
    out = smsi(fmu_dir, "run", "smsi", "--replace", f"plant={fmu_dir / 'command.fmu'}", "--out", str(tmp_path / "o"))
    assert_one_line_error(out, "plant")


def test_zip_slip_archive_is_refused(fmu_dir, tmp_path):
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", (SMSI / "SystemStructure.ssd").read_text())
        zf.writestr("../evil.txt", "outside")
    assert_one_line_error(smsi(fmu_dir, "run", str(archive), "--out", str(tmp_path / "o")), "evil.ssp", "../evil.txt")
    assert not (tmp_path / "evil.txt").exists()


def test_component_failing_part_way_keeps_results_up_to_the_failure(fmu_dir, tmp_path):
    """A PD gain of the wrong sign makes the loop unstable: the torque overflows after about 3.8 s."""
    out_dir = tmp_path / "o"
    out = smsi(fmu_dir, "run", "pd", "--set", "controller.kp=-1e6", "--out", str(out_dir))
    line = assert_one_line_error(out, "controller", "torque")
    assert "t=" in line
    with open(out_dir / "results.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "time" and len(rows) > 1000          # seconds of results before the failure
    last_time = float(rows[-1][0])
    assert 1.0 < last_time < 8.0
    from mcap.reader import make_reader
    with open(out_dir / "results.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()                        # present only when the file was finalised
        assert summary is not None and summary.statistics.message_count > 1000
    import json
    assert "error" in json.loads((out_dir / "summary.json").read_text())


def test_unknown_scenario_lists_the_known_ones(fmu_dir, tmp_path):
    assert_one_line_error(smsi(fmu_dir, "run", "nonsense", "--out", str(tmp_path / "o")), "nonsense", "smsi")


def test_a_unit_problem_in_a_bound_ssv_names_that_file(fmu_dir, tmp_path):
    """The SSD binds controller.ssv; its sample_time given in an undefined unit is blamed on the .ssv
    (it named the SSD's 'binding')."""
    ssv = edited_scenario(tmp_path, fmu_dir, '<ssv:Real value="0.005"/>', '<ssv:Real value="5" unit="ms"/>',
                          file="controller.ssv")
    folder = ssv.parent
    out = smsi(fmu_dir, "run", str(folder), "--no-log", "--out", str(tmp_path / "r"))
    assert_one_line_error(out, "controller.ssv", "parameter 'controller.sample_time': cannot convert ms to s",
                          "unit 'ms' is not defined")


def test_an_unreadable_fmu_in_an_archive_is_named_as_its_entry(fmu_dir, tmp_path):
    packed = tmp_path / "s.ssp"
    assert smsi(fmu_dir, "pack", "smsi", "--out", str(packed)).returncode == 0
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(packed) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = b"not a zip" if item.filename == "resources/plant.fmu" else src.read(item)
            dst.writestr(item, data)
    out = smsi(fmu_dir, "run", str(broken), "--no-log", "--out", str(tmp_path / "r"))
    assert_one_line_error(out, "broken.ssp/resources/plant.fmu", "File is not a zip file")
    assert "smsi-ssp-" not in out.stderr
    import json
    recorded = json.loads((tmp_path / "r" / "summary.json").read_text())["error"]
    assert "broken.ssp/resources/plant.fmu" in recorded and "smsi-ssp-" not in recorded
