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


@pytest.mark.parametrize("value,why", [("-1", "must be a positive number of seconds, got -1"),
                                       ("0", "must be a positive number of seconds, got 0"),
                                       ("nan", "must be finite, got nan")])
def test_a_bad_stop_time_names_the_flag(value, why, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "pd", "--stop-time", value, "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    assert capsys.readouterr().err == f"smsi: error: run: argument --stop-time: {why}\n"
    assert not (tmp_path / "o").exists()
