"""The live view: a Foxglove WebSocket server (the `foxglove-sdk` package) carrying a run's channels as
results.mcap has them (channels.py: the same topics, schema names, JSON schemas with units, message
text and times), decimated for viewing.

    server = LiveServer("127.0.0.1", 8765)      # binds now: a port in use fails here, before any work
    run(system, out, live=server, live_rate=50) # run.py adds a LiveSink(server, rate, pacer)
    server.close()                              # clients disconnected, the listening socket closed

Decimation: every max(1, round(1 / (rate * base_step)))-th communication point is published (50 Hz of
simulated time by default: every 20th point of a 1 kHz loop; in a --realtime run that is 50 Hz of
wall-clock time), starting with the first, on every channel alike, so each message equals the MCAP's
at the same log time. /timing (real-time runs) is decimated alike; /log (the run's fault) is not.

The loop never waits for a client: a point not due costs a countdown; a due one, per channel, a check
for a subscriber (the SDK's has_sinks) and, only if there is one, the message text and one log() call
that queues it for the SDK's own threads (each client has a bounded queue whose oldest messages are
dropped when the client does not read: see the SDK's message_backlog_size). bench/live_cost.py
measures the cost per point.

The SDK runs one process-wide I/O runtime (two threads, a few file descriptors) from the first server
started until the process exits; close() stops this server's socket and connections, not that runtime.
"""
from __future__ import annotations

import math

from ..errors import SmsiError
from .channels import (TIMING_PROPERTIES, TIMING_TOPIC, ChannelSpec, component_channels, extra_channel,
                       log_channel, log_message, sim_time_ns, timing_message)

DEFAULT_RATE = 50.0          # Hz per channel
DEFAULT_HOST = "127.0.0.1"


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
    server and the SDK's other sinks, never see each other's channels); see the module docstring."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 8765, name: str = "smsi"):
        import foxglove
        self.context = foxglove.Context()
        self.host = host
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self.context)
        except RuntimeError as e:
            reason = str(e).removeprefix("FoxgloveError: ")
            raise SmsiError(f"--live {self.where(host, port)}: cannot serve the live view there: {reason}") from None
        self.port = self._server.port
        self._channels: list = []

    @staticmethod
    def where(host: str, port: int) -> str:
        return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"

    @property
    def url(self) -> str:
        return f"ws://{self.where(self.host, self.port)}"

    def channel(self, spec: ChannelSpec):
        """A foxglove Channel for `spec`: JSON messages, the spec's schema name and JSON schema."""
        import foxglove
        ch = foxglove.Channel(spec.topic, message_encoding="json", context=self.context,
                              schema=foxglove.Schema(name=spec.schema_name, encoding="jsonschema",
                                                     data=spec.schema))
        self._channels.append(ch)
        return ch

    def close(self) -> None:
        """Unadvertise every channel, disconnect the clients, close the socket (returns once it is
        closed: the same port can be served again at once); idempotent."""
        channels, self._channels = self._channels, []
        for ch in channels:
            ch.close()
        if self._server is not None:
            self._server.stop()
            self._server = None
            _wait_until_released(self.host, self.port)

    def __enter__(self) -> "LiveServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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


class LiveSink:
    """The run's channels on a LiveServer, every `stride`-th point (see the module docstring)."""

    def __init__(self, server: LiveServer, rate: float = DEFAULT_RATE, pacer=None):
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
            raise SmsiError(f"--live-rate {rate!r}: must be a positive number of messages per second and channel")
        self.server = server
        self.rate = float(rate)
        self.pacer = pacer if hasattr(pacer, "timing_sink") else None      # a real-time run: /timing
        self.stride = 1
        self._countdown = 1
        self._channels: list = []
        self._timing = None
        self._log = None

    def open(self, system, meta):
        self.stride = max(1, round(1.0 / (self.rate * meta["base_step"])))
        self._countdown = 1                                   # the first point is published
        self._channels = [(self.server.channel(spec), spec.component, spec.encode)
                          for spec in component_channels(meta)]
        if self.pacer is not None:
            self._timing = self.server.channel(extra_channel(TIMING_TOPIC, TIMING_PROPERTIES))
        self._log = self.server.channel(log_channel())

    def write(self, t, values_by_component):
        self._countdown -= 1
        if self._countdown:
            return
        self._countdown = self.stride
        ns = None
        for ch, comp, encode in self._channels:
            if ch.has_sinks():
                if ns is None:
                    ns = sim_time_ns(t)
                ch.log(encode(values_by_component[comp]), log_time=ns)
        timing = self._timing
        if timing is not None and timing.has_sinks():
            timing.log(timing_message(self.pacer), log_time=sim_time_ns(t))

    def fault(self, t, name, message):
        if self._log is not None:
            ns = sim_time_ns(t)
            self._log.log(log_message(ns, "error", message, name), log_time=ns)

    def close(self):
        pass                               # the channels live as long as the server (LiveServer.close)
