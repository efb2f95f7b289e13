"""Validation of SSP 1.0 files (.ssd, .ssv, .ssm, .ssb) against the standard's XML schemas.

The schemas are the normative SSP 1.0 XSDs that fmpy ships (``<fmpy>/ssp/schema/*.xsd``). The kind of
file is recognised from its root element, so a mis-named file is still checked against the right schema.

SSP 1.0 schemas are XML Schema 1.0, which cannot type the ``ssv:ParameterSet`` embedded in an
``ssd:ParameterValues`` element (the XSD declares that content as ``xs:any``). ``validate`` therefore
also checks every inline parameter set against the SSV schema, so an inline binding is held to the
same rules as a ``.ssv`` file.

``validate`` never raises for bad input: it returns a list of one-line problems, each
``<file>:<line>: <message>``; an empty list means the file is valid. Malformed XML is a problem too.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Union

from .errors import SmsiError

if TYPE_CHECKING:
    from lxml import etree

PathLike = Union[str, os.PathLike]

NS_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
NS_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
NS_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS_SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
NS_SSB = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"

PREFIXES = {NS_SSD: "ssd", NS_SSC: "ssc", NS_SSV: "ssv", NS_SSM: "ssm", NS_SSB: "ssb"}

# root element (Clark notation) -> (schema file, what the file is called in messages)
_ROOTS = {
    f"{{{NS_SSD}}}SystemStructureDescription": ("SystemStructureDescription.xsd", "system structure description"),
    f"{{{NS_SSV}}}ParameterSet": ("SystemStructureParameterValues.xsd", "parameter set"),
    f"{{{NS_SSM}}}ParameterMapping": ("SystemStructureParameterMapping.xsd", "parameter mapping"),
    f"{{{NS_SSB}}}SignalDictionary": ("SystemStructureSignalDictionary.xsd", "signal dictionary"),
}
_BY_SUFFIX = {".ssd": "ssd:SystemStructureDescription", ".ssv": "ssv:ParameterSet",
              ".ssm": "ssm:ParameterMapping", ".ssb": "ssb:SignalDictionary"}


def display_path(path: PathLike) -> str:
    """A path as shown in messages: relative to the working directory when it lies below it."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(p)


def schema_dir() -> Path:
    """The folder holding the SSP 1.0 XSDs (fmpy's copy), found without importing fmpy (and numpy)."""
    import importlib.util

    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.origin:  # pragma: no cover - fmpy is a dependency
        raise SmsiError("cannot validate SSP files: the package fmpy (which ships the SSP schemas) is not installed")
    d = Path(spec.origin).resolve().parent / "ssp" / "schema"
    if not (d / "SystemStructureDescription.xsd").is_file():  # pragma: no cover
        raise SmsiError(f"cannot validate SSP files: no SSP schemas in {d}")
    return d


@functools.lru_cache(maxsize=None)
def _schema(file_name: str) -> etree.XMLSchema:
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(schema_dir() / file_name)))


def _short(message: str) -> str:
    """lxml messages name elements in Clark notation; write them with the usual SSP prefixes."""
    for ns, prefix in PREFIXES.items():
        message = message.replace(f"{{{ns}}}", f"{prefix}:")
    return " ".join(message.split())


def parse(path: PathLike) -> tuple[etree._ElementTree | None, list[str]]:
    """Parse an XML file (comments kept, no network, no entity expansion).

    Returns (tree, []) or (None, [problem]) if the file cannot be read or is not well-formed XML.
    """
    from lxml import etree      # here, not at the top: a run of a bundled scenario reads no XML (ssd_memo.py)

    shown = display_path(path)
    parser = etree.XMLParser(remove_blank_text=False, resolve_entities=False, no_network=True,
                             load_dtd=False, huge_tree=False)
    try:
        return etree.parse(str(path), parser), []
    except OSError as e:
        return None, [f"{shown}:0: cannot read file: {e.strerror or e}"]
    except etree.XMLSyntaxError as e:
        line = e.lineno or (e.position[0] if e.position else 0)
        msg = e.msg or str(e)
        # lxml appends "(<file>, line N)" to its message; we already say where.
        msg = msg.split(f", line {line}")[0].rstrip(" (")
        return None, [f"{shown}:{line}: malformed XML: {_short(msg)}"]


def validate_tree(tree: etree._ElementTree, path: PathLike) -> list[str]:
    """Problems of an already parsed SSP file (see ``validate``)."""
    shown = display_path(path)
    root = tree.getroot()
    entry = _ROOTS.get(root.tag)
    if entry is None:
        expected = _BY_SUFFIX.get(Path(path).suffix.lower())
        want = expected or "an SSP 1.0 root element (ssd:SystemStructureDescription, ssv:ParameterSet, ...)"
        return [f"{shown}:{root.sourceline or 0}: root element is {_short(root.tag)!s}, expected {want}"]
    schema = _schema(entry[0])
    problems: list[str] = []
    if not schema.validate(tree):
        problems += [f"{shown}:{e.line}: {_short(e.message)}" for e in schema.error_log]
    if root.tag == f"{{{NS_SSD}}}SystemStructureDescription":
        # Inline parameter sets are xs:any in the 1.0 SSD schema: check them against the SSV schema.
        ssv_schema = _schema("SystemStructureParameterValues.xsd")
        for values in root.iter(f"{{{NS_SSD}}}ParameterValues"):
            children = [c for c in values if isinstance(c.tag, str)]
            for child in children:
                if child.tag != f"{{{NS_SSV}}}ParameterSet":
                    problems.append(f"{shown}:{child.sourceline}: ssd:ParameterValues must hold an "
                                    f"ssv:ParameterSet, found {_short(child.tag)}")
                elif not ssv_schema.validate(child):
                    problems += [f"{shown}:{e.line}: {_short(e.message)}" for e in ssv_schema.error_log]
            if len(children) > 1:
                problems.append(f"{shown}:{values.sourceline}: ssd:ParameterValues holds "
                                f"{len(children)} elements, expected one ssv:ParameterSet")
    return problems


def validate(path: PathLike) -> list[str]:
    """Validate an SSP 1.0 file against its schema; return one-line problems (``file:line: message``).

    The schema is chosen by the root element: ssd:SystemStructureDescription, ssv:ParameterSet,
    ssm:ParameterMapping or ssb:SignalDictionary. Unreadable files and malformed XML are reported as
    problems, never raised.
    """
    tree, problems = parse(path)
    if tree is None:
        return problems
    return validate_tree(tree, path)
