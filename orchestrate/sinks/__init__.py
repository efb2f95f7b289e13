"""Where a run's values go: one object per destination, all with the same three methods.

    open(system, meta)                 once, before initialisation (meta: plan.Plan.facts(), the
                                       parameters, and the caller's run metadata: see run.run_metadata)
    write(t, values_by_component)      once per communication point; values_by_component maps a
                                       component name to its outputs' values, in meta['outputs'][name]
                                       order
    close()                            once, always (also after a failure): finalise the file
    fault(t, name, message)            optional: the error that ends a run, at the last point's time,
                                       before close() (the /log channel: see channels.py)

A run with no sinks logs nothing (the benchmark / "no logging" mode).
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
    """Keeps every row in memory; `arrays()` gives {'time': ..., 'plant.hub_angle': ...} as numpy arrays."""

    def __init__(self):
        self.meta: dict = {}
        self.times: list[float] = []
        self.rows: list[list[float]] = []
        self._order: list[str] = []

    def open(self, system, meta):
        self.meta = meta
        self._order = list(meta["outputs"])

    def write(self, t, values_by_component):
        row = []
        for c in self._order:
            row.extend(values_by_component[c])
        self.times.append(t)
        self.rows.append(row)

    def close(self):
        pass

    def arrays(self) -> dict[str, np.ndarray]:
        cols = columns(self.meta) if self.meta else []
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(cols))
        out = {"time": np.array(self.times, dtype=float)}
        for i, name in enumerate(cols):
            out[name] = data[:, i]
        return out


from .csv_sink import CsvSink      # noqa: E402
from .mcap_sink import McapSink    # noqa: E402

__all__ = ["Sink", "MemorySink", "CsvSink", "McapSink", "columns"]
