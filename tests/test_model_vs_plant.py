"""The flexible controller's model (eq. 6, 5 DOF) against the 11-DOF plant under the same open-loop push.

Both start at rest in the nominal pose (the model's ``q_e`` from the plant's gauges at t = 0, the noise-free
strain fitted to the model's mode); the plant is driven by constant drive forces (``HoldController``), the
model's eq. (6) integrated with the same forces over 0.3 s (the carriages travel 5 cm, ``q_e`` reaches 11 mm,
the long link turns by 0.13 rad). Compared: s, q_e (the plant's by the same gauge fit), α2 (the short link's
frame angle) and the long link's tip angle (plant: frame angle + section rotation at E; model: α1 + r q_e, the
tip direction of eq. 12; the plant's frame angle itself is the clamped angle at A, not the model's chord α1).

Measured (5 N, -5 N): s within 0.15 mm, q_e within 0.13 mm, α2 within 0.64 mrad, tip angle within 0.66 mrad.
The bounds (about 3x those) are broken by a model of a robot with 10 % more end-effector mass (checked below:
q_e off by 1.3 mm, tip angle by 4.8 mrad), so a wrong inertia or coupling term of that size is seen.
Not covered yet: M̄, f̄ against finite-difference linearizations of the plant (the velocity-coupling terms separately).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from control.models import flexible_model
from fem_data.parameters import default_robot
from lambda_exu.plant import HoldController, LambdaPlant

ROBOT = default_robot()
FORCES = (5.0, -5.0)
T_END = 0.3


@pytest.fixture(scope="module")
def plant_push():
    return LambdaPlant(ROBOT).simulate(HoldController(FORCES), T_END)


def _model_response(model, res):
    g = model.inertia.mode.gauge_strain
    qe_plant = res["strain"] @ g / (g @ g)
    q0 = np.array([*res["s"][0], qe_plant[0]])
    u = np.array(FORCES)

    def rhs(_t, z):
        return np.concatenate([z[3:], model.evaluate(z[:3], z[3:]).q_i_ddot(u)])

    sol = solve_ivp(rhs, (0.0, T_END), np.concatenate([q0, np.zeros(3)]), t_eval=res.t, rtol=1e-9, atol=1e-12)
    assert sol.success
    Q = sol.y[:3].T
    alpha = np.array([model.q_dependent(q) for q in Q])
    tip = alpha[:, 0] + model.inertia.mode.tip_slope * Q[:, 2]
    return {"s": Q[:, :2], "q_e": Q[:, 2], "alpha2": alpha[:, 1], "tip_angle": tip}, qe_plant


def _errors(model, res):
    m, qe_plant = _model_response(model, res)
    return {"s": np.abs(m["s"] - res["s"]).max(), "q_e": np.abs(m["q_e"] - qe_plant).max(),
            "alpha2": np.abs(m["alpha2"] - res["alpha"][:, 1]).max(),
            "tip_angle": np.abs(m["tip_angle"] - res["tip_angle"]).max()}


BOUNDS = {"s": 0.45e-3, "q_e": 0.4e-3, "alpha2": 2e-3, "tip_angle": 2e-3}


def test_push_moves_the_plant_enough_to_compare(plant_push):
    res = plant_push
    assert res.meta["status"] == "ok"
    assert np.abs(res["s"][-1] - res["s"][0]).min() > 0.04
    g = flexible_model(ROBOT).inertia.mode.gauge_strain
    assert np.abs(res["strain"] @ g / (g @ g)).max() > 5e-3


def test_flexible_model_follows_the_plant_under_an_open_loop_push(plant_push):
    err = _errors(flexible_model(ROBOT), plant_push)
    for key, bound in BOUNDS.items():
        assert err[key] < bound, (key, err[key])


def test_a_model_ten_percent_off_in_end_effector_mass_breaks_the_bounds(plant_push):
    wrong = flexible_model(ROBOT.replace(end_effector={"mass": 1.1 * ROBOT.end_effector.mass}))
    err = _errors(wrong, plant_push)
    assert any(err[key] > bound for key, bound in BOUNDS.items()), err
