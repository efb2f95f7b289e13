"""Small helpers shared by the Python FMU wrappers (copied into each FMU's private library package).

Why copied and not imported: two pythonfmu FMUs in one process share sys.modules, so each FMU bundles
its own copy under its own package name (smsi_<part>_lib) and can never pick up another FMU's version.
Only pythonfmu is imported here, never numpy or project packages.
"""
from __future__ import annotations

import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_KINDS = {float: Real, int: Integer, bool: Boolean, str: String}


class FmuInputError(ValueError):
    """Raised after logging: pythonfmu turns any exception into an error status of the FMI call."""


def fail(slave, message: str):
    """Log `message` with fmi2Error status and abort the current FMI call.

    pythonfmu maps a Python exception to the status fmi2Fatal for the call that raised; the log message
    (which names the parameter) reaches the importer's logger first.
    """
    slave.log(message, Fmi2Status.error)
    raise FmuInputError(message)


def register_parameters(slave, spec: dict, tunable: bool = False) -> None:
    """Register each name -> default as a parameter attribute of its Python type (float, int, bool, str)."""
    variability = Fmi2Variability.tunable if tunable else Fmi2Variability.fixed
    for name, default in spec.items():
        setattr(slave, name, default)
        kind = _KINDS[type(default)]
        slave.register_variable(kind(name, causality=Fmi2Causality.parameter, variability=variability))


def register_inputs(slave, names) -> None:
    for name in names:
        setattr(slave, name, 0.0)
        slave.register_variable(Real(name, causality=Fmi2Causality.input))


def register_outputs(slave, getters: dict) -> None:
    """Outputs computed on demand by their getter, so outputs with direct feedthrough see the inputs just set."""
    for name, getter in getters.items():
        slave.register_variable(Real(name, causality=Fmi2Causality.output, getter=getter))


def check_finite(slave, values: dict, when: str) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            fail(slave, f"output '{name}' is not finite ({value!r}) {when}")
