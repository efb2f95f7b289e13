"""Secrets never reach a run's records: how summary.json, the MCAP metadata and MasterResult show them.

A parameter is a secret when its name is `key` or ends in `_key`, `secret` or `password` (the hil
adapter's shared secret is `key`). Its value is recorded as given when it is a reference (`env:NAME`,
`file:PATH`: fmus/hil/keys.py) and as '<secret>' when it is the secret itself.
"""
from __future__ import annotations

from typing import Iterable, Mapping

from smsi.fmus.hil.keys import shown

__all__ = ["is_secret", "shown", "shown_parameters", "shown_sets"]

_SUFFIXES = ("_key", "secret", "password")


def is_secret(name: str) -> bool:
    """True for a parameter name (VARIABLE or COMPONENT.VARIABLE) that holds a secret."""
    var = name.rsplit(".", 1)[-1].lower()
    return var == "key" or var.endswith(_SUFFIXES)


def shown_parameters(parameters: Mapping[str, object]) -> dict:
    """'component.variable' -> value, secrets shown as fmus.hil.keys.shown does."""
    return {k: shown(v) if is_secret(k) and isinstance(v, str) else v for k, v in parameters.items()}


def shown_sets(sets: Iterable[str]) -> list[str]:
    """'C.V=X' assignments as given, a secret's X shown as fmus.hil.keys.shown does."""
    out = []
    for item in sets:
        left, eq, right = str(item).partition("=")
        out.append(f"{left}={shown(right.strip())}" if eq and is_secret(left.strip()) else str(item))
    return out
