"""results.mcap: one JSON channel per component (topic = component name), schema listing its outputs.

Each channel's JSON schema gives every output its type, and the "unit" and "description" its FMU's
model description declares (for the outputs that declare them).

Each communication point is one message per component, {"output": value, ...}, with
log_time = publish_time = simulation time in integer nanoseconds (round(t * 1e9)), so two identical runs
give identical files. The system description is attached ("application/xml"); the parameter values
(SSD bindings and every override, as set) are the metadata record "parameters", and the run settings
(algorithm, steps, periods, the overrides given, the unit conversions applied) the record "run".
MCAP metadata maps strings to strings: a string is written as it is ("step", not "'step'"), a number
as its shortest round-trip text ("0.001", "5000"), a boolean as "true"/"false", and a list or mapping
as JSON. The writer is finished in close(), which the master calls also after a failure, so a failed
run leaves a complete, readable file with the points up to the failure.
"""
from __future__ import annotations

import json
import math
import numbers
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

_JSON_TYPE = {"Real": "number", "Integer": "integer", "Boolean": "integer"}


def sim_time_ns(t: float) -> int:
    return int(round(t * 1e9))


def metadata_text(value) -> str:
    """A value as MCAP metadata text: see the module docstring (None is "null", as in JSON)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        v = float(value)
        return repr(v) if math.isfinite(v) else ("NaN" if v != v else ("inf" if v > 0 else "-inf"))
    return json.dumps(value, default=str)


def _property(type_name: str, unit: str | None, description: str | None) -> dict:
    """The JSON-schema property of one output: its type, and its unit and description if declared."""
    prop = {"type": _JSON_TYPE.get(type_name, "number")}
    if unit:
        prop["unit"] = unit
    if description:
        prop["description"] = description
    return prop


class McapSink:
    def __init__(self, path, compression: str = "zstd"):
        self.path = Path(path)
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self._f = None
        self._w = None
        self._channels: dict[str, tuple[int, list[str]]] = {}
        self._seq = 0

    def open(self, system, meta):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self._w = Writer(self._f, compression=self.compression)
        self._w.start(profile="", library="smsi")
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
            sid = self._w.register_schema(name=f"smsi.{comp}", encoding="jsonschema",
                                          data=json.dumps(schema).encode())
            cid = self._w.register_channel(topic=comp, message_encoding="json", schema_id=sid)
            self._channels[comp] = (cid, list(names), self._template(names, types))
        if meta.get("ssd_text"):
            self._w.add_attachment(create_time=0, log_time=0, name=meta.get("ssd_name") or "system.ssd",
                                   media_type="application/xml", data=meta["ssd_text"].encode("utf-8"))
        self._w.add_metadata("parameters", {k: metadata_text(v) for k, v in meta.get("parameters", {}).items()})
        run = {k: meta[k] for k in ("scenario", "source", "algorithm", "start_time", "stop_time",
                                    "base_step", "macro_step", "n_steps") if k in meta}
        run["periods"] = meta.get("periods", {})
        run["overrides"] = meta.get("overrides", {})
        run["unit_conversions"] = meta.get("unit_conversions", [])
        self._w.add_metadata("run", {k: metadata_text(v) for k, v in run.items()})

    @staticmethod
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

    def write(self, t, values_by_component):
        ns = sim_time_ns(t)
        add = self._w.add_message
        seq = self._seq
        for comp, (cid, names, template) in self._channels.items():
            values = values_by_component[comp]
            if template is not None and all(map(math.isfinite, values)):
                text, formats = template
                if formats is None:
                    data = (text % tuple(map(float.__repr__, values))).encode()
                else:
                    data = (text % tuple([f(v) for f, v in zip(formats, values)])).encode()
            else:
                data = json.dumps(dict(zip(names, values))).encode()
            add(cid, ns, data, ns, seq)
        self._seq = seq + 1

    def add_channel(self, topic: str, properties: dict) -> int:
        """Register one more JSON channel (e.g. /timing) after open(); its id for add()."""
        schema = {"title": topic, "type": "object", "properties": properties, "required": list(properties)}
        sid = self._w.register_schema(name=f"smsi{topic.replace('/', '.')}", encoding="jsonschema",
                                      data=json.dumps(schema).encode())
        return self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)

    def add(self, channel_id: int, t: float, data: bytes) -> None:
        """One message on a channel from add_channel, at simulation time t."""
        ns = sim_time_ns(t)
        self._w.add_message(channel_id, ns, data, ns, max(self._seq - 1, 0))   # the point write() just logged

    def close(self):
        try:
            if self._w is not None:
                self._w.finish()
        finally:
            self._w = None
            if self._f is not None:
                self._f.close()
                self._f = None
