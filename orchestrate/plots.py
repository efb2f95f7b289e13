"""The paper's four panels for a run, and overlays of several runs (matplotlib, Agg canvas).

(a) hub (rigid-body) angle, deg, with the command / shaped reference dashed
(b) tip deflection from the rigid-body position, mm (the plant's metres x 1000)
(c) control input (controller torque)
(d) arc traversed by the tip, s = L * hub_angle + tip_deflection (m), L = plant.length from the run's
    parameters (summary.json) or the default link length; a plant output named tip_arc is used as is.

    plot_run("runs/smsi")                       -> runs/smsi/panels.png
    compare(["runs/sm", "runs/smsi"], "fig8-13.png")   (the paper's Figs. 8-13 overlay)

Speed (a run's plots are part of `smsi run`): figures are matplotlib.figure.Figure objects on an Agg
canvas (no pyplot and its figure manager), laid out with fixed margins instead of constrained_layout
(which about doubled savefig), and a run's panels are drawn from the arrays the run holds in memory,
not from results.csv read back. bench/plot_speed.py measures each of these.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import SmsiError
from .metrics import COMMAND, HUB, TIP, TORQUE, find_column

ARC = ("plant.tip_arc", "tip_arc")
REFERENCE = ("shaper.reference", "reference")


def read_results(path, notes: list[str] | None = None) -> dict[str, np.ndarray]:
    """results.csv (a file or a run directory) -> {'time': array, 'plant.hub_angle': array, ...}.

    A file whose last row is cut short (no line end: its run was killed while writing) is an error,
    or, given ``notes``, read without that row and a line saying so appended to ``notes``."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.csv"
    if not path.is_file():
        raise SmsiError(f"no results.csv in {path.parent}" if path.name == "results.csv" else f"not found: {path}")
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    with open(path, "rb") as f:
        cut = f.seek(0, 2) > 0 and f.seek(-1, 2) >= 0 and f.read(1) != b"\n"
    if not lines:
        raise SmsiError(f"{path}: empty file")
    header, rows = lines[0], lines[1:]
    if cut and rows:
        if notes is None:
            raise SmsiError(f"{path}: the last row is cut short (its run did not finish writing the file)")
        rows.pop()
    for number, r in enumerate(rows, start=2):
        if r and len(r) != len(header):
            raise SmsiError(f"{path}:{number}: not a results table: {len(r)} values in a row "
                            f"of {len(header)} columns")
    rows = [r for r in rows if r]
    if "time" not in header:
        raise SmsiError(f"{path}: no 'time' column")
    try:
        data = np.array([[float(x) for x in r] for r in rows], dtype=float).reshape(len(rows), len(header))
    except ValueError as e:
        raise SmsiError(f"{path}: not a results table: {e}") from None
    if cut and notes is not None and len(rows):
        notes.append(f"{path}: the results are truncated (its run did not finish writing them, e.g. killed): "
                     f"read the {len(rows)} complete rows, t = {data[0, header.index('time')]:g} to "
                     f"{data[-1, header.index('time')]:g} s")
    return {name: data[:, i] for i, name in enumerate(header)}


def _summary(run_dir: Path) -> dict:
    p = Path(run_dir) / "summary.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def _link_length(summary: dict) -> float:
    value = summary.get("parameters", {}).get("plant.length")
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    try:
        from smsi.fmus.plant.params import DEFAULTS
        return float(DEFAULTS.length)
    except Exception:
        return 0.5


def panel_series(data: dict[str, np.ndarray], summary: dict | None = None) -> dict[str, np.ndarray | None]:
    """The four panels' y data (None where the run lacks the signal) plus 'time' and 'command'."""
    summary = summary or {}
    hub, tip, torque = find_column(data, HUB), find_column(data, TIP), find_column(data, TORQUE)
    arc = find_column(data, ARC)
    ref = find_column(data, REFERENCE) or find_column(data, COMMAND)
    out = {"time": data["time"],
           "hub": np.degrees(data[hub]) if hub else None,
           "command": np.degrees(data[ref]) if ref else None,
           "tip": data[tip] * 1e3 if tip else None,
           "torque": data[torque] if torque else None}
    if arc:
        out["arc"] = data[arc]
    elif hub:
        out["arc"] = _link_length(summary) * data[hub] + (data[tip] if tip else 0.0)
    else:
        out["arc"] = None
    return out


_PANELS = (("hub", "(a) hub angle", "deg"), ("tip", "(b) tip deflection", "mm"),
           ("torque", "(c) control input", "torque"), ("arc", "(d) arc traversed by the tip", "m"))


