"""What a run leaves behind: results.mcap, results.csv, summary.json, panels.png; after a failure too;
bit-identical on a rerun. Toy FMUs for the mechanics, the project's FMUs for one real scenario."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))

from toyfmus import toy_system  # noqa: E402
sys.path.insert(0, str(Path(__file__).resolve().parent))
from mcap_messages import decode, idl_fields  # noqa: E402

from smsi.orchestrate import cli_run, metrics, plots  # noqa: E402
from smsi.orchestrate.errors import SimulationError, SmsiError  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402
from smsi.orchestrate.sinks import CsvSink  # noqa: E402

SUMMARY_KEYS = {"scenario", "stop_time", "steps", "wall_time_s", "realtime_factor", "algorithm",
                "macro_step", "metrics"}
SSD_TEXT = '<?xml version="1.0"?>\n<ssd:SystemStructureDescription name="toy"/>\n'


def _toy(tmp_path, kind="chain", **kw):
    ssd = tmp_path / "toy.ssd"
    ssd.write_text(SSD_TEXT)
    return toy_system(kind, source=ssd, **kw)


def read_mcap(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(channel.topic, message.log_time, message.publish_time, decode(schema, channel, message.data))
                    for schema, channel, message in reader.iter_messages(log_time_order=True)]
    with open(path, "rb") as f:
        attachments = list(make_reader(f).iter_attachments())
    with open(path, "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    return summary, messages, attachments, metadata


def read_csv(path):
    lines = Path(path).read_text().splitlines()
    return lines[0].split(","), [[float(x) for x in line.split(",")] for line in lines[1:]]


# --- a good run -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("toy")
    result = run(_toy(d, gain__k=2.0), d / "out", sets=["src.gain=0.5"])
    return d / "out", result


def test_summary_has_the_documented_keys(toy_run):
    out, result = toy_run
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["scenario"] == "toy-chain" and summary["steps"] == 10 and summary["stop_time"] == 1.0
    assert summary["algorithm"] == "gauss-seidel" and summary["macro_step"] == pytest.approx(0.1)
    assert summary["wall_time_s"] > 0 and summary["realtime_factor"] > 0
    assert summary["parameters"] == {"gain.k": 2.0, "src.gain": 0.5}
    assert "error" not in summary
    assert summary["files"] == {"mcap": "results.mcap", "csv": "results.csv", "panels": "panels.png"}


def test_csv_columns_and_rows(toy_run):
    out, _ = toy_run
    header, rows = read_csv(out / "results.csv")
    assert header == ["time", "src.y", "gain.y", "integ.x"]
    assert len(rows) == 11
    rows = np.array(rows)
    np.testing.assert_allclose(rows[:, 0], np.arange(11) * 0.1, rtol=0, atol=0)
    np.testing.assert_allclose(rows[:, 1], 0.5 * rows[:, 0], atol=1e-15)
    np.testing.assert_array_equal(rows[:, 2], 2 * rows[:, 1])


def test_csv_floats_are_repr_exact(tmp_path):
    sink = CsvSink(tmp_path / "r.csv")
    sink.open(None, {"outputs": {"a": ["x"]}})
    values = [0.1 + 0.2, 1 / 3, 2.0 ** -1074, 1e308]
    for i, v in enumerate(values):
        sink.write(i * 0.1, {"a": [v]})
    sink.close()
    _, rows = read_csv(tmp_path / "r.csv")
    assert [r[1] for r in rows] == values
    assert [r[0] for r in rows] == [i * 0.1 for i in range(4)]


def test_mcap_channels_messages_and_times(toy_run):
    out, result = toy_run
    summary, messages, attachments, metadata = read_mcap(out / "results.mcap")
    topics = sorted(c.topic for c in summary.channels.values())
    assert topics == ["gain", "integ", "src"]
    for c in summary.channels.values():
        schema = summary.schemas[c.schema_id]
        assert c.message_encoding == "cdr" and schema.encoding == "omgidl" and schema.name == f"smsi::{c.topic}"
        assert [f[0] for f in idl_fields(schema.data.decode())] == {"src": ["y"], "gain": ["y"], "integ": ["x"]}[c.topic]
    assert summary.statistics.message_count == 3 * 11                 # per channel: communication points
    for topic in topics:
        times = [lt for tp, lt, pt, _ in messages if tp == topic]
        assert times == [int(round(k * 0.1 * 1e9)) for k in range(11)]
    assert all(lt == pt for _, lt, pt, _ in messages)
    _, rows = read_csv(out / "results.csv")
    gain = [m["y"] for tp, _, _, m in messages if tp == "gain"]
    assert gain == [r[2] for r in rows]                               # same values as the CSV, exactly
    assert [a.name for a in attachments] == ["toy.ssd"] and attachments[0].data.decode() == SSD_TEXT
    assert metadata["parameters"] == {"gain.k": "2.0", "src.gain": "0.5"}
    assert metadata["run"]["algorithm"] == "gauss-seidel"


def test_rerun_is_bit_identical(tmp_path):
    system = _toy(tmp_path, "loop", integ__x0=1.0, gain__k=-0.3)
    run(system, tmp_path / "a")
    run(system, tmp_path / "b")
    for name in ("results.csv", "results.mcap"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_no_log_writes_only_the_summary(tmp_path):
    result = run(_toy(tmp_path), tmp_path / "out", log=False)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["summary.json"]
    assert result.summary["steps"] == 10 and result.summary["metrics"] == {}
    assert result.summary["communication_points"] == 11


# --- a failing run ----------------------------------------------------------------------------------

@pytest.mark.parametrize("loop", ["python", "c"])
def test_failing_component_leaves_finalised_files_and_an_error_summary(tmp_path, loop):
    """Either tick loop (c: the compiled loop, forced on the toy FMUs): the chunked MCAP gets /log."""
    out = tmp_path / "out"
    with pytest.raises(SimulationError, match=r"component 'src' returned fmi2Discard in doStep at t=0.5 s"):
        run(_toy(tmp_path, src__fail_at=0.5), out, loop=loop)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["loop"] == loop
    assert SUMMARY_KEYS <= set(summary)
    assert summary["error"].startswith("component 'src' returned fmi2Discard in doStep at t=0.5 s")
    assert summary["steps"] == 5 and summary["failed_at"] == 0.5
    _, rows = read_csv(out / "results.csv")
    assert [r[0] for r in rows] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    mcap_summary, messages, _, _ = read_mcap(out / "results.mcap")    # finished: has a summary section
    assert mcap_summary is not None and mcap_summary.statistics.message_count == 3 * 6 + 1
    # the failure itself is the last message: /log, Foxglove's log schema, at the last point's time
    topic, log_time, _, log = messages[-1]
    assert topic == "/log" and log_time == 500_000_000
    assert log["level"] == 4 and log["name"] == "run" and log["message"] == summary["error"]
    assert log["timestamp"] == {"sec": 0, "nsec": 500_000_000}
    schema = next(mcap_summary.schemas[c.schema_id] for c in mcap_summary.channels.values() if c.topic == "/log")
    assert schema.name == "foxglove.Log" and schema.encoding == "jsonschema"
    assert not (out / "panels.png").exists()


@pytest.mark.parametrize("loop", ["python", "c"])
def test_nan_output_leaves_the_points_before_it(tmp_path, loop):
    out = tmp_path / "out"
    with pytest.raises(SimulationError, match=r"^component 'src' output 'y' is NaN at t=0.3 s$"):
        run(_toy(tmp_path, src__nan_at=0.3), out, loop=loop)
    _, rows = read_csv(out / "results.csv")
    assert len(rows) == 3
    _, messages, _, _ = read_mcap(out / "results.mcap")
    assert len(messages) == 3 * 3 + 1 and messages[-1][0] == "/log" and "NaN" in messages[-1][3]["message"]
    assert "NaN" in json.loads((out / "summary.json").read_text())["error"]


def test_user_error_before_the_run_still_writes_a_summary(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SmsiError, match="component 'gain' has no variable 'kk'"):
        run(_toy(tmp_path), out, sets=["gain.kk=1"])
    summary = json.loads((out / "summary.json").read_text())
    assert "kk" in summary["error"] and summary["steps"] == 0 and summary["files"] == {}


# --- metrics ----------------------------------------------------------------------------------------

def _slew(t, overshoot=0.1, tip_amp=0.01, decay=1.0):
    hub = 1.5 * (1 - np.exp(-3 * t) * np.cos(2 * t)) + 0 * t
    return {"time": t, "command.command": np.full_like(t, 1.5), "plant.hub_angle": hub,
            "plant.tip_deflection": tip_amp * np.exp(-decay * t) * np.sin(30 * t),
            "controller.torque": np.where(t < 0.5, 10.0, -6.0)}


def test_metrics_of_a_known_slew():
    t = np.linspace(0, 10, 10001)
    data = _slew(t)
    m = metrics.compute_metrics(data)
    hub = data["plant.hub_angle"]
    assert m["hub_final"] == hub[-1] and m["command_final"] == 1.5
    assert m["hub_overshoot"] == pytest.approx((hub.max() - 1.5) / 1.5)
    outside = np.abs(hub - 1.5) > 0.03
    assert m["settling_time"] == pytest.approx(t[np.nonzero(outside)[0][-1] + 1])
    assert m["tip_peak"] == pytest.approx(np.abs(data["plant.tip_deflection"]).max())
    assert m["tip_residual_peak"] == pytest.approx(np.abs(data["plant.tip_deflection"][t >= 5]).max())
    assert (m["torque_min"], m["torque_max"]) == (-6.0, 10.0)
    assert m["torque_asymmetry"] == pytest.approx(4 / 16)


def test_torque_asymmetry_definition():
    assert metrics.asymmetry(-5.0, 5.0) == 0.0          # symmetric about zero
    assert metrics.asymmetry(0.0, 3.0) == 1.0           # one-sided
    assert metrics.asymmetry(1.0, 3.0) == 2.0           # never changes sign
    assert metrics.asymmetry(2.0, 2.0) == 1.0 and metrics.asymmetry(0.0, 0.0) == 0.0


def test_settling_none_when_never_in_band_and_overshoot_zero_when_below():
    t = np.linspace(0, 1, 11)
    m = metrics.compute_metrics({"time": t, "plant.hub_angle": 0.5 * t, "command.command": np.ones_like(t)})
    assert m["settling_time"] is None and m["hub_overshoot"] == 0.0


# --- plots and compare ------------------------------------------------------------------------------

def _synthetic_run(d: Path, scale: float):
    t = np.linspace(0, 2, 201)
    data = _slew(t, tip_amp=0.01 * scale)
    data["plant.tip_arc"] = 0.5 * data["plant.hub_angle"] + data["plant.tip_deflection"]
    data["shaper.reference"] = data["command.command"]
    d.mkdir(parents=True)
    sink = CsvSink(d / "results.csv")
    names = [k for k in data if k != "time"]
    sink.open(None, {"outputs": {"x": names}})
    for i, ti in enumerate(t):
        sink.write(ti, {"x": [data[k][i] for k in names]})
    sink.close()
    header, rows = read_csv(d / "results.csv")
    assert header[1:] == [f"x.{n}" for n in names]
    # rewrite the header with real column names (the sink prefixes its component)
    text = (d / "results.csv").read_text().split("\n", 1)[1]
    (d / "results.csv").write_text(",".join(["time"] + names) + "\n" + text)
    (d / "summary.json").write_text(json.dumps({"scenario": d.name, "parameters": {"plant.length": 0.5}}))


@pytest.mark.slow
def test_plot_run_and_compare(tmp_path):
    _synthetic_run(tmp_path / "sm", 10)
    _synthetic_run(tmp_path / "smsi", 1)
    png = plots.plot_run(tmp_path / "smsi")
    assert png == tmp_path / "smsi" / "panels.png" and png.stat().st_size > 10000
    series = plots.panel_series(plots.read_results(tmp_path / "smsi"))
    assert all(series[k] is not None for k in ("hub", "tip", "torque", "arc"))
    out = plots.compare([tmp_path / "sm", tmp_path / "smsi"], tmp_path / "cmp" / "fig.png")
    assert out.stat().st_size > 10000


def test_cli_compare_and_run_parsers(tmp_path, capsys):
    _synthetic_run(tmp_path / "a", 1)
    _synthetic_run(tmp_path / "b", 2)
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    cli_run.add_run_parser(sub)
    cli_run.add_compare_parser(sub)
    args = parser.parse_args(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c.png")])
    assert args.handler(args) == 0 and (tmp_path / "c.png").is_file()
    args = parser.parse_args(["run", "--out", "x", "--set", "a.b=1", "--set", "c.d=2", "--algorithm", "jacobi",
                              "--replace", "plant=p.fmu", "--no-log", "--stop-time", "2"])
    assert args.system == "smsi" and args.sets == ["a.b=1", "c.d=2"] and args.replace == ["plant=p.fmu"]
    assert args.no_log and args.stop_time == 2.0 and args.algorithm == "jacobi"
    args = parser.parse_args(["compare", str(tmp_path / "a"), str(tmp_path / "nothing"), "--out", "x.png"])
    with pytest.raises(SmsiError, match="has no results.csv"):
        args.handler(args)


# --- the project's own FMUs -------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.needs_gcc
def test_smsi_scenario_runs_with_python_and_c_plant(fmu_dir, tmp_path):
    from smsi.orchestrate.scenarios import scenario_path
    from smsi.orchestrate.ssd import read_ssd

    system = read_ssd(scenario_path("smsi"), [fmu_dir])
    py = run(system, tmp_path / "py", stop_time=1.0)
    c = run(system, tmp_path / "c", stop_time=1.0, replace={"plant": fmu_dir / "plant_c.fmu"})
    for r in (py, c):
        assert SUMMARY_KEYS <= set(r.summary) and r.summary["macro_step"] == pytest.approx(0.005)
        assert set(r.summary["metrics"]) >= {"hub_final", "hub_overshoot", "settling_time", "tip_peak",
                                             "tip_residual_peak", "torque_min", "torque_max", "torque_asymmetry"}
        assert (r.out_dir / "panels.png").is_file()
        summary, _, attachments, _ = read_mcap(r.out_dir / "results.mcap")
        assert sorted(ch.topic for ch in summary.channels.values()) == ["command", "controller", "plant", "shaper"]
        assert attachments and b"SystemStructureDescription" in attachments[0].data
    np.testing.assert_allclose(c.data["plant.hub_angle"], py.data["plant.hub_angle"], rtol=1e-6, atol=1e-9)
    # gauss-seidel: the controller's torque at t=0 already acts (zero delay from the shaped reference)
    assert py.data["controller.torque"][0] != 0.0
