"""Disk cache of the controller models' generated code (:mod:`control._derivation`).

Deriving the equations of motion with sympy and generating the evaluation code costs 2-3 s per process
(rigid and flexible model), which every study worker would pay. The generated Python source of the three
functions (``func``, ``closure``, ``projected``) and their layout are therefore stored on disk and compiled
from there; sympy is not even imported on a hit.

The key of an entry is the sha256 of a canonical JSON text of: the sha256 of ``control/_derivation.py``'s
source, the installed sympy version, the ``flexible`` flag and :data:`FORMAT`. A changed derivation (any edit
of that file) or another sympy gives another key, so a stale entry is never found.

Files live in ``$LAMBDA_EXU_CACHE`` (default ``~/.cache/lambda_exu``, the directory of
:mod:`reduction.cache`) as ``controller-model-<key>.json`` with a sha256 checksum over the content. A file
that cannot be read or parsed, or whose key or checksum does not match, is treated as missing: the code is
derived again and the file overwritten. Writes go to a temporary file in the same directory followed by an
atomic ``os.replace``, so parallel workers never see a partial file (the last writer wins, with identical
content). A directory that cannot be written is not an error (the entry is just not stored).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

# one cache directory for the whole toolkit: $LAMBDA_EXU_CACHE or ~/.cache/lambda_exu
from reduction.cache import ENV_VAR, cache_dir

__all__ = ["ENV_VAR", "FORMAT", "cache_dir", "derivation_hash", "model_key", "cache_path", "load_cached", "store",
           "get_or_build", "load_json", "store_json"]

#: version of the file layout; bump when the stored fields change
FORMAT = 1
_REQUIRED = ("sources", "sizes", "n")


def derivation_hash() -> str:
    """sha256 hex digest of the source file of :mod:`control._derivation`."""
    path = Path(__file__).with_name("_derivation.py")
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sympy_version() -> str:
    try:
        return metadata.version("sympy")
    except metadata.PackageNotFoundError:  # pragma: no cover - sympy is a dependency
        import sympy

        return str(sympy.__version__)


def model_key(flexible: bool) -> str:
    """The cache key of the rigid (False) or flexible (True) model's generated code.

    Parameters
    ----------
    flexible : bool
        Which model.

    Returns
    -------
    str
        sha256 hex digest of the derivation source hash, the sympy version, the flag and :data:`FORMAT`.
    """
    text = json.dumps({"derivation": derivation_hash(), "sympy": _sympy_version(), "flexible": bool(flexible),
                       "format": FORMAT}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_path(flexible: bool) -> Path:
    """File of the model's entry in :func:`cache_dir`."""
    return cache_dir() / f"controller-model-{model_key(flexible)}.json"


def _checksum(entry: dict[str, Any]) -> str:
    body = {k: v for k, v in entry.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def load_cached(flexible: bool) -> dict[str, Any] | None:
    """The cached entry of the model, or None if absent or unusable; raises nothing for a bad file.

    Parameters
    ----------
    flexible : bool
        Which model.

    Returns
    -------
    dict or None
        ``{"sources": {name: python source}, "sizes": [...], "n": int, ...}``; None if there is no file or it
        is corrupt, truncated, or belongs to another key.
    """
    entry = load_json(cache_path(flexible), model_key(flexible), _REQUIRED)
    if entry is None or not isinstance(entry["sources"], dict):
        return None
    return entry


def store(flexible: bool, entry: dict[str, Any]) -> Path | None:
    """Write ``entry`` (with its key and checksum added) atomically; returns the path, or None if the cache
    directory cannot be written."""
    return store_json(cache_path(flexible), model_key(flexible), dict(entry, flexible=bool(flexible)))


def load_json(path: Path, key: str, required: tuple[str, ...] = ()) -> dict[str, Any] | None:
    """A JSON cache entry written by :func:`store_json` under ``key``, or None if the file is absent, corrupt,
    truncated, of another key or :data:`FORMAT`, or lacks one of ``required``; raises nothing for a bad file."""
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key or entry.get("format") != FORMAT:
        return None
    if entry.get("checksum") != _checksum(entry) or any(k not in entry for k in required):
        return None
    return entry


def store_json(path: Path, key: str, entry: dict[str, Any]) -> Path | None:
    """Write ``entry`` with ``key``, :data:`FORMAT` and a sha256 checksum to ``path`` atomically (a temporary
    file in the same directory, then ``os.replace``); returns the path, or None if it cannot be written."""
    entry = dict(entry, key=key, format=FORMAT)
    entry["checksum"] = _checksum(entry)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(entry, fh)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return None
    return path


def get_or_build(flexible: bool, build: Callable[[bool], dict[str, Any]]) -> tuple[dict[str, Any], bool]:
    """The model's entry from the cache, or ``build(flexible)`` stored for next time.

    Parameters
    ----------
    flexible : bool
        Which model.
    build : callable
        ``build(flexible) -> entry`` (the sympy derivation).

    Returns
    -------
    entry : dict
    hit : bool
        Whether it came from the cache.
    """
    entry = load_cached(flexible)
    if entry is not None:
        return entry, True
    entry = build(flexible)
    store(flexible, entry)
    return entry, False
