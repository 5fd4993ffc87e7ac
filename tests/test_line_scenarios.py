"""Line scenarios on the 11-DOF plant (paper Fig. 7) and the ``run`` command."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from studies.config import ScenarioConfig
from studies.line import LINE_SCENARIOS, LineScenario, run_line
from studies.scenarios import get

pytestmark = pytest.mark.slow  # simulations of the scenarios on the plant


@pytest.fixture(scope="module")
def slow_flexible():
    return run_line(LINE_SCENARIOS["line-slow"], "flexible")


def test_line_slow_flexible_meets_the_papers_nrmse(slow_flexible):
    oc = slow_flexible
    assert oc.info["status"] == "ok"
    # paper (Fig. 7): flexible-model controller NRMSE < 1 %
    assert oc.metrics["nrmse"] < 0.01
    # the metrics are those of the recorded ground truth
    err = np.linalg.norm(oc.result["E"] - oc.result["x_desired"], axis=1)
    assert oc.metrics["rms_m"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-12)
    assert oc.metrics["nrmse"] == pytest.approx(oc.metrics["rms_m"] / 0.20, rel=1e-12)
    # the desired path is the commanded line: 0.20 m, rest to rest
    xd = oc.result["x_desired"]
    assert np.linalg.norm(xd[-1] - xd[0]) == pytest.approx(0.20, rel=1e-9)
    # the end-effector really went there
    assert np.linalg.norm(oc.result["E"][-1] - xd[-1]) < 2e-3


def test_registered_scenario_runs_from_a_config():
    cfg = ScenarioConfig(scenario="line-fast", controller="rigid", scenario_options={"duration": 1.0, "hold": 0.2})
    row = get("line-fast")(cfg)
    assert row["status"] == "ok" and 0 < row["nrmse"] < 1
    assert row["t"][-1] == pytest.approx(0.1 + 1.0 + 0.2, abs=1e-9)  # rest (pre-actuation), motion, hold


def test_bad_scenario_option_is_refused():
    from fem_data.errors import ParameterError

    with pytest.raises(ParameterError, match="scenario.length"):
        LineScenario("x", length=-0.1)
    cfg = ScenarioConfig(scenario="line-slow", controller="rigid", scenario_options={"speed": 3.0})
    with pytest.raises(ParameterError, match="scenario.speed"):
        get("line-slow")(cfg)


def test_run_command_json(tmp_path):
    out = subprocess.run([sys.executable, "-m", "lambda_exu", "run", "line-fast", "--controller", "rigid",
                          "--duration", "1.0", "--json", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    for key in ("scenario", "controller", "rms_m", "max_m", "osc_m", "nrmse", "wall_s", "sim_s"):
        assert key in data
    assert data["scenario"] == "line-fast" and data["controller"] == "rigid"
    assert (tmp_path / "timeseries.npz").stat().st_size > 0
    assert (tmp_path / "line-fast_rigid.png").stat().st_size > 0
