"""What a run is given and what it records: .ssp archives are self-contained and leave nothing behind,
run() resolves what `smsi run` resolves, system-level connectors are refused by validate and run alike,
`smsi pack --replace` packs a variant, and the records say exactly what ran (MCAP metadata as plain
text, channel schemas with units and descriptions, FMU hashes, wall time including the clean-up).

Toy FMUs keep it fast: src (y = gain * t) -> gain (y = k * u), 0.1 s steps to 1 s.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))

from test_ssp_units import NS, with_units  # noqa: E402
from toyfmus import toy_fmus  # noqa: E402

from smsi.orchestrate.cli_tools import validate_path  # noqa: E402
from smsi.orchestrate.errors import SmsiError, SystemDescriptionError  # noqa: E402
from smsi.orchestrate.run import run  # noqa: E402
from smsi.orchestrate.ssp_archive import pack  # noqa: E402

SYSTEM_CONNECTORS = """
    <ssd:Connectors>
      <ssd:Connector name="speed" kind="input"><ssc:Real/></ssd:Connector>
    </ssd:Connectors>"""


def toy_ssd(folder: Path, *, system_connectors: str = "", source: str = "resources/source.fmu",
            gain: str = "resources/gain.fmu") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="toy">
  <ssd:System name="toy">{system_connectors}
    <ssd:Elements>
      <ssd:Component name="src" source="{source}">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="gain" kind="parameter"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="gain"><ssv:Real value="2.0"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="gain" source="{gain}">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="src" startConnector="y" endElement="gain" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""
    path = folder / "SystemStructure.ssd"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def toy_folder(tmp_path_factory) -> Path:
    """A user's folder: the SSD and its FMUs under resources/ (the FMUs with units and descriptions)."""
    d = tmp_path_factory.mktemp("toy")
    toys = toy_fmus()
    with_units(toys["source"], d / "resources" / "source.fmu", {"gain": "m/s", "y": "m"},
               descriptions={"y": "position of the source, gain * t"})
    with_units(toys["gain"], d / "resources" / "gain.fmu", {"u": "m", "y": "m"},
               descriptions={"y": "the input times k"})
    toy_ssd(d)
    return d


@pytest.fixture(scope="module")
def toy_archive(toy_folder, tmp_path_factory) -> Path:
    return pack(toy_folder / "SystemStructure.ssd", None, tmp_path_factory.mktemp("ssp") / "toy.ssp")


@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A temp dir of this test's own, so the test can see what a run leaves in it."""
    d = tmp_path / "tmp"
    d.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(d))
    return d


def options():
    return dict(step=0.1, plots=False, progress=False)


# ------------------------------------------------------------------------------------ run() resolves


def test_run_accepts_an_ssd_a_folder_an_ssp_and_a_system(toy_folder, toy_archive, tmp_path):
    from smsi.orchestrate.ssd import read_ssd

    results = [run(what, tmp_path / str(i), **options()).data["gain.y"]
               for i, what in enumerate([toy_folder / "SystemStructure.ssd", toy_folder, str(toy_archive),
                                         read_ssd(toy_folder / "SystemStructure.ssd")])]
    for r in results[1:]:
        assert list(r) == list(results[0])
    assert results[0][-1] == 2.0                      # y = 2 t at t = 1 s


def test_run_accepts_a_scenario_name(fmu_dir, tmp_path):
    r = run("pd", tmp_path / "pd", fmu_dirs=[fmu_dir], stop_time=0.01, plots=False, progress=False)
    assert r.summary["scenario"] == "pd" and r.summary["steps"] == 10


# ------------------------------------------------------------------------------- archives stand alone


def test_ssp_run_leaves_no_extraction_folder_on_success_or_failure(toy_archive, tmp_path, private_tmp):
    run(toy_archive, tmp_path / "ok", **options())
    assert list(private_tmp.iterdir()) == []
    with pytest.raises(SmsiError):
        run(toy_archive, tmp_path / "bad", sets=["gain.nope=1"], **options())
    assert list(private_tmp.iterdir()) == []
    with pytest.raises(SmsiError):                    # a failure inside the loop, with sinks open
        run(toy_archive, tmp_path / "nan", sets=["src.nan_at=0.3"], **options())
    assert list(private_tmp.iterdir()) == []


