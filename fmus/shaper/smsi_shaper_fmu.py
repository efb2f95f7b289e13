"""FMI 2.0 co-simulation wrapper of the input shaper: `reference` = shaper * `command`.

The shaper is a parameter (type and modes, or an explicit impulse list), optionally digitised onto a
controller's sample grid. `reference` has direct feedthrough from `command` (the first impulse is at t=0).
Errors reach the host as fmus/fmu_support.py says: a bad parameter from exitInitializationMode, a
non-finite command from its setter, a non-finite reference from its getter, a communication point before
the last one (or past the command history's bound) from doStep, each naming the variable.

The parameters are checked here by the FMU's own names (`parameter 'zeta1' must be in [0, 1), got 1.5`),
in the order fmus/shaper/c/model.c checks them, with the same messages; the design math's own messages
name its arguments (`zeta1 must be ...`), as the CLI shows them, and are only quoted where no single
FMU parameter is at fault.
"""
import math

from pythonfmu import Fmi2Slave

from smsi_shaper_lib.fmu_support import choice, fail, fmi_call, register_interface
from smsi_shaper_lib.shaper import digitise, shapers
from smsi_shaper_lib.shaper.interface import INTERFACE, MAX_MODES
from smsi_shaper_lib.shaper.online import OnlineShaper


class shaper(Fmi2Slave):
    author = "smsi"
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_interface(self, INTERFACE, {"reference": self._reference})
        self._t0 = self._time = 0.0
        self._online = None

    @fmi_call
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = self._time = start_time

    def _check_period(self) -> float:
        period = self.digitise_period
        if not (math.isfinite(period) and period >= 0.0):
            fail(f"parameter 'digitise_period' must be finite and >= 0 (0: exact impulse times), got {period!r}")
        return period

    def _modes(self, kind: str) -> list[tuple[float, float]]:
        """The n_modes modes, each (wn, zeta) checked by name, then vtol when the type takes it."""
        if not 1 <= self.n_modes <= MAX_MODES:
            fail(f"parameter 'n_modes' must be in 1..{MAX_MODES}, got {self.n_modes}")
        modes = []
        for i in range(1, self.n_modes + 1):
            wn, zeta = getattr(self, f"wn{i}"), getattr(self, f"zeta{i}")
            if not (math.isfinite(wn) and wn > 0.0):
                fail(f"parameter 'wn{i}' must be finite and > 0 rad/s, got {wn!r}")
            if not (math.isfinite(zeta) and 0.0 <= zeta < 1.0):
                fail(f"parameter 'zeta{i}' must be in [0, 1), got {zeta!r}")
            modes.append((wn, zeta))
        if "vtol" in shapers.shaper_def(kind).options and not (math.isfinite(self.vtol) and 0.0 < self.vtol < 1.0):
            fail(f"parameter 'vtol' must be in (0, 1), got {self.vtol!r}")
        return modes

    def _registry_design(self, kind: str) -> shapers.Shaper:
        d = shapers.shaper_def(kind)
        modes = self._modes(kind)
        period = self._check_period()
        for i, (wn, zeta) in enumerate(modes, start=1):       # where this type's shaper exists
            why = d.limits(zeta, self.vtol)
            if why is not None:
                argument, requirement = why
                fail(f"parameter '{argument}{i if argument == 'zeta' else ''}' {requirement}")
        if period > 0.0:
            for i, (wn, zeta) in enumerate(modes, start=1):
                wd = digitise.damped_frequency(wn, zeta)
                if not digitise.period_fits(period, wd):
                    fail(f"parameter 'digitise_period' must be shorter than half the damped period of mode {i}, "
                         f"pi/wd = {math.pi / wd:.6g} s, to digitise, got {period!r}")
        options = {"vtol": self.vtol} if "vtol" in d.options else {}
        try:
            if period > 0.0:
                return digitise.digitise_design(kind, modes, period, **options)
            return shapers.design(kind, modes, **options)
        except shapers.ShaperError as error:     # magnitudes beyond doubles (wn ~ 1e-308, ...): no one culprit
            named = ", ".join(f"'{p}{i}'" for i in range(1, len(modes) + 1) for p in ("wn", "zeta"))
            fail(f"parameters {named} must give a shaper that can be designed: {error}")

    def _design(self) -> OnlineShaper:
        kind = choice(self, "type")
        if not math.isfinite(self.initial_command):
            fail(f"parameter 'initial_command' must be finite, got {self.initial_command!r}")
        if kind == "none":
            return OnlineShaper([0.0], [1.0], self._t0, self.initial_command)
        if kind == "impulses":
            try:
                design = shapers.from_impulses(*shapers.parse_impulses(self.impulses))
            except shapers.ShaperError as error:
                fail(f"parameter 'impulses' must be a list 't:a, t:a, ...' (times >= 0 s, amplitudes with a "
                     f"non-zero sum): {error}")
            if self._check_period() > 0.0:
                fail(f"parameter 'digitise_period' must be 0 for type 'impulses' (digitising splits impulses for "
                     f"one mode's wn and zeta: give impulse times on the grid), got {self.digitise_period!r}")
        else:
            design = self._registry_design(kind)
        return OnlineShaper(design.times, design.amplitudes, self._t0, self.initial_command)

    @fmi_call
    def exit_initialization_mode(self):
        self._online = self._design()

    def _reference(self):
        online = self._online or self._design()
        return online.value(self._time, self.command)

    @fmi_call(step=True)
    def do_step(self, current_time, step_size):
        self._online.record(current_time, self.command)     # a finite command: its setter refuses others
        self._time = current_time + step_size
        return True
