"""Reference profiles for the paper's slews: step, ramp, smooth point-to-point, table.

Pure functions of time (no state), so the command FMU and the orchestrator's reference computations
agree exactly. Bundled into the command FMU: relative imports only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class ProfileError(ValueError):
    """A bad command parameter; the message names it."""


KNOWN_PROFILES = ("step", "ramp", "smooth", "table")

# An instant within this of a switching time counts as reached: a master's t0 + k*h and an FMU's
# accumulated t + h differ by round-off, and a step must not slip by a whole communication step.
TIME_TOLERANCE = 1e-9


def parse_table(text: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Parse 't:v; t:v; ...' (times strictly increasing) into two tuples."""
    times, values = [], []
    for item in [p for p in text.replace(",", ";").split(";") if p.strip()]:
        try:
            t, v = item.split(":")
            t, v = float(t), float(v)
        except ValueError:
            raise ProfileError(f"parameter 'table' must be entries 't:v; t:v; ...', got entry {item.strip()!r}") from None
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ProfileError(f"parameter 'table' must have finite entries, got entry {item.strip()!r}")
        if times and t <= times[-1]:
            raise ProfileError(f"parameter 'table' must have strictly increasing times, got {t!r} after {times[-1]!r}")
        times.append(t)
        values.append(v)
    if not times:
        raise ProfileError("parameter 'table' must not be empty: expected 't:v; t:v; ...'")
    return tuple(times), tuple(values)


@dataclass(frozen=True)
class Profile:
    """A command profile: value(t) is the reference at time t.

    step:   0 before start_time, amplitude from start_time on (t >= start_time).
    ramp:   rises linearly from 0 at start_time to amplitude at start_time + duration, then holds.
    smooth: minimum-jerk quintic 10s^3 - 15s^4 + 6s^5 over duration (zero rate and acceleration at both ends).
    table:  piecewise-constant ('hold', the shaper is exact for it) or piecewise-linear ('linear') through
            the table's points, holding the first value before and the last value after.
    The offset is added to every profile.
    """
    kind: str = "step"
    amplitude: float = math.pi / 2      # the paper's 90 degree slew, as the bundled scenarios bind it
    start_time: float = 0.0
    duration: float = 1.0
    offset: float = 0.0
    table_times: tuple = ()
    table_values: tuple = ()
    interpolation: str = "hold"

    def validated(self) -> "Profile":
        if self.kind not in KNOWN_PROFILES:
            raise ProfileError(f"parameter 'profile': unknown profile {self.kind!r}; known: {', '.join(KNOWN_PROFILES)}")
        for name in ("amplitude", "start_time", "offset"):
            if not math.isfinite(getattr(self, name)):
                raise ProfileError(f"parameter '{name}' must be finite, got {getattr(self, name)!r}")
        if self.kind in ("ramp", "smooth") and not (math.isfinite(self.duration) and self.duration > 0):
            raise ProfileError(f"parameter 'duration' must be positive for a {self.kind} profile, got {self.duration!r}")
        if self.kind == "table":
            if not self.table_times:
                raise ProfileError("parameter 'table' must not be empty: expected 't:v; t:v; ...'")
            if self.interpolation not in ("hold", "linear"):
                raise ProfileError(f"parameter 'interpolation' must be 'hold' or 'linear', got {self.interpolation!r}")
        return self

    def value(self, t: float) -> float:
        return self.offset + self._shape(t)

    def _shape(self, t: float) -> float:
        if self.kind == "step":
            return self.amplitude if t >= self.start_time - TIME_TOLERANCE else 0.0
        if self.kind == "table":
            return _table_value(self.table_times, self.table_values, t, self.interpolation)
        s = (t - self.start_time) / self.duration
        if s <= 0.0:
            return 0.0
        if s >= 1.0:
            return self.amplitude
        if self.kind == "ramp":
            return self.amplitude * s
        return self.amplitude * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def _table_value(times, values, t, interpolation):
    reached = t + TIME_TOLERANCE
    if reached < times[0]:
        return values[0]
    # last index i with times[i] <= t (binary search; tables are short but runs are long)
    lo, hi = 0, len(times) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if times[mid] <= reached:
            lo = mid
        else:
            hi = mid - 1
    if interpolation == "hold" or lo == len(times) - 1:
        return values[lo]
    t0, t1 = times[lo], times[lo + 1]
    return values[lo] + (values[lo + 1] - values[lo]) * (t - t0) / (t1 - t0)
