"""The tool's lever on the link's end (decision 018, fifth session): ``control.laws.tool_lever_force_floats``
against the virtual work of a force on the tool's tip, by central differences of the model's kinematics."""

from __future__ import annotations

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
