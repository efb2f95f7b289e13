"""The MCAP /timing channel of a real-time run: every communication point's lateness.

Added to the sinks after the McapSink only when a run is paced (realtime.RealtimePacer.timing_sink),
so an ordinary run pays nothing for it and its files stay bit-identical. Message at simulation time t:
{"lateness": seconds the point was reached after its deadline, "overruns": points late so far}.
"""
from __future__ import annotations

from .channels import TIMING_PROPERTIES, TIMING_TOPIC, timing_message


class TimingSink:
    def __init__(self, mcap, pacer):
        self.mcap = mcap
        self.pacer = pacer
        self._cid = None

    def open(self, system, meta):
        self._cid = self.mcap.add_channel(TIMING_TOPIC, TIMING_PROPERTIES)

    def write(self, t, values_by_component):
        self.mcap.add(self._cid, t, timing_message(self.pacer))

    def close(self):
        pass
