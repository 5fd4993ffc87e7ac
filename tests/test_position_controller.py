"""Position controller, eq. (10): stable sign, printed sign unstable, left inverses, LQR, error dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from control.model_sim import simulate_on_model
from control.models import flexible_model, rigid_model
from control.position import (
    PositionController,
    PositionGains,
    PositionOptions,
    error_dynamics,
    lqr_gains,
)
from control.setpoints import Setpoint
from control.trajectory import LineTrajectory, line_trajectory
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose
from lambda_exu.sensors import Controller, SensorReading

ROBOT = default_robot()
RIGID, FLEX = rigid_model(ROBOT), flexible_model(ROBOT)
E0 = rigid_pose(ROBOT, *ROBOT.s_nominal).E
HOLD = LineTrajectory(E0, E0, 1.0)


def _initial(model):
    return model.initial_state(np.array(ROBOT.s_nominal) + [3e-3, -2e-3], 2e-3)


def test_controller_satisfies_protocol_and_returns_two_forces():
    c = PositionController(FLEX, HOLD)
    assert isinstance(c, Controller)
    assert c.sample_time == ROBOT.sample_time
    g = FLEX.inertia.mode.gauge_strain
    u = c(SensorReading(t=0.0, s=np.array(ROBOT.s_nominal), s_dot=np.zeros(2), strain=0 * g, force=0.0))
    assert u.shape == (2,) and np.all(np.isfinite(u))


@pytest.mark.parametrize("model", [RIGID, FLEX], ids=["rigid", "flexible"])
def test_stable_law_converges_from_offset(model):
    c = PositionController(model, HOLD)
    sim = simulate_on_model(c, model, _initial(model), 1.0)
    assert sim.stop == "end" and sim.t[-1] == pytest.approx(1.0)
    err = np.linalg.norm(sim.x - E0, axis=1)
    assert err[0] > 2e-3
    assert err[-1] < 1e-2 * err[0]
    if model.flexible:
        assert abs(sim.q_i[-1, 2]) < 1e-4  # the elastic coordinate is damped too


@pytest.mark.parametrize("model", [RIGID, FLEX], ids=["rigid", "flexible"])
def test_printed_sign_is_unstable(model):
    c = PositionController(model, HOLD, options=PositionOptions(sign="paper"))
    sim = simulate_on_model(c, model, _initial(model), 1.0, divergence=0.05)
    # diverged: the carriages run away from a 3 mm offset past the 5 cm bound within 0.1 s (measured: rigid
    # 63 ms, flexible 28 ms), a documented stop, never an exception; the stable sign from the same start ends at
    # 1 s with the error below 1 % of its start (test above)
    assert sim.stop in ("divergence", "unreachable pose")
    assert sim.t[-1] < 0.1
    assert np.max(np.abs(sim.q_i[-1, :2] - sim.q_i[0, :2])) > 10 * 3e-3


def test_printed_sign_rigid_error_dynamics_have_unstable_root():
    """Printed law on the rigid model: ẍ = K_P e + K_D ė ⇒ roots of λ² − k_d λ − k_p; one is positive."""
    g = PositionGains.hand_tuned()
    kp, kd = g.K_P[0, 0], g.K_D[0, 0]
    assert max(np.roots([1.0, -kd, -kp]).real) > 0
    assert max(np.roots([1.0, kd, kp]).real) < 0


def test_error_obeys_second_order_law_on_rigid_model():
    """Continuous (unsampled) law on the rigid model: e(t) = e0 (1 + ωt) e^{-ωt} (critically damped)."""
    w = 2 * math.pi * 3.0
    gains = PositionGains.hand_tuned(3.0, 1.0)
    c = PositionController(RIGID, HOLD, gains=gains)
    s0 = np.array(ROBOT.s_nominal) + [2e-3, 1e-3]
    e0 = RIGID.forward_kinematics(s0) - E0

    def rhs(t, y):
        terms = RIGID.evaluate(y[:2], y[2:])
        e = terms.x - E0
        v = -gains.K_P @ e - gains.K_D @ terms.x_dot
        return np.concatenate([y[2:], terms.q_i_ddot(c.law.input_for(terms, v))])

    ts = np.linspace(0, 0.5, 11)
    sol = solve_ivp(rhs, (0, 0.5), np.r_[s0, 0, 0], t_eval=ts, rtol=1e-10, atol=1e-12)
    for t, y in zip(sol.t, sol.y.T, strict=True):
        e = RIGID.forward_kinematics(y[:2]) - E0
        np.testing.assert_allclose(e, e0 * (1 + w * t) * math.exp(-w * t), atol=1e-6 * np.linalg.norm(e0))


def test_dynamic_inverse_imposes_workspace_acceleration():
    v = np.array([0.7, -0.4])
    q_i, q_i_dot = FLEX.initial_state((0.31, 0.69), 5e-3), np.array([0.2, -0.1, 0.05])
    terms = FLEX.evaluate(q_i, q_i_dot)
    dyn = PositionController(FLEX, HOLD, options=PositionOptions(output_weight=1.0))
    mp = PositionController(FLEX, HOLD, options=PositionOptions(output_weight=1.0, inverse="moore-penrose"))
    acc = lambda u: terms.J @ terms.q_i_ddot(u) + terms.J_dot_q_dot  # noqa: E731  eq. (9)
    np.testing.assert_allclose(acc(dyn.law.input_for(terms, v)), v, atol=1e-9)
    assert np.linalg.norm(acc(mp.law.input_for(terms, v)) - v) > 1e-3  # the Moore-Penrose inverse does not
    # rigid model: B_bar and J square, both inverses are the same and exact
    tr = RIGID.evaluate(q_i[:2], q_i_dot[:2])
    r1 = PositionController(RIGID, HOLD)
    r2 = PositionController(RIGID, HOLD, options=PositionOptions(inverse="moore-penrose"))
    np.testing.assert_allclose(tr.J @ tr.q_i_ddot(r1.law.input_for(tr, v)) + tr.J_dot_q_dot, v, atol=1e-10)
    np.testing.assert_allclose(r1.law.input_for(tr, v), r2.law.input_for(tr, v), atol=1e-10)


def test_lqr_rigid_matches_double_integrator_riccati():
    q1, q2, r = 1e6, 1e3, 0.25
    g = lqr_gains(RIGID, Q=np.diag([q1, q1, q2, q2]), R=r * np.eye(2))
    kp = math.sqrt(q1 / r)
    kd = math.sqrt(q2 / r + 2 * kp)
    np.testing.assert_allclose(g.K_P, kp * np.eye(2), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(g.K_D, kd * np.eye(2), rtol=1e-8, atol=1e-8)


def test_flexible_error_dynamics_tip_is_non_minimum_phase_and_lqr_stabilizes():
    q_i = FLEX.initial_state(ROBOT.s_nominal)
    A, _ = error_dynamics(FLEX, q_i)  # output = the tip E
    assert np.linalg.eigvals(A).real.max() > 10.0  # unstable zero dynamics
    A7, B7 = error_dynamics(FLEX.with_output_weight(0.7), q_i)
    assert np.linalg.eigvals(A7).real.max() < 1e-6  # redefined output: stable zero dynamics
    g = lqr_gains(FLEX.with_output_weight(0.7), q_i)
    assert np.linalg.eigvals(A7 - B7 @ g.K).real.max() < -1.0


@pytest.mark.slow
def test_flexible_controller_tracks_line_better_than_rigid_on_flexible_model():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.02)
    rms = {}
    for name, model in (("rigid", RIGID), ("flexible", FLEX)):
        sim = simulate_on_model(PositionController(model, traj), FLEX, FLEX.initial_state(ROBOT.s_nominal), 0.8)
        assert sim.t[-1] == pytest.approx(0.8)
        rms[name] = float(np.sqrt(np.mean(np.sum((sim.x - traj.sample(sim.t)[0]) ** 2, axis=1))))
    assert rms["flexible"] < 0.2 * rms["rigid"]
    # without the elastic feed-forward the flexible controller is still better, but much less so
    sim = simulate_on_model(PositionController(FLEX, traj, options=PositionOptions(elastic_feedforward=False)),
                            FLEX, FLEX.initial_state(ROBOT.s_nominal), 0.8)
    rms_noff = float(np.sqrt(np.mean(np.sum((sim.x - traj.sample(sim.t)[0]) ** 2, axis=1))))
    assert rms["flexible"] < rms_noff < 0.6 * rms["rigid"]


@pytest.mark.slow
def test_elastic_feedforward_matches_model_response_on_slow_motion():
    """Quasi-static q_e,d vs the flexible model's own q_e under the controller on a slow line (2 s)."""
    traj = line_trajectory(ROBOT, E0, E0 + [0.14, -0.14], 2.0)
    c = PositionController(FLEX, traj)
    ff = c.feedforward
    assert ff is not None
    np.testing.assert_allclose(ff.sample(-1.0)[3:], 0.0, atol=1e-12)  # at rest: no deflection
    np.testing.assert_allclose(ff.sample(5.0)[3:], 0.0, atol=1e-12)
    sim = simulate_on_model(c, FLEX, FLEX.initial_state(ROBOT.s_nominal), 2.0)
    qe_d = np.array([ff.sample(t)[3] for t in sim.t])
    assert np.abs(qe_d).max() > 1e-5
    assert np.abs(sim.q_i[:, 2] - qe_d).max() < 0.05 * np.abs(qe_d).max()
    err = np.linalg.norm(sim.x - traj.sample(sim.t)[0], axis=1)
    assert err.max() < 1e-4


