"""Figures of merit of one slew, from the logged arrays ({'time': ..., 'plant.hub_angle': ..., ...}).

hub_final          hub angle at the last communication point (rad).
hub_overshoot      how far the hub goes past the final command, as a FRACTION of the final command
                   (0.05 = 5 %; 0 if it never passes it): max(sign * (hub - cmd_final)) / |cmd_final|,
                   sign = the command's direction. If the final command is 0 the overshoot is reported
                   in rad instead (max |hub|), since a fraction of zero is meaningless.
settling_time      time from the start of the run after which the hub stays within 2 % of the final
                   command (|hub - cmd_final| <= 0.02 |cmd_final|) until the end of the run (s);
                   None if the last sample is still outside the band. The band is 2 % of the final
                   command (not of the hub's final value) because the command is what the slew aims at.
tip_peak           max |plant.tip_deflection| over the whole run (the plant's unit, m).
tip_residual_peak  max |tip deflection| over the final half of the run, t >= (start + stop) / 2: the
                   residual vibration the shaper is meant to remove (the paper's tenfold claim).
torque_min/max     extremes of the control input (controller.torque, the controller's unit).
torque_asymmetry   |max + min| / (max - min): 0 when the torque swings as far positive as negative
                   (the paper's "symmetric about zero" claim for the shaped input, Fig. 11), 1 when it
                   is one-sided (min = 0 or max = 0), above 1 when it never changes sign. A constant
                   torque gives 0 if it is 0, else 1.

The final command is the last value of the command signal (command.command, else the shaper's
reference, else any output named command/reference); without one the hub's own final value stands in.
Column names are found by exact name, else by a unique column ending in '.<variable>'.

The two-link arm (a system whose outputs include hub_angle1 and hub_angle2, the arm plant's connector
names; fmus/arm) gets the same figures per joint i = 1, 2, each named with the joint's number:
hub_final<i>, command_final<i>, hub_overshoot<i>, settling_time<i> (joint i's hub angle against its
own final command, the same 2 % band), tip_peak<i>, tip_residual_peak<i> (link i's tip deflection,
tip_deflection<i>, over the same final half of the run), torque_min<i>, torque_max<i>,
torque_asymmetry<i> (the controller's torque<i>); joint i's command is command<i>.command, else
shaper<i>.reference, else a unique output named reference<i>. And, with tip_x and tip_y:
tip_path_error     distance in the plane from the end effector at the last communication point
                   (tip_x, tip_y: deflections included) to where the rigid arm's tip is at the final
                   commands, L1 (cos r1, sin r1) + L2 (cos(r1 + r2), sin(r1 + r2)) (m): how far from
                   the target pose the slew ends, hub error and residual deflection together. L1, L2 are
                   the run's <plant>.length1 / length2 parameters when given, else the arm's defaults
                   (fmus/arm/params.py).

METRIC_UNITS / metric_units(): each metric's unit, read from the unit of the column it comes from
(summary.json "units") where it has one; summary.json writes them as "metric_units".

The columns may be numpy arrays or any sequences of floats (a run without results files keeps them as
stdlib arrays and never imports numpy): the metrics are min / max / compare passes of the standard
library over the values as lists, with numpy's results bit for bit (subtracting one number from every
value keeps their order, so max(y - c) is max(y) - c exactly; a NaN gives NaN, as numpy's max does).
"""
from __future__ import annotations

import bisect
import math
from typing import Mapping, Sequence

HUB = ("plant.hub_angle", "hub_angle")
TIP = ("plant.tip_deflection", "tip_deflection")
TORQUE = ("controller.torque", "torque")
COMMAND = ("command.command", "shaper.command", "shaper.reference", "command", "reference")
SETTLING_BAND = 0.02
JOINTS = (1, 2)


def joint_columns(i: int) -> dict[str, tuple[str, ...]]:
    """The candidate column names of the arm's joint i, by role (find_column order)."""
    return {"hub": (f"plant.hub_angle{i}", f"hub_angle{i}"),
            "tip": (f"plant.tip_deflection{i}", f"tip_deflection{i}"),
            "torque": (f"controller.torque{i}", f"torque{i}"),
            "command": (f"command{i}.command", f"shaper{i}.command", f"shaper{i}.reference", f"reference{i}")}


