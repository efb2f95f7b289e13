"""`smsi rig`: run the rig emulator (orchestrate/rig/) until SIGINT or SIGTERM.

    smsi rig --host 127.0.0.1 --port P [--plant link|arm [--port2 P2]] (--key K | --insecure-no-key)
             [--rate 1000] [--watchdog 50]
             [--max-age 5] [--latch-file F] [--ideal]
             [--counts-per-rev N] [--tach-noise S] [--tip-latency S] [--torque-limit U]
             [--limit-angle RAD] [--seed N] [--set NAME=VALUE ...] [--events F] [--trace F] [--duration S]
             [--live [HOST:]PORT [--live-rate HZ]]

Prints one line when it listens (and, with --insecure-no-key, a warning line on stderr first)
("smsi rig: listening on HOST:PORT ..."; with --port 0 that is where the chosen port is read), then,
with --live, the live view's ("smsi rig: live view on ws://..."; rig/live_view.py). The plant
parameters are the plant FMU's (--set length=0.6, same names and
types, e.g. formulation=rigid-eq20).
"""
from __future__ import annotations

import math
import os
import signal
import sys
from pathlib import Path

from .errors import SmsiError
from .cli_types import live_address, positive_float, udp_port
from .outputs import output_file


def add_rig_parser(sub) -> None:
    from .rig.sensors import SensorConfig
    d = SensorConfig()
    p = sub.add_parser("rig", help="emulate the paper's rig behind the rig link (hardware in the loop)",
                       description="Run a flexible link in real time behind the rig link: the adapter "
                                   "(hil.fmu) connects to it. Stops on SIGINT/SIGTERM (torque zero).")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; any other needs a key)")
    p.add_argument("--port", type=udp_port, default=50111, help="UDP port (default 50111; 0: any free port)")
    p.add_argument("--plant", choices=("link", "arm"), default="link",
                   help="what the rig carries: link (the single flexible link, default) or arm (the two-link "
                        "arm, one rig link per joint: joint 1 on --port, joint 2 on --port2; docs/arm.md)")
    p.add_argument("--port2", type=udp_port, default=None,
                   help="with --plant arm: joint 2's UDP port (default --port + 1; 0, or with --port 0: any "
                        "free port, printed)")
    p.add_argument("--arm-model", choices=("auto", "c", "python"), default="auto",
                   help="with --plant arm: step arm_c.fmu (c: about 10 us a step), the Python math (python: "
                        "about 0.6 ms, on time at 1 kHz only on a free core) or c when it can be built (auto)")
    p.add_argument("--key", default="",
                   help="shared secret, at least 16 bytes: env:NAME (an environment variable), file:PATH "
                        "(mode 0600), or the text itself (visible in ps)")
    p.add_argument("--insecure-no-key", action="store_true",
                   help="no key: the link is unauthenticated (anyone on this machine can command the motor); "
                        "loopback only, and the adapter must set insecure_no_key=true too")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="tick rate (default 1000 Hz)")
    p.add_argument("--watchdog", type=float, default=50.0, metavar="MS",
                   help="zero torque and latch a fault after this long without a valid command (default 50 ms)")
    p.add_argument("--max-age", type=float, default=5.0, metavar="MS",
                   help="drop a command older than this when it arrives, as late (default 5 ms, five periods "
                        "of a 1 ms step; shorter than the watchdog)")
    p.add_argument("--latch-file", type=Path, default=None, metavar="F",
                   help="where a latched fault persists across restarts of the rig (default "
                        "$XDG_STATE_HOME/smsi/rig-HOST-PORT.latch, ~/.local/state when unset; with --port 0 "
                        "none: a rig on a port the system chooses is a new rig each time, its latch lasts "
                        "while it runs)")
    p.add_argument("--ideal", action="store_true",
                   help="ideal sensors and actuator: no quantisation, noise, latency, saturation or limit switch")
    p.add_argument("--counts-per-rev", type=int, default=None, metavar="N",
                   help=f"encoder counts per revolution (default {d.counts_per_rev}; 0: ideal)")
    p.add_argument("--tach-noise", type=float, default=None, metavar="RAD/S",
                   help=f"tachometer noise standard deviation (default {d.tach_noise})")
    p.add_argument("--tip-latency", type=float, default=None, metavar="S",
                   help=f"latency of the tip measurement (default {d.tip_latency} s)")
    p.add_argument("--torque-limit", type=float, default=None, metavar="U",
                   help=f"amplifier saturation, in the plant's torque units (default {d.torque_limit:g}; inf: none)")
    p.add_argument("--limit-angle", type=float, default=None, metavar="RAD",
                   help=f"limit switches at +-this hub angle cut the motor (default {d.limit_angle:g}; inf: none)")
    p.add_argument("--seed", type=int, default=None, help=f"tachometer noise seed (default {d.seed})")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                   help="a plant parameter, as the plant FMU names it (length=0.6); repeatable")
    p.add_argument("--events", type=output_file(), metavar="F.jsonl",
                   help="append events (sessions, faults) to this file")
    p.add_argument("--trace", type=output_file(), metavar="F.csv", help="write one row per tick to this file")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds")
    p.add_argument("--live", type=live_address, default=None, metavar="[HOST:]PORT",
                   help="serve the rig's own view to Foxglove (WebSocket) on HOST:PORT (default host 127.0.0.1; "
                        "0: any free port, printed): applied torque, sensors, watchdog, counters, faults")
    p.add_argument("--live-rate", type=positive_float, default=None, metavar="HZ",
                   help="with --live: messages per channel per second (default 50)")
    p.set_defaults(handler=cmd_rig)


