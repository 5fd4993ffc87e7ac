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


def _sliding_tilted(mu, angle_deg, v, axial_friction, damping=0.0, rate=0.0):
    a = math.radians(angle_deg)
    d = np.array([math.sin(a), math.cos(a)])  # the tool tilted by a from the wall's inward normal (0, 1)
    E = np.array([0.3, 0.9 - 0.9 * TOOL.free_length * math.cos(a)])  # unloaded tip 10 % of l0 inside the wall
    return d, contact_force(TOOL, _wall_above(friction=mu, damping=damping), E=E, E_dot=np.array([v, 0.0]), d=d,
                            d_dot=rate * np.array([d[1], -d[0]]), axial_friction=axial_friction)


@pytest.mark.parametrize("mu", [0.1, 0.3])
@pytest.mark.parametrize("angle_deg", [20.0, 43.0, 60.0])
@pytest.mark.parametrize("v", [0.05, -0.05])
def test_axial_friction_balances_the_massless_tip_along_the_tool(mu, angle_deg, v):
    """With ``axial_friction`` the spring's force on the massless tip (``k c`` along ``d``) balances the wall's force
    (``F_n n + F_t t``) along the tool axis, friction included; the default law misses exactly the friction's
    axial share ``F_t (t . d)`` (docs/decisions/112-tool-axial-balance.md)."""
    d, s = _sliding_tilted(mu, angle_deg, v, True)
    assert s.in_contact and not s.stop_engaged
    assert s.sensor_force + float(s.force @ d) == pytest.approx(0.0, abs=1e-12)
    assert abs(s.friction_force) == pytest.approx(mu * s.normal_force, rel=1e-9)  # sliding: tanh = ±1
    assert np.sign(s.friction_force) == -np.sign(v)
    d, base = _sliding_tilted(mu, angle_deg, v, False)
    assert base.sensor_force + float(base.force @ d) == pytest.approx(
        base.friction_force * float(base.tangent @ d), rel=1e-9)
    assert abs(base.friction_force * float(base.tangent @ d)) > 0.01 * base.sensor_force


@pytest.mark.parametrize("v, rate, damping", [(0.05, 0.0, 0.0), (-0.02, 0.3, 50.0), (0.0, 0.0, 50.0)])
def test_axial_friction_without_friction_is_the_default_law(v, rate, damping):
    _, ref = _sliding_tilted(0.0, 43.0, v, False, damping, rate)
    _, s = _sliding_tilted(0.0, 43.0, v, True, damping, rate)
    assert s.in_contact
    assert (s.sensor_force, s.normal_force, s.moment) == (ref.sensor_force, ref.normal_force, ref.moment)
    assert np.array_equal(s.force, ref.force) and np.array_equal(s.tip, ref.tip)