@pytest.mark.slow
def test_ssp_run_from_the_command_line_leaves_no_extraction_folder(toy_archive, tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    for extra in ([], ["--set", "gain.nope=1"]):
        out = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", str(toy_archive), "--step", "0.1",
                              "--out", str(tmp_path / "o"), *extra], capture_output=True, text=True, env=env)
        assert out.returncode == (2 if extra else 0), out.stderr
        assert list(tmp.iterdir()) == [], list(tmp.iterdir())


def test_archive_missing_an_fmu_is_an_error_naming_it(toy_folder, tmp_path, fmu_dir, monkeypatch):
    """The issue's case: the SSD names resources/command.fmu, the archive lacks it; no local FMU may
    stand in, even with the project's FMUs (which hold a command.fmu) on the search path."""
    archive = tmp_path / "holed.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", (toy_folder / "SystemStructure.ssd").read_text()
                    .replace("resources/gain.fmu", "resources/command.fmu"))
        zf.write(toy_folder / "resources" / "source.fmu", "resources/source.fmu")
    monkeypatch.setenv("SMSI_FMU_DIRS", str(fmu_dir))
    monkeypatch.setenv("SMSI_FMU_DIR", str(fmu_dir))
    with pytest.raises(SystemDescriptionError) as e:
        run(archive, tmp_path / "o", **options())
    assert str(e.value) == f"{archive}: component 'gain': FMU 'resources/command.fmu' is not in the archive"
    assert validate_path(archive) == [str(e.value)]


def test_archive_naming_a_file_outside_itself_is_refused(toy_folder, tmp_path):
    archive = tmp_path / "out.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", (toy_folder / "SystemStructure.ssd").read_text()
                    .replace("resources/gain.fmu", str(toy_folder / "resources" / "gain.fmu")))
        zf.write(toy_folder / "resources" / "source.fmu", "resources/source.fmu")
    with pytest.raises(SystemDescriptionError) as e:
        run(archive, tmp_path / "o", **options())
    assert "component 'gain'" in str(e.value) and "outside the archive" in str(e.value)


def test_errors_inside_an_archive_name_the_archive_not_the_temporary_folder(toy_folder, tmp_path):
    archive = tmp_path / "typo.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("SystemStructure.ssd", (toy_folder / "SystemStructure.ssd").read_text()
                    .replace('endConnector="u"', 'endConnector="uu"'))
        for f in ("source.fmu", "gain.fmu"):
            zf.write(toy_folder / "resources" / f, f"resources/{f}")
    with pytest.raises(SystemDescriptionError) as e:
        run(archive, tmp_path / "o", **options())
    assert str(e.value).startswith(f"{archive}/SystemStructure.ssd: connection src.y -> gain.uu"), str(e.value)


def test_a_users_ssd_is_not_completed_from_the_search_path(tmp_path, fmu_dir, monkeypatch):
    ssd = toy_ssd(tmp_path / "mine", source="resources/command.fmu")
    monkeypatch.setenv("SMSI_FMU_DIRS", str(fmu_dir))
    with pytest.raises(SystemDescriptionError) as e:
        run(ssd, tmp_path / "o", **options())
    assert "component 'src': FMU 'resources/command.fmu' not found" in str(e.value)


# ---------------------------------------------------------------------------------- what ran, recorded


def test_summary_records_each_components_file_and_hash(toy_folder, toy_archive, tmp_path):
    def sha(p):
        return hashlib.sha256(Path(p).read_bytes()).hexdigest()

    s = run(toy_folder, tmp_path / "a", **options()).summary
    fmu = toy_folder / "resources" / "source.fmu"
    assert s["fmus"]["src"] == {"path": str(fmu.resolve()), "sha256": sha(fmu)}
    s = run(toy_archive, tmp_path / "b", **options()).summary
    assert s["fmus"]["gain"] == {"archive": str(toy_archive.resolve()), "entry": "resources/gain.fmu",
                                 "sha256": sha(toy_folder / "resources" / "gain.fmu")}
    assert s["source"] == str(toy_archive)
    # a replacement is recorded as the file that ran
    other = tmp_path / "gain2.fmu"
    other.write_bytes((toy_folder / "resources" / "gain.fmu").read_bytes())
    s = run(toy_archive, tmp_path / "c", replace={"gain": other}, **options()).summary
    assert s["fmus"]["gain"] == {"path": str(other.resolve()), "sha256": sha(other)}
    on_disk = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert on_disk["fmus"] == s["fmus"]


