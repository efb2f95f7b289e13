"""Careless input to every command: one line `smsi: error: ...` naming the culprit, exit 2, never a
traceback, and nothing half-written. Paths and values are checked when the arguments are parsed
(orchestrate/outputs.py, cli_types.py), so a bad --out never costs the work that came before it."""
from __future__ import annotations

import pytest

from smsi.orchestrate.cli import main


@pytest.fixture
def smsi(fmu_dir, monkeypatch, capsys, tmp_path):
    """smsi(*args) -> (exit status, stderr), in-process, in tmp_path, with the session's FMUs."""
    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    monkeypatch.chdir(tmp_path)

    def call(*args):
        try:
            status = main([str(a) for a in args])
        except SystemExit as e:                 # argparse's own exits (through OneLineParser.error)
            status = e.code
        return status, capsys.readouterr().err
    return call


def one_line(status, err, *needles):
    lines = [l for l in err.strip().splitlines() if l.strip()]
    assert status == 2 and len(lines) == 1 and lines[0].startswith("smsi: error: "), (status, err)
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.fixture
def afile(tmp_path):
    p = tmp_path / "afile"
    p.write_text("not a folder\n")
    return p


@pytest.fixture
def adir(tmp_path):
    p = tmp_path / "adir"
    p.mkdir()
    return p


def test_an_output_folder_that_is_a_file_or_empty(smsi, afile):
    for args in (["run", "smsi", "--no-log"], ["sweep", "shapers"], ["build", "--part", "command"]):
        one_line(*smsi(*args, "--out", afile), "argument --out", "is a file, not a folder")
    one_line(*smsi("run", "smsi", "--out", ""), "argument --out: an empty path")
    one_line(*smsi("design", "auto", "smsi", "--plot", afile), "argument --plot", "is a file, not a folder")


def test_an_output_file_with_the_wrong_suffix_or_a_folder(smsi, adir, tmp_path):
    one_line(*smsi("pack", "smsi", "--out", adir), "argument --out", "must end in .ssp")
    one_line(*smsi("pack", "smsi", "--out", tmp_path / "note.txt"), "must end in .ssp")
    one_line(*smsi("design", "auto", "smsi", "--out", adir), "must end in .ssv")
    one_line(*smsi("compare", "a", "b", "--out", tmp_path / "c.txt"), "must end in ", ".pdf", ".png", ".svg")
    one_line(*smsi("compare", "a", "b", "--out", tmp_path / "c"), "must end in ", ".png")
    folder = tmp_path / "x.ssp"
    folder.mkdir()
    one_line(*smsi("pack", "smsi", "--out", folder), "is a folder, not a file")
    one_line(*smsi("rig", "--events", adir), "argument --events", "is a folder, not a file")
    assert not (tmp_path / "note.txt").exists() and not list(tmp_path.glob("*.tmp"))


def test_an_output_under_a_file_or_where_nothing_can_be_made(smsi, afile):
    one_line(*smsi("run", "smsi", "--no-log", "--out", afile / "sub"), "is a file, not a folder")
    one_line(*smsi("run", "smsi", "--no-log", "--stop-time", "0.01", "--out", "/proc/smsi-test/x"),
             "/proc/smsi-test")


def test_argument_errors_are_one_line(smsi):
    one_line(*smsi("run", "smsi", "--out", "r", "--stop-time", "abc"), "run: argument --stop-time",
             "'abc' is not a number")
    one_line(*smsi("run", "smsi", "--algorithm", "foo", "--out", "r"), "run: argument --algorithm")
    one_line(*smsi("run", "smsi"), "run: the following arguments are required: --out")
    one_line(*smsi("design", "shaper", "--type", "zvd", "--mode", "-5:0.01"),
             "design shaper: argument --mode: expected one argument", "--option=VALUE")
    one_line(*smsi("design", "shaper", "--type", "zvd", "--mode", "31:0.01", "--step", "nan"),
             "argument --step: must be finite, got nan")
    one_line(*smsi("rig", "--port", "99999"), "rig: argument --port: must be in 0..65535")
    one_line(*smsi("rig", "--port", "65536"), "must be in 0..65535")


def test_a_step_too_small_for_exact_ticks(smsi, tmp_path):
    one_line(*smsi("run", "smsi", "--no-log", "--out", tmp_path / "r", "--step", "1e-300"),
             "base steps of 1e-300 s: at most 2^53")


