"""FMI 2.0 co-simulation wrapper of the sampled controller (sliding mode or PD).

Runs at its own `sample_time` whatever step the master uses: at each sample instant t_k the output is
computed from the inputs at t_k (direct feedthrough, no computation delay, as the discrete design
assumes) and then held (zero-order hold) until the next instant. Between instants the output ignores
the inputs. If the master's step spans several instants, the inputs are taken as held from the
step's start (the master cannot tell us more); the orchestrator's scenarios step it at sample_time.
"""
import math

import numpy as np
from pythonfmu import Fmi2Slave

from smsi_controller_lib.fmu_support import check_finite, choice, fail, guarded, refuse_if_failed, register_interface
from smsi_controller_lib.controller import design, laws
from smsi_controller_lib.controller.interface import INTERFACE


class controller(Fmi2Slave):
    author = "smsi"
    description = INTERFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        register_interface(self, INTERFACE, {"torque": lambda: self._output()[0], "sigma": lambda: self._output()[1]})
        self._t0 = 0.0
        self._time = 0.0
        self._law = None
        self._held = (0.0, 0.0)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t0 = self._time = start_time

    def _build_law(self):
        T = self.sample_time
        if not (math.isfinite(T) and T > 0):
            fail(f"parameter 'sample_time' must be positive and finite, got {T}")
        u_max = self.torque_limit if self.torque_limit > 0 else math.inf
        if self.torque_limit < 0:
            fail(f"parameter 'torque_limit' must be >= 0 (0 = no limit), got {self.torque_limit}")
        mode, law = choice(self, "mode"), choice(self, "law")
        try:
            if mode == "pd":
                return laws.PDLaw(self.kp, self.kd, u_max=u_max)
            if not (math.isfinite(self.inertia) and self.inertia > 0):
                fail(f"parameter 'inertia' must be positive and finite, got {self.inertia}")
            M, C, K = [[self.inertia]], [[self.damping]], [[self.stiffness]]
            nonlinear = self.coulomb_friction != 0.0 or self.eta != 0.0
            if law == "continuous" or nonlinear:
                return laws.sliding_mode_from_mck(M, C, K, surface=[-self.lambda1], eps=self.eps1,
                                                  coulomb=self.coulomb_friction, eta=self.eta, phi=self.phi,
                                                  u_max=u_max)
            A, B = design.linear_model_from_mck(M, C, K)
            S = design.surface_from_poles([-self.lambda1])
            K_eq = design.equivalent_gain(A, B, S, self.eps1)
            Kd = design.discrete_gain(A, B, design.closed_loop_poles(A, B, K_eq), T)
            return laws.LinearStateFeedback(Kd, u_max=u_max, S=S)
        except ValueError as error:   # DesignError, SingularSBError: one line naming the parameter
            fail(str(error))

    def _is_sample_instant(self, t: float) -> bool:
        k = round((t - self._t0) / self.sample_time)
        return abs(t - self._t0 - k * self.sample_time) <= 1e-9 * self.sample_time

    def _compute(self) -> tuple[float, float]:
        law = self._law or self._build_law()
        with np.errstate(all="ignore"):   # an overflow is reported by check_finite, not as a warning
            u, sigma = law([self.hub_angle, self.hub_rate], [self.reference, 0.0])
        return float(u[0]), float(sigma[0])

    def _output(self):
        """At a sample instant the output follows the inputs just set; otherwise it holds."""
        if self._is_sample_instant(self._time):
            return self._compute()
        return self._held

    @guarded(None)
    def exit_initialization_mode(self):
        self._law = self._build_law()

    @guarded(False)
    def do_step(self, current_time, step_size):
        if refuse_if_failed(self):
            return False
        if self._is_sample_instant(current_time):
            self._held = self._compute()
            check_finite({"torque": self._held[0], "sigma": self._held[1]}, f"at t={current_time}")
        self._time = current_time + step_size
        return True