def test_mcap_metadata_is_plain_text_and_schemas_carry_units_and_descriptions(toy_folder, tmp_path):
    from mcap.reader import make_reader

    run(toy_folder, tmp_path / "o", sets=["src.label=step", "src.count=3", "src.enabled=false"], **options())
    with open(tmp_path / "o" / "results.mcap", "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        summary = reader.get_summary()
    params = metadata["parameters"]
    assert params["src.label"] == "step"               # not "'step'"
    assert params["src.gain"] == "2.0" and params["src.count"] == "3" and params["src.enabled"] == "false"
    runrec = metadata["run"]
    assert runrec["algorithm"] == "gauss-seidel" and runrec["base_step"] == "0.1" and runrec["n_steps"] == "10"
    assert json.loads(runrec["periods"]) == {"src": 0.1, "gain": 0.1}
    schemas = {s.name: s.data.decode() for s in summary.schemas.values()}
    assert '@unit("m") double y;  // position of the source, gain * t' in schemas["smsi::src"]
    assert '@unit("m") double y;  // the input times k' in schemas["smsi::gain"]


def test_wall_time_runs_to_the_last_sink_closed(toy_folder, monkeypatch):
    """wall_time_s covers the clean-up: a sink whose close() takes 100 s of a fake clock (the master's
    clock only, so nothing real is timed) makes the wall time at least 100 s, and above the loop time."""
    from smsi.orchestrate import master
    from smsi.orchestrate.ssd import read_ssd

    clock = [1000.0]

    class FakeTime:
        @staticmethod
        def perf_counter():
            return clock[0]

    class SlowToClose:
        def open(self, system, meta):
            pass

        def write(self, t, values):
            pass

        def close(self):
            clock[0] += 100.0

    monkeypatch.setattr(master, "time", FakeTime)
    result = master.run_master(read_ssd(toy_folder / "SystemStructure.ssd"), sinks=[SlowToClose()], step=0.1)
    assert result.wall_time_s == 100.0
    assert result.wall_time_s >= result.loop_time_s > 0


# ------------------------------------------------------------------------------ system-level connectors


def test_system_connectors_are_refused_by_validate_and_run_with_one_message(tmp_path, toy_folder):
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    for f in ("source.fmu", "gain.fmu"):
        (folder / "resources" / f).write_bytes((toy_folder / "resources" / f).read_bytes())
    ssd = toy_ssd(folder, system_connectors=SYSTEM_CONNECTORS)
    with pytest.raises(SystemDescriptionError) as e:
        run(ssd, tmp_path / "o", **options())
    msg = str(e.value)
    assert "system-level connector 'speed' (input" in msg and "not supported" in msg and "\n" not in msg
    assert validate_path(ssd) == [msg]
    cli = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "validate", str(ssd)],
                         capture_output=True, text=True)
    assert cli.returncode == 1 and msg in cli.stdout


# ------------------------------------------------------------------------------------ pack a variant


def test_pack_with_replace_packs_the_variant(toy_folder, tmp_path):
    other = tmp_path / "other" / "gain.fmu"
    other.parent.mkdir()
    # a different file with the same connectors and units
    with_units(toy_fmus()["gain"], other, {"u": "m", "y": "m"}, descriptions={"y": "variant"})
    out = tmp_path / "variant.ssp"
    cli = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "pack", str(toy_folder),
                          "--replace", f"gain={other}", "--out", str(out)], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    with zipfile.ZipFile(out) as zf:
        assert zf.read("resources/gain.fmu") == other.read_bytes()
        assert zf.read("resources/source.fmu") == (toy_folder / "resources" / "source.fmu").read_bytes()
    s = run(out, tmp_path / "r", **options()).summary
    assert s["fmus"]["gain"]["sha256"] == hashlib.sha256(other.read_bytes()).hexdigest()
    # a replacement is checked as `smsi run --replace` checks it
    bad = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "pack", str(toy_folder),
                          "--replace", f"gain={toy_folder / 'resources' / 'source.fmu'}", "--out",
                          str(tmp_path / "x.ssp")], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("smsi: error: --replace gain=") and not (tmp_path / "x.ssp").exists()
