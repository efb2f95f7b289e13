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
    fault(t, name, message)            optional: the error that ends a run, at the last point's time,
                                       before close() (the /log channel: see channels.py)

A run with no sinks logs nothing (the benchmark mode).
"""
from __future__ import annotations

from array import array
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
    (`times` and `rows` give them as lists.) keep(column names) -> the names to keep (default: all):
    a run without results files keeps only what its summary reads, 8 bytes per kept value and point."""

    def __init__(self, keep=None):
        self.meta: dict = {}
        self.keep = keep
        self._blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self._times = array("d")
        self._values = array("d")
        self._order: list[str] = []
        self._names: list[str] = []
        self._index = None          # the kept columns' positions (None: all)

    def open(self, system, meta):
        self.meta = meta
        self._order = list(meta["outputs"])
        names = columns(meta)
        if self.keep is not None:
            kept = set(self.keep(names))
            self._index = np.array([i for i, n in enumerate(names) if n in kept], dtype=np.intp)
            names = [n for n in names if n in kept]
        self._names = names

    def write(self, t, values_by_component):
        row = []
        for c in self._order:
            row.extend(values_by_component[c])
        self._times.append(t)
        self._values.extend(row if self._index is None else [row[i] for i in self._index])

    def write_rows(self, times, rows, int_columns=None):
        self._gather()
        rows = np.asarray(rows, dtype=float)
        self._blocks.append((np.array(times, dtype=float),
                             rows.copy() if self._index is None else rows[:, self._index]))

    def _gather(self) -> None:
        if self._times:
            self._blocks.append((np.frombuffer(self._times, dtype=float).copy(),
                                 np.frombuffer(self._values, dtype=float).reshape(len(self._times),
                                                                                  len(self._names)).copy()))
            self._times, self._values = array("d"), array("d")

    def _all(self) -> tuple[np.ndarray, np.ndarray]:
        self._gather()
        if not self._blocks:
            return np.empty(0), np.empty((0, len(self._names)))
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
        times, data = self._all()
        out = {"time": times}
        for i, name in enumerate(self._names):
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
