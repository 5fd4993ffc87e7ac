"""``lambda-exu modes`` and ``lambda-exu bench``: JSON contract, numbers vs beam theory, bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from fem_data.beam import link_fe
from fem_data.parameters import default_robot
from lambda_exu.cli import main
from lambda_exu.commands import bench

ROBOT = default_robot()
BETA_L = {
    "clamped-free": [1.875104, 4.694091, 7.854757, 10.995541],
    "pinned-pinned": [math.pi * k for k in (1, 2, 3, 4)],
    "free-free": [4.730041, 7.853205, 10.995608, 14.137165],
}


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LAMBDA_EXU_CACHE", str(tmp_path / "cache"))


def run_json(capsys, *argv):
    assert main(list(argv)) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    return json.loads(out[0])


@pytest.mark.parametrize("bc", ["clamped-free", "pinned-pinned", "free-free"])
def test_bare_long_strip_matches_beam_theory(capsys, bc):
    res = run_json(capsys, "modes", "--link", "long", "--bc", bc, "--json")
    assert res["link"] == "long" and res["bc"] == bc and res["elements"] == ROBOT.long_link.elements
    f = np.array(res["frequencies_hz"])
    assert f.size == 4 and np.all(np.diff(f) > 0)
    t, h, L = 1.5e-3, 0.040, 0.70
    EI, rhoA = 2.06e11 * h * t**3 / 12, 7850.0 * t * h
    analytic = np.array(BETA_L[bc]) ** 2 * math.sqrt(EI / (rhoA * L**4)) / (2 * math.pi)
    np.testing.assert_allclose(f, analytic, rtol=1e-4)  # rotary inertia of the long strip: < 3e-5 here
    np.testing.assert_allclose(res["analytic_eb_hz"], analytic, rtol=1e-6)
    if bc == "free-free":
        assert f[0] > 1.0  # rigid-body modes left out


@pytest.mark.parametrize("bc", ["clamped-free", "pinned-pinned", "free-free"])
def test_short_strip_without_rotary_inertia_is_the_classical_beam(capsys, bc):
    """The short strip's 4th free-free mode differs from classical EB by 2e-4 through rotary inertia (physics);
    without it the default mesh is within 1e-4 of the textbook values for all three end conditions."""
    res = run_json(capsys, "modes", "--link", "short", "--bc", bc, "--no-rotary-inertia", "--json")
    t, h, L = 1.5e-3, 0.040, 0.30
    EI, rhoA = 2.06e11 * h * t**3 / 12, 7850.0 * t * h
    analytic = np.array(BETA_L[bc]) ** 2 * math.sqrt(EI / (rhoA * L**4)) / (2 * math.pi)
    assert res["rotary_inertia"] is False
    np.testing.assert_allclose(res["frequencies_hz"], analytic, rtol=1e-4)
    with_rotary = run_json(capsys, "modes", "--link", "short", "--bc", bc, "--json")["frequencies_hz"]
    assert np.all(np.array(with_rotary) < np.array(res["frequencies_hz"]))


def test_craig_bampton_with_many_modes_equals_the_clamped_fe(capsys):
    res = run_json(capsys, "modes", "--link", "long", "--bc", "craig-bampton", "--n", "40", "--payload", "--json")
    assert res["method"] == "craig-bampton" and res["payload"] is True and len(res["frequencies_hz"]) == 40
    fe = link_fe(ROBOT, "long")
    free = np.arange(3, fe.n_dof)
    K, M = fe.K.toarray()[np.ix_(free, free)], fe.M.toarray()[np.ix_(free, free)]
    lam = np.sort(1.0 / scipy.linalg.eigh(M, K, eigvals_only=True))[:4]  # reciprocal problem: accurate lowest
    np.testing.assert_allclose(res["frequencies_hz"][:4], np.sqrt(lam) / (2 * math.pi), rtol=1e-6)
    assert res["mode_labels"][:2] == ["static C ux", "static C uy"]


def test_default_craig_bampton_size_is_the_plant_setting(capsys):
    res = run_json(capsys, "modes", "--link", "short", "--bc", "craig-bampton", "--json")
    assert res["n"] == ROBOT.reduction.short_modes and len(res["frequencies_hz"]) == ROBOT.reduction.short_modes


def test_payload_and_timoshenko_lower_the_frequencies(capsys):
    bare = run_json(capsys, "modes", "--link", "long", "--bc", "pinned-pinned", "--json")["frequencies_hz"]
    loaded = run_json(capsys, "modes", "--link", "long", "--bc", "pinned-pinned", "--payload", "--json")
    timo = run_json(capsys, "modes", "--link", "long", "--bc", "pinned-pinned", "--formulation", "timoshenko",
                    "--elements", "42", "--json")
    assert loaded["mass_kg"] == pytest.approx(ROBOT.long_link.mass + 0.35, rel=1e-12)
    assert "analytic_eb_hz" not in loaded
    assert np.all(np.array(loaded["frequencies_hz"]) < np.array(bare))
    assert timo["elements"] == 42 and np.all(np.array(timo["frequencies_hz"]) < np.array(bare))


def test_robot_file_is_read(capsys, tmp_path):
    f = tmp_path / "r.toml"
    f.write_text("[short_link]\nlength = 0.25\n")
    res = run_json(capsys, "modes", "--link", "short", "--bc", "clamped-free", "--robot", str(f), "--json")
    ref = run_json(capsys, "modes", "--link", "short", "--bc", "clamped-free", "--json")
    # f ~ 1/L^2 for the same strip
    assert res["frequencies_hz"][0] / ref["frequencies_hz"][0] == pytest.approx((0.30 / 0.25) ** 2, rel=1e-4)


def test_table_output(capsys):
    assert main(["modes", "--link", "short", "--bc", "free-free", "--n", "3"]) == 0
    out = capsys.readouterr().out
    assert "f / Hz" in out and "EB analytic" in out and len(out.strip().splitlines()) == 2 + 3


@pytest.mark.parametrize("argv, word", [
    (["--elements", "3"], "elements"),
    (["--n", "0"], "n_modes"),
    (["--bc", "craig-bampton", "--n", "1"], "n"),
    (["--robot", "/nonexistent/robot.toml"], "robot file"),
])
def test_bad_input_exits_2_with_one_line(capsys, argv, word):
    assert main(["modes", "--link", "long", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and "Traceback" not in err[0]


def test_bad_input_in_a_real_process_has_no_traceback():
    p = subprocess.run([sys.executable, "-m", "lambda_exu", "modes", "--link", "long", "--elements", "2", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert "long_link.elements" in p.stderr and ">= 5" in p.stderr


# ---- bench ----------------------------------------------------------------------------------------------

def test_bench_json_reports_cold_and_cached_times(capsys, tmp_path):
    res = run_json(capsys, "bench", "--only", "assemble", "reduce", "--repeat", "1", "--json")
    b = res["benchmarks"]
    assert set(b) == {"assemble", "reduce"}
    assert b["reduce"]["cache_files"] == 2 and b["reduce"]["cold_s"] > 0 and b["reduce"]["cached_s"] > 0
    assert b["assemble"]["long_dof"] == 3 * (ROBOT.long_link.elements + 1)
    assert res["versions"]["exudyn"].startswith("1.13")
    assert not (tmp_path / "cache").exists()  # the benchmark used its own temporary cache


@pytest.mark.slow
def test_bench_scenarios_and_throughput_emit_their_keys(capsys, monkeypatch):
    """The CLI contract of ``bench --only scenarios throughput --json`` (no speed assertion: the machine is shared;
    the goals are checked by running the benchmark). One scenario, and a stand-in for the study runner, keep it
    short."""
    import pandas as pd

    import studies.runner

    monkeypatch.setattr(bench, "PAPER_SCENARIOS", ("line-fast",))

    def fake_run_study(study, run_function, out, backend, workers, progress):
        n = len(study)
        df = pd.DataFrame({"status": ["ok"] * n, "bench_pid": [k % workers for k in range(n)],
                           "bench_cpu_s": [0.5] * n})
        df.attrs["counts"] = {"failed": 0}
        return df

    monkeypatch.setattr(studies.runner, "run_study", fake_run_study)
    res = run_json(capsys, "bench", "--only", "scenarios", "throughput", "--repeat", "1", "--json")
    for key in ("realtime_factor", "controller_share", "controller_us_per_sample", "profile_us_per_step"):
        assert set(res[key]) == {"line-fast/rigid", "line-fast/flexible"}, key
    for kind in ("rigid", "flexible"):
        assert 0 < res["controller_us_per_sample"][f"line-fast/{kind}"] < 1e5
        prof = res["profile_us_per_step"][f"line-fast/{kind}"]
        assert set(prof) == set(bench.PROFILE_PARTS)
        assert prof["estimator"] > 0 and prof["setpoints"] > 0 and prof["laws"] > 0 and prof["compiled"] > 0
        parts = sum(v for k, v in prof.items() if k != "total")
        assert parts == pytest.approx(prof["total"], rel=1e-6)
    sc = res["benchmarks"]["scenarios"]
    assert sc["line-fast/flexible/wall_over_cpp_pd"] > 0 and "meets_cpp_goal" in sc and "meets_controller_goal" in sc
    assert res["throughput_speedup_2_workers"] > 0
    # the stand-in's runs: 0.5 s CPU each, all in one worker against half of them in the busiest of two
    assert res["cpu_speedup_2_workers"] == pytest.approx(2.0)
    assert set(res["throughput_runs_per_s"]) == {"1", "2"}


def test_exudyn_fast_module_keeps_json_stdout_clean():
    """With EXUDYN_MODULE=fast Exudyn's import notice goes to stderr, so ``--json`` stays one JSON object."""
    import os

    env = dict(os.environ, EXUDYN_MODULE="fast")
    p = subprocess.run([sys.executable, "-m", "lambda_exu.cli", "bench", "--only", "assemble", "--repeat", "1",
                        "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "benchmarks" in json.loads(p.stdout)


def test_bench_registry():
    assert list(bench.BENCHMARKS)[:3] == ["assemble", "reduce", "ffrf-add"]
    with pytest.raises(ValueError):
        bench.register("reduce", "again")(lambda robot, repeat: {})


def test_bench_unknown_name_is_a_user_error(capsys):
    assert main(["bench", "--only", "nothing"]) == 2
    assert "nothing" in capsys.readouterr().err
