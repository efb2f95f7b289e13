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
run leaves a complete, readable file with the points up to the failure, and the failure itself on
/log (a foxglove.Log message at the last point's time; see channels.py for every channel's schema).
"""
from __future__ import annotations

import json
import math
import numbers
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

from .channels import ChannelSpec, component_channels, extra_channel, log_channel, log_message, sim_time_ns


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


class McapSink:
    def __init__(self, path, compression: str = "zstd"):
        self.path = Path(path)
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self._f = None
        self._w = None
        self._channels: dict[str, tuple[int, object]] = {}    # component -> (channel id, encoder)
        self._log = None                                       # /log's channel id, once a fault came
        self._seq = 0

    def open(self, system, meta):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self._w = Writer(self._f, compression=self.compression)
        self._w.start(profile="", library="smsi")
        for spec in component_channels(meta):
            self._channels[spec.component] = (self._register(spec), spec.encode)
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

    def _register(self, spec: ChannelSpec) -> int:
        sid = self._w.register_schema(name=spec.schema_name, encoding="jsonschema", data=spec.schema)
        return self._w.register_channel(topic=spec.topic, message_encoding="json", schema_id=sid)

    def write(self, t, values_by_component):
        ns = sim_time_ns(t)
        add = self._w.add_message
        seq = self._seq
        for comp, (cid, encode) in self._channels.items():
            add(cid, ns, encode(values_by_component[comp]), ns, seq)
        self._seq = seq + 1

    def add_channel(self, topic: str, properties: dict) -> int:
        """Register one more JSON channel (e.g. /timing) after open(); its id for add()."""
        return self._register(extra_channel(topic, properties))

    def add(self, channel_id: int, t: float, data: bytes) -> None:
        """One message on a channel from add_channel, at simulation time t."""
        ns = sim_time_ns(t)
        self._w.add_message(channel_id, ns, data, ns, max(self._seq - 1, 0))   # the point write() just logged

    def fault(self, t: float, name: str, message: str) -> None:
        """The run's fault on /log (foxglove.Log, level error) at simulation time t; the channel is
        registered with the first fault, so a run without one keeps its file as before."""
        if self._w is None:
            return
        if self._log is None:
            self._log = self._register(log_channel())
        self.add(self._log, t, log_message(sim_time_ns(t), "error", message, name))

    def close(self):
        try:
            if self._w is not None:
                self._w.finish()
        finally:
            self._w = None
            if self._f is not None:
                self._f.close()
                self._f = None
