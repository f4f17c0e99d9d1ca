"""Settings every test shares."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """Route tables (envs/routes.py) cached in this session's own folder: a test run plans each
    table once, afresh, and the user's ``~/.cache`` is left alone."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "cache"))
        yield
