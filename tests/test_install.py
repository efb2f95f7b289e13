"""The install: FMUs are built once into the per-user cache (keyed by the sources' content), reused from
any folder, rebuilt when a source changes, built safely by processes at once; without gcc one line says
the C plant cannot be built and the Python FMUs still run. A user's working folder gets nothing."""
from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

from smsi.fmus import c_fmu
from smsi.orchestrate import fmu_store
from smsi.orchestrate.build import ALL_PARTS, C_PARTS, PYTHON_PARTS, validate_fmu


def env_with(cache: Path, path: str | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("SMSI_FMU_DIR", "SMSI_FMU_DIRS")}
    env["XDG_CACHE_HOME"] = str(cache)
    if path is not None:
        env["PATH"] = path
    return env


def path_without_gcc(tmp_path: Path) -> str:
    """A PATH holding only this Python (so `smsi` runs, and no C compiler is found) and git (the FMUs are
    dated by the newest commit of fmus/ where git is there, fmus/fmu_metadata.py: without it they would
    carry another date, so another cache key, than the runs with the full PATH)."""
    bin_dir = tmp_path / "bin-no-gcc"
    bin_dir.mkdir()
    (bin_dir / "python3").symlink_to(sys.executable)
    if shutil.which("git"):
        (bin_dir / "git").symlink_to(shutil.which("git"))
    assert shutil.which("gcc", path=str(bin_dir)) is None
    return str(bin_dir)


def smsi(args, cwd: Path, env: dict):
    return subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True)


def cached_dir(cache: Path) -> Path:
    dirs = [d for d in (cache / "smsi" / "fmus").iterdir() if d.is_dir()]
    assert len(dirs) == 1, dirs
    return dirs[0]


def fake_native_fmu(path: Path, *folders: str) -> None:
    """An archive holding only a library in each binaries/<folder> (what missing_parts looks at)."""
    import zipfile
    with zipfile.ZipFile(path, "w") as z:
        for folder in folders:
            z.writestr(f"binaries/{folder}/x.{'dll' if 'win' in folder else 'so'}", b"")


def test_the_key_follows_the_date_the_fmus_carry(monkeypatch):
    """The FMUs' generationDateAndTime (and so their GUIDs) come from SOURCE_DATE_EPOCH or the newest
    commit of fmus/: FMUs cached under one date are not taken for a build of another (a commit changes no
    source file, so the state signature follows the git index and HEAD's log too)."""
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    key, signature = fmu_store.content_key(), fmu_store._state_signature()
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000001")
    assert fmu_store.content_key() != key and fmu_store._state_signature() != signature
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert fmu_store.content_key() == key and fmu_store._state_signature() == signature
    names = [name for name, _ in fmu_store._git_states()]
    if (Path(fmu_store.FMUS).parent / ".git").exists():
        assert names == ["git index", "git HEAD log"]


@pytest.mark.parametrize("mingw", [True, False])
def test_a_native_fmu_built_before_mingw_was_installed_is_built_again_with_win64(tmp_path, monkeypatch, mingw):
    """The cache key leaves the compilers out (so the Python FMUs a machine without gcc built are reused
    once it has gcc); instead a native FMU lacking a platform that can be built here now counts as missing.
    hil_c is built for Linux only: it never lacks win64."""
    real_which = shutil.which
    monkeypatch.setattr(c_fmu.shutil, "which",
                        lambda cmd, *a, **k: ("/usr/bin/" + cmd if mingw else None) if "mingw32" in cmd
                        else real_which(cmd, *a, **k))
    fake_native_fmu(tmp_path / "plant_c.fmu", "linux64")
    fake_native_fmu(tmp_path / "shaper_c.fmu", "linux64", "win64")
    fake_native_fmu(tmp_path / "hil_c.fmu", "linux64")
    (tmp_path / "command_c.fmu").write_bytes(b"not a zip")
    parts = ["plant_c", "shaper_c", "hil_c", "command_c", "controller_c"]
    expected = ["plant_c", "command_c", "controller_c"] if mingw else ["command_c", "controller_c"]
    assert fmu_store.missing_parts(tmp_path, parts) == expected
    fmi3 = tmp_path / "fmi3"
    fmi3.mkdir()
    fake_native_fmu(fmi3 / "plant_c.fmu", "x86_64-linux", "x86_64-windows")
    fake_native_fmu(fmi3 / "shaper_c.fmu", "x86_64-linux")
    assert fmu_store.missing_parts(fmi3, ["plant_c", "shaper_c"], fmi=3) == (["shaper_c"] if mingw else [])


