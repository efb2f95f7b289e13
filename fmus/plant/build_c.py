"""Build the C-source plant FMU ``plant_c`` (FMI 2.0 co-simulation).

A drop-in for the Python plant FMU: same variable names, same numbers, much faster.  The C sources live
in ``fmus/plant/c/``; this module

* generates ``defaults.h`` (start values from :data:`fmus.plant.params.DEFAULTS` and a content-derived
  GUID), so recalibrated defaults reach the C FMU at the next build;
* writes ``modelDescription.xml``, taking the value references from the ``ValueReference`` enum in
  ``config.h`` (the single source of truth) and listing the C files in ``<SourceFiles>``;
* optionally compiles ``binaries/linux64/plant_c.so`` with gcc against fmpy's FMI 2 headers;
* zips it all into the ``.fmu``.

Usage: ``python -m smsi.fmus.plant.build_c [OUT.fmu] [--source-only]``.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from smsi.fmus.plant import params as _params

MODEL_IDENTIFIER = "plant_c"
C_DIR = Path(__file__).resolve().parent / "c"
C_SOURCES = ("model.c", "fmi2_layer.c", "linalg.c")          # compiled, listed in <SourceFiles>
C_HEADERS = ("config.h", "fmi2_layer.h", "linalg.h")         # shipped; defaults.h is generated
MODEL_NAMES = ("physical", "rigid-eq20", "printed-eq24")
MAX_MODES = 8
GCC_FLAGS = ["-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror", "-std=c99"]
LOG_CATEGORIES = (
    ("logEvents", "Life-cycle events and model set-up"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors (always reported)"),
)
UNITS = {  # name -> SI base-unit exponents
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}

# Real parameters: (name, unit, description); start values from DEFAULTS
REAL_PARAMETERS = (
    ("length", "m", "Link length L"),
    ("width", "m", "Link width"),
    ("thickness", "m", "Link thickness"),
    ("youngs_modulus", "Pa", "Young's modulus E of the link"),
    ("density", "kg/m3", "Density of the link material"),
    ("hub_inertia", "kg.m2", "Hub (motor and gear) moment of inertia"),
    ("tip_mass", "kg", "Point mass at the link tip"),
    ("motor_gain", None, "Hub torque (N m) per unit of the torque input"),
    ("hub_friction", "N.m.s/rad", "Viscous hub friction"),
    ("theta0", "rad", "Initial hub angle"),
)


def fmi2_include_dir() -> Path:
    """fmpy's shipped FMI 2 headers (fmi2Functions.h, ...)."""
    import fmpy

    d = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise FileNotFoundError(f"fmi2Functions.h not found in {d}")
    return d


def value_references(config_h: Path = C_DIR / "config.h") -> dict[str, int]:
    """Parse ``vr_<name> = <number>`` from the ValueReference enum in config.h."""
    text = config_h.read_text()
    enum = re.search(r"typedef\s+enum\s*\{(.*?)\}\s*ValueReference\s*;", text, re.S)
    if enum is None:
        raise ValueError(f"no ValueReference enum in {config_h}")
    body = re.sub(r"/\*.*?\*/", "", enum.group(1), flags=re.S)
    vrs = {m.group(1): int(m.group(2)) for m in re.finditer(r"\bvr_(\w+)\s*=\s*(\d+)", body)}
    if len(set(vrs.values())) != len(vrs):
        raise ValueError("value references in config.h are not unique")
    return vrs


def _defaults(p=None) -> dict:
    """Start values from PhysicalParams (validated), plus theta0 and model."""
    p = _params.DEFAULTS if p is None else p
    p.validated()
    zetas = [float(z) for z in tuple(p.zetas)[:MAX_MODES]]
    zetas += [0.0] * (MAX_MODES - len(zetas))
    d = {name: float(getattr(p, name, 0.0)) for name, _, _ in REAL_PARAMETERS}
    d["n_modes"] = int(p.n_modes)
    d["zetas"] = zetas
    d["model"] = str(getattr(p, "model", "physical"))
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"default of '{k}' is not finite: {v!r}")
    if d["model"] not in MODEL_NAMES:
        raise ValueError(f"default model {d['model']!r} is not one of {MODEL_NAMES}")
    return d


