"""The flexible controller's second-order geometry (control.geometry, ``PositionOptions(geometry="foreshortening")``).

Against independent truths: the foreshortening coefficients against the arc length of the bent FE mode, the tip
correction against a hand-made construction of the inextensible link's pose, the joint force against all rows of
eq. (1a). On the plants (slow): the issue-17 line-fast targets on the geometrically exact plant for the robot
with 1.2 mm thick links, and the nominal robot there. Measurements and the FFRF plant's side:
docs/decisions/504-line-residual-any-robot.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.feedforward import ElasticFeedforward
from control.geometry import foreshortening, joint_force, second_order_force, tip_correction
from control.models import flexible_model, long_link_mode
from control.position import PositionOptions
from control.trajectory import line_trajectory
from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot, load_robot
from lambda_exu.kinematics import rigid_pose

ROBOT = default_robot()
THIN = load_robot(None, {"long_link": {"section": {"thickness": 1.2e-3}},
                         "short_link": {"section": {"thickness": 1.2e-3}}})


def _arc_excess(robot, q: float, n: int = 7001) -> tuple[np.ndarray, np.ndarray]:
    """Chord coordinates ``x`` (m) and ``2 (s(x) − x) / q²`` (1/m), ``s(x)`` the arc length from A of the bent mode
    ``q φ`` (the FE-interpolated shape, dense chords): to second order in ``q`` the inextensible link's shortening
    coefficient at ``x``."""
    fe = link_fe(robot, "long", payload=True)
    phi = long_link_mode(robot).phi
    x = np.linspace(0.0, robot.long_link.length, n)
    w = np.array([fe.displacement_rows(xi)[1] @ phi for xi in x]) * q
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(w)))])
    return x, 2.0 * (arc - x) / (q * q)


@pytest.mark.parametrize("robot", [ROBOT, THIN], ids=["nominal", "thin"])
def test_foreshortening_coefficients_are_the_arc_length_of_the_bent_mode(robot):
    f = foreshortening(robot)
    x, excess = _arc_excess(robot, 2e-3)  # q small: the arc length's higher-order terms are < 1e-5 of it
    for x_end, kappa in ((robot.long_link.length, f.kappa_E), (robot.joint_c.position_on_long, f.kappa_C)):
        assert kappa > 0
        assert float(np.interp(x_end, x, excess)) == pytest.approx(kappa, rel=2e-3)


def test_axial_mass_moments_are_the_strip_and_the_payloads():
    # m_κ = ∫ κ dm: the strip (ρA ∫ κ dx) plus the bracket at C and the end-effector at E (point masses)
    f = foreshortening(ROBOT)
    fe = link_fe(ROBOT, "long", payload=True)
    x, kappa = _arc_excess(ROBOT, 2e-3)
    strip, strip_x = fe.rhoA * np.trapezoid(kappa, x), fe.rhoA * np.trapezoid(kappa * x, x)
    at = [(p.mass, float(fe.x_nodes[p.node])) for p in fe.payloads]
    payload = sum(m * float(np.interp(xp, x, kappa)) for m, xp in at)
    payload_x = sum(m * xp * float(np.interp(xp, x, kappa)) for m, xp in at)
    assert f.m_kappa == pytest.approx(strip + payload, rel=5e-3)
    assert f.m_kappa_x == pytest.approx(strip_x + payload_x, rel=5e-3)


def test_tip_correction_is_the_inextensible_links_pose_minus_the_linear_models():
    f = foreshortening(ROBOT)
    s1, s2 = ROBOT.s_nominal
    model = flexible_model(ROBOT)
    a, b, L = ROBOT.joint_c.position_on_long, ROBOT.short_link.length, ROBOT.long_link.length
    for q in (0.0, 0.01, 0.034, -0.064):
        # by hand: C where the circles about A (radius: the shortened chord) and B (b) meet above the rail
        chord = a - 0.5 * f.kappa_C * q * q
        d = s2 - s1
        cx = (d * d + chord * chord - b * b) / (2 * d)
        cy = math.sqrt(chord * chord - cx * cx)
        e1 = np.array([cx, cy]) / chord
        e2 = np.array([-e1[1], e1[0]])
        E = np.array([s1, 0.0]) + (L - 0.5 * f.kappa_E * q * q) * e1 + q * e2
        E_lin = model.forward_kinematics(np.array([s1, s2, q]))
        assert np.allclose(tip_correction(f, s1, s2, q), E - E_lin, rtol=0, atol=1e-12)
    # second order: four times as much at twice the deflection, and 1.8 mm at the nominal line-fast's 34 mm
    assert np.linalg.norm(tip_correction(f, s1, s2, 0.02)) == pytest.approx(
        4 * np.linalg.norm(tip_correction(f, s1, s2, 0.01)), rel=1e-3)
    assert 1.7e-3 < np.linalg.norm(tip_correction(f, s1, s2, 0.034)) < 1.9e-3


def test_joint_force_satisfies_every_row_of_eq_1a():
    model = flexible_model(ROBOT)
    q_i = np.array([ROBOT.s_nominal[0] + 0.01, ROBOT.s_nominal[1] - 0.02, 0.03])
    q_i_dot = np.array([0.3, -0.2, 0.5])
    u = np.array([12.0, -7.0])
    t = model.evaluate(q_i, q_i_dot)
    q_i_ddot = t.q_i_ddot(u)
    q_ddot = t.J_c @ q_i_ddot + t.b_dd
    lam = joint_force(q_ddot, t.M, t.f, t.C)
    residual = t.M @ q_ddot - t.f - t.B @ u - t.C.T @ lam
    assert np.abs(residual).max() < 1e-9 * max(1.0, np.abs(t.f).max(), np.abs(u).max())


def test_second_order_force_is_linear_in_q_e_and_zero_without_deflection():
    f = foreshortening(ROBOT)
    model = flexible_model(ROBOT)

    def force(q_e: float) -> float:
        q_i = np.array([ROBOT.s_nominal[0], ROBOT.s_nominal[1], q_e])
        t = model.evaluate(q_i, np.array([0.2, 0.1, 0.0]))
        q_i_ddot = np.array([3.0, -2.0, 0.0])
        return second_order_force(f, t.q, t.q_dot, q_i_ddot, t.M, t.f, t.C, t.J_c, t.b_dd)

    assert force(0.0) == 0.0
    assert force(2e-3) == pytest.approx(2 * force(1e-3), rel=1e-3)
    assert force(1e-3) != 0.0


def test_geometry_options_are_checked():
    with pytest.raises(ParameterError, match="position.geometry"):
        PositionOptions(geometry="quadratic")
    E0 = rigid_pose(ROBOT, *ROBOT.s_nominal).E
    traj = line_trajectory(ROBOT, E0, E0 + [0.1, -0.1], 0.4, t_start=0.1)
    with pytest.raises(ParameterError, match="feedforward.geometry_passes"):
        ElasticFeedforward(flexible_model(ROBOT), traj, 0.7, 1e-3, geometry="foreshortening", geometry_passes=0)


# ---------------------------------------------------------------------------------------------------- on the plants
@pytest.fixture(scope="module")
def nonlinear_runs():
    from lambda_exu.plant import PlantOptions
    from studies.line import LINE_SCENARIOS, run_line

    out = {}
    for name, robot in (("nominal", ROBOT), ("thin", THIN)):
        for geometry in ("linear", "foreshortening"):
            oc = run_line(LINE_SCENARIOS["line-fast"], "flexible", robot, {"geometry": geometry},
                          PlantOptions(formulation="nonlinear"), raise_on_failure=True)
            out[name, geometry] = oc.metrics
    return out


@pytest.mark.slow
def test_thin_robot_meets_the_line_fast_targets_on_the_geometrically_exact_plant(nonlinear_runs):
    # issue 17's line-fast targets (NRMSE <= 0.5 %, osc <= 1 mm, no saturated sample); with the linear model the
    # same run misses them (0.98 %: E off by the link's shortening, 6.4 mm at the peak deflection)
    m = nonlinear_runs["thin", "foreshortening"]
    assert m["nrmse"] <= 5e-3 and m["osc_m"] <= 1e-3 and m["saturated_samples"] == 0
    assert nonlinear_runs["thin", "linear"]["nrmse"] > 5e-3


@pytest.mark.slow
def test_second_order_geometry_is_the_nominal_robots_line_fast_error_on_the_geometrically_exact_plant(nonlinear_runs):
    # the controller's own tip estimate against the plant's E, and the tracking error: several times smaller
    # with the shortening modelled (measured 0.55 -> 0.07 mm, NRMSE 0.29 -> 0.024 %)
    lin, fs = nonlinear_runs["nominal", "linear"], nonlinear_runs["nominal", "foreshortening"]
    assert fs["tip_estimate_rms_m"] < lin["tip_estimate_rms_m"] / 3
    assert fs["nrmse"] < lin["nrmse"] / 3
    assert fs["osc_m"] <= lin["osc_m"]


@pytest.mark.slow
def test_the_ffrf_plants_link_stretches_where_a_strip_shortens():
    # why the thin robot's FFRF line-fast stays in NOT_MET (tests/test_zoo.py): at the peak deflection the FFRF
    # plant puts E beyond L along the chord A->C, as its links' linearity in a frame at A's section predicts from the
    # mode shape (points normal to A's tangent), where an inextensible strip has E short by ½ κ_E q_e²
    from lambda_exu.kinematics import carriages_for_tip
    from lambda_exu.outputs import I_RCL, I_RE
    from lambda_exu.plant import shared_plant
    from studies.line import LINE_SCENARIOS, line_task, run_line

    res = run_line(LINE_SCENARIOS["line-fast"], "flexible", THIN, raise_on_failure=True).result
    plant = shared_plant(THIN, s0=carriages_for_tip(THIN, line_task(LINE_SCENARIOS["line-fast"], THIN).start))
    Y = plant.outputs.c + res["coordinates"] @ plant.outputs.W.T
    rE, rC = Y[:, I_RE:I_RE + 2], Y[:, I_RCL:I_RCL + 2]
    chord = np.arctan2(rC[:, 1], rC[:, 0])
    along = np.cos(chord) * rE[:, 0] + np.sin(chord) * rE[:, 1] - THIN.long_link.length
    normal = -np.sin(chord) * rE[:, 0] + np.cos(chord) * rE[:, 1]
    k = int(np.argmax(np.abs(normal)))
    q = float(normal[k])
    L, a = THIN.long_link.length, THIN.joint_c.position_on_long
    slope = float(long_link_mode(THIN).phi[2])  # φ'(0): the section at A against the chord, per m of q_e
    wC, wE = -slope * q * a, q * (1.0 - slope * L)  # C and E normal to A's tangent
    ang = math.atan2(wC, a)
    predicted = math.cos(ang) * L + math.sin(ang) * wE - L
    assert abs(q) > 0.05  # the peak deflection, 64 mm
    assert float(along[k]) == pytest.approx(predicted, rel=0.15)  # measured +3.9 mm, predicted +3.7 mm
    assert float(along[k]) > 0 > -0.5 * foreshortening(THIN).kappa_E * q * q
