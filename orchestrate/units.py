"""Unit algebra for SSP and FMI: definitions, compatibility, and the affine conversions between units.

A unit is defined by the exponents of the SI base units (kg, m, s, A, K, mol, cd, rad) and an affine map
to them, value_SI = factor * value + offset: SSP 1.0's ``ssc:Unit/ssc:BaseUnit`` (in ``ssd:Units`` and
``ssv:Units``) and FMI 2.0's ``UnitDefinitions/Unit/BaseUnit`` say exactly this; an FMI ``DisplayUnit``
(value_display = factor * value_unit + offset) is the same kind of definition, derived from its unit.

Where units meet (the master applies these in configure.py):

* **Parameter values** (.ssv and inline parameter sets, ``--parameters``): the value is in the SSV's
  ``unit`` (else in its connector's unit, which must be the FMU's) and is converted to the unit the FMU
  declares for the variable. ``--set`` and study values are in the FMU's unit.
* **Component boundary**: a connector's unit in the SSD must be the FMU variable's unit (the same name,
  or two definitions that are the same unit); a connector without a unit takes the FMU's. Nothing is
  converted there: a replacement FMU in other units is an error, and the conversion is declared in the
  SSD, on the connections (give the connector the FMU's unit; see next point).
* **Connections** (SSP 1.0 semantics): when start and end connector have different units, the value is
  converted (automatic unit conversion) unless ``suppressUnitConversion="true"``; an
  ``ssc:LinearTransformation`` is applied after that conversion (SSP: "the value of source is already
  converted to the target unit"). A connector without any unit converts nothing.

A unit name is resolved in the definitions of the file that uses it (SSP: "must reference one of the
unit definitions provided in the Units element of the containing file"), then in the other definitions
at hand (the SSD's, the FMU's). Two units with the same name need no definition; otherwise both must be
defined and have the same base-unit exponents, or it is a one-line ``UnitError`` naming both units.
"""
from __future__ import annotations

import math
import weakref
from typing import Iterable, Mapping, Sequence

from smsi.fmus.interface import BASE_UNITS, Unit, unknown_base_units

from .errors import SystemDescriptionError

Affine = tuple[float, float]          # (factor, offset): y = factor * x + offset
IDENTITY: Affine = (1.0, 0.0)


class UnitError(SystemDescriptionError):
    """A unit that is not defined, or two units that cannot be converted into each other."""


UnitTable = Mapping[str, Unit]


def make_unit(name: str, factor: float = 1.0, offset: float = 0.0, where: str = "", **exponents: int) -> Unit:
    """A checked Unit: known base units, integer exponents, a finite non-zero factor, a finite offset."""
    bad = unknown_base_units(exponents)
    if bad:
        raise UnitError(f"{where}unit '{name}': unknown base units {', '.join(bad)}")
    if not (math.isfinite(factor) and factor != 0.0 and math.isfinite(offset)):
        raise UnitError(f"{where}unit '{name}': factor must be finite and non-zero and offset finite "
                        f"(got factor={factor!r}, offset={offset!r})")
    return Unit(name, tuple(int(exponents.get(b, 0)) for b in BASE_UNITS), float(factor), float(offset))


# ---------------------------------------------------------------------------------- reading definitions


def units_from_element(units_element, where: str = "") -> dict[str, Unit]:
    """The ``ssc:Unit`` definitions of an SSP ``Units`` element (``ssd:Units``, ``ssv:Units``), by name.

    The element is expected schema-valid; a unit defined twice, or with a zero factor, is a UnitError
    naming ``where`` (the file) and the line.
    """
    out: dict[str, Unit] = {}
    if units_element is None:
        return out
    for u in units_element:
        if not isinstance(u.tag, str) or not u.tag.endswith("}Unit"):
            continue
        name = u.get("name")
        line = f"{where}:{u.sourceline}: " if where else ""
        if name in out:
            raise UnitError(f"{line}unit '{name}' is defined twice")
        base = next((b for b in u if isinstance(b.tag, str) and b.tag.endswith("}BaseUnit")), None)
        attrs = {} if base is None else dict(base.attrib)
        try:
            factor = float(attrs.pop("factor", 1.0))
            offset = float(attrs.pop("offset", 0.0))
            exps = {k: int(v) for k, v in attrs.items()}
        except ValueError as e:
            raise UnitError(f"{line}unit '{name}': {e}") from None
        out[name] = make_unit(name, factor, offset, line, **exps)
    return out