def test_bad_options_and_gains_raise():
    with pytest.raises(ParameterError):
        PositionOptions(sign="negative")
    with pytest.raises(ParameterError):
        PositionOptions(output_weight=1.5)
    with pytest.raises(ParameterError):
        PositionGains(K_P=np.ones(3), K_D=1.0)
    with pytest.raises(ParameterError):
        PositionGains.hand_tuned(bandwidth_hz=0.0)


@pytest.mark.parametrize("model", [RIGID, FLEX], ids=["rigid", "flexible"])
def test_fast_law_equals_reference(model):
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4)
    c = PositionController(model, traj)
    q_i = c.model.initial_state((0.31, 0.69), 4e-3)
    q_i_dot = np.array([0.2, -0.1, 0.05])[: model.n_i]
    terms = c.model.evaluate(q_i, q_i_dot)
    for t in (0.1, 0.2, 0.33):
        x_d, v_d, a_d = traj.sample(t)
        v_ref = c.law.desired_acceleration_reference(terms, q_i, q_i_dot, x_d, v_d, a_d)
        ref = c.law.solve_reference(terms, v_ref).u
        np.testing.assert_allclose(c.law(terms, q_i, q_i_dot, Setpoint(x_d, v_d, a_d)).u, ref, rtol=1e-10,
                                   atol=1e-10)


