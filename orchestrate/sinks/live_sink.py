"""The live view: a Foxglove WebSocket server (the `foxglove-sdk` package) carrying a run's channels as
results.mcap has them (channels.py: the same topics, schema names, JSON schemas with units, message
text and times), decimated for viewing.

    server = LiveServer("127.0.0.1", 8765)      # reserves the port now: in use fails here, before any work
    run(system, out, live=server, live_rate=50) # run.py adds a LiveSink(server, rate, pacer); its open()
                                                # creates the channels, then serves them (LiveServer)
    server.close()                              # clients disconnected, the listening socket closed

Decimation: every max(1, round(1 / (rate * base_step)))-th communication point is due (50 Hz of
simulated time by default: every 20th point of a 1 kHz loop), starting with the first, on every
channel alike, so each message equals the MCAP's at the same log time; a due point is skipped when
the last one went out less than half a period ago on the wall clock, so an unpaced run far faster
than real time sends at most 2 x rate messages per wall-clock second and channel (a --realtime run
at factor 1 publishes every due point). /timing (real-time runs) is decimated alike; /log (the run's
fault) is not.

The compiled tick loop (compiled_loop.py) hands the sinks blocks of rows (write_rows: up to 4096 points
unpaced, one point per call when paced): the countdown runs over the block's rows alike, so the same
points are due as from the Python loop's write() per point. Of a block's due points, as many are sent
as the wall clock allows since the last one sent (one per half period, at least one when none has been
sent yet), spread evenly over the block, each with its own time and values: an unpaced compiled run too
sends at most about 2 x rate messages per wall-clock second and channel, a paced one every due point.

The loop never waits for a client: a point not due costs a countdown; a due one a check for a
subscriber (the SDK's has_sinks, per channel) and, only if there is one, a copy of the values handed
to the sink's publisher thread (a deque and an Event). That thread encodes the messages and logs them
to the SDK, whose own threads send them (each client has a bounded queue whose oldest messages are
dropped when the client does not read: the SDK's message_backlog_size). Handing a Foxglove log() call
to another thread matters: it costs 10-40 us of wall time per message (waking the SDK's I/O thread),
too much for a 1 kHz loop's tick. If the publisher falls PENDING points behind (an unpaced run far
faster than real time), further points are not published (counted in `dropped`). bench/live_cost.py
measures all of it.

The SDK runs one process-wide I/O runtime (two threads, a few file descriptors) from the first server
started until the process exits; LiveServer.close() stops this server's socket and connections, not
that runtime; LiveSink.close() ends the publisher thread after publishing what is pending.
"""
from __future__ import annotations

import errno
import math
import sys
from pathlib import Path
import threading
from collections import deque
from time import monotonic as _monotonic

from ..errors import SmsiError
from .channels import (TIMING_PROPERTIES, TIMING_TOPIC, component_channels, extra_channel,
                       log_channel, log_message, sim_time_ns, timing_message)

DEFAULT_RATE = 50.0          # Hz per channel
# the Foxglove layout opening on the paper's four panels, the timing and the faults (docs/live-view.md)
LAYOUT = Path(__file__).resolve().parent.parent / "layouts" / "live-view.json"
RIG_LAYOUT = LAYOUT.with_name("rig-live-view.json")          # smsi rig --live's
ARM_LAYOUT = LAYOUT.with_name("arm-live-view.json")          # the two-link arm's joints and tip path
DEFAULT_HOST = "127.0.0.1"
PENDING = 10_000             # points handed to the publisher thread and not yet published, at most


def layout_for(system) -> Path:
    """The layout a run's live view opens on: the arm's for a system with both joints' hub angles
    (metrics.is_arm over its connectors, as the run's columns will be named), else the single link's."""
    from ..metrics import is_arm

    names = {f"{name}.{c.name}" for name, comp in system.components.items() for c in comp.connectors}
    return ARM_LAYOUT if is_arm(names) else LAYOUT