def plant_values(sets, plant: str = "link") -> dict:
    """name -> value from 'NAME=VALUE' strings, each checked against the plant FMU's declaration
    (plant.fmu's, or arm.fmu's for the arm)."""
    if plant == "arm":
        from smsi.fmus.arm.interface import INTERFACE
    else:
        from smsi.fmus.plant.interface import INTERFACE
    params = {v.name: v for v in INTERFACE.of("parameter")}
    out = {}
    for item in sets:
        name, eq, text = item.partition("=")
        name, text = name.strip(), text.strip()
        if not eq or not name:
            raise SmsiError("--set: expected NAME=VALUE, got an item without a name or '='")
        v = params.get(name)
        if v is None:
            # the value is not shown: a mistyped name may be a secret's
            raise SmsiError(f"--set {name}=...: the plant has no parameter '{name}'; known: {', '.join(params)}")
        try:
            if v.type == "Real":
                value = float(text)
            elif v.type == "Integer":
                value = int(text)
            elif v.type == "Boolean":
                value = {"true": True, "false": False, "1": True, "0": False}[text.lower()]
            elif v.type == "Enumeration":
                if v.enumeration.value_of(text) is None:
                    raise ValueError
                value = text
            else:
                value = text
        except (ValueError, KeyError):
            known = f" (one of {', '.join(v.enumeration.names())})" if v.type == "Enumeration" else ""
            raise SmsiError(f"--set {item}: '{name}' is {v.type}{known}, got {text!r}") from None
        out[name] = value
    return out


def default_latch_file(host: str, port: int) -> Path | None:
    """Where a rig at HOST:PORT keeps its latched fault unless --latch-file says otherwise; None for port 0:
    every rig on a system-chosen port would otherwise share (and inherit) one file named for port 0."""
    if port == 0:
        return None
    state = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    safe = "".join(c if c.isalnum() or c in ".-" else "_" for c in host)
    return Path(state) / "smsi" / f"rig-{safe}-{port}.latch"


def rig_config(args):
    from smsi.fmus.hil.keys import KeyReferenceError, resolve_key
    from .rig.emulator import RigConfig
    from .rig.sensors import IDEAL, SensorConfig

    base = IDEAL if args.ideal else SensorConfig()
    changes = {k: getattr(args, k) for k in ("counts_per_rev", "tach_noise", "tip_latency", "torque_limit",
                                             "limit_angle", "seed") if getattr(args, k) is not None}
    sensors = SensorConfig(**{**base.__dict__, **changes})
    try:
        key = resolve_key(args.key)
    except KeyReferenceError as e:
        raise SmsiError(f"--key: {e}") from None
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise SmsiError(f"--duration must be positive, got {args.duration!r}")
    if args.port2 is not None and args.plant != "arm":
        raise SmsiError("--port2 needs --plant arm (joint 2's link)")
    if args.arm_model != "auto" and args.plant != "arm":
        raise SmsiError("--arm-model needs --plant arm")
    latch = args.latch_file or default_latch_file(args.host, args.port)
    return RigConfig(host=args.host, port=args.port, key=key, insecure_no_key=args.insecure_no_key,
                     max_age=args.max_age / 1000.0, latch_file=latch, rate=args.rate, watchdog=args.watchdog / 1000.0,
                     sensors=sensors, plant=plant_values(args.sets, args.plant), events=args.events,
                     trace=args.trace, duration=args.duration, plant_kind=args.plant, port2=args.port2,
                     arm_model=args.arm_model)


