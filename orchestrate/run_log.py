"""Read a run's log back: results.csv or results.mcap, as {'time': array, 'component.variable': array}.

    log = read_log("runs/smsi/results.mcap")
    log.data["plant.tip_deflection"], log.parameters.get("shaper.digitise_period")

results.csv: column ``time``, then one column per output (see sinks/csv_sink.py); the parameters come
from the summary.json beside it, when there is one. results.mcap: one channel per component (topic =
component name, log_time = simulation time in ns, CDR with an OMG IDL schema or JSON: see
sinks/mcap_sink.py; /log's foxglove.Log messages are not signals and are skipped) and the metadata
record "parameters" (values as Python repr). A log from a failed run holds the points up to the failure.
"""
from __future__ import annotations

import ast
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SmsiError


@dataclass
class RunLog:
    path: Path
    data: dict[str, np.ndarray]
    parameters: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)       # what the reader had to say (a truncated log)

    @property
    def signals(self) -> list[str]:
        return [k for k in self.data if k != "time"]

    def signal(self, name: str) -> np.ndarray:
        if name not in self.data or name == "time":
            raise SmsiError(f"{self.path}: no signal '{name}' in the log; known: {', '.join(self.signals)}")
        return self.data[name]


def read_log(path) -> RunLog:
    path = Path(path)
    if path.is_dir():
        for name in ("results.mcap", "results.csv"):
            if (path / name).is_file():
                return read_log(path / name)
        raise SmsiError(f"{path}: no results.mcap or results.csv in this folder")
    if not path.is_file():
        raise SmsiError(f"log not found: {path}")
    if path.suffix.lower() == ".mcap":
        return _read_mcap(path)
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    raise SmsiError(f"{path}: not a results.csv or results.mcap log (by its extension)")


def _read_csv(path: Path) -> RunLog:
    from .plots import read_results

    notes: list[str] = []
    data = read_results(path, notes)                 # has a 'time' column
    if not len(data["time"]):
        raise SmsiError(f"{path}: the log holds no rows")
    params = {}
    summary = path.parent / "summary.json"
    if summary.is_file():
        try:
            params = dict(json.loads(summary.read_text()).get("parameters") or {})
        except (OSError, ValueError):
            params = {}
    return RunLog(path, data, params, notes)


def _literal(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _read_mcap(path: Path) -> RunLog:
    """Read the records in file order (mcap's stream reader), so that a log whose run was killed
    (SIGKILL: no summary, no footer, a chunk cut short) gives the points of its complete chunks and a
    note saying it is truncated, instead of the mcap library's error about the record it cut."""
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from .sinks.channels import LOG_SCHEMA_NAME, cdr_decoder

    schemas: dict[int, Schema] = {}
    topics: dict[int, str] = {}
    decoders: dict[int, object] = {}
    columns: dict[str, dict[str, list]] = {}
    times: dict[str, list[int]] = {}
    params: dict = {}
    complete = False
    damage = None
    try:
        with open(path, "rb") as f:
            try:
                for record in StreamReader(f).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        schema = schemas.get(record.schema_id)
                        if schema is not None and schema.name == LOG_SCHEMA_NAME:
                            continue                        # a fault's text, not a signal
                        topics[record.id] = record.topic
                        decoders[record.id] = (cdr_decoder(schema.data.decode()) if record.message_encoding == "cdr"
                                               and schema is not None and schema.encoding == "omgidl" else json.loads)
                    elif isinstance(record, Message):
                        if record.channel_id not in topics:
                            continue
                        comp = topics[record.channel_id]
                        values = decoders[record.channel_id](record.data)
                        times.setdefault(comp, []).append(record.log_time)
                        cols = columns.setdefault(comp, {})
                        for k, v in values.items():
                            cols.setdefault(k, []).append(np.nan if v is None else float(v))
                    elif isinstance(record, Metadata) and record.name == "parameters":
                        params = {k: _literal(v) for k, v in record.metadata.items()}
                    elif isinstance(record, Footer):
                        complete = True
            except Exception as e:  # noqa: BLE001  (the mcap package's own types for a damaged record)
                damage = " ".join(str(e).split()) or type(e).__name__
    except OSError as e:
        raise SmsiError(f"{path}: cannot read the MCAP log: {e.strerror or e}") from None
    notes = []
    if damage is not None or not complete:
        if not times:
            raise SmsiError(f"{path}: the MCAP log is damaged or truncated and holds no complete message"
                            + (f" ({damage})" if damage else ""))
        n = min(len(v) for v in times.values())              # the points every channel has
        ref = next(iter(times.values()))[:n]
        for comp in times:
            if times[comp][:n] != ref:
                raise SmsiError(f"{path}: channel '{comp}' is logged at other times than the others")
            times[comp] = ref
            columns[comp] = {k: v[:n] for k, v in columns[comp].items()}
        notes.append(f"{path}: the MCAP log is truncated (its run did not finish writing it, e.g. killed): "
                     f"read the {n} complete points, t = {ref[0] / 1e9:g} to {ref[-1] / 1e9:g} s")
    if not times:
        raise SmsiError(f"{path}: the MCAP log holds no messages")
    ref = next(iter(times.values()))
    data: dict[str, np.ndarray] = {"time": np.asarray(ref, dtype=np.int64) / 1e9}
    for comp, cols in columns.items():
        if times[comp] != ref:
            raise SmsiError(f"{path}: channel '{comp}' is logged at other times than the others")
        for k, v in cols.items():
            if len(v) != len(ref):
                raise SmsiError(f"{path}: '{comp}.{k}' is missing from some messages")
            data[f"{comp}.{k}"] = np.asarray(v, dtype=float)
    return RunLog(path, data, params, notes)


__all__ = ["RunLog", "read_log"]
