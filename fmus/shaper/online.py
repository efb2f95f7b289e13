"""Shaping a command as it arrives, one communication point at a time (what the shaper FMU runs).

r(t) = sum_i A_i c(t - t_i), with c the command held constant between the points at which it was
recorded (zero-order hold), and equal to `initial` before the start time: the system is at rest at the
initial command before the run starts (so a step at t = 0 is shaped like any other). Exact at every
communication point for piecewise-constant commands, also when the impulse times are not multiples of
the step.

The history keeps the points of the last `duration` seconds (plus the one before), at most MAX_HISTORY
of them, as the C twin's ring buffer does (fmus/shaper/c/shaper_online.c): a host stepping so finely that
a shaper's duration would hold more is refused with the same message, and so is a point before the
last one recorded (the history only runs forward).
"""
from __future__ import annotations

import bisect
import math

# Two times closer than this are the same instant: far below any step, far above float round-off.
TIME_TOLERANCE = 1e-9
#: most points the history holds (shaper_online.h ONLINE_MAX_HISTORY: 16 MiB there)
MAX_HISTORY = 1 << 20


class HistoryError(ValueError):
    """A communication point the online shaper cannot record; the message says why."""


class OnlineShaper:
    def __init__(self, times, amplitudes, start_time: float = 0.0, initial: float = 0.0):
        self.times = [float(t) for t in times]
        self.amplitudes = [float(a) for a in amplitudes]
        self.duration = max(self.times) if self.times else 0.0
        self.start_time = float(start_time)
        self.initial = float(initial)
        self._t: list[float] = []
        self._c: list[float] = []
        self._min_spacing = math.inf     # closest spacing of two recorded points so far (s)

    def record(self, t: float, command: float) -> None:
        """Remember the command value that holds from time t on (replaces a value recorded at the same t).
        HistoryError, the history unchanged, for a t before the last point or past MAX_HISTORY points."""
        if self._t and abs(self._t[-1] - t) <= TIME_TOLERANCE:
            self._c[-1] = command
            self._prune(t)
            return
        if self._t:
            if t < self._t[-1]:
                raise HistoryError(f"communication point t={t!r} lies before the last recorded one "
                                   f"t={self._t[-1]!r}: the command history only runs forward")
            self._min_spacing = min(self._min_spacing, t - self._t[-1])
            self._prune(t)
        if len(self._t) >= MAX_HISTORY:
            raise HistoryError(f"the command history would exceed {MAX_HISTORY} entries: the shaper lasts "
                               f"{self.duration!r} s and the communication points come as close as "
                               f"{self._min_spacing!r} s apart; use longer communication steps or a shorter shaper")
        self._t.append(t)
        self._c.append(command)

    def value(self, t: float, command_now: float) -> float:
        """The shaped reference at time t, given the command value at t (direct feedthrough)."""
        total = 0.0
        for ti, ai in zip(self.times, self.amplitudes):
            total += ai * self._command_at(t - ti, t, command_now)
        return total

    def _command_at(self, tau: float, now: float, command_now: float) -> float:
        if tau >= now - TIME_TOLERANCE:
            return command_now
        if tau < self.start_time - TIME_TOLERANCE:
            return self.initial
        k = bisect.bisect_right(self._t, tau + TIME_TOLERANCE) - 1
        return self._c[k] if k >= 0 else self.initial

    def _prune(self, now: float) -> None:
        # keep the last entry at or before the oldest time still needed, drop the older ones (done before
        # appending a new point: the new point lies after that oldest time, so this drops the same ones)
        oldest = now - self.duration - TIME_TOLERANCE
        k = bisect.bisect_right(self._t, oldest) - 1
        if k > 0:
            del self._t[:k]
            del self._c[:k]