@pytest.mark.needs_gcc
def test_two_fmus_for_one_component_is_an_error(smsi, fmu_dir, tmp_path):
    """(A later --set of the same variable wins, as scripts that append overrides expect.)"""
    one_line(*smsi("run", "smsi", "--no-log", "--out", tmp_path / "r", "--stop-time", "0.01",
                   "--replace", f"plant={fmu_dir / 'plant_c.fmu'}", "--replace", f"plant={fmu_dir / 'plant.fmu'}"),
             "--replace plant is given twice")


def test_logs_that_hold_nothing_or_ragged_rows(smsi, tmp_path):
    (tmp_path / "hdr.csv").write_text("time,plant.tip_deflection\n")
    one_line(*smsi("identify", tmp_path / "hdr.csv"), "hdr.csv: the log holds no rows")
    (tmp_path / "rag.csv").write_text("time,plant.tip_deflection\n0,1\n\n0.1\n")
    one_line(*smsi("identify", tmp_path / "rag.csv"), "rag.csv:4: not a results table: 1 values in a row of 2")
    (tmp_path / "notime.csv").write_text("t,plant.tip_deflection\n0,1\n")
    one_line(*smsi("identify", tmp_path / "notime.csv"), "notime.csv: no 'time' column")


def test_an_identify_window_reaching_outside_the_log(smsi, tmp_path):
    status, _ = smsi("run", "smsi", "--out", tmp_path / "r", "--stop-time", "1")
    assert status == 0
    one_line(*smsi("identify", tmp_path / "r" / "results.csv", "--from", "-5"), "reaches outside the log")
    one_line(*smsi("identify", tmp_path / "r" / "results.csv", "--to", "100"),
             "the window t = ", ".. 100 s reaches outside the log (t = 0 .. 1 s)")


def test_compare_needs_something_to_draw(smsi, tmp_path):
    status, _ = smsi("run", "smsi", "--out", tmp_path / "r", "--stop-time", "0.1")
    assert status == 0
    (tmp_path / "none").mkdir()
    (tmp_path / "none" / "results.csv").write_text("time,command.command\n0,0\n0.1,1\n")
    one_line(*smsi("compare", tmp_path / "r", tmp_path / "none", "--out", tmp_path / "c.png"),
             "none: results.csv has none of the panels' signals")
    (tmp_path / "part").mkdir()
    (tmp_path / "part" / "results.csv").write_text("time,controller.torque\n0,0\n0.1,1\n")
    status, err = smsi("compare", tmp_path / "r", tmp_path / "part", "--out", tmp_path / "c.png")
    assert status == 0 and (tmp_path / "c.png").is_file()
    assert err.strip() == (f"smsi: warning: {tmp_path / 'part'}: no signal for (a) hub angle, (b) tip deflection, "
                           f"(d) arc traversed by the tip: left out there")


def test_a_scheduler_address_that_cannot_be_is_refused_at_once(smsi, tmp_path):
    one_line(*smsi("sweep", "montecarlo", "smsi", "--samples", "2", "--vary", "plant.tip_mass=0.02:0.08",
                   "--out", tmp_path / "m", "--scheduler", "tcp://127.0.0.1:99999"),
             "--scheduler tcp://127.0.0.1:99999: Port out of range")
    one_line(*smsi("sweep", "montecarlo", "smsi", "--samples", "2", "--vary", "plant.tip_mass=0.02:0.08",
                   "--out", tmp_path / "m", "--scheduler", "tcp://127.0.0.1:1"),
             "nothing listens there (connection refused)")


def test_paths_that_cannot_even_be_looked_at(smsi, tmp_path):
    one_line(*smsi("run", "smsi", "--out", tmp_path / ("a" * 300)), "argument --out", "File name too long")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere" / "x")
    one_line(*smsi("run", "smsi", "--out", tmp_path / "dangling"), "is a link to nothing")


@pytest.mark.slow
def test_upper_case_suffixes_and_any_matplotlib_format(smsi, tmp_path):
    assert smsi("pack", "pd", "--out", tmp_path / "X.SSP")[0] == 0
    status, err = smsi("validate", tmp_path / "X.SSP")
    assert status == 0, err
    assert smsi("run", "pd", "--out", tmp_path / "r", "--stop-time", "0.05")[0] == 0
    for name in ("c.jpg", "c.PNG", "c.eps"):
        assert smsi("compare", tmp_path / "r", "--out", tmp_path / name)[0] == 0
        assert (tmp_path / name).stat().st_size > 0


def test_a_scheduler_given_as_host_port_is_probed_too(smsi, tmp_path):
    one_line(*smsi("sweep", "montecarlo", "smsi", "--samples", "2", "--vary", "plant.tip_mass=0.02:0.08",
                   "--out", tmp_path / "m", "--scheduler", "127.0.0.1:1"),
             "scheduler 127.0.0.1:1: nothing listens there")
