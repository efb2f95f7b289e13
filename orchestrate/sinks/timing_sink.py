"""The MCAP /timing channel of a real-time run: every communication point's lateness.

Added to the sinks after the McapSink only when a run is paced (realtime.RealtimePacer.timing_sink),
so an ordinary run pays nothing for it and its files stay bit-identical. Message at simulation time t:
{"lateness": seconds the point was reached after its deadline, "overruns": points late so far}.
"""
from __future__ import annotations


class TimingSink:
    def __init__(self, mcap, pacer):
        self.mcap = mcap
        self.pacer = pacer
        self._cid = None

    def open(self, system, meta):
        self._cid = self.mcap.add_channel("/timing", {
            "lateness": {"type": "number", "unit": "s"}, "overruns": {"type": "integer"}})

    def write(self, t, values_by_component):
        pacer = self.pacer
        self.mcap.add(self._cid, t, b'{"lateness": %s, "overruns": %d}' % (repr(pacer.last).encode(),
                                                                          pacer.overruns))

    def close(self):
        pass
