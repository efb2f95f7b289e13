"""Units are honoured: .ssv values, SSD connectors and connections against the FMUs' UnitDefinitions.

The FMUs here are the master's toy FMUs with UnitDefinitions and variable units written into their
model descriptions, so every expected value is a hand computation: y = gain * t (source), y = k * u
(gain). Tolerances: conversions by exactly representable factors (0.001 * 500, 1000 * 0.5) are
compared exactly; the others to 1e-15 relative (one rounding in factor * value + offset).
"""
from __future__ import annotations

import math
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))

from toyfmus import toy_fmus  # noqa: E402

from smsi.orchestrate import units  # noqa: E402
from smsi.orchestrate.configure import configure  # noqa: E402
from smsi.orchestrate.errors import SmsiError  # noqa: E402
from smsi.orchestrate.master import run_master  # noqa: E402
from smsi.orchestrate.sinks import MemorySink  # noqa: E402
from smsi.orchestrate.ssd import read_ssd  # noqa: E402

SI = {"m": dict(m=1), "m/s": dict(m=1, s=-1), "mm": dict(m=1), "K": dict(K=1), "rad": dict(rad=1)}
FACTOR = {"mm": 0.001}


def with_units(fmu: Path, dest: Path, var_units: dict[str, str], definitions: dict | None = None,
               descriptions: dict[str, str] | None = None) -> Path:
    """A copy of a toy FMU whose model description declares UnitDefinitions and the variables' units."""
    definitions = definitions if definitions is not None else {
        u: (SI[u], FACTOR.get(u, 1.0), 0.0) for u in set(var_units.values())}
    with zipfile.ZipFile(fmu) as zf:
        entries = [(i.filename, zf.read(i.filename)) for i in zf.infolist()]
    out = []
    for name, data in entries:
        if name == "modelDescription.xml":
            root = ET.fromstring(data)
            ud = ET.Element("UnitDefinitions")
            for uname, (exps, factor, offset) in definitions.items():
                u = ET.SubElement(ud, "Unit", name=uname)
                ET.SubElement(u, "BaseUnit", {**{k: str(v) for k, v in exps.items()},
                                              "factor": repr(factor), "offset": repr(offset)})
            index = list(root).index(root.find("LogCategories"))
            root.insert(index, ud)
            for sv in root.find("ModelVariables"):
                if sv.get("name") in var_units:
                    sv.find("Real").set("unit", var_units[sv.get("name")])
                if descriptions and sv.get("name") in descriptions:
                    sv.set("description", descriptions[sv.get("name")])
            data = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
        out.append((name, data))
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in out:
            zf.writestr(name, data)
    return dest


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("united")
    toys = toy_fmus()
    return {
        "source": with_units(toys["source"], d / "source.fmu", {"gain": "m/s", "y": "m"}),
        "gain_mm": with_units(toys["gain"], d / "gain_mm.fmu", {"u": "mm", "y": "mm"}),
        "gain_m": with_units(toys["gain"], d / "gain_m.fmu", {"u": "m", "y": "m"}),
        "gain_plain": Path(toys["gain"]),
        "source_K": with_units(toys["source"], d / "source_K.fmu", {"gain": "K", "y": "K"}),
        "source_rad": with_units(toys["source"], d / "source_rad.fmu", {"gain": "rad", "y": "rad"}),
        "source_plain": Path(toys["source"]),
    }


NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')


def ssd(folder: Path, source: Path, gain: Path, *, gain_value: str = "", source_binding: str = "",
        y_unit: str = "", u_unit: str = "", connection: str = "", ssd_units: str = "") -> Path:
    """src (y = gain * t) -> gain (y = k * u), 0.1 s steps to 1 s."""
    folder.mkdir(parents=True, exist_ok=True)
    yu = f' unit="{y_unit}"' if y_unit else ""
    uu = f' unit="{u_unit}"' if u_unit else ""
    conn = connection or ('<ssd:Connection startElement="src" startConnector="y" '
                          'endElement="gain" endConnector="u"/>')
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="u">
  <ssd:System name="u">
    <ssd:Elements>
      <ssd:Component name="src" source="{source}">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real{yu}/></ssd:Connector>
          <ssd:Connector name="gain" kind="parameter"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        {source_binding}
      </ssd:Component>
      <ssd:Component name="gain" source="{gain}">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real{uu}/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>{conn}</ssd:Connections>
  </ssd:System>{ssd_units}
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""
    path = folder / "SystemStructure.ssd"
    path.write_text(text)
    return path


