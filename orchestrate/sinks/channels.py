"""The channels a run is published on, written once for every destination that has channels: the MCAP
file (mcap_sink.py, timing_sink.py) and the live Foxglove view (live_sink.py) carry the same topics,
schema names, JSON schemas, units and message text, so what a viewer shows live is what it shows
when it opens results.mcap afterwards.

    component_channels(meta)    one ChannelSpec per component with logged outputs: topic = the
                                component's name, schema "smsi.<component>" listing its outputs with
                                their types, units and descriptions; spec.encode(values) is the message
    extra_channel(topic, props) one more channel ("/timing": schema "smsi.timing")
    TIMING_PROPERTIES           /timing's fields; timing_message(pacer) its message
    LOG_TOPIC, LOG_SCHEMA       /log, in Foxglove's foxglove.Log schema (JSON): a run's fault, the
                                rig's latched faults; log_message(...) one message

Times on every channel are simulation time in integer nanoseconds (sim_time_ns), so two identical
runs give identical files.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Callable, Sequence

_JSON_TYPE = {"Real": "number", "Integer": "integer", "Boolean": "integer"}


def sim_time_ns(t: float) -> int:
    return int(round(t * 1e9))


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: its topic, its schema (name and JSON-schema text) and, for a component's channel,
    the component, its outputs and the function turning their values into the message's bytes."""
    topic: str
    schema_name: str
    schema: bytes
    component: str | None = None
    names: tuple[str, ...] = ()
    encode: Callable[[Sequence], bytes] | None = None


def _property(type_name: str, unit: str | None, description: str | None) -> dict:
    """The JSON-schema property of one output: its type, and its unit and description if declared."""
    prop = {"type": _JSON_TYPE.get(type_name, "number")}
    if unit:
        prop["unit"] = unit
    if description:
        prop["description"] = description
    return prop


def _template(names, types):
    """(a %-format producing exactly json.dumps(dict(zip(names, values))) for finite values, and
    None if every output is Real (float.__repr__ them all) else each output's formatter: json
    writes floats with float.__repr__ and ints with int.__repr__ too); None (use json.dumps) for
    channels with other types."""
    if not all(t in ("Real", "Integer", "Boolean") for t in types):
        return None
    text = "{" + ", ".join(json.dumps(n).replace("%", "%%") + ": %s" for n in names) + "}"
    if all(t == "Real" for t in types):
        return text, None
    return text, tuple(float.__repr__ if t == "Real" else int.__repr__ for t in types)


def encoder(names: Sequence[str], types: Sequence[str]) -> Callable[[Sequence], bytes]:
    """values -> the message {"output": value, ...} as bytes, byte for byte json.dumps's text (a
    %-template for the common all-finite case: the JSON encoder is several times slower)."""
    names = list(names)
    dumps, isfinite = json.dumps, math.isfinite
    template = _template(names, types)

    def by_json(values):
        return dumps(dict(zip(names, values))).encode()
    if template is None:
        return by_json
    text, formats = template
    if formats is None:
        def encode(values):
            if all(map(isfinite, values)):
                return (text % tuple(map(float.__repr__, values))).encode()
            return by_json(values)
    else:
        def encode(values):
            if all(map(isfinite, values)):
                return (text % tuple([f(v) for f, v in zip(formats, values)])).encode()
            return by_json(values)
    return encode


def component_channels(meta: dict) -> list[ChannelSpec]:
    """The channel of every component with logged outputs, in meta['outputs'] order."""
    out = []
    for comp, names in meta["outputs"].items():
        if not names:
            continue
        types = meta.get("output_types", {}).get(comp, ["Real"] * len(names))
        schema = {
            "title": comp, "type": "object",
            "properties": {n: _property(ty, meta.get("units", {}).get(f"{comp}.{n}"),
                                        meta.get("descriptions", {}).get(f"{comp}.{n}"))
                           for n, ty in zip(names, types)},
            "required": list(names),
        }
        out.append(ChannelSpec(comp, f"smsi.{comp}", json.dumps(schema).encode(), comp, tuple(names),
                               encoder(names, types)))
    return out


def extra_channel(topic: str, properties: dict) -> ChannelSpec:
    """A channel that is not a component's (e.g. /timing): schema "smsi.timing" for "/timing"."""
    schema = {"title": topic, "type": "object", "properties": properties, "required": list(properties)}
    return ChannelSpec(topic, f"smsi{topic.replace('/', '.')}", json.dumps(schema).encode())


# -- /timing: a real-time run's pacing, at every communication point ----------------------------------
TIMING_TOPIC = "/timing"
TIMING_PROPERTIES = {"lateness": {"type": "number", "unit": "s"}, "overruns": {"type": "integer"}}


def timing_message(pacer) -> bytes:
    """{"lateness": seconds the point was reached after its deadline, "overruns": points late so far}."""
    return b'{"lateness": %s, "overruns": %d}' % (repr(pacer.last).encode(), pacer.overruns)


# -- /log: faults, in Foxglove's own log schema (its Log panel shows them) ----------------------------
LOG_TOPIC = "/log"
LOG_SCHEMA_NAME = "foxglove.Log"
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
LOG_SCHEMA = json.dumps({
    "title": "foxglove.Log", "type": "object",
    "description": "A log message (Foxglove's foxglove.Log schema)",
    "properties": {
        "timestamp": {"type": "object", "title": "time",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
                      "description": "Timestamp of the log message"},
        "level": {"type": "integer", "description": "Log level: 1 debug, 2 info, 3 warning, 4 error, 5 fatal",
                  "oneOf": [{"title": k.upper(), "const": v} for k, v in LOG_LEVELS.items()]},
        "message": {"type": "string", "description": "The message"},
        "name": {"type": "string", "description": "Where it comes from (a component, the run, the rig)"},
        "file": {"type": "string", "description": "File name"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
}).encode()


def log_channel() -> ChannelSpec:
    return ChannelSpec(LOG_TOPIC, LOG_SCHEMA_NAME, LOG_SCHEMA)


def log_message(time_ns: int, level: str, message: str, name: str) -> bytes:
    """One foxglove.Log message (level: a key of LOG_LEVELS)."""
    sec, nsec = divmod(int(time_ns), 1_000_000_000)
    return json.dumps({"timestamp": {"sec": sec, "nsec": nsec}, "level": LOG_LEVELS[level],
                       "message": message, "name": name, "file": "", "line": 0}).encode()
