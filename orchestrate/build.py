"""Build the FMUs: the Python set with pythonfmu (plant, controller, shaper, command, hil) and the native set
(their C twins, fmus/c_fmu.py NATIVE_PARTS: plant_c, controller_c, shaper_c, command_c) with gcc.

Each Python FMU bundles its part's pure-math modules and interface declaration under a private package
name (smsi_<part>_lib, laid out as fmus/: fmu_support.py and interface.py beside <part>/), so the FMU
runs exactly the code the orchestrator and the design commands import, relative imports work the same
in both places, and two FMUs can never clash in one process.

The model description is the part's declaration (fmus/<part>/interface.py), not what pythonfmu writes:
after checking that the FMU registered exactly the declared variables (names, value references,
causality, variability, base type, start values), the build replaces ModelVariables, ModelStructure,
TypeDefinitions, UnitDefinitions, the DefaultExperiment and VendorAnnotations with the sections
generated from the declaration (fmus/model_description.py), the same generator the C FMUs use. A choice
is registered as an Integer (its item code) and declared as fmus/model_description.py CHOICES_AS says:
an FMI Integer with its items in our VendorAnnotations (as built) or an FMI Enumeration.
"""
from __future__ import annotations

import contextlib
import importlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .errors import SmsiError

ROOT = Path(__file__).resolve().parent.parent
FMUS = ROOT / "fmus"
PYTHON_PARTS = ("plant", "controller", "shaper", "command", "hil")
# The native set: the C twins of fmus/c_fmu.py NATIVE_PARTS (one line there per twin), built by gcc.
from smsi.fmus.c_fmu import NATIVE_PARTS  # noqa: E402  (stdlib only: cheap to import)
C_PARTS = tuple(NATIVE_PARTS)
ALL_PARTS = PYTHON_PARTS + C_PARTS

# Modules of fmus/<part>/ that are design-time only and stay out of the FMU.
_NOT_BUNDLED = {"__init__.py", "build_c.py", "calibrate.py", "report.py"}
# Modules of fmus/ itself that every Python FMU bundles (stdlib and pythonfmu only).
_SHARED = ("fmu_support.py", "interface.py")


def interface_of(part: str):
    """The interface declaration of a part (fmus/<part>/interface.py INTERFACE)."""
    return importlib.import_module(f"smsi.fmus.{part}.interface").INTERFACE


def _bundle(part: str, dest: Path) -> Path:
    lib = dest / f"smsi_{part}_lib"
    sub = lib / part
    sub.mkdir(parents=True)
    (lib / "__init__.py").write_text(f'"""Private copy of fmus/ bundled into the {part} FMU."""\n')
    (sub / "__init__.py").write_text(f'"""Private copy of fmus/{part} bundled into the {part} FMU."""\n')
    for name in _SHARED:
        shutil.copy2(FMUS / name, lib / name)
    for module in sorted((FMUS / part).glob("*.py")):
        if module.name not in _NOT_BUNDLED and not module.name.endswith("_fmu.py"):
            shutil.copy2(module, sub / module.name)
    return lib


def _rewrite_model_description(fmu: Path, edit) -> None:
    """Apply edit(root) to the modelDescription.xml inside an FMU archive, in place."""
    with zipfile.ZipFile(fmu) as zf:
        entries = [(info, zf.read(info.filename)) for info in zf.infolist()]
    md_index = next(i for i, (info, _) in enumerate(entries) if info.filename == "modelDescription.xml")
    root = ET.fromstring(entries[md_index][1])
    edit(root)
    from smsi.fmus.model_description import to_xml_text
    xml = to_xml_text(root).encode("utf-8")
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for i, (info, data) in enumerate(entries):
            zf.writestr(info.filename, xml if i == md_index else data)
    tmp.replace(fmu)


def declare_interface(fmu: Path, interface) -> None:
    """Check that a pythonfmu FMU registered the declared variables, then write the declaration's
    model-description sections into it. SmsiError naming the FMU and the variables that differ."""
    from smsi.fmus.model_description import apply_interface, check_registered

    def edit(root):
        problems = check_registered(root, interface)
        if problems:
            raise SmsiError(f"{fmu.name}: the FMU does not register what fmus/{interface.part}/interface.py "
                            f"declares: {'; '.join(problems)}")
        if root.get("modelName") != interface.model_identifier:
            raise SmsiError(f"{fmu.name}: model {root.get('modelName')!r} is not the declared "
                            f"{interface.model_identifier!r}")
        root.set("description", interface.description)
        apply_interface(root, interface)
    _rewrite_model_description(fmu, edit)


@contextlib.contextmanager
def _exact_real_start_values():
    """pythonfmu writes Real start values with '%.16g', which can be 1-3 ulp off; write repr instead,
    only for the duration of our build, so declare_interface can compare them with the declared starts
    exactly (the FMU's internal defaults are the declared starts bit for bit)."""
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
    declare_interface(out, interface_of(part))
    return out


FMI_VERSIONS = (2, 3)
#: The FMI 3.0 set (the native parts only: pythonfmu 0.7 writes FMI 2.0) lives in this subfolder of an FMU
#: folder, under the same names and model identifiers as the FMI 2.0 set (fmu_store.set_dir).
FMI3_SUBDIR = "fmi3"


def check_fmi(fmi, parts=C_PARTS) -> int:
    """The FMI version ``fmi`` (2 or 3) as an int; SmsiError for another, or for FMI 3 with a Python part."""
    if fmi not in FMI_VERSIONS and str(fmi) not in map(str, FMI_VERSIONS):
        raise SmsiError(f"--fmi {fmi}: unknown FMI version; known: {', '.join(map(str, FMI_VERSIONS))}")
    fmi = int(fmi)
    python = [p for p in parts if p not in NATIVE_PARTS]
    if fmi == 3 and python:
        raise SmsiError(f"FMI 3.0 is built for the native set only ({', '.join(C_PARTS)}): {', '.join(python)} "
                        f"is a Python FMU, and pythonfmu writes FMI 2.0")
    return fmi


def build_all(out_dir, parts=ALL_PARTS, validate: bool = True, fmi: int = 2) -> dict[str, Path]:
    """Build every FMU into out_dir/<part>.fmu and (by default) check each with fmpy's validator.
    ``fmi``: 2, or 3 for the native parts (as FMI 3.0 co-simulation FMUs, same names)."""
    out_dir = Path(out_dir)
    fmi = check_fmi(fmi, parts)
    built = {}
    for part in parts:
        target = out_dir / f"{part}.fmu"
        if part in NATIVE_PARTS:
            from smsi.fmus.c_fmu import build_native
            build_native(part, target, fmi=fmi)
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
