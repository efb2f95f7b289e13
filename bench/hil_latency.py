"""Hardware-in-the-loop latency on loopback: one exchange's round trip, and the pacing's lateness.

  1. protocol cost in one process: encode COMMAND + rig screens it + encodes REPORT + adapter decodes it
  2. round trip of one exchange (adapter COMMAND -> REPORT), against `smsi rig` (Python) and against the
     C test rig on fmus/hil/c (tests/c/hil_test_rig.c, built here with gcc -O2), paced at 1 kHz
  3. lateness of the communication points (RealtimePacer), 10 s runs at 200 Hz and 1 kHz: pacing
     alone, pacing + one exchange with `smsi rig` per point, and the whole `smsi run smsi --realtime
     --replace plant=hil.fmu` at 1 kHz (MCAP + CSV logged)

Reports p50 / p99 / max and the load average (this machine is shared: figures are only comparable
within one run of this script). Usage: python bench/hil_latency.py [--seconds 10]; prefix it with
`chrt -f 50` (SCHED_FIFO, inherited by the rigs it starts) to see what real-time scheduling buys.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from smsi.fmus.hil import protocol as p  # noqa: E402
from smsi.fmus.hil.adapter import RigClient  # noqa: E402
from smsi.fmus.hil.rig_link import RigLink  # noqa: E402
from smsi.orchestrate.realtime import RealtimePacer  # noqa: E402

KEY = "bench key"


def stats(values_s) -> str:
    v = np.asarray(values_s) * 1e6
    return f"p50 {np.percentile(v, 50):8.1f} us   p99 {np.percentile(v, 99):8.1f} us   max {v.max():9.1f} us"


def protocol_cost() -> float:
    key = KEY.encode()
    link = RigLink(key, tick_ns=1_000_000, watchdog_ns=10 * 10 ** 9)
    link.receive(p.encode(key, p.Hello(0), session=9, sequence=1, time_ns=time.monotonic_ns()), time.monotonic_ns())
    welcome = p.decode(key, link.reply())
    seq = [1]

    def one():
        seq[0] += 1
        c = p.encode(key, p.Command(welcome.header.time_ns, 1.0, 0.0, 0.001), session=link.session,
                     sequence=seq[0], time_ns=time.monotonic_ns())
        link.receive(c, time.monotonic_ns())
        p.decode(key, link.reply())
    n = 5000
    return timeit.timeit(one, number=n) / n


class Process:
    def __init__(self, cmd):
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        line = self.proc.stdout.readline()
        self.port = int(line.split("listening on ")[1].split()[0].rsplit(":", 1)[1])

    def stop(self):
        self.proc.terminate()
        self.proc.wait(10)


def python_rig(*options) -> Process:
    return Process([sys.executable, "-m", "smsi.orchestrate.cli", "rig", "--port", "0", "--key", KEY, "--ideal",
                    "--watchdog", "500", *options])


def c_rig(tmp: Path) -> Process | None:
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    exe = tmp / "c_rig"
    pair = ROOT / "fmus" / "hil" / "c"
    subprocess.run([gcc, "-std=c99", "-O2", f"-I{pair}", str(pair / "smsi_rig_link.c"),
                    str(ROOT / "tests" / "c" / "hil_test_rig.c"), "-o", str(exe), "-lm"], check=True)
    return Process([str(exe), "0", KEY, "600"])


def round_trips(port: int, n: int = 5000) -> list[float]:
    client = RigClient("127.0.0.1", port, KEY.encode(), timeout=0.05, max_missed=10 ** 6)
    client.connect()
    out = []
    pacer = RealtimePacer(1.0)
    for k in range(n):
        pacer.wait_until(k * 0.001)
        client.exchange(0.0, k * 0.001, 0.001)
        out.append(client.rtt_s)
    client.close()
    return out


def paced(rate: float, seconds: float, port: int | None) -> tuple[list[float], int]:
    pacer = RealtimePacer(1.0)
    client = None
    if port is not None:
        client = RigClient("127.0.0.1", port, KEY.encode(), timeout=0.05, max_missed=10 ** 6)
        client.connect()
    h = 1.0 / rate
    for k in range(int(seconds * rate) + 1):
        pacer.wait_until(k * h)
        if client is not None:
            client.exchange(0.0, k * h, h)
    if client is not None:
        client.close()
    return list(pacer.lateness)[1:], pacer.overruns


def full_run(seconds: float, port: int, tmp: Path, log: bool) -> dict:
    from smsi.orchestrate.build import build_all
    fmus = tmp / "fmus"                         # the Python FMUs the run needs, hil.fmu among them
    if not (fmus / "hil.fmu").exists():
        build_all(fmus, parts=("command", "shaper", "controller", "plant", "hil"))
    out = tmp / "run"
    cmd = [sys.executable, "-m", "smsi.orchestrate.cli", "run", "smsi", "--out", str(out), "--stop-time",
           str(seconds), "--realtime", "--replace", f"plant={fmus / 'hil.fmu'}", "--set",
           f"plant.port={port}", "--set", f"plant.key={KEY}", "--set", "plant.timeout=0.02"] + ([] if log else ["--no-log"])
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "SMSI_FMU_DIR": str(fmus)})
    if done.returncode:
        raise SystemExit(f"hil_latency: the smsi run failed: {done.stderr.strip()}")
    return json.loads((out / "summary.json").read_text())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"1. protocol, one process: COMMAND encode + rig screen + REPORT encode + decode: "
          f"{protocol_cost() * 1e6:.1f} us")
    with tempfile.TemporaryDirectory(prefix="smsi_hil_bench_") as tmp:
        tmp = Path(tmp)
        rig = python_rig()
        try:
            print(f"2. round trip of one exchange at 1 kHz, 5000 exchanges")
            print(f"   Python adapter <-> smsi rig (Python)    {stats(round_trips(rig.port))}")
            crig = c_rig(tmp)
            if crig is not None:
                try:
                    print(f"   Python adapter <-> C rig (fmus/hil/c)   {stats(round_trips(crig.port))}")
                finally:
                    crig.stop()
            print(f"3. lateness of the communication points, {args.seconds:g} s runs")
            for rate in (200.0, 1000.0):
                late, over = paced(rate, args.seconds, None)
                print(f"   {rate:6.0f} Hz, pacing only                 {stats(late)}   overruns {over}")
                late, over = paced(rate, args.seconds, rig.port)
                print(f"   {rate:6.0f} Hz, pacing + one rig exchange   {stats(late)}   overruns {over}")
            for log in (False, True):
                s = full_run(args.seconds, rig.port, tmp, log)["timing"]
                what = "MCAP + CSV" if log else "--no-log  "
                print(f"     1000 Hz, smsi run smsi --realtime, hil.fmu, {what}: p50 {s['lateness_p50'] * 1e6:8.1f} us   "
                      f"p99 {s['lateness_p99'] * 1e6:8.1f} us   max {s['lateness_max'] * 1e6:9.1f} us   "
                      f"overruns {s['overruns']}")
        finally:
            rig.stop()
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