def test_assigning_gains_reaches_the_fast_path():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4)
    c = PositionController(RIGID, traj)
    q_i, q_i_dot = np.array([0.31, 0.69]), np.zeros(2)
    terms = c.model.evaluate(q_i, q_i_dot)
    sp = Setpoint(*traj.sample(0.0))
    u1 = c.law(terms, q_i, q_i_dot, sp).u
    c.gains = PositionGains.hand_tuned(2.0)
    assert c.gains.K_P[0, 0] == pytest.approx((2 * math.pi * 2.0) ** 2)
    u2 = c.law(terms, q_i, q_i_dot, sp).u
    v_ref = c.law.desired_acceleration_reference(terms, q_i, q_i_dot, *sp)
    np.testing.assert_allclose(u2, c.law.solve_reference(terms, v_ref).u, rtol=1e-10)
    assert np.linalg.norm(u2 - u1) > 1e-3


def test_line_position_controller_factory_and_online_targets():
    from control.position import line_position_controller

    c = line_position_controller(ROBOT, "flexible", E0, E0 + [0.1, 0.0], 0.5)
    assert c.model.flexible and c.feedforward is not None
    g = FLEX.inertia.mode.gauge_strain
    rd = SensorReading(t=0.0, s=np.array(ROBOT.s_nominal), s_dot=np.zeros(2), strain=0 * g, force=0.0)
    # at rest on target: (almost) no force; an online target 1 cm ahead pulls toward it
    u0 = c.control_input(rd, Setpoint(E0, np.zeros(2), np.zeros(2)))
    assert np.linalg.norm(u0) < 1e-6
    c.reset()
    u1 = c.control_input(rd, Setpoint(E0 + [0.01, 0.0], np.zeros(2), np.zeros(2)))
    assert np.linalg.norm(u1) > 1.0
    with pytest.raises(ParameterError):
        line_position_controller(ROBOT, "stiff", E0, E0 + [0.1, 0.0], 0.5)


def test_output_target_shifts_by_the_unweighted_deflection():
    c = PositionController(FLEX, HOLD)
    mu = c.model.output_weight
    qe_d = 0.01
    x_mu_d = c.output_target(E0, qe_d)
    # x_mu at (s, qe_d) with the tip at E0 would be E0 - (1 - mu) * deflection; check with the models' own output
    q_i = FLEX.initial_state(ROBOT.s_nominal, qe_d)
    tip = FLEX.forward_kinematics(q_i)
    out = c.model.forward_kinematics(q_i)
    np.testing.assert_allclose(tip - out, E0 - x_mu_d, atol=2e-5)  # alpha1 differs slightly (loop at qe_d)
    assert np.linalg.norm(E0 - x_mu_d) == pytest.approx((1 - mu) * qe_d, rel=1e-9)
    np.testing.assert_allclose(PositionController(RIGID, HOLD).output_target(E0, qe_d), E0)


