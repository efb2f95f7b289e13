"""The linear model of a configured system's control loop, where its FMUs are ours and expose one.

    loop = linear_loop(system, mds)       # system, mds = configure(...)
    loop.modes()                          # closed_loop.LoopModes of the sampled loop

Bridge between the plain System (parameters after overrides, connections, periods) and the pure math:
the plant's ``smsi.fmus.plant.models`` (physical assumed modes, eq. 20, eq. 24) and the controller's law
as the controller FMU builds it from its parameters (``smsi.fmus.controller``: PD gains; the
sliding-mode equivalent gain K of eq. 22 for law 'continuous' (and 'boundary_layer': the same law
inside its layer, where a small motion about the set point stays), the discrete Kd of eq. 23 at
sample_time for law 'discrete'), closed through the connections' factors. When a piece cannot be
modelled exactly (a third-party FMU, a nonlinear law, the Jacobi algorithm's delays, a controller
stepped off its sample grid), :class:`NoLinearModel` says why, and the caller identifies the loop
from a simulation instead.

Components are found by their interface, not their names: the plant has input ``torque`` and outputs
``hub_angle``, ``hub_rate``, ``tip_deflection``; the controller inputs ``reference``, ``hub_angle``,
``hub_rate`` and output ``torque``; the shaper parameters ``type``, ``n_modes``, ``wn1``, ``zeta1``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .closed_loop import LoopModes, continuous_loop_modes, sampled_loop_modes
from ..errors import SmsiError
from ..system import System

PLANT_INTERFACE = ({"torque"}, {"hub_angle", "hub_rate", "tip_deflection"})
CONTROLLER_INTERFACE = ({"reference", "hub_angle", "hub_rate"}, {"torque"})
SHAPER_PARAMETERS = {"type", "n_modes", "wn1", "zeta1"}

# Our FMUs, by the model name the build gives them (and the author / tool it writes).
OUR_PLANTS = ("plant", "plant_c")
OUR_CONTROLLERS = ("controller", "controller_c")
# The plant's model choice: 'formulation' (an Enumeration) replaces the older String 'model'.
FORMULATION_PARAMETERS = ("formulation", "model")


class NoLinearModel(Exception):
    """The loop has no exact linear model here; the message says why (not a user error)."""


# ------------------------------------------------------------------------------------- components

def _variables(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def _has_interface(md, inputs: set, outputs: set) -> bool:
    v = _variables(md)
    return (all(n in v and v[n].causality == "input" for n in inputs)
            and all(n in v and v[n].causality == "output" for n in outputs))


def _pick(system: System, matches: list[str], preferred: str, what: str) -> str | None:
    if not matches:
        return None
    if len(matches) == 1:
        return matches[0]
    if preferred in matches:
        return preferred
    raise SmsiError(f"system '{system.name}' has several {what} components ({', '.join(matches)}): "
                    f"cannot tell which one to design for")


def find_plant(system: System, mds: dict) -> str | None:
    return _pick(system, [n for n in system.components if _has_interface(mds[n], *PLANT_INTERFACE)],
                 "plant", "plant")


def find_controller(system: System, mds: dict) -> str | None:
    return _pick(system, [n for n in system.components if _has_interface(mds[n], *CONTROLLER_INTERFACE)],
                 "controller", "controller")


def find_shaper(system: System, mds: dict) -> str | None:
    hits = [n for n in system.components if SHAPER_PARAMETERS <= {v.name for v in mds[n].modelVariables
                                                                  if v.causality == "parameter"}]
    return _pick(system, hits, "shaper", "shaper")


def is_ours(md, names: tuple[str, ...]) -> bool:
    """One of the project's FMUs (its model name, and the author or tool the build writes)."""
    tool = md.generationTool or ""
    return md.modelName in names and (md.author == "smsi" or tool.startswith("smsi"))


# ------------------------------------------------------------------------------------- parameters

