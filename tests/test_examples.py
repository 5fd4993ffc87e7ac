"""The examples run as a user would run them, and give numbers that an independent truth bounds."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fem_data.parameters import default_robot
from lambda_exu.kinematics import carriages_for_tip
from studies.runner import read_results

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "custom_controller.py"
REF = "examples/custom_controller.py:make"  # relative to the repository, as a user types it there


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lambda_exu", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.slow
def test_custom_controller_example(tmp_path):
    out = tmp_path / "out"
    script = subprocess.run([sys.executable, str(EXAMPLE), "--quick", "--out", str(out)], cwd=tmp_path,
                            capture_output=True, text=True, check=True)
    assert "joint PD (this file)" in script.stdout and (out / "custom_controller.png").stat().st_size > 0
    table = read_results(out)
    rows = {row["controller"]: row for row in table.to_dict("records")}
    pd_row, rigid, flexible = rows[f"{EXAMPLE}:make"], rows["rigid"], rows["flexible"]
    assert {pd_row["status"], rigid["status"], flexible["status"]} == {"ok"}
    # a PD that knows nothing of the links' flexibility: far worse than the flexible-model controller; its
    # soft gains excite the long link less than the rigid-model controller does
    assert flexible["nrmse"] < 0.01 < 0.1 < pd_row["nrmse"] < rigid["nrmse"]
    # independent truth: a joint PD makes the ground-truth carriages follow the rigid inverse kinematics of the
    # line; within 15 % of the carriages' stroke (a controller that does nothing misses by the whole stroke,
    # 0.16 m; a wrong sign diverges)
    with np.load(out / pd_row["series_file"]) as z:
        s, x_d = z["s"], z["x_desired"]
    s_d = np.array([carriages_for_tip(default_robot(), x) for x in x_d])
    stroke = np.max(np.abs(s_d - s_d[0]))
    assert stroke > 0.1 and np.max(np.abs(s - s_d)) < 0.15 * stroke

    # the same file works from the command line with no edit anywhere else ...
    run = _cli("run", "line-fast", "--controller", REF, "--json", cwd=REPO)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["controller"] == REF and data["status"] == "ok" and 0.1 < data["nrmse"] < rigid["nrmse"]
    # ... and in a study TOML: the same run as the script's (one run path), to the last digit
    toml = tmp_path / "pd.toml"
    toml.write_text(f'name = "pd"\n[base]\nscenario = "line-fast"\ncontroller = "{REF}"\n'
                    "[base.scenario_options]\nhold = 0.3\n")
    study = _cli("study", str(toml), "--out", str(tmp_path / "study"), "--backend", "serial", "--no-progress",
                 cwd=REPO)
    assert study.returncode == 0, study.stderr
    row = read_results(tmp_path / "study").iloc[0]
    assert row["controller"] == REF and row["nrmse"] == pytest.approx(pd_row["nrmse"], rel=1e-12)
    # a task it cannot do is refused, naming task.kind: a user error
    refused = _cli("run", "known-surface", "--controller", REF, cwd=REPO)
    assert refused.returncode == 2 and "task.kind" in refused.stderr