def _draw(axes, series: dict, label: str | None, with_command: bool, units: dict | None = None) -> None:
    t = series["time"]
    for ax, (key, title, unit) in zip(axes.flat, _PANELS):
        if key == "torque" and units:
            unit = next((u for k, u in units.items() if k.endswith(".torque")), unit)
            if unit in ("1", ""):           # our controller's dimensionless motor command u
                unit = "u (dimensionless)"
        y = series.get(key)
        if y is not None:
            ax.plot(t, y, lw=1.0, label=label)
        if key == "hub" and with_command and series.get("command") is not None:
            ax.plot(t, series["command"], "k--", lw=0.8, label="reference")
        ax.set_title(title, fontsize=10, loc="left", y=1.0)   # y given: no overlap search at draw (same pixels)
        ax.set_ylabel(unit)
        ax.set_xlabel("time (s)")
        ax.grid(True, lw=0.3)


def _figure():
    """A 2 x 2 panel figure on an Agg canvas, fixed margins (see the module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 7))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.07, top=0.92, wspace=0.22, hspace=0.32)
    return fig, axes


def plot_run(run_dir, out_png=None, data: dict | None = None, summary: dict | None = None) -> Path:
    """The four panels of one run -> DIR/panels.png (or out_png); from `data` and `summary` when given
    (the run's arrays and summary), else from DIR/results.csv and DIR/summary.json."""
    run_dir = Path(run_dir)
    data = read_results(run_dir) if data is None else data
    summary = _summary(run_dir) if summary is None else summary
    from .metrics import is_arm
    if is_arm(data):                     # the two-link arm's panels per joint and its tip path
        from .arm_plots import arm_figure, arm_series
        fig, _ = arm_figure([(arm_series(data, summary), None, summary)], summary.get("scenario", run_dir.name))
    else:
        fig, axes = _figure()
        _draw(axes, panel_series(data, summary), None, with_command=True, units=summary.get("units"))
        fig.suptitle(summary.get("scenario", run_dir.name))
    out = Path(out_png) if out_png else run_dir / "panels.png"
    fig.savefig(out, dpi=110)
    return out


def compare(run_dirs: Sequence, out_png, labels: Sequence[str] | None = None,
            notes: list[str] | None = None) -> Path:
    """Overlay the four panels of several runs (reading their results.csv) -> out_png.

    A run with no rows, or with none of the panels' signals, is an error; one that lacks some of them
    is drawn where it can be, and `notes` (if given) gets a line saying which panels leave it out."""
    if not run_dirs:
        raise SmsiError("compare: no run directories given")
    from .metrics import is_arm
    tables = [read_results(Path(d), notes) for d in run_dirs]
    if all(is_arm(t) for t in tables):   # arm runs: the arm's panels overlaid
        return _compare_arm(run_dirs, tables, out_png, labels)
    runs = []
    for i, d in enumerate(run_dirs):
        d = Path(d)
        summary = _summary(d)
        label = _label(run_dirs, i, labels, summary)
        series = panel_series(tables[i], summary)
        if not len(series["time"]):
            raise SmsiError(f"compare: {d}: results.csv holds no rows")
        missing = [title for key, title, _ in _PANELS if series.get(key) is None]
        if len(missing) == len(_PANELS):
            raise SmsiError(f"compare: {d}: results.csv has none of the panels' signals "
                            f"({', '.join(c[0] for c in (HUB, TIP, TORQUE, ARC))})")
        if missing and notes is not None:
            notes.append(f"{d}: no signal for {', '.join(missing)}: left out there")
        runs.append((series, label, summary))
    fig, axes = _figure()
    for series, label, summary in runs:
        _draw(axes, series, label, with_command=False, units=summary.get("units"))
    for ax in axes.flat:
        ax.legend(fontsize=8)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out


def _label(run_dirs, i: int, labels, summary: dict) -> str:
    d = Path(run_dirs[i])
    label = labels[i] if labels else (summary.get("scenario") or d.name)
    if labels is None and summary.get("scenario") and sum(
            _summary(Path(o)).get("scenario") == summary["scenario"] for o in run_dirs) > 1:
        label = d.name
    return label


def _compare_arm(run_dirs, tables, out_png, labels) -> Path:
    from .arm_plots import arm_figure, arm_series
    runs = []
    for i, (d, data) in enumerate(zip(run_dirs, tables)):
        if not len(data["time"]):
            raise SmsiError(f"compare: {d}: results.csv holds no rows")
        summary = _summary(Path(d))
        runs.append((arm_series(data, summary), _label(run_dirs, i, labels, summary), summary))
    fig, _ = arm_figure(runs)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
