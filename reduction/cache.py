"""Disk cache of reduced bodies, keyed by a hash of everything that defines them.

A body's key is the sha256 of a canonical JSON text of its *spec*: the FE description
(link geometry, section, material, payloads, mesh, formulation, gauge positions), the
reduction method and its boundary conditions / interfaces and mode counts, and the
sha256 of the source files that build a body (:func:`source_hash`). A changed input or
an edit of that code gives another key, so a stale entry is never found.

Files live in ``$LAMBDA_EXU_CACHE`` (default ``~/.cache/lambda_exu``) as
``<key>.npz``: the body's arrays, a JSON header and a sha256 checksum over all arrays.
A file that cannot be read, whose checksum or key does not match, is treated as
missing: the body is rebuilt and the file overwritten. Writes go to a temporary file in
the same directory followed by an atomic ``os.replace``, so parallel workers never see
a partial file (the last writer wins, with identical content).

A cache directory that cannot be written (no permission, a read-only file system, or
``$LAMBDA_EXU_CACHE`` naming a file) does not stop anything: :func:`store` says so once on
stderr and returns None, and the bodies are built without caching.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reduction.body import ReducedBody

__all__ = ["CODE_VERSION", "SOURCE_FILES", "source_hash", "ENV_VAR", "cache_dir", "spec_key", "cache_path",
           "load_cached", "store", "get_or_build"]

#: the source files whose code builds a body's numbers (parameters and their derived section values, FE, reduction,
#: the bridge to Exudyn's arrays, the body), relative to the project root
SOURCE_FILES = ("fem_data/parameters.py", "fem_data/beam.py", "reduction/body.py", "reduction/bridge.py",
                "reduction/craig_bampton.py", "reduction/modal.py")


def source_hash() -> str:
    """sha256 hex digest of the source of the modules that build a body (:data:`SOURCE_FILES`): any edit of
    them gives every body another key, so no body built by older code is ever found."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for rel in SOURCE_FILES:
        h.update(rel.encode())
        h.update(hashlib.sha256((root / rel).read_bytes()).digest())
    return h.hexdigest()


#: the code part of every key (:func:`source_hash` at import; formerly a hand-bumped version string)
CODE_VERSION = source_hash()
#: environment variable naming the cache directory
ENV_VAR = "LAMBDA_EXU_CACHE"
_CHECKSUM = "__checksum__"


def cache_dir() -> Path:
    """The cache directory: ``$LAMBDA_EXU_CACHE`` or ``~/.cache/lambda_exu`` (created on write)."""
    env = os.environ.get(ENV_VAR)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "lambda_exu"


def spec_key(spec: Mapping[str, Any]) -> str:
    """sha256 hex digest of the canonical JSON of ``spec`` plus :func:`source_hash` of the body-building code."""
    text = json.dumps({"code": source_hash(), "spec": spec}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_path(key: str) -> Path:
    """File of a key in :func:`cache_dir`."""
    return cache_dir() / f"{key}.npz"


def _checksum(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        if name == _CHECKSUM:
            continue
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def load_cached(key: str) -> ReducedBody | None:
    """The cached body of ``key``, or None if absent; raises nothing for a bad file.

    Returns
    -------
    ReducedBody or None
        None if there is no file or it is corrupt, truncated, or does not belong to ``key``.
    """
    path = cache_path(key)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        if str(arrays[_CHECKSUM][()]) != _checksum(arrays):
            return None
        body = ReducedBody.from_arrays(arrays)
    except Exception:  # any file we cannot read and verify is not trusted: the caller rebuilds it
        return None
    return body if body.key == key else None


_WARNED: set[str] = set()


def _warn_unwritable(directory: Path, err: OSError) -> None:
    """One line on stderr per cache directory that cannot be written (per process)."""
    if str(directory) in _WARNED:
        return
    _WARNED.add(str(directory))
    reason = err.strerror or type(err).__name__
    print(f"lambda-exu: warning: reduced-body cache {directory} cannot be written ({reason}); "
          f"going on without caching (set {ENV_VAR} to a writable directory)", file=sys.stderr)


def store(body: ReducedBody) -> Path | None:
    """Write ``body`` atomically to its file ``<key>.npz``; returns the path, or None (after one warning on
    stderr) if the cache directory cannot be written."""
    directory = cache_dir()
    arrays = body.to_arrays()
    arrays[_CHECKSUM] = np.array(_checksum(arrays))
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{body.key[:16]}.", suffix=".tmp", dir=directory)
    except OSError as err:
        _warn_unwritable(directory, err)
        return None
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, cache_path(body.key))
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        _warn_unwritable(directory, err)
        return None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return cache_path(body.key)


def get_or_build(key: str, build: Callable[[], ReducedBody], use_cache: bool = True) -> tuple[ReducedBody, str]:
    """The body of ``key`` from the cache, or built by ``build()`` and stored.

    Parameters
    ----------
    key : str
        :func:`spec_key` of the body's spec; ``build()`` must return a body with this key.
    build : callable
        ``build() -> ReducedBody``.
    use_cache : bool
        False: always build, never read or write.

    Returns
    -------
    body : ReducedBody
    status : str
        ``"hit"`` (read from disk), ``"miss"`` (no file; built and stored), ``"rebuilt"`` (the file was
        corrupt or did not match; built and overwritten) or ``"off"`` (cache not used).
    """
    if not use_cache:
        return build(), "off"
    try:
        existed = cache_path(key).is_file()
    except OSError:  # e.g. a cache "directory" that is a file
        existed = False
    body = load_cached(key)
    if body is not None:
        return body, "hit"
    body = build()
    if body.key != key:
        raise RuntimeError(f"reduced body key {body.key} does not match the requested key {key}")
    store(body)
    return body, "rebuilt" if existed else "miss"
