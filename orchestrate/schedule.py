"""Communication schedule and evaluation order of a co-simulation: pure functions on plain data.

Nothing here touches an FMU: the master (master.py) asks this module
  * which base step, stop tick and per-component period (in ticks) a system has (`make_schedule`),
  * which components are due at a tick (`Schedule.due`),
  * in which order outputs must be evaluated at one communication point (`dependency_order`), given
    which inputs of each component reach its outputs directly (feedthrough).

Time is counted in integer ticks of the base step: t_k = start + k * base_step, never accumulated, so
a run has exactly `n_steps` steps and `n_steps + 1` communication points whatever the float rounding.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

from .errors import SystemDescriptionError
from .system import Connection, System

# Relative tolerance for "is an integer multiple of the base step" (periods and the stop time come from
# decimal text such as 0.005 / 0.001, which is 4.999999999999999 in binary floating point).
MULTIPLE_RTOL = 1e-9


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def ticks_of(value: float, base: float, what: str) -> int:
    """`value` / `base` as an integer, or SystemDescriptionError naming `what` and both values."""
    if not (math.isfinite(value) and value > 0):
        raise SystemDescriptionError(f"{what} must be positive and finite, got {_fmt(value)} s")
    ratio = value / base
    n = round(ratio)
    if n < 1 or abs(ratio - n) > MULTIPLE_RTOL * max(1.0, ratio):
        raise SystemDescriptionError(
            f"{what} {_fmt(value)} s is not an integer multiple of the base step {_fmt(base)} s")
    return int(n)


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
            f"{where}: stop time {_fmt(stop)} s must be finite and after the start time {_fmt(start)} s")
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


# --- evaluation order ---------------------------------------------------------------------------------

def feedthrough_edges(connections: Iterable[Connection],
                      feedthrough: Mapping[str, Iterable[str]]) -> list[tuple[str, str]]:
    """Edges A -> B for each connection A.out -> B.in where B's outputs depend directly on that input.

    `feedthrough` maps component name -> the names of its inputs that some output depends on directly.
    """
    ft = {name: set(inputs) for name, inputs in feedthrough.items()}
    edges = []
    for c in connections:
        if c.end_connector in ft.get(c.end_element, ()):
            edge = (c.start_element, c.end_element)
            if edge not in edges:
                edges.append(edge)
    return edges


def _find_cycle(nodes: Sequence[str], edges: Sequence[tuple[str, str]]) -> list[str]:
    succ = {n: [b for a, b in edges if a == n and b in nodes] for n in nodes}
    colour: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        colour[n] = 1
        stack.append(n)
        for m in succ[n]:
            if colour.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in colour:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        colour[n] = 2
        return None

    for n in nodes:
        if n not in colour:
            found = visit(n)
            if found:
                return found
    return list(nodes)


def dependency_order(names: Sequence[str], edges: Iterable[tuple[str, str]], where: str = "") -> list[str]:
    """Topological order of `names` under `edges` (stable: ties keep the declared order).

    A cycle is an algebraic loop (outputs that depend on each other at the same instant, through
    direct feedthrough only): SystemDescriptionError naming the components on it. Cycles through a
    component without feedthrough never appear here, because such a component has no incoming edge.
    """
    edges = [(a, b) for a, b in edges if a in names and b in names]
    indeg = {n: 0 for n in names}
    for _, b in edges:
        indeg[b] += 1
    order: list[str] = []
    ready = [n for n in names if indeg[n] == 0]
    while ready:
        n = ready.pop(0)
        order.append(n)
        for a, b in edges:
            if a == n:
                indeg[b] -= 1
                if indeg[b] == 0:
                    ready.append(b)
        ready.sort(key=list(names).index)
    if len(order) < len(names):
        rest = [n for n in names if n not in order]
        cycle = _find_cycle(rest, edges)
        prefix = f"{where}: " if where else ""
        raise SystemDescriptionError(
            f"{prefix}algebraic loop through direct feedthrough: {' -> '.join(cycle)} "
            f"(break it with a component without feedthrough, e.g. a delay)")
    return order
