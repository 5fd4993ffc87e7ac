"""The MPI backend: ``mpiexec -n 3 python -m mpi4py.futures`` (rank 0 + 2 workers) gives the serial rows."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from studies.config import ScenarioConfig, StudyConfig
from studies.runner import read_results, run_study

pytestmark = [pytest.mark.mpi, pytest.mark.slow]

HERE = Path(__file__).resolve().parent

# the worker ranks import the main script too (like multiprocessing's spawn): the guard is needed
SCRIPT = """
import json, os, sys
from studies.config import StudyConfig
from studies.runner import run_study

if __name__ == "__main__":
    study = StudyConfig.from_dict(json.load(open(sys.argv[1])))
    table = run_study(study, "study_functions:counting", sys.argv[2], backend="mpi", progress=False)
    print(json.dumps({"root_pid": os.getpid(), "counts": table.attrs["counts"]}))
"""


def _mpiexec() -> str | None:
    local = Path(sys.executable).parent / "mpiexec"
    return str(local) if local.exists() else shutil.which("mpiexec")


def _skip_reason() -> str | None:
    if importlib.util.find_spec("mpi4py") is None:
        return "mpi4py is not installed (pip install 'lambda-exu[mpi]' mpich)"
    if _mpiexec() is None:
        return "no mpiexec found (pip install mpich, or an MPI library of the system)"
    probe = subprocess.run([sys.executable, "-c", "from mpi4py import MPI; print(MPI.Get_library_version())"],
                           capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        return f"mpi4py cannot load an MPI library: {probe.stderr.strip().splitlines()[-1:]}"
    return None


def test_mpi_backend_rows_equal_serial(tmp_path):
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    calls = tmp_path / "calls"
    base = ScenarioConfig("poly", scenario_options={"calls_dir": str(calls), "delay": 0.05})
    study = StudyConfig("mpi", base, grid={"scenario.x": [0, 1, 2, 3], "controller": ["rigid", "flexible"]}, seed=9)
    (tmp_path / "study.json").write_text(json.dumps(study.to_dict()))
    (tmp_path / "run_mpi.py").write_text(SCRIPT)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    cmd = [_mpiexec(), "-n", "3", sys.executable, "-m", "mpi4py.futures", str(tmp_path / "run_mpi.py"),
           str(tmp_path / "study.json"), str(tmp_path / "mpi")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["counts"] == {"total": 8, "ok": 8, "failed": 0, "skipped": 0}
    # the runs ran on the worker ranks, not on rank 0
    pids = {name.split("-")[1] for name in os.listdir(calls)}
    assert len(pids) >= 1 and str(report["root_pid"]) not in pids and len(os.listdir(calls)) == 8

    serial = run_study(study, "study_functions:polynomial", tmp_path / "serial", backend="serial", progress=False)
    mpi = read_results(tmp_path / "mpi")
    mpi = mpi.sort_values("index").reset_index(drop=True)
    pd.testing.assert_frame_equal(mpi.drop(columns="wall_time_s"), serial.drop(columns="wall_time_s"))


def test_mpi_command_line_as_documented(tmp_path):
    """``mpiexec -n 3 python -m mpi4py.futures -m lambda_exu study FILE --backend mpi`` (the README's recipe)."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    path = tmp_path / "tiny.toml"
    path.write_text('seed = 4\n[base]\nscenario = "poly"\n[grid]\n"scenario.x" = [0, 1, 2]\n'
                    'controller = ["rigid", "flexible"]\n')
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    cmd = [_mpiexec(), "-n", "3", sys.executable, "-m", "mpi4py.futures", "-m", "lambda_exu", "study", str(path),
           "--out", str(tmp_path / "mpi"), "--backend", "mpi", "--run-function", "study_functions:polynomial",
           "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["counts"] == {"total": 6, "ok": 6, "failed": 0, "skipped": 0}
    study = StudyConfig.from_toml(path)
    serial = run_study(study, "study_functions:polynomial", tmp_path / "serial", backend="serial", progress=False)
    mpi = read_results(report["csv"]).sort_values("index").reset_index(drop=True)
    pd.testing.assert_frame_equal(mpi.drop(columns="wall_time_s"), serial.drop(columns="wall_time_s"))
