"""What the live view (smsi run --live, sinks/live_sink.py) costs the loop: per tick, with no live view,
with a live view nobody watches, and with a Foxglove client subscribed to every channel.

System: the `smsi` scenario on the native set (plant_c, controller_c, shaper_c, command_c), 1 ms
ticks, so the loop's own cost is small and the live sink's share shows. Every configuration logs to a
MemorySink, so the values are built in all three and the difference is the live sink alone.

1. The loop: run_master's loop_time_s / points for each configuration; rounds alternate the three in
   one process (this machine is shared: absolute times drift) and each round gives a difference to
   the round's own baseline. The client is another process (`live_cost.py --client PORT`: the
   `websockets` package, a test extra), so its reading never takes this process's GIL; the loop starts
   once it has subscribed to every channel.
2. The loop thread's CPU time per tick (time.thread_time from the last sink opened to its close:
   the loop, plus the FMUs' initialisation and clean-up, the same in all three): what the live view
   costs the loop's own thread, whatever the machine's other load.
3. Lateness: the same runs paced by --realtime (RealtimePacer, factor 1): p50 / p99 / max lateness
   without a live view and with a client watching, alternating.

The process runs under SCHED_FIFO (priority 10) where it may (root or CAP_SYS_NICE), as a HIL bench
runs and as tests/hil_harness.py runs the real-time tests: on this shared 2-core machine ordinary
scheduling leaves even an empty paced loop milliseconds late at p99, which hides everything else;
--no-fifo keeps ordinary scheduling. The client process (a viewer) runs with ordinary scheduling.

--loop auto|python|c picks the tick loop (run_master's loop; auto: the compiled loop for this native set,
which hands the sinks blocks of 4096 rows unpaced and one row per block paced: LiveSink.write_rows).

Usage: python bench/live_cost.py [--rounds N] [--stop-time S] [--realtime-stop-time S] [--no-fifo]
                                 [--loop auto|python|c]
Goal (issue 17): at most 1 us per tick added, no added lateness at p99.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from smsi.orchestrate.configure import configure  # noqa: E402
from smsi.orchestrate.fmu_store import ensure_fmus, fmu_dir, load_system  # noqa: E402
from smsi.orchestrate.master import run_master  # noqa: E402
from smsi.orchestrate.native import with_native  # noqa: E402
from smsi.orchestrate.realtime import RealtimePacer  # noqa: E402
from smsi.orchestrate.sinks import MemorySink  # noqa: E402
from smsi.orchestrate.sinks.live_sink import LiveServer, LiveSink  # noqa: E402


def client_main(port: int) -> int:
    """A Foxglove client in its own process: subscribe to everything advertised, read until closed,
    print how many messages came."""
    try:                                   # a viewer is an ordinary program: no real-time priority
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (PermissionError, OSError, AttributeError):
        pass
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect
    count = 0
    end = time.monotonic() + 60
    while True:                            # refused until the run's channels exist (LiveServer.start)
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], compression=None,
                         max_queue=4096)
            break
        except ConnectionRefusedError:
            if time.monotonic() > end:
                raise
            time.sleep(0.01)
    with ws:
        sub = 1
        try:
            while True:
                frame = ws.recv()
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        subs = [{"id": sub + i, "channelId": ch["id"]} for i, ch in enumerate(msg["channels"])]
                        sub += len(subs)
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[0] == 1:
                    struct.unpack_from("<IQ", frame, 1)
                    count += 1
        except ConnectionClosed:
            pass
    print(count, flush=True)
    return 0


class Subscribed:
    """The LiveSink, whose open() returns once every channel has a subscriber (before the loop)."""

    def __init__(self, live: LiveSink):
        self.live = live

    def open(self, system, meta):
        self.live.open(system, meta)
        end = time.monotonic() + 30
        while not all(watched() for watched in self.live._watched):
            if time.monotonic() > end:
                raise RuntimeError("the client did not subscribe within 30 s")
            time.sleep(0.005)

    def write(self, t, values):
        self.live.write(t, values)

    def write_rows(self, times, rows, int_columns=None):
        self.live.write_rows(times, rows, int_columns)

    def close(self):
        self.live.close()


class Stopwatch:
    """The last sink: this thread's CPU time from its open() (every other sink open, the live view
    serving and subscribed) to its close() (the loop, the FMUs' initialisation and clean-up, which
    are the same in every configuration, and the other sinks closed)."""

    def open(self, system, meta):
        self.cpu = time.thread_time()

    def write(self, t, values):
        pass

    def write_rows(self, times, rows, int_columns=None):
        pass

    def close(self):
        self.cpu = time.thread_time() - self.cpu


def one_run(system, config: str, pacer=None, loop: str = "auto") -> tuple[float, float, object]:
    """(wall seconds per tick of the loop, CPU seconds per tick of this thread (Stopwatch), the
    pacer) for one configuration: none, idle (no client), client."""
    gc.collect()        # the garbage of the runs before (every run's MemorySink rows) is not this run's pause
    sinks = [MemorySink()]
    server = client = None
    if config != "none":
        server = LiveServer("127.0.0.1", 0)
        live = LiveSink(server, 50.0, pacer)
        if config == "client":
            client = subprocess.Popen([sys.executable, __file__, "--client", str(server.port)],
                                      stdout=subprocess.PIPE, text=True)
            sinks.append(Subscribed(live))
        else:
            sinks.append(live)
    watch = Stopwatch()
    sinks.append(watch)
    try:
        result = run_master(system, sinks=sinks, pacer=pacer, loop=loop)
    finally:
        if server is not None:
            server.close()
        if client is not None:
            received = int(client.communicate(timeout=30)[0].strip() or 0)
            if received == 0:
                raise RuntimeError("the client received nothing")
    cpu = watch.cpu
    live = getattr(sinks[-2], "live", sinks[-2])
    if getattr(live, "dropped", 0):
        print(f"  ({config}: {live.dropped} points not published: the publisher fell behind)")
    return result.loop_time_s / result.points_logged, cpu / result.points_logged, pacer


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--stop-time", type=float, default=20.0, help="simulated s per unpaced run")
    parser.add_argument("--realtime-stop-time", type=float, default=5.0, help="simulated s per paced run")
    parser.add_argument("--no-fifo", action="store_true", help="ordinary scheduling (see the docstring)")
    parser.add_argument("--loop", choices=("auto", "python", "c"), default="auto", help="the tick loop")
    parser.add_argument("--client", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.client is not None:
        return client_main(args.client)
    scheduling = "ordinary scheduling"
    if not args.no_fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            scheduling = "SCHED_FIFO 10"
        except (PermissionError, OSError, AttributeError):
            scheduling = "ordinary scheduling (SCHED_FIFO not permitted)"

    ensure_fmus()
    system, _ = configure(load_system("smsi"), replace=with_native("smsi", fmu_dir=fmu_dir()),
                          stop_time=args.stop_time)
    configs = ("none", "idle", "client")
    wall = {c: [] for c in configs}
    cpu = {c: [] for c in configs}
    for _ in range(args.rounds):
        for c in configs:
            w, u, _ = one_run(system, c, loop=args.loop)
            wall[c].append(w)
            cpu[c].append(u)
    print(f"smsi scenario, native set, 1 ms ticks, {args.stop_time:g} s simulated per run, MemorySink in all; "
          f"{args.rounds} rounds alternating; medians of the rounds, each against its round's baseline; "
          f"{scheduling}; loop {args.loop}")
    print(f"{'':<36}{'loop wall/tick':>15}{'added':>10}{'ratio':>7}{'loop thread CPU/tick':>23}{'added':>10}")
    for c, label in (("none", "no live view"), ("idle", "--live, no client"),
                     ("client", "--live, a client subscribed to all")):
        added = statistics.median([x - b for x, b in zip(wall[c], wall["none"])])
        ratio = statistics.median([x / b for x, b in zip(wall[c], wall["none"])])
        cpu_added = statistics.median([x - b for x, b in zip(cpu[c], cpu["none"])])
        print(f"{label:<36}{statistics.median(wall[c]) * 1e6:12.2f} us{added * 1e6:+7.2f} us{ratio:7.3f}"
              f"{statistics.median(cpu[c]) * 1e6:20.2f} us{cpu_added * 1e6:+7.2f} us")

    rt_system, _ = configure(load_system("smsi"), replace=with_native("smsi", fmu_dir=fmu_dir()),
                             stop_time=args.realtime_stop_time)
    late = {c: [] for c in ("none", "client")}
    for _ in range(2):
        for c in ("none", "client"):
            _, _, pacer = one_run(rt_system, c, pacer=RealtimePacer(1.0), loop=args.loop)
            late[c].append(pacer.summary())
    print(f"\n--realtime (factor 1), {args.realtime_stop_time:g} s per run, 2 runs each, alternating")
    print(f"{'':<34}{'p50':>10}{'p99':>10}{'max':>12}{'overruns':>10}")
    for c, label in (("none", "no live view"), ("client", "--live, a client watching")):
        for s in late[c]:
            print(f"{label:<34}{s['lateness_p50'] * 1e6:7.1f} us{s['lateness_p99'] * 1e6:7.1f} us"
                  f"{s['lateness_max'] * 1e6:9.0f} us{s['overruns']:10d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
