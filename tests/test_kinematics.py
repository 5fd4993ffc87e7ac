"""Rigid-link kinematics: independent construction, IK∘FK, errors, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.cli import main
from lambda_exu.kinematics import carriages_for_tip, in_working_mode, rigid_pose

ROBOT = default_robot()
a, b, L = ROBOT.joint_c.position_on_long, ROBOT.short_link.length, ROBOT.long_link.length


def test_nominal_pose_against_law_of_cosines():
    s1, s2 = ROBOT.s_nominal
    p = rigid_pose(ROBOT, s1, s2)
    d = s2 - s1
    # angle at A of triangle A-B-C by the law of cosines (independent of the circle intersection)
    alpha1 = math.acos((a * a + d * d - b * b) / (2 * a * d))
    # angle at B, measured from +x: pi - interior angle at B
    alpha2 = math.pi - math.acos((b * b + d * d - a * a) / (2 * b * d))
    assert p.alpha1 == pytest.approx(alpha1, abs=1e-13)
    assert p.alpha2 == pytest.approx(alpha2, abs=1e-13)
    assert np.linalg.norm(p.C - p.A) == pytest.approx(a, abs=1e-13)
    assert np.linalg.norm(p.C - p.B) == pytest.approx(b, abs=1e-13)
    assert p.C[1] > 0
    # E is on the line A->C, at L from A
    assert np.linalg.norm(p.E - p.A) == pytest.approx(L, abs=1e-13)
    u, w = p.C - p.A, p.E - p.A
    assert abs(u[0] * w[1] - u[1] * w[0]) < 1e-14
    assert in_working_mode(p)


@pytest.mark.parametrize("E", [(0.78, 0.50), (0.8, 0.2), (1.0, 0.45), (0.75, 0.05), (0.5, 0.58)])
def test_ik_then_fk_is_identity(E):
    s1, s2 = carriages_for_tip(ROBOT, E)
    p = rigid_pose(ROBOT, s1, s2)
    np.testing.assert_allclose(p.E, E, atol=1e-12)
    assert in_working_mode(p)


def test_fk_then_ik_is_identity_on_working_mode():
    rng = np.random.default_rng(1)
    n = 0
    for _ in range(200):
        s1 = rng.uniform(0.0, 0.8)
        s2 = s1 + rng.uniform(0.06, 0.64)
        if s2 > 1.2:
            continue
        p = rigid_pose(ROBOT, s1, s2)
        if not in_working_mode(p):
            continue
        n += 1
        np.testing.assert_allclose(carriages_for_tip(ROBOT, p.E), (s1, s2), atol=1e-10)
    assert n > 50


@pytest.mark.parametrize("s1, s2", [(0.3, 0.3 + a + b + 0.01), (0.3, 0.3 + abs(a - b) - 0.01), (0.5, 0.4)])
def test_unreachable_pairs_raise_naming_limit(s1, s2):
    with pytest.raises(ParameterError) as err:
        rigid_pose(ROBOT, s1, s2)
    assert err.value.name == "(s1, s2)"
    assert "a + b" in err.value.limit


def test_rail_limit_raises():
    with pytest.raises(ParameterError) as err:
        rigid_pose(ROBOT, -0.1, 0.3)
    assert err.value.name == "s1"


@pytest.mark.parametrize("E", [(0.7, 0.61), (0.7, -0.01), (0.7, 0.0), (-0.5, 0.3), (1.6, 0.3)])
def test_ik_unreachable_points(E):
    with pytest.raises(ParameterError):
        carriages_for_tip(ROBOT, E)


def test_cli_json(capsys):
    assert main(["kinematics", "--s1", "0.3", "--s2", "0.7", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    p = rigid_pose(ROBOT, 0.3, 0.7)
    np.testing.assert_allclose(out["E"], p.E)
    np.testing.assert_allclose(out["C"], p.C)
    assert out["alpha1"] == pytest.approx(p.alpha1)
    assert set(out) >= {"A", "B", "C", "E", "alpha1", "alpha2"}


def test_cli_unreachable_exit_code(capsys):
    assert main(["kinematics", "--s1", "0.3", "--s2", "1.1", "--json"]) == 2
    assert "s2 - s1" in capsys.readouterr().err
