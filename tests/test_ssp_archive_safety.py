"""Opening an .ssp leaves no waste: only what the SSD names is extracted, after checking it is there,
and no entry may decompress past the size limit (zip bombs and lying headers are built here, small on
disk; every refusal is one line naming the archive and the entry and leaves nothing extracted)."""
from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from smsi.orchestrate.errors import SmsiError, SystemDescriptionError
from smsi.orchestrate.ssp_archive import (DEFAULT_MAX_ENTRY_SIZE, MAX_ENTRY_SIZE_VARIABLE, max_entry_size,
                                          open_ssp, pack)

REPO = Path(__file__).resolve().parent.parent
SSD = REPO / "ssp" / "sm" / "SystemStructure.ssd"
PARTS = ("command", "controller", "plant")          # the sm scenario has no shaper
MiB = 1 << 20


@pytest.fixture
def archive(tmp_path: Path) -> Path:
    """The sm scenario packed with placeholder FMUs (distinct bytes: open_ssp does not load them)."""
    d = tmp_path / "fmus"
    d.mkdir()
    for p in PARTS:
        (d / f"{p}.fmu").write_bytes(f"placeholder {p}".encode())
    return pack(SSD, None, tmp_path / "sm.ssp", fmu_dirs=[d])


def rewrite(src: Path, dst: Path, replace: dict[str, bytes] = {}, add: dict[str, bytes] = {},
            drop: tuple[str, ...] = ()) -> Path:
    """A copy of the archive `src` with entries replaced, added or dropped (deflated)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            if info.filename not in drop:
                zout.writestr(info.filename, replace.get(info.filename, zin.read(info)))
        for name, data in add.items():
            zout.writestr(name, data)
    return dst


def declare_size(path: Path, entry: str, size: int) -> None:
    """Make the local and central headers of `entry` declare `size` uncompressed bytes (a lie)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(entry)
    name = entry.encode()
    local = info.header_offset
    assert data[local:local + 4] == b"PK\x03\x04"
    struct.pack_into("<I", data, local + 22, size)
    central = 0
    while True:                       # the central record of this entry
        central = data.index(b"PK\x01\x02", central)
        n = struct.unpack_from("<H", data, central + 28)[0]
        if bytes(data[central + 46:central + 46 + n]) == name:
            break
        central += 4
    struct.pack_into("<I", data, central + 24, size)
    path.write_bytes(bytes(data))


def extracted(dest: Path) -> list[str]:
    return sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*") if p.is_file()) if dest.exists() else []


def one_line(e: pytest.ExceptionInfo) -> str:
    assert "\n" not in str(e.value), str(e.value)
    return str(e.value)


def test_only_the_files_the_ssd_names_are_extracted(archive, tmp_path):
    padded = rewrite(archive, tmp_path / "padded.ssp",
                     add={"junk/zeros.bin": bytes(8 * MiB), "resources/unused.fmu": b"not named"})
    dest = tmp_path / "open"
    assert open_ssp(padded, dest) == dest / "SystemStructure.ssd"
    assert extracted(dest) == ["SystemStructure.ssd", "controller.ssv",
                               *sorted(f"resources/{p}.fmu" for p in PARTS)]
    assert (dest / "resources" / "plant.fmu").read_bytes() == b"placeholder plant"


def test_a_missing_fmu_is_refused_before_anything_else_is_written(archive, tmp_path):
    """The issue's case: a big entry beside an SSD naming an FMU the archive lacks."""
    holed = rewrite(archive, tmp_path / "holed.ssp", drop=("resources/plant.fmu",),
                    add={"resources/zeros.bin": bytes(64 * MiB)})
    dest = tmp_path / "open"
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(holed, dest)
    assert one_line(e) == f"{holed}: component 'plant': FMU 'resources/plant.fmu' is not in the archive"
    assert extracted(dest) == [] and not dest.exists()


def test_a_missing_parameter_file_is_refused(archive, tmp_path):
    holed = rewrite(archive, tmp_path / "holed.ssp", drop=("controller.ssv",))
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(holed, tmp_path / "open")
    assert one_line(e) == f"{holed}: parameter binding source 'controller.ssv' is not in the archive"
    assert not (tmp_path / "open").exists()


