"""Sensor-only estimation: gauge least squares, filtered differentiator, estimator output."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from control.estimation import EstimatorOptions, FilteredDifferentiator, SensorEstimator, modal_coordinate
from control.models import flexible_model, long_link_mode, rigid_model
from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.sensors import SensorReading

ROBOT = default_robot()


def test_least_squares_recovers_modal_coordinate_and_is_unbiased():
    g = long_link_mode(ROBOT).gauge_strain
    assert modal_coordinate(g * 0.0123, g) == pytest.approx(0.0123, rel=1e-14)
    rng = np.random.default_rng(0)
    noise = 1e-6
    est = [modal_coordinate(g * 0.01 + rng.normal(0, noise, 3), g) for _ in range(4000)]
    # mean unbiased, variance sigma^2 / g.g
    assert np.mean(est) == pytest.approx(0.01, abs=4 * noise / np.linalg.norm(g) / math.sqrt(4000))
    assert np.std(est) == pytest.approx(noise / np.linalg.norm(g), rel=0.05)
    with pytest.raises(ParameterError):
        modal_coordinate(np.zeros(2), g)


def test_gauges_see_a_static_tip_load_as_the_tip_deflection():
    """Independent FE truth: a transverse tip force on the link (A pinned, C pinned transversally).

    The static deflection is not exactly the first mode, so the fitted q_e differs from the true tip
    deflection by the shape difference; 5 % is what a one-mode fit should give here.
    """
    fe = link_fe(ROBOT, "long")
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    F = np.zeros(fe.n_dof)
    F[fe.dof("E", "uy")] = 0.5
    u = np.zeros(fe.n_dof)
    u[free] = spla.spsolve(fe.K[free][:, free].tocsc(), F[free])
    t = fe.section.thickness
    strain = np.array([0.5 * t * fe.curvature_row(x) @ u for x in ROBOT.sensors.gauge_positions])
    qe = modal_coordinate(strain, long_link_mode(ROBOT).gauge_strain)
    assert qe == pytest.approx(u[fe.dof("E", "uy")], rel=0.05)


def test_differentiator_ramp_and_sine():
    dt = 1e-3
    d = FilteredDifferentiator(dt, 40.0, 0.7)
    t = np.arange(0, 0.5, dt)
    out = np.array([d.update(0.3 * tk) for tk in t])
    # after the transient the filtered value follows the ramp with exactly its slope; the derivative state
    # at the sample instants is within 1 % (intersample ripple of the held staircase input)
    assert (out[-1, 0] - out[-2, 0]) / dt == pytest.approx(0.3, rel=1e-9)
    assert out[-1, 1] == pytest.approx(0.3, rel=1e-2)
    d.reset()
    f = 2.6
    w = 2 * math.pi * f
    out = np.array([d.update(math.sin(w * tk)) for tk in t])
    late = t > 0.2
    amp = np.max(np.abs(out[late, 1]))
    wf = 2 * math.pi * 40.0
    H = abs(1j * w * wf**2 / ((1j * w) ** 2 + 2 * 0.7 * wf * 1j * w + wf**2))
    assert amp == pytest.approx(H, rel=1e-2)  # the continuous filter gain at 2.6 Hz (ZOH ripple < 1 %)
    assert amp == pytest.approx(w, rel=0.02)


def test_estimator_outputs_sensor_based_state():
    flex = flexible_model(ROBOT)
    est = SensorEstimator(flex, 1e-3, EstimatorOptions())
    g = flex.inertia.mode.gauge_strain
    rd = SensorReading(t=0.0, s=np.array([0.3, 0.7]), s_dot=np.array([0.1, -0.2]), strain=g * 4e-3, force=0.0)
    st = est.update(rd)
    np.testing.assert_allclose(st.q_i, [0.3, 0.7, 4e-3], atol=1e-15)
    np.testing.assert_allclose(st.q_i_dot, [0.1, -0.2, 0.0])
    rig = SensorEstimator(rigid_model(ROBOT), 1e-3)
    st = rig.update(rd)
    np.testing.assert_allclose(st.q_i, [0.3, 0.7])
    with pytest.raises(ParameterError):
        EstimatorOptions(differentiator_hz=0.0)


def test_observer_error_poles_are_the_designed_double_pole():
    from control.estimation import ModalRateObserver

    dt = 1e-3
    obs = ModalRateObserver(dt, 60.0)
    Phi = np.array([[1.0, dt], [0.0, 1.0]])
    L = np.array([[obs.l1], [obs.l2]])
    H = np.array([[1.0, 0.0]])
    eig = np.linalg.eigvals((np.eye(2) - L @ H) @ Phi)
    np.testing.assert_allclose(eig, [math.exp(-2 * math.pi * 60.0 * dt)] * 2, rtol=1e-6)
    with pytest.raises(ParameterError):
        EstimatorOptions(rate="kalman")
    with pytest.raises(ParameterError):
        EstimatorOptions(observer_hz=-1.0)


def test_observer_rate_of_an_oscillation_with_the_model_acceleration_has_no_lag():
    """q_e = A sin(ωt) at the first mode's 2.6 Hz with its exact acceleration reported each sample: the
    observer's rate equals Aω cos(ωt) to O(T³) truncation, while the 40 Hz differentiator lags by its
    group delay 2ζ/ω_f = 5.6 ms (≈ 9 % of the amplitude at 2.6 Hz)."""
    dt, A, f = 1e-3, 0.01, 2.6
    w = 2 * math.pi * f
    flex = flexible_model(ROBOT)
    g = flex.inertia.mode.gauge_strain
    errs = {}
    for rate in ("observer", "differentiator"):
        est = SensorEstimator(flex, dt, EstimatorOptions(rate=rate))
        err = []
        acc = 0.0  # the model's q_e acceleration over the sample that just ended (none before the first)
        for k in range(600):
            t = k * dt
            rd = SensorReading(t=t, s=np.array([0.3, 0.7]), s_dot=np.zeros(2), strain=g * A * math.sin(w * t),
                               force=0.0)
            st = est.update(rd, (0.0, 0.0, acc))
            # the acceleration over the coming sample (its mean, as a ZOH-consistent model would give)
            acc = A * w * (math.cos(w * (t + dt)) - math.cos(w * t)) / dt
            if t > 0.2:
                err.append(st.q_i_dot[2] - A * w * math.cos(w * t))
        errs[rate] = np.abs(err).max() / (A * w)
    assert errs["observer"] < 2e-3
    assert 0.05 < errs["differentiator"] < 0.15
    # without any reported acceleration the observer is a kinematic alpha-beta filter: exact on a ramp
    est = SensorEstimator(flex, dt)
    for k in range(300):
        st = est.update(SensorReading(t=k * dt, s=np.zeros(2), s_dot=np.zeros(2), strain=g * 0.2 * k * dt, force=0.0))
    assert st.q_i_dot[2] == pytest.approx(0.2, rel=1e-9)


@pytest.mark.slow
def test_estimated_end_effector_on_a_quasi_static_move_against_plant_truth():
    """Noise off, line-slow on the 11-DOF plant with the flexible controller: the controller's estimate of E
    (forward kinematics of the flexible model, μ = 1, at the estimated ``q_i``: encoders + gauge fit) against
    the plant's ground-truth E at the same samples.

    Bound, from what the estimate neglects (not from the printed result): the one-mode model represents the
    link's quasi-static deflection by its first mode, and the gauge fit of a static tip-load deflection is
    within 5 % of the true tip deflection (``test_gauges_see_a_static_tip_load_as_the_tip_deflection``); the
    deflection is largest where the estimate can be off most, so ``‖x̂ − E‖ ≤ 0.05 max|q_e|`` for the
    largest error, with the rms below half of it. The rigid model's kinematics (no deflection at all) must
    be off by about the deflection itself, which shows that the bound is not trivially met.
    """
    from control.position import PositionController
    from control.trajectory import line_trajectory
    from lambda_exu.kinematics import carriages_for_tip
    from lambda_exu.plant import LambdaPlant
    from studies.line import LINE_SCENARIOS

    sc = LINE_SCENARIOS["line-slow"]
    start, end = sc.endpoints(ROBOT)
    traj = line_trajectory(ROBOT, start, end, sc.duration, t_start=sc.t_start)
    flex = flexible_model(ROBOT)
    ctrl = PositionController(flex, traj)
    q_hat = []

    class Recorder:
        sample_time = ctrl.sample_time

        def __call__(self, reading):
            u = ctrl(reading)
            q_hat.append((reading.t, *ctrl.state.estimate.q_i))
            return u

    res = LambdaPlant(ROBOT, s0=carriages_for_tip(ROBOT, start)).simulate(Recorder(), sc.t_end)
    assert res.meta["status"] == "ok"
    rec = np.array(q_hat)
    n = len(rec)
    assert n >= len(res.t) - 1  # every sample but the final record instant
    np.testing.assert_allclose(rec[:, 0], res.t[:n], atol=1e-9)
    q_hat = rec[:, 1:]
    E_true = res["E"][:n]
    x_hat = np.array([flex.forward_kinematics(q) for q in q_hat])
    err = np.linalg.norm(x_hat - E_true, axis=1)
    qe_max = np.abs(q_hat[:, 2]).max()
    assert qe_max > 5e-4  # the link really deflects on this move (about 1.4 mm)
    assert err.max() <= 0.05 * qe_max
    assert np.sqrt(np.mean(err**2)) <= 0.025 * qe_max
    rigid = rigid_model(ROBOT)
    err_rigid = np.linalg.norm(np.array([rigid.forward_kinematics(q[:2]) for q in q_hat]) - E_true, axis=1)
    assert err_rigid.max() > 0.5 * qe_max
    print(f"x estimate error: max {err.max() * 1e6:.2f} um, rms {np.sqrt(np.mean(err**2)) * 1e6:.2f} um "
          f"(max |q_e| {qe_max * 1e3:.3f} mm; rigid kinematics max {err_rigid.max() * 1e6:.0f} um)")


def test_disturbance_state_removes_the_rate_bias_of_a_model_acceleration_error():
    """A constant error δa of the model's q_e acceleration (here: none reported while q_e = δa t²/2): the two-
    state observer's rate lags by ~2 δa/ω_o (its steady state: a biased rate), the default three-state
    observer estimates d = δa and has no bias; both with their poles where designed."""
    from control.estimation import ModalRateObserver

    dt, da = 1e-3, 2.0
    w_o = 2 * math.pi * 20.0
    bias = {}
    for dist in (False, True):
        obs = ModalRateObserver(dt, 20.0, disturbance=dist)
        for k in range(2000):
            _q, qd = obs.update(0.5 * da * (k * dt) ** 2)
        bias[dist] = qd - da * (k * dt)
    assert abs(bias[False]) > 1.0 * da / w_o
    assert abs(bias[True]) < 1e-9
    assert obs.d == pytest.approx(da, rel=1e-9)
    Phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    L = np.array([[obs.l1], [obs.l2], [obs.l3]])
    eig = np.linalg.eigvals((np.eye(3) - L @ np.array([[1.0, 0.0, 0.0]])) @ Phi)
    np.testing.assert_allclose(np.abs(eig), math.exp(-w_o * dt), rtol=1e-4)  # a triple root (splits ~1e-5)
    opts = EstimatorOptions()
    assert opts.rate == "observer" and opts.observer_disturbance


def _second_mode_gauge_strain(robot):
    """The long link's second mode (A pinned, C pinned transversally, payload at E) at the gauges, from the FE
    eigenproblem solved here (scaled to a unit tip deflection)."""
    import scipy.linalg

    fe = link_fe(robot, "long", payload=True)
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    K, M = fe.K.toarray()[np.ix_(free, free)], fe.M.toarray()[np.ix_(free, free)]
    w2, V = scipy.linalg.eigh(K, M)
    phi = np.zeros(fe.n_dof)
    phi[free] = V[:, 1]
    phi /= (fe.displacement_rows(fe.length) @ phi)[1]
    t = fe.section.thickness
    return np.array([0.5 * t * fe.curvature_row(x) @ phi for x in robot.sensors.gauge_positions])


@pytest.mark.parametrize("length", [0.7, 0.805])
def test_gauges_blind_to_the_second_mode_read_the_first_as_it_is(length):
    """``ignored_modes = 1``: a strain of the first mode's pattern reads its amplitude exactly, one of the
    second mode's (the FE eigenvector, solved in the test) reads zero; least squares reads the second mode as a
    q_e of several times its tip amplitude (decision 502: 7–11 µm per µm)."""
    robot = ROBOT.replace(long_link={"length": length}) if length != 0.7 else ROBOT
    flex = flexible_model(robot)
    g = flex.inertia.mode.gauge_strain
    g2 = _second_mode_gauge_strain(robot)
    blind = SensorEstimator(flex, 1e-3, EstimatorOptions(ignored_modes=1))
    plain = SensorEstimator(flex, 1e-3, EstimatorOptions())

    def read(est, strain):
        est.reset()
        return est.update(SensorReading(t=0.0, s=np.array([0.3, 0.7]), s_dot=np.zeros(2), strain=strain,
                                        force=0.0)).q_e_raw

    assert read(blind, 4e-3 * g) == pytest.approx(4e-3, rel=1e-12)
    assert abs(read(blind, 1e-6 * g2)) < 1e-9 * 1e-6
    assert abs(read(plain, 1e-6 * g2)) > 2e-6


def test_ignored_modes_bad_values_name_the_option():
    for bad in (-1, 1.5, True):
        with pytest.raises(ParameterError, match="estimator.ignored_modes"):
            EstimatorOptions(ignored_modes=bad)
    with pytest.raises(ParameterError, match="estimator.kalman.ignored_modes"):  # not the Kalman filter's option
        EstimatorOptions(kind="kalman", ignored_modes=1)
    with pytest.raises(ParameterError, match="estimator.ignored_modes"):
        SensorEstimator(flexible_model(ROBOT), 1e-3, EstimatorOptions(ignored_modes=3))  # 3 gauges: at most 2
