"""FMI 2.0 co-simulation wrapper of the input shaper: `reference` = shaper * `command`.

The shaper is a parameter (type and modes, or an explicit impulse list), optionally digitised onto a
controller's sample grid. `reference` has direct feedthrough from `command` (the first impulse is at t=0).
"""
from pythonfmu import Fmi2Slave

from smsi_shaper_lib.fmu_support import check_finite, fail, guarded, refuse_if_failed, register_inputs, register_outputs, register_parameters
from smsi_shaper_lib.online import OnlineShaper
from smsi_shaper_lib import shapers, digitise

MAX_MODES = 4
PARAMETERS = {
    "type": "zvd",             # a registered shaper type, 'none' (pass-through) or 'impulses'
    "n_modes": 1,
    "impulses": "",            # 't:a, t:a, ...' for type 'impulses'
    "digitise_period": 0.0,    # s; > 0 moves the impulses onto this sample grid (Murphy-Watanabe)
    "vtol": 0.05,              # vibration limit of the EI shapers
    "initial_command": 0.0,    # the command before the start time (the system starts at rest there)
}
for _i in range(1, MAX_MODES + 1):
    PARAMETERS[f"wn{_i}"] = 31.072 if _i == 1 else 0.0     # rad/s, undamped natural frequency
    PARAMETERS[f"zeta{_i}"] = 5.3e-4 if _i == 1 else 0.0


class shaper(Fmi2Slave):
    author = "smsi"
    description = "Input shaper (ZV, ZVD, ZVDD, EI, 2-hump EI, multi-mode, explicit, digitised): reference = shaper * command"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, PARAMETERS)
        register_inputs(self, ["command"])
        register_outputs(self, {"reference": self._reference})
        self._t0 = self._time = 0.0
        self._online = None

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = self._time = start_time

    def _design(self) -> OnlineShaper:
        try:
            if self.type == "none":
                return OnlineShaper([0.0], [1.0], self._t0, self.initial_command)
            if self.type == "impulses":
                design = shapers.from_impulses(*shapers.parse_impulses(self.impulses))
            else:
                if not 1 <= self.n_modes <= MAX_MODES:
                    fail(f"parameter 'n_modes' must be in 1..{MAX_MODES}, got {self.n_modes}")
                modes = [(getattr(self, f"wn{i}"), getattr(self, f"zeta{i}")) for i in range(1, self.n_modes + 1)]
                options = {"vtol": self.vtol} if "vtol" in shapers.shaper_def(self.type).options else {}
                if self.digitise_period > 0:
                    design = digitise.digitise_design(self.type, modes, self.digitise_period, **options)
                else:
                    design = shapers.design(self.type, modes, **options)
            if self.digitise_period < 0:
                fail(f"parameter 'digitise_period' must be >= 0, got {self.digitise_period}")
            return OnlineShaper(design.times, design.amplitudes, self._t0, self.initial_command)
        except ValueError as error:   # ShaperError and friends: one line naming the parameter
            fail(str(error))

    @guarded(None)
    def exit_initialization_mode(self):
        self._online = self._design()

    def _reference(self):
        online = self._online or self._design()
        return online.value(self._time, self.command)

    @guarded(False)
    def do_step(self, current_time, step_size):
        if refuse_if_failed(self):
            return False
        self._online.record(current_time, self.command)
        self._time = current_time + step_size
        check_finite({"command": self.command}, f"at t={current_time}")
        return True
