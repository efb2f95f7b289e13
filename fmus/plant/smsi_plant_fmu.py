"""FMI 2.0 co-simulation wrapper of the flexible-link plant (physical assumed modes, eq. 20 or eq. 24).

Steps by exact zero-order hold (matrix exponential cached per step size): the `torque` input set before
doStep(t, h) holds over [t, t+h). Outputs depend on the state only (no direct feedthrough).
"""
import numpy as np
from pythonfmu import Fmi2Slave

from smsi_plant_lib.fmu_support import choice, fail, guarded, refuse_if_failed, register_interface
from smsi_plant_lib.plant.interface import INTERFACE
from smsi_plant_lib.plant.models import OUTPUT_NAMES, build_model
from smsi_plant_lib.plant.params import MAX_MODES, ParameterError, PhysicalParams
from smsi_plant_lib.plant.zoh import ZohStepper


class plant(Fmi2Slave):
    author = "smsi"
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_interface(self, INTERFACE,
                           {name: (lambda i=i: float(self._outputs()[i])) for i, name in enumerate(OUTPUT_NAMES)})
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
            model = build_model(choice(self, "formulation"), params)
        except ParameterError as error:
            fail(str(error))
        x = np.zeros(model.A.shape[0])
        x[0] = self.theta0
        return model, x

    def _outputs(self):
        if self._model is None:   # initialisation: parameters (theta0, formulation) may still change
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
