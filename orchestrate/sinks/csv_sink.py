"""results.csv: column `time`, then one column per output `COMPONENT.VARIABLE`, one row per
communication point, every float written with repr (shortest text that reads back bit-exact)."""
from __future__ import annotations

from pathlib import Path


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
        self._f = open(self.path, "w", encoding="utf-8", newline="\n")
        self._f.write(",".join(["time"] + columns(meta)) + "\n")

    def write(self, t, values_by_component):
        parts = [repr(float(t))]
        fmt = self._fmt
        for c in self._order:
            parts.extend(map(fmt[c], values_by_component[c]))
        self._f.write(",".join(parts) + "\n")

    def close(self):
        if self._f is not None:
            self._f.close()
            self._f = None
