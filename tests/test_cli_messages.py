"""What the command line says where a user would otherwise be puzzled: a settling time that never came
is 'not settled' (not None), building the FMUs says so once, a log cut short by a killed run is read
up to its last complete record with one line saying so, and a bad --stop-time names the flag."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from smsi.orchestrate import fmu_store
from smsi.orchestrate.cli import main
from smsi.orchestrate.cli_run import metric_text
from smsi.orchestrate.run_log import read_log


def test_a_settling_time_that_never_came_prints_as_not_settled():
    assert metric_text("settling_time", None) == "not settled"
    assert metric_text("settling_time", 1.02834) == "1.028"
    assert metric_text("hub_final", 1.5707963) == "1.571"


def test_the_summary_line_of_a_run_that_does_not_settle(fmu_dir, tmp_path, capsys, monkeypatch):
    """pd after 0.3 s is still on its way: the hub is outside the 2 % band at the end."""
    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    assert main(["run", "pd", "--stop-time", "0.3", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "settling_time=not settled," in out and "None" not in out
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["metrics"]["settling_time"] is None


def test_building_fmus_says_so_in_one_line(fmu_dir, tmp_path, capsys):
    """One part missing from a folder: building it prints one line naming the folder and the part."""
    folder = tmp_path / "fmus"
    shutil.copytree(fmu_dir, folder)
    (folder / "command.fmu").unlink()
    assert fmu_store.ensure_fmus(folder) == folder
    assert capsys.readouterr().err.splitlines() == [
        f"smsi: building the FMUs once into {folder} (command); later runs reuse them"]
    assert (folder / "command.fmu").is_file()
    fmu_store.ensure_fmus(folder)                                  # nothing missing: nothing said
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("value,why", [("-1", "must be a positive number of seconds, got -1"),
                                       ("0", "must be a positive number of seconds, got 0"),
                                       ("nan", "must be finite, got nan")])
def test_a_bad_stop_time_names_the_flag(value, why, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "pd", "--stop-time", value, "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    assert capsys.readouterr().err == f"smsi: error: run: argument --stop-time: {why}\n"
    assert not (tmp_path / "o").exists()
