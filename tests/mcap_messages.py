"""Decode results.mcap messages in tests, whatever the channel's encoding: JSON as JSON, CDR from the
channel's OMG IDL schema (written here again from the CDR rules, not with the sink's code: the 4-byte
encapsulation header, then each field aligned to its size counted from after the header)."""
from __future__ import annotations

import json
import re
import struct

_FIELD = re.compile(r'^\s*(?:@unit\("(?P<unit>(?:[^"\\]|\\.)*)"\)\s+)?(?P<type>double|long)\s+(?P<name>\w+);')


def idl_fields(schema_text: str) -> list[tuple[str, str, str | None]]:
    """(name, 'double' | 'long', unit or None) of every field of an smsi channel's IDL."""
    out = []
    for line in schema_text.splitlines():
        m = _FIELD.match(line)
        if m:
            unit = m.group("unit")
            out.append((m.group("name"), m.group("type"), None if unit is None else unit.replace('\\"', '"')))
    return out


def idl_notes(schema_text: str) -> dict[str, str]:
    """name -> the comment after the field (its description), for the fields that have one."""
    out = {}
    for line in schema_text.splitlines():
        m = _FIELD.match(line)
        if m and "//" in line[m.end():]:
            out[m.group("name")] = line[m.end():].split("//", 1)[1].strip()
    return out


def decode(schema, channel, data: bytes) -> dict:
    if channel.message_encoding == "json":
        return json.loads(data)
    assert channel.message_encoding == "cdr" and schema.encoding == "omgidl"
    assert data[:4] == b"\x00\x01\x00\x00", data[:4]
    body = data[4:]
    at, out = 0, {}
    for name, type_, _ in idl_fields(schema.data.decode()):
        size, fmt = (8, "<d") if type_ == "double" else (4, "<i")
        at = (at + size - 1) // size * size
        out[name] = struct.unpack_from(fmt, body, at)[0]
        at += size
    assert at == len(body), (at, len(body))
    return out