def parameter(system: System, mds: dict, component: str, name: str) -> Any:
    """A parameter's value as the run will set it: the binding or override, else the FMU's start value.

    A choice is returned as its item's name whether the FMU declares it a String, an Enumeration (items
    in its declared type) or an Integer code (items in our VendorAnnotations), and whether the binding
    gives the name or the code.
    """
    variables = _variables(mds[component])
    if name not in variables:
        raise KeyError(f"component '{component}' has no parameter '{name}'")
    v = variables[name]
    value = system.components[component].parameters.get(name, v.start)
    if v.type == "Real":
        return float(value)
    if v.type == "Integer":
        choice = _choices(system, component).get(name)
        if choice is not None:                      # a choice carried as its integer code
            for item in choice.items:
                if str(value) in (item.name, str(item.value)):
                    return item.name
            return str(value)
        return int(value)
    if v.type == "Boolean":
        return value if isinstance(value, bool) else str(value).strip().lower() in ("true", "1")
    if v.type == "Enumeration":
        items = getattr(getattr(v, "declaredType", None), "items", None) or []
        for item in items:
            if str(value) in (str(item.name), str(item.value)):
                return str(item.name)
        return str(value)
    return "" if value is None else str(value)


def _choices(system: System, component: str) -> dict:
    """The choice parameters our FMUs declare as Integers, with their items (our VendorAnnotations)."""
    from ..vendor_annotations import read
    return read(system.components[component].source).choices


def _has(mds: dict, component: str, name: str) -> bool:
    return name in _variables(mds[component])


# ------------------------------------------------------------------------------------- the model

@dataclass(frozen=True)
class LinearLoop:
    """Plant x' = A x + B u (u = the controller's torque, connection factor included), measured rows Cm
    (what the controller's hub_angle and hub_rate inputs see), the controller's gain K on them, held
    over sample_time; K_design the continuous-time gain K was derived from (K of eq. 22 for the sliding
    mode, K itself for PD); tip the plant's tip_deflection row."""

    A: np.ndarray
    B: np.ndarray
    Cm: np.ndarray
    K: np.ndarray
    K_design: np.ndarray
    sample_time: float
    tip: np.ndarray
    plant: str                       # component names
    controller: str
    description: str                 # e.g. "plant 'physical' model, controller smc/discrete Kd at T = 5 ms"

    def modes(self) -> LoopModes:
        return sampled_loop_modes(self.A, self.B, self.Cm, self.K, self.sample_time, output=self.tip)

    def continuous_modes(self) -> LoopModes:
        """The continuous-time design loop, K_design without sampling: the loop the default plant was
        calibrated on (fmus/plant/calibrate.py), to show what the sampling changes."""
        return continuous_loop_modes(self.A, self.B, self.Cm, self.K_design, output=self.tip)


def _plant_model(system: System, mds: dict, name: str):
    from smsi.fmus.plant.models import build_model
    from smsi.fmus.plant.params import MAX_MODES, ParameterError, PhysicalParams

    def p(key):
        return parameter(system, mds, name, key)

    formulation_key = next((k for k in FORMULATION_PARAMETERS if _has(mds, name, k)), None)
    if formulation_key is None:
        raise NoLinearModel(f"plant '{name}' declares no model formulation parameter")
    try:
        params = PhysicalParams(
            length=p("length"), width=p("width"), thickness=p("thickness"),
            youngs_modulus=p("youngs_modulus"), density=p("density"), hub_inertia=p("hub_inertia"),
            tip_mass=p("tip_mass"), motor_gain=p("motor_gain"), hub_friction=p("hub_friction"),
            n_modes=p("n_modes"), zetas=tuple(p(f"zeta{i}") for i in range(1, MAX_MODES + 1)))
        formulation = p(formulation_key)
        return build_model(formulation, params), formulation
    except KeyError as e:
        raise NoLinearModel(f"plant '{name}': {e.args[0]}") from None
    except ParameterError as e:
        raise SmsiError(f"component '{name}': {e}") from None