def test_a_complete_folder_is_checked_once_per_process_until_an_fmu_or_a_compiler_changes(tmp_path, monkeypatch):
    """ensure_fmus opens a folder's native archives (missing_parts) once; a second call (a native run
    asks twice) only stats them, and a rebuilt FMU or a cross compiler found since checks them again."""
    mingw = []
    real_which = shutil.which
    monkeypatch.setattr(c_fmu.shutil, "which", lambda cmd, *a, **k: ("/usr/bin/" + cmd if mingw else None)
                        if "mingw32" in cmd else real_which(cmd, *a, **k))
    for part in fmu_store.ALL_PARTS:
        if part in fmu_store.C_PARTS:
            fake_native_fmu(tmp_path / f"{part}.fmu", "linux64", "win64")
        else:
            (tmp_path / f"{part}.fmu").write_bytes(b"a Python FMU")
    opened = []
    real = fmu_store._lacks_a_platform
    monkeypatch.setattr(fmu_store, "_lacks_a_platform", lambda *a: opened.append(a[1]) or real(*a))
    for _ in range(3):
        assert fmu_store.ensure_fmus(tmp_path, quiet=True) == tmp_path
    assert len(opened) == len(fmu_store.C_PARTS)
    fake_native_fmu(tmp_path / "new.fmu", "linux64", "win64")
    os.replace(tmp_path / "new.fmu", tmp_path / "plant_c.fmu")          # as a build replaces it
    fmu_store.ensure_fmus(tmp_path, quiet=True)
    assert len(opened) == 2 * len(fmu_store.C_PARTS)
    mingw.append(True)
    fmu_store.ensure_fmus(tmp_path, quiet=True)
    assert len(opened) == 3 * len(fmu_store.C_PARTS)


@pytest.mark.slow
@pytest.mark.needs_gcc
def test_build_once_into_the_cache_reuse_from_any_folder_and_without_gcc(tmp_path):
    cache = tmp_path / "cache"
    first, second, third = (tmp_path / n for n in ("first", "second", "third"))
    for d in (first, second, third):
        d.mkdir()
    run = ["run", "pd", "--stop-time", "0.01", "--out", "out"]

    # 1. no gcc: one clear line, the Python FMUs are built (one line says so) and the run works
    out = smsi(run, first, env_with(cache, path_without_gcc(tmp_path)))
    assert out.returncode == 0, out.stderr
    where = cached_dir(cache)
    assert out.stderr.splitlines() == [fmu_store.NO_GCC_MESSAGE, fmu_store.building_message(where, PYTHON_PARTS)]
    assert where.name == fmu_store.source_key()
    assert sorted(p.stem for p in where.glob("*.fmu")) == sorted(PYTHON_PARTS)
    assert not (first / "build").exists() and sorted(p.name for p in first.iterdir()) == ["out"]

    # 2. with gcc, from another folder: only the C plant is built, the others are reused
    stamps = {p.name: p.stat().st_mtime_ns for p in where.glob("*.fmu")}
    out = smsi(run, second, env_with(cache))
    assert out.returncode == 0, out.stderr
    no_mingw = [] if c_fmu.PLATFORMS["win64"].available() else [   # said when the C parts are built
        line for line in out.stderr.splitlines() if line.startswith("smsi: no x86_64-w64-mingw32-gcc on PATH")]
    assert out.stderr.splitlines() == [fmu_store.building_message(where, C_PARTS), *no_mingw]
    assert sorted(p.stem for p in where.glob("*.fmu")) == sorted(ALL_PARTS)
    assert all(where.joinpath(n).stat().st_mtime_ns == t for n, t in stamps.items())
    assert validate_fmu(where / "plant_c.fmu") == []

    # 3. again from a third folder: nothing is built; and the C plant replaces the Python one
    stamps = {p.name: p.stat().st_mtime_ns for p in where.glob("*.fmu")}
    out = smsi(run + ["--replace", f"plant={where / 'plant_c.fmu'}"], third, env_with(cache))
    assert out.returncode == 0 and out.stderr == "", out.stderr
    assert {p.name: p.stat().st_mtime_ns for p in where.glob("*.fmu")} == stamps
    assert sorted(p.name for p in where.iterdir() if not p.name.startswith(".lock")) == sorted(
        f"{p}.fmu" for p in ALL_PARTS), "a temporary build file was left in the cache"
    assert not (second / "build").exists() and not (third / "build").exists()


