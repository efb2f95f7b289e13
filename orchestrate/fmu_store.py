"""Where the project's built FMUs live, building them once per source version, and opening the system a
user names (a scenario, an .ssd, a folder or an .ssp archive) with the FMUs it runs.

The FMUs are built once into a per-user cache, ``<user cache dir>/smsi/fmus/<key>/<part>.fmu``
(platformdirs: ``~/.cache/smsi`` on Linux, honouring ``$XDG_CACHE_HOME``), never into the working
folder. ``key`` is a content hash of everything a build reads: the FMU sources (``fmus/**/*.py|c|h``),
the build code (``orchestrate/build.py``), the Python, pythonfmu and fmpy versions, and the date the
FMUs carry (fmus/fmu_metadata.py source_epoch: $SOURCE_DATE_EPOCH or the newest commit of fmus/, which
their GUIDs include); a change to any of them is a new key, so a source change or a commit rebuilds. The compilers on PATH are
not in the key: a native FMU lacking the binary of a platform whose cross compiler is now installed is
built again in place (``missing_parts``), the Python FMUs are reused. The hash is computed once
per state of those files (and of the checkout's git index and HEAD log) and stamped in the cache
(``source_key``): a run stats the sources and reads
one small file instead of hashing every source and importing pythonfmu. Building takes a lock file
in the cache and writes each FMU to a temporary file renamed into place, so processes building at
once (parallel tests, dask workers) wait for each other and never see half an FMU.

Without gcc the native FMUs (``plant_c``, ``controller_c``, ... : build.C_PARTS) cannot be built: one
line says so on stderr and the Python FMUs are built and run as usual; only what names a native FMU
fails, naming the missing file.

$SMSI_FMU_DIR   use this folder instead of the cache: its FMUs are used as they are (parts missing
                there are built into it; `smsi build` rebuilds them)
$SMSI_FMU_DIRS  more folders (os.pathsep-separated) searched after it, for the bundled scenarios

The FMI 3.0 set (the native parts, same names and model identifiers) lives in the subfolder ``fmi3/`` of
each of those folders (``set_dir``), so both sets of one source version sit side by side.

FMUs are looked up on that search path only for the bundled scenarios (``ssp/<name>/``, whose SSDs name
``resources/<part>.fmu``). A user's .ssd or folder must name FMUs that exist relative to it (or be given
``fmu_dirs`` explicitly, by a library caller), and an .ssp archive must contain every file its SSD
names: a missing one is an error naming it.
"""
from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Iterator, Sequence

from .build import ALL_PARTS, C_PARTS, FMI3_SUBDIR, FMUS, build_all, check_fmi
from .errors import SmsiError

NO_GCC_MESSAGE = (f"smsi: the native FMUs ({', '.join(C_PARTS)}) cannot be built: no C compiler (gcc) "
                  f"on PATH; the Python FMUs still run")


# ------------------------------------------------------------------------------------------ the cache


def _key_files() -> list[tuple[str, Path]]:
    """What a build reads, by the name the key gives it: the FMU sources (fmus/**/*.py|c|h) and the
    build code. One os.walk (a run calls this a few times: three rglob passes cost ten times more)."""
    files = []
    for folder, dirs, names in os.walk(FMUS):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        rel = os.path.relpath(folder, FMUS).replace(os.sep, "/")
        for name in names:
            if name.endswith((".py", ".c", ".h")):
                files.append((f"fmus/{name}" if rel == "." else f"fmus/{rel}/{name}", Path(folder) / name))
    files.sort()
    files.append(("orchestrate/build.py", Path(__file__).resolve().parent / "build.py"))
    return files


def content_key() -> str:
    """Content hash of the FMU sources, the build code and the tool versions (see the module docstring)."""
    import fmpy
    import pythonfmu
    from smsi.fmus.fmu_metadata import source_epoch

    h = hashlib.sha256()
    for name, p in _key_files():
        h.update(name.encode() + b"\0")
        h.update(hashlib.sha256(p.read_bytes()).digest())
    h.update(f"{sys.version_info[:2]} {sys.platform} pythonfmu {pythonfmu.__version__} "
             f"fmpy {fmpy.__version__}".encode())
    h.update(f" dated {source_epoch()}".encode())    # the FMUs' generationDateAndTime, and so their GUIDs
    return h.hexdigest()[:16]


