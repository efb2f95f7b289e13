"""The orchestrator's view of an FMU's model description.

The orchestrator's view of a model description (``read_model_description``) is fmpy's data (FMI 2.0 read
the same way without fmpy by fmi2_description, so a native run starts without numpy), with one
addition: a choice is type "Enumeration" with its items in ``declaredType``, whether the FMU declares it
as an FMI Enumeration or, as ours do, as an FMI Integer with its items in our VendorAnnotations
(orchestrate/vendor_annotations.py). So every value check and the run summary take and show item names,
whichever way the FMU declares the choice; the value travels as the item's code (fmi2SetInteger).

FMI 3.0 (fmpy's FMU3Slave, co-simulation without event mode): ``read_model_description`` gives its
variables the orchestrator's type names (Float64 -> "Real", Int32 -> "Integer"; an Enumeration stays
"Enumeration" and travels as fmi3Int64; Boolean as a C bool), so everything above the instance sees one
vocabulary; ``Api`` holds the function names, buffer types and status names of each standard, and
``FmuInstance.api`` the one of its FMU. The plan's direct calls for FMI 3 are plan.py's Node3. The other
FMI 3 types (Float32, Int8..UInt64, Binary, Clock) cannot be connected, logged or set: an error names the
"""
from __future__ import annotations

import weakref
from pathlib import Path
from typing import Any, Iterable

from . import fmi2_description
from .fmi2_description import Item, SimpleType
from .errors import SystemDescriptionError, one_line
from .system import Connector

# (path, size, mtime, ctime, inode) -> model description: a run reads each FMU's once, not once per
# step of with_native, configure and apply_replacements (the descriptions are never changed after reading)
_MD_MEMO: dict[tuple, Any] = {}

# FMI 3.0 variable types -> the orchestrator's (read_model_description), and what each travels as
_FMI3_TYPE_NAMES = {"Float64": "Real", "Int32": "Integer"}
# model description -> the names of its choices declared as FMI Integers with our annotations
INTEGER_CHOICES: "weakref.WeakKeyDictionary[Any, frozenset]" = weakref.WeakKeyDictionary()


def type_name(var) -> str:
    """SSP connector type of a model variable: its FMI type, Enumeration included (SSP 1.0 has
    ssc:Enumeration); the value itself travels as an Integer (fmi2Get/SetInteger)."""
    return var.type


def enumeration_items(var) -> list[tuple[str, int]]:
    """(name, code) of each item of an Enumeration variable's declared type."""
    declared = getattr(var, "declaredType", None)
    return [(item.name, int(item.value)) for item in (declared.items if declared is not None else [])]


def read_model_description(path: Path, what: str):
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        st = None
    if st is None or not path.is_file():
        raise SystemDescriptionError(f"{what}: FMU file not found: {path}")
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino)
    md = _MD_MEMO.get(key)
    if md is None:
        md = _read_model_description(path, what)
        if len(_MD_MEMO) >= 256:
            _MD_MEMO.clear()
        _MD_MEMO[key] = md
    return md


def _read_model_description(path: Path, what: str):
    """FMI 2.0: fmi2_description (the standard library: no fmpy, numpy, lxml); FMI 1.0 and 3.0: fmpy's."""
    try:
        root = fmi2_description.read_root(path)
        if fmi2_description.fmi_version(root) == "2.0":
            md = fmi2_description.from_root(root)
        else:
            import fmpy
            md = fmpy.read_model_description(str(path), validate=False)
    except Exception as e:  # both raise plain Exceptions for broken archives and XML
        raise SystemDescriptionError(f"{what}: cannot read {path}: {one_line(str(e))}") from None
    if not md.fmiVersion or not md.fmiVersion.startswith(("2.", "3.")):
        raise SystemDescriptionError(f"{what}: {path} is FMI {md.fmiVersion}, only FMI 2.0 and 3.0 are supported")
    if md.coSimulation is None:
        raise SystemDescriptionError(f"{what}: {path} has no co-simulation interface")
    if md.fmiVersion.startswith("3."):
        for v in md.modelVariables:
            v.type = _FMI3_TYPE_NAMES.get(v.type, v.type)
            if v.type == "Enumeration" and v.declaredType is not None and v.declaredType.type != "Enumeration":
                v.declaredType.type = "Enumeration"
    _declare_choices(md, path, what, root)
    return md


def _declare_choices(md, path: Path, what: str, root) -> None:
    """Give every choice the FMU declares as an Integer with items (our VendorAnnotations) the
    orchestrator's type of a choice: "Enumeration", its items in declaredType (see the module docstring).
    ``root``: the model description's root element, parsed once for both."""
    from . import vendor_annotations

    choices = vendor_annotations.read(path, root).choices
    INTEGER_CHOICES[md] = frozenset(choices)   # these travel as Integer (FMI 3: Int32), not as Int64
    variables = {v.name: v for v in md.modelVariables}
    for name, choice in choices.items():
        v = variables.get(name)
        if v is None or v.type != "Integer":
            raise SystemDescriptionError(f"{what}: {path.name}: smsi:Choice names '{name}', which is not an "
                                         f"Integer variable of the FMU")
        v.type = "Enumeration"
        v.declaredType = SimpleType(name=choice.type, description=choice.description, type="Enumeration",
                                    items=[Item(name=i.name, value=str(i.value), description=i.description)
                                           for i in choice.items])


def connector_mismatch(connectors: Iterable[Connector], md, fmu_name: str) -> str | None:
    """The first connector declared for a component that the FMU does not provide as declared, or None.

    An Enumeration variable may be declared ssc:Enumeration or ssc:Integer (its code): libcosim, for one,
    refuses ssc:Enumeration."""
    variables = {v.name: v for v in md.modelVariables}
    for c in connectors:
        v = variables.get(c.name)
        if v is None:
            return f"connector '{c.name}' ({c.kind} {c.type}) is not a variable of {fmu_name}"
        if v.causality != c.kind:
            return f"connector '{c.name}' is {c.kind} in the SSD but {v.causality} in {fmu_name}"
        if type_name(v) != c.type and not (type_name(v) == "Enumeration" and c.type == "Integer"):
            return f"connector '{c.name}' is {c.type} in the SSD but {type_name(v)} in {fmu_name}"
    return None

