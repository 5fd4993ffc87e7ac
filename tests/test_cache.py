"""Disk cache of reduced bodies: hit, miss, stale inputs, corrupt and truncated files, atomic writes."""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

from fem_data.parameters import default_robot
from reduction import plant_bodies, reduced_link
from reduction.cache import ENV_VAR, cache_dir, cache_path, get_or_build, load_cached

ROBOT = default_robot()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv(ENV_VAR, str(d))
    return d


def _cb(robot=ROBOT, **kw):
    return reduced_link(robot, "long", "craig-bampton", n_fixed_modes=kw.pop("n_fixed_modes", 3), **kw)


def test_location_from_environment(cache):
    assert cache_dir() == cache


def test_default_location(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert cache_dir() == __import__("pathlib").Path.home() / ".cache" / "lambda_exu"


def test_miss_then_hit_gives_the_same_body(cache):
    body, status = _cb()
    assert status == "miss" and cache_path(body.key).is_file()
    again, status = _cb()
    assert status == "hit" and again.key == body.key
    for name in ("Psi", "M_reduced", "K_reduced", "frequencies_hz", "point_mode_basis", "gauge_strain_matrix",
                 "points", "point_masses", "node_points"):
        np.testing.assert_array_equal(getattr(again, name), getattr(body, name))
    assert again.mode_labels == body.mode_labels and dict(again.node_sets) == dict(body.node_sets)
    assert again.fe.payloads[1].Jz == body.fe.payloads[1].Jz
    assert [p.name for p in cache.iterdir() if p.suffix != ".npz"] == []  # no temporary files left


@pytest.mark.parametrize("change", [
    {"long_link": {"length": 0.71}},
    {"long_link": {"section": {"thickness": 1.6e-3}}},
    {"long_link": {"material": {"E": 2.0e11}}},
    {"end_effector": {"mass": 0.3}},
    {"joint_c": {"bracket_Jz": 3e-5}},
    {"joint_c": {"position_on_long": 0.30}},
    {"sensors": {"gauge_positions": [0.1, 0.2, 0.45]}},
    {"long_link": {"elements": 30}},
])
def test_a_changed_input_is_never_served_stale(cache, change):
    body, _ = _cb()
    other, status = _cb(ROBOT.replace(**change))
    assert status == "miss" and other.key != body.key


def test_changed_reduction_arguments_change_the_key(cache):
    keys = {
        _cb()[0].key,
        _cb(n_fixed_modes=4)[0].key,
        _cb(formulation="timoshenko")[0].key,
        _cb(payload=False)[0].key,
        _cb(interfaces={"C": ("ux", "uy"), "E": ("uy",)})[0].key,
        reduced_link(ROBOT, "long", "modal", n_modes=3, fixed="clamped-free")[0].key,
        reduced_link(ROBOT, "long", "modal", n_modes=3, fixed="free-free")[0].key,
    }
    assert len(keys) == 7


def test_key_does_not_depend_on_unrelated_parameters(cache):
    body, _ = _cb()
    same, status = _cb(ROBOT.replace(tool={"stiffness": 200.0}, slider1={"mass": 4.0}))
    assert status == "hit" and same.key == body.key


def _rewrite(path, mutate):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    mutate(arrays)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def test_truncated_file_is_rebuilt_and_overwritten(cache):
    body, _ = _cb()
    path = cache_path(body.key)
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 2])
    assert load_cached(body.key) is None
    again, status = _cb()
    assert status == "rebuilt" and path.read_bytes() == good
    np.testing.assert_array_equal(again.Psi, body.Psi)


def test_garbage_and_empty_files_are_rebuilt(cache):
    body, _ = _cb()
    path = cache_path(body.key)
    npy = __import__("io").BytesIO()
    np.save(npy, np.arange(3))
    for junk in (b"", b"not a zip file at all", npy.getvalue()):
        path.write_bytes(junk)
        assert _cb()[1] == "rebuilt"
        assert _cb()[1] == "hit"


def test_tampered_array_fails_the_checksum(cache):
    body, _ = _cb()
    path = cache_path(body.key)

    def flip(arrays):
        psi = arrays["Psi"].copy()
        psi[5, 1] *= 1.0 + 1e-12
        arrays["Psi"] = psi

    _rewrite(path, flip)
    assert zipfile.is_zipfile(path) and load_cached(body.key) is None
    again, status = _cb()
    assert status == "rebuilt"
    np.testing.assert_array_equal(again.Psi, body.Psi)


