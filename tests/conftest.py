"""Session fixtures: the FMUs are built once per test session, into a temporary folder."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    from smsi.orchestrate.build import build_all

    out = tmp_path_factory.mktemp("fmus")
    build_all(out)   # validates each FMU with fmpy: a problem fails the whole session loudly
    return out