def _controller_gain(system: System, mds: dict, name: str) -> tuple[np.ndarray, np.ndarray, float, str]:
    """(K the controller applies, on [hub_angle - reference, hub_rate]; the continuous-time design's gain
    it comes from; sample_time; description): the controller FMU's _build_law restated for the linear
    laws (smsi.fmus.controller.smsi_controller_fmu)."""
    from smsi.fmus.controller import design

    def p(key):
        return parameter(system, mds, name, key)

    try:
        T = design.check_sample_time(p("sample_time"))
        mode = p("mode")
        if mode == "pd":
            K = np.array([[p("kp"), p("kd")]])
            return K, K, T, "PD"
        if mode != "smc":
            raise NoLinearModel(f"controller '{name}' mode {mode!r} is not one this model knows")
        law = p("law")
        if p("coulomb_friction") != 0.0 or p("eta") != 0.0:
            raise NoLinearModel(f"controller '{name}': with coulomb_friction or eta the sliding-mode law "
                                f"is nonlinear")
        A, B = design.linear_model_from_mck([[p("inertia")]], [[p("damping")]], [[p("stiffness")]])
        S = design.surface_from_poles([-p("lambda1")])
        K = design.equivalent_gain(A, B, S, p("eps1"))
        if law == "continuous":
            return K, K, T, "sliding mode, equivalent gain K (eq. 22) sampled"
        if law == "boundary_layer":      # inside its layer (about the set point) the law is eq. 22's exactly
            return K, K, T, "sliding mode, boundary layer (inside it the equivalent gain K of eq. 22)"
        if law == "discrete":
            return design.discrete_gain(A, B, design.closed_loop_poles(A, B, K), T), K, T, \
                "sliding mode, discrete gain Kd (eq. 23)"
        raise NoLinearModel(f"controller '{name}' law {law!r} is not one this model knows")
    except KeyError as e:
        raise NoLinearModel(f"controller '{name}': {e.args[0]}") from None
    except ValueError as e:          # DesignError: the FMU would refuse these parameters too
        raise SmsiError(f"component '{name}': {e}") from None


def _source(system: System, component: str, connector: str):
    for c in system.connections:
        if c.end_element == component and c.end_connector == connector:
            return c
    return None


def _period(system: System, name: str) -> float | None:
    comp = system.components[name]
    if comp.period is not None:
        return float(comp.period)
    if system.step is not None:
        return float(system.step)
    periods = [c.period for c in system.components.values() if c.period is not None]
    return float(min(periods)) if periods else None


def _multiple(a: float, b: float) -> bool:
    """a is an integer multiple of b (within the master's tick tolerance)."""
    k = round(a / b)
    return k >= 1 and abs(a - k * b) <= 1e-9 * a


def linear_loop(system: System, mds: dict) -> LinearLoop:
    """The loop's exact linear sampled-data model, or NoLinearModel saying why there is none."""
    plant = find_plant(system, mds)
    controller = find_controller(system, mds)
    if plant is None or controller is None:
        raise NoLinearModel("no plant and controller with the project's connectors")
    if not is_ours(mds[plant], OUR_PLANTS):
        raise NoLinearModel(f"plant '{plant}' is a third-party FMU ({mds[plant].modelName})")
    if not is_ours(mds[controller], OUR_CONTROLLERS):
        raise NoLinearModel(f"controller '{controller}' is a third-party FMU ({mds[controller].modelName})")
    if system.algorithm != "gauss-seidel":
        raise NoLinearModel(f"the {system.algorithm} algorithm delays every connection by a step")

    model, formulation = _plant_model(system, mds, plant)
    K, K_design, T, law = _controller_gain(system, mds, controller)

    rows = []
    for connector in ("hub_angle", "hub_rate"):
        c = _source(system, controller, connector)
        if c is None or c.start_element != plant:
            raise NoLinearModel(f"controller input '{connector}' does not come from the plant")
        try:
            rows.append(c.factor * model.output(c.start_connector))
        except KeyError:
            raise NoLinearModel(f"plant output '{c.start_connector}' is not in the linear model") from None
    c = _source(system, plant, "torque")
    if c is None or c.start_element != controller or c.start_connector != "torque":
        raise NoLinearModel("the plant's torque does not come from the controller's torque")
    B = model.B * c.factor

    pc, pp = _period(system, controller), _period(system, plant)
    if pc is None or pp is None or not _multiple(T, pc) or not _multiple(T, pp):
        raise NoLinearModel(f"the controller's sample_time {T:g} s is not a multiple of the periods its "
                            f"controller and plant are stepped at ({pc}, {pp} s)")
    desc = (f"plant '{plant}' ({formulation}, {model.n_modes} flexible modes), controller '{controller}' "
            f"({law}, sampled every {T * 1e3:g} ms with zero-order hold)")
    return LinearLoop(A=model.A, B=B, Cm=np.vstack(rows), K=np.asarray(K, dtype=float).reshape(1, 2),
                      K_design=np.asarray(K_design, dtype=float).reshape(1, 2), sample_time=T, tip=model.output("tip_deflection"), plant=plant, controller=controller,
                      description=desc)


__all__ = ["NoLinearModel", "LinearLoop", "linear_loop", "find_plant", "find_controller", "find_shaper",
           "is_ours", "parameter", "PLANT_INTERFACE", "CONTROLLER_INTERFACE"]
