"""FMU files as content-addressed bytes, so that workers which do not share our disk can run them.

The driver reads each component's .fmu once (`read_fmus`) and names it by its SHA-256. A worker writes
the bytes it is sent into a folder of its own process, once per content hash (`local_path`), and the
instances load that copy and extract it there too (`extracting_into`); nothing but bytes and plain
data crosses the wire (no pickled FMU objects, no paths of the driver's machine).

Leaving no waste (`study_folder`). On a dask worker the folder is inside the worker's own local
directory, which dask manages: removed when the worker closes, and, when the worker was killed
(SIGKILL, the nanny's terminate, an out-of-memory kill: no exit handler runs), purged by the next
worker that starts with the same local directory (the nanny's restart does). Elsewhere (an
in-process study) it is a temporary folder removed when the process exits.
"""
from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import tempfile
import threading
from pathlib import Path

from .. import fmu_instance
from ..errors import SmsiError
from ..system import System

_lock = threading.Lock()
_folders: dict[str | None, Path] = {}         # dask worker's local directory (None: none) -> our folder
_written: set[tuple[Path, str]] = set()       # (folder, content hash) of the copies written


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


def study_folder() -> Path:
    """This process's folder for FMU copies and extractions (see the module docstring). Call it on the
    task's thread: dask knows its worker there only."""
    try:
        from distributed import get_worker
        base: str | None = get_worker().local_directory
    except (ImportError, ValueError):
        base = None
    with _lock:
        folder = _folders.get(base)
        if folder is None or not folder.is_dir():
            folder = Path(tempfile.mkdtemp(prefix=f"smsi-study-{os.getpid()}-", dir=base))
            _folders[base] = folder
            atexit.register(shutil.rmtree, folder, True)
        return folder


def local_path(digest: str, data: bytes, folder: Path) -> Path:
    """The copy in `folder` of the FMU with content hash `digest`, written on first use (checked)."""
    with _lock:
        path = folder / f"{digest}.fmu"
        if (folder, digest) in _written and path.is_file():
            return path
        if sha256(data) != digest:
            raise SmsiError(f"FMU {digest[:12]}: the bytes received do not match their SHA-256")
        tmp = path.with_suffix(".part")
        tmp.write_bytes(data)
        tmp.replace(path)
        _written.add((folder, digest))
        return path


@contextlib.contextmanager
def extracting_into(folder: Path):
    """Instances made inside the block extract their FMUs into `folder` (fmu_instance.extract_root)."""
    before = fmu_instance.extract_root
    fmu_instance.extract_root = str(folder)
    try:
        yield
    finally:
        fmu_instance.extract_root = before
