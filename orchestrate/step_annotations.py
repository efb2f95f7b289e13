"""The step annotations of an SSD: ours (type ``org.smsi.master``) and libcosim/OSP's (type
``com.opensimulationplatform``); ssd.py's ``parse_ssd`` combines them (ours wins where both give a value;
with only OSP's, it is used and the algorithm is ``jacobi``, which is what libcosim's fixed-step
algorithm does).

Our annotation, in ``ssd:DefaultExperiment/ssd:Annotations`` (the SSD root's ``ssd:Annotations`` is
accepted too)::

    <ssc:Annotation type="org.smsi.master">
      <smsi:Master xmlns:smsi="https://smsi.example/ssp/master" algorithm="gauss-seidel" baseStep="0.001"
                   scenario="pd-zvd">
        <smsi:Component name="controller" period="0.005"/>
      </smsi:Master>
    </ssc:Annotation>

(``scenario``, optional: the name smsi reports the system under, in place of the SSD's name, which
OMSimulator requires to be an identifier: our scenario names have hyphens.)

OSP's (as libcosim's ssp_parser reads it), in ``ssd:DefaultExperiment/ssd:Annotations``::

    <ssc:Annotation type="com.opensimulationplatform">
      <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.001"/></osp:Algorithm>
    </ssc:Annotation>

and per component, in ``ssd:Component/ssd:Annotations``::

    <ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value="0.005"/></ssc:Annotation>

(libcosim turns the hint into a decimation factor floor(hint / baseStepSize), at least 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .ssd_xml import Reporter, child_elements, local_name, ssc_tag, ssd_tag

if TYPE_CHECKING:
    from lxml import etree

SMSI_ANNOTATION = "org.smsi.master"
OSP_ANNOTATION = "com.opensimulationplatform"
NS_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"

ALGORITHMS = ("gauss-seidel", "jacobi")


def _annotations(parent: etree._Element | None, annotation_type: str) -> list[etree._Element]:
    """The ssc:Annotation elements of ``type`` directly under ``parent``'s ssd:Annotations."""
    if parent is None:
        return []
    out = []
    for anns in parent.findall(ssd_tag("Annotations")):
        out += [a for a in anns.findall(ssc_tag("Annotation")) if a.get("type") == annotation_type]
    return out


def _positive(text: str | None, what: str, rep: Reporter) -> float:
    try:
        v = float(text) if text is not None else math.nan
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise rep.error(f"{what} must be a positive number of seconds, got {text!r}")
    return v


@dataclass
class _Master:
    algorithm: str | None = None
    base_step: float | None = None
    periods: dict[str, float] = field(default_factory=dict)
    scenario: str | None = None        # the name smsi reports, where the SSD's must be an identifier


def read_smsi_master(root: etree._Element, rep: Reporter) -> _Master | None:
    found = (_annotations(root.find(ssd_tag("DefaultExperiment")), SMSI_ANNOTATION)
             + _annotations(root, SMSI_ANNOTATION))
    masters = [m for a in found for m in child_elements(a) if local_name(m) == "Master"]
    if not masters:
        return None
    if len(masters) > 1:
        raise rep.error(f"annotation {SMSI_ANNOTATION}: smsi:Master is given {len(masters)} times "
                        f"(lines {', '.join(str(m.sourceline) for m in masters)})")
    m = masters[0]
    out = _Master()
    alg = m.get("algorithm")
    if alg is not None:
        if alg not in ALGORITHMS:
            raise rep.error(f"annotation {SMSI_ANNOTATION}: unknown algorithm '{alg}' "
                            f"(expected one of: {', '.join(ALGORITHMS)})")
        out.algorithm = alg
    if m.get("baseStep") is not None:
        out.base_step = _positive(m.get("baseStep"), f"annotation {SMSI_ANNOTATION}: baseStep", rep)
    out.scenario = (m.get("scenario") or "").strip() or None
    for c in child_elements(m):
        if local_name(c) != "Component":
            raise rep.error(f"annotation {SMSI_ANNOTATION}: unexpected element '{local_name(c)}' "
                            f"(line {c.sourceline}) in smsi:Master")
        name = c.get("name")
        if not name:
            raise rep.error(f"annotation {SMSI_ANNOTATION}: smsi:Component without a name (line {c.sourceline})")
        if name in out.periods:
            raise rep.error(f"annotation {SMSI_ANNOTATION}: component '{name}' is given twice")
        out.periods[name] = _positive(c.get("period"),
                                      f"annotation {SMSI_ANNOTATION}: period of component '{name}'", rep)
    return out


def read_osp_base_step(root: etree._Element, rep: Reporter) -> tuple[bool, float | None]:
    """(OSP annotation present, its FixedStepAlgorithm baseStepSize)."""
    anns = _annotations(root.find(ssd_tag("DefaultExperiment")), OSP_ANNOTATION)
    present = bool(anns)
    base = None
    for a in anns:
        for alg in child_elements(a):
            if local_name(alg) != "Algorithm":
                continue
            for kind in child_elements(alg):
                if local_name(kind) == "FixedStepAlgorithm":
                    base = _positive(kind.get("baseStepSize"),
                                     f"annotation {OSP_ANNOTATION}: FixedStepAlgorithm baseStepSize", rep)
                else:
                    raise rep.error(f"annotation {OSP_ANNOTATION}: algorithm '{local_name(kind)}' "
                                    f"(line {kind.sourceline}) is not supported (only osp:FixedStepAlgorithm)")
    return present, base


def read_osp_hint(component: etree._Element, name: str, rep: Reporter) -> float | None:
    hint = None
    for a in _annotations(component, OSP_ANNOTATION):
        for h in child_elements(a):
            if local_name(h) == "StepSizeHint":
                hint = _positive(h.get("value"), f"component '{name}': OSP StepSizeHint", rep)
    return hint