def is_loopback_host(host: str) -> bool:
    """True for a host name or address that stays on this machine (127.0.0.0/8, ::1, localhost)."""
    import ipaddress
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class LiveServer:
    """One Foxglove WebSocket server with its own SDK context (so two servers in a process, or a
    server and the SDK's other sinks, never see each other's channels).

    Constructing it reserves the address (a socket bound, not listening: a port in use fails here;
    .port is the chosen one for port 0); start(specs) creates the channels and only then serves
    them. The order matters: foxglove-sdk advertises a channel created while a client is connected
    before recording it for that client, and a client answering at once is told 'Unknown channel
    ID' and never gets that channel (seen with 0.30.3); a client that connects once the channels
    exist is sent them all before its messages are read. Until start() a client is refused (the
    Foxglove app tries again by itself)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 8765, name: str = "smsi"):
        self.host, self.name = host, name
        self.context = None
        self._server = None
        self._channels: list = []
        self._reserved = _reserve(host, port)
        self.port = self._reserved.getsockname()[1]

    @staticmethod
    def where(host: str, port: int) -> str:
        return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"

    @property
    def url(self) -> str:
        return f"ws://{self.where(self.host, self.port)}"

    def start(self, specs) -> list:
        """Serve `specs` (channels.ChannelSpec): one foxglove Channel each, JSON messages with the
        spec's schema name and JSON schema, in order. A second start() serves a new set (the clients
        of the first are disconnected: they reconnect)."""
        import foxglove
        if self._server is not None:
            self._stop()
        self.context = foxglove.Context()
        self._channels = [foxglove.Channel(spec.topic, message_encoding="json", context=self.context,
                                           schema=foxglove.Schema(name=spec.schema_name, encoding="jsonschema",
                                                                  data=spec.schema))
                          for spec in specs]
        if self._reserved is not None:
            self._reserved.close()
            self._reserved = None
        try:
            self._server = foxglove.start_server(name=self.name, host=self.host, port=self.port,
                                                 context=self.context)
        except RuntimeError as e:           # another process took the port between reserving and now
            self.close()
            reason = str(e).removeprefix("FoxgloveError: ")
            raise SmsiError(f"--live {self.where(self.host, self.port)}: cannot serve the live view there: "
                            f"{reason}") from None
        return list(self._channels)

    def _stop(self) -> None:
        channels, self._channels = self._channels, []
        for ch in channels:
            ch.close()
        if self._server is not None:
            self._server.stop()
            self._server = None
            _wait_until_released(self.host, self.port)

    def close(self) -> None:
        """Unadvertise every channel, disconnect the clients, close the socket (returns once it is
        closed: the same port can be served again at once); idempotent."""
        self._stop()
        if self._reserved is not None:
            self._reserved.close()
            self._reserved = None

    def __enter__(self) -> "LiveServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _reserve(host: str, port: int):
    """A TCP socket bound to (host, port) with SO_REUSEADDR as the SDK binds (so a port held only by
    connections closing is not 'in use'), not listening; SmsiError naming the address if it cannot."""
    import socket
    where = LiveServer.where(host, port)
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except OSError as e:
        raise SmsiError(f"--live {where}: cannot resolve {host}: {e.strerror or e}") from None
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
    except OSError as e:
        sock.close()
        reason = "address already in use" if e.errno == errno.EADDRINUSE else (e.strerror or str(e))
        raise SmsiError(f"--live {where}: cannot serve the live view there: {reason}") from None
    return sock


def _wait_until_released(host: str, port: int, timeout: float = 2.0) -> None:
    """The SDK's stop() closes the listening socket on its own threads some ms later; wait for it: a
    socket bound with SO_REUSEADDR cannot take the address while a listener holds it."""
    import socket
    import time
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except OSError:
        return
    end = time.monotonic() + timeout
    while True:
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(address)
                return
            except OSError:
                if time.monotonic() > end:
                    return
        time.sleep(0.002)


class Publisher:
    """A thread calling publish(item) for every item submit() hands it, in order: what a loop that
    must not wait (a run's, the rig's) uses to get messages encoded and logged elsewhere. submit()
    is a deque append and an Event set; past PENDING items not yet published it refuses (counted in
    `dropped`). close() publishes what is pending, then ends the thread. If publish() raises, the
    view stops (the loop does not) and close() prints one warning line."""

    def __init__(self, publish, name: str = "smsi-live-view"):
        self._publish = publish
        self.dropped = 0
        self.error: Exception | None = None   # the first publish() failure: nothing published after it
        self._pending: deque = deque()
        self._wake = threading.Event()
        self._closing = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, item, force: bool = False) -> bool:
        if not force and len(self._pending) >= PENDING:
            self.dropped += 1
            return False
        self._pending.append(item)
        self._wake.set()
        return True

    def _run(self) -> None:
        pending, wake, publish = self._pending, self._wake, self._publish
        while True:
            wake.wait()
            wake.clear()
            while pending:
                item = pending.popleft()
                if self.error is None:
                    try:
                        publish(item)
                    except Exception as e:  # the view stops; the run or the rig goes on (close() says so)
                        self.error = e
            if self._closing:
                return

    def close(self) -> None:
        """Publish what is pending, end the thread; a failure of the view is one warning line."""
        if self._thread is not None:
            self._closing = True
            self._wake.set()
            self._thread.join()
            self._thread = None
            if self.error is not None:
                print(f"smsi: warning: the live view stopped publishing: {type(self.error).__name__}: "
                      f"{self.error}", file=sys.stderr, flush=True)


class LiveSink:
    """The run's channels on a LiveServer, every `stride`-th point, published by its own thread (see
    the module docstring)."""

    def __init__(self, server: LiveServer, rate: float = DEFAULT_RATE, pacer=None):
        self.server = server
        self.rate = check_rate(rate)
        self.pacer = pacer if hasattr(pacer, "timing_sink") else None      # a real-time run: /timing
        self.stride = 1
        self._countdown = 1
        self._min_gap = 0.5 / self.rate    # s of wall-clock time between two published points, at least
        self._last_wall = -math.inf
        self._channels: list = []          # (foxglove Channel, encoder), one per component
        self._components: list[str] = []
        self._spans: list[tuple[int, int, tuple | None]] = []   # per component: row columns, int flags
        self._watched: list = []           # has_sinks of every channel but /log
        self._timing = None
        self._log = None
        self._publisher: Publisher | None = None

    @property
    def dropped(self) -> int:
        """Due points not published: the publisher thread was PENDING points behind."""
        return self._publisher.dropped if self._publisher is not None else 0

    def open(self, system, meta):
        self.stride = max(1, round(1.0 / (self.rate * meta["base_step"])))
        self._countdown = 1                                   # the first point is published
        self._last_wall = -math.inf
        specs = component_channels(meta)
        extra = [extra_channel(TIMING_TOPIC, TIMING_PROPERTIES)] if self.pacer is not None else []
        channels = self.server.start(specs + extra + [log_channel()])
        self._channels = [(ch, spec.encode) for ch, spec in zip(channels, specs)]
        self._components = [spec.component for spec in specs]
        self._spans = [(spec.first_column, spec.first_column + len(spec.names),
                        spec.int_fields if any(spec.int_fields) else None) for spec in specs]
        self._timing = channels[len(specs)] if extra else None
        self._log = channels[-1]
        self._watched = [ch.has_sinks for ch, _ in self._channels] + \
                        ([self._timing.has_sinks] if self._timing is not None else [])
        self._publisher = Publisher(self._publish)

    def write(self, t, values_by_component):
        """The loop's side: a countdown; at a due point watched by a client, a copy of the values
        handed to the publisher (no encoding, no I/O, no waiting here)."""
        self._countdown -= 1
        if self._countdown:
            return
        self._countdown = self.stride
        if not any(watched() for watched in self._watched):
            return
        now = _monotonic()
        if now - self._last_wall < self._min_gap:            # an unpaced run faster than real time
            return
        self._last_wall = now
        pacer = self.pacer
        self._publisher.submit((t, [tuple(values_by_component[c]) for c in self._components],
                                None if pacer is None else (pacer.last, pacer.overruns)))

    timed_rows = True          # write_rows takes each row's pacing figures (the compiled loop's, paced in C)

    def write_rows(self, times, rows, int_columns=None, timing=None):
        """The compiled loop's side: the countdown over a block of rows (see the module docstring); the
        due rows the wall clock allows handed to the publisher as write() hands one. timing: (lateness,
        overruns) per row, for /timing, when the loop paced the rows itself (else the pacer's now)."""
        n = len(times)
        if not n:
            return
        first = self._countdown - 1                           # the block's first due row
        self._countdown = self.stride - (n - 1 - first) % self.stride if first < n else self._countdown - n
        if first >= n or not any(watched() for watched in self._watched):
            return
        due = range(first, n, self.stride)
        now = _monotonic()
        if self._min_gap <= 0:                                # no wall-clock rule (tests)
            budget = len(due)
        elif self._last_wall == -math.inf:                    # nothing sent yet: one, as write() does
            budget = 1
        else:
            budget = min(len(due), int((now - self._last_wall) / self._min_gap))
        if budget <= 0:
            return
        self._last_wall = now
        picked = _spread(due, budget)
        pacer = self.pacer
        extra = None if pacer is None else (pacer.last, pacer.overruns)
        for i in picked:
            if pacer is not None and timing is not None:
                extra = (float(timing[0][i]), int(timing[1][i]))
            row = rows[i].tolist()
            values = []
            for a, b, ints in self._spans:
                v = row[a:b]
                values.append(tuple(v) if ints is None else tuple(int(x) if f else x for x, f in zip(v, ints)))
            self._publisher.submit((float(times[i]), values, extra))

    def fault(self, t, name, message):
        if self._publisher is not None:
            self._publisher.submit((t, None, (name, message)), force=True)

    def _publish(self, item) -> None:
        """On the publisher thread: one point's messages (or a fault's) encoded and logged."""
        t, rows, extra = item
        ns = sim_time_ns(t)
        if rows is None:                                      # a fault: extra = (name, message)
            self._log.log(log_message(ns, "error", extra[1], extra[0]), log_time=ns)
            return
        for (ch, encode), row in zip(self._channels, rows):
            if ch.has_sinks():
                ch.log(encode(row), log_time=ns)
        timing = self._timing
        if timing is not None and timing.has_sinks():
            timing.log(timing_message(_Timing(*extra)), log_time=ns)

    def close(self):
        """Publish what is pending, then end the publisher thread (the channels live as long as the
        server: LiveServer.close)."""
        publisher, self._publisher = self._publisher, None
        if publisher is not None:
            publisher.close()


def _spread(due: range, budget: int) -> list[int]:
    """`budget` of the rows `due`, evenly spaced, ending with the last one (the newest values)."""
    if budget >= len(due):
        return list(due)
    last = len(due) - 1
    return [due[last - last * j // budget] for j in reversed(range(budget))]


def check_rate(rate) -> float:
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise SmsiError(f"--live-rate {rate!r}: must be a positive number of messages per second and channel")
    return float(rate)


class _Timing:
    """The pacer's two figures at a published point, as channels.timing_message reads them."""
    __slots__ = ("last", "overruns")

    def __init__(self, last, overruns):
        self.last, self.overruns = last, overruns
