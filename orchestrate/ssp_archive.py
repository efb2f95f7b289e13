"""SSP archives (.ssp): pack a system into one self-contained zip, and open one safely.

``pack(ssd_path, fmu_paths, out)`` writes ``SystemStructure.ssd`` (component sources rewritten to
``resources/<file>.fmu``), the .ssv files it binds plus any other .ssv beside it, and the FMUs under
``resources/``. The archive is deterministic: entries sorted by name, fixed timestamps and
permissions, so packing the same inputs twice gives identical bytes. The SSD gets OMSimulator's
fixed-step master annotation at the base step if it lacks one (the one change that no host reads
differently, see portability.py); `portability.archive_problems` says what else would stop another host.

``open_ssp(path, dest_dir)`` extracts what an archive's SSD needs and returns the path of its
``SystemStructure.ssd``. Before writing anything it checks every entry's name: absolute names, drive
letters, ``..`` components, backslashes and symbolic links are refused (zip slip). Then it extracts the
SSD alone, checks that every FMU and parameter file it names is an entry of the archive, and only then
extracts those entries (nothing else: an archive may carry anything beside them). No entry may be
larger than the limit (``max_entry_size()``: 1 GiB, or ``$SMSI_SSP_MAX_ENTRY_SIZE``), by the size its
header declares or by the bytes it really decompresses to, counted as they are written, so a zip bomb
stops at the limit. Every refusal is a one-line SystemDescriptionError naming the archive and the
entry, and leaves nothing extracted.
"""
from __future__ import annotations

import os
import re
import shutil
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath
from typing import Mapping, Sequence, Union

from lxml import etree

from .errors import SmsiError, SystemDescriptionError
from .portability import add_oms_annotation
from .schema import NS_SSD, display_path
from .fmu_location import resolve_components, source_path
from .ssd import SSD_FILE_NAME, load_tree, parse_ssd
from .outputs import replace_atomically

PathLike = Union[str, os.PathLike]

_EPOCH = (1980, 1, 1, 0, 0, 0)      # the earliest time a zip entry can carry
_FILE_MODE = 0o644

MAX_ENTRY_SIZE_VARIABLE = "SMSI_SSP_MAX_ENTRY_SIZE"
DEFAULT_MAX_ENTRY_SIZE = 1 << 30    # 1 GiB: FMUs with several platforms' binaries and big tables fit
_SIZE_SUFFIXES = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
_CHUNK = 1 << 20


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
    system = resolve_components(parsed.path, parsed.system, parsed.sources, fmu_dirs, fmu_paths)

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


