"""Where a component's FMU is: its ``source`` relative to the SSD's folder, else a file of that name in
each of the FMU folders given, or an explicit FMU per component (``read_ssd``'s ``fmu_dirs`` and
``fmu_paths``). FMUs are located, never opened."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence
from urllib.parse import unquote, urlsplit

from .schema import display_path
from .ssd_xml import PathLike, Reporter
from .system import System


def source_path(source: str, base_dir: Path) -> Path | None:
    """The local file a ``source`` URI names (relative to ``base_dir``), or None for non-file URIs."""
    parts = urlsplit(source)
    if parts.scheme in ("", "file") or len(parts.scheme) == 1:   # one letter: a Windows drive
        if parts.scheme == "file":
            p = Path(unquote(parts.path))
        else:
            p = Path(unquote(source))
        return p if p.is_absolute() else base_dir / p
    return None


def resolve_fmu(source: str, ssd_dir: Path, fmu_dirs: Sequence[PathLike] = ()) -> tuple[Path | None, list[Path]]:
    """Find the FMU a component's ``source`` names.

    Looks at the source relative to the SSD's folder first, then for a file of the same name in each of
    ``fmu_dirs`` in order. Returns (resolved path or None, the candidates looked at).
    """
    primary = source_path(source, ssd_dir)
    name = Path(unquote(urlsplit(source).path)).name if primary is None else primary.name
    candidates = ([primary] if primary is not None else []) + [Path(d) / name for d in fmu_dirs]
    for c in candidates:
        if c.is_file():
            return c.resolve(), candidates
    return None, candidates

def resolve_components(ssd_path: Path, system: System, sources: Mapping[str, str],
                       fmu_dirs: Sequence[PathLike] = (), fmu_paths: Mapping[str, PathLike] | None = None) -> System:
    """Locate the FMU of every component of a parsed SSD (``sources``: component -> its source
    attribute; see ``read_ssd``); sets each ``Component.source`` and returns the System."""
    rep = Reporter(ssd_path)
    explicit = {k: Path(v) for k, v in (fmu_paths or {}).items()}
    for name in explicit:
        if name not in system.components:
            raise rep.error(f"FMU given for component '{name}', which is not in the system "
                            f"(components: {', '.join(system.components)})")
    for name, comp in system.components.items():
        source = sources[name]
        if name in explicit:
            if not explicit[name].is_file():
                raise rep.error(f"component '{name}': FMU {display_path(explicit[name])} not found")
            comp.source = explicit[name].resolve()
            continue
        found, looked = resolve_fmu(source, Path(ssd_path).parent, fmu_dirs)
        if found is None:
            if not looked:
                raise rep.error(f"component '{name}': source '{source}' is not a local file")
            raise rep.error(f"component '{name}': FMU '{source}' not found "
                            f"(looked for {', '.join(display_path(p) for p in looked)})")
        comp.source = found
    return system
