"""Read an SSP 1.0 SystemStructureDescription (.ssd) into plain data (``orchestrate.system.System``).

One module per SSP file type (the OMSimulator pattern): this one knows ``.ssd`` XML, ``ssv.py`` knows
parameter sets, ``schema.py`` validates; the master only ever sees the ``System`` produced here.

``read_ssd(path, fmu_dirs)``:

1. validates the file against the SSP 1.0 schema (and inline parameter sets against the SSV schema);
   the first problem, with its line, becomes a ``SystemDescriptionError``;
2. reads the components (``ssd:Component``, type ``application/x-fmu-sharedlibrary``): their connectors
   (kind, and type from ``ssc:Real|Integer|Boolean|String|Enumeration``, an ssc:Enumeration naming an
   enumeration of the SSD's ``ssd:Enumerations``), their FMU (the ``source`` resolved
   relative to the SSD's folder, else looked up by file name in each of ``fmu_dirs`` in order; the FMU
   is never opened), their parameter bindings (inline ``ssd:ParameterValues/ssv:ParameterSet`` or
   ``source="x.ssv"`` relative to the SSD, honouring ``prefix``; system-level bindings name
   ``<component>.<variable>`` and take precedence over component-level ones; later bindings win over
   earlier ones at the same level, as the standard says);
3. reads the connections (with ``ssc:LinearTransformation`` factor/offset) and checks them: both ends
   exist, the start is an output (or a system input), the end an input (or a system output), both ends
   have the same type, no input is driven twice;
4. reads the experiment: ``ssd:DefaultExperiment`` start/stop time, and the step sizes from the
   annotations -- ours (type ``org.smsi.master``) and libcosim/OSP's (type
   ``com.opensimulationplatform``). Ours wins where both give a value; with only OSP's, it is used
   (and the algorithm is then ``jacobi``, which is what libcosim's fixed-step algorithm does).

Their formats: step_annotations.py. Parameter bindings: bindings.py; FMU lookup: fmu_location.py.

Connections to the system's own connectors (no ``startElement``/``endElement``) are represented with
``start_element == ""`` / ``end_element == ""``.

Every error is a one-line ``SystemDescriptionError`` naming the file and the component, connector or
parameter at fault, e.g. ``ssp/pd/SystemStructure.ssd: connection plant.hub_angel ->
controller.hub_angle: component 'plant' has no connector 'hub_angel'``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from lxml import etree

from .bindings import Binding, bind_one, coerce_bound_value, read_binding, record_unit
from .errors import SystemDescriptionError
from .fmu_location import resolve_components, source_path
from .schema import NS_SSC, display_path, parse, validate_tree
from .ssd_xml import PathLike, Reporter, child_elements, local_name, ssc_tag, ssd_tag
from .step_annotations import SMSI_ANNOTATION, read_osp_base_step, read_osp_hint, read_smsi_master
from .system import Component, Connection, Connector, System
from .timegrid import multiple_of
from .units import units_from_element

SSD_FILE_NAME = "SystemStructure.ssd"
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")

_OUT_KINDS = ("output", "inout", "calculatedParameter")   # may start a connection (component side)
_IN_KINDS = ("input", "inout")                            # may end a connection (component side)
_SYS_OUT_KINDS = ("input", "inout", "parameter")          # system connectors that feed the inside
_SYS_IN_KINDS = ("output", "inout")                       # system connectors fed from the inside


# --------------------------------------------------------------------------------------------------
# Loading and validating


def load_tree(path: PathLike) -> etree._ElementTree:
    """Parse and schema-validate an SSD; SystemDescriptionError with the first problem (and its line)."""
    tree, problems = parse(path)
    if tree is None:
        raise SystemDescriptionError(problems[0])
    problems = validate_tree(tree, path)
    if problems:
        more = f" (and {len(problems) - 1} more schema problem{'s' if len(problems) > 2 else ''})" \
            if len(problems) > 1 else ""
        raise SystemDescriptionError(f"{problems[0]}{more}")
    if tree.getroot().tag != ssd_tag("SystemStructureDescription"):
        raise SystemDescriptionError(
            f"{display_path(path)}:{tree.getroot().sourceline}: not an ssd:SystemStructureDescription")
    return tree

# --------------------------------------------------------------------------------------------------
# Connectors


@dataclass
class _ConnInfo:
    connector: Connector
    unit: str | None
    line: int


def _read_connectors(parent: etree._Element, owner: str, rep: Reporter) -> dict[str, _ConnInfo]:
    out: dict[str, _ConnInfo] = {}
    conns = parent.find(ssd_tag("Connectors"))
    for c in [] if conns is None else conns.findall(ssd_tag("Connector")):
        name = c.get("name")
        if name in out:
            raise rep.error(f"{owner}: connector '{name}' is declared twice "
                            f"(lines {out[name].line} and {c.sourceline})")
        typed = [t for t in child_elements(c) if t.tag.startswith(f"{{{NS_SSC}}}")]
        if not typed:
            raise rep.error(f"{owner}: connector '{name}' declares no type "
                            f"(give one of ssc:Real, ssc:Integer, ssc:Boolean, ssc:String, ssc:Enumeration)")
        ctype = local_name(typed[0])
        if ctype not in TYPES:
            raise rep.error(f"{owner}: connector '{name}' has type ssc:{ctype}, which is not supported "
                            f"(only ssc:Real, ssc:Integer, ssc:Boolean, ssc:String, ssc:Enumeration)")
        if ctype == "Enumeration":
            _check_enumeration_reference(typed[0], f"{owner}: connector '{name}'", rep)
        unit = typed[0].get("unit") if ctype == "Real" else None
        out[name] = _ConnInfo(Connector(name, c.get("kind"), ctype, unit), unit, c.sourceline or 0)
    return out


def _check_enumeration_reference(typed: etree._Element, what: str, rep: Reporter) -> None:
    """An ssc:Enumeration connector names an enumeration of the SSD's ssd:Enumerations (SSP 1.0)."""
    wanted = typed.get("name")
    root = typed.getroottree().getroot()
    declared = [e.get("name") for e in root.findall(f"{ssd_tag('Enumerations')}/{ssc_tag('Enumeration')}")]
    if wanted not in declared:
        raise rep.error(f"{what} (line {typed.sourceline}) is ssc:Enumeration '{wanted}', which the SSD's "
                        f"ssd:Enumerations does not declare (declared: {', '.join(declared) or 'none'})")


