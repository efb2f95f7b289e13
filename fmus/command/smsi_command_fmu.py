"""FMI 2.0 co-simulation wrapper of the command profiles: output `command` = profile(t)."""
from pythonfmu import Fmi2Slave

from smsi_command_lib.fmu_support import choice, fail, guarded, refuse_if_failed, register_interface
from smsi_command_lib.command.interface import INTERFACE
from smsi_command_lib.command.profiles import Profile, ProfileError, parse_table


class command(Fmi2Slave):
    author = "smsi"
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_interface(self, INTERFACE, {"command": self._command})
        self._time = 0.0
        self._profile = None     # built when initialisation ends; parameters may change before that

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._time = start_time

    def _build_profile(self) -> Profile:
        kind, interpolation = choice(self, "profile"), choice(self, "interpolation")
        try:
            times, values = parse_table(self.table) if kind == "table" else ((), ())
            return Profile(kind, self.amplitude, self.start_time, self.duration, self.offset,
                           times, values, interpolation).validated()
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
