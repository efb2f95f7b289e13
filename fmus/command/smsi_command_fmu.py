"""FMI 2.0 co-simulation wrapper of the command profiles: output `command` = profile(t)."""
from pythonfmu import Fmi2Slave

from smsi_command_lib.fmu_support import fail, guarded, refuse_if_failed, register_outputs, register_parameters
from smsi_command_lib.profiles import Profile, ProfileError, parse_table

PARAMETERS = {
    "profile": "step",        # step | ramp | smooth | table
    "amplitude": 1.5708,      # rad: the paper's 90 degree slew
    "start_time": 0.0,        # s
    "duration": 1.0,          # s (ramp, smooth)
    "offset": 0.0,            # rad, added to every profile
    "table": "",              # 't:v; t:v; ...' for profile 'table'
    "interpolation": "hold",  # hold | linear (table)
}


class command(Fmi2Slave):
    author = "smsi"
    description = "Reference generator for the paper's slews: step, ramp, smooth point-to-point, table"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, PARAMETERS)
        register_outputs(self, {"command": self._command})
        self._time = 0.0
        self._profile = None     # built when initialisation ends; parameters may change before that

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def _build_profile(self) -> Profile:
        try:
            times, values = parse_table(self.table) if self.profile == "table" else ((), ())
            return Profile(self.profile, self.amplitude, self.start_time, self.duration, self.offset,
                           times, values, self.interpolation).validated()
        except ProfileError as error:
            fail(str(error))

    @guarded(None)
    def exit_initialization_mode(self):
        self._profile = self._build_profile()

    def _command(self):
        profile = self._profile or self._build_profile()   # initial outputs are read during initialisation
        return profile.value(self._time)

    @guarded(False)
    def do_step(self, current_time, step_size):
        if refuse_if_failed(self):
            return False
        self._time = current_time + step_size
        return True