def reject_system_connectors(system_connectors: Mapping[str, _ConnInfo], system_name: str | None,
                             rep: Reporter) -> None:
    """System-level connectors (``ssd:System/ssd:Connectors``) are refused, for ``smsi validate`` and
    ``smsi run`` alike (both read through here): smsi runs a top-level system, where a system input
    would have no source and a system output no destination."""
    if not system_connectors:
        return
    name, info = next(iter(system_connectors.items()))
    more = f" (and {len(system_connectors) - 1} more)" if len(system_connectors) > 1 else ""
    raise rep.error(f"system '{system_name}': system-level connector '{name}' ({info.connector.kind}, line "
                    f"{info.line}){more} is not supported: smsi runs a top-level system; connect the "
                    f"components to each other and give values with parameter bindings or --set")


# --------------------------------------------------------------------------------------------------
# The reader


@dataclass
class ParsedSSD:
    """Everything read from an SSD, before FMU lookup: what ``read_ssd`` and ``pack`` build on."""
    path: Path
    tree: etree._ElementTree
    system: System                                       # component sources not yet resolved
    sources: dict[str, str] = field(default_factory=dict)            # component -> source attribute
    component_elements: dict[str, etree._Element] = field(default_factory=dict)
    ssv_sources: list[str] = field(default_factory=list)             # ParameterBinding source attrs