def _c_double(v: float) -> str:
    r = repr(float(v))  # shortest repr: round-trips exactly through strtod
    return r if any(c in r for c in ".eE") else r + ".0"


def _defaults_body(d: dict) -> str:
    lines = [f"#define PLANT_DEFAULT_{name.upper()} {_c_double(d[name])}" for name, _, _ in REAL_PARAMETERS]
    lines.append(f"#define PLANT_DEFAULT_N_MODES {d['n_modes']}")
    lines.append("#define PLANT_DEFAULT_ZETAS {" + ", ".join(_c_double(z) for z in d["zetas"]) + "}")
    lines.append(f'#define PLANT_DEFAULT_MODEL "{d["model"]}"')
    return "\n".join(lines) + "\n"


def _guid(defaults_body: str) -> str:
    h = hashlib.sha256(defaults_body.encode())
    for name in C_SOURCES + C_HEADERS:
        h.update(name.encode())
        h.update((C_DIR / name).read_bytes())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "smsi:plant_c:" + h.hexdigest())) + "}"


def defaults_h(guid: str, defaults_body: str) -> str:
    return (
        "/* defaults.h -- GENERATED by fmus/plant/build_c.py from smsi.fmus.plant.params.DEFAULTS; do not edit. */\n"
        "#ifndef PLANT_C_DEFAULTS_H\n#define PLANT_C_DEFAULTS_H\n\n"
        f'#define PLANT_DEFAULT_GUID "{guid}"\n\n'
        + defaults_body
        + "\n#endif /* PLANT_C_DEFAULTS_H */\n"
    )


def _variables(d: dict) -> list[dict]:
    """ModelVariables in order: outputs, input, parameters."""
    out = [
        dict(name="hub_angle", type="Real", causality="output", unit="rad", description="Hub angle theta"),
        dict(name="hub_rate", type="Real", causality="output", unit="rad/s", description="Hub angular rate"),
        dict(name="tip_deflection", type="Real", causality="output", unit="m",
             description="Elastic tip deflection: sum of phi_i(L) q_i"),
        dict(name="tip_arc", type="Real", causality="output", unit="m",
             description="Arc traversed by the tip: length * hub_angle + tip_deflection"),
    ]
    for i in range(1, MAX_MODES + 1):
        out.append(dict(name=f"q{i}", type="Real", causality="output", unit="m",
                        description=f"Modal coordinate {i} (0 beyond the model's modes)"))
    for v in out:
        v.update(variability="continuous", initial="calculated")
    out.append(dict(name="torque", type="Real", causality="input", variability="continuous", start=0.0,
                    description="Motor command; hub torque = motor_gain * torque"))
    par = dict(causality="parameter", variability="fixed", initial="exact")
    for name, unit, desc in REAL_PARAMETERS:
        out.append(dict(name=name, type="Real", unit=unit, start=d[name], description=desc, **par))
    out.append(dict(name="n_modes", type="Integer", start=d["n_modes"], min=1, max=MAX_MODES,
                    description="Number of flexible modes of the physical model", **par))
    for i in range(1, MAX_MODES + 1):
        out.append(dict(name=f"zeta{i}", type="Real", start=d["zetas"][i - 1],
                        description=f"Damping ratio of flexible mode {i}", **par))
    out.append(dict(name="model", type="String", start=d["model"],
                    description="Linear model: 'physical' (assumed modes), 'rigid-eq20' (paper eq. 20), "
                                "'printed-eq24' (paper eq. 24 as printed, very likely corrupted)", **par))
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def model_description_xml(guid: str, d: dict) -> str:
    vrs = value_references()
    variables = _variables(d)
    names = [v["name"] for v in variables]
    if set(names) != set(vrs):
        raise ValueError(f"config.h value references {sorted(set(vrs) ^ set(names))} do not match the variables")
    index = {n: i + 1 for i, n in enumerate(names)}

    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": MODEL_IDENTIFIER,
        "guid": guid,
        "description": "Flexible link on a motor hub (assumed modes / paper eqs. 20, 24), exact ZOH stepping; "
                       "C implementation of the smsi plant",
        "generationTool": "smsi fmus/plant/build_c.py",
        "variableNamingConvention": "flat",
        "numberOfEventIndicators": "0",
    })
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "false",
        "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false",
    })
    sf = ET.SubElement(cs, "SourceFiles")
    for name in C_SOURCES:
        ET.SubElement(sf, "File", {"name": name})

    ud = ET.SubElement(root, "UnitDefinitions")
    for uname, exps in UNITS.items():
        u = ET.SubElement(ud, "Unit", {"name": uname})
        ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in exps.items()})

    lc = ET.SubElement(root, "LogCategories")
    for cname, cdesc in LOG_CATEGORIES:
        ET.SubElement(lc, "Category", {"name": cname, "description": cdesc})

    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "2.0", "stepSize": "0.001"})

    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        attrs = {"name": v["name"], "valueReference": str(vrs[v["name"]]), "description": v["description"],
                 "causality": v["causality"], "variability": v["variability"]}
        if "initial" in v:
            attrs["initial"] = v["initial"]
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        if v.get("unit"):
            tattrs["unit"] = v["unit"]
        for k in ("min", "max"):
            if k in v:
                tattrs[k] = _fmt(v[k])
        if "start" in v:
            tattrs["start"] = _fmt(v["start"])
        ET.SubElement(sv, v["type"], tattrs)

    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v["name"] for v in variables if v["causality"] == "output"]
    # no direct feedthrough: the outputs depend on the state only, not on the torque input
    so = ET.SubElement(ms, "Outputs")
    for n in outputs:
        ET.SubElement(so, "Unknown", {"index": str(index[n]), "dependencies": ""})
    # in initialization mode hub_angle = theta0, tip_arc = length * theta0, the rest is 0
    init_deps = {"hub_angle": ["theta0"], "tip_arc": ["length", "theta0"]}
    si = ET.SubElement(ms, "InitialUnknowns")
    for n in outputs:
        deps = sorted(index[k] for k in init_deps.get(n, []))
        ET.SubElement(si, "Unknown", {"index": str(index[n]), "dependencies": " ".join(map(str, deps))})

    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def compile_binary(sources_dir: Path, out_so: Path) -> None:
    """gcc the shared library from a sources/ directory (holding defaults.h)."""
    cmd = (["gcc"] + GCC_FLAGS + ["-I", str(sources_dir), "-I", str(fmi2_include_dir())]
           + [str(sources_dir / n) for n in C_SOURCES] + ["-o", str(out_so), "-lm"])
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling {MODEL_IDENTIFIER} failed:\n{' '.join(cmd)}\n{res.stdout}{res.stderr}")


