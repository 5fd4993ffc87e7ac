"""Every class of bad input is refused before any work: one line on stderr naming the parameter (and the value),
exit code 2, no traceback, nothing simulated or written. The command line runs as a subprocess in a temporary
directory with its own reduced-body cache."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
#: a refusal happens before any simulation: well below the seconds a run takes
QUICK_S = 30.0


def _cli(args, cwd: Path, cache: Path, timeout: float = 120.0) -> tuple[subprocess.CompletedProcess, float]:
    env = dict(os.environ, LAMBDA_EXU_CACHE=str(cache), PYTHONPATH=os.pathsep.join(
        [str(TESTS.parent), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "lambda_exu", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
    return proc, time.perf_counter() - start


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and "cache" not in p.parts}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A directory with the inputs the rows refer to."""
    d = tmp_path_factory.mktemp("bad-input")
    (d / "cache").mkdir()
    (d / "afile").write_text("not a directory\n")
    (d / "bool.toml").write_text("[end_effector]\nmass = true\n")
    (d / "latin1.toml").write_bytes("[end_effector]\n# Gr\xf6\xdfe\nmass = 0.3\n".encode("latin-1"))
    (d / "latin1_study.toml").write_bytes('name = "x"\n# M\xfcll\n'.encode("latin-1"))
    garbage = d / "garbage"
    garbage.mkdir()
    (garbage / "results.csv").write_text("a,b\n1,2\n")
    other = d / "other"
    other.mkdir()
    (other / "study.json").write_text(json.dumps({"name": "paper"}))
    with (other / "results.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["run_id", "status", "config_hash", "study"])
        w.writerow(["0000", "ok", "abc", "paper"])
    run = d / "rundir"  # a saved run of 0.05 s for animate
    proc, _ = _cli(["simulate", "--t-end", "0.05", "--out", str(run)], d, d / "cache")
    assert proc.returncode == 0, proc.stderr
    return d


ROWS = [
    # numbers: finite, of the right type, in a stated range
    (["static", "--lock-sliders", "--force", "nan", "0"], ["--force", "nan", "finite"]),
    (["static", "--lock-sliders", "--force", "1e9", "0"], ["--force FX", "1000000000.0"]),
    (["run", "line-fast", "--step", "0"], ["plant.step_size", "0.0"]),
    (["run", "line-fast", "--step", "1"], ["plant.step_size", "<= 0.1"]),
    (["run", "line-fast", "--duration", "inf"], ["--duration", "inf"]),
    (["run", "line-fast", "--duration", "1e9"], ["t_end", "600"]),
    (["run", "unknown-surface", "--time-scale", "1e9"], ["t_end", "600"]),
    (["run", "known-surface", "--set", "scenario.settle=1e6"], ["t_end", "600"]),
    (["run", "known-surface", "--time-scale", "0"], ["scenario.time_scale", "> 0"]),
    (["run", "line-fast", "--robot", "bool.toml"], ["end_effector.mass", "True"]),
    (["run", "line-fast", "--set", "robot.end_effector.mass=true"], ["end_effector.mass", "True"]),
    (["run", "line-fast", "--set", "plant.step_size=true"], ["plant.step_size", "True"]),
    (["run", "line-fast", "--robot", "latin1.toml"], ["robot file", "UTF-8"]),
    (["study", "latin1_study.toml", "--dry-run"], ["study file", "UTF-8"]),
    (["run", "line-fast", "--set", "robot.long_link.elements=100000"], ["long_link.elements", "400"]),
    (["run", "line-fast", "--set", "robot.reduction.long_modes=1000"], ["reduction.long_modes", "40"]),
    (["modes", "--elements", "10000"], ["--elements", "10000", "400"]),
    (["modes", "--n", "1000"], ["--n", "1000", "40"]),
    (["plant-eig", "--n", "100000"], ["--n", "100000"]),
    (["simulate", "--t-end", "0"], ["--t-end", "0.0"]),
    (["simulate", "--t-end", "1", "--step", "nan"], ["--step", "nan"]),
    (["draw", "--out", "r.png", "--width", "nan"], ["--width", "nan"]),
    (["kinematics", "--s1", "nan", "--s2", "0.7"], ["--s1", "nan"]),
    (["study", "paper", "--out", "w", "--workers", "0"], ["--workers", "0"]),
    # output paths and formats, before the work
    (["run", "line-fast", "--out", "afile"], ["--out", "afile"]),
    (["run", "line-fast", "--out", "afile/sub"], ["--out", "afile/sub"]),
    (["study", "paper", "--out", "afile"], ["--out", "afile"]),
    (["simulate", "--t-end", "1", "--out", "afile"], ["--out", "afile"]),
    (["draw", "--out", "pics/"], ["--out", "pics/", "not a directory"]),
    (["draw", "--out", "robot.jpg"], ["--out", "robot.jpg", ".png"]),
    (["draw", "--out", "afile/robot.png"], ["--out", "afile/robot.png"]),
    (["plant-eig", "--plot", "pics/"], ["--plot", "pics/"]),
    (["modes", "--plot", "modes.bmp"], ["--plot", "modes.bmp"]),
    (["animate", "rundir", "--out", "motion.avi"], ["--out", "motion.avi"]),
    (["animate", "rundir", "--out", "movies/"], ["--out", "movies/"]),
    # options that would be ignored without a word
    (["kinematics", "--tip", "0.5", "0.3", "--s2", "0.7"], ["--s2", "0.7", "--tip"]),
    (["run", "known-surface", "--duration", "1"], ["scenario.duration"]),
    (["run", "known-surface", "--gains", "lqr"], ["controller.gains", "lqr"]),
    (["animate", "rundir", "--out", "still.png", "--frame", "100000"], ["--frame", "100000"]),
    (["animate", "rundir", "--out", "motion.gif", "--frame", "3"], ["--frame", "3"]),
    # studies: every run's configuration at load time (also for --dry-run); the output directory
    (["run", "line-fast", "--set", "controller.gainz=lqr"], ["controller.gainz", "lqr"]),
    # a misspelt key of a nested options table names the table and its keys (not a TypeError)
    (["run", "line-fast", "--set", "controller.estimator.ignored_mode=0"],
     ["controller.estimator.ignored_mode", "kalman"]),
    (["run", "line-fast", "--set", "controller.estimator.kind=kalman", "--set", "controller.estimator.ignored_modes=1"],
     ["controller.estimator.ignored_modes", "estimator.kalman.ignored_modes"]),
    (["run", "known-surface", "--set", "controller.estimator.bogus=1"], ["controller.estimator.bogus", "observer_hz"]),
    (["run", "line-fast", "--set", "controller.estimator.kalman.bogus=1"],
     ["controller.estimator.kalman.bogus", "ignored_modes"]),
    (["run", "known-surface", "--set", "controller.position.bogus=1"], ["controller.position.bogus", "inverse"]),
    (["run", "known-surface", "--set", "controller.impedance.known_gains.bogus=1"],
     ["controller.impedance.known_gains.bogus", "press"]),
    (["run", "line-fast", "--calibrate-wall"], ["controller.calibrate_wall", "line task"]),
    (["run", "unknown-surface", "--calibrate-wall"], ["controller.calibrate_wall", "unknown-surface"]),
    (["run", "known-surface", "--calibrate-wall", "--set", "controller.impedance.friction_estimate=0.2"],
     ["controller.impedance.friction_estimate", "calibrate_wall"]),
    (["study", "paper", "--dry-run", "--set", "controller.gainz=lqr"], ["controller.gainz", "lqr"]),
    (["study", "paper", "--dry-run", "--set", "scenario.bogus=1"], ["scenario.bogus"]),
    (["study", "paper", "--dry-run", "--set", "plant.bogus=1"], ["plant.bogus", "step_size"]),
    (["run", "known-surface", "--set", "plant.tool_axial_friction=1"], ["plant.tool_axial_friction", "true or false"]),
    (["study", "paper", "--dry-run", "--set", "controller=nosuch"], ["controller", "nosuch"]),
    (["study", "paper", "--out", "garbage"], ["results.csv", "study runner"]),
    (["study", "speed", "--out", "other"], ["other", "'paper'"]),
]


def _cli_in_process(argv, cwd: Path, monkeypatch, capsys) -> tuple[int, str, float]:
    """The command line's ``main`` in this process (no interpreter start-up): exit code, stderr, seconds."""
    from lambda_exu.cli import main

    monkeypatch.chdir(cwd)
    capsys.readouterr()
    start = time.perf_counter()
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own exit
        code = exc.code
    elapsed = time.perf_counter() - start
    return code, capsys.readouterr().err, elapsed


@pytest.mark.parametrize("argv, words", ROWS, ids=[" ".join(r[0]) for r in ROWS])
def test_bad_input_is_refused_before_any_work(work, argv, words, monkeypatch, capsys):
    before = _files(work)
    code, err, elapsed = _cli_in_process(argv, work, monkeypatch, capsys)
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert _files(work) == before, "a refused input wrote files"
    assert elapsed < QUICK_S


@pytest.mark.slow
@pytest.mark.parametrize("argv, words", ROWS[:3] + ROWS[-3:], ids=[" ".join(r[0]) for r in ROWS[:3] + ROWS[-3:]])
def test_bad_input_is_refused_by_the_installed_command(work, argv, words):
    # the same refusals as a real process: exit code 2 and one line on stderr
    before = _files(work)
    proc, elapsed = _cli(argv, work, work / "cache")
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert _files(work) == before, "a refused input wrote files"
    assert elapsed < QUICK_S


def test_an_unwritable_cache_is_warned_about_once_and_the_command_goes_on(work):
    proc, _ = _cli(["plant-eig", "--n", "2", "--json"], work, work / "afile")  # the cache "directory" is a file
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["dof"] == 11
    warnings = [line for line in proc.stderr.splitlines() if "cache" in line]
    assert len(warnings) == 1 and "afile" in warnings[0] and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_a_failed_run_keeps_its_cause_its_time_and_its_partial_series(work):
    (work / "ts.toml").write_text("sample_time = 0.02\n")
    out = work / "failed"
    proc, _ = _cli(["run", "line-slow", "--robot", "ts.toml", "--step", "0.02", "--out", str(out), "--json"], work,
                   work / "cache")
    assert proc.returncode == 1, proc.stderr
    record = json.loads(proc.stdout)
    assert record["status"] == "failed" and record["error"].count("simulation failed") == 1
    with (out / "results.csv").open() as fh:
        row = next(csv.DictReader(fh))
    assert row["status"] == "failed" and row["series_file"], row
    failed_at = float(row["failed_at_s"])
    assert 0 < failed_at < 2.0 and record["sim_s"] == pytest.approx(failed_at)  # not the planned end (2.4 s)
    import numpy as np

    with np.load(out / row["series_file"]) as data:
        t = data["t"]
        assert t.size > 10 and t[-1] <= float(row["failed_at_s"]) + 1e-9


def test_an_ok_run_without_its_series_is_run_again(tmp_path):
    sys.path.insert(0, str(TESTS))
    try:
        from studies.config import ScenarioConfig, StudyConfig
        from studies.runner import run_study

        study = StudyConfig("t", ScenarioConfig("poly"), grid={"scenario.x": [1.0, 2.0]})
        first = run_study(study, "study_functions:polynomial", tmp_path, backend="serial", progress=False)
        (tmp_path / first["series_file"][0]).unlink()
        again = run_study(study, "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    finally:
        sys.path.remove(str(TESTS))
    assert again.attrs["counts"]["skipped"] == 1 and (tmp_path / first["series_file"][0]).is_file()


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _children(pid: int) -> list[tuple[int, str]]:
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int(p.joinpath("stat").read_text().rsplit(")", 1)[1].split()[1])
                cmd = p.joinpath("cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                found.append((int(p.name), cmd))
    return found


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_process_workers_and_the_resource_tracker_end_when_the_study_is_killed(tmp_path):
    calls = tmp_path / "calls"
    script = (
        "import sys; sys.path.insert(0, sys.argv[1])\n"
        "from studies.config import ScenarioConfig, StudyConfig\n"
        "from studies.runner import run_study\n"
        "study = StudyConfig('k', ScenarioConfig('poly', scenario_options={'calls_dir': sys.argv[2], "
        "'delay': 60.0}), grid={'scenario.x': [1.0, 2.0, 3.0, 4.0]})\n"
        "run_study(study, 'study_functions:counting', sys.argv[3], backend='process', workers=2, progress=False)\n")
    parent = subprocess.Popen([sys.executable, "-c", script, str(TESTS), str(calls), str(tmp_path / "out")],
                              cwd=TESTS.parent)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(list(calls.glob("*"))) < 2:
            time.sleep(0.2)
        workers = {int(p.name.split("-")[1]) for p in calls.glob("*")}
        assert len(workers) == 2
        helpers = {pid for pid, _ in _children(parent.pid)} - workers  # e.g. the resource tracker
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(pid) for pid in workers | helpers):
            time.sleep(0.1)
        left = [pid for pid in workers | helpers if _alive(pid)]
        assert not left, f"still running after the study was killed: {left}"
    finally:
        if parent.poll() is None:
            parent.kill()
