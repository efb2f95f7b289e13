"""A JSON-ready summary of a designed shaper (impulses, duration, 5 % insensitivity per mode, optional
step staircase) and a readable text table of it, for logs, CLI output and comparison with the paper.
"""
from __future__ import annotations

from .analysis import insensitivity
from .shapers import check_modes, design, shaper_def
from .signals import step_levels

#: vibration limit of the reported insensitivity band
REPORT_VLIM = 0.05


def shaper_report(type: str, modes, step: float | None = None, **options) -> dict:
    """Design `type` for `modes` and summarise it with plain floats and lists.

    Keys: type, modes [{wn, zeta}], options, times, amplitudes, duration, insensitivity (5 % band of each
    mode over its wn, computed on the whole convolved shaper: a float for one mode, a list for several);
    with `step` also step and steps (the command level after each impulse)."""
    ms = check_modes(modes)
    name = shaper_def(type).name
    sh = design(name, ms, **options)
    ins = [float(insensitivity(sh, wn, z, vlim=REPORT_VLIM)) for wn, z in ms]
    rep = {
        "type": name,
        "modes": [{"wn": wn, "zeta": z} for wn, z in ms],
        "options": {k: (v if isinstance(v, (bool, int, float, str)) else repr(v)) for k, v in options.items()},
        "times": [float(t) for t in sh.times],
        "amplitudes": [float(a) for a in sh.amplitudes],
        "duration": sh.duration,
        "insensitivity": ins[0] if len(ins) == 1 else ins,
    }
    if step is not None:
        rep["step"] = float(step)
        rep["steps"] = [float(x) for x in step_levels(sh, float(step))]
    return rep


def format_table(report: dict) -> str:
    """Text table of a shaper_report: a header per mode, then one row per impulse."""
    ins = report["insensitivity"]
    ins = ins if isinstance(ins, list) else [ins]
    lines = [f"shaper {report['type']}: {len(report['times'])} impulses, duration {report['duration']:.6g} s"]
    if report.get("options"):
        lines[0] += " (" + ", ".join(f"{k}={v}" for k, v in report["options"].items()) + ")"
    for i, (m, w) in enumerate(zip(report["modes"], ins), start=1):
        lines.append(f"  mode {i}: wn {m['wn']:.6g} rad/s, zeta {m['zeta']:.6g}, "
                     f"{REPORT_VLIM:.0%} insensitivity {w:.4f}")
    steps = report.get("steps")
    head = f"  {'#':>3}  {'time (s)':>12}  {'amplitude':>12}"
    if steps is not None:
        head += f"  {'level':>12}"
    lines.append(head)
    for k, (t, a) in enumerate(zip(report["times"], report["amplitudes"]), start=1):
        row = f"  {k:>3}  {t:>12.6f}  {a:>12.6f}"
        if steps is not None:
            row += f"  {steps[k - 1]:>12.6f}"
        lines.append(row)
    return "\n".join(lines)


__all__ = ["REPORT_VLIM", "shaper_report", "format_table"]