def build_plant_c(out_path: Path, with_binary: bool = True) -> Path:
    """Build plant_c.fmu at ``out_path`` (a ``.fmu`` file, or a directory to put ``plant_c.fmu`` in).

    Always ships ``sources/`` (listed in <SourceFiles>, rebuildable with ``fmpy compile``); with
    ``with_binary`` also ``binaries/linux64/plant_c.so``.  Returns the path of the FMU.
    """
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".fmu":
        out_path = out_path / f"{MODEL_IDENTIFIER}.fmu"
    out_path.parent.mkdir(parents=True, exist_ok=True)

    d = _defaults()
    body = _defaults_body(d)
    guid = _guid(body)

    with tempfile.TemporaryDirectory(prefix="plant_c_") as tmp:
        stage = Path(tmp) / "fmu"
        src = stage / "sources"
        src.mkdir(parents=True)
        for name in C_SOURCES + C_HEADERS:
            shutil.copy2(C_DIR / name, src / name)
        (src / "defaults.h").write_text(defaults_h(guid, body))
        (stage / "modelDescription.xml").write_text(model_description_xml(guid, d), encoding="utf-8")
        if with_binary:
            bindir = stage / "binaries" / "linux64"
            bindir.mkdir(parents=True)
            compile_binary(src, bindir / f"{MODEL_IDENTIFIER}.so")

        tmp_fmu = Path(tmp) / out_path.name
        with zipfile.ZipFile(tmp_fmu, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(stage.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(stage).as_posix())
        shutil.move(str(tmp_fmu), str(out_path))
    return out_path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=f"{MODEL_IDENTIFIER}.fmu", type=Path)
    ap.add_argument("--source-only", action="store_true", help="do not compile the linux64 binary")
    a = ap.parse_args(argv)
    print(build_plant_c(a.out, with_binary=not a.source_only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