TIP_X = ("plant.tip_x", "tip_x")
TIP_Y = ("plant.tip_y", "tip_y")


def is_arm(data: Mapping[str, object] | set[str]) -> bool:
    """True when a run has both joints' hub angles (the arm plant's connectors): its column names, or
    the names a system's connectors give them ("component.connector")."""
    return all(find_column(data, joint_columns(i)["hub"]) for i in JOINTS)


def find_column(data: Mapping[str, Sequence[float]], candidates: Sequence[str]) -> str | None:
    for c in candidates:
        if c in data:
            return c
    for c in candidates:
        if "." in c:
            continue
        hits = [k for k in data if k.endswith("." + c)]
        if len(hits) == 1:
            return hits[0]
    return None


def _f(x) -> float:
    return float(x)


def _values(x) -> list[float]:
    """A column as a list of floats (numpy arrays and stdlib arrays convert at C speed)."""
    return x.tolist() if hasattr(x, "tolist") else [float(v) for v in x]


def _has_nan(xs: list[float]) -> bool:
    s = sum(xs)                         # finite: no NaN (nor inf) among them, at C speed
    return not math.isfinite(s) and any(v != v for v in xs)


def _max(xs: list[float]) -> float:
    return math.nan if _has_nan(xs) else max(xs)


def _min(xs: list[float]) -> float:
    return math.nan if _has_nan(xs) else min(xs)


def settling_time(time, y, target: float, band: float = SETTLING_BAND) -> float | None:
    time, y = _values(time), _values(y)
    tol = band * abs(target) if target != 0 else band
    last = next((i for i in range(len(y) - 1, -1, -1) if abs(y[i] - target) > tol), None)
    if last == len(y) - 1:
        return None
    t_settle = time[0] if last is None else time[last + 1]
    return float(t_settle - time[0])


def overshoot(y, target: float) -> float:
    y = _values(y)
    if target == 0:
        return float(max(_max(y), -_min(y)))
    peak = _max(y) - target if target > 0 else target - _min(y)     # max(sign * (y - target)), exactly
    return float(max(0.0, peak) / abs(target)) if peak == peak else math.nan


def asymmetry(u_min: float, u_max: float) -> float:
    span = u_max - u_min
    if span == 0:
        return 0.0 if u_max == 0 else 1.0
    return abs(u_max + u_min) / span


def compute_metrics(data: Mapping[str, Sequence[float]], *, hub: str | None = None, tip: str | None = None,
                    torque: str | None = None, command: str | None = None,
                    parameters: Mapping[str, object] | None = None) -> dict:
    """The metrics above for whatever of hub / tip / torque columns the data has (others omitted);
    the arm's per joint when it has hub_angle1 and hub_angle2. parameters: the run's
    'component.variable' values (the arm's link lengths for tip_path_error)."""
    t = _values(data["time"])
    out: dict = {}
    if len(t) == 0:
        return out
    out.update(_slew_metrics(data, t, hub or find_column(data, HUB), tip or find_column(data, TIP),
                             torque or find_column(data, TORQUE), command or find_column(data, COMMAND)))
    if is_arm(data):
        for i in JOINTS:
            c = joint_columns(i)
            joint = _slew_metrics(data, t, find_column(data, c["hub"]), find_column(data, c["tip"]),
                                  find_column(data, c["torque"]), find_column(data, c["command"]))
            out.update({f"{k}{i}": v for k, v in joint.items()})
        out.update(_tip_path_metrics(data, out, parameters or {}))
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in out.items()}


def _tip_path_metrics(data, joint_metrics: dict, parameters: Mapping[str, object]) -> dict:
    x, y = find_column(data, TIP_X), find_column(data, TIP_Y)
    if not (x and y and "command_final1" in joint_metrics and "command_final2" in joint_metrics):
        return {}
    L1, L2 = arm_lengths(parameters, x.rpartition(".")[0])
    r1, r2 = joint_metrics["command_final1"], joint_metrics["command_final2"]
    tx = L1 * math.cos(r1) + L2 * math.cos(r1 + r2)
    ty = L1 * math.sin(r1) + L2 * math.sin(r1 + r2)
    return {"tip_path_error": _f(math.hypot(float(data[x][-1]) - tx, float(data[y][-1]) - ty))}


