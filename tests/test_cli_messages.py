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


# ------------------------------------------------------------------------------------ truncated logs

WN, ZETA, DT = 31.072, 0.01, 0.001


def ringing_log(path: Path, points: int = 3000) -> np.ndarray:
    """An MCAP log as the MCAP sink writes one (a JSON channel per component, log_time = simulation time
    in ns, the 'parameters' metadata), with small chunks: a damped ring of the tip."""
    from mcap.writer import Writer

    t = np.arange(points) * DT
    tip = 1e-3 * np.exp(-ZETA * WN * t) * np.cos(WN * math.sqrt(1 - ZETA ** 2) * t)
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096)
        w.start()
        schema = w.register_schema("plant", "jsonschema", b"{}")
        channel = w.register_channel("plant", "json", schema)
        w.add_metadata("parameters", {"plant.length": "1.0"})
        for ti, yi in zip(t, tip):
            ns = int(round(ti * 1e9))
            w.add_message(channel, ns, json.dumps({"tip_deflection": float(yi)}).encode(), ns)
        w.finish()
    return tip


def test_a_truncated_mcap_gives_its_complete_chunks_and_says_so(tmp_path):
    full = tmp_path / "full.mcap"
    tip = ringing_log(full)
    whole = read_log(full)
    assert whole.notes == [] and np.array_equal(whole.data["plant.tip_deflection"], tip)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:full.stat().st_size * 6 // 10])     # as SIGKILL leaves it
    log = read_log(cut)
    n = len(log.data["time"])
    assert 0 < n < len(tip)
    assert np.array_equal(log.data["plant.tip_deflection"], tip[:n])       # a prefix, bit for bit
    assert log.parameters == {"plant.length": 1.0}
    assert log.notes == [f"{cut}: the MCAP log is truncated (its run did not finish writing it, e.g. killed): "
                         f"read the {n} complete points, t = 0 to {(n - 1) * DT:g} s"]
    stub = tmp_path / "stub.mcap"
    stub.write_bytes(full.read_bytes()[:200])
    with pytest.raises(Exception) as e:
        read_log(stub)
    assert str(e.value).startswith(f"{stub}: the MCAP log is damaged or truncated and holds no complete message")


def test_identify_on_a_truncated_mcap_warns_in_one_line(tmp_path, capsys):
    full = tmp_path / "full.mcap"
    ringing_log(full, points=1500)
    cut = tmp_path / "results.mcap"
    cut.write_bytes(full.read_bytes()[:full.stat().st_size * 7 // 10])
    assert main(["identify", str(cut)]) == 0
    captured = capsys.readouterr()
    (line,) = captured.err.splitlines()
    assert line.startswith(f"smsi: warning: {cut}: the MCAP log is truncated") and "record" not in line
    assert "31.07" in captured.out                                        # the ring's mode, from the part read


def test_compare_of_a_killed_run_reads_its_complete_rows_and_says_so(fmu_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    run_dir = tmp_path / "run"
    assert main(["run", "smsi", "--stop-time", "0.2", "--out", str(run_dir)]) == 0
    csv_path = run_dir / "results.csv"
    text = csv_path.read_text()
    rows = text.count("\n") - 1
    csv_path.write_text(text[:len(text) - len(text.splitlines()[-1]) // 2 - 1])   # the last row cut in half
    capsys.readouterr()
    assert main(["compare", str(run_dir), str(run_dir), "--label", "a", "--label", "b",
                 "--out", str(tmp_path / "c.png")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err and all(line.startswith(f"smsi: warning: {csv_path}: the results are truncated") for line in err)
    assert f"read the {rows - 1} complete rows" in err[0]
    assert (tmp_path / "c.png").is_file()
