"""Trajectories: C3 blend, joint-space mapping, feasibility refusals."""

from __future__ import annotations

import numpy as np
import pytest

from control.models import rigid_model
from control.trajectory import (
    LineTrajectory,
    TrajectoryError,
    blend7,
    check_feasibility,
    joint_trajectory,
    line_trajectory,
)
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose

ROBOT = default_robot()
E0 = rigid_pose(ROBOT, *ROBOT.s_nominal).E


def test_blend_boundary_values_and_derivatives():
    s0, s1, s2, s3 = blend7(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s0, [0, 1])
    np.testing.assert_allclose(np.c_[s1, s2, s3], 0, atol=1e-12)
    tau = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    for k, (lo, hi) in enumerate([(0, 1), (1, 2), (2, 3)]):
        fd = (blend7(tau + h)[lo] - blend7(tau - h)[lo]) / (2 * h)
        np.testing.assert_allclose(fd, blend7(tau)[hi], atol=1e-6 * 10**k)
    assert blend7(0.5)[1] == pytest.approx(35 / 16)


def test_line_is_c3_and_derivatives_consistent():
    traj = LineTrajectory(E0, E0 + [0.2, -0.05], 0.4, t_start=0.1)
    eps = 1e-11
    for tb in (traj.t_start, traj.t_end):  # continuity of x, v, a, jerk across both ends
        for f in (lambda t: traj.sample(t)[0], lambda t: traj.sample(t)[1], lambda t: traj.sample(t)[2], traj.jerk):
            np.testing.assert_allclose(f(tb - eps), f(tb + eps), atol=1e-6)
    np.testing.assert_allclose(traj.sample(0.0)[0], E0)
    np.testing.assert_allclose(traj.sample(1.0)[0], E0 + [0.2, -0.05])
    t = np.linspace(0.12, 0.48, 37)
    h = 1e-6
    x, v, a = traj.sample(t)
    np.testing.assert_allclose((traj.sample(t + h)[0] - traj.sample(t - h)[0]) / (2 * h), v, atol=1e-7)
    np.testing.assert_allclose((traj.sample(t + h)[1] - traj.sample(t - h)[1]) / (2 * h), a, atol=1e-5)
    np.testing.assert_allclose((traj.sample(t + h)[2] - traj.sample(t - h)[2]) / (2 * h), traj.jerk(t), atol=1e-3)
    # on the straight segment
    d = (x - E0) / np.linalg.norm([0.2, -0.05])
    assert np.abs(d[:, 0] * -0.05 - d[:, 1] * 0.2).max() < 1e-15
    assert traj.path_length == pytest.approx(np.hypot(0.2, 0.05))
    assert np.max(np.linalg.norm(v, axis=1)) == pytest.approx(traj.peak_speed, rel=1e-3)


def test_joint_trajectory_consistent_with_kinematics_and_dynamics():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 2.0)
    jt = joint_trajectory(ROBOT, traj, 401)
    for j in (0, 100, 250, 400):
        np.testing.assert_allclose(rigid_pose(ROBOT, *jt.s[j]).E, jt.x[j], atol=1e-12)
    dt = jt.t[1] - jt.t[0]
    np.testing.assert_allclose(np.gradient(jt.s, dt, axis=0)[1:-1], jt.s_dot[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(jt.s_dot, dt, axis=0)[1:-1], jt.s_ddot[1:-1], atol=2e-3)
    model = rigid_model(ROBOT)
    j = 150
    np.testing.assert_allclose(model.q_i_ddot(jt.s[j], jt.s_dot[j], jt.u[j]), jt.s_ddot[j], atol=1e-10)
    # at rest at the ends: only zero force needed
    np.testing.assert_allclose(jt.u[[0, -1]], 0.0, atol=1e-9)


def test_infeasible_requests_are_refused_with_named_limits():
    with pytest.raises(TrajectoryError) as err:  # leaves the workspace (E_y >= L b / a)
        line_trajectory(ROBOT, E0, E0 + [0.0, 0.2], 1.0)
    assert err.value.name == "E" and err.value.t is not None
    with pytest.raises(TrajectoryError) as err:  # carriage 1 off the rail
        line_trajectory(ROBOT, E0, E0 + [-0.25, -0.2], 1.0)
    assert err.value.name == "s1"
    with pytest.raises(TrajectoryError) as err:  # too fast
        line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.2)
    assert err.value.name.endswith("speed_limit")
    assert err.value.value > ROBOT.slider1.speed_limit
    weak = ROBOT.replace(slider1={"force_limit": 20.0}, slider2={"force_limit": 20.0})
    line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4)  # feasible on the default robot (about 38 N)
    with pytest.raises(TrajectoryError) as err:
        line_trajectory(weak, E0, E0 + [0.2, 0.0], 0.4)
    assert err.value.name.endswith("force_limit") and err.value.value > 20.0
    assert "20 N" in str(err.value)
    assert isinstance(err.value, ParameterError)
    with pytest.raises(TrajectoryError):
        LineTrajectory(E0, E0, 0.0)


def test_check_returns_joint_trajectory_within_limits():
    traj = LineTrajectory(E0, E0 + [0.2, 0.0], 0.4)
    jt = check_feasibility(ROBOT, traj)
    assert np.abs(jt.s_dot).max() <= ROBOT.slider1.speed_limit
    assert np.abs(jt.u).max() <= ROBOT.slider1.force_limit
