"""Settings every test shares."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def private_cache(tmp_path_factory):
    """Route tables (envs/routes.py) cached in this session's own folder: a test run plans each
    table once, afresh, and the user's ``~/.cache`` is left alone. Under pytest-xdist the
    workers share the session's folder, so a table one worker planned, another loads."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):  # base is .../pytest-N/popen-gwK
        base = base.parent
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(base / "cache"))
        yield
