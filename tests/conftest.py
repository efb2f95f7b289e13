"""Session fixtures: the FMUs are built once per test session, into a temporary folder."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    from smsi.orchestrate.build import build_all

    out = tmp_path_factory.mktemp("fmus")
    build_all(out)   # validates each FMU with fmpy: a problem fails the whole session loudly
    return out


@pytest.fixture(scope="session", autouse=True)
def release_pythonfmu_states_before_exit():
    """At the end of the session, every Python FMU library this process loaded drops pythonfmu's
    interpreter state (fmu_instance.release_loaded_pythonfmu_states). Our master and fmi_helpers release
    it after each instantiation, but tests that drive FMUs through fmpy directly (simulate_fmu,
    FMU2Slave) do not, and pythonfmu 0.7 frees a state left there twice at exit: pytest could abort
    after every test passed. Torn down last, after every other fixture."""
    yield
    from smsi.orchestrate.fmu_instance import release_loaded_pythonfmu_states
    release_loaded_pythonfmu_states()