_MD_UNITS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def units_from_model_description(md) -> dict[str, Unit]:
    """The units an FMU defines (fmpy model description), including its display units, by name.

    A display unit d of unit u (FMI 2.0: value_d = d.factor * value_u + d.offset) is the unit with u's
    exponents and value_SI = (u.factor / d.factor) * value_d + u.offset - u.factor * d.offset / d.factor.
    A unit without a BaseUnit is not defined (it has only a name). Kept per model description (read
    only: every connector check of a run asks again).
    """
    known = _MD_UNITS.get(md)
    if known is not None:
        return known
    out: dict[str, Unit] = {}
    for u in getattr(md, "unitDefinitions", None) or []:
        b = u.baseUnit
        if b is None:
            continue
        where = f"{getattr(md, 'modelName', '')} UnitDefinitions: "
        unit = make_unit(u.name, float(b.factor), float(b.offset), where,
                         **{k: int(getattr(b, k)) for k in BASE_UNITS})
        out.setdefault(u.name, unit)
        for d in u.displayUnits:
            df, do = float(d.factor), float(d.offset)
            if not (math.isfinite(df) and df != 0.0 and math.isfinite(do)):
                raise UnitError(f"{where}display unit '{d.name}' of '{u.name}': factor must be finite and non-zero")
            out.setdefault(d.name, Unit(d.name, unit.exponents, unit.factor / df,
                                        unit.offset - unit.factor * do / df))
    _MD_UNITS[md] = out
    return out


def variable_unit(var) -> str | None:
    """The unit an FMI model variable declares: its own, else its declared type's (None if neither)."""
    unit = getattr(var, "unit", None)
    if not unit and getattr(var, "declaredType", None) is not None:
        unit = var.declaredType.unit
    return unit or None


# ----------------------------------------------------------------------------------------- conversions


def resolve(name: str, tables: Iterable[UnitTable]) -> Unit | None:
    """The first definition of ``name`` in ``tables`` (None if none defines it)."""
    for t in tables:
        if t and name in t:
            return t[name]
    return None


def affine(source: Unit, target: Unit) -> Affine:
    """(factor, offset) taking a value in ``source`` to ``target``; UnitError if they are not compatible."""
    if source.exponents != target.exponents:
        raise UnitError(f"'{source.name}' ({source.dimension()}) and '{target.name}' ({target.dimension()}) "
                        f"are different quantities")
    if source.same_as(target):
        return IDENTITY
    return (source.factor / target.factor, (source.offset - target.offset) / target.factor)


def compose(first: Affine, then: Affine) -> Affine:
    """The affine map 'first, then ``then``'."""
    f1, o1 = first
    f2, o2 = then
    return (f2 * f1, f2 * o1 + o2)


def apply(a: Affine, value: float) -> float:
    return value if a == IDENTITY else a[0] * value + a[1]


def conversion(source: str, source_tables: Sequence[UnitTable], target: str,
               target_tables: Sequence[UnitTable]) -> Affine:
    """The conversion from unit ``source`` to unit ``target``, each resolved in its own tables in order.

    Same name and at most one definition: identity. Otherwise both must be defined and compatible;
    a UnitError says which unit is not defined or why they differ (the caller adds what is converted).
    """
    s, t = resolve(source, source_tables), resolve(target, target_tables)
    if s is not None and t is not None:
        return affine(s, t)
    if source == target:
        return IDENTITY
    missing = [n for n, d in ((source, s), (target, t)) if d is None]
    raise UnitError(f"unit {' and '.join(repr(n) for n in missing)} "
                    f"{'is' if len(missing) == 1 else 'are'} not defined")


def describe(a: Affine) -> str:
    """'x 0.001', 'x 0.0174533 + 0', ... for records of the conversions applied."""
    f, o = a
    return f"x {f:.12g}" + (f" {'+' if o >= 0 else '-'} {abs(o):.12g}" if o else "")


def same_unit(a: str, a_tables: Sequence[UnitTable], b: str, b_tables: Sequence[UnitTable]) -> bool:
    """True if both are defined as the same unit, or (at most one defined) the names are equal."""
    da, db = resolve(a, a_tables), resolve(b, b_tables)
    if da is not None and db is not None:
        return da.same_as(db)
    return a == b


