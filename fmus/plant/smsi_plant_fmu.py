"""FMI 2.0 co-simulation wrapper of the flexible-link plant (physical assumed modes, eq. 20 or eq. 24).

Steps by exact zero-order hold (matrix exponential cached per step size): the `torque` input set before
doStep(t, h) holds over [t, t+h). Outputs depend on the state only (no direct feedthrough).
"""
import numpy as np
from pythonfmu import Fmi2Slave

from smsi_plant_lib.fmu_support import fail, guarded, refuse_if_failed, register_inputs, register_outputs, register_parameters
from smsi_plant_lib.models import OUTPUT_NAMES, build_model
from smsi_plant_lib.params import DEFAULTS, MAX_MODES, ParameterError, PhysicalParams
from smsi_plant_lib.zoh import ZohStepper

PARAMETERS = {
    "model": "physical",   # physical | rigid-eq20 | printed-eq24
    "length": DEFAULTS.length,
    "width": DEFAULTS.width,
    "thickness": DEFAULTS.thickness,
    "youngs_modulus": DEFAULTS.youngs_modulus,
    "density": DEFAULTS.density,
    "hub_inertia": DEFAULTS.hub_inertia,
    "tip_mass": DEFAULTS.tip_mass,
    "motor_gain": DEFAULTS.motor_gain,
    "hub_friction": DEFAULTS.hub_friction,
    "n_modes": int(DEFAULTS.n_modes),
    **{f"zeta{i}": float(DEFAULTS.zetas[i - 1]) for i in range(1, MAX_MODES + 1)},
    "theta0": 0.0,         # rad, initial hub angle
}


class plant(Fmi2Slave):
    author = "smsi"
    description = "Single flexible link on a motor hub: assumed-modes Euler-Bernoulli beam (or eq. 20 / eq. 24), exact ZOH stepping"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_parameters(self, PARAMETERS)
        register_inputs(self, ["torque"])
        register_outputs(self, {name: (lambda i=i: float(self._outputs()[i])) for i, name in enumerate(OUTPUT_NAMES)})
        self._model = None
        self._x = None
        self._y = np.zeros(len(OUTPUT_NAMES))

    def _build(self):
        try:
            params = PhysicalParams(
                length=self.length, width=self.width, thickness=self.thickness,
                youngs_modulus=self.youngs_modulus, density=self.density, hub_inertia=self.hub_inertia,
                tip_mass=self.tip_mass, motor_gain=self.motor_gain, hub_friction=self.hub_friction,
                n_modes=self.n_modes, zetas=tuple(getattr(self, f"zeta{i}") for i in range(1, MAX_MODES + 1)),
            ).validated()
            model = build_model(self.model, params)
        except ParameterError as error:
            fail(str(error))
        x = np.zeros(model.A.shape[0])
        x[0] = self.theta0
        return model, x

    def _outputs(self):
        if self._model is None:   # initialisation: parameters (theta0, model) may still change
            model, x = self._build()
            return model.C @ x
        return self._y

    @guarded(None)
    def exit_initialization_mode(self):
        self._model, self._x = self._build()
        self._stepper = ZohStepper(self._model.A, self._model.B)
        self._y = self._model.C @ self._x

    @guarded(False)
    def do_step(self, current_time, step_size):
        if refuse_if_failed(self):
            return False
        with np.errstate(all="ignore"):   # an overflow is reported below, not as a warning
            x = self._stepper.step(self._x, self.torque, step_size)
        if not np.all(np.isfinite(x)):
            fail(f"state is not finite after the step at t={current_time} (torque={self.torque!r})")
        self._x = x
        self._y = self._model.C @ x
        return True
