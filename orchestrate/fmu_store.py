"""Where the built FMUs live, building them when they are missing or older than their sources, and
loading a system whose components are the project's FMUs.

$SMSI_FMU_DIR   where `smsi build` and on-demand builds put the FMUs (default build/fmus here)
$SMSI_FMU_DIRS  more folders (os.pathsep-separated) searched for FMUs an SSD names, after that one
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from .build import ALL_PARTS, FMUS, build_all

DEFAULT_DIR = Path("build") / "fmus"


def fmu_dir() -> Path:
    """build/fmus under the current directory, or $SMSI_FMU_DIR."""
    return Path(os.environ.get("SMSI_FMU_DIR", DEFAULT_DIR))


def search_dirs() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("SMSI_FMU_DIRS", "").split(os.pathsep) if p]
    return [fmu_dir()] + extra


def _newest_source_mtime() -> float:
    patterns = ("*.py", "*.c", "*.h")
    return max(p.stat().st_mtime for pattern in patterns for p in FMUS.rglob(pattern))


def stale_parts(directory: Path) -> list[str]:
    newest = _newest_source_mtime()
    return [part for part in ALL_PARTS
            if not (directory / f"{part}.fmu").exists() or (directory / f"{part}.fmu").stat().st_mtime < newest]


def ensure_fmus(directory: Path | None = None, quiet: bool | None = None) -> Path:
    """Build the FMUs that are missing or out of date; return the directory holding them."""
    directory = Path(directory) if directory is not None else fmu_dir()
    stale = stale_parts(directory)
    if stale:
        if quiet is None:
            quiet = not sys.stderr.isatty()
        if not quiet:
            print(f"building FMUs into {directory}: {', '.join(stale)}", file=sys.stderr)
        build_all(directory, parts=tuple(stale))
    return directory


def load_system(name_or_path):
    """A scenario name or a path (.ssd, folder, .ssp) as a System, building the project FMUs if needed.

    The bundled scenarios always use the project's FMUs (built or refreshed first); a user's own SSD
    triggers a build only if one of its FMUs is not found.
    """
    from .errors import SystemDescriptionError
    from .scenarios import resolve_system, ssp_root
    from .ssd import read_ssd

    ssd = resolve_system(name_or_path)
    if ssd.resolve().is_relative_to(ssp_root().resolve()):
        ensure_fmus()
        return read_ssd(ssd, search_dirs())
    try:
        return read_ssd(ssd, search_dirs())
    except SystemDescriptionError:
        ensure_fmus()
        return read_ssd(ssd, search_dirs())
