"""SSP archives (.ssp): pack a system into one self-contained zip, and open one safely.

``pack(ssd_path, fmu_paths, out)`` writes ``SystemStructure.ssd`` (component sources rewritten to
``resources/<file>.fmu``), the .ssv files it binds plus any other .ssv beside it, and the FMUs under
``resources/``. The archive is deterministic: entries sorted by name, fixed timestamps and
permissions, so packing the same inputs twice gives identical bytes. The SSD gets OMSimulator's
fixed-step master annotation at the base step if it lacks one (the one change that no host reads
differently, see portability.py); `portability.archive_problems` says what else would stop another host.

``open_ssp(path, dest_dir)`` extracts an archive and returns the path of its ``SystemStructure.ssd``.
Before writing anything it checks every entry: absolute names, drive letters, ``..`` components,
backslashes and symbolic links are refused (zip slip) with a SystemDescriptionError naming the archive
and the entry, and nothing is extracted.
"""
from __future__ import annotations

import os
import shutil
import stat
import zipfile
from pathlib import Path, PurePosixPath
from typing import Mapping, Sequence, Union

from lxml import etree

from .errors import SmsiError, SystemDescriptionError
from .portability import add_oms_annotation
from .schema import NS_SSD, display_path
from .ssd import SSD_FILE_NAME, parse_ssd, resolve_components, source_path
from .outputs import replace_atomically

PathLike = Union[str, os.PathLike]

_EPOCH = (1980, 1, 1, 0, 0, 0)      # the earliest time a zip entry can carry
_FILE_MODE = 0o644


def _entry(zf: zipfile.ZipFile, name: str, data: bytes) -> None:
    info = zipfile.ZipInfo(name, date_time=_EPOCH)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.create_system = 3                                  # unix, so external_attr means mode bits
    info.external_attr = (stat.S_IFREG | _FILE_MODE) << 16
    zf.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED, compresslevel=6)


def pack(ssd_path: PathLike, fmu_paths: Mapping[str, PathLike] | None, out: PathLike, *,
         fmu_dirs: Sequence[PathLike] = ()) -> Path:
    """Write a self-contained .ssp archive of the SSD at ``ssd_path`` to ``out``; return ``out``.

    ``fmu_paths`` maps component names to FMU files; components not in it (or all, if it is None)
    get the FMU ``read_ssd(ssd_path, fmu_dirs)`` would find. Components sharing one FMU share one entry;
    two different FMUs with the same file name are an error. The SSD is validated and checked first,
    and gets OMSimulator's step annotation if it has none (``portability.add_oms_annotation``).
    """
    from .timegrid import make_schedule

    ssd_path = Path(ssd_path)
    out = Path(out)
    parsed = parse_ssd(ssd_path)
    shown = display_path(ssd_path)
    system = resolve_components(parsed, fmu_dirs, fmu_paths)

    entries: dict[str, bytes] = {}
    origin: dict[str, Path] = {}
    tree = parsed.tree
    for name, comp in system.components.items():
        fmu = Path(comp.source).resolve()
        entry = f"resources/{fmu.name}"
        if entry in origin and origin[entry] != fmu:
            raise SystemDescriptionError(
                f"{shown}: cannot pack: components use two different FMUs named '{fmu.name}' "
                f"({display_path(origin[entry])} and {display_path(fmu)})")
        if entry not in origin:
            origin[entry] = fmu
            entries[entry] = fmu.read_bytes()
        parsed.component_elements[name].set("source", entry)

    # Parameter sets: the ones bound (kept at their relative path when inside the SSD's folder,
    # otherwise moved to resources/) and any other .ssv beside the SSD.
    ssd_dir = ssd_path.parent.resolve()
    for binding in tree.getroot().iter(f"{{{NS_SSD}}}ParameterBinding"):
        source = binding.get("source")
        if not source:
            continue
        p = source_path(source, ssd_path.parent)
        if p is None:  # pragma: no cover - parse_ssd already refused it
            continue
        p = p.resolve()
        try:
            entry = PurePosixPath(*p.relative_to(ssd_dir).parts).as_posix()
        except ValueError:
            entry = f"resources/{p.name}"
        if entry == SSD_FILE_NAME or (entry in origin and origin[entry] != p):
            raise SystemDescriptionError(f"{shown}: cannot pack: parameter source '{source}' "
                                         f"clashes with another archive entry '{entry}'")
        origin[entry] = p
        entries[entry] = p.read_bytes()
        binding.set("source", entry)
    for p in sorted(ssd_path.parent.glob("*.ssv")):
        entry = p.name
        if entry not in entries:
            entries[entry] = p.read_bytes()

    try:
        step = make_schedule(parsed.system).base_step
    except SmsiError:
        step = None        # no step at all: `smsi run` refuses it, archive_problems says what is missing
    if step is not None:
        add_oms_annotation(tree, step)
    entries[SSD_FILE_NAME] = etree.tostring(tree, xml_declaration=True, encoding="UTF-8")

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(tmp, "w") as zf:
        for name in sorted(entries):
            _entry(zf, name, entries[name])
    replace_atomically(tmp, out)
    return out


def _bad_entry(info: zipfile.ZipInfo) -> str | None:
    """Why an archive entry may not be extracted, or None if it is safe."""
    name = info.filename
    if not name or "\x00" in name:
        return "empty or NUL in the name"
    if "\\" in name:
        return "backslash in the name"
    if name.startswith("/"):
        return "absolute path"
    if len(name) >= 2 and name[1] == ":":
        return "drive letter"
    if any(part == ".." for part in name.split("/")):
        return "'..' in the path"
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        return "symbolic link"
    if mode and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)) and stat.S_IFMT(mode):
        return "not a regular file"
    return None


def open_ssp(path: PathLike, dest_dir: PathLike) -> Path:
    """Extract the .ssp archive at ``path`` into ``dest_dir``; return the extracted SystemStructure.ssd.

    Every entry is checked before anything is written; an entry that would land outside ``dest_dir``
    (absolute path, '..', symbolic link, ...) raises SystemDescriptionError naming the archive and the
    entry, and nothing is extracted. An archive without SystemStructure.ssd at its root is refused too.
    """
    path = Path(path)
    dest = Path(dest_dir)
    shown = display_path(path)
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise SystemDescriptionError(f"{shown}: no such SSP archive") from None
    except (zipfile.BadZipFile, OSError) as e:
        raise SystemDescriptionError(f"{shown}: not a readable SSP (zip) archive: {e}") from None
    with zf:
        infos = zf.infolist()
        dest_resolved = dest.resolve()
        for info in infos:
            why = _bad_entry(info)
            if why is None:
                target = (dest_resolved / info.filename).resolve()
                if target != dest_resolved and dest_resolved not in target.parents:
                    why = "it would be written outside the destination folder"
            if why is not None:
                raise SystemDescriptionError(
                    f"{shown}: refusing to extract entry '{info.filename}': {why} (nothing extracted)")
        names = {i.filename for i in infos}
        if SSD_FILE_NAME not in names:
            raise SystemDescriptionError(f"{shown}: the archive has no {SSD_FILE_NAME} at its root")
        dest.mkdir(parents=True, exist_ok=True)
        for info in infos:
            target = dest_resolved / info.filename
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            with zf.open(info) as src, open(target, "wb") as dst:
                shutil.copyfileobj(src, dst)
    return dest / SSD_FILE_NAME
