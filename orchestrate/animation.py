"""An animation of a run's slew: DIR/slew.gif (`smsi run ... --animate`), the links drawn bent.

    animate_run("runs/arm-smsi", data, summary)          -> runs/arm-smsi/slew.gif

What a frame shows: each link drawn along its deflected neutral axis, the deflection multiplied by a
stated exaggeration factor (written on the frame; default: the power of ten, or 2 or 5 times one, that
makes the largest logged tip deflection about 15 % of the arm's reach), the rigid pose at the final
commands as a thin dashed target, the time stamp, and for the arm the end effector's true path so far
(tip_x, tip_y, not exaggerated).

The deflection shapes come from the plants' assumed modes:
* single link (the plant's q1..q8 logged, the physical formulation): w(x) = sum_i phi_i(x) q_i, with
  phi_i the clamped-free modes of fmus/plant/models.py: the exact shape the plant integrates;
* two-link arm: only each link's tip deflection is logged (tip_deflection1/2; the modal coordinates are
  not outputs of arm.fmu), so link i is drawn with its FIRST assumed clamped-mass mode (fmus/arm/model.py,
  from the run's parameters) scaled to the logged tip deflection, and link 2's root turned by that
  shape's tip slope (theta1 + w1'(L1) + theta2). The higher modes' share of the shape (and of the elbow
  slope) is not drawn: the tips are where the plant puts them, the shapes between are mode 1's.
  A link with no modes (n_modes<i> = 0), or a single link of another formulation, is drawn with mode 1's
  shape scaled to its tip deflection, or straight when it has none.

Timing and size: 25 frames per second of playback (40 ms per frame, which a GIF stores exactly), one
frame per 40 ms of simulated time, so the GIF plays in real time; a run longer than MAX_FRAMES / 25 s
(12 s) is sped up to fit MAX_FRAMES frames, and the frame says "x N speed". 640 x 480 pixels
(6.4 x 4.8 in at 100 dpi). Written with matplotlib's PillowWriter (Pillow, a matplotlib dependency) on a
Figure with the Agg canvas.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import SmsiError
from .metrics import HUB, TIP, JOINTS, TIP_X, TIP_Y, find_column, joint_columns

FPS = 25
MAX_FRAMES = 300
SIZE_IN = (6.4, 4.8)
DPI = 100
POINTS = 41                     # along each link
FILE_NAME = "slew.gif"


def frame_times(t0: float, t1: float) -> tuple[np.ndarray, float]:
    """(the frames' simulated times, playback speed): one frame per 1/FPS s, at most MAX_FRAMES."""
    n = int(math.floor((t1 - t0) * FPS + 1e-9)) + 1
    speed = 1.0
    if n > MAX_FRAMES:
        speed = (t1 - t0) * FPS / (MAX_FRAMES - 1)
        n = MAX_FRAMES
    return t0 + np.arange(n) * speed / FPS, speed


def exaggeration_for(max_deflection: float, reach: float) -> float:
    """A round factor (1, 2, 5 x 10^k) making max_deflection about 15 % of reach (1 when nothing bends)."""
    if not (max_deflection > 0 and math.isfinite(max_deflection)):
        return 1.0
    want = 0.15 * reach / max_deflection
    if want <= 1:
        return 1.0
    k = math.floor(math.log10(want))
    return float(max(m * 10 ** k for m in (1, 2, 5) if m * 10 ** k <= want))


class _Link:
    """One link's drawing: unit shape u(x) (tip value 1) and tip slope per metre of tip deflection."""

    def __init__(self, length: float, xs: np.ndarray, unit_shape: np.ndarray | None, unit_slope: float):
        self.length, self.xs = length, xs
        self.unit_shape = unit_shape if unit_shape is not None else np.zeros_like(xs)
        self.unit_slope = unit_slope


def _nearest(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the last logged point at or before each frame time (what the run held then)."""
    return np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, len(t) - 1)


def _plant_parameters(summary: dict, plant: str) -> dict:
    prefix = f"{plant}." if plant else ""
    return {k[len(prefix):]: v for k, v in (summary.get("parameters") or {}).items()
            if k.startswith(prefix) and "." not in k[len(prefix):]}


def _arm_links(summary: dict, plant: str) -> tuple[_Link, _Link]:
    from smsi.fmus.arm.model import ArmModel
    from smsi.fmus.arm.params import DEFAULTS, FIELD_NAMES
    values = {k: v for k, v in _plant_parameters(summary, plant).items()
              if k in FIELD_NAMES or (k.startswith("zeta") and "_" in k)}
    try:
        model = ArmModel(DEFAULTS.with_values(**values))
    except (ValueError, TypeError) as e:
        raise SmsiError(f"--animate: the arm's mode shapes cannot be built from the run's parameters: {e}") from None
    links = []
    for modes in (model.link1, model.link2):
        xs = np.linspace(0.0, modes.length, POINTS)
        if modes.n and modes.phi_tip[0] != 0:
            shape = modes.shape(xs)[0, 0] / modes.phi_tip[0]
            links.append(_Link(modes.length, xs, shape, float(modes.slope_tip[0] / modes.phi_tip[0])))
        else:
            links.append(_Link(modes.length, xs, None, 0.0))
    return links[0], links[1]


def _single_link(summary: dict, plant: str, data, n_points: int):
    """(length, xs, shapes (n_points, POINTS) of the true-scale deflection) of the single link."""
    from smsi.fmus.plant import models
    from smsi.fmus.plant.params import DEFAULTS
    params = _plant_parameters(summary, plant)
    length = float(params.get("length", DEFAULTS.length))
    xs = np.linspace(0.0, length, POINTS)
    prefix = f"{plant}." if plant else ""
    qs = []
    for i in range(1, 9):
        name = f"{prefix}q{i}"
        if name not in data:
            break
        qs.append(np.asarray(data[name], dtype=float))
    formulation = params.get("formulation", "physical")
    tip_col = find_column(data, TIP)
    if qs and formulation in ("physical", 1):
        phi = np.array([models.mode_shape(i, xs, length) for i in range(1, len(qs) + 1)])
        return length, xs, np.array(qs).T @ phi
    unit = models.mode_shape(1, xs, length) / models.mode_shape_tip(1)
    tip = np.asarray(data[tip_col], dtype=float) if tip_col else np.zeros(n_points)
    return length, xs, np.outer(tip, unit)


def _rotate(angle: float, x: np.ndarray, y: np.ndarray):
    c, s = math.cos(angle), math.sin(angle)
    return c * x - s * y, s * x + c * y


def animate_run(out_dir, data: dict, summary: dict, out_file=None, exaggeration: float | None = None) -> Path:
    """Write the slew's GIF (module docstring) from the run's arrays and summary; returns its path."""
    t = np.asarray(data["time"], dtype=float)
    if not len(t):
        raise SmsiError("--animate: the run has no points to animate")
    if exaggeration is not None and not (math.isfinite(exaggeration) and exaggeration > 0):
        raise SmsiError(f"--exaggeration must be a positive number, got {exaggeration!r}")
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .arm_plots import rigid_pose
    from .metrics import is_arm

    times, speed = frame_times(float(t[0]), float(t[-1]))
    idx = _nearest(t, times)
    fig = Figure(figsize=SIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.1, 0.86, 0.8))
    ax.set_aspect("equal")
    ax.grid(True, lw=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if is_arm(data):
        draw = _arm_frames(ax, data, summary, idx, exaggeration, rigid_pose)
    else:
        draw = _link_frames(ax, data, summary, idx, exaggeration)
    if draw is None:
        raise SmsiError("--animate: the run has no hub angle to animate (it needs the plant's hub_angle, "
                        "or the arm's hub_angle1 and hub_angle2)")
    factor, update = draw
    ax.set_title(f"{summary.get('scenario', '')}: deflection x {factor:g}", fontsize=10)
    stamp = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=10, family="monospace")
    label = f"deflection x {factor:g}" + (f", playback x {speed:.3g} speed" if speed != 1 else "")
    ax.text(0.98, 0.02, label, transform=ax.transAxes, ha="right", va="bottom", fontsize=9,
            bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.9))
    out = Path(out_file) if out_file else Path(out_dir) / FILE_NAME
    tmp = out.with_name(out.name + ".tmp.gif")
    writer = PillowWriter(fps=FPS)
    try:
        writer.setup(fig, tmp, dpi=DPI)
        for frame, k in enumerate(idx):
            update(frame, int(k))
            stamp.set_text(f"t = {times[frame]:6.3f} s")
            writer.grab_frame()
        writer.finish()
        from .outputs import replace_atomically
        replace_atomically(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def _frame_limits(ax, reach: float) -> None:
    pad = 0.1 * reach
    ax.set_xlim(-reach - pad, reach + pad)
    ax.set_ylim(-reach - pad, reach + pad)


def _link_frames(ax, data, summary, idx, exaggeration):
    hub = find_column(data, HUB)
    if not hub:
        return None
    plant = hub.rpartition(".")[0]
    theta = np.asarray(data[hub], dtype=float)
    length, xs, shapes = _single_link(summary, plant, data, len(theta))
    factor = exaggeration or exaggeration_for(float(np.max(np.abs(shapes))), length)
    _frame_limits(ax, length)
    from .metrics import COMMAND
    cmd = find_column(data, COMMAND)
    if cmd:
        r = float(np.asarray(data[cmd])[-1])
        ax.plot([0, length * math.cos(r)], [0, length * math.sin(r)], "--", color="0.6", lw=1.0,
                label="target (final command, rigid)")
    ax.plot([0], [0], "ks", ms=8)
    line, = ax.plot([], [], "-", color="C0", lw=3, label="link")
    tip, = ax.plot([], [], "o", color="C3", ms=5)
    ax.legend(loc="upper right", fontsize=8)

    def update(frame: int, k: int) -> None:
        x, y = _rotate(float(theta[k]), xs, factor * shapes[k])
        line.set_data(x, y)
        tip.set_data(x[-1:], y[-1:])
    return factor, update


def _arm_frames(ax, data, summary, idx, exaggeration, rigid_pose):
    cols = [joint_columns(i) for i in JOINTS]
    th1, th2 = (np.asarray(data[find_column(data, c["hub"])], dtype=float) for c in cols)
    plant = find_column(data, cols[0]["hub"]).rpartition(".")[0]
    tips = [np.asarray(data[c], dtype=float) if (c := find_column(data, cc["tip"])) else np.zeros_like(th1)
            for cc in cols]
    link1, link2 = _arm_links(summary, plant)
    reach = link1.length + link2.length
    factor = exaggeration or exaggeration_for(max(float(np.max(np.abs(w))) for w in tips), reach)
    _frame_limits(ax, reach)
    cmds = [find_column(data, c["command"]) for c in cols]
    if all(cmds):
        px, py = rigid_pose(float(data[cmds[0]][-1]), float(data[cmds[1]][-1]), (link1.length, link2.length))
        ax.plot(px, py, "--", color="0.6", lw=1.0, label="target (final commands, rigid)")
    x_col, y_col = find_column(data, TIP_X), find_column(data, TIP_Y)
    ax.plot([0], [0], "ks", ms=8)
    l1, = ax.plot([], [], "-", color="C0", lw=3, label="link 1")
    l2, = ax.plot([], [], "-", color="C1", lw=2.5, label="link 2")
    joints, = ax.plot([], [], "ko", ms=5)
    trace, = ax.plot([], [], "-", color="C3", lw=0.8, label="tip path (true scale)")
    ax.legend(loc="upper right", fontsize=8)
    tx = np.asarray(data[x_col], dtype=float) if x_col else None
    ty = np.asarray(data[y_col], dtype=float) if y_col else None

    def update(frame: int, k: int) -> None:
        w1, w2 = factor * tips[0][k], factor * tips[1][k]
        x1, y1 = _rotate(float(th1[k]), link1.xs, w1 * link1.unit_shape)
        psi2 = float(th1[k]) + w1 * link1.unit_slope + float(th2[k])
        x2, y2 = _rotate(psi2, link2.xs, w2 * link2.unit_shape)
        x2, y2 = x2 + x1[-1], y2 + y1[-1]
        l1.set_data(x1, y1)
        l2.set_data(x2, y2)
        joints.set_data([x1[-1], x2[-1]], [y1[-1], y2[-1]])
        if tx is not None and ty is not None:
            trace.set_data(tx[:k + 1], ty[:k + 1])
    return factor, update
