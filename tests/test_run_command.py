"""``lambda-exu run`` is a one-run study: the same runner, the same row, the study's files plus the figure."""

from __future__ import annotations

import json
import tempfile

import numpy as np
import pytest
import study_functions  # noqa: F401 - registers the scenario "test-poly"

from lambda_exu.cli import main
from studies.config import ScenarioConfig
from studies.runner import read_results
from studies.scenarios import run_scenario

FAILING = """
import numpy as np

class Fails:
    sample_time = 1e-3
    def __call__(self, reading):
        if reading.t > 0.05:
            raise RuntimeError("gave up at 50 ms")
        return np.zeros(2)

def make(robot, task, sample_time, options):
    return Fails()
"""


def _json(capsys):
    return json.loads(capsys.readouterr().out)


@pytest.mark.slow
def test_run_is_a_one_run_study_with_the_same_row(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "line-fast", "--controller", "rigid", "--set", "scenario.hold=0.2", "--gains", "lqr",
                 "--out", str(out), "--json"]) == 0
    data = _json(capsys)
    # the study's files, and what run --out writes besides
    table = read_results(out)
    assert len(table) == 1 and table.loc[0, "controller"] == "rigid" and table.loc[0, "status"] == "ok"
    assert table.loc[0, "scenario.hold"] == 0.2 and table.loc[0, "controller.gains"] == "lqr"
    assert (out / "runs" / f"{data['run_id']}.npz").is_file() and (out / "study.json").is_file()
    for name in ("timeseries.npz", "timeseries.csv", "meta.json", "metrics.json", "line-fast_rigid.png",
                 "line-fast_rigid.pdf"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "metrics.json").read_text())["nrmse"] == data["nrmse"]
    assert json.loads((out / "meta.json").read_text())["robot"]["sample_time"] == 1e-3
    # the same numbers as the registered scenario function on the same configuration
    direct = run_scenario(ScenarioConfig("line-fast", controller="rigid", scenario_options={"hold": 0.2},
                                         controller_options={"gains": "lqr"}))
    for key in ("rms_m", "max_m", "osc_m", "nrmse", "peak_drive_force_n"):
        assert data[key] == direct[key] == table.loc[0, key], key
    assert data["sim_s"] == pytest.approx(direct["t"][-1]) and data["sim_s"] == pytest.approx(0.1 + 0.4 + 0.2)
    # run again: it runs again (not resumed) and replaces the row
    assert main(["run", "line-fast", "--controller", "rigid", "--set", "scenario.hold=0.2", "--out", str(out)]) == 0
    assert "line-fast / rigid: ok" in capsys.readouterr().out
    assert "controller.gains" not in read_results(out).columns and len(read_results(out)) == 1


def test_run_text_gives_the_control_effort_of_the_json(capsys):
    """The human line carries the drive effort (rms, change per sample, peak) as the JSON gives it."""
    argv = ["run", "line-fast", "--controller", "flexible", "--set", "scenario.hold=0.2"]
    assert main([*argv, "--json"]) == 0
    data = _json(capsys)
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert (f"drives: rms {data['drive_force_rms_n']:.2f} N, change per sample rms "
            f"{data['drive_force_step_rms_n']:.3f} N, peak {data['peak_drive_force_n']:.1f} N") in text
    assert 0.0 < data["drive_force_step_rms_n"] < data["drive_force_rms_n"] < data["peak_drive_force_n"]


@pytest.mark.slow
def test_both_controllers_and_nothing_kept_without_out(tmp_path, capsys, monkeypatch):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.chdir(tmp_path)
    assert main(["run", "line-fast", "--controller", "both", "--set", "scenario.hold=0.1", "--json"]) == 0
    data = _json(capsys)
    assert [r["controller"] for r in data["runs"]] == ["rigid", "flexible"]
    assert data["runs"][1]["nrmse"] < data["runs"][0]["nrmse"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scratch"] and not list(scratch.iterdir())


def test_run_lists_the_registries(capsys):
    assert main(["run", "--list", "--json"]) == 0
    listing = _json(capsys)
    assert {"line-fast", "unknown-surface", "test-poly"} <= set(listing["scenarios"])
    assert {"rigid", "flexible"} <= set(listing["controllers"])


@pytest.mark.parametrize("argv, words", [
    (["run", "no-such-scenario"], "registered scenario"),
    (["run"], "SCENARIO"),
    (["run", "line-fast", "--controller", "stiff"], "registered controller"),
    (["run", "line-fast", "--controller", "absent.py:make"], "existing Python file"),
    (["run", "line-fast", "--tilt", "5"], "scenario.tilt_deg"),
    (["run", "known-surface", "--duration", "1"], "scenario.duration"),
    (["run", "line-fast", "--duration", "-1"], "scenario.duration"),
    (["run", "line-fast", "--step", "0"], "plant.step_size"),
])
def test_user_errors_exit_2_with_one_line(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_a_failed_run_exits_1_and_says_why(tmp_path, capsys):
    path = tmp_path / "fails.py"
    path.write_text(FAILING)
    assert main(["run", "line-fast", "--controller", f"{path}:make", "--out", str(tmp_path / "out")]) == 1
    out = capsys.readouterr().out
    assert "failed" in out and "gave up at 50 ms" in out
    row = read_results(tmp_path / "out").iloc[0]
    assert row["status"] == "failed" and 0.05 <= row["failed_at_s"] < 0.06
    assert not (tmp_path / "out" / "timeseries.npz").exists()


def test_run_refuses_a_study_directory(tmp_path, capsys):
    (tmp_path / "results.csv").write_text("run_id,status,config_hash\n")
    (tmp_path / "study.json").write_text(json.dumps({"name": "paper"}))
    assert main(["run", "line-fast", "--out", str(tmp_path)]) == 2
    assert "paper" in capsys.readouterr().err
    assert np.isfinite(len((tmp_path / "results.csv").read_text()))