def test_file_of_another_key_is_not_trusted(cache):
    a, _ = _cb()
    b, _ = _cb(n_fixed_modes=4)
    os.replace(cache_path(b.key), cache_path(a.key))  # a's name, b's content (valid checksum)
    assert load_cached(a.key) is None
    again, status = _cb()
    assert status == "rebuilt" and again.n_modes == a.n_modes


def test_use_cache_false_neither_reads_nor_writes(cache):
    body, status = _cb(use_cache=False)
    assert status == "off" and not cache.exists()


def test_builder_with_wrong_key_is_refused(cache):
    body, _ = _cb(use_cache=False)
    with pytest.raises(RuntimeError):
        get_or_build("0" * 64, lambda: body)


def test_plant_bodies_go_through_the_cache(cache):
    long_body, short_body = plant_bodies(ROBOT)
    assert sorted(p.name for p in cache.iterdir()) == sorted([f"{long_body.key}.npz", f"{short_body.key}.npz"])
    again = plant_bodies(ROBOT)
    np.testing.assert_array_equal(again[0].point_mode_basis, long_body.point_mode_basis)


def _worker_build(cache_directory):
    os.environ[ENV_VAR] = cache_directory
    body, status = _cb()
    return body.key, status, float(np.abs(body.Psi).sum())


def test_parallel_workers_share_the_cache_safely(cache):
    """Processes building the same body at once all get a valid body; the file left behind is whole."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=3, mp_context=multiprocessing.get_context("fork")) as pool:
        results = list(pool.map(_worker_build, [str(cache)] * 6))
    assert len({r[0] for r in results}) == 1 and len({r[2] for r in results}) == 1
    assert {r[1] for r in results} <= {"hit", "miss"}
    assert [p.name for p in cache.iterdir()] == [f"{results[0][0]}.npz"]  # no temporary files left
    assert _cb()[1] == "hit"


def _project_imports(rel: str, root) -> set[str]:
    """Project modules (as files relative to ``root``) imported by the file ``rel``, transitively."""
    import ast

    seen: set[str] = set()
    todo = [rel]
    while todo:
        cur = todo.pop()
        if cur in seen:
            continue
        seen.add(cur)
        for node in ast.walk(ast.parse((root / cur).read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else []
            for name in names:
                path = name.replace(".", "/")
                for cand in (f"{path}.py", f"{path}/__init__.py"):
                    if (root / cand).is_file():
                        todo.append(cand)
    return seen


def test_key_covers_the_source_of_every_module_that_builds_a_body():
    """Second method: the project modules the reduction imports (parsed from their source) are all hashed,
    except the cache itself and the error class (no numbers)."""
    from pathlib import Path

    import reduction.cache as rc

    root = Path(rc.__file__).resolve().parents[1]
    used = set()
    for rel in ("reduction/craig_bampton.py", "reduction/modal.py"):
        used |= _project_imports(rel, root)
    missing = used - set(rc.SOURCE_FILES) - {"reduction/cache.py", "fem_data/errors.py", "reduction/__init__.py",
                                             "fem_data/__init__.py"}
    assert missing == set()


def test_an_edit_of_body_building_code_changes_every_key(tmp_path, monkeypatch):
    """The key's code part is the sha256 of the source files (no hand-bumped version): a copy of the sources gives
    the same key, a one-character edit of any of them another key."""
    import shutil
    from pathlib import Path

    import reduction.cache as rc

    root = Path(rc.__file__).resolve().parents[1]
    spec = {"method": "craig-bampton", "n": 3}
    original = rc.spec_key(spec)
    for rel in rc.SOURCE_FILES + ("reduction/cache.py",):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / rel, tmp_path / rel)
    monkeypatch.setattr(rc, "__file__", str(tmp_path / "reduction" / "cache.py"))
    assert rc.spec_key(spec) == original
    keys = {original}
    for rel in rc.SOURCE_FILES:
        text = (tmp_path / rel).read_text()
        (tmp_path / rel).write_text(text + "\n#\n")
        keys.add(rc.spec_key(spec))
        (tmp_path / rel).write_text(text)
        assert rc.spec_key(spec) == original
    assert len(keys) == len(rc.SOURCE_FILES) + 1


def test_tests_never_use_the_users_cache(session_cache_dir):
    """tests/conftest.py points the cache at a temporary directory for the session, seen by subprocesses too."""
    import subprocess
    import sys
    from pathlib import Path

    assert cache_dir() == session_cache_dir
    assert cache_dir() != Path.home() / ".cache" / "lambda_exu"
    out = subprocess.run([sys.executable, "-c", "from reduction.cache import cache_dir; print(cache_dir())"],
                         capture_output=True, text=True, check=True)
    assert Path(out.stdout.strip()) == session_cache_dir