def _q_e_row_residual(traj, ff, times):
    """Residual of the q_e row of eq. (5) along the tip path with the table's q_e,d, computed independently of
    the table's own Newton solve: cubic-spline derivatives of the tabulated q_e,d, the tip's inverse kinematics
    from the forward kinematics alone, relative to k_e max|q_e,d|."""
    from scipy.interpolate import CubicSpline

    from lambda_exu.kinematics import carriages_for_tip

    sp = CubicSpline(ff.t, ff.q_e)
    scale = FLEX.inertia.mode.modal_stiffness * np.abs(ff.q_e).max()
    out = []
    for t in times:
        qe, qd, qdd = float(sp(t)), float(sp(t, 1)), float(sp(t, 2))
        x, v, a = traj.sample(float(t))
        s = np.array(carriages_for_tip(ROBOT, x))
        for _ in range(20):  # Newton on the tip position with a finite-difference Jacobian of the kinematics
            r = FLEX.forward_kinematics(np.r_[s, qe]) - x
            Jfd = np.column_stack([(FLEX.forward_kinematics(np.r_[s + 1e-7 * e, qe]) - x - r) / 1e-7
                                   for e in np.eye(2)])
            s = s - np.linalg.solve(Jfd, r)
        assert np.linalg.norm(FLEX.forward_kinematics(np.r_[s, qe]) - x) < 1e-12
        J = FLEX.evaluate(np.r_[s, qe], np.zeros(3)).J
        sd = np.linalg.solve(J[:, :2], v - J[:, 2] * qd)
        tm = FLEX.evaluate(np.r_[s, qe], np.r_[sd, qd])
        sdd = np.linalg.solve(tm.J[:, :2], a - tm.J[:, 2] * qdd - tm.J_dot_q_dot)
        out.append((tm.M_bar @ np.r_[sdd, qdd] - tm.f_bar)[2] / scale)
    return np.abs(out)


def test_dynamic_feedforward_is_the_stable_tip_inverse_of_the_model():
    """The dynamic table satisfies the model's q_e row along the tip path (the tip follows x_d exactly on the
    model) to the central-difference error (~(h p)²/12 ≈ 6e-4 with p ≈ 87 rad/s, h = 1 ms), after the
    start window; the quasi-static table does not; both are at rest before the motion and after the tail."""
    traj = line_trajectory(ROBOT, E0, E0 + [0.14, -0.14], 0.4)
    dyn = PositionController(FLEX, traj).feedforward
    qs = PositionController(FLEX, traj, options=PositionOptions(feedforward_method="quasi-static")).feedforward
    assert dyn.method == "dynamic" and qs.method == "quasi-static"
    assert dyn.info["residual"] < 1e-8  # its own Newton solve converged
    times = np.linspace(0.05, 0.39, 10)  # inside both tables (the quasi-static one ends with the motion)
    r_dyn, r_qs = _q_e_row_residual(traj, dyn, times), _q_e_row_residual(traj, qs, times)
    assert r_dyn.max() < 1e-3
    assert r_qs.max() > 20 * r_dyn.max()
    for ff in (dyn, qs):
        np.testing.assert_allclose(ff.sample(-0.5)[3:], 0.0, atol=1e-12)
        np.testing.assert_allclose(ff.sample(2.0)[3:], 0.0, atol=1e-9)
        np.testing.assert_allclose(ff.sample(2.0)[0], traj.end, atol=1e-9)
    with pytest.raises(ParameterError):
        PositionOptions(feedforward_method="exact")


@pytest.mark.slow
def test_dynamic_feedforward_and_rate_observer_track_a_fast_line_on_the_model():
    """On the flexible model itself (0.4 s, 0.2 m at -45°, the line-fast motion): the default controller
    (dynamic table, rate observer) beats the quasi-static table and the filtered differentiator."""
    from control.estimation import EstimatorOptions
    from lambda_exu.kinematics import carriages_for_tip

    end = E0 + 0.2 * np.array([1.0, -1.0]) / math.sqrt(2.0)
    traj = line_trajectory(ROBOT, E0, end, 0.4)
    q0 = FLEX.initial_state(carriages_for_tip(ROBOT, E0))
    rms = {}
    for name, kw in (("default", {}), ("quasi-static", {"options": PositionOptions(feedforward_method="quasi-static")}),
                     ("differentiator", {"estimator_options": EstimatorOptions(rate="differentiator")})):
        sim = simulate_on_model(PositionController(FLEX, traj, **kw), FLEX, q0, 0.6)
        assert sim.t[-1] == pytest.approx(0.6)
        rms[name] = float(np.sqrt(np.mean(np.sum((sim.x - traj.sample(sim.t)[0]) ** 2, axis=1))))
    assert rms["default"] < 5e-4
    assert rms["default"] < 0.7 * rms["quasi-static"]
    assert rms["default"] < 0.4 * rms["differentiator"]