def test_a_zip_bomb_stops_at_the_limit(archive, tmp_path, monkeypatch):
    """64 MiB of zeros (64 KiB on disk) as the plant FMU, with the limit set to 1 MiB by the variable."""
    bomb = rewrite(archive, tmp_path / "bomb.ssp", replace={"resources/plant.fmu": bytes(64 * MiB)})
    assert bomb.stat().st_size < MiB
    monkeypatch.setenv(MAX_ENTRY_SIZE_VARIABLE, "1M")
    dest = tmp_path / "open"
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(bomb, dest)
    assert one_line(e) == (f"{bomb}: refusing to extract entry 'resources/plant.fmu': it declares 64 MiB "
                           f"uncompressed (the limit is 1 MiB; set {MAX_ENTRY_SIZE_VARIABLE} to raise it) "
                           f"(nothing extracted)")
    assert extracted(dest) == []
    monkeypatch.setenv(MAX_ENTRY_SIZE_VARIABLE, "64M")              # raised: it opens
    open_ssp(bomb, dest)
    assert (dest / "resources" / "plant.fmu").stat().st_size == 64 * MiB


def test_the_default_limit_refuses_a_declared_2_gib_entry(archive, tmp_path, monkeypatch):
    monkeypatch.delenv(MAX_ENTRY_SIZE_VARIABLE, raising=False)
    lying = rewrite(archive, tmp_path / "big.ssp", replace={"resources/plant.fmu": b"small"})
    declare_size(lying, "resources/plant.fmu", 2 << 30)
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(lying, tmp_path / "open")
    assert "entry 'resources/plant.fmu': it declares 2 GiB uncompressed (the limit is 1 GiB" in one_line(e)
    assert extracted(tmp_path / "open") == []


def test_a_header_declaring_less_than_the_data_is_refused(archive, tmp_path, monkeypatch):
    """The header says 1000 bytes (under the limit), the data inflates to 64 MiB (over it)."""
    monkeypatch.setenv(MAX_ENTRY_SIZE_VARIABLE, "1M")
    lying = rewrite(archive, tmp_path / "lying.ssp", replace={"resources/plant.fmu": bytes(64 * MiB)})
    declare_size(lying, "resources/plant.fmu", 1000)
    dest = tmp_path / "open"
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(lying, dest)
    msg = one_line(e)
    assert msg.startswith(f"{lying}: refusing to extract entry 'resources/plant.fmu': ") and "(nothing extracted)" in msg
    assert extracted(dest) == []


def test_bytes_are_counted_as_they_are_written(archive, tmp_path, monkeypatch):
    """A reader that trusts no header (zipfile stops at the declared size; this one does not): the
    copy still stops one byte past the limit."""
    reads: list[int] = []

    class Endless(io.RawIOBase):
        def readable(self):
            return True

        def readinto(self, b):
            reads.append(len(b))
            b[:] = bytes(len(b))
            return len(b)

    real_open = zipfile.ZipFile.open

    def open_entry(self, name, *args, **kwargs):
        entry = name if isinstance(name, str) else name.filename
        return io.BufferedReader(Endless()) if entry == "resources/plant.fmu" else real_open(self, name, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", open_entry)
    dest = tmp_path / "open"
    with pytest.raises(SystemDescriptionError) as e:
        open_ssp(archive, dest, limit=3 * MiB)
    assert "entry 'resources/plant.fmu': it decompresses to more than 3 MiB" in one_line(e)
    assert sum(reads) <= 3 * MiB + 2 * 8192 + 1        # it read no further than the limit (and a buffer)
    assert extracted(dest) == []


def test_the_limit_variable(monkeypatch):
    monkeypatch.delenv(MAX_ENTRY_SIZE_VARIABLE, raising=False)
    assert max_entry_size() == DEFAULT_MAX_ENTRY_SIZE == 1 << 30
    for text, value in [("2G", 2 << 30), ("1500M", 1500 * MiB), ("4096", 4096), ("1.5GiB", 3 << 29),
                        ("512k", 512 << 10)]:
        monkeypatch.setenv(MAX_ENTRY_SIZE_VARIABLE, text)
        assert max_entry_size() == value, text
    for text in ["lots", "-1", "0", "1X"]:
        monkeypatch.setenv(MAX_ENTRY_SIZE_VARIABLE, text)
        with pytest.raises(SmsiError) as e:
            max_entry_size()
        assert one_line(e).startswith(f"{MAX_ENTRY_SIZE_VARIABLE}={text!r}: not a size")


def test_the_command_line_says_it_in_one_line(archive, tmp_path):
    bomb = rewrite(archive, tmp_path / "bomb.ssp", replace={"resources/plant.fmu": bytes(4 * MiB)})
    env = {**os.environ, MAX_ENTRY_SIZE_VARIABLE: "1M"}
    out = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", "run", str(bomb), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and out.stderr.startswith(
        f"smsi: error: {bomb}: refusing to extract entry 'resources/plant.fmu': it declares 4 MiB"), out.stderr
