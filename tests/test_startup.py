"""Start-up of `smsi run`: it imports only what the command needs (a native run without results: no
numpy, no fmpy), the FMU cache key is stamped per state of the sources (an edited source still gets a
new key; an unchanged one is not hashed again), and the plots are drawn by a worker process."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

from smsi.orchestrate import fmu_store

HEAVY = ("matplotlib", "scipy", "dask", "distributed", "mcap", "pythonfmu", "tqdm", "pandas", "numpy", "fmpy",
         "attrs", "attr")


def _modules_of_a_run(fmu_dir, tmp_path, *args, full=False, cache=None):
    code = ("import json, sys\n"
            "from smsi.orchestrate.cli import main\n"
            f"rc = main({['run', 'smsi', '--native', '--out', str(tmp_path / 'o'), *args]!r})\n"
            "print(json.dumps([rc, sorted(sys.modules)]))\n")
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir), **({"XDG_CACHE_HOME": str(cache)} if cache else {}))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    rc, modules = json.loads(out.stdout.splitlines()[-1])
    assert rc == 0
    return {m.split(".")[0] for m in modules} if not full else set(modules)


# what a native run needs none of: the version check's importlib.metadata (and email), the parts'
# interfaces and the rig link protocol (c_fmu's field tables), the other commands' parsers, gcc's
# subprocess, platform
NOT_FOR_A_NATIVE_RUN = ("importlib.metadata", "email", "subprocess", "platform", "uuid",
                        "smsi.fmus.plant.interface", "smsi.fmus.controller.interface", "smsi.fmus.shaper.interface",
                        "smsi.fmus.command.interface", "smsi.fmus.arm.interface", "smsi.fmus.arm_controller.interface",
                        "smsi.fmus.hil.interface", "smsi.fmus.hil.protocol", "smsi.fmus.paper_data",
                        "smsi.orchestrate.cli_design", "smsi.orchestrate.cli_identify", "smsi.orchestrate.cli_rig",
                        "smsi.orchestrate.cli_sweep", "smsi.orchestrate.cli_tools")


def test_a_native_run_without_results_imports_no_numpy_fmpy_plotting_study_or_mcap_package(fmu_dir, tmp_path):
    modules = _modules_of_a_run(fmu_dir, tmp_path, "--no-log", full=True)
    tops = {m.split(".")[0] for m in modules}
    assert tops.isdisjoint(HEAVY), sorted(tops & set(HEAVY))
    assert modules.isdisjoint(NOT_FOR_A_NATIVE_RUN), sorted(modules & set(NOT_FOR_A_NATIVE_RUN))


def test_a_second_run_of_a_bundled_scenario_reads_no_xml_with_lxml(fmu_dir, tmp_path):
    """The SSD's read is kept per content (orchestrate/ssd_memo.py): lxml, the SSP schemas and the SSD
    readers are for the first run only."""
    readers = {"lxml", "smsi.orchestrate.ssd", "smsi.orchestrate.bindings"}
    first = _modules_of_a_run(fmu_dir, tmp_path, "--no-log", full=True, cache=tmp_path / "cache")
    second = _modules_of_a_run(fmu_dir, tmp_path, "--no-log", full=True, cache=tmp_path / "cache")
    assert readers <= first and second.isdisjoint(readers), sorted(second & readers)


def test_a_native_run_with_results_and_no_plots_imports_no_numpy_or_matplotlib(fmu_dir, tmp_path):
    """results.mcap's records are packed and results.csv formatted in C from the loop's buffers
    (c/mcap_records.c, csv_rows.c): the results files need no numpy (more than one MCAP chunk here),
    and mcap_writer.py lays out the file's other records itself (no mcap package)."""
    modules = _modules_of_a_run(fmu_dir, tmp_path, "--no-plots", full=True)
    tops = {m.split(".")[0] for m in modules}
    assert "smsi.orchestrate.sinks.mcap_sink" in modules and "lz4" in tops
    assert tops.isdisjoint(HEAVY), sorted(tops & set(HEAVY))        # nor mcap: mcap_writer's own records
    assert modules.isdisjoint(NOT_FOR_A_NATIVE_RUN), sorted(modules & set(NOT_FOR_A_NATIVE_RUN))
    assert (tmp_path / "o" / "results.mcap").stat().st_size and len(
        (tmp_path / "o" / "results.csv").read_text().splitlines()) == 5002


