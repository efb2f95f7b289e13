"""Helpers every SSD reading module shares: qualified tag names, element children, and the reporter
that prefixes one-line errors with the file."""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Union

from .errors import SystemDescriptionError
from .schema import NS_SSC, NS_SSD, display_path

if TYPE_CHECKING:
    from lxml import etree

PathLike = Union[str, os.PathLike]


def ssd_tag(tag: str) -> str:
    return f"{{{NS_SSD}}}{tag}"


def ssc_tag(tag: str) -> str:
    return f"{{{NS_SSC}}}{tag}"


def local_name(el: etree._Element) -> str:
    """The tag without its namespace (lxml's QName would need lxml imported here: see schema.parse)."""
    return el.tag.rpartition("}")[2]


def child_elements(parent: etree._Element | None) -> list[etree._Element]:
    """Element children (no comments or processing instructions)."""
    return [] if parent is None else [c for c in parent if isinstance(c.tag, str)]


class Reporter:
    """Builds one-line errors prefixed with the file shown relative to the working directory."""

    def __init__(self, path: PathLike):
        self.path = Path(path)
        self.shown = display_path(path)

    def error(self, message: str) -> SystemDescriptionError:
        return SystemDescriptionError(f"{self.shown}: {message}")
