"""The study runner: backends agree, failures are recorded, resume skips done runs, the CSV survives a kill."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import study_functions

from fem_data.errors import LambdaExuError, ParameterError
from lambda_exu.cli import main
from studies.config import ScenarioConfig, StudyConfig
from studies.runner import DEFAULT_RUN_FUNCTION, SerialExecutor, make_executor, read_results, run_study

HERE = Path(__file__).resolve().parent


def _study(xs, name="t", **options) -> StudyConfig:
    base = ScenarioConfig("poly", scenario_options=options)
    return StudyConfig(name, base, grid={"scenario.x": list(xs), "controller": ["rigid", "flexible"]}, seed=3)


def _calls(calls_dir: Path, pid: int | None = None) -> list[str]:
    if not calls_dir.is_dir():
        return []
    names = [p.name for p in calls_dir.iterdir() if not p.name.endswith(".seen")]
    return [n for n in names if pid is None or n.split("-")[1] == str(pid)]


def _comparable(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=["wall_time_s"])


@pytest.mark.slow
def test_serial_and_process_rows_identical(tmp_path):
    study = _study(range(6))
    serial = run_study(study, "study_functions:failing", tmp_path / "serial", backend="serial", progress=False)
    process = run_study(study, "study_functions:failing", tmp_path / "process", backend="process", workers=2,
                        progress=False)
    assert len(serial) == len(study.expand()) == 12
    pd.testing.assert_frame_equal(_comparable(serial), _comparable(process))
    assert list(serial["run_id"]) == [r.run_id for r in study.expand()]
    # y = x^2 + long link length (0.7 m by default), independent of the backend
    ok = serial[serial["status"] == "ok"]
    np.testing.assert_allclose(ok["y"], ok["scenario.x"] ** 2 + 0.7, rtol=0, atol=1e-15)
    # seeded draws reproduce from the recorded seed alone
    for _, row in ok.iterrows():
        assert row["draw"] == np.random.default_rng(int(row["seed"])).normal()
    # the time series agree too
    for run_id in ok["run_id"]:
        a = np.load(tmp_path / "serial" / "runs" / f"{run_id}.npz")
        b = np.load(tmp_path / "process" / "runs" / f"{run_id}.npz")
        assert set(a.files) == {"t", "signal"}
        np.testing.assert_array_equal(a["signal"], b["signal"])


@pytest.mark.slow
def test_exudyn_in_worker_processes(tmp_path):
    """Each worker builds its own SystemContainer; the results are the serial ones and near the analytic ones."""
    study = StudyConfig("exu", ScenarioConfig("mass-spring"), grid={"scenario.k": [50.0, 100.0, 400.0]})
    serial = run_study(study, "study_functions:mass_spring", tmp_path / "serial", backend="serial", progress=False)
    process = run_study(study, "study_functions:mass_spring", tmp_path / "process", backend="process", workers=2,
                        progress=False)
    pd.testing.assert_frame_equal(_comparable(serial), _comparable(process))
    assert (serial["status"] == "ok").all()
    np.testing.assert_allclose(serial["x_end"], serial["x_exact"], atol=1e-4)  # 1 ms steps, 0.1 m amplitude


def test_failed_runs_are_recorded_and_the_study_goes_on(tmp_path):
    study = _study(range(6))
    table = run_study(study, "study_functions:failing", tmp_path, backend="serial", progress=False)
    counts = table.attrs["counts"]
    assert counts == {"total": 12, "ok": 8, "failed": 4, "skipped": 0}
    failed = table[table["status"] == "failed"]
    assert set(failed["scenario.x"]) == {3, 4}
    sim = failed[failed["scenario.x"] == 3]
    assert (sim["error"] == "SimulationError: Newton did not converge").all()
    assert (sim["failed_at_s"] == 0.25).all()
    value = failed[failed["scenario.x"] == 4]
    assert (value["error"] == "ValueError: x = 4 is not allowed").all()  # one line in the CSV
    assert value["failed_at_s"].isna().all()
    assert failed["y"].isna().all() and (failed["series_file"] == "").all()
    for run_id in failed["run_id"]:
        text = (tmp_path / "runs" / f"{run_id}.traceback.txt").read_text()
        assert "Traceback" in text and "study_functions.py" in text
    ok = table[table["status"] == "ok"]
    assert (ok["error"] == "").all() and set(ok["scenario.x"]) == {0, 1, 2, 5}
    assert (ok["wall_time_s"] > 0).all()
    assert (ok["version.exudyn"] == "1.13.6").all() and (ok["version.numpy"] == np.__version__).all()
    assert (table["config_hash"].str.len() == 64).all()


@pytest.mark.slow
def test_a_dying_worker_fails_its_runs_and_the_study_goes_on(tmp_path):
    study = _study(range(8))
    table = run_study(study, "study_functions:crashing", tmp_path, backend="process", workers=2, progress=False)
    assert len(table) == 16
    by_x = table.groupby("scenario.x")["status"]
    assert set(by_x.get_group(2)) == {"failed"}
    assert table.loc[table["status"] == "failed", "error"].str.startswith("BrokenProcessPool").all()
    # at most the window of 2 x 2 runs in flight fail with it; the pool is rebuilt for the rest
    assert (table["status"] == "failed").sum() <= 4 + 2
    assert set(by_x.get_group(7)) == {"ok"}


def test_broken_run_functions_are_failures_too(tmp_path):
    study = _study([0])
    table = run_study(study, "study_functions:not_a_mapping", tmp_path / "a", backend="serial", progress=False)
    assert (table["status"] == "failed").all() and table["error"].str.startswith("TypeError: a run function").all()
    table = run_study(study, "study_functions:colliding", tmp_path / "b", backend="serial", progress=False)
    assert (table["metric.seed"] == -1).all() and (table["metric.status"] == "mine").all()
    assert (table["status"] == "ok").all() and (table["ordinary"] == 1.5).all()


@pytest.mark.slow
def test_resume_skips_done_runs(tmp_path):
    calls = tmp_path / "calls"
    out = tmp_path / "out"
    first = run_study(_study(range(3), calls_dir=str(calls)), "study_functions:counting", out, backend="serial",
                      progress=False)
    assert len(_calls(calls)) == 6 and first.attrs["counts"]["skipped"] == 0
    wider = _study(range(5), calls_dir=str(calls))
    second = run_study(wider, "study_functions:counting", out, backend="process", workers=2, progress=False)
    assert len(_calls(calls)) == 6 + 4
    assert second.attrs["counts"] == {"total": 10, "ok": 10, "failed": 0, "skipped": 6}
    third = run_study(wider, "study_functions:counting", out, backend="serial", progress=False)
    assert len(_calls(calls)) == 10 and third.attrs["counts"]["skipped"] == 10
    pd.testing.assert_frame_equal(second, third)
    reference = run_study(wider, "study_functions:polynomial", tmp_path / "ref", backend="serial", progress=False)
    pd.testing.assert_frame_equal(_comparable(third).drop(columns="config_hash"),
                                  _comparable(reference).drop(columns="config_hash"), check_like=True)
    assert len(read_results(out)) == 10  # the file holds each run once


def test_resume_retries_failed_runs_and_replaces_their_rows(tmp_path):
    calls = tmp_path / "calls"
    study = _study(range(2), calls_dir=str(calls))
    first = run_study(study, "study_functions:flaky", tmp_path / "out", backend="serial", progress=False)
    assert first.attrs["counts"]["failed"] == 4
    second = run_study(study, "study_functions:flaky", tmp_path / "out", backend="serial", progress=False)
    assert second.attrs["counts"] == {"total": 4, "ok": 4, "failed": 0, "skipped": 0}
    on_disk = read_results(tmp_path / "out")
    assert len(on_disk) == 4 and (on_disk["status"] == "ok").all()


def test_columns_that_appear_later_widen_the_file(tmp_path):
    study = _study(range(4), extra_metric_from=2)
    table = run_study(study, "study_functions:failing", tmp_path, backend="serial", progress=False)
    header = (tmp_path / "results.csv").read_text().splitlines()[0].split(",")
    assert header.index("late_metric") < header.index("error")
    late = table.set_index("scenario.x")["late_metric"]
    assert late.loc[[0, 1]].isna().all() and (late.loc[2] == 2.5).all()
    assert not (tmp_path / "results.csv.tmp").exists()


@pytest.mark.slow
def test_csv_valid_after_kill_and_resume_equals_uninterrupted(tmp_path):
    calls = tmp_path / "calls"
    out = tmp_path / "out"
    study = _study(range(6), calls_dir=str(calls), delay=0.1)
    (tmp_path / "study.json").write_text(json.dumps(study.to_dict()))
    code = (
        "import json, sys; from studies.config import StudyConfig; from studies.runner import run_study; "
        "study = StudyConfig.from_dict(json.load(open(sys.argv[1]))); "
        "run_study(study, 'study_functions:counting', sys.argv[2], backend='serial', progress=False)"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "study.json"), str(out)], env=env)
    csv_path = out / "results.csv"
    deadline = time.monotonic() + 30
    rows = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists():
            rows = len(read_results(csv_path))
            if rows >= 4:
                break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert 4 <= rows < 12, "the study should have been killed mid-way"
    killed = read_results(csv_path)
    assert 4 <= len(killed) < 12
    assert set(killed["status"]) == {"ok"} and killed["y"].notna().all() and killed["config"].str.endswith("}").all()
    done_at_kill = len(killed)
    resumed = run_study(study, "study_functions:counting", out, backend="serial", progress=False)
    assert len(_calls(calls, os.getpid())) == 12 - done_at_kill  # only the missing runs ran again
    assert resumed.attrs["counts"]["skipped"] == done_at_kill
    fresh = run_study(study, "study_functions:polynomial", tmp_path / "fresh", backend="serial", progress=False)
    pd.testing.assert_frame_equal(_comparable(resumed), _comparable(fresh))


def test_default_run_function_dispatches_to_registered_scenarios(tmp_path):
    base = ScenarioConfig("test-poly")
    study = StudyConfig("reg", base, grid={"scenario.x": [1.0, 2.0], "scenario": ["test-poly", "no-such"]})
    table = run_study(study, DEFAULT_RUN_FUNCTION, tmp_path, backend="serial", progress=False)
    ok = table[table["scenario"] == "test-poly"]
    assert (ok["status"] == "ok").all() and list(ok["y"]) == [1.7, 4.7]
    unknown = table[table["scenario"] == "no-such"]
    assert (unknown["status"] == "failed").all()
    assert unknown["error"].str.contains("parameter scenario = 'no-such'").all()


def test_one_study_per_directory_at_a_time(tmp_path):
    import fcntl

    (tmp_path / ".lock").touch()
    with open(tmp_path / ".lock") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX)
        with pytest.raises(LambdaExuError, match="another study is running"):
            run_study(_study([0]), "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    table = run_study(_study([0]), "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    assert (table["status"] == "ok").all()


def test_refuses_a_foreign_results_file(tmp_path):
    (tmp_path / "results.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ParameterError) as err:
        run_study(_study([0]), "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    assert err.value.name == "out_dir"
    assert (tmp_path / "results.csv").read_text() == "a,b\n1,2\n"


def test_a_torn_last_line_is_dropped_and_its_run_redone(tmp_path):
    study = _study(range(2))
    full = run_study(study, "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    csv_path = tmp_path / "results.csv"
    text = csv_path.read_text()
    csv_path.write_text(text[: len(text) - 40])  # as after a power cut in the middle of the last row
    again = run_study(study, "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    assert again.attrs["counts"]["skipped"] == 3
    pd.testing.assert_frame_equal(_comparable(again), _comparable(full))


def test_run_function_must_be_importable(tmp_path):
    with pytest.raises(ParameterError) as err:
        run_study(_study([0]), lambda config: {}, tmp_path, backend="serial")
    assert err.value.name == "run_function"
    with pytest.raises(ParameterError):
        run_study(_study([0]), "study_functions:no_such_function", tmp_path, backend="serial")
    table = run_study(_study([0]), study_functions.polynomial, tmp_path, backend="serial", progress=False)
    assert (table["status"] == "ok").all()


def test_executors():
    with SerialExecutor() as ex:
        assert list(ex.map(abs, [-1, 2, -3])) == [1, 2, 3]
        assert isinstance(ex.submit(int, "x").exception(), ValueError)
    with pytest.raises(RuntimeError):
        ex.submit(abs, 1)
    with pytest.raises(ParameterError) as err:
        make_executor("threads")
    assert err.value.name == "backend"
    with pytest.raises(ParameterError) as err:
        make_executor("process", workers=0)
    assert err.value.name == "workers"


def test_bad_backend_writes_nothing(tmp_path):
    with pytest.raises(ParameterError) as err:
        run_study(_study([0]), "study_functions:polynomial", tmp_path / "out", backend="threads")
    assert err.value.name == "backend" and not (tmp_path / "out").exists()


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_terminal(tmp_path, monkeypatch, capsys):
    run_study(_study([0]), "study_functions:polynomial", tmp_path / "a", backend="serial", progress=True)
    assert capsys.readouterr().err == ""  # not a terminal under pytest
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    monkeypatch.setitem(sys.modules, "tqdm", None)  # the built-in bar
    run_study(_study([0, 1]), "study_functions:polynomial", tmp_path / "b", backend="serial", progress=True)
    assert "4/4" in terminal.getvalue()
    quiet = _Terminal()
    monkeypatch.setattr(sys, "stderr", quiet)
    run_study(_study([0, 1, 2]), "study_functions:polynomial", tmp_path / "c", backend="serial", progress=False)
    assert quiet.getvalue() == ""


def test_cli_study_json_and_errors(tmp_path, capsys):
    path = tmp_path / "demo.toml"
    path.write_text('seed = 2\n[base]\nscenario = "poly"\n[grid]\n"scenario.x" = [0, 3, 5]\n')
    args = ["study", str(path), "--out", str(tmp_path / "out"), "--backend", "serial",
            "--run-function", "study_functions:failing", "--no-progress"]
    assert main([*args, "--json"]) == 1  # one run failed
    got = json.loads(capsys.readouterr().out)
    assert got["counts"] == {"total": 3, "ok": 2, "failed": 1, "skipped": 0}
    assert Path(got["csv"]) == tmp_path / "out" / "results.csv" and Path(got["csv"]).is_file()
    assert main([*args, "--set", "grid.scenario.x=[0, 5]"]) == 0
    printed = capsys.readouterr().out
    assert "2 ok (2 already done)" in printed and "failed" not in printed.split("study demo:")[0]
    assert main(["study", "no-such-study", "--out", str(tmp_path / "x")]) == 2
    assert "no-such-study" in capsys.readouterr().err
    assert main([*args, "--set", "robot.long_link.length=-1"]) == 2
    assert "robot.long_link.length" in capsys.readouterr().err
    # --dry-run validates every run as the run function would (the default one knows no scenario "poly")
    assert main(["study", str(path), "--dry-run", "--json"]) == 2
    assert "parameter scenario = 'poly'" in capsys.readouterr().err
    assert main(["study", str(path), "--dry-run", "--json", "--run-function", "study_functions:failing"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [r["scenario.x"] for r in listed["runs"]] == [0, 3, 5]
    assert [r["run_id"] for r in listed["runs"]] == [r.run_id for r in StudyConfig.from_toml(path).expand()]
    assert main(["study", str(path)]) == 2 and "--out" in capsys.readouterr().err
    # with the default run function, an unknown scenario stops before any run
    assert main(["study", str(path), "--out", str(tmp_path / "unknown"), "--backend", "serial"]) == 2
    assert "parameter scenario = 'poly'" in capsys.readouterr().err
    assert not (tmp_path / "unknown" / "results.csv").exists()


@pytest.mark.slow
def test_process_workers_forked_warm_with_the_study_environment(tmp_path, monkeypatch):
    """The process backend's workers come from a fork server that loaded the toolkit once (POSIX); each pool's
    workers get the study process' environment as it is when the pool starts, not the server's."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork server on this platform")
    study = StudyConfig("env", ScenarioConfig("poly"), grid={"scenario.x": [0.0, 1.0]})
    for k, mark in enumerate(("first", "second")):
        monkeypatch.setenv("LAMBDA_EXU_TEST_MARK", mark)
        table = run_study(study, "study_functions:environment", tmp_path / str(k), backend="process", workers=2,
                          progress=False)
        assert list(table["status"]) == ["ok", "ok"]
        assert list(table["mark"]) == [mark, mark]
        assert table["preloaded"].astype(str).str.lower().eq("true").all()
        # the server set OpenBLAS's idle-thread timeout before numpy loaded (studies._preload)
        assert table["openblas_thread_timeout"].astype(str).eq(os.environ.get("OPENBLAS_THREAD_TIMEOUT", "4")).all()
    # numba switched off for a study after the server chose it: the workers use the Python functions
    from control.compiled import numba_enabled

    if numba_enabled():
        monkeypatch.setenv("LAMBDA_EXU_NUMBA", "0")
        table = run_study(study, "study_functions:environment", tmp_path / "no-numba", backend="process", workers=2,
                          progress=False)
        assert table["numba_model"].astype(str).str.lower().eq("false").all()
