"""Closed-loop modes from the FMUs themselves: a short excitation run through our master, identified.

For loops with no exact linear model here (a third-party plant or controller FMU, a nonlinear law, the
Jacobi algorithm): the system is run as configured, with the shaper (if any) passed through
(``type = none``) so that the scenario's command excites every mode, and the free response of the tip
deflection after the controller's reference stops changing is identified by modal_id.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass

import numpy as np

from ..errors import SmsiError
from .modal_id import Identification, IdentificationError, free_response_start, identify_free_response
from ..system import System

TIP = "tip_deflection"


@dataclass
class Excitation:
    identification: Identification
    signal: str              # the identified column, 'plant.tip_deflection'
    start: float             # where the free response starts (s)
    data: dict               # the run's arrays


def identify_by_simulation(system: System, *, plant: str, controller: str, shaper: str | None,
                           replace=None, sets=(), parameters=None, stop_time: float | None = None) -> Excitation:
    """Run `system` (overrides as for smsi run) with the shaper passed through and identify the plant's
    tip deflection after the reference settles. SmsiError with one line when nothing can be found."""
    from ..run import run

    extra = [f"{shaper}.type=none"] if shaper else []
    with tempfile.TemporaryDirectory(prefix="smsi-excite-") as tmp:
        result = run(system, tmp, replace=replace, sets=list(sets) + extra, parameters=parameters,
                     stop_time=stop_time, log=True, plots=False, progress=False)
    data = result.data or {}
    signal = f"{plant}.{TIP}"
    if signal not in data:
        raise SmsiError(f"the excitation run logged no '{signal}'")
    ref = _reference_column(system, controller, data)
    t = np.asarray(data["time"])
    start = free_response_start(t, data[ref]) if ref else float(t[0])
    if start is None:
        raise SmsiError(f"the excitation run's reference '{ref}' changes until the end "
                        f"(t = {t[-1]:g} s): no free response to identify")
    window = t >= start
    try:
        ident = identify_free_response(t[window], np.asarray(data[signal])[window])
    except IdentificationError as e:
        raise SmsiError(f"excitation run, '{signal}' from t = {start:g} s: {e}") from None
    return Excitation(ident, signal, start, data)


def _reference_column(system: System, controller: str, data: dict) -> str | None:
    for c in system.connections:
        if c.end_element == controller and c.end_connector == "reference":
            col = f"{c.start_element}.{c.start_connector}"
            return col if col in data else None
    return None


__all__ = ["Excitation", "identify_by_simulation"]
