"""The command generator's interface (plain data, no numpy: see fmus/interface.py).

The profile names are fmus/command/profiles.py KNOWN_PROFILES and the start values its Profile
defaults, so the profiles module stays the one place they are defined.
"""
from __future__ import annotations

from ..interface import DefaultExperiment, Enumeration, Interface, Item, items, parameter, real_output
from .profiles import KNOWN_PROFILES, Profile

_PROFILE_TEXT = {
    "step": "0 before start_time, amplitude from start_time on",
    "ramp": "Linear from 0 at start_time to amplitude at start_time + duration, then held",
    "smooth": "Minimum-jerk quintic from 0 to amplitude over duration (zero rate and acceleration at both "
              "ends)",
    "table": "Through the points of parameter 'table', held or interpolated (parameter 'interpolation')",
}
PROFILE = Enumeration("CommandProfile", "The shape of the command",
                      tuple(Item(name, k, _PROFILE_TEXT[name]) for k, name in enumerate(KNOWN_PROFILES, 1)))
INTERPOLATION = Enumeration("TableInterpolation", "How a table profile goes from point to point", items(
    ("hold", "Piecewise constant: each value holds until the next point (the shaper is exact for it)"),
    ("linear", "Piecewise linear between the points"),
))

_D = Profile()
_PROFILE_PARAMETERS = ("profile", "amplitude", "start_time", "duration", "offset", "table", "interpolation")

INTERFACE = Interface(
    part="command",
    model_identifier="command",
    description="Reference generator for the paper's slews: step, ramp, smooth point-to-point, table",
    default_experiment=DefaultExperiment(0.0, 5.0, 0.001),
    variables=(
        real_output("command", 0, "The command (hub angle reference) at the communication point: "
                                  "offset + profile(t)", "rad", initial_dependencies=_PROFILE_PARAMETERS),
        parameter("profile", 1, _D.kind, "Shape of the command", enumeration=PROFILE),
        parameter("amplitude", 2, _D.amplitude, "Size of the slew (the paper's 90 degrees: pi/2 rad, which "
                                                "it prints as 1.5708)", "rad"),
        parameter("start_time", 3, _D.start_time, "When the step, ramp or smooth slew starts", "s"),
        parameter("duration", 4, _D.duration, "Duration of the ramp or smooth slew (> 0)", "s"),
        parameter("offset", 5, _D.offset, "Added to every profile", "rad"),
        parameter("table", 6, "", "Points 't:v; t:v; ...' (s: rad, times increasing) for profile 'table'"),
        parameter("interpolation", 7, _D.interpolation, "Between table points (profile table)",
                  enumeration=INTERPOLATION),
    ),
)
