"""What logging costs per communication point of the `smsi` scenario (native set, 5 s at 1 ms: 5001 points).

Each configuration is one run_master call (configure to the last sink closed); the cost of a sink set is
its run's CPU time (time.process_time: this process alone, so less noisy than the wall clock on a
shared machine) minus the same round's run of the same loop without sinks, divided by the points.
Configurations run interleaved, once per round; medians over the rounds.

  before   the Python loop and the sinks as they were: JSON text per message through mcap's Writer
           (zstd chunks), CSV rows formatted by Python's repr
  after    the compiled loop and the sinks as they are: rows from the loop's buffers, CDR messages laid
           out a chunk at a time (mcap_writer.py, lz4 chunks), CSV formatted in C (c/fast_repr.c)
plus the options measured for the choice: the message encoding (CDR, JSON) and chunk compression
(zstd level 1, lz4, none) of the new writer, the CSV formatter alone, the memory sink alone.
Usage: python bench/logging_speed.py [--rounds N]
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.fmu_store import load_system  # noqa: E402
from smsi.orchestrate.master import run_master  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402
from smsi.orchestrate.sinks import CsvSink, McapSink, MemorySink  # noqa: E402


class OldMcapSink:
    """The MCAP sink as it was before the compiled loop (one JSON text per message, mcap's Writer)."""

    def __init__(self, path):
        self.path = Path(path)

    def open(self, system, meta):
        from mcap.writer import CompressionType, Writer
        self._f = open(self.path, "wb")
        self._w = Writer(self._f, compression=CompressionType.ZSTD)
        self._w.start(profile="", library="smsi")
        self._channels = {}
        for comp, names in meta["outputs"].items():
            if not names:
                continue
            schema = {"title": comp, "type": "object", "properties": {n: {"type": "number"} for n in names}}
            sid = self._w.register_schema(name=f"smsi.{comp}", encoding="jsonschema", data=json.dumps(schema).encode())
            cid = self._w.register_channel(topic=comp, message_encoding="json", schema_id=sid)
            text = "{" + ", ".join(json.dumps(n) + ": %s" for n in names) + "}"
            self._channels[comp] = (cid, text)
        self._seq = 0

    def write(self, t, values_by_component):
        ns = int(round(t * 1e9))
        for comp, (cid, text) in self._channels.items():
            values = values_by_component[comp]
            if all(map(math.isfinite, values)):
                data = (text % tuple(map(float.__repr__, values))).encode()
            add = self._w.add_message
            add(cid, ns, data, ns, self._seq)
        self._seq += 1

    def close(self):
        self._w.finish()
        self._f.close()


class PythonCsvSink(CsvSink):
    """The CSV sink fed one point at a time (Python's repr per value): what the Python loop gets."""
    write_rows = None


def configurations(d: Path):
    return [
        ("before: MCAP (JSON) + CSV + memory", "python",
         lambda: [OldMcapSink(d / "a.mcap"), CsvSink(d / "a.csv"), MemorySink()]),
        ("after: MCAP (CDR, lz4) + CSV + memory", "c",
         lambda: [McapSink(d / "b.mcap"), CsvSink(d / "b.csv"), MemorySink()]),
        ("  MCAP CDR, zstd level 1", "c", lambda: [McapSink(d / "c.mcap", compression="zstd")]),
        ("  MCAP CDR, lz4", "c", lambda: [McapSink(d / "c.mcap", compression="lz4")]),
        ("  MCAP CDR, no compression", "c", lambda: [McapSink(d / "c.mcap", compression="none")]),
        ("  MCAP JSON, lz4 (new writer)", "c", lambda: [McapSink(d / "c.mcap", encoding="json")]),
        ("  MCAP JSON through mcap's Writer", "c", lambda: [OldMcapSink(d / "c.mcap")]),
        ("  CSV formatted in C", "c", lambda: [CsvSink(d / "c.csv")]),
        ("  CSV formatted by Python (repr)", "c", lambda: [PythonCsvSink(d / "c.csv")]),
        ("  memory (metrics, --no-log)", "c", lambda: [MemorySink()]),
    ]


def cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    system = load_system("smsi")
    replace = with_native("smsi")
    points = None
    with tempfile.TemporaryDirectory(prefix="smsi_logbench_") as tmp:
        configs = configurations(Path(tmp))
        cost = {name: [] for name, *_ in configs}
        sizes = {}
        for r in range(args.rounds + 1):                   # round 0 warms up
            base = {loop: cpu(lambda: run_master(system, replace=replace, loop=loop)) for loop in ("c", "python")}
            for name, loop, make in configs:
                sinks = make()
                seconds = cpu(lambda: run_master(system, sinks=sinks, replace=replace, loop=loop))
                points = 5001
                if r:
                    cost[name].append((seconds - base[loop]) / points * 1e6)
                for s in sinks:
                    p = getattr(s, "path", None)
                    if p is not None and p.exists():
                        sizes[name] = sizes.get(name, 0) + p.stat().st_size
                        p.unlink()
    print(f"smsi scenario, native set, {points} points; logging cost per point (CPU), median of {args.rounds} rounds")
    first = statistics.median(cost[configs[0][0]])
    print(f"{'sinks':<42}{'us/point':>10}{'vs before':>11}{'file(s) kB':>12}")
    for name, *_ in configs:
        c = statistics.median(cost[name])
        size = sizes.get(name, 0) / (args.rounds + 1) / 1024
        print(f"{name:<42}{c:10.2f}{first / c if c > 0 else float('inf'):10.1f}x{size:12.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
