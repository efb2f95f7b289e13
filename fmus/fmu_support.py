"""Small helpers shared by the Python FMU wrappers (copied into each FMU's private library package).

Why copied and not imported: two pythonfmu FMUs in one process share sys.modules, so each FMU bundles
its own copy under its own package name (smsi_<part>_lib) and can never pick up another FMU's version.
Only pythonfmu is imported here, never numpy or project packages.

Why no exception may leave an FMU callback: pythonfmu 0.7 turns a Python exception into fmi2Fatal, and
its exception path corrupts the host interpreter's reference counts (we saw the host segfault in a later
garbage collection). So every callback is guarded: an error is logged with status fmi2Error (the message
names the parameter), the instance is marked failed, outputs stay finite, and every later doStep
returns False, which pythonfmu reports as fmi2Discard. The orchestrator stops on the logged error.
"""
from __future__ import annotations

import functools
import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

_KINDS = {float: Real, int: Integer, bool: Boolean, str: String}


class FmuInputError(ValueError):
    """A bad parameter or input; the message names it."""


def fail(message: str):
    """Abort the current callback with a message that names the offending parameter or input."""
    raise FmuInputError(message)


def _record(slave, error: Exception) -> None:
    text = str(error) if isinstance(error, ValueError) else f"{type(error).__name__}: {error}"
    if getattr(slave, "fmu_error", None) is None:
        slave.fmu_error = text
    slave.log(text, Fmi2Status.error)


def guarded(default):
    """Decorate an FMU callback: any exception is logged as fmi2Error and `default` returned instead."""
    def decorate(method):
        @functools.wraps(method)
        def wrapper(self, *args, **kwargs):
            try:
                return method(self, *args, **kwargs)
            except Exception as error:   # noqa: BLE001 - nothing may reach pythonfmu's C++ layer
                _record(self, error)
                return default
        return wrapper
    return decorate


def refuse_if_failed(slave) -> bool:
    """True (after logging the reason again) when an earlier error makes stepping meaningless."""
    if getattr(slave, "fmu_error", None) is not None:
        slave.log(f"cannot step: {slave.fmu_error}", Fmi2Status.error)
        return True
    return False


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
    """Outputs computed on demand by their getter (so feedthrough outputs see the inputs just set).

    A getter that fails logs the error and reads 0.0: outputs are never NaN and never raise.
    """
    for name, getter in getters.items():
        slave.register_variable(Real(name, causality=Fmi2Causality.output, getter=_safe_getter(slave, getter)))


def _safe_getter(slave, getter):
    def read():
        try:
            value = float(getter())
        except Exception as error:   # noqa: BLE001
            _record(slave, error)
            return 0.0
        return value if math.isfinite(value) else 0.0
    return read


def check_finite(values: dict, when: str) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            fail(f"'{name}' is not finite ({value!r}) {when}")
