"""The known surface's contact geometry (fifth session): the tool's lever on the link's end
(``control.laws.tool_lever_force_floats``, decision 018) against the virtual work of a force on the tool's tip, and
the set point's anchor at the estimated contact point (``KnownSurfaceSetpoints.tip_anchor``, decision 503) against
the tool's length along its axis to a tip that lags on the wall, and its rate against a central difference."""

from __future__ import annotations

from collections import deque
from types import SimpleNamespace

import numpy as np
import pytest

from control.force_laws import tool_angle_beta
from control.laws import tool_lever_force_floats
from control.models import controller_model
from fem_data.parameters import default_robot


@pytest.mark.parametrize("kind", ["flexible", "rigid"])
def test_tool_lever_force_is_the_virtual_work_of_the_tip_force_about_E(kind):
    # a force F on the tip E + l d(beta(q)) (d = (sin beta, cos beta), beta of eq. 12 from the model's alpha1 and
    # q_e) does the work (l d) . F beyond E's: its gradient in q_i is the lever's generalized force
    robot = default_robot()
    model = controller_model(robot, kind)
    n = model.n_i
    r = float(model.inertia.mode.tip_slope) if model.flexible else 0.0
    q = model.initial_state(robot.s_nominal, 2e-3 if model.flexible else 0.0)
    lever, force = 0.04, np.array([0.3, -1.4])  # friction along the wall and the normal force, N

    def work(qq):
        alpha1 = float(model.evaluate(qq, np.zeros(n)).q[n])
        beta = tool_angle_beta(alpha1, float(qq[2]) if model.flexible else 0.0, r)
        return lever * (np.sin(beta) * force[0] + np.cos(beta) * force[1])

    h = 1e-6
    expected = [(work(q + h * e) - work(q - h * e)) / (2 * h) for e in np.eye(n)]
    terms = model.evaluate(q, np.zeros(n))
    ix = model._index["J_c"][0] + n * n  # the row of alpha1 in J_c
    jc = list(terms.flat_list[ix:ix + n]) + [0.0] * (3 - n)
    alpha1 = float(terms.q[n])
    beta = tool_angle_beta(alpha1, float(q[2]) if model.flexible else 0.0, r)
    got = tool_lever_force_floats(tuple(jc), r, lever, np.sin(beta), np.cos(beta), *force.tolist())
    assert max(abs(v) for v in expected) > 1e-3  # the lever matters: N of generalized force
    np.testing.assert_allclose(got[:n], expected, rtol=1e-6, atol=1e-9)
    if not model.flexible:
        assert got[2] == 0.0


def _known_setpoints(**options):
    from control.impedance import ImpedanceController, ImpedanceOptions, KnownSurfacePath, SpeedProfile

    robot = default_robot()
    model = controller_model(robot, "flexible")
    # a wall along +x, the tool 43 deg off its normal (as the scenarios' nominal pose)
    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.0], SpeedProfile(0.3, 0.2, 0.5))
    return ImpedanceController(model, 1.0, known_path=path, options=ImpedanceOptions(**options)).setpoints


def test_tip_anchor_puts_the_press_depth_at_the_estimated_contact_point():
    # eq. (15) E_d = x_c - (l0 - delta) d assumes the tip at the planned x_c; with the tip lagging by e along the
    # wall the anchored set point keeps the length l0 - delta along the tool axis from E_d to the tip where it is
    sp = _known_setpoints()
    l0, g = sp.l0, sp.path.tangent
    beta = 0.75
    d = np.array([np.sin(beta), np.cos(beta)])
    t, delta, offset = 1.0, 0.011, 0.4e-3
    x_c = sp.path.sample(t)[0]
    for lag in (-2e-3, 0.0, 3e-3, 6e-3):
        tip = x_c + offset * g - lag * g  # on the wall, behind the planned point (with the path integral) by lag
        state = SimpleNamespace(tips=deque([tip]), beta_rate=0.0)
        s, _ = sp.tip_anchor(state, t, 1.0, d, np.zeros(2), np.zeros(2), offset)
        E_d = x_c + offset * g - (l0 - delta) * d - s * d
        assert float((tip - E_d) @ d) == pytest.approx(l0 - delta, abs=1e-15)
        assert s == pytest.approx(lag * float(g @ d), abs=1e-15)  # t.d = sin(beta) = 0.68 here


def test_tip_anchor_rate_is_the_rate_of_its_shift_along_a_motion_of_the_tip():
    # the tip E + l d(beta) moves with E_dot and the tool's rotation beta_dot; the plan moves with v_c and the path
    # integral with offset_rate: the shift's rate against a central difference of the shift (d held, as documented)
    sp = _known_setpoints()
    beta, beta_dot, f = 0.75, -0.4, 1.2
    lever = sp.l0 - f / sp.k
    d = np.array([np.sin(beta), np.cos(beta)])
    E_dot = np.array([0.12, -0.03])
    v_tip = E_dot + lever * beta_dot * np.array([np.cos(beta), -np.sin(beta)])
    t, offset, offset_rate = 1.0, 0.4e-3, 2e-3
    tip0 = sp.path.sample(t)[0] + np.array([-3e-3, 0.0])
    v_c = sp.path.sample(t)[1]

    def shift(h):
        state = SimpleNamespace(tips=deque([tip0 + h * v_tip]), beta_rate=beta_dot)
        return sp.tip_anchor(state, t + h, f, d, E_dot, v_c, offset + h * offset_rate, offset_rate)

    h = 1e-6
    expected = (shift(h)[0] - shift(-h)[0]) / (2 * h)
    rate = shift(0.0)[1]
    assert abs(expected) > 0.01  # cm/s of set point
    assert rate == pytest.approx(expected, rel=1e-5)