def _git_states() -> list[tuple[str, Path]]:
    """The files a commit or checkout rewrites in the checkout's git folder (its index and HEAD's log),
    when the sources are a git checkout: the FMUs' date is the newest commit of fmus/ (source_epoch), which
    changes without any source file changing."""
    dot_git = FMUS.parent / ".git"
    if dot_git.is_file():       # a worktree: "gitdir: <its folder in the main checkout's .git>"
        text = dot_git.read_text(encoding="utf-8", errors="replace").strip()
        dot_git = Path(text.partition("gitdir:")[2].strip()) if text.startswith("gitdir:") else dot_git
    if not dot_git.is_dir():
        return []
    return [("git index", dot_git / "index"), ("git HEAD log", dot_git / "logs" / "HEAD")]


def _state_signature() -> str:
    """What content_key depends on, as file states: every key file's (name, size, mtime, ctime, inode)
    and those of the installed pythonfmu and fmpy packages' __init__.py (a new version is new files),
    without reading or importing anything."""
    tools = [(package, package_file(package)) for package in ("pythonfmu", "fmpy")]
    return file_states_signature([*_key_files(), *tools, *_git_states()], os.environ.get("SOURCE_DATE_EPOCH"))


def package_file(package: str) -> Path | None:
    """An installed package's __init__.py, found without importing it (a new version is a new file)."""
    import importlib.util

    spec = importlib.util.find_spec(package)
    return Path(spec.origin) if spec is not None and spec.origin else None


def file_states_signature(files: Sequence[tuple[str, Path | None]], extra: str | None = None) -> str:
    """A hash of the named files' states (size, mtime, ctime, inode; '-' for a missing one) with the
    interpreter's version: what is known to be unchanged while it is, without reading a file (an edit
    changes the ctime, which cannot be set back)."""
    h = hashlib.sha256(f"{sys.version} {sys.platform} {extra}".encode())
    for name, p in files:
        try:
            st = p.stat() if p is not None else None
        except OSError:
            st = None
        state = "-" if st is None else f"{st.st_size} {st.st_mtime_ns} {st.st_ctime_ns} {st.st_ino}"
        h.update(f"{name}\0{p}\0{state}\n".encode())
    return h.hexdigest()


_KEY_MEMO: dict[str, str] = {}
_PINNED: list[dict] = []        # inside sources_pinned(): the key stated once for the block


@contextlib.contextmanager
def sources_pinned() -> Iterator[None]:
    """Within the block, source_key() stats the sources once: one command (smsi run --native opens
    the system, then finds the native twins) takes them as unchanged while it runs."""
    _PINNED.append({})
    try:
        yield
    finally:
        _PINNED.pop()


def source_key() -> str:
    """content_key(), computed once per checkout (or install) state: the key is stamped in
    <cache>/smsi/keys/ with the state signature of the files it was computed from, and used again
    while the signature is unchanged. Any edit changes a file's size, mtime or ctime (ctime cannot be
    set back), so an edited source still gets its content hashed again: a new key if the content
    changed, the same key if it did not (a touch). A run then stats the sources, not reads them."""
    if _PINNED and "key" in _PINNED[-1]:
        return _PINNED[-1]["key"]
    key = _source_key()
    if _PINNED:
        _PINNED[-1]["key"] = key
    return key


def _source_key() -> str:
    signature = _state_signature()
    key = _KEY_MEMO.get(signature)
    if key is not None:
        return key
    stamp = cache_root().parent / "keys" / (hashlib.sha256(str(FMUS).encode()).hexdigest()[:16] + ".txt")
    try:
        stamped_signature, stamped_key = stamp.read_text(encoding="ascii").split()
    except (OSError, ValueError):
        stamped_signature = stamped_key = None
    if stamped_signature == signature:
        key = stamped_key
    else:
        key = content_key()
        try:
            stamp.parent.mkdir(parents=True, exist_ok=True)
            tmp = stamp.with_name(f".{stamp.name}.{os.getpid()}")
            tmp.write_text(f"{signature} {key}\n", encoding="ascii")
            os.replace(tmp, stamp)
        except OSError:         # a read-only cache: the key is still right, only computed every time
            pass
    _KEY_MEMO[signature] = key
    return key