def test_the_cache_key_is_stamped_per_source_state_and_an_edit_still_gives_a_new_key(tmp_path, monkeypatch):
    copy = tmp_path / "root" / "fmus"
    shutil.copytree(fmu_store.FMUS, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(fmu_store, "FMUS", copy)
    monkeypatch.setattr(fmu_store, "cache_root", lambda: tmp_path / "cache" / "smsi" / "fmus")
    monkeypatch.setattr(fmu_store, "_KEY_MEMO", {})
    hashed = []
    content_key = fmu_store.content_key
    monkeypatch.setattr(fmu_store, "content_key", lambda: hashed.append(1) or content_key())
    key = fmu_store.source_key()
    assert len(hashed) == 1 and list((tmp_path / "cache" / "smsi" / "keys").iterdir())
    fmu_store._KEY_MEMO.clear()                              # as a new process: the stamp is read
    assert fmu_store.source_key() == key and len(hashed) == 1
    model = copy / "plant" / "c" / "model.c"
    text = model.read_text()
    model.write_text(text + "\n/* an edit */\n")
    edited = fmu_store.source_key()
    assert edited != key and len(hashed) == 2
    fmu_store._KEY_MEMO.clear()
    assert fmu_store.source_key() == edited and len(hashed) == 2
    model.write_text(text)                                   # back to the old content: the old key
    assert fmu_store.source_key() == key and len(hashed) == 3
    shaper = copy / "shaper" / "shapers.py"
    same_size = shaper.read_text().replace("numpy", "NUMPY", 1)
    shaper.write_text(same_size)                             # an edit of the same size is seen too
    assert len(same_size) == len(shaper.read_text())
    assert fmu_store.source_key() != key


def test_within_one_command_the_sources_state_is_stated_once(monkeypatch):
    """smsi run --native asks for the FMU folder twice (opening the system, the native twins): inside
    sources_pinned() the sources are statted once; outside, every call states them again."""
    signatures = []
    state_signature = fmu_store._state_signature
    monkeypatch.setattr(fmu_store, "_state_signature", lambda: signatures.append(1) or state_signature())
    key = fmu_store.source_key()
    with fmu_store.sources_pinned():
        assert fmu_store.source_key() == fmu_store.source_key() == key
    assert len(signatures) == 2
    assert fmu_store.source_key() == key and len(signatures) == 3


def test_building_the_command_line_parser_imports_no_numpy_fmpy_or_matplotlib():
    """Every command pays for the parser: `smsi run` must not import what `smsi identify` or `smsi rig` use."""
    code = ("import json, sys\nfrom smsi.orchestrate.cli import build_parser\nbuild_parser()\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    modules = set(json.loads(out.stdout.splitlines()[-1]))
    assert "smsi" in modules and modules.isdisjoint({"numpy", "matplotlib", "fmpy", "scipy", "dask"}), modules


def test_the_bundled_scenarios_are_found_without_importlib_resources():
    from smsi.orchestrate import scenarios
    assert (scenarios.ssp_root() / "smsi" / scenarios.SSD_FILE_NAME).is_file()
    listed = {name: description for name, description, _ in scenarios.list_scenarios()}
    assert "smsi" in listed and listed["smsi"]          # the description is read (lxml, on demand)


def test_the_plot_worker_writes_the_same_panels_as_a_plot_in_the_process(fmu_dir, tmp_path, monkeypatch):
    """The worker (plot_worker.py) only moves plot_run to another process: the same files, the same
    pixels, as SMSI_PLOT_WORKER=0 (in the run's own process)."""
    from smsi.orchestrate.native import with_native
    from smsi.orchestrate.run import run

    replace = with_native("smsi", fmu_dir=fmu_dir)
    written = {}
    for mode in ("1", "0"):
        monkeypatch.setenv("SMSI_PLOT_WORKER", mode)
        result = run("smsi", tmp_path / mode, fmu_dirs=[fmu_dir], replace=replace, stop_time=1.0, progress=False)
        assert "plot_error" not in result.summary and result.files["panels"] == tmp_path / mode / "panels.png"
        assert result.summary["files"]["panels"] == "panels.png"
        written[mode] = sorted(p.name for p in (tmp_path / mode).iterdir())
    assert written["1"] == written["0"] == ["panels.png", "results.csv", "results.mcap", "summary.json"]
    assert (tmp_path / "1" / "panels.png").read_bytes() == (tmp_path / "0" / "panels.png").read_bytes()


def test_a_plot_that_fails_in_the_worker_is_the_runs_plot_error_and_an_unused_worker_exits(tmp_path):
    import numpy as np

    from smsi.orchestrate import plot_worker

    worker = plot_worker.PlotWorker()
    try:
        worker.plot(tmp_path / "no" / "such" / "folder", {"time": np.arange(3.0), "plant.hub_angle": np.zeros(3)},
                    {"scenario": "x"})
    except RuntimeError as e:
        assert "FileNotFoundError" in str(e) and "panels.png" in str(e)
    else:
        raise AssertionError("a plot into a missing folder must fail")
    unused = plot_worker.PlotWorker()
    unused.close()
    assert unused.process.returncode == 0 and not (tmp_path / "no").exists()


def test_the_panels_keep_their_titles_labels_and_units():
    """What the panels show (plots._draw), whichever process draws them."""
    import numpy as np

    from smsi.orchestrate import plots

    t = np.linspace(0.0, 1.0, 101)
    fig, axes = plots._figure()
    plots._draw(axes, {"time": t, "hub": t, "command": t, "tip": t, "torque": t, "arc": t}, None,
                with_command=True, units={"controller.torque": "1"})
    got = [(ax.get_title(loc="left"), ax.get_xlabel(), ax.get_ylabel(), len(ax.lines)) for ax in axes.flat]
    assert got == [("(a) hub angle", "time (s)", "deg", 2), ("(b) tip deflection", "time (s)", "mm", 1),
                   ("(c) control input", "time (s)", "u (dimensionless)", 1),
                   ("(d) arc traversed by the tip", "time (s)", "m", 1)]


def _same(ours, theirs, path, seen):
    """Every attribute our reader sets equals fmpy's (model variables compared by name, not recursed)."""
    from smsi.orchestrate import fmi2_description as fd

    if isinstance(ours, fd.ModelVariable) and path.count(".") > 1:
        assert theirs is not None and ours.name == theirs.name, path
        return
    if isinstance(ours, list):
        assert isinstance(theirs, list) and len(ours) == len(theirs), path
        for i, (a, b) in enumerate(zip(ours, theirs)):
            _same(a, b, f"{path}[{i}]", seen)
        return
    if isinstance(ours, fd._Record):
        if id(ours) in seen:
            return
        seen.add(id(ours))
        assert theirs is not None, path
        for name in ours.FIELDS:
            if name == "sourceline":                    # ElementTree keeps no line numbers
                continue
            _same(getattr(ours, name), getattr(theirs, name), f"{path}.{name}", seen)
        return
    assert ours == theirs and type(ours) is type(theirs), (path, ours, theirs)


def test_the_stdlib_model_description_reader_gives_fmpys_data_for_every_fmi2_fmu(fmu_dir):
    """fmi2_description.read against fmpy.read_model_description(validate=False), attribute by attribute,
    on every FMI 2.0 FMU the project builds (Python and native)."""
    import fmpy

    from smsi.orchestrate import fmi2_description

    fmus = sorted(fmu_dir.glob("*.fmu"))
    assert len(fmus) >= 8
    for fmu in fmus:
        ours, theirs = fmi2_description.read(fmu), fmpy.read_model_description(str(fmu), validate=False)
        assert ours.fmiVersion == "2.0" and ours.modelVariables and ours.outputs, fmu.name
        _same(ours, theirs, fmu.name, set())


def test_the_stdlib_reader_refuses_what_fmpy_refuses(tmp_path):
    import zipfile

    import pytest

    from smsi.orchestrate import fmi2_description

    def fmu(name, xml):
        path = tmp_path / name
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("modelDescription.xml", xml)
        return path

    head = '<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g"><CoSimulation modelIdentifier="m"/>'
    bad_type = fmu("t.fmu", head + '<ModelVariables><ScalarVariable name="x" valueReference="0">'
                               '<Real declaredType="nope"/></ScalarVariable></ModelVariables></fmiModelDescription>')
    with pytest.raises(ValueError, match='declaredType="nope"'):
        fmi2_description.read(bad_type)
    bad_index = fmu("i.fmu", head + '<ModelVariables/><ModelStructure><Outputs><Unknown index="3"/></Outputs>'
                                '</ModelStructure></fmiModelDescription>')
    with pytest.raises(ValueError, match="index '3'"):
        fmi2_description.read(bad_index)
    with pytest.raises(ValueError):
        fmi2_description.read(fmu("x.fmu", "<fmiModelDescription"))
    (tmp_path / "z.fmu").write_bytes(b"not a zip")
    with pytest.raises(ValueError):
        fmi2_description.read(tmp_path / "z.fmu")


def _numpy_metrics(data):
    """The metrics as numpy computed them before metrics.py became numpy-free: the reference."""
    import numpy as np

    from smsi.orchestrate.metrics import COMMAND, HUB, TIP, TORQUE, asymmetry, find_column

    t = np.asarray(data["time"], dtype=float)
    hub, tip, torque, command = (find_column(data, c) for c in (HUB, TIP, TORQUE, COMMAND))
    out = {}
    y = np.asarray(data[hub], dtype=float)
    target = float(np.asarray(data[command])[-1]) if command else float(y[-1])
    out["hub_final"], out["command_final"] = float(y[-1]), target
    sign = 1.0 if target > 0 else -1.0
    out["hub_overshoot"] = (float(np.max(np.abs(y))) if target == 0
                            else float(max(0.0, np.max(sign * (y - target))) / abs(target)))
    outside = np.abs(y - target) > (0.02 * abs(target) if target != 0 else 0.02)
    idx = np.nonzero(outside)[0]
    out["settling_time"] = None if outside[-1] else float((t[0] if len(idx) == 0 else t[idx[-1] + 1]) - t[0])
    w = np.abs(np.asarray(data[tip], dtype=float))
    out["tip_peak"] = float(np.max(w))
    out["tip_residual_peak"] = float(np.max(w[t >= 0.5 * (t[0] + t[-1])]))
    u = np.asarray(data[torque], dtype=float)
    out["torque_min"], out["torque_max"] = float(np.min(u)), float(np.max(u))
    out["torque_asymmetry"] = asymmetry(out["torque_min"], out["torque_max"])
    return out


def test_the_numpy_free_metrics_equal_numpys_bit_for_bit(fmu_dir, tmp_path):
    """metrics.compute_metrics (stdlib passes) against numpy's formulas on real runs (both shaper
    settings, a negative slew, a zero command) and on stdlib arrays as a run without results keeps them."""
    from array import array

    import numpy as np

    from smsi.orchestrate.metrics import compute_metrics
    from smsi.orchestrate.native import with_native
    from smsi.orchestrate.run import run

    replace = with_native("smsi", fmu_dir=fmu_dir)
    for i, sets in enumerate([[], ["shaper.type=none"], ["command.amplitude=-1.2"], ["command.amplitude=0"]]):
        data = run("smsi", tmp_path / str(i), fmu_dirs=[fmu_dir], replace=replace, sets=sets, plots=False,
                   progress=False).data
        reference = _numpy_metrics(data)
        assert compute_metrics(data) == reference, sets
        assert compute_metrics({k: array("d", v.tolist()) for k, v in data.items()}) == reference, sets
    nan = {"time": np.arange(4.0), "plant.hub_angle": np.array([0.0, np.nan, 1.0, 1.0]),
           "controller.torque": np.array([1.0, np.nan, -1.0, 0.0])}
    got = compute_metrics(nan)
    assert got["hub_overshoot"] is None and got["torque_min"] is None and got["torque_max"] is None


def test_a_run_without_results_returns_numpy_columns_on_demand_equal_to_a_logged_runs(fmu_dir, tmp_path):
    """RunResult.data of a --no-log run holds stdlib arrays until read: the same values, as numpy."""
    import numpy as np

    from smsi.orchestrate.native import with_native
    from smsi.orchestrate.run import run

    replace = with_native("smsi", fmu_dir=fmu_dir)
    bare = run("smsi", tmp_path / "bare", fmu_dirs=[fmu_dir], replace=replace, log=False, stop_time=1.0,
               progress=False)
    logged = run("smsi", tmp_path / "logged", fmu_dirs=[fmu_dir], replace=replace, plots=False, stop_time=1.0,
                 progress=False)
    assert bare.summary["loop"] == logged.summary["loop"] == "c"
    for name in bare.data:
        assert isinstance(bare.data[name], np.ndarray) and bare.data[name] is bare.data[name]
        assert bare.data[name].tobytes() == logged.data[name].tobytes(), name


def test_an_instance_extracts_only_what_it_can_reach(fmu_dir):
    """modelDescription.xml, this platform's binaries and resources/: not sources/ or documentation/."""
    from pathlib import Path

    from smsi.orchestrate.fmu_instance import FmuInstance

    for part in ("plant_c", "plant"):
        inst = FmuInstance("p", fmu_dir / f"{part}.fmu")
        inst.instantiate()
        try:
            top = {p.name for p in Path(inst.unzipdir).iterdir()}
            assert top == ({"binaries", "modelDescription.xml"} | ({"resources"} if part == "plant" else set()))
            assert inst.fmu.dll is not None and inst.component.value
        finally:
            inst.close()
        assert inst.unzipdir is None


def test_the_loop_library_is_not_compiled_again_and_an_edited_source_gets_a_new_key(tmp_path, monkeypatch):
    """A run loads the cached compiled loop (no compiler run); an edit of its C source is a new key, so
    a new library is built."""
    from smsi.orchestrate import compiled_loop

    compiled_loop.library()                                      # built (once) or already there
    monkeypatch.setattr(compiled_loop, "_LIBRARY", None)
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: (_ for _ in ()).throw(
        AssertionError("the compiler ran")))
    assert compiled_loop.library() is not None                    # loaded from the cache, gcc not run
    key = compiled_loop.library_key()
    copy = tmp_path / "c"
    shutil.copytree(compiled_loop.C_DIR, copy)
    (copy / "tick_loop.c").write_text((copy / "tick_loop.c").read_text() + "\n/* an edit */\n")
    monkeypatch.setattr(compiled_loop, "SOURCES", tuple(copy / p.name for p in compiled_loop.SOURCES))
    assert compiled_loop.library_key() != key


def test_the_plot_worker_is_used_when_asked_or_when_a_core_is_idle(monkeypatch):
    from smsi.orchestrate import plot_worker

    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 2)
    for mode, load, used in (("1", 9.0, True), ("0", 0.0, False), ("auto", 0.5, True), ("auto", 1.5, False)):
        monkeypatch.setenv("SMSI_PLOT_WORKER", mode)
        monkeypatch.setattr(plot_worker.os, "getloadavg", lambda: (load, load, load))
        assert plot_worker.enabled() is used, (mode, load)
    monkeypatch.setattr(plot_worker.os, "cpu_count", lambda: 1)
    monkeypatch.setenv("SMSI_PLOT_WORKER", "auto")
    monkeypatch.setattr(plot_worker.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert plot_worker.enabled() is False and plot_worker.start() is None


def test_a_run_without_results_keeps_the_metrics_columns_and_a_hil_adapters_counters():
    """run.summary_columns: the rig link's counter names are looked up only when a hil adapter is in the
    run (its link_authenticated output), so other runs never import the rig link protocol."""
    from smsi.orchestrate.run import summary_columns

    names = ["plant.hub_angle", "plant.tip_deflection", "controller.torque", "command.command", "plant.hub_rate"]
    assert summary_columns(names) == names[:4]
    hil = ["hil.adapter_sent", "hil.rig_bad_tag", "hil.link_authenticated", "hil.torque_applied"]
    assert summary_columns(names + hil) == names[:4] + hil[:3]
    assert summary_columns(names + ["x.adapter_sent"]) == names[:4]       # no adapter: not a counter


def test_a_worker_left_behind_by_an_exception_exits_when_it_is_dropped():
    import gc

    from smsi.orchestrate import plot_worker

    worker = plot_worker.PlotWorker()
    process = worker.process
    del worker
    gc.collect()
    assert process.wait(timeout=120) == 0


def test_a_memory_sink_keeps_the_same_columns_from_every_kind_of_rows():
    """MemorySink(keep).write_rows copies a C-contiguous 2-D buffer (the compiled loop's memoryview)
    column by column, other rows value by value: the same kept columns either way."""
    from array import array

    import numpy as np

    from smsi.orchestrate.sinks import MemorySink

    rows = np.random.default_rng(3).standard_normal((7, 6))
    flat = array("d", rows.ravel().tobytes())
    kinds = [memoryview(flat).cast("B").cast("d", (7, 6)), rows, np.asfortranarray(rows), rows.tolist()]
    meta = {"outputs": {"a": ["x", "y", "z"], "b": ["u", "v", "w"]}}
    got = []
    for kind in kinds:
        sink = MemorySink(keep=lambda names: ["a.z", "b.u", "b.w"])
        sink.open(None, meta)
        sink.write_rows(np.arange(7.0), kind)
        sink.write_rows(np.arange(7.0, 8.0), rows[:1])
        got.append({k: v.tolist() for k, v in sink.columns().items()})
    assert got[0]["a.z"] == rows[:, 2].tolist() + [rows[0, 2]] and got[0]["b.w"] == rows[:, 5].tolist() + [rows[0, 5]]
    assert all(g == got[0] for g in got) and list(got[0]) == ["time", "a.z", "b.u", "b.w"]
