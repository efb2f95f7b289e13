"""The terminal's view of a --realtime run: one status line on stderr, rewritten in place 4 times a
second (as the progress bar is for plain runs), removed when the run ends.

    t=1.250/5 s  lateness p99 <= 14 us  overruns 3  datagrams lost 0, dropped 0

Simulated time reached / stop time; the pacing's lateness p99 over every point so far (from a
histogram with 24 bins per decade, so the figure shown is the upper edge of the bin holding the p99:
at most 10 % above it; summary.json has the exact one); the points reached after their deadline;
and, when the run has hil components, the rig link's datagrams lost (adapter: replies missed; rig:
commands skipped) and dropped (every drop reason, both sides), summed over the components, as their
outputs hold them. Sink-shaped (open / write / close): run.py adds it to a real-time run's sinks
when stderr is a terminal, and nothing is written otherwise.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np

REFRESH_S = 0.25
_EDGES = np.concatenate(([0.0], np.logspace(-7, 2, 9 * 24 + 1)))      # s: 100 ns .. 100 s


def datagram_columns(meta: dict) -> tuple[list[tuple[str, int]], list[tuple[str, int]]]:
    """([(component, index)] of the 'lost' counters, [...] of the drop counters) of every hil
    component among meta['outputs'] (those with the adapter's datagram counters)."""
    from smsi.fmus.hil.protocol import DROP_REASONS
    from smsi.fmus.hil.window import SIDES, counter_output
    lost, dropped = [], []
    for comp, names in meta["outputs"].items():
        if counter_output("adapter", "sent") not in names:
            continue
        index = {n: i for i, n in enumerate(names)}
        for side in SIDES:
            lost.append((comp, index[counter_output(side, "lost")]))
            dropped.extend((comp, index[counter_output(side, r)]) for r in DROP_REASONS)
    return lost, dropped


class LatenessHistogram:
    """Counts of lateness values in fixed log-spaced bins, fed in chunks; quantile() the upper edge
    of the bin holding it (values above the last edge land in the last bin)."""

    def __init__(self):
        self.counts = np.zeros(len(_EDGES), dtype=np.int64)
        self.n = 0

    def add(self, values) -> None:
        values = np.asarray(values, dtype=float)
        if not len(values):
            return
        bins = np.minimum(np.searchsorted(_EDGES, values, side="left"), len(_EDGES) - 1)
        self.counts += np.bincount(bins, minlength=len(_EDGES))
        self.n += len(values)

    def quantile(self, q: float) -> float:
        if not self.n:
            return 0.0
        rank = max(1, math.ceil(q * self.n))
        return float(_EDGES[int(np.searchsorted(np.cumsum(self.counts), rank))])


def _duration(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.2g} us" if s < 1e-4 else f"{s * 1e6:.0f} us"
    if s < 1.0:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


class StatusLine:
    """See the module docstring; `pacer` is the run's RealtimePacer (lateness, overruns)."""

    def __init__(self, pacer, stream=None, clock=time.monotonic):
        self.pacer = pacer
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.histogram = LatenessHistogram()
        self._seen = 0                       # pacer.lateness values in the histogram
        self._next = 0.0                     # clock time of the next refresh
        self._every = 1
        self._countdown = 1
        self._lost: list = []
        self._dropped: list = []
        self._stop = None
        self._width = 0

    def open(self, system, meta):
        self._stop = meta.get("stop_time")
        self._lost, self._dropped = datagram_columns(meta)
        self._every = max(1, round(0.05 / meta["base_step"]))     # look at the clock ~20 times per s
        self._countdown = 1

    def write(self, t, values_by_component):
        self._countdown -= 1
        if self._countdown:
            return
        self._countdown = self._every
        now = self.clock()
        if now < self._next:
            return
        self._next = now + REFRESH_S
        self.render(t, values_by_component)

    def line(self, t, values_by_component) -> str:
        pacer = self.pacer
        late = pacer.lateness
        if len(late) > self._seen:
            self.histogram.add(np.frombuffer(late, dtype=float)[self._seen:])
            self._seen = len(late)
        stop = f"/{self._stop:g}" if self._stop is not None else ""
        text = (f"t={t:.3f}{stop} s  lateness p99 <= {_duration(self.histogram.quantile(0.99))}  "
                f"overruns {pacer.overruns}")
        if self._lost:
            lost = sum(int(values_by_component[c][i]) for c, i in self._lost)
            dropped = sum(int(values_by_component[c][i]) for c, i in self._dropped)
            text += f"  datagrams lost {lost}, dropped {dropped}"
        return text

    def render(self, t, values_by_component) -> None:
        text = self.line(t, values_by_component)
        pad = max(0, self._width - len(text))
        self._width = len(text)
        try:
            self.stream.write("\r" + text + " " * pad)
            self.stream.flush()
        except (OSError, ValueError):        # the terminal went away: the run goes on
            pass

    def close(self):
        if self._width:
            try:
                self.stream.write("\r" + " " * self._width + "\r")
                self.stream.flush()
            except (OSError, ValueError):
                pass
            self._width = 0
