"""Tool and wall as springs in series: against the series-spring formulas by hand."""

import math

import numpy as np
import pytest

from fem_data.parameters import Tool, Wall
from lambda_exu.contact import contact_force, tool_force_from_compression

TOOL = Tool()  # k = 100 N/m, l0 = 0.05 m, stroke 0.03 m


def _wall_above(y=0.9, **kw):
    return Wall(point=(0.0, y), normal=(0.0, -1.0), **kw)


def test_apart_gives_no_force():
    s = contact_force(TOOL, _wall_above(), E=np.array([0.5, 0.8]), E_dot=np.zeros(2), d=np.array([0.0, 1.0]))
    assert not s.in_contact and s.sensor_force == 0.0 and np.all(s.force == 0.0)
    assert s.overlap == pytest.approx(0.05 - 0.1)


def test_no_environment():
    s = contact_force(TOOL, None, E=np.zeros(2), E_dot=np.zeros(2), d=np.array([1.0, 0.0]))
    assert not s.in_contact and np.all(s.force == 0.0)


@pytest.mark.parametrize("k_wall", [1e3, 1e5, 1e7])
def test_static_press_is_series_springs(k_wall):
    wall = _wall_above(stiffness=k_wall, friction=0.0)
    gap = 0.04  # E 4 cm below the wall: overlap 1 cm
    s = contact_force(TOOL, wall, E=np.array([0.5, 0.9 - gap]), E_dot=np.zeros(2), d=np.array([0.0, 1.0]))
    delta = TOOL.free_length - gap
    k_series = 1.0 / (1.0 / TOOL.stiffness + 1.0 / k_wall)
    assert s.in_contact
    assert s.normal_force == pytest.approx(k_series * delta, rel=1e-9)
    # the force sensor measures k times the spring compression
    assert s.sensor_force == pytest.approx(TOOL.stiffness * s.compression, rel=1e-12)
    assert s.compression + s.normal_force / k_wall == pytest.approx(delta, rel=1e-12)
    np.testing.assert_allclose(s.force, [0.0, -s.normal_force], atol=1e-14)
    assert s.moment == pytest.approx(0.0, abs=1e-14)
    assert not s.stop_engaged


def test_safety_stop_engages_beyond_stroke():
    wall = _wall_above(stiffness=1e9, friction=0.0)
    gap = 0.015  # overlap 3.5 cm > stroke 3 cm
    s = contact_force(TOOL, wall, E=np.array([0.5, 0.9 - gap]), E_dot=np.zeros(2), d=np.array([0.0, 1.0]))
    assert s.stop_engaged
    assert s.sensor_force == pytest.approx(TOOL.stiffness * TOOL.stroke)
    expected = tool_force_from_compression(TOOL, s.compression)
    assert s.normal_force == pytest.approx(expected, rel=1e-6)
    assert s.normal_force > 10 * TOOL.stiffness * TOOL.stroke  # the stop is stiff


def test_tilted_tool_balances_along_its_axis():
    wall = _wall_above(stiffness=1e5, friction=0.0)
    a = math.radians(20.0)
    d = np.array([math.sin(a), math.cos(a)])
    E = np.array([0.5, 0.9 - 0.04])
    s = contact_force(TOOL, wall, E=E, E_dot=np.zeros(2), d=d)
    # axial equilibrium of the massless tip: k c = F_n cos(a)
    assert TOOL.stiffness * s.compression == pytest.approx(s.normal_force * math.cos(a), rel=1e-12)
    # the tip lies on the wall's penetrated surface: its depth times k_w is F_n
    depth = s.tip[1] - 0.9  # inside the wall is y > 0.9
    assert wall.stiffness * depth == pytest.approx(s.normal_force, rel=1e-9)


def test_friction_opposes_sliding_and_is_bounded():
    wall = _wall_above(stiffness=1e5, friction=0.1)
    E = np.array([0.5, 0.86])
    for v in (0.3, -0.3):
        s = contact_force(TOOL, wall, E=E, E_dot=np.array([v, 0.0]), d=np.array([0.0, 1.0]))
        assert s.friction_force * (s.tangent @ np.array([v, 0.0])) < 0
        assert abs(s.friction_force) <= 0.1 * s.normal_force * (1 + 1e-12)
        assert abs(s.friction_force) == pytest.approx(0.1 * s.normal_force, rel=1e-6)


def test_wall_damping_never_pulls():
    wall = _wall_above(stiffness=1e5, damping=1e6, friction=0.0)
    s = contact_force(TOOL, wall, E=np.array([0.5, 0.86]), E_dot=np.array([0.0, -10.0]), d=np.array([0.0, 1.0]))
    assert s.normal_force >= 0.0