def max_entry_size() -> int:
    """The most bytes one archive entry may decompress to: ``$SMSI_SSP_MAX_ENTRY_SIZE`` (bytes, or a
    number with a K, M, G or T suffix, binary: ``2G`` is 2 GiB), else DEFAULT_MAX_ENTRY_SIZE."""
    text = os.environ.get(MAX_ENTRY_SIZE_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MAX_ENTRY_SIZE
    m = re.fullmatch(r"(\d+(?:\.\d*)?)\s*([KMGT]?)(?:I?B)?", text.upper())
    value = int(float(m.group(1)) * _SIZE_SUFFIXES[m.group(2)]) if m else 0
    if value < 1:
        raise SmsiError(f"{MAX_ENTRY_SIZE_VARIABLE}={text!r}: not a size (a number of bytes of at least 1, "
                        f"or with a K, M, G or T suffix, e.g. 2G)")
    return value


def _size_text(n: int) -> str:
    for unit, factor in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= factor:
            return f"{n / factor:.4g} {unit}"
    return f"{n} bytes"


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


def _referenced_entries(ssd: Path, dest: Path, files: Mapping[str, zipfile.ZipInfo], shown: str) -> list[str]:
    """The archive entries the extracted SSD at ``ssd`` names (component FMUs, then parameter files),
    each checked to be a file entry of the archive."""
    root = load_tree(ssd).getroot()
    wanted: list[str] = []
    refs = [(f"component '{el.get('name')}': FMU", el.get("source"))
            for el in root.iter(f"{{{NS_SSD}}}Component")]
    refs += [("parameter binding source", el.get("source"))
             for el in root.iter(f"{{{NS_SSD}}}ParameterBinding") if el.get("source")]
    for what, source in refs:
        if not source:
            continue                                     # parse_ssd says what is wrong with it
        p = source_path(source, dest)
        target = p.resolve() if p is not None else None
        if target is None or dest not in target.parents:
            raise SystemDescriptionError(f"{shown}: {what} '{source}' is outside the archive "
                                         f"(an .ssp must contain every file its SSD names)")
        entry = PurePosixPath(*target.relative_to(dest).parts).as_posix()
        if entry not in files:
            raise SystemDescriptionError(f"{shown}: {what} '{source}' is not in the archive")
        if entry not in wanted:
            wanted.append(entry)
    return wanted


def _extract(zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, limit: int, shown: str) -> None:
    """Write the entry ``info`` to ``target``, refusing it (and removing what was written) when its
    declared size or the bytes it decompresses to pass ``limit``, or when it is corrupt."""
    def refuse(why: str) -> SystemDescriptionError:
        return SystemDescriptionError(f"{shown}: refusing to extract entry '{info.filename}': {why} "
                                      f"(nothing extracted)")

    hint = f"the limit is {_size_text(limit)}; set {MAX_ENTRY_SIZE_VARIABLE} to raise it"
    if info.file_size > limit:
        raise refuse(f"it declares {_size_text(info.file_size)} uncompressed ({hint})")
    target.parent.mkdir(parents=True, exist_ok=True)
    written = 0
    try:
        with zf.open(info) as src, open(target, "wb") as dst:
            while True:
                chunk = src.read(min(_CHUNK, limit + 1 - written))
                if not chunk:
                    break
                written += len(chunk)
                if written > limit:
                    raise refuse(f"it decompresses to more than {_size_text(limit)} ({hint})")
                dst.write(chunk)
        if written != info.file_size:
            raise refuse(f"it decompresses to {written} bytes, its header says {info.file_size}")
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as e:
        target.unlink(missing_ok=True)
        raise refuse(f"it is corrupt or unreadable ({' '.join(str(e).split())})") from None
    except BaseException:
        target.unlink(missing_ok=True)
        raise


def open_ssp(path: PathLike, dest_dir: PathLike, *, limit: int | None = None) -> Path:
    """Extract from the .ssp archive at ``path`` into ``dest_dir`` its SystemStructure.ssd and the files
    it names; return the extracted SSD's path.

    Refused with a SystemDescriptionError naming the archive and the entry, leaving nothing extracted:
    an unsafe entry name anywhere in the archive (absolute path, '..', symbolic link, ...), an archive
    without SystemStructure.ssd at its root, a file the SSD names that is outside the archive or not
    in it, and an entry larger than ``limit`` bytes (default ``max_entry_size()``) declared or actual.
    """
    path = Path(path)
    dest = Path(dest_dir)
    shown = display_path(path)
    limit = max_entry_size() if limit is None else limit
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
        files = {i.filename: i for i in infos if not i.is_dir()}
        if SSD_FILE_NAME not in files:
            raise SystemDescriptionError(f"{shown}: the archive has no {SSD_FILE_NAME} at its root")
        existed = dest.exists()
        dest.mkdir(parents=True, exist_ok=True)
        written: list[Path] = []
        try:
            ssd = dest_resolved / SSD_FILE_NAME
            _extract(zf, files[SSD_FILE_NAME], ssd, limit, shown)
            written.append(ssd)
            for entry in _referenced_entries(ssd, dest_resolved, files, shown):
                target = dest_resolved / entry
                _extract(zf, files[entry], target, limit, shown)
                written.append(target)
        except BaseException:
            for p in written:
                p.unlink(missing_ok=True)
            if not existed:
                shutil.rmtree(dest, ignore_errors=True)
            raise
    return dest / SSD_FILE_NAME