@pytest.mark.slow
def test_smsi_fmu_dir_still_overrides(tmp_path, fmu_dir):
    env = env_with(tmp_path / "cache")
    env["SMSI_FMU_DIR"] = str(fmu_dir)
    out = smsi(["run", "pd", "--stop-time", "0.01", "--out", "o"], tmp_path, env)
    assert out.returncode == 0, out.stderr
    # no FMU built: the folder's are used as they are (the compiled loop's library, which the results
    # writers use, may be built into the cache: cache/smsi/loop)
    assert not (tmp_path / "cache" / "smsi" / "fmus").exists()


def test_the_cache_key_is_the_content_of_the_sources(tmp_path, monkeypatch):
    """A content change gives a new key (a rebuild); touching a file without changing it does not."""
    copy = tmp_path / "root"
    shutil.copytree(fmu_store.FMUS, copy / "fmus", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(fmu_store, "FMUS", copy / "fmus")
    key = fmu_store.source_key()
    shaper = copy / "fmus" / "shaper" / "shapers.py"
    os.utime(shaper, (1, 1))
    assert fmu_store.source_key() == key
    shaper.write_text(shaper.read_text() + "\n# changed\n")
    assert fmu_store.source_key() != key
    c_file = copy / "fmus" / "plant" / "c" / "model.c"
    shaper.write_text(shaper.read_text().replace("\n# changed\n", ""))
    assert fmu_store.source_key() == key
    c_file.write_text(c_file.read_text() + "\n/* changed */\n")
    assert fmu_store.source_key() != key


@pytest.mark.slow
@pytest.mark.needs_gcc
def test_two_processes_building_at_once(tmp_path):
    """Both wait for the one lock, neither sees half an FMU, both end with every FMU valid."""
    code = ("import sys\n"
            "from smsi.orchestrate.fmu_store import ensure_fmus\n"
            "from smsi.orchestrate.build import ALL_PARTS, validate_fmu\n"
            "d = ensure_fmus(quiet=True)\n"
            "problems = [(p, validate_fmu(d / f'{p}.fmu')) for p in ALL_PARTS]\n"
            "bad = [x for x in problems if x[1]]\n"
            "print(bad, file=sys.stderr)\n"
            "sys.exit(1 if bad else 0)\n")
    env = env_with(tmp_path / "cache")
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    try:
        results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert [r for r, _ in results] == [0, 0], results
    where = cached_dir(tmp_path / "cache")
    assert not [p for p in where.iterdir() if p.name.startswith(".build-")]


@pytest.mark.slow
def test_build_without_gcc(tmp_path):
    env = env_with(tmp_path / "cache", path_without_gcc(tmp_path))
    out = smsi(["build", "--out", str(tmp_path / "b")], tmp_path, env)
    assert out.returncode == 0 and out.stderr.splitlines() == [fmu_store.NO_GCC_MESSAGE], out.stderr
    assert sorted(p.stem for p in (tmp_path / "b").glob("*.fmu")) == sorted(PYTHON_PARTS)
    out = smsi(["build", "--part", "plant_c", "--out", str(tmp_path / "c")], tmp_path, env)
    assert out.returncode == 2 and out.stderr.startswith("smsi: error: the native FMUs (plant_c, controller_c")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The project's wheel, built from a copy of the checkout (setuptools writes build/ and *.egg-info
    into the source tree)."""
    repo = Path(__file__).resolve().parent.parent
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    shutil.copytree(repo, source, ignore=shutil.ignore_patterns(
        ".git", "build", "runs", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis"))
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"),
                            str(source)], capture_output=True, text=True)
    assert built.returncode == 0, built.stderr
    return next((tmp / "dist").glob("smsi-*.whl"))


def these_site_packages() -> str:
    """A .pth file's lines adding this interpreter's site-packages (where the dependencies are) to
    another environment, after its own: lines of a .pth are only paths, so the .pth files in those
    folders (this checkout's editable install) are not run there."""
    return "".join(f"{p}\n" for p in site.getsitepackages())


def check_installed_run(smsi_exe: Path, py: Path, inside: Path, env: dict, tmp_path: Path) -> None:
    """From an empty folder: the installed packages and scenarios are the ones under `inside`, and the
    bundled smsi scenario runs, writing nothing but its --out folder."""
    work = tmp_path / "work"
    work.mkdir()
    env.pop("PYTHONPATH", None)
    where = subprocess.run([str(py), "-c", "import smsi.orchestrate as o, smsi.orchestrate.scenarios as s; "
                            "print(o.__file__); print(s.ssp_root())"],
                           cwd=work, env=env, capture_output=True, text=True)
    assert where.returncode == 0, where.stderr
    package, scenarios = where.stdout.splitlines()
    assert Path(package).is_relative_to(inside) and Path(scenarios).is_relative_to(inside), where.stdout
    out = subprocess.run([str(smsi_exe), "run", "smsi", "--stop-time", "0.02", "--out", "o"],
                         cwd=work, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in work.iterdir()) == ["o"]
    assert (work / "o" / "results.csv").is_file()


@pytest.mark.slow
def test_non_editable_install_runs_a_scenario(tmp_path, wheel):
    """The wheel installed (not editable) into a fresh virtual environment: the installed smsi.fmus /
    smsi.orchestrate packages, the scenarios (smsi.ssp's package data) and the FMU build all work
    from site-packages. The venv sees the dependencies of the interpreter running the tests through
    a .pth file, so this works whether the tests run in a venv or not."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    (site_dir,) = subprocess.run([str(py), "-c", "import site; print(*site.getsitepackages())"],
                                 capture_output=True, text=True, check=True).stdout.split()
    Path(site_dir, "smsi-test-dependencies.pth").write_text(these_site_packages())
    inst = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
                           str(wheel)], capture_output=True, text=True)
    assert inst.returncode == 0, inst.stderr
    check_installed_run(venv / "bin" / "smsi", py, venv, env_with(tmp_path / "cache"), tmp_path)


@pytest.mark.slow
def test_user_install_runs_a_scenario(tmp_path, wheel):
    """`pip install --user` of the wheel (HOME and PYTHONUSERBASE in the test's folder), by the base
    interpreter: the scenarios are found in the user site, not under sys.prefix (where the old
    share/smsi/ssp data files would have been looked for)."""
    base_python = Path(getattr(sys, "_base_executable", sys.executable))
    home, userbase = tmp_path / "home", tmp_path / "userbase"
    home.mkdir()
    env = env_with(tmp_path / "cache")
    # a Debian interpreter refuses --user installs (PEP 668) unless told: this one goes into the test's folder
    env.update(HOME=str(home), PYTHONUSERBASE=str(userbase), PIP_BREAK_SYSTEM_PACKAGES="1")
    env.pop("PYTHONPATH", None)
    env.pop("VIRTUAL_ENV", None)
    user_site = subprocess.run([str(base_python), "-c", "import site; print(site.getusersitepackages())"],
                               env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(user_site).is_relative_to(userbase), user_site
    Path(user_site).mkdir(parents=True)
    Path(user_site, "smsi-test-dependencies.pth").write_text(these_site_packages())
    inst = subprocess.run([sys.executable, "-m", "pip", "--python", str(base_python), "install", "--user",
                           "--no-deps", "--no-warn-script-location", "-q", str(wheel)],
                          env=env, capture_output=True, text=True)
    assert inst.returncode == 0, inst.stderr
    check_installed_run(userbase / "bin" / "smsi", base_python, userbase, env, tmp_path)