def cache_root() -> Path:
    """<user cache dir>/smsi/fmus (platformdirs; asked once per $XDG_CACHE_HOME and $HOME: a run asks
    five times, and platformdirs compiles regular expressions each time)."""
    where = (os.environ.get("XDG_CACHE_HOME"), os.environ.get("HOME"))
    root = _CACHE_ROOTS.get(where)
    if root is None:
        from platformdirs import user_cache_dir

        root = _CACHE_ROOTS[where] = Path(user_cache_dir("smsi", appauthor=False)) / "fmus"
    return root


_CACHE_ROOTS: dict[tuple, Path] = {}


def fmu_dir() -> Path:
    """$SMSI_FMU_DIR, else this source version's folder in the per-user cache."""
    override = os.environ.get("SMSI_FMU_DIR")
    return Path(override) if override else cache_root() / source_key()


def search_dirs() -> list[Path]:
    return [fmu_dir()] + extra_dirs()


def extra_dirs() -> list[Path]:
    """$SMSI_FMU_DIRS, the folders searched after fmu_dir()."""
    return [Path(p) for p in os.environ.get("SMSI_FMU_DIRS", "").split(os.pathsep) if p]


def set_dir(directory: Path, fmi: int = 2) -> Path:
    """The folder of the FMI ``fmi`` set in an FMU folder: the folder itself for FMI 2, its fmi3/ for FMI 3."""
    return Path(directory) / FMI3_SUBDIR if int(fmi) == 3 else Path(directory)


def c_compiler() -> str | None:
    return shutil.which("gcc")


