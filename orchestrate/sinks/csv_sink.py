"""results.csv: column `time`, then one column per output `COMPONENT.VARIABLE`, one row per
communication point, every float written with repr (shortest text that reads back bit-exact), an
Integer or Boolean output as its integer.

Points from the compiled loop (`write_rows`) are formatted in C (compiled_loop.py's library:
c/fast_repr.c, Python's repr in C, tested against Python), several times faster than
Python's formatting and byte for byte the same text; without the library (no gcc) Python formats them."""
from __future__ import annotations

from pathlib import Path

import numpy as np


class CsvSink:
    def __init__(self, path):
        self.path = Path(path)
        self._f = None
        self._order: list[str] = []

    def open(self, system, meta):
        from . import columns
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._order = list(meta["outputs"])
        types = meta.get("output_types", {})
        # float.__repr__ also formats numpy floats as plain numbers; Integer/Boolean columns are ints
        self._fmt = {c: float.__repr__ if all(t == "Real" for t in types.get(c, ["Real"])) else repr
                     for c in self._order}
        self._n = len(columns(meta))
        self._f = open(self.path, "w", encoding="utf-8", newline="\n")
        self._f.write(",".join(["time"] + columns(meta)) + "\n")
        self._out = None                  # the C formatter's output buffer, grown as needed

    def write(self, t, values_by_component):
        parts = [repr(float(t))]
        fmt = self._fmt
        for c in self._order:
            parts.extend(map(fmt[c], values_by_component[c]))
        self._f.write(",".join(parts) + "\n")

    def write_rows(self, times, rows, int_columns=None):
        """Many points (see sinks/__init__.py)."""
        n = len(times)
        if not n:
            return
        times = np.ascontiguousarray(times, dtype=float)
        rows = np.ascontiguousarray(rows, dtype=float).reshape(n, self._n)
        is_int = (np.zeros(self._n, dtype=np.uint8) if int_columns is None
                  else np.ascontiguousarray(int_columns, dtype=np.uint8))
        lib = _library()
        if lib is None:
            for t, row in zip(times.tolist(), rows.tolist()):
                self._f.write(",".join([repr(t)] + [str(int(v)) if i else repr(v) for v, i in zip(row, is_int)])
                              + "\n")
            return
        need = n * (self._n + 1) * 33
        if self._out is None or len(self._out) < need:
            self._out = np.empty(need, dtype=np.uint8)
        used = lib.smsi_csv_rows(times.ctypes.data, rows.ctypes.data, n, self._n, is_int.ctypes.data,
                                 self._out.ctypes.data, need)
        if used < 0:
            raise RuntimeError("results.csv: the C formatter's buffer was too small")
        self._f.write(self._out[:used].tobytes().decode("ascii"))

    def close(self):
        if self._f is not None:
            self._f.close()
            self._f = None


def _library():
    """The compiled loop's library (it holds the formatter), or None if it cannot be had."""
    from ..compiled_loop import LoopUnavailable, library
    try:
        return library()
    except LoopUnavailable:
        return None