def ssv_binding(folder: Path, value: str, unit: str, definitions: str = "") -> str:
    """A ParameterBinding of src.gain through gain.ssv, the value given in `unit`."""
    (folder / "gain.ssv").parent.mkdir(parents=True, exist_ok=True)
    units_el = f"<ssv:Units>{definitions}</ssv:Units>" if definitions else ""
    (folder / "gain.ssv").write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {NS} version="1.0" name="gain">
  <ssv:Parameters>
    <ssv:Parameter name="gain"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter>
  </ssv:Parameters>
  {units_el}
</ssv:ParameterSet>
""")
    return '<ssd:ParameterBindings><ssd:ParameterBinding source="gain.ssv"/></ssd:ParameterBindings>'


MM_PER_S = '<ssc:Unit name="mm/s"><ssc:BaseUnit m="1" s="-1" factor="0.001"/></ssc:Unit>'


def run_to_memory(system, **kw):
    sink = MemorySink()
    result = run_master(system, sinks=[sink], step=0.1, **kw)
    return result, sink.arrays()


# ---------------------------------------------------------------------------------------- the algebra


def test_affine_conversions_by_hand():
    m = units.make_unit("m", m=1)
    mm = units.make_unit("mm", 0.001, m=1)
    degc = units.make_unit("degC", 1.0, 273.15, K=1)
    degf = units.make_unit("degF", 5 / 9, 273.15 - 32 * 5 / 9, K=1)
    assert units.affine(mm, m) == (0.001, 0.0)
    assert units.affine(m, mm) == (1000.0, 0.0)
    assert units.affine(m, m) == units.IDENTITY
    f, o = units.affine(degc, degf)                      # F = 9/5 C + 32
    assert math.isclose(f * 100 + o, 212.0, rel_tol=1e-15) and math.isclose(o, 32.0, rel_tol=1e-14)
    with pytest.raises(units.UnitError) as e:
        units.affine(m, degc)
    assert "'m' (m) and 'degC' (K) are different quantities" in str(e.value)
    with pytest.raises(units.UnitError):
        units.make_unit("x", 0.0, m=1)                   # a zero factor defines nothing
    assert units.compose((2.0, 1.0), (3.0, 4.0)) == (6.0, 7.0)     # 3 (2x + 1) + 4


def test_display_units_of_an_fmu_are_units(fmus, tmp_path):
    """FMI DisplayUnit: value_d = factor * value_u + offset, so deg (factor 180/pi) of rad is a unit."""
    from fmpy import read_model_description

    fmu = with_units(toy_fmus()["source"], tmp_path / "d.fmu", {"gain": "rad"},
                     {"rad": ({"rad": 1}, 1.0, 0.0)})
    with zipfile.ZipFile(fmu) as zf:                     # add <DisplayUnit name="deg" factor=180/pi>
        text = zf.read("modelDescription.xml").decode()
    text = text.replace('<BaseUnit rad="1" factor="1.0" offset="0.0" />',
                        f'<BaseUnit rad="1" factor="1.0" offset="0.0" />'
                        f'<DisplayUnit name="deg" factor="{180 / math.pi!r}" />')
    rebuilt = tmp_path / "d2.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for i in src.infolist():
            dst.writestr(i.filename, text if i.filename == "modelDescription.xml" else src.read(i.filename))
    defs = units.units_from_model_description(read_model_description(str(rebuilt), validate=False))
    a = units.affine(defs["deg"], defs["rad"])
    assert math.isclose(a[0] * 90.0 + a[1], math.pi / 2, rel_tol=1e-15)


# ------------------------------------------------------------------------------------------ parameters


def test_ssv_value_in_mm_per_s_is_converted_to_the_fmus_m_per_s(fmus, tmp_path):
    """The issue's case: a value given in mm (here mm/s) reaches the FMU in m: 500 mm/s -> 0.5 m/s."""
    folder = tmp_path / "s"
    path = ssd(folder, fmus["source"], fmus["gain_m"], source_binding=ssv_binding(folder, "500", "mm/s", MM_PER_S))
    system = read_ssd(path)
    unit, definition, where = system.components["src"].parameter_units["gain"]
    assert (unit, definition) == ("mm/s", units.make_unit("mm/s", 0.001, m=1, s=-1)) and where.endswith(".ssv")
    result, data = run_to_memory(system)
    assert result.parameters["src.gain"] == 0.5
    assert data["src.y"][-1] == 0.5                       # y = 0.5 m/s * 1 s
    assert result.system.unit_conversions == ["src.gain: 500.0 mm/s -> 0.5 m/s"]


