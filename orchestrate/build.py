"""Build the FMUs: the four Python FMUs with pythonfmu, and the C-source plant.

Each Python FMU bundles its pure-math modules under a private package name (smsi_<part>_lib), so the
FMU runs exactly the code the orchestrator and the design commands import, and two FMUs can never clash
in one process. pythonfmu's model description lacks InitialUnknowns and output dependencies: we add
them here (the dependency table below), so `fmpy validate` finds no problem and masters know which
outputs have direct feedthrough.
"""
from __future__ import annotations

import contextlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .errors import SmsiError

ROOT = Path(__file__).resolve().parent.parent
FMUS = ROOT / "fmus"
PYTHON_PARTS = ("plant", "controller", "shaper", "command")
ALL_PARTS = PYTHON_PARTS + ("plant_c",)

# Modules of fmus/<part>/ that are design-time only and stay out of the FMU.
_NOT_BUNDLED = {"__init__.py", "build_c.py", "calibrate.py", "report.py"}

# Output -> inputs it depends on directly (feedthrough). Outputs not listed depend on no input.
OUTPUT_DEPENDENCIES = {
    "plant": {},
    "command": {},
    "shaper": {"reference": ["command"]},
    "controller": {"torque": ["reference", "hub_angle", "hub_rate"],
                   "sigma": ["reference", "hub_angle", "hub_rate"]},
}


def _bundle(part: str, dest: Path) -> Path:
    lib = dest / f"smsi_{part}_lib"
    lib.mkdir()
    (lib / "__init__.py").write_text(f'"""Private copy of fmus/{part} bundled into the {part} FMU."""\n')
    shutil.copy2(FMUS / "fmu_support.py", lib / "fmu_support.py")
    for module in sorted((FMUS / part).glob("*.py")):
        if module.name not in _NOT_BUNDLED and not module.name.endswith("_fmu.py"):
            shutil.copy2(module, lib / module.name)
    return lib


# At initialisation some outputs also depend on parameters (the C plant declares the same).
INITIAL_DEPENDENCIES = {
    "plant": {"hub_angle": ["theta0"], "tip_arc": ["length", "theta0"]},
}


def fix_model_structure(fmu: Path, dependencies: dict[str, list[str]],
                        initial_dependencies: dict[str, list[str]] | None = None) -> None:
    """Rewrite ModelStructure with Outputs and InitialUnknowns carrying explicit dependencies."""
    with zipfile.ZipFile(fmu) as zf:
        entries = [(info, zf.read(info.filename)) for info in zf.infolist()]
    md_index = next(i for i, (info, _) in enumerate(entries) if info.filename == "modelDescription.xml")
    root = ET.fromstring(entries[md_index][1])
    variables = root.find("ModelVariables")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(variables)}
    outputs = [sv.get("name") for sv in variables if sv.get("causality") == "output"]
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    initial = {name: dependencies.get(name, []) + (initial_dependencies or {}).get(name, []) for name in outputs}
    for section, table in (("Outputs", dependencies), ("InitialUnknowns", initial)):
        node = ET.SubElement(structure, section)
        for name in outputs:
            deps = " ".join(str(i) for i in sorted(index[d] for d in table.get(name, [])))
            ET.SubElement(node, "Unknown", index=str(index[name]), dependencies=deps)
    ET.indent(root)
    xml = b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for i, (info, data) in enumerate(entries):
            zf.writestr(info.filename, xml if i == md_index else data)
    tmp.replace(fmu)


@contextlib.contextmanager
def _exact_real_start_values():
    """pythonfmu writes Real start values with '%.16g', which can be 1-3 ulp off; write repr instead.

    Only for the duration of our build, so the model description's start values equal the defaults the
    FMU uses internally bit for bit (and equal the C plant's).
    """
    from pythonfmu import variables

    original = variables.Real.to_xml

    def to_xml(self):
        parent = variables.ScalarVariable.to_xml(self)
        attrib = {} if self.start is None else {"start": repr(float(self.start))}
        ET.SubElement(parent, "Real", attrib)
        return parent

    variables.Real.to_xml = to_xml
    try:
        yield
    finally:
        variables.Real.to_xml = original


def build_python_fmu(part: str, out: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = FMUS / part / f"smsi_{part}_fmu.py"
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"smsi_{part}_") as tmp:
        staged = Path(tmp) / script.name
        shutil.copy2(script, staged)
        lib = _bundle(part, Path(tmp))
        with _exact_real_start_values():
            built = FmuBuilder.build_FMU(staged, dest=Path(tmp) / "out", project_files=[lib])
        shutil.move(str(built), out)
    fix_model_structure(out, OUTPUT_DEPENDENCIES[part], INITIAL_DEPENDENCIES.get(part))
    return out


def build_all(out_dir="build/fmus", parts=ALL_PARTS, validate: bool = True) -> dict[str, Path]:
    """Build every FMU into out_dir/<part>.fmu and (by default) check each with fmpy's validator."""
    out_dir = Path(out_dir)
    built = {}
    for part in parts:
        target = out_dir / f"{part}.fmu"
        if part == "plant_c":
            from smsi.fmus.plant.build_c import build_plant_c
            build_plant_c(target)
        elif part in PYTHON_PARTS:
            build_python_fmu(part, target)
        else:
            raise SmsiError(f"unknown FMU {part!r}; known: {', '.join(ALL_PARTS)}")
        if validate:
            problems = validate_fmu(target)
            if problems:
                raise SmsiError(f"{target}: fmpy validate: {problems[0]}")
        built[part] = target
    return built


def validate_fmu(path: Path) -> list[str]:
    """fmpy's problems with an FMU, as strings; an unreadable archive is a problem, not an exception."""
    from fmpy.validation import validate_fmu as _validate
    try:
        return list(_validate(str(path)))
    except (zipfile.BadZipFile, OSError, KeyError) as error:
        return [f"not a readable FMU archive: {error}"]
