"""The line's feasibility includes the flexible controller's drive-force need (control.trajectory.drive_need).

Truths: on a slow line the link hardly deflects, so the flexible feed-forward's drive forces equal the rigid
model's inverse dynamics (an independent computation: rigid inverse kinematics and eq. 5, no elastic table);
on the fast line they differ by the elastic motion but stay of its size. The refused line's shortest feasible
duration is re-checked: feasible at it, infeasible 10 % below it. The closed loop on the plant needs no more
than the planned need on the nominal line-fast (the margin covers the feedback).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from control.trajectory import (
    DRIVE_FRACTION,
    FEEDBACK_MARGIN,
    LineTrajectory,
    TrajectoryError,
    check_drive_need,
    drive_need,
    feedforward_drive_forces,
    joint_trajectory,
    plan_line,
)
from fem_data.errors import ParameterError
from fem_data.parameters import load_robot
from lambda_exu.cli import main
from studies.config import ScenarioConfig, check_run
from studies.line import LINE_SCENARIOS, plan_task

ROBOT = load_robot()
#: drives of 50 N: 80 % is 40 N, below the nominal line-fast's need of about 45 N
WEAK = ROBOT.replace(slider1={"force_limit": 50.0}, slider2={"force_limit": 50.0})


def _line(name: str, robot=ROBOT, duration: float | None = None) -> LineTrajectory:
    sc = LINE_SCENARIOS[name]
    start, end = sc.endpoints(robot)
    return LineTrajectory(start, end, sc.duration if duration is None else duration, sc.t_start)


def test_slow_line_feedforward_equals_the_rigid_inverse_dynamics():
    traj = _line("line-slow")
    t, u = feedforward_drive_forces(ROBOT, traj)
    jt = joint_trajectory(ROBOT, traj, 401)
    # the same forces over the motion (the link deflects by < 1 mm on the slow line)
    np.testing.assert_allclose(np.abs(u).max(axis=0), np.abs(jt.u).max(axis=0), rtol=0.05)
    u_rigid = np.column_stack([np.interp(t, jt.t, jt.u[:, k]) for k in range(2)])
    inside = (t > traj.t_start) & (t < traj.t_end)
    assert np.abs(u[inside] - u_rigid[inside]).max() < 0.05 * np.abs(jt.u).max()
    # at rest before the pre-actuation and after the table's tail
    np.testing.assert_allclose(u[[0, -1]], 0.0, atol=1e-6)


def test_fast_line_needs_more_than_the_slow_one_and_about_the_rigid_peak():
    slow, fast = drive_need(ROBOT, _line("line-slow")), drive_need(ROBOT, _line("line-fast"))
    assert fast.peak_need_n > 10 * slow.peak_need_n  # 0.4 s vs 2 s: accelerations 25 x
    rigid = np.abs(joint_trajectory(ROBOT, _line("line-fast")).u).max(axis=0)
    np.testing.assert_allclose(fast.feedforward_n, rigid, rtol=0.25)  # measured 36.3 vs 33.1 N (drive 2)
    assert fast.need_n == pytest.approx(np.maximum(fast.feedforward_n, fast.rigid_n) * (1 + FEEDBACK_MARGIN))
    assert fast.limit_n == pytest.approx(DRIVE_FRACTION * np.array([150.0, 150.0]))


def test_nominal_lines_are_feasible_and_not_stretched():
    for name in ("line-slow", "line-fast"):
        traj = _line(name)
        planned, need = plan_line(ROBOT, traj, stretch=True)
        assert planned is traj and need.feasible and need.ratio < 0.5
        run_as, task, _ = plan_task(LINE_SCENARIOS[name], ROBOT)
        assert run_as.duration == LINE_SCENARIOS[name].duration and task.trajectory.duration == run_as.duration


def test_refusal_names_limit_need_and_the_shortest_duration_which_holds():
    traj = _line("line-fast", WEAK)
    with pytest.raises(TrajectoryError) as err:
        check_drive_need(WEAK, traj)
    e = err.value
    assert isinstance(e, ParameterError) and re.fullmatch(r"slider[12]\.force_limit", e.name)
    text = str(e)
    assert "drive limit 50 N" in text and "80 %" in text and "40 N" in text
    assert f"needs {e.value:.4g} N" in text and e.value > 40.0
    T = float(re.search(r"shortest feasible duration ([0-9.]+) s", text).group(1))
    assert T > traj.duration
    assert drive_need(WEAK, LineTrajectory(traj.start, traj.end, T, traj.t_start)).feasible
    assert not drive_need(WEAK, LineTrajectory(traj.start, traj.end, 0.9 * T, traj.t_start)).feasible
    # stretched on request: the same line at that duration
    planned, need = plan_line(WEAK, traj, stretch=True)
    assert planned.duration == pytest.approx(T, rel=1e-3) and need.feasible
    np.testing.assert_array_equal(planned.end, traj.end)


def test_a_line_too_fast_for_the_carriages_gets_its_shortest_duration_too():
    traj = _line("line-fast", duration=0.15)  # > 2 m/s on a carriage
    with pytest.raises(TrajectoryError) as err:
        check_drive_need(ROBOT, traj)
    assert err.value.name.endswith("speed_limit") and "shortest feasible duration" in str(err.value)


def test_time_scale_option():
    sc = LINE_SCENARIOS["line-fast"]
    from dataclasses import replace

    run_as, task, _ = plan_task(replace(sc, time_scale=2.0), ROBOT)
    assert task.trajectory.duration == pytest.approx(0.8) and run_as.t_end == pytest.approx(0.1 + 0.8 + 1.0)
    run_as, task, _ = plan_task(replace(sc, time_scale="auto"), WEAK)
    assert task.trajectory.duration > sc.duration
    for bad in ("fast", -1.0, 0.0):
        with pytest.raises(ParameterError, match="scenario.time_scale"):
            check_run(ScenarioConfig("line-fast").with_value("scenario.time_scale", bad))
    # the contact scenarios take it too (decision 506), and refuse a bad one the same way
    check_run(ScenarioConfig("known-surface").with_value("scenario.time_scale", "auto"))
    for bad in ("fast", -1.0):
        with pytest.raises(ParameterError, match="scenario.time_scale"):
            check_run(ScenarioConfig("known-surface").with_value("scenario.time_scale", bad))


def test_run_refuses_before_the_run_and_stretches_with_auto(capsys):
    weak = ["--set", "robot.slider1.force_limit=50", "--set", "robot.slider2.force_limit=50"]
    assert main(["run", "line-fast", *weak, "--set", "scenario.hold=0.1"]) == 2
    err = capsys.readouterr().err
    assert "drive limit 50 N" in err and "shortest feasible duration" in err and err.count("\n") == 1


@pytest.mark.slow
def test_stretched_run_reports_its_duration_and_stays_within_the_allowed_force(capsys):
    import json

    weak = ["--set", "robot.slider1.force_limit=50", "--set", "robot.slider2.force_limit=50"]
    assert main(["run", "line-fast", *weak, "--time-scale", "auto", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["duration_s"] > 0.4 and out["time_scale"] == pytest.approx(out["duration_s"] / 0.4)
    assert out["drive_need_n"] <= out["drive_allowed_n"] == pytest.approx(40.0)
    assert out["peak_drive_force_n"] <= out["drive_need_n"] and out["saturated_samples"] == 0


@pytest.mark.slow
def test_the_margin_covers_the_nominal_closed_loop():
    from studies.scenarios import run_scenario

    out = run_scenario(ScenarioConfig("line-fast", controller="flexible"))
    assert out["duration_s"] == 0.4 and out["time_scale"] == 1.0
    assert out["drive_feedforward_n"] < out["peak_drive_force_n"] <= out["drive_need_n"]  # 36.3 < 38.9 <= 45.4