@contextlib.contextmanager
def _lock(directory: Path) -> Iterator[None]:
    """An exclusive lock on directory/.lock (waits for another process's build to finish)."""
    directory.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: rely on write-then-rename alone
        yield
        return
    with open(directory / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def missing_parts(directory: Path, parts: Sequence[str] = ALL_PARTS, fmi: int = 2) -> list[str]:
    """The ``parts`` to build in ``directory``: those without an FMU there, and native FMUs lacking the
    binary of a platform whose compiler is on PATH now (built before mingw-w64 was installed: rebuilt
    with win64). The key leaves the compilers out, so the Python FMUs a machine without them built are
    the ones it reuses once they are installed."""
    here = set(_platforms_here())            # once a call
    missing = []
    for part in parts:
        fmu = Path(directory) / f"{part}.fmu"
        if not fmu.is_file() or (part in C_PARTS and _lacks_a_platform(fmu, part, fmi, here)):
            missing.append(part)
    return missing


def _lacks_a_platform(fmu: Path, part: str, fmi: int, here: set[str]) -> bool:
    """Whether the native ``fmu`` lacks a binaries/ folder its part is built for and whose compiler is
    ``here`` (fmus/c_fmu.py PLATFORMS)."""
    import zipfile
    from smsi.fmus.c_fmu import NATIVE_PARTS, PLATFORMS, platforms_in

    wanted = {PLATFORMS[k].folder(fmi) for k in NATIVE_PARTS[part].platforms if k in here}
    try:
        with zipfile.ZipFile(fmu) as z:
            present = platforms_in(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return True                 # unreadable: built again, to a temporary file renamed into place
    return not wanted <= set(present)


def build_into(directory: Path, parts: Sequence[str], validate: bool = True,
               only_missing: bool = False, fmi: int = 2) -> dict[str, Path]:
    """Build ``parts`` into ``directory``, each to a temporary file renamed into place, under the lock.

    ``only_missing``: skip the parts another process built while this one waited for the lock. A C part
    without gcc is skipped with NO_GCC_MESSAGE on stderr (the others are built). Returns the parts
    built, with their paths.
    """
    fmi = check_fmi(fmi, parts)
    directory = Path(directory)
    built = {}
    with _lock(directory):
        todo = missing_parts(directory, parts, fmi) if only_missing else list(parts)
        if c_compiler() is None and any(p in C_PARTS for p in todo):
            _warn_no_gcc(directory)
            todo = [p for p in todo if p not in C_PARTS]
        for part in todo:
            with tempfile.TemporaryDirectory(prefix=f".build-{part}-", dir=directory) as tmp:
                fmu = build_all(tmp, parts=(part,), validate=validate, fmi=fmi)[part]
                os.replace(fmu, directory / f"{part}.fmu")
            built[part] = directory / f"{part}.fmu"
    return built


def building_message(directory: Path, parts: Sequence[str]) -> str:
    """The one line a run that builds FMUs first prints (the build takes a while, once)."""
    return f"smsi: building the FMUs once into {directory} ({', '.join(parts)}); later runs reuse them"


def ensure_fmus(directory: Path | None = None, quiet: bool = False, fmi: int = 2) -> Path:
    """The folder holding the project's FMUs, building the parts missing there first (saying so in
    one line on stderr, building_message, unless ``quiet``).

    In the cache a folder's FMUs are current by construction (its name is the source key); in
    $SMSI_FMU_DIR (or ``directory``) existing FMUs are used as they are. Without gcc, the C parts stay
    missing (NO_GCC_MESSAGE on stderr, once per folder and process). ``fmi=3``: the FMI 3.0 native set,
    in the folder's fmi3/ (returned).
    """
    directory = set_dir(Path(directory) if directory is not None else fmu_dir(), fmi)
    parts = ALL_PARTS if int(fmi) == 2 else C_PARTS
    state = _folder_state(directory, parts)
    if _COMPLETE.get((directory, int(fmi))) == state:
        return directory            # checked in this process, and no FMU there changed since
    missing = missing_parts(directory, parts, fmi)
    buildable = [p for p in missing if p not in C_PARTS or c_compiler() is not None]
    if len(buildable) < len(missing):
        _warn_no_gcc(directory)
    if buildable:
        if not quiet:
            print(building_message(directory, buildable), file=sys.stderr, flush=True)
        build_into(directory, buildable, only_missing=True, fmi=fmi)
    if not missing:
        _COMPLETE[(directory, int(fmi))] = state
    return directory


_COMPLETE: dict[tuple[Path, int], tuple] = {}     # folders ensure_fmus found complete: their state then


def _folder_state(directory: Path, parts: Sequence[str]) -> tuple:
    """The FMUs' file states (a build replaces a file: new inode and ctime) and the compilers found:
    what missing_parts decides on, short of opening the archives."""
    states = []
    for part in parts:
        try:
            st = (directory / f"{part}.fmu").stat()
            states.append((st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns))
        except OSError:
            states.append(None)
    return tuple(states), _platforms_here()


def _platforms_here() -> tuple[str, ...]:
    """The platforms whose binaries can be built here: linux64 (gcc, else no native part is built at
    all), and each cross target whose compiler is on PATH."""
    from smsi.fmus.c_fmu import PLATFORMS

    return tuple(k for k, target in PLATFORMS.items() if k == "linux64" or target.available())


def _warn_no_gcc(directory: Path) -> None:
    if directory not in _WARNED:
        print(NO_GCC_MESSAGE, file=sys.stderr)
        _WARNED.add(directory)


_WARNED: set[Path] = set()


# ------------------------------------------------------------------------------ opening a system


def _is_bundled(ssd: Path) -> bool:
    from .scenarios import ssp_root

    try:
        return ssd.resolve().is_relative_to(ssp_root().resolve())
    except SmsiError:
        return False


@contextlib.contextmanager
def open_system(what, fmu_dirs: Sequence | None = None):
    """The System a user means by ``what``, with its FMUs located; a context manager.

    ``what``: a System (used as it is), a bundled scenario name, an .ssd file, a folder holding
    SystemStructure.ssd, or an .ssp archive. FMU lookup: ``fmu_dirs`` if given (not for archives);
    else the project's FMUs (built first if needed) for the bundled scenarios; else none, so every FMU
    must exist where the SSD says. An archive is extracted into a temporary folder that is removed
    when the block ends, on success or failure; its System has ``source`` = the archive and
    ``archive_root`` = that folder, and errors name files as ``X.ssp/<entry>``.
    """
    from .system import System

    if isinstance(what, System):
        yield what
        return
    p = Path(os.fspath(what))
    if p.is_file() and p.suffix.lower() == ".ssp":
        with tempfile.TemporaryDirectory(prefix="smsi-ssp-") as tmp:
            with _archive_messages(p, Path(tmp)):       # also the errors of what the caller does with it
                yield read_archive(p, Path(tmp))
        return
    from .fmu_location import resolve_components
    from .scenarios import resolve_system
    from .ssd_memo import parsed_system

    ssd = resolve_system(what)
    if not _is_bundled(ssd):
        from .ssd import read_ssd

        yield read_ssd(ssd, list(fmu_dirs or ()))
        return
    system, sources = parsed_system(ssd)              # read once per content (ssd_memo.py)
    dirs = list(fmu_dirs) if fmu_dirs is not None else [ensure_fmus(), *extra_dirs()]
    yield resolve_components(ssd, system, sources, dirs)


def read_archive(archive: Path, folder: Path):
    """Extract ``archive`` into ``folder`` and read its system from there, and only from there.

    Every FMU and parameter file the SSD names must be in the archive: ``ssp_archive.open_ssp`` checks
    that before it extracts them (and only them), and refuses a missing one, a source outside the
    archive or an oversized entry with a SystemDescriptionError naming the archive and the entry.
    """
    from .fmu_location import resolve_components
    from .ssd import parse_ssd
    from .ssp_archive import open_ssp

    with _archive_messages(archive, folder):
        parsed = parse_ssd(open_ssp(archive, folder))
        system = resolve_components(parsed.path, parsed.system, parsed.sources, ())
    system.source = archive
    system.archive_root = folder
    return system


def archive_entry_names(text: str, archive: Path, folder: Path) -> str:
    """`text` with paths into the extraction `folder` of `archive` written as X.ssp/<entry>."""
    from .schema import display_path

    for prefix in {str(folder.resolve()), str(folder), display_path(folder)}:
        text = text.replace(prefix + os.sep, display_path(archive) + "/")
    return text


@contextlib.contextmanager
def _archive_messages(archive: Path, folder: Path):
    """Errors about files in the extraction folder name them as entries of the archive instead."""
    try:
        yield
    except SmsiError as e:
        text = archive_entry_names(str(e), archive, folder)
        if text != str(e):
            e.args = (text,)         # the same exception (its type, .result, exit status), renamed paths
        raise


def load_system(name_or_path):
    """A scenario name or a path as a System (see ``open_system``), for scripts and benchmarks.

    An archive is extracted into a temporary folder removed when the interpreter exits; use
    ``open_system`` (or ``run.run``, which uses it) to have it removed as soon as the run ends.
    """
    stack = contextlib.ExitStack()
    system = stack.enter_context(open_system(name_or_path))
    atexit.register(stack.close)
    return system


# ------------------------------------------------------------------------------- what a run ran


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def component_files(system) -> dict[str, dict]:
    """component -> the FMU it ran: {"path": ..., "sha256": ...}, or for an FMU inside an .ssp archive
    {"archive": ..., "entry": "resources/x.fmu", "sha256": ...} (the extraction folder is gone after)."""
    root = getattr(system, "archive_root", None)
    out = {}
    for name, comp in system.components.items():
        path = Path(comp.source).resolve()
        record: dict[str, str] = {}
        if root is not None and Path(root).resolve() in path.parents:
            record["archive"] = str(Path(system.source).resolve())
            record["entry"] = path.relative_to(Path(root).resolve()).as_posix()
        else:
            record["path"] = str(path)
        record["sha256"] = sha256_file(path) if path.is_file() else None
        out[name] = record
    return out
