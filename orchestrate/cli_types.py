"""argparse types for values the command line takes, checked when the arguments are parsed (one line,
exit 2, through cli.OneLineParser): numbers that must be finite, times that must be positive, UDP ports,
the live view's [HOST:]PORT. Paths are in outputs.py."""
from __future__ import annotations

import argparse
import math


def finite_float(text: str) -> float:
    """A float that is neither NaN nor infinite (a NaN step or level would print NaN results)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def positive_seconds(text: str) -> float:
    """A finite time > 0 (--stop-time, --step): refused here, naming the flag, not later by the time
    grid, which could only name the SSD."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return value


def udp_port(text: str) -> int:
    """0..65535 (0: any free port); the socket layer would wrap a larger number silently."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be in 0..65535 (0: any free port), got {port}")
    return port


def live_address(text: str) -> tuple[str, int]:
    """`PORT`, `HOST:PORT` or `[IPv6]:PORT` -> (host, port); the host defaults to 127.0.0.1 (loopback:
    any other address is served only when written out). Port 0: one the server chooses (printed)."""
    host, sep, port_text = text.strip().rpartition(":")
    if not sep:
        host = ""
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:
        raise argparse.ArgumentTypeError(f"{text!r}: write an IPv6 address in brackets, e.g. [::1]:8765")
    if sep and not host:
        raise argparse.ArgumentTypeError(f"{text!r}: no host before ':' (give PORT alone for 127.0.0.1)")
    try:
        port = int(port_text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not [HOST:]PORT") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535 (0: any free port), got {port}")
    return host or "127.0.0.1", port


def positive_float(text: str) -> float:
    """A finite number > 0 (a rate, a period)."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value