def test_controller_reports_the_model_acceleration_to_the_observer():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4)
    g = FLEX.inertia.mode.gauge_strain
    for options in (PositionOptions(), PositionOptions(inverse="moore-penrose")):
        c = PositionController(FLEX, traj, options=options)
        rd = SensorReading(t=0.2, s=np.array([0.33, 0.71]), s_dot=np.array([0.3, 0.1]), strain=g * 3e-3, force=0.0)
        u = c(rd)
        lim = ROBOT.slider1.force_limit
        expected = c.state.terms.q_i_ddot(np.clip(u, -lim, lim))
        np.testing.assert_allclose(c.state.q_i_ddot, expected, rtol=1e-9, atol=1e-9)
        assert abs(expected[2]) > 1e-3


def test_lqr_tip_cost_stabilizes_and_weights_the_tip():
    from control.position import tip_output_map

    model = FLEX.with_output_weight(0.7)
    q_i = model.initial_state(ROBOT.s_nominal)
    A, B = error_dynamics(model, q_i)
    for cost in ("tip", "output"):
        g = lqr_gains(model, q_i, cost=cost)
        assert np.linalg.eigvals(A - B @ g.K).real.max() < -1.0
    C = tip_output_map(model, q_i)
    # the tip map adds (1 - mu) times the mode's tip displacement (|u_E| ~ 1 m/m) to the output
    assert np.linalg.norm(C[:, 2]) == pytest.approx(0.3 * np.linalg.norm(FLEX.inertia.mode.u_E), rel=1e-9)
    # independent: the tip minus the controlled output, per unit q_e, from the two models' kinematics
    h = 1e-6
    q_h = q_i + [0.0, 0.0, h]
    np.testing.assert_allclose((FLEX.forward_kinematics(q_h) - model.forward_kinematics(q_h)) / h, C[:, 2], atol=1e-6)
    with pytest.raises(ParameterError):
        lqr_gains(model, q_i, cost="energy")


def test_disturbance_compensation_is_a_q_e_row_force_in_both_paths():
    """With an estimated acceleration error d of the q_e row, both law paths add the generalized force
    d / [M̄⁻¹]_ee to f̄_e, so that the model's q̈_e under the resulting input is larger by d and the output
    acceleration is still v (checked with the model's eq. 6 and a modified f̄)."""
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4)
    c = PositionController(FLEX, traj)
    assert c.estimator.has_disturbance
    off = PositionController(FLEX, traj, options=PositionOptions(disturbance_compensation=False))
    q_i = c.model.initial_state((0.31, 0.69), 4e-3)
    q_i_dot = np.array([0.2, -0.1, 0.05])
    terms = c.model.evaluate(q_i, q_i_dot)
    x_d, v_d, a_d = traj.sample(0.2)
    d = 3.0  # m/s²
    fast = c.law(terms, q_i, q_i_dot, Setpoint(x_d, v_d, a_d), d).u
    v = c.law.desired_acceleration(terms, q_i, q_i_dot, x_d, v_d, a_d)
    ref = c.law.solve_reference(terms, v, d).u
    np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-10)
    Mi = np.linalg.inv(terms.M_bar)
    f_true = terms.f_bar + np.array([0.0, 0.0, 3.0 / Mi[2, 2]])
    q_dd = Mi @ (f_true + terms.B_bar @ ref)
    np.testing.assert_allclose(terms.J @ q_dd + terms.J_dot_q_dot, v, atol=1e-9)
    assert q_dd[2] == pytest.approx(terms.q_i_ddot(ref)[2] + 3.0, rel=1e-9)
    assert np.linalg.norm(ref - off.law.input_for(terms, v, d)) > 1e-3


def test_model_simulation_raises_what_is_not_a_divergence():
    """A crash is never counted as an unstable loop: only the documented stops end a run early."""

    class Broken:
        sample_time = ROBOT.sample_time

        def __call__(self, reading):
            if reading.t > 0.01:
                raise ZeroDivisionError("a bug in the controller")
            return np.zeros(2)

    with pytest.raises(ZeroDivisionError, match="a bug"):
        simulate_on_model(Broken(), RIGID, _initial(RIGID), 0.1)
