"""`smsi rig --live [HOST:]PORT`: the rig's own view in Foxglove (what the rig applies and measures,
its watchdog, its link counters, its faults), from the rig's process, whatever a run sees.

    view = RigLiveView(LiveServer(host, port, "smsi rig"), rate=50.0, units=...)
    rig.monitor = view                   # the emulator calls view.tick(rig, now) after every tick
    ...                                  # and view.fault(rig, now, text) when a fault latches
    view.close()

Channels (schemas like the run's, channels.py; names as the rig's --trace columns):
  /rig           session, rig_time, torque_command, torque_applied, hub_angle, hub_rate,
                 tip_deflection, measured_hub_angle, measured_hub_rate, measured_tip_deflection
                 (the trace's values at that tick, bit for bit), status (STATUS_* bits, with the
                 fault bit as the trace has it), fault (FAULT_* code), watchdog_armed (1 while a
                 session's commands are being applied and no fault is latched), command_age
                 (s since the command being applied arrived; 0 when none)
  /rig/counters  the link's datagram counters (sent, received, lost and every drop reason)
  /log           every latched fault (watchdog, limit switch, shutdown), foxglove.Log level error

Every max(1, round(rig rate / rate))-th tick is published (50 Hz of a 1 kHz rig by default), by a
Publisher thread (sinks/live_sink.py), so the rig's tick and its answers never wait for a client;
times are the wall clock's (time.time_ns) at that tick: the rig is a live instrument, not a replay.
"""
from __future__ import annotations

import time

from smsi.fmus.hil import protocol as p
from smsi.fmus.hil.rig_link import ACTIVE

from ..sinks.channels import encoder, extra_channel, log_channel, log_message
from ..sinks.live_sink import DEFAULT_RATE, Publisher, check_rate

RIG_TOPIC = "/rig"
COUNTERS_TOPIC = "/rig/counters"

# name, JSON type, unit key (filled from the plant's units), description
_FIELDS = (
    ("session", "integer", None, "Sessions granted so far (the trace's session column)"),
    ("rig_time", "number", "s", "Rig time: seconds since the rig homed for this session"),
    ("torque_command", "number", "torque", "Torque commanded by the session's last applied command"),
    ("torque_applied", "number", "torque", "Torque applied over the tick (after saturation, limit switch "
                                           "and watchdog)"),
    ("hub_angle", "number", "hub_angle", "True hub angle"),
    ("hub_rate", "number", "hub_rate", "True hub angular rate"),
    ("tip_deflection", "number", "tip_deflection", "True tip deflection"),
    ("measured_hub_angle", "number", "hub_angle", "Hub angle as the encoder reads it"),
    ("measured_hub_rate", "number", "hub_rate", "Hub rate as the tachometer reads it"),
    ("measured_tip_deflection", "number", "tip_deflection", "Tip deflection as the tip sensor reads it"),
    ("status", "integer", None, "Status bits: 1 active, 2 fault, 4 limit switch, 8 saturated"),
    ("fault", "integer", None, "Latched fault: 0 none, 1 watchdog, 2 limit switch, 3 shutdown"),
    ("watchdog_armed", "integer", None, "1 while a session's commands are applied and no fault is latched"),
    ("command_age", "number", "s", "Seconds since the command being applied arrived (0: none)"),
)
RIG_FIELDS = tuple(f[0] for f in _FIELDS)


def rig_units() -> dict[str, str]:
    """The units of the plant FMU's signals the rig reproduces (fmus/plant/interface.py)."""
    from smsi.fmus.plant.interface import INTERFACE
    units = {v.name: v.unit for v in INTERFACE.variables if getattr(v, "unit", None)}
    return {"torque": units.get("torque", "1"), "hub_angle": units.get("hub_angle", "rad"),
            "hub_rate": units.get("hub_rate", "rad/s"), "tip_deflection": units.get("tip_deflection", "m"),
            "s": "s"}


def rig_channels():
    """(the /rig spec, the /rig/counters spec, /log)."""
    units = rig_units()
    props = {}
    for name, kind, unit, text in _FIELDS:
        props[name] = {"type": kind, **({"unit": units[unit]} if unit else {}), "description": text}
    counters = {n: {"type": "integer", "description": f"Link counter: {n}"} for n in p.COUNTER_NAMES}
    return extra_channel(RIG_TOPIC, props), extra_channel(COUNTERS_TOPIC, counters), log_channel()


class RigLiveView:
    """See the module docstring."""

    def __init__(self, server, rate: float = DEFAULT_RATE, rig_rate: float = 1000.0):
        self.server = server
        self.rate = check_rate(rate)
        self.stride = max(1, round(rig_rate / self.rate))
        self._countdown = 1
        rig_spec, counter_spec, log_spec = rig_channels()
        self._rig, self._counters, self._log = server.start([rig_spec, counter_spec, log_spec])
        self._encode_rig = encoder(RIG_FIELDS, ["Integer" if f[1] == "integer" else "Real" for f in _FIELDS])
        self._encode_counters = encoder(p.COUNTER_NAMES, ["Integer"] * len(p.COUNTER_NAMES))
        self._publisher = Publisher(self._publish, name="smsi-rig-live-view")

    def tick(self, rig, now: int) -> None:
        """After every rig tick: a countdown; at a due tick watched by a client, a snapshot handed to
        the publisher thread."""
        self._countdown -= 1
        if self._countdown:
            return
        self._countdown = self.stride
        if not (self._rig.has_sinks() or self._counters.has_sinks()):
            return
        link = rig.link
        live = link.state == ACTIVE and link.fault == p.FAULT_NONE
        m, x = rig.measured, rig.true
        row = (rig.sessions, rig.ticks * rig.dt, link.torque, rig.applied,
               x[0], x[1], x[2], m[0], m[1], m[2], rig.status | (p.STATUS_FAULT if link.fault else 0),
               link.fault, int(live and link.command_seq > 0),
               (now - link.last_applied_ns) / 1e9 if live else 0.0)
        self._publisher.submit((time.time_ns(), row, link.counters.as_tuple()))

    def fault(self, rig, now: int, text: str) -> None:
        self._publisher.submit((time.time_ns(), None, text), force=True)

    def _publish(self, item) -> None:
        ns, row, extra = item
        if row is None:
            self._log.log(log_message(ns, "error", extra, "rig"), log_time=ns)
            return
        if self._rig.has_sinks():
            self._rig.log(self._encode_rig(row), log_time=ns)
        if self._counters.has_sinks():
            self._counters.log(self._encode_counters(extra), log_time=ns)

    def close(self) -> None:
        """Publish what is pending (the shutdown's fault), end the thread, stop the server."""
        self._publisher.close()
        self.server.close()
