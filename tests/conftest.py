"""Test isolation: every test session gets its own empty cache directory.

``LAMBDA_EXU_CACHE`` is read on every access by :func:`reduction.cache.cache_dir` (reduced bodies) and, through it,
by :mod:`control.model_cache` (the controller models' generated code). It is set here, when pytest imports this
file and before any test module imports the project (some build models at import), so no test reads or writes
the user's cache (``~/.cache/lambda_exu``) and no stale entry there can make a test pass. Subprocesses started by
tests (the CLI, the process and MPI backends) inherit ``os.environ`` and so the same directory. Tests that need
a cache of their own still point the variable elsewhere with ``monkeypatch.setenv``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

_ENV_VAR = "LAMBDA_EXU_CACHE"  # reduction.cache.ENV_VAR; not imported, so that nothing of the project loads first
_USER_VALUE = os.environ.get(_ENV_VAR)
_SESSION_CACHE = Path(tempfile.mkdtemp(prefix="lambda_exu_test_cache_"))
os.environ[_ENV_VAR] = str(_SESSION_CACHE)


@pytest.fixture(scope="session", autouse=True)
def session_cache_dir():
    """The session's temporary cache directory (removed at the end; the user's setting restored)."""
    from reduction.cache import ENV_VAR

    assert ENV_VAR == _ENV_VAR
    os.environ[_ENV_VAR] = str(_SESSION_CACHE)
    yield _SESSION_CACHE
    shutil.rmtree(_SESSION_CACHE, ignore_errors=True)
    if _USER_VALUE is None:
        os.environ.pop(_ENV_VAR, None)
    else:
        os.environ[_ENV_VAR] = _USER_VALUE
