"""`smsi build | pack | scenarios | validate`: FMUs and system descriptions."""
from __future__ import annotations

from pathlib import Path

from .errors import SmsiError


def add_build_parser(sub) -> None:
    p = sub.add_parser("build", help="build the FMUs into build/fmus (plant, plant_c, controller, shaper, command)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default build/fmus)")
    p.add_argument("--part", action="append", help="build only this FMU (repeatable)")
    p.add_argument("--no-validate", action="store_true", help="skip fmpy validate")
    p.set_defaults(handler=_build)


def add_pack_parser(sub) -> None:
    p = sub.add_parser("pack", help="write a self-contained .ssp archive (SSD + FMUs) of a scenario")
    p.add_argument("system", help="scenario name, .ssd file or folder")
    p.add_argument("--out", type=Path, required=True, help="the .ssp file to write")
    p.set_defaults(handler=_pack)


def add_scenarios_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list the bundled systems (the paper's experiments)")
    p.set_defaults(handler=_scenarios)


def add_validate_parser(sub) -> None:
    p = sub.add_parser("validate", help="check an FMU, an .ssd or an .ssp and list every problem")
    p.add_argument("path", type=Path)
    p.set_defaults(handler=_validate)


def _build(args) -> int:
    from .build import ALL_PARTS, build_all
    from .fmu_store import fmu_dir

    out = args.out or fmu_dir()
    parts = tuple(args.part) if args.part else ALL_PARTS
    for part in parts:
        if part not in ALL_PARTS:
            raise SmsiError(f"--part {part!r}: unknown FMU; known: {', '.join(ALL_PARTS)}")
    for part, path in build_all(out, parts=parts, validate=not args.no_validate).items():
        print(f"{part:<11} {path}")
    return 0


def _pack(args) -> int:
    from .fmu_store import load_system
    from .ssp_archive import pack

    system = load_system(args.system)
    out = pack(system.source, {c.name: c.source for c in system.components.values()}, args.out)
    print(out)
    return 0


def _scenarios(args) -> int:
    from .scenarios import list_scenarios

    for name, description, _path in list_scenarios():
        print(f"{name:<14} {description}")
    return 0


def validate_path(path: Path) -> list[str]:
    """Every problem found in an FMU, or in an SSD/.ssp (schema, references, and each FMU it names)."""
    import tempfile
    from .build import validate_fmu

    if not path.exists():
        return [f"{path}: no such file or folder"]
    if path.suffix == ".fmu":
        return [f"{path}: {p}" for p in validate_fmu(path)]
    if path.suffix == ".ssp":
        from .ssp_archive import open_ssp
        with tempfile.TemporaryDirectory(prefix="smsi_validate_") as tmp:
            try:
                ssd = open_ssp(path, Path(tmp))
            except SmsiError as error:
                return [str(error)]
            return validate_path(ssd)
    from fmpy import read_model_description
    from .fmu_instance import connector_mismatch
    from .fmu_store import search_dirs
    from .schema import validate
    from .ssd import read_ssd

    ssd = path / "SystemStructure.ssd" if path.is_dir() else path
    problems = validate(ssd)
    if problems:
        return problems
    try:
        system = read_ssd(ssd, search_dirs())
    except SmsiError as error:
        return [str(error)]
    for component in system.components.values():
        fmu_problems = validate_fmu(component.source)
        problems += [f"{ssd}: component '{component.name}' ({component.source}): {p}" for p in fmu_problems]
        if not fmu_problems:
            mismatch = connector_mismatch(component.connectors, read_model_description(str(component.source)),
                                          component.source.name)
            if mismatch:
                problems.append(f"{ssd}: component '{component.name}': {mismatch}")
    return problems


def _validate(args) -> int:
    problems = validate_path(args.path)
    for problem in problems:
        print(problem)
    if problems:
        print(f"{len(problems)} problem(s)")
        return 1
    print(f"{args.path}: no problems")
    return 0