def arm_lengths(parameters: Mapping[str, object], plant: str = "plant") -> tuple[float, float]:
    """(length1, length2) of the arm plant component `plant`: the run's parameters, else the defaults."""
    out = []
    for i in JOINTS:
        value = parameters.get(f"{plant}.length{i}" if plant else f"length{i}")
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            from smsi.fmus.arm.params import DEFAULTS
            value = getattr(DEFAULTS, f"length{i}")
        out.append(float(value))
    return out[0], out[1]


def summary_column_names(names) -> set[str]:
    """The columns compute_metrics reads of a table with these column names (for a run that keeps
    only those in memory: run.summary_columns)."""
    present = dict.fromkeys(names)
    groups = [HUB, TIP, TORQUE, COMMAND, TIP_X, TIP_Y] + [g for i in JOINTS for g in joint_columns(i).values()]
    return {find_column(present, g) for g in groups} - {None}


#: unit of each metric: a fixed unit, or ("column", role) for the unit of the column it comes from
_UNIT_OF = {"hub_final": "hub", "command_final": "command", "settling_time": "s", "tip_peak": "tip",
            "tip_residual_peak": "tip", "torque_min": "torque", "torque_max": "torque",
            "torque_asymmetry": "1", "tip_path_error": "tip_x", "hub_overshoot": "overshoot"}


def metric_units(metrics: Mapping[str, object], data_names, units: Mapping[str, str]) -> dict[str, str]:
    """metric name -> unit (summary.json "metric_units"): from the unit of the column the metric is
    computed from (the run's "units"), else fixed ("s", "1"); hub_overshoot is a fraction ("1"), or in
    the hub's unit when the final command is 0 (see above); a metric whose column has no unit is left out."""
    present = dict.fromkeys(data_names)
    roles = {"": {"hub": HUB, "tip": TIP, "torque": TORQUE, "command": COMMAND}}
    roles.update({str(i): joint_columns(i) for i in JOINTS})
    out = {}
    for name, value in metrics.items():
        base, joint = name, ""
        if name[-1:] in ("1", "2") and name[:-1] in _UNIT_OF:
            base, joint = name[:-1], name[-1]
        kind = _UNIT_OF.get(base)
        if kind == "overshoot":                          # a fraction, or in the hub's unit (see above)
            kind = "hub" if metrics.get(f"command_final{joint}") == 0 else "1"
        if kind is None:
            continue
        if kind in ("s", "1"):
            out[name] = kind
            continue
        group = TIP_X if kind == "tip_x" else roles[joint].get(kind)
        column = find_column(present, group) if group else None
        if kind == "command" and column is None:         # the hub's own final value stood in
            column = find_column(present, roles[joint]["hub"])
        unit = units.get(column) if column else None
        if unit is not None:
            out[name] = unit
    return out


def _slew_metrics(data, t: list[float], hub: str | None, tip: str | None, torque: str | None,
                  command: str | None) -> dict:
    """The single link's figures from the given columns (None: that group left out); t: the times as a list."""
    out: dict = {}
    if hub:
        y = _values(data[hub])
        target = float(_values(data[command])[-1]) if command else float(y[-1])
        out["hub_final"] = float(y[-1])
        out["command_final"] = target
        out["hub_overshoot"] = overshoot(y, target)
        out["settling_time"] = settling_time(t, y, target)
    if tip:
        w = _values(data[tip])
        peak, low = _max(w), _min(w)
        out["tip_peak"] = float(max(peak, -low)) if peak == peak else math.nan      # max |w|
        half = 0.5 * (t[0] + t[-1])
        second = w[bisect.bisect_left(t, half):]          # t >= half (the times ascend)
        out["tip_residual_peak"] = float(max(_max(second), -_min(second))) if second else math.nan
    if torque:
        u = _values(data[torque])
        out["torque_min"] = float(_min(u))
        out["torque_max"] = float(_max(u))
        out["torque_asymmetry"] = asymmetry(out["torque_min"], out["torque_max"])
    return out
