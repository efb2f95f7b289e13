"""`smsi run` and `smsi compare`: argument parsing over orchestrate.run and orchestrate.plots.

    smsi run [NAME|PATH] --out DIR [--native [--fmi 2|3]] [--replace C=F.fmu ...] [--set C.V=X ...] [--parameters F.ssv]
             [--stop-time S] [--step H] [--algorithm gauss-seidel|jacobi] [--loop auto|python|c] [--no-log] [--no-plots]
             [--animate [--exaggeration X]]
             [--realtime [FACTOR]] [--strict SECONDS] [--rt-priority N] [--live [HOST:]PORT [--live-rate HZ]]
    smsi compare DIR1 DIR2 ... --out FILE.png
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cli_types import live_address, positive_float
from .errors import SmsiError
from .outputs import output_file, output_folder, plot_suffixes
from .cli_types import positive_seconds
from .scenarios import DEFAULT_SCENARIO


def add_run_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "run", help="run a system (scenario name, .ssd, folder or .ssp) and write results into a folder",
        description="Run a co-simulation: DIR/results.mcap, results.csv, summary.json, panels.png.")
    p.add_argument("system", nargs="?", default=DEFAULT_SCENARIO,
                   help=f"bundled scenario name (default: {DEFAULT_SCENARIO}), .ssd file, folder with "
                        f"SystemStructure.ssd, or .ssp")
    p.add_argument("--out", type=output_folder, required=True, metavar="DIR", help="output folder")
    p.add_argument("--replace", action="append", default=[], metavar="C=F.fmu",
                   help="run component C with another FMU (same connectors); repeatable")
    p.add_argument("--native", action="store_true",
                   help="run the native set: every project Python FMU replaced by its C twin (plant_c, "
                        "controller_c, shaper_c, command_c, hil_c, ...); --replace entries win, except one by a "
                        "project Python FMU of another part, which gets its twin (plant=hil.fmu runs hil_c)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=None,
                   help="with --native: the FMI version of the native set (default 2; 3: the FMI 3.0 builds)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="C.V=X",
                   help="set a parameter or input start value, parsed per its declared type; repeatable "
                        "(a later one for the same variable wins)")
    p.add_argument("--parameters", type=Path, metavar="F.ssv",
                   help="parameter set applied over the SSD bindings (names COMPONENT.VARIABLE)")
    p.add_argument("--stop-time", type=positive_seconds, metavar="S")
    p.add_argument("--step", type=positive_seconds, metavar="H", help="base communication step (s)")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"))
    p.add_argument("--loop", choices=("auto", "python", "c"), default="auto",
                   help="which tick loop runs: c (compiled, every FMU native), python, or auto (c when it "
                        "can; summary.json says which ran)")
    p.add_argument("--no-log", action="store_true",
                   help="write no results files (summary.json only, its metrics still computed): for timing runs")
    p.add_argument("--no-plots", action="store_true", help="write no panels.png (results and summary only)")
    p.add_argument("--animate", action="store_true",
                   help="also write DIR/slew.gif: the slew animated, links drawn bent, deflections exaggerated "
                        "by a factor written on each frame (25 frames/s, 640 x 480; docs/arm.md)")
    p.add_argument("--exaggeration", type=positive_float, default=None, metavar="X",
                   help="with --animate: multiply the drawn deflections by X (default: a round factor "
                        "making the largest about 15 %% of the reach)")
    p.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None, metavar="FACTOR",
                   help="pace the communication points on the wall clock, FACTOR simulated seconds per "
                        "second (default 1; hardware in the loop needs 1); SIGINT/SIGTERM end it cleanly")
    p.add_argument("--strict", type=float, default=None, metavar="SECONDS",
                   help="with --realtime: a point later than this ends the run with an error "
                        "(default: catch up, best effort)")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="with --realtime: ask for SCHED_FIFO priority N (1-99) and locked memory; one line "
                        "says what the run got or why not (docs/realtime.md)")
    p.add_argument("--live", type=live_address, default=None, metavar="[HOST:]PORT",
                   help="serve the run's channels live to Foxglove (WebSocket) on HOST:PORT (default host "
                        "127.0.0.1; 0: any free port, printed); see docs/live-view.md")
    p.add_argument("--live-rate", type=positive_float, default=None, metavar="HZ",
                   help="with --live: messages per channel per simulated second (default 50)")
    p.set_defaults(handler=cmd_run)
    return p


def start_live(address, command: str):
    """Bind the live view's server before any work (a port in use is a one-line error here); the run
    prints where it is (live_banner) once it has read the system, whose layout the line names."""
    from .sinks.live_sink import LiveServer
    host, port = address
    return LiveServer(host, port, name=f"smsi {command}")


def live_banner(server, command: str, layout) -> None:
    """'smsi COMMAND: live view on ws://HOST:PORT (... layout: FILE)' on stdout (the chosen port for
    port 0), and a warning line on stderr when the address is not loopback."""
    from .sinks.live_sink import LiveServer, is_loopback_host
    print(f"smsi {command}: live view on {server.url} (Foxglove: Open connection, Foxglove WebSocket; "
          f"layout: {layout})", flush=True)
    if not is_loopback_host(server.host):
        print(f"smsi: warning: --live {LiveServer.where(server.host, server.port)} is not a loopback address: "
              f"anyone who can reach it sees the live view (the server has no authentication)",
              file=sys.stderr, flush=True)


def add_compare_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("compare", help="overlay the four panels of several runs (the paper's Figs. 8-13)")
    p.add_argument("runs", nargs="+", type=Path, metavar="DIR", help="run folders (with results.csv)")
    p.add_argument("--out", type=output_file(allowed=plot_suffixes), required=True, metavar="FILE.png",
                   help="the figure to write (.png, .pdf, .svg, or any format matplotlib writes)")
    p.add_argument("--label", action="append", metavar="TEXT", help="legend label per run, in order")
    p.set_defaults(handler=cmd_compare)
    return p


def cmd_run(args) -> int:
    from .fmu_store import open_system, sources_pinned
    from .run import run
    if args.strict is not None and args.realtime is None:
        raise SmsiError("--strict needs --realtime")
    from .realtime import RealtimePacer, SignalStop
    # SIGINT/SIGTERM end every run at a communication point, its results and summary written
    pacer = RealtimePacer(args.realtime, strict=args.strict) if args.realtime is not None else SignalStop()
    if args.fmi is not None and not args.native:
        raise SmsiError(f"--fmi {args.fmi} needs --native (the Python FMUs are FMI 2.0 only)")
    if args.live_rate is not None and args.live is None:
        raise SmsiError("--live-rate needs --live")
    if args.live is not None and args.no_log:
        raise SmsiError("--live needs the run's channels: it cannot be combined with --no-log")
    if args.animate and args.no_log:
        raise SmsiError("--animate needs the run's results: it cannot be combined with --no-log")
    if args.exaggeration is not None and not args.animate:
        raise SmsiError("--exaggeration needs --animate")
    if args.rt_priority is not None and args.realtime is None:
        raise SmsiError("--rt-priority needs --realtime")
    live = start_live(args.live, "run") if args.live is not None else None
    if args.rt_priority is not None:            # after the live server's thread: it keeps SCHED_OTHER
        from .rt_priority import request
        pacer.rt_priority = request(args.rt_priority)
        print(pacer.rt_priority.line(), flush=True)
    try:
        # the system read (an archive extracted) once, the FMU sources' state stated once
        with pacer.signals(), sources_pinned(), open_system(args.system) as system:
            if live is not None:
                from .sinks.live_sink import layout_for
                live_banner(live, "run", layout_for(system))
            replace = args.replace or None
            if args.native:
                from .native import with_native
                replace = with_native(system, args.replace, fmi=args.fmi or 2)
            result = run(system, args.out, replace=replace, sets=args.sets,
                         parameters=args.parameters, stop_time=args.stop_time, step=args.step,
                         algorithm=args.algorithm, log=not args.no_log, pacer=pacer, loop=args.loop,
                         plots=not args.no_plots, live=live, live_rate=args.live_rate,
                         animate=args.animate, exaggeration=args.exaggeration)
    finally:
        if live is not None:
            live.close()
    s = result.summary
    m = s.get("metrics", {})
    rtf = s.get("realtime_factor")
    line = (f"{s['scenario']}: {s['steps']} steps to t={s['stop_time']:g} s ({s['algorithm']}, "
            f"macro step {s['macro_step']:g} s) in {s['wall_time_s']:.3g} s"
            + (f", {rtf:.3g}x real time" if rtf else ""))
    print(line)
    if m:
        keys = ("hub_final", "hub_overshoot", "settling_time", "tip_peak", "tip_residual_peak",
                "torque_min", "torque_max", "torque_asymmetry")
        if any(k in m for k in keys):
            print("  " + ", ".join(f"{k}={metric_text(k, m[k])}" for k in keys if k in m))
        for i in (1, 2):                     # the two-link arm's joints (metrics.py)
            if f"hub_final{i}" in m:
                print(f"  joint {i}: " + ", ".join(f"{k}{i}={metric_text(k, m[k + str(i)])}" for k in keys
                                                  if k + str(i) in m))
        if "tip_path_error" in m:
            print(f"  tip_path_error={metric_text('tip_path_error', m['tip_path_error'])}")
    if "timing" in s:
        t = s["timing"]
        print(f"  real time x{t['factor']:g}: lateness p50 {t['lateness_p50'] * 1e6:.0f} us, p99 "
              f"{t['lateness_p99'] * 1e6:.0f} us, max {t['lateness_max'] * 1e3:.3g} ms, {t['overruns']} overruns")
    print(f"  results in {args.out}")
    return 0


def metric_text(name: str, value) -> str:
    """A metric as the run's summary line shows it: 4 significant digits; a settling time of None (the
    hub is outside the band at the end of the run) as 'not settled'."""
    if value is None and name == "settling_time":
        return "not settled"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def cmd_compare(args) -> int:
    from .plots import compare
    if args.label and len(args.label) != len(args.runs):
        raise SmsiError(f"compare: {len(args.label)} --label for {len(args.runs)} runs")
    for d in args.runs:
        if not (d / "results.csv").is_file():
            raise SmsiError(f"compare: {d} has no results.csv (run it with logging on)")
    notes: list[str] = []
    out = compare(args.runs, args.out, labels=args.label, notes=notes)
    for note in notes:
        print(f"smsi: warning: {note}", file=sys.stderr)
    print(f"wrote {out}")
    return 0
