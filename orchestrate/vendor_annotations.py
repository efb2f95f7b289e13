"""Our VendorAnnotations in an FMU's model description (``<Tool name="smsi">``), read into plain data.

fmpy does not read VendorAnnotations, so this module is the one reader of what
fmus/model_description.py writes there (the schema is in its docstring and in docs/fmu-reference.md,
"Our vendor annotations"):

* ``choices``: for a choice declared as an FMI Integer, its items (name, code, description), so the
  orchestrator takes item names (``--set shaper.type=zvdd``, ``ssv:Enumeration``) as well as codes;
* ``sample_period``: the name of the parameter that is the FMU's sample period (the controller's
  ``sample_time``), which configure.py checks the component's communication period against.

An FMU without our annotations (a third party's) reads as empty annotations; malformed ones are a
SystemDescriptionError naming the FMU.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from smsi.fmus.model_description import SMSI_NS, SMSI_TOOL

from .errors import SystemDescriptionError


@dataclass(frozen=True)
class ChoiceItem:
    name: str
    value: int
    description: str = ""


@dataclass(frozen=True)
class Choice:
    """The items of one choice variable, as the FMU declares them."""
    variable: str
    type: str                       # the item list's name (ControllerMode, ShaperType, ...)
    description: str
    items: tuple[ChoiceItem, ...]


@dataclass(frozen=True)
class Annotations:
    choices: dict[str, Choice] = field(default_factory=dict)     # by variable name
    sample_period: str | None = None


NONE = Annotations()


def _q(tag: str) -> str:
    return f"{{{SMSI_NS}}}{tag}"


def parse(xml: bytes | str, where: str) -> Annotations:
    """Our annotations in the text of a modelDescription.xml (``where`` names it in errors)."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as e:
        raise SystemDescriptionError(f"{where}: modelDescription.xml is not well-formed XML: {e}") from None
    return from_root(root, where)


def from_root(root: ET.Element, where: str) -> Annotations:
    """Our annotations from a model description's root element already parsed (see ``parse``)."""
    tool = next((t for t in root.findall("VendorAnnotations/Tool") if t.get("name") == SMSI_TOOL), None)
    if tool is None:     # FMI 3.0: <Annotations><Annotation type="smsi"> (fmus/model_description3.py)
        tool = next((t for t in root.findall("Annotations/Annotation") if t.get("type") == SMSI_TOOL), None)
    ours = None if tool is None else tool.find(_q("Annotations"))
    if ours is None:
        return NONE
    choices: dict[str, Choice] = {}
    for c in ours.findall(f"{_q('Choices')}/{_q('Choice')}"):
        variable = c.get("variable")
        items = []
        for item in c.findall(_q("Item")):
            try:
                items.append(ChoiceItem(item.get("name") or "", int(item.get("value", "")), item.get("description", "")))
            except ValueError:
                raise SystemDescriptionError(f"{where}: smsi:Choice '{variable}': item {item.get('name')!r} has "
                                             f"no integer value ({item.get('value')!r})") from None
        names = [i.name for i in items]
        codes = [i.value for i in items]
        if not variable or not items or "" in names or len(set(names)) != len(names) or len(set(codes)) != len(codes):
            raise SystemDescriptionError(f"{where}: smsi:Choice {variable!r} needs a variable and items with "
                                         f"unique names and values")
        if variable in choices:
            raise SystemDescriptionError(f"{where}: two smsi:Choice elements for '{variable}'")
        choices[variable] = Choice(variable, c.get("type", ""), c.get("description", ""), tuple(items))
    periods = ours.findall(_q("SamplePeriod"))
    if len(periods) > 1 or (periods and not periods[0].get("parameter")):
        raise SystemDescriptionError(f"{where}: at most one smsi:SamplePeriod, with a parameter")
    return Annotations(choices, periods[0].get("parameter") if periods else None)


def read(path: str | os.PathLike, root: ET.Element | None = None) -> Annotations:
    """Our annotations of an FMU (a .fmu archive or an extracted folder); kept per file version.
    ``root``: its model description's root element, when the caller has parsed it already."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as e:
        raise SystemDescriptionError(f"{path}: cannot read: {e.strerror}") from None
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size, st.st_ctime_ns, st.st_ino)
    found = _READ.get(key)
    if found is None:
        found = from_root(root, path.name) if root is not None else _read(Path(key[0]))
        if len(_READ) >= 64:
            _READ.clear()
        _READ[key] = found
    return found


_READ: dict[tuple, Annotations] = {}


def _read(p: Path) -> Annotations:
    try:
        if p.is_dir():
            xml = (p / "modelDescription.xml").read_bytes()
        else:
            with zipfile.ZipFile(p) as zf:
                xml = zf.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile) as e:
        raise SystemDescriptionError(f"{p}: cannot read modelDescription.xml: {e}") from None
    return parse(xml, p.name)
