"""The two-link arm's paper-style panels: per joint (a column each) the hub angle with its reference,
the tip deflection, the control input and the sliding variable, and the tip path in the plane.

plots.plot_run and plots.compare call these when the run has the arm's signals (hub_angle1 and
hub_angle2: `is_arm`), so `smsi run arm-smsi` writes panels.png and `smsi compare runs/arm-sm
runs/arm-smsi` overlays them; the single link's panels are plots.py's.

    joint i column    (a) hub angle i, deg (hub_angle<i>; the shaped reference dashed: shaper<i>.reference,
                          else the command); hub angle 2 is relative to link 1's tip tangent
                      (b) tip deflection of link i, mm (tip_deflection<i> x 1000)
                      (c) control input i (controller torque<i>, the controller's unit)
                      (d) sliding variable sigma<i> (controller.sigma<i>, rad/s), 0 on the surface
    right column      the end effector's path (tip_x, tip_y, m, deflections included), with the rigid
                      arm drawn at the start and the end pose (hub angles at the first and the last
                      point; link lengths from the run's parameters, else the arm's defaults), the
                      start and end points marked and the target (the rigid tip at the final commands)

A panel whose signal the run lacks stays empty and says so. Figures are matplotlib.figure.Figure on an
Agg canvas, fixed margins (plots.py's speed notes apply).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .metrics import JOINTS, TIP_X, TIP_Y, arm_lengths, find_column, joint_columns

_ROWS = (("hub", "hub angle", "deg"), ("tip", "tip deflection", "mm"), ("torque", "control input", "torque"),
         ("sigma", "sliding variable sigma", "rad/s"))


def _reference(data, i: int) -> str | None:
    return find_column(data, (f"shaper{i}.reference", f"reference{i}")) or \
        find_column(data, joint_columns(i)["command"])


def arm_series(data, summary: dict | None = None) -> dict:
    """The panels' y data per joint ({'time', 1: {...}, 2: {...}, 'path': {...}}; None where the run
    lacks the signal)."""
    summary = summary or {}
    out: dict = {"time": np.asarray(data["time"], dtype=float)}
    for i in JOINTS:
        c = joint_columns(i)
        hub, tip, torque = (find_column(data, c[k]) for k in ("hub", "tip", "torque"))
        ref = _reference(data, i)
        sigma = find_column(data, (f"controller.sigma{i}", f"sigma{i}"))
        out[i] = {"hub": np.degrees(data[hub]) if hub else None,
                  "reference": np.degrees(data[ref]) if ref else None,
                  "tip": np.asarray(data[tip]) * 1e3 if tip else None,
                  "torque": np.asarray(data[torque]) if torque else None,
                  "sigma": np.asarray(data[sigma]) if sigma else None,
                  "hub_rad": np.asarray(data[hub]) if hub else None,
                  "command_rad": np.asarray(data[c_cmd]) if (c_cmd := find_column(data, c["command"])) else None}
    x, y = find_column(data, TIP_X), find_column(data, TIP_Y)
    plant = (x or "plant.").rpartition(".")[0]
    out["path"] = {"x": np.asarray(data[x]) if x else None, "y": np.asarray(data[y]) if y else None,
                   "lengths": arm_lengths(summary.get("parameters") or {}, plant)}
    return out


def _torque_unit(units: dict | None, i: int) -> str:
    unit = next((u for k, u in (units or {}).items() if k.endswith(f".torque{i}")), "torque")
    return "u (dimensionless)" if unit in ("1", "") else unit


def arm_figure(runs: Sequence[tuple[dict, str | None, dict]], title: str | None = None):
    """(Figure, axes) for one or more runs [(arm_series, label, summary)]: axes[(row, joint)] for the
    joint panels, axes['path'] for the tip path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 9))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(_ROWS), 3, width_ratios=(1, 1, 1.15), left=0.06, right=0.985, bottom=0.06,
                            top=0.92, wspace=0.28, hspace=0.45)
    axes = {(r, i): fig.add_subplot(grid[r, i - 1]) for r in range(len(_ROWS)) for i in JOINTS}
    axes["path"] = fig.add_subplot(grid[:, 2])
    one = len(runs) == 1
    for series, label, summary in runs:
        t = series["time"]
        for r, (key, name, unit) in enumerate(_ROWS):
            for i in JOINTS:
                ax = axes[(r, i)]
                y = series[i][key]
                if y is not None:
                    ax.plot(t, y, lw=1.0, label=label)
                if key == "hub" and one and series[i]["reference"] is not None:
                    ax.plot(t, series[i]["reference"], "k--", lw=0.8, label="reference")
        _draw_path(axes["path"], series, label, one)
    for r, (key, name, unit) in enumerate(_ROWS):
        for i in JOINTS:
            ax = axes[(r, i)]
            what = f"({'abcd'[r]}{i}) {name} {i}" + (" (relative)" if key == "hub" and i == 2 else "")
            ax.set_title(what, fontsize=9, loc="left")
            ax.set_ylabel(_torque_unit(runs[0][2].get("units"), i) if key == "torque" else unit, fontsize=8)
            ax.grid(True, lw=0.3)
            ax.tick_params(labelsize=7)
            if r == len(_ROWS) - 1:
                ax.set_xlabel("time (s)", fontsize=8)
            if not ax.lines:
                ax.text(0.5, 0.5, f"no signal {key}{i} in this run", transform=ax.transAxes, ha="center",
                        va="center", fontsize=8, color="0.4")
            elif not one or key == "hub":
                ax.legend(fontsize=7, loc="best")
    ax = axes["path"]
    ax.set_title("(e) end effector path in the plane", fontsize=9, loc="left")
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    return fig, axes


def rigid_pose(theta1: float, theta2: float, lengths: tuple[float, float]) -> tuple[list, list]:
    """x, y of base, elbow and tip of the rigid arm at (theta1, theta2 relative)."""
    L1, L2 = lengths
    ex, ey = L1 * math.cos(theta1), L1 * math.sin(theta1)
    return [0.0, ex, ex + L2 * math.cos(theta1 + theta2)], [0.0, ey, ey + L2 * math.sin(theta1 + theta2)]


def _draw_path(ax, series: dict, label: str | None, one: bool) -> None:
    path = series["path"]
    x, y, lengths = path["x"], path["y"], path["lengths"]
    h1, h2 = series[1]["hub_rad"], series[2]["hub_rad"]
    if one and h1 is not None and h2 is not None and len(h1):
        for k, (style, name) in ((0, ("0.55", "start pose")), (-1, ("k", "end pose"))):
            px, py = rigid_pose(float(h1[k]), float(h2[k]), lengths)
            ax.plot(px, py, "-o", color=style, lw=2.0, ms=4, label=f"{name} (rigid, hub angles)")
    c1, c2 = series[1]["command_rad"], series[2]["command_rad"]
    if one and c1 is not None and c2 is not None and len(c1):
        tx, ty = rigid_pose(float(c1[-1]), float(c2[-1]), lengths)
        ax.plot(tx[-1:], ty[-1:], "x", color="C3", ms=9, mew=2, label="target (final commands)")
    if x is not None and y is not None and len(x):
        ax.plot(x, y, lw=1.0, label=f"tip path{f' {label}' if label else ''}")
        if one:
            ax.plot(x[:1], y[:1], "o", mfc="none", mec="C2", ms=8, mew=1.5, label="tip at start")
            ax.plot(x[-1:], y[-1:], "s", mfc="none", mec="C1", ms=8, mew=1.5, label="tip at end")
