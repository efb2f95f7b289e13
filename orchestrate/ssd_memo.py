"""A bundled scenario's SSD read once per content and code: parse_ssd's result kept in the user's cache.

Why: reading an SSD takes lxml (its line numbers are in every error message) and the SSP schemas:
about 25 ms of a 150 ms `smsi run smsi --native --no-log`, the same work for every run of the same
file. Only a read that succeeded is kept, so an SSD with a mistake is read by parse_ssd every time and
gets its one-line error from there.

An entry is used when all of these are as they were when it was written, else the SSD is read again
and the entry rewritten:
  * the SSD's path as given and, for a relative one, the working folder (messages show paths
    relative to it, and the System keeps some of them);
  * the bytes of the SSD and of every parameter file it binds (SHA-256);
  * the state (size, mtime, ctime, inode) of the code that reads it (orchestrate/*.py, fmus/*.py) and
    of the installed lxml and fmpy (whose SSP schemas validate it), as fmu_store's source key does.
Only the bundled scenarios (ssp/<name>/) are kept, at most MAX_ENTRIES entries (the oldest go first):
a user's SSDs, written to temporary folders by tests and studies alike, would fill the cache.
"""
from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

from .fmu_store import cache_root, file_states_signature, package_file
from .system import System

MAX_ENTRIES = 64
_FORMAT = 1                    # bump when the entry's layout changes


def _code_files() -> list[tuple[str, Path | None]]:
    orchestrate = Path(__file__).resolve().parent
    files = [(p.name, p) for folder in (orchestrate, orchestrate.parent / "fmus")
             for p in sorted(folder.glob("*.py"))]
    return files + [(package, package_file(package)) for package in ("lxml", "fmpy")]


def _entry_path(ssd: Path) -> Path:
    where = f"{ssd}\0{'' if ssd.is_absolute() else os.getcwd()}"
    return cache_root().parent / "ssd" / (hashlib.sha256(where.encode()).hexdigest()[:24] + ".pickle")


def _digest(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def parsed_system(ssd: Path) -> tuple[System, dict[str, str]]:
    """(System, component -> source attribute) of a bundled scenario's SSD, as parse_ssd gives them.
    Raises SystemDescriptionError as parse_ssd does (a failed read is never kept)."""
    ssd = Path(ssd)
    entry = _entry_path(ssd)
    code = file_states_signature(_code_files())
    try:
        with open(entry, "rb") as f:
            stored = pickle.load(f)
        if (stored["format"] == _FORMAT and stored["code"] == code
                and all(_digest(Path(p)) == d for p, d in stored["inputs"])):
            return stored["system"], stored["sources"]
    except (OSError, EOFError, pickle.UnpicklingError, ImportError, AttributeError, KeyError, TypeError,
            ValueError):       # no entry, or a damaged one or one of another version: read the SSD again
        pass
    from .fmu_location import source_path
    from .ssd import parse_ssd

    parsed = parse_ssd(ssd)
    inputs = [ssd, *(source_path(s, ssd.parent) for s in parsed.ssv_sources)]
    _store(entry, {"format": _FORMAT, "code": code, "system": parsed.system, "sources": parsed.sources,
                   "inputs": [(str(p), _digest(p)) for p in inputs if p is not None]})
    return parsed.system, parsed.sources


def _store(entry: Path, stored: dict) -> None:
    """Write the entry atomically; then drop the oldest beyond MAX_ENTRIES. A read-only cache is no
    error: the SSD is only read every time."""
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = entry.with_name(f".{entry.name}.{os.getpid()}")
        with open(tmp, "wb") as f:
            pickle.dump(stored, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, entry)
        entries = sorted(entry.parent.glob("*.pickle"), key=lambda p: p.stat().st_mtime_ns)
        for old in entries[:-MAX_ENTRIES]:
            old.unlink(missing_ok=True)
    except OSError:
        pass
