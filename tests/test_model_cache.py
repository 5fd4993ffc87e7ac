"""Disk cache of the controller models' generated code (control/model_cache.py)."""

from __future__ import annotations

import numpy as np
import pytest

from control import _derivation, model_cache


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(model_cache.ENV_VAR, str(tmp_path / "cache"))
    return tmp_path / "cache"


def _counting_build(calls):
    def build(flexible):
        calls.append(flexible)
        return _derivation.derive_code(flexible)
    return build


def test_miss_then_hit(cache):
    calls = []
    entry, hit = model_cache.get_or_build(False, _counting_build(calls))
    assert not hit and calls == [False]
    assert model_cache.cache_path(False).is_file()
    again, hit = model_cache.get_or_build(False, _counting_build(calls))
    assert hit and calls == [False]
    assert again["sources"] == entry["sources"] and again["sizes"] == entry["sizes"]
    # the flexible model has its own key
    assert model_cache.model_key(True) != model_cache.model_key(False)
    assert not model_cache.cache_path(True).exists()


@pytest.mark.parametrize("damage", ["truncate", "garbage", "checksum", "key"])
def test_corrupt_file_is_rebuilt(cache, damage):
    calls = []
    model_cache.get_or_build(False, _counting_build(calls))
    path = model_cache.cache_path(False)
    text = path.read_text()
    if damage == "truncate":
        path.write_text(text[: len(text) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00\xff not json")
    elif damage == "checksum":
        path.write_text(text.replace("cos(", "sin(", 1))
    else:
        path.write_text(text.replace(model_cache.model_key(False), "0" * 64))
    assert model_cache.load_cached(False) is None
    entry, hit = model_cache.get_or_build(False, _counting_build(calls))
    assert not hit and calls == [False, False]
    assert model_cache.load_cached(False)["sources"] == entry["sources"]  # overwritten with a good file


def test_key_depends_on_derivation_source(cache, monkeypatch):
    key = model_cache.model_key(True)
    monkeypatch.setattr(model_cache, "derivation_hash", lambda: "another source")
    assert model_cache.model_key(True) != key


def test_unwritable_directory_is_not_an_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(model_cache.ENV_VAR, str(blocker / "cache"))
    entry, hit = model_cache.get_or_build(False, _derivation.derive_code)
    assert not hit and "projected" in entry["sources"]


@pytest.mark.parametrize("flexible", [False, True])
def test_cached_code_gives_the_numbers_of_a_fresh_derivation(cache, flexible):
    model_cache.get_or_build(flexible, _derivation.derive_code)
    cached, hit = model_cache.get_or_build(flexible, _derivation.derive_code)
    assert hit
    fresh = _derivation.compile_code(_derivation.derive_code(flexible))
    loaded = _derivation.compile_code(cached)
    from control.models import flexible_model, rigid_model
    from fem_data.parameters import default_robot

    model = (flexible_model if flexible else rigid_model)(default_robot())
    rng = np.random.default_rng(3)
    for _ in range(5):
        q_i = model.initial_state(model.robot.s_nominal) + rng.normal(0.0, 0.01, model.n_i)
        q, q_dot = model.full_state(q_i, rng.normal(0.0, 0.3, model.n_i))
        q, q_dot, qid = q.tolist(), q_dot.tolist(), q_dot[:model.n_i].tolist()
        p = model.parameters
        assert loaded["func"](q, q_dot, p) == fresh["func"](q, q_dot, p)
        assert loaded["closure"](q, p) == fresh["closure"](q, p)
        assert loaded["projected"](q, qid, p) == fresh["projected"](q, qid, p)
