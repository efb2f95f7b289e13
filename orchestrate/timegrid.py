"""The time grid of a co-simulation: the one place for tick arithmetic and "is a multiple of the step".

Time is counted in integer ticks of the base step: t_k = start + k * base_step, never accumulated, so
a run has exactly `n_steps` steps and `n_steps + 1` communication points whatever the float rounding.
Periods, run lengths and sample times that come from decimal text (0.005 / 0.001 is 4.999999999999999
in binary floating point) are compared with one relative tolerance, MULTIPLE_RTOL, here and nowhere else.

Nothing here touches an FMU: the master asks this module which base step, stop tick and per-component
period (in ticks) a system has (`make_schedule`) and which components are due at a tick (`Schedule.due`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import SystemDescriptionError
from .system import System

# Relative tolerance for "is an integer multiple of" (see the module docstring).
MULTIPLE_RTOL = 1e-9
# The most ticks a span may have: tick counts stay exact in a float (and k * base_step exact in k).
MAX_TICKS = 2 ** 53


def fmt_seconds(x: float) -> str:
    """A time for messages: enough digits to tell 0.005 from 0.0050000001, no float noise."""
    return f"{x:.12g}"


def multiple_of(value: float, base: float) -> int | None:
    """`value` / `base` as a whole number >= 1 within MULTIPLE_RTOL, else None."""
    if not (math.isfinite(value) and math.isfinite(base) and value > 0 and base > 0):
        return None
    ratio = value / base
    n = round(ratio)
    if n < 1 or abs(ratio - n) > MULTIPLE_RTOL * max(1.0, ratio):
        return None
    return int(n)


def ticks_of(value: float, base: float, what: str) -> int:
    """`value` / `base` as an integer, or SystemDescriptionError naming `what` and both values."""
    if not (math.isfinite(value) and value > 0):
        raise SystemDescriptionError(f"{what} must be positive and finite, got {fmt_seconds(value)} s")
    if value / base > MAX_TICKS:
        raise SystemDescriptionError(
            f"{what} {fmt_seconds(value)} s is {value / base:.3g} base steps of {fmt_seconds(base)} s: "
            f"at most 2^53")
    n = multiple_of(value, base)
    if n is None:
        raise SystemDescriptionError(
            f"{what} {fmt_seconds(value)} s is not an integer multiple of the base step {fmt_seconds(base)} s")
    return n


@dataclass(frozen=True)
class Schedule:
    """Integer-tick schedule of one run.

    `periods` maps component name -> period in ticks of `base_step`; a component is due at tick k when
    k % period == 0 (so all components are due together at multiples of `macro_ticks`, the least
    common multiple of the periods: the macro step at which a multi-rate system synchronises).
    """
    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    periods: dict[str, int] = field(default_factory=dict)
    macro_ticks: int = 1

    @property
    def macro_step(self) -> float:
        return self.macro_ticks * self.base_step

    @property
    def communication_points(self) -> int:
        return self.n_steps + 1

    def time(self, k: int) -> float:
        return self.start_time + k * self.base_step

    def step_size(self, name: str) -> float:
        return self.periods[name] * self.base_step

    def due(self, k: int) -> list[str]:
        return [name for name, p in self.periods.items() if k % p == 0]

    @property
    def multi_rate(self) -> bool:
        return any(p != 1 for p in self.periods.values())


def make_schedule(system: System, *, stop_time: float | None = None, step: float | None = None) -> Schedule:
    """Check the system's timing and return its Schedule.

    base step = `step` or System.step or the smallest component period; every component period
    (Component.period, None = base step) must be an integer multiple of the base step, and so must
    stop_time - start_time.
    """
    where = f"{system.source}" if system.source else system.name
    start = float(system.start_time)
    stop = float(system.stop_time if stop_time is None else stop_time)
    if not math.isfinite(start):
        raise SystemDescriptionError(f"{where}: start time must be finite, got {start!r}")
    if not (math.isfinite(stop) and stop > start):
        raise SystemDescriptionError(
            f"{where}: stop time {fmt_seconds(stop)} s must be finite and after the start time {fmt_seconds(start)} s")
    declared = {name: c.period for name, c in system.components.items()}
    for name, p in declared.items():
        if p is not None and not (math.isfinite(p) and p > 0):
            raise SystemDescriptionError(f"{where}: component '{name}' period must be positive, got {p!r}")
    base = step if step is not None else system.step
    if base is None:
        given = [p for p in declared.values() if p is not None]
        if not given:
            raise SystemDescriptionError(f"{where}: no step size: set the system step or a component period")
        base = min(given)
    base = float(base)
    if not (math.isfinite(base) and base > 0):
        raise SystemDescriptionError(f"{where}: step must be positive and finite, got {base!r}")
    periods = {}
    for name, p in declared.items():
        periods[name] = 1 if p is None else ticks_of(float(p), base, f"{where}: component '{name}' period")
    n_steps = ticks_of(stop - start, base, f"{where}: run length (stop - start time)")
    macro = math.lcm(*periods.values()) if periods else 1
    return Schedule(start, stop, base, n_steps, periods, macro)
