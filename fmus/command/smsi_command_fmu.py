"""FMI 2.0 co-simulation wrapper of the command profiles: output `command` = profile(t).

The command is computed at each communication point by the call that gets there (exitInitializationMode
at the start time, doStep(t, h) at t + h; during initialisation, on demand, since the parameters may
still change), so a command that would not be finite (offset + amplitude beyond 1.8e308) is an error of
that call naming the output and the time (fmus/fmu_support.py says how errors reach the host).
"""
from pythonfmu import Fmi2Slave

from smsi_command_lib.fmu_support import check_finite, choice, fail, fmi_call, register_interface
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
        self._value = None       # the command at self._time, from exitInitializationMode on

    @fmi_call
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

    def _at(self, t: float) -> float:
        value = float(self._profile.value(t))
        check_finite({"command": value}, f"at t={t!r}")
        return value

    @fmi_call
    def exit_initialization_mode(self):
        self._profile = self._build_profile()
        self._value = self._at(self._time)

    def _command(self):
        if self._value is not None:
            return self._value
        return self._build_profile().value(self._time)    # initialisation: the parameters may still change

    @fmi_call(step=True)
    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self._value = self._at(t)
        self._time = t
        return True
