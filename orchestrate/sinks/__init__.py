"""Where a run's values go: one object per destination, all with the same methods.

    open(system, meta)                 once, before initialisation (meta: plan.Plan.facts(), the
                                       parameters, and the caller's run metadata: see run.run_metadata)
    write(t, values_by_component)      once per communication point; values_by_component maps a
                                       component name to its outputs' values, in meta['outputs'][name]
                                       order
    write_rows(times, rows, int_columns)   optional: many points at once, as the compiled loop gives
                                       them (loop.py / compiled_loop.py): times[i] and rows[i], every
                                       logged output in `columns(meta)` order as float64 (an Integer or
                                       Boolean output exactly, flagged in the bool array int_columns).
                                       A sink without it gets `write` per point.
    close()                            once, always (also after a failure): finalise the file

A run with no sinks logs nothing (the benchmark mode).
"""
from __future__ import annotations

from typing import Mapping, Protocol, Sequence

import numpy as np

from ..system import System


class Sink(Protocol):
    def open(self, system: System, meta: dict) -> None: ...
    def write(self, t: float, values_by_component: Mapping[str, Sequence[float]]) -> None: ...
    def close(self) -> None: ...


def columns(meta: dict) -> list[str]:
    """'component.variable' for every logged output, in write order."""
    return [f"{c}.{v}" for c, names in meta["outputs"].items() for v in names]


class MemorySink:
    """Keeps every point in memory; `arrays()` gives {'time': ..., 'plant.hub_angle': ...} as numpy arrays.
    (`times` and `rows` give them as lists.)"""

    def __init__(self):
        self.meta: dict = {}
        self._blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self._times: list[float] = []
        self._rows: list[list[float]] = []
        self._order: list[str] = []
        self._n = 0

    def open(self, system, meta):
        self.meta = meta
        self._order = list(meta["outputs"])
        self._n = len(columns(meta))

    def write(self, t, values_by_component):
        row = []
        for c in self._order:
            row.extend(values_by_component[c])
        self._times.append(t)
        self._rows.append(row)

    def write_rows(self, times, rows, int_columns=None):
        self._gather()
        self._blocks.append((np.array(times, dtype=float), np.array(rows, dtype=float)))

    def _gather(self) -> None:
        if self._times:
            self._blocks.append((np.array(self._times, dtype=float),
                                 np.array(self._rows, dtype=float).reshape(len(self._times), self._n)))
            self._times, self._rows = [], []

    def _all(self) -> tuple[np.ndarray, np.ndarray]:
        self._gather()
        if not self._blocks:
            return np.empty(0), np.empty((0, self._n))
        if len(self._blocks) > 1:
            self._blocks = [(np.concatenate([b[0] for b in self._blocks]),
                             np.concatenate([b[1] for b in self._blocks]))]
        return self._blocks[0]

    @property
    def times(self) -> list[float]:
        return self._all()[0].tolist()

    @property
    def rows(self) -> list[list[float]]:
        return self._all()[1].tolist()

    def close(self):
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        cols = columns(self.meta) if self.meta else []
        times, data = self._all()
        out = {"time": times}
        for i, name in enumerate(cols):
            out[name] = data[:, i]
        return out


def __getattr__(name):
    """CsvSink and McapSink on first use (a run without results files never imports mcap)."""
    if name == "CsvSink":
        from .csv_sink import CsvSink
        return CsvSink
    if name == "McapSink":
        from .mcap_sink import McapSink
        return McapSink
    raise AttributeError(name)


__all__ = ["Sink", "MemorySink", "CsvSink", "McapSink", "columns"]