@pytest.mark.parametrize("unit,definition,fmu,given,expected", [
    ("degC", '<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>', "source_K", "20", 293.15),
    ("deg", f'<ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="{math.pi / 180!r}"/></ssc:Unit>',
     "source_rad", "90", math.pi / 2),
])
def test_ssv_factor_and_offset(fmus, tmp_path, unit, definition, fmu, given, expected):
    folder = tmp_path / "s"
    path = ssd(folder, fmus[fmu], fmus["gain_plain"], source_binding=ssv_binding(folder, given, unit, definition))
    system, _ = configure(read_ssd(path))
    assert math.isclose(system.components["src"].parameters["gain"], expected, rel_tol=1e-15)


def test_ssd_units_define_an_inline_binding_unit(fmus, tmp_path):
    binding = """<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
      <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
        <ssv:Parameter name="gain"><ssv:Real value="250" unit="mm/s"/></ssv:Parameter>
      </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"""
    path = ssd(tmp_path / "s", fmus["source"], fmus["gain_m"], source_binding=binding,
               ssd_units=f"\n  <ssd:Units>{MM_PER_S}</ssd:Units>")
    system, _ = configure(read_ssd(path))
    assert system.components["src"].parameters["gain"] == 0.25


@pytest.mark.parametrize("unit,definition,fmu,words", [
    ("kg", '<ssc:Unit name="kg"><ssc:BaseUnit kg="1"/></ssc:Unit>', "source",
     ["parameter 'src.gain'", "kg", "m/s", "different quantities"]),
    ("furlong/s", "", "source", ["parameter 'src.gain'", "furlong/s", "m/s", "not defined"]),
    ("mm/s", MM_PER_S, "source_plain", ["parameter 'src.gain'", "mm/s", "declares no unit"]),
])
def test_ssv_unit_errors_name_the_parameter_and_both_units(fmus, tmp_path, unit, definition, fmu, words):
    folder = tmp_path / "s"
    path = ssd(folder, fmus[fmu], fmus["gain_plain"], source_binding=ssv_binding(folder, "1", unit, definition))
    with pytest.raises(SmsiError) as e:
        configure(read_ssd(path))
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_parameters_file_units_are_converted(fmus, tmp_path):
    path = ssd(tmp_path / "s", fmus["source"], fmus["gain_m"])
    study = tmp_path / "study.ssv"
    study.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {NS} version="1.0" name="study">
  <ssv:Parameters><ssv:Parameter name="src.gain"><ssv:Real value="2000" unit="mm/s"/></ssv:Parameter></ssv:Parameters>
  <ssv:Units>{MM_PER_S}</ssv:Units>
</ssv:ParameterSet>
""")
    system, _ = configure(read_ssd(path), parameters=study)
    assert system.components["src"].parameters["gain"] == 2.0
    system, _ = configure(read_ssd(path), parameters=study, sets=["src.gain=3"])   # --set: the FMU's unit
    assert system.components["src"].parameters["gain"] == 3.0


# -------------------------------------------------------------------------------- connectors, connections


def test_connection_converts_m_to_mm(fmus, tmp_path):
    """src.y in m feeds gain.u in mm: u = 1000 y, and the gain's output (k = 1) is in mm."""
    result, data = run_to_memory(read_ssd(ssd(tmp_path / "s", fmus["source"], fmus["gain_mm"])))
    assert data["gain.y"][-1] == 1000.0 * data["src.y"][-1] and data["src.y"][-1] == 1.0
    assert result.units == {"src.y": "m", "gain.y": "mm"}
    assert result.system.unit_conversions == ["connection src.y -> gain.u: m -> mm (x 1000)"]


def test_linear_transformation_applies_after_the_unit_conversion(fmus, tmp_path):
    lt = ('<ssd:Connection startElement="src" startConnector="y" endElement="gain" endConnector="u">'
          '<ssc:LinearTransformation factor="2" offset="1"/></ssd:Connection>')
    _, data = run_to_memory(read_ssd(ssd(tmp_path / "a", fmus["source"], fmus["gain_mm"], connection=lt)))
    assert data["gain.y"][-1] == 2 * 1000.0 * 1.0 + 1            # SSP: target = factor * converted + offset
    suppressed = lt.replace('endConnector="u">', 'endConnector="u" suppressUnitConversion="true">')
    _, data = run_to_memory(read_ssd(ssd(tmp_path / "b", fmus["source"], fmus["gain_mm"], connection=suppressed)))
    assert data["gain.y"][-1] == 2 * 1.0 + 1                      # the transformation instead of conversion