# ------------------------------------------------------------------------------------ where units meet
# The checks and conversions configure.py applies to a System and its FMUs' model descriptions.


def connector_unit_problem(connectors, md, ssd_units: UnitTable, fmu_name: str) -> str | None:
    """The first SSD connector whose unit is not the unit the FMU declares for that variable, or None.

    A connector without a unit, or an FMU variable without one, is no conflict (SSP: the connector then
    has the FMU's unit, or only the SSD's). Used for every component and for each --replace.
    """
    variables = {v.name: v for v in md.modelVariables}
    fmu_defs = units_from_model_description(md)
    for c in connectors:
        v = variables.get(c.name)
        fu = variable_unit(v) if v is not None else None
        if not c.unit or not fu:
            continue
        if not same_unit(c.unit, (ssd_units, fmu_defs), fu, (fmu_defs, ssd_units)):
            return f"connector '{c.name}' is in {c.unit} in the SSD but in {fu} in {fmu_name}"
    return None


def parameter_in_fmu_unit(value: float, given: str, given_tables: Sequence[UnitTable], var, md,
                          connector_unit: str | None, label: str, fmu_name: str) -> tuple[float, str | None]:
    """``value`` (a Real given in unit ``given``) in the unit of the FMU variable ``var``.

    The target is the unit the FMU declares (else the connector's unit in the SSD); with neither, the
    value cannot be placed and it is a UnitError. Returns (value, a record of the conversion or None).
    """
    target = variable_unit(var) or connector_unit
    if not target:
        raise UnitError(f"parameter '{label}' is given in {given} but {fmu_name} declares no unit for it "
                        f"(give the value in the FMU's unit without a unit attribute)")
    fmu_defs = units_from_model_description(md)
    try:
        a = conversion(given, tuple(given_tables) + (fmu_defs,), target, (fmu_defs,) + tuple(given_tables))
    except UnitError as e:
        raise UnitError(f"parameter '{label}': cannot convert {given} to {target} ({fmu_name}): {e}") from None
    if a == IDENTITY:
        return value, None
    out = apply(a, value)
    return out, f"{label}: {value!r} {given} -> {out!r} {target}"


def convert_connections(system, mds) -> None:
    """Apply SSP's automatic unit conversion to every Real connection of ``system`` (in place).

    The unit of each end is its connector's in the SSD, else the FMU variable's; different units are
    converted (resolved in the SSD's ssd:Units, then that FMU's UnitDefinitions) unless the connection
    suppresses unit conversion, and its LinearTransformation is composed after the conversion. Each
    conversion made is appended to ``system.unit_conversions``; unknown or incompatible units are a
    UnitError naming the connection and both units.
    """
    out = []
    for c in system.connections:
        ends = []
        for element, connector in ((c.start_element, c.start_connector), (c.end_element, c.end_connector)):
            md = mds[element]
            var = next((v for v in md.modelVariables if v.name == connector), None)
            decl = next((k for k in system.components[element].connectors if k.name == connector), None)
            unit = (decl.unit if decl is not None else None) or (variable_unit(var) if var is not None else None)
            ends.append((unit, units_from_model_description(md), var))
        (su, sdefs, sv), (eu, edefs, ev) = ends
        real = sv is not None and ev is not None and sv.type == "Real" and ev.type == "Real"
        if not real or c.suppress_unit_conversion or not su or not eu:
            out.append(c)
            continue
        label = f"connection {c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}"
        try:
            a = conversion(su, (system.units, sdefs), eu, (system.units, edefs))
        except UnitError as e:
            raise UnitError(f"{system.source}: {label}: cannot convert {su} to {eu}: {e} (define the units "
                            f"in ssd:Units, or set suppressUnitConversion=\"true\" and give an "
                            f"ssc:LinearTransformation)") from None
        if a == IDENTITY:
            out.append(c)
            continue
        factor, offset = compose(a, (c.factor, c.offset))
        out.append(type(c)(c.start_element, c.start_connector, c.end_element, c.end_connector, factor, offset,
                           c.suppress_unit_conversion))
        system.unit_conversions.append(f"{label}: {su} -> {eu} ({describe(a)})")
    system.connections = out
