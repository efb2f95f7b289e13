"""Where the built FMUs live, and building them when they are missing or older than their sources."""
from __future__ import annotations

import os
from pathlib import Path

from .build import ALL_PARTS, FMUS, build_all

DEFAULT_DIR = Path("build") / "fmus"


def fmu_dir() -> Path:
    """build/fmus under the current directory, or $SMSI_FMU_DIR."""
    return Path(os.environ.get("SMSI_FMU_DIR", DEFAULT_DIR))


def _newest_source_mtime() -> float:
    patterns = ("*.py", "*.c", "*.h")
    return max(p.stat().st_mtime for pattern in patterns for p in FMUS.rglob(pattern))


def stale_parts(directory: Path) -> list[str]:
    newest = _newest_source_mtime()
    return [part for part in ALL_PARTS
            if not (directory / f"{part}.fmu").exists() or (directory / f"{part}.fmu").stat().st_mtime < newest]


def ensure_fmus(directory: Path | None = None, quiet: bool = True) -> Path:
    """Build the FMUs that are missing or out of date; return the directory holding them."""
    directory = Path(directory) if directory is not None else fmu_dir()
    stale = stale_parts(directory)
    if stale:
        if not quiet:
            print(f"building FMUs into {directory}: {', '.join(stale)}")
        build_all(directory, parts=tuple(stale))
    return directory
