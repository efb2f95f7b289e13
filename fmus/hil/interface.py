"""The hil adapter's interface (plain data, no numpy: see fmus/interface.py).

It has the plant's connectors, in the plant's units (fmus/plant/interface.py; restated here because
the FMU bundles fmus/hil only, and tests/test_hil_fmu.py checks they agree), so `--replace
plant=hil.fmu` swaps a rig in for the simulated link; the plant's modal coordinates and model
parameters it has not (a rig has neither). Its own outputs show the link: the measurement's rig time
and age, the round trip, the consecutive misses, and every datagram counter of both sides.
"""
from __future__ import annotations

from ..interface import DefaultExperiment, Interface, Variable, parameter, real_input, real_output
from .protocol import COUNTER_NAMES
from .window import SIDES, counter_output

# the plant's outputs: name, unit, description
_MEASURED = (
    ("hub_angle", "rad", "Hub angle theta, from the rig's encoder"),
    ("hub_rate", "rad/s", "Hub angular rate theta', from the rig's tachometer"),
    ("tip_deflection", "m", "Elastic tip deflection from the rigid-body line, from the rig's tip sensor"),
    ("tip_arc", "m", "Arc traversed by the tip: length * hub_angle + tip_deflection, as the rig computes it"),
)
_LINK = (
    ("rig_time", "Rig time of the measurement: seconds since the rig homed for this session", "s"),
    ("measurement_age", "Age of the measurement when doStep returned (the rig's sample age, plus the "
                        "one-way transit, plus the time since it arrived)", "s"),
    ("round_trip_time", "Round trip of the last exchange answered, on the adapter's clock", "s"),
    ("rig_torque", "Torque the rig applied over its last tick (after saturation, limit switch and "
                   "watchdog), in the plant's torque units", "1"),
)
_COUNTER_TEXT = {"sent": "datagrams sent", "received": "datagrams received", "lost": None}
_LOST = {"adapter": "exchanges without a valid reply in time (missed replies)",
         "rig": "commands skipped in the sequence (never arrived in order)"}


def _integer_output(name: str, vr: int, description: str) -> Variable:
    return Variable(name, vr, "output", "Integer", description, "discrete")


def _counters(first_vr: int) -> list[Variable]:
    out, vr = [], first_vr
    for side in SIDES:
        for n in COUNTER_NAMES:
            text = _COUNTER_TEXT.get(n, f"datagrams dropped as {n}") if n != "lost" else _LOST[side]
            who = "by the adapter" if side == "adapter" else "by the rig (as of its last report)"
            out.append(_integer_output(counter_output(side, n), vr, f"Link counter: {text}, {who}"))
            vr += 1
    return out


_OUT0 = 1
_LINK0 = _OUT0 + len(_MEASURED)
_MISSED = _LINK0 + len(_LINK)
_COUNTER0 = _MISSED + 1
_P0 = _COUNTER0 + len(SIDES) * len(COUNTER_NAMES)

INTERFACE = Interface(
    part="hil",
    model_identifier="hil",
    description="Hardware-in-the-loop adapter: the plant's connectors, served by a rig over the signed UDP "
                "rig link (one exchange per doStep); no direct feedthrough",
    default_experiment=DefaultExperiment(0.0, 5.0, 0.001),
    variables=(
        real_input("torque", 0, "Motor command u sent to the rig for the step [t, t+h) (the plant's "
                                "torque input, dimensionless controller units)", "1"),
        *[real_output(n, _OUT0 + i, text, unit) for i, (n, unit, text) in enumerate(_MEASURED)],
        *[real_output(n, _LINK0 + i, text, unit, variability="discrete") for i, (n, text, unit) in enumerate(_LINK)],
        _integer_output("missed_replies", _MISSED, "Exchanges missed in a row, bridged by holding the last "
                                                   "measurement"),
        *_counters(_COUNTER0),
        parameter("host", _P0, "127.0.0.1", "Address of the rig"),
        parameter("port", _P0 + 1, 50111, "UDP port of the rig", min=1, max=65535),
        parameter("timeout", _P0 + 2, 0.005, "How long an exchange waits for the rig's reply", "s", min=0.0),
        parameter("key", _P0 + 3, "", "Shared secret of the link, at least 16 bytes: env:NAME, file:PATH "
                                      "(mode 0600) or the text itself (recorded as <secret>)"),
        parameter("max_missed_replies", _P0 + 4, 3, "Missed replies in a row bridged by holding the last "
                                                   "measurement; one more ends the run", min=0),
        parameter("reset_fault", _P0 + 5, False, "Clear a fault latched on the rig when connecting (the "
                                                "explicit reset; a pressed limit switch is never cleared)"),
        parameter("insecure_no_key", _P0 + 6, False, "Run the link without a key, unauthenticated (anyone on "
                                                    "the machine can command the rig): loopback rigs only, and "
                                                    "the rig must be started with --insecure-no-key too"),
        Variable("link_authenticated", _P0 + 7, "output", "Boolean", "True if the link is authenticated by a "
                                                                    "shared key, false with insecure_no_key",
                 "discrete", initial_dependencies=("insecure_no_key",)),
    ),
)