def parse_ssd(path: PathLike) -> ParsedSSD:
    """Validate and read an SSD without looking for its FMUs (``Component.source`` is the unresolved
    source path relative to the SSD's folder). Raises SystemDescriptionError."""
    path = Path(path)
    rep = Reporter(path)
    tree = load_tree(path)
    root = tree.getroot()
    ssd_dir = path.parent
    sys_el = root.find(ssd_tag("System"))
    system = System(name=root.get("name") or sys_el.get("name"), source=path,
                    description=sys_el.get("description") or root.get("description") or "")
    parsed = ParsedSSD(path, tree, system)

    system.units = units_from_element(root.find(ssd_tag("Units")), rep.shown)
    system_connectors = _read_connectors(sys_el, f"system '{sys_el.get('name')}'", rep)
    reject_system_connectors(system_connectors, sys_el.get("name"), rep)
    connectors: dict[str, dict[str, _ConnInfo]] = {}
    bindings: dict[str, list[Binding]] = {}
    hints: dict[str, float | None] = {}

    # ---- components
    for el in child_elements(sys_el.find(ssd_tag("Elements"))):
        kind, name = local_name(el), el.get("name")
        if kind == "System":
            raise rep.error(f"element '{name}': nested systems are not supported")
        if kind != "Component":
            raise rep.error(f"element '{name}': ssd:{kind} is not supported")
        if name in system.components:
            raise rep.error(f"component '{name}' is declared twice")
        owner = f"component '{name}'"
        ctype = el.get("type", FMU_MIME_TYPE)
        if ctype != FMU_MIME_TYPE:
            raise rep.error(f"{owner}: type '{ctype}' is not supported (only {FMU_MIME_TYPE})")
        if el.get("implementation", "any") == "ModelExchange":
            raise rep.error(f"{owner}: implementation 'ModelExchange' is not supported (co-simulation FMUs only)")
        source = el.get("source")
        connectors[name] = _read_connectors(el, owner, rep)
        bindings[name] = [read_binding(b, owner, ssd_dir, rep)
                          for pbs in el.findall(ssd_tag("ParameterBindings"))
                          for b in pbs.findall(ssd_tag("ParameterBinding"))]
        hints[name] = read_osp_hint(el, name, rep)
        system.components[name] = Component(
            name=name, source=source_path(source, ssd_dir) or Path(source),
            connectors=[ci.connector for ci in connectors[name].values()])
        parsed.sources[name] = source
        parsed.component_elements[name] = el

    # ---- parameter bindings: component level in order, then system level (which takes precedence)
    for name, blist in bindings.items():
        comp = system.components[name]
        for b in blist:
            if b.source:
                parsed.ssv_sources.append(b.source)
            for p in b.parameters:
                var = b.prefix + p.name
                info = connectors[name].get(var)
                comp.parameters[var] = coerce_bound_value(p.value, p.type, info and info.connector,
                                               f"component '{name}': {b.where}", f"{name}.{var}", rep)
                record_unit(comp, var, p, system, b.where)
    for pbs in sys_el.findall(ssd_tag("ParameterBindings")):
        for bel in pbs.findall(ssd_tag("ParameterBinding")):
            b = read_binding(bel, "system", ssd_dir, rep)
            if b.source:
                parsed.ssv_sources.append(b.source)
            for p in b.parameters:
                bind_one(system, b.prefix + p.name, p.value, p.type, f"system: {b.where}", rep, p)

    # ---- experiment
    exp = root.find(ssd_tag("DefaultExperiment"))
    if exp is not None:
        if exp.get("startTime") is not None:
            system.start_time = float(exp.get("startTime"))
        if exp.get("stopTime") is not None:
            system.stop_time = float(exp.get("stopTime"))
    if not (math.isfinite(system.start_time) and math.isfinite(system.stop_time)):
        raise rep.error("ssd:DefaultExperiment: startTime and stopTime must be finite")
    if system.stop_time <= system.start_time:
        raise rep.error(f"ssd:DefaultExperiment: stopTime {system.stop_time:g} is not after "
                        f"startTime {system.start_time:g}")

    smsi = read_smsi_master(root, rep)
    osp_present, osp_base = read_osp_base_step(root, rep)
    if smsi is not None:
        system.name = smsi.scenario or system.name
        system.algorithm = smsi.algorithm or "gauss-seidel"
        system.step = smsi.base_step if smsi.base_step is not None else osp_base
        for cname in smsi.periods:
            if cname not in system.components:
                raise rep.error(f"annotation {SMSI_ANNOTATION}: component '{cname}' is not in the system "
                                f"(components: {', '.join(system.components)})")
    else:
        system.algorithm = "jacobi" if osp_present else "gauss-seidel"
        system.step = osp_base
    for cname, comp in system.components.items():
        period = smsi.periods.get(cname) if smsi is not None else None
        comp.period = period if period is not None else hints[cname]
        if comp.period is not None and system.step is not None:
            if multiple_of(comp.period, system.step) is None:
                raise rep.error(f"component '{cname}': period {comp.period:g} s is not a whole multiple "
                                f"of the base step {system.step:g} s")

    # ---- connections
    driven: dict[tuple[str, str], tuple[str, int]] = {}
    for c in child_elements(sys_el.find(ssd_tag("Connections"))):
        system.connections.append(_read_connection(c, system, connectors, system_connectors, driven, rep))
    return parsed


