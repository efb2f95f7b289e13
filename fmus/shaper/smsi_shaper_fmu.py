"""FMI 2.0 co-simulation wrapper of the input shaper: `reference` = shaper * `command`.

The shaper is a parameter (type and modes, or an explicit impulse list), optionally digitised onto a
controller's sample grid. `reference` has direct feedthrough from `command` (the first impulse is at t=0).
Errors reach the host as fmus/fmu_support.py says: a bad parameter from exitInitializationMode, a
non-finite command from its setter, a non-finite reference from its getter, each naming the variable.
"""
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

    def _design(self) -> OnlineShaper:
        kind = choice(self, "type")
        try:
            if kind == "none":
                return OnlineShaper([0.0], [1.0], self._t0, self.initial_command)
            if kind == "impulses":
                design = shapers.from_impulses(*shapers.parse_impulses(self.impulses))
            else:
                if not 1 <= self.n_modes <= MAX_MODES:
                    fail(f"parameter 'n_modes' must be in 1..{MAX_MODES}, got {self.n_modes}")
                modes = [(getattr(self, f"wn{i}"), getattr(self, f"zeta{i}")) for i in range(1, self.n_modes + 1)]
                options = {"vtol": self.vtol} if "vtol" in shapers.shaper_def(kind).options else {}
                if self.digitise_period > 0:
                    design = digitise.digitise_design(kind, modes, self.digitise_period, **options)
                else:
                    design = shapers.design(kind, modes, **options)
            if self.digitise_period < 0:
                fail(f"parameter 'digitise_period' must be >= 0, got {self.digitise_period}")
            return OnlineShaper(design.times, design.amplitudes, self._t0, self.initial_command)
        except ValueError as error:   # ShaperError and friends: one line naming the parameter
            fail(str(error))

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
