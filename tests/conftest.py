"""Session fixtures shared by the test modules."""
from __future__ import annotations

import pytest
from lockstep import LockstepRun, record_lockstep_run


@pytest.fixture(scope="session")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> LockstepRun:
    """The recorded lockstep run (tests/lockstep.py), recorded once and only read afterwards."""
    return record_lockstep_run(tmp_path_factory.mktemp("lockstep"))