def p_fault(code: int) -> str:
    from smsi.fmus.hil.protocol import FAULT_NAMES
    return FAULT_NAMES.get(code, str(code))


def cmd_rig(args) -> int:
    config = rig_config(args)
    if args.live_rate is not None and args.live is None:
        raise SmsiError("--live-rate needs --live")
    if args.live is not None and config.plant_kind == "arm":
        raise SmsiError("--live shows the single link's rig view: not available with --plant arm (use --trace)")
    server = None
    if args.live is not None:
        from .sinks.live_sink import LiveServer
        server = LiveServer(*args.live, name="smsi rig")      # reserved now: a port in use stops here
    try:
        return _serve(args, config, server)
    finally:
        if server is not None:
            server.close()


def _serve(args, config, server) -> int:
    from .realtime import reduce_timer_slack
    from .rig.emulator import RigEmulator, RigError
    try:
        if config.plant_kind == "arm":
            from .rig.arm_emulator import ArmRigEmulator
            rig = ArmRigEmulator(config)
        else:
            rig = RigEmulator(config)
    except RigError as e:
        raise SmsiError(str(e)) from None
    view = None
    if server is not None:
        from .rig.live_view import RigLiveView
        from .sinks.live_sink import DEFAULT_RATE
        view = RigLiveView(server, args.live_rate or DEFAULT_RATE, rig_rate=config.rate)
        rig.monitor = view
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: rig.stop())
    reduce_timer_slack()
    host, port = rig.address
    if config.insecure_no_key:
        print(f"smsi rig: warning: --insecure-no-key: the link on {host}:{port} is UNAUTHENTICATED: anyone on "
              f"this machine can command the motor", file=sys.stderr, flush=True)
    if rig.restored:
        print(f"smsi rig: a fault latched in an earlier run is still latched ({p_fault(rig.restored)}, from "
              f"{rig.latch_file}): torque is zero until an adapter connects with reset_fault=true",
              file=sys.stderr, flush=True)
    s = config.sensors
    what = "ideal sensors" if args.ideal and not any(
        getattr(args, k) is not None for k in ("counts_per_rev", "tach_noise", "tip_latency", "torque_limit",
                                               "limit_angle")) else (
        f"encoder {s.counts_per_rev or 'ideal'} counts/rev, tachometer noise {s.tach_noise:g} rad/s, "
        f"tip latency {s.tip_latency:g} s, torque limit {s.torque_limit:g}, limit angle {s.limit_angle:g} rad")
    if config.plant_kind == "arm":
        h2, p2 = rig.addresses[1]
        what = f"two-link arm ({rig.plant.name}), joint 2 on {h2}:{p2}; " + what
    print(f"smsi rig: listening on {host}:{port} ({config.rate:g} Hz, watchdog {config.watchdog * 1000:g} ms, "
          f"max age {config.max_age * 1000:g} ms, {'key' if config.key else 'NO KEY (unauthenticated)'}, "
          f"latch {rig.latch_file or 'in memory only'}; {what})", flush=True)
    if view is not None:
        from .cli_run import live_banner
        from .sinks.live_sink import RIG_LAYOUT
        live_banner(server, "rig", RIG_LAYOUT)
    try:
        rig.run()
    finally:
        if view is not None:
            view.close()
    c = rig.link.counters
    print(f"smsi rig: stopped; datagrams sent {c.sent}, received {c.received}, dropped {c.dropped}, "
          f"tick overruns {rig.overruns}", flush=True)
    return 0