def test_connection_between_incompatible_or_undefined_units_is_an_error(fmus, tmp_path):
    with pytest.raises(SmsiError) as e:
        configure(read_ssd(ssd(tmp_path / "a", fmus["source_K"], fmus["gain_mm"])))
    msg = str(e.value)
    assert "connection src.y -> gain.u" in msg and "K" in msg and "mm" in msg and "\n" not in msg
    # an SSD connector unit no one defines, different from the other end's
    gain = with_units(toy_fmus()["gain"], tmp_path / "g.fmu", {"u": "inch"}, {})
    with pytest.raises(SmsiError) as e:
        configure(read_ssd(ssd(tmp_path / "b", fmus["source"], gain)))
    assert "'inch' is not defined" in str(e.value) and "connection src.y -> gain.u" in str(e.value)


def test_connector_unit_must_be_the_fmus(fmus, tmp_path):
    with pytest.raises(SmsiError) as e:
        configure(read_ssd(ssd(tmp_path / "a", fmus["source"], fmus["gain_m"], y_unit="mm")))
    msg = str(e.value)
    assert "component 'src'" in msg and "connector 'y' is in mm in the SSD but in m in source.fmu" in msg
    # another name for the same unit, defined in ssd:Units, is the same unit
    metre = '\n  <ssd:Units><ssc:Unit name="metre"><ssc:BaseUnit m="1"/></ssc:Unit></ssd:Units>'
    configure(read_ssd(ssd(tmp_path / "b", fmus["source"], fmus["gain_m"], y_unit="metre", ssd_units=metre)))


def test_replace_with_other_units_is_an_error_unless_the_ssd_declares_the_conversion(fmus, tmp_path):
    """The SSD says gain.u is in m; a replacement in mm is refused (nothing is converted at a
    component's boundary). Declared in the SSD (the connector in mm), the connection converts."""
    path = ssd(tmp_path / "a", fmus["source"], fmus["gain_m"], u_unit="m")
    with pytest.raises(SmsiError) as e:
        configure(read_ssd(path), replace={"gain": fmus["gain_mm"]})
    msg = str(e.value)
    assert msg.startswith(f"--replace gain={fmus['gain_mm']}: component 'gain': connector 'u' is in m in the "
                          f"SSD but in mm in gain_mm.fmu"), msg
    assert "declare the conversion in the SSD" in msg and "\n" not in msg
    declared = ssd(tmp_path / "b", fmus["source"], fmus["gain_m"], u_unit="mm")
    system, _ = configure(read_ssd(declared, fmu_paths={"gain": fmus["gain_mm"]}))
    assert system.connections[0].factor == 1000.0


def test_summary_lists_the_conversions(fmus, tmp_path):
    from smsi.orchestrate.run import run

    folder = tmp_path / "s"
    path = ssd(folder, fmus["source"], fmus["gain_mm"], source_binding=ssv_binding(folder, "500", "mm/s", MM_PER_S))
    result = run(path, tmp_path / "out", step=0.1, plots=False, progress=False)
    assert result.summary["unit_conversions"] == ["src.gain: 500.0 mm/s -> 0.5 m/s",
                                                  "connection src.y -> gain.u: m -> mm (x 1000)"]


# ------------------------------------------------------------------------------- the issue's own case


def _length_ssv(path: Path, definitions: str) -> Path:
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {NS} version="1.0" name="length">
  <ssv:Parameters><ssv:Parameter name="plant.length"><ssv:Real value="500" unit="mm"/></ssv:Parameter></ssv:Parameters>
  {definitions}
</ssv:ParameterSet>
""")
    return path


@pytest.mark.slow
def test_plant_length_in_mm_runs_a_half_metre_link_or_fails_naming_both_units(fmu_dir, tmp_path):
    """`plant.length` = 500 mm used to run a 500 m link: now it is 0.5 m, or, with 'mm' undefined, one
    line naming the parameter and both units and exit 2."""
    import json
    import os
    import subprocess

    def smsi(*args):
        return subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", *args], capture_output=True,
                              text=True, env=dict(os.environ, SMSI_FMU_DIR=str(fmu_dir)))

    mm = '<ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssv:Units>'
    out = smsi("run", "smsi", "--parameters", str(_length_ssv(tmp_path / "mm.ssv", mm)), "--stop-time", "0.01",
               "--no-log", "--out", str(tmp_path / "o"))
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["parameters"]["plant.length"] == 0.5
    assert summary["unit_conversions"] == ["plant.length: 500.0 mm -> 0.5 m"]
    out = smsi("run", "smsi", "--parameters", str(_length_ssv(tmp_path / "undefined.ssv", "")), "--stop-time",
               "0.01", "--no-log", "--out", str(tmp_path / "p"))
    assert out.returncode == 2, out.stderr
    line, = out.stderr.splitlines()
    assert line.startswith("smsi: error: ") and "plant.length" in line and "'mm'" in line and " m " in line, line
