"""Small helpers shared by the Python FMU wrappers (copied into each FMU's private library package).

Why copied and not imported: two pythonfmu FMUs in one process share sys.modules, so each FMU bundles
its own copy under its own package name (smsi_<part>_lib) and can never pick up another FMU's version.
Only pythonfmu is imported here, never numpy or project packages: the part's interface declaration
(fmus/<part>/interface.py, plain data) is passed in by the FMU class.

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

# FMI type of a declared variable -> pythonfmu class; an Enumeration travels as Integer (its item code)
_KINDS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String, "Enumeration": Integer}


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


def register_interface(slave, interface, getters: dict) -> None:
    """Register every variable of the part's declaration, in value-reference order.

    pythonfmu numbers variables in registration order, so registering in that order gives each one its
    declared value reference (checked here: a mismatch fails the build, which instantiates the class).
    Parameters and inputs become attributes holding their start value (an Enumeration holds its item
    code: read it with ``choice``); each output is computed on demand by its getter, so feedthrough
    outputs see the inputs just set. A getter that fails logs the error and reads 0.0: outputs are never
    NaN and never raise.
    """
    slave._smsi_interface = interface
    outputs = set(interface.names("output"))
    if set(getters) != outputs:
        raise RuntimeError(f"{interface.part}: getters for {sorted(getters)}, declared outputs {sorted(outputs)}")
    for v in interface.variables:
        options = dict(causality=getattr(Fmi2Causality, v.causality),
                       variability=getattr(Fmi2Variability, v.variability), description=v.description)
        if v.causality == "output":
            options["getter"] = _safe_getter(slave, getters[v.name])
        else:
            setattr(slave, v.name, v.start_code)
        registered = _KINDS[v.type](v.name, **options)
        slave.register_variable(registered)
        if registered.value_reference != v.value_reference:
            raise RuntimeError(f"{interface.part}: '{v.name}' registered with value reference "
                               f"{registered.value_reference}, declared {v.value_reference}")


def choice(slave, name: str) -> str:
    """The item name an Enumeration parameter holds; an unknown code fails naming the parameter."""
    enumeration = slave._smsi_interface.variable(name).enumeration
    code = getattr(slave, name)
    item = enumeration.name_of(code)
    if item is None:
        fail(f"parameter '{name}' must be one of {enumeration.listing()}, got {code!r}")
    return item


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
