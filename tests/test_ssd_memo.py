"""orchestrate/ssd_memo.py: a bundled scenario's SSD is read (lxml, the SSP schemas) once per content and
code, and what it gives is what parse_ssd gives; any change to the SSD, a parameter file it binds, the
code or the working folder of a relative path reads it again; a failed read is never kept."""
from __future__ import annotations

import os
import shutil

import pytest

from smsi.orchestrate import ssd as ssd_module
from smsi.orchestrate import ssd_memo
from smsi.orchestrate.errors import SystemDescriptionError
from smsi.orchestrate.scenarios import scenario_path


@pytest.fixture
def scenario(tmp_path, monkeypatch):
    """A copy of the bundled `smsi` scenario's files, an empty cache, and a count of the SSD reads."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = tmp_path / "smsi"
    shutil.copytree(scenario_path("smsi").parent, folder)
    reads = []
    real = ssd_module.parse_ssd
    monkeypatch.setattr(ssd_module, "parse_ssd", lambda path: reads.append(path) or real(path))
    return folder / "SystemStructure.ssd", reads


def test_the_second_read_is_the_first_ones_system_without_reading_the_ssd(scenario):
    ssd, reads = scenario
    first = ssd_memo.parsed_system(ssd)
    second = ssd_memo.parsed_system(ssd)
    assert len(reads) == 1
    assert second == first and second[0] is not first[0]            # equal, and a copy of its own
    assert second[0].components["controller"].parameters["lambda1"] == 7.2919


def test_an_edited_parameter_file_or_ssd_is_read_again(scenario):
    ssd, reads = scenario
    ssd_memo.parsed_system(ssd)
    ssv = ssd.parent / "controller.ssv"
    ssv.write_text(ssv.read_text().replace('<ssv:Real value="7.2919"/>', '<ssv:Real value="6.5"/>'))
    system, _ = ssd_memo.parsed_system(ssd)
    assert len(reads) == 2 and system.components["controller"].parameters["lambda1"] == 6.5
    ssd.write_text(ssd.read_text().replace('stopTime="5', 'stopTime="4'))
    system, _ = ssd_memo.parsed_system(ssd)
    assert len(reads) == 3 and system.stop_time == 4.0
    ssd_memo.parsed_system(ssd)
    assert len(reads) == 3


def test_a_failed_read_is_never_kept_and_says_what_parse_ssd_says(scenario):
    ssd, reads = scenario
    ssd_memo.parsed_system(ssd)
    ssd.write_text(ssd.read_text().replace("<ssd:Elements>", "<ssd:Elementz>", 1))
    with pytest.raises(SystemDescriptionError) as memo_error:
        ssd_memo.parsed_system(ssd)
    with pytest.raises(SystemDescriptionError) as again:
        ssd_memo.parsed_system(ssd)
    assert len(reads) == 3 and str(memo_error.value) == str(again.value)
    assert "SystemStructure.ssd:" in str(again.value)


def test_a_change_to_the_code_that_reads_it_reads_it_again(scenario, tmp_path, monkeypatch):
    ssd, reads = scenario
    code = tmp_path / "reader.py"
    code.write_text("# v1\n")
    real = ssd_memo._code_files
    monkeypatch.setattr(ssd_memo, "_code_files", lambda: [*real(), ("reader.py", code)])
    ssd_memo.parsed_system(ssd)
    ssd_memo.parsed_system(ssd)
    code.write_text("# v2\n")
    ssd_memo.parsed_system(ssd)
    assert len(reads) == 2


def test_a_relative_path_is_kept_per_working_folder(scenario, tmp_path, monkeypatch):
    ssd, reads = scenario
    other = tmp_path / "elsewhere"
    shutil.copytree(ssd.parent, other / "smsi")
    relative = ssd.relative_to(tmp_path)
    monkeypatch.chdir(tmp_path)
    ssd_memo.parsed_system(relative)
    monkeypatch.chdir(other)
    ssd_memo.parsed_system(relative)
    ssd_memo.parsed_system(relative)
    assert len(reads) == 2


def test_a_damaged_entry_is_read_again_and_the_cache_keeps_at_most_max_entries(scenario, tmp_path, monkeypatch):
    ssd, reads = scenario
    ssd_memo.parsed_system(ssd)
    (entry,) = (tmp_path / "cache" / "smsi" / "ssd").glob("*.pickle")
    entry.write_bytes(b"not a pickle")
    system, _ = ssd_memo.parsed_system(ssd)
    assert len(reads) == 2 and system.components["controller"].parameters["lambda1"] == 7.2919
    monkeypatch.setattr(ssd_memo, "MAX_ENTRIES", 2)
    for n in range(3):
        copy = tmp_path / f"copy{n}"
        shutil.copytree(ssd.parent, copy)
        ssd_memo.parsed_system(copy / ssd.name)
    assert len(list(entry.parent.glob("*.pickle"))) == 2
    assert not [p for p in os.listdir(entry.parent) if not p.endswith(".pickle")]     # no temporary left
