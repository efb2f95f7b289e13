"""FMU files as content-addressed bytes, so that workers which do not share our disk can run them.

The driver reads each component's .fmu once (`read_fmus`) and names it by its SHA-256. A worker writes
the bytes it is sent into a temporary folder of its own process, once per content hash
(`local_path`), and the instances load that copy; nothing but bytes and plain data crosses the wire
(no pickled FMU objects, no paths of the driver's machine). The copies are removed when the process
exits.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import threading
from pathlib import Path

from ..errors import SmsiError
from ..system import System

_lock = threading.Lock()
_local: dict[str, Path] = {}
_folder: list[Path] = []


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_fmus(system: System) -> tuple[dict[str, str], dict[str, bytes]]:
    """(component -> content hash, content hash -> bytes) for every component's FMU file."""
    refs: dict[str, str] = {}
    blobs: dict[str, bytes] = {}
    for name, comp in system.components.items():
        try:
            data = Path(comp.source).read_bytes()
        except OSError as e:
            raise SmsiError(f"component '{name}': cannot read {comp.source}: {e.strerror or e}") from None
        digest = sha256(data)
        refs[name] = digest
        blobs[digest] = data
    return refs, blobs


def _process_folder() -> Path:
    if not _folder:
        folder = Path(tempfile.mkdtemp(prefix=f"smsi-study-{os.getpid()}-"))
        _folder.append(folder)
        atexit.register(shutil.rmtree, folder, True)
    return _folder[0]


def local_path(digest: str, data: bytes) -> Path:
    """This process's copy of the FMU with content hash `digest`, written on first use (checked)."""
    with _lock:
        path = _local.get(digest)
        if path is not None and path.is_file():
            return path
        if sha256(data) != digest:
            raise SmsiError(f"FMU {digest[:12]}: the bytes received do not match their SHA-256")
        path = _process_folder() / f"{digest}.fmu"
        tmp = path.with_suffix(".part")
        tmp.write_bytes(data)
        tmp.replace(path)
        _local[digest] = path
        return path