def _endpoint(element: str, connector: str) -> str:
    return f"{element}.{connector}" if element else connector


def _read_connection(c: etree._Element, system: System, connectors: dict[str, dict[str, _ConnInfo]],
                     system_connectors: dict[str, _ConnInfo], driven: dict, rep: Reporter) -> Connection:
    se, sc = c.get("startElement") or "", c.get("startConnector")
    ee, ec = c.get("endElement") or "", c.get("endConnector")
    label = f"connection {_endpoint(se, sc)} -> {_endpoint(ee, ec)}"

    def lookup(element: str, connector: str) -> _ConnInfo:
        if not element:
            if connector not in system_connectors:
                raise rep.error(f"{label}: the system has no connector '{connector}'")
            return system_connectors[connector]
        if element not in connectors:
            raise rep.error(f"{label}: no component '{element}' "
                            f"(components: {', '.join(connectors) or 'none'})")
        if connector not in connectors[element]:
            declared = ", ".join(connectors[element]) or "none"
            raise rep.error(f"{label}: component '{element}' has no connector '{connector}' "
                            f"(declared: {declared})")
        return connectors[element][connector]

    start, end = lookup(se, sc), lookup(ee, ec)
    s_ok = start.connector.kind in (_SYS_OUT_KINDS if not se else _OUT_KINDS)
    e_ok = end.connector.kind in (_SYS_IN_KINDS if not ee else _IN_KINDS)
    if not s_ok:
        want = "a system input" if not se else "an output"
        raise rep.error(f"{label}: start {_endpoint(se, sc)} is {_article(start.connector.kind)}, "
                        f"not {want}")
    if not e_ok:
        want = "a system output" if not ee else "an input"
        raise rep.error(f"{label}: end {_endpoint(ee, ec)} is {_article(end.connector.kind)}, not {want}")
    if start.connector.type != end.connector.type:
        raise rep.error(f"{label}: type mismatch: {_endpoint(se, sc)} is {start.connector.type} but "
                        f"{_endpoint(ee, ec)} is {end.connector.type}")
    key = (ee, ec)
    if key in driven:
        other, line = driven[key]
        raise rep.error(f"{label}: input {_endpoint(ee, ec)} is already driven by {other} "
                        f"(line {line}); an input takes one connection")
    driven[key] = (_endpoint(se, sc), c.sourceline or 0)

    factor, offset = 1.0, 0.0
    transforms = [t for t in child_elements(c) if t.tag.startswith(f"{{{NS_SSC}}}")]
    for t in transforms:
        if local_name(t) != "LinearTransformation":
            raise rep.error(f"{label}: ssc:{local_name(t)} is not supported (only ssc:LinearTransformation)")
        if start.connector.type != "Real":
            raise rep.error(f"{label}: ssc:LinearTransformation needs Real connectors, "
                            f"not {start.connector.type}")
        factor = float(t.get("factor", "1.0"))
        offset = float(t.get("offset", "0.0"))
        if not (math.isfinite(factor) and math.isfinite(offset)):
            raise rep.error(f"{label}: ssc:LinearTransformation factor and offset must be finite")
    suppress = c.get("suppressUnitConversion", "false") in ("true", "1")
    # different connector units are converted (or refused) by configure.py, where the FMUs' units are known
    return Connection(se, sc, ee, ec, factor, offset, suppress)


def _article(kind: str) -> str:
    return f"an {kind}" if kind[0] in "aeiou" else f"a {kind}"


def read_ssd(path: PathLike, fmu_dirs: Sequence[PathLike] = (), *,
             fmu_paths: Mapping[str, PathLike] | None = None) -> System:
    """Read, validate and check an SSD; return the plain ``System`` the master runs.

    ``fmu_dirs``: folders searched, in order, for an FMU by file name when a component's source does
    not exist relative to the SSD. ``fmu_paths``: explicit FMU per component name (wins over lookup).
    FMUs are located, never opened. Raises SystemDescriptionError (one line, naming the file and the
    component/connector/parameter at fault).
    """
    parsed = parse_ssd(path)
    return resolve_components(parsed.path, parsed.system, parsed.sources, fmu_dirs, fmu_paths)
