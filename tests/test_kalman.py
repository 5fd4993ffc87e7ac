"""The Kalman estimator: its gain against the Riccati recursion, its innovations on its own linear model, and
its place in the controllers."""

from __future__ import annotations

import numpy as np
import pytest

from control.estimation import EstimatorOptions, make_estimator
from control.kalman import KalmanEstimator, KalmanOptions, acceleration_jacobians
from control.models import flexible_model, rigid_model
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.sensors import SensorReading

ROBOT = default_robot()
REALISTIC = ROBOT.replace(sensors={"encoder_noise": 1e-5, "encoder_velocity_noise": 1e-3,
                                   "encoder_resolution": 1e-6, "strain_noise": 2e-6}).sensors


def test_gain_is_the_limit_of_the_riccati_recursion():
    kf = KalmanEstimator(flexible_model(ROBOT), 1e-3, REALISTIC)
    F, H, Q, R = kf.F, kf.H, kf.Q, kf.R
    P = np.eye(F.shape[0]) * 1e-2
    for _ in range(20000):  # a-priori covariance recursion, P <- F (P - P H' S^-1 H P) F' + Q
        S = H @ P @ H.T + R
        P = F @ (P - P @ H.T @ np.linalg.solve(S, H @ P)) @ F.T + Q
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    np.testing.assert_allclose(kf.covariance, P, rtol=1e-6, atol=1e-18)
    K[:, 4:] = K[:, 4:] @ kf.modal_filter  # the gauges' innovation through the modal filter (docs/decisions/502)
    np.testing.assert_allclose(kf.gain, K, rtol=1e-6, atol=1e-12)


def test_modal_filter_passes_the_modelled_mode_and_blocks_the_second():
    from control.kalman import gauge_modal_filter, higher_mode_strains

    kf = KalmanEstimator(flexible_model(ROBOT), 1e-3, REALISTIC)
    g = flexible_model(ROBOT).inertia.mode.gauge_strain
    g2 = higher_mode_strains(ROBOT, 1)[0]
    P = kf.modal_filter
    np.testing.assert_allclose(P @ g, g, rtol=1e-9)
    # least squares reads the second mode as 7.7 times its tip deflection of q_e; the filter as nothing
    ls = gauge_modal_filter(ROBOT, g, 0)
    assert abs(g @ (ls @ g2)) / (g @ g) > 5.0
    assert np.linalg.norm(P @ g2) < 1e-9 * np.linalg.norm(ls @ g2)
    with pytest.raises(ParameterError, match="kalman.ignored_modes"):
        gauge_modal_filter(ROBOT, g, 3)


def test_linearization_is_the_models_elastic_mode():
    model = flexible_model(ROBOT)
    A_q, A_v = acceleration_jacobians(model, model.initial_state(ROBOT.s_nominal))
    # the q_e row: stiffness and damping of the long link's first mode as seen through eq. (6); the carriages
    # held at rest in the loop shift it only slightly from k_e / m_e
    mode = model.inertia.mode
    w2 = -A_q[2, 2]
    assert np.sqrt(w2) / (2 * np.pi) == pytest.approx(np.sqrt(mode.modal_stiffness / mode.modal_mass) / (2 * np.pi),
                                                      rel=0.5)
    assert A_v[2, 2] < 0


def _readings(kf, steps, rng):
    """The filter's own linear model, simulated: z+ = F z + w, y = H z + v (w ~ Q, v ~ R)."""
    n = kf.F.shape[0]
    lam, V = np.linalg.eigh(kf.Q)  # Q is positive semi-definite (the acceleration errors drive pairs of states)
    Lq = V * np.sqrt(np.clip(lam, 0.0, None))
    Lr = np.linalg.cholesky(kf.R)
    z = np.zeros(n)
    for k in range(steps):
        y = kf.H @ z + Lr @ rng.standard_normal(kf.R.shape[0])
        yield SensorReading(t=k * kf.sample_time, s=y[0:2], s_dot=y[2:4], strain=y[4:], force=0.0)
        z = kf.F @ z + Lq @ rng.standard_normal(n)


def test_innovations_on_its_own_linear_model_are_white_with_the_predicted_covariance():
    model = flexible_model(ROBOT)
    kf = KalmanEstimator(model, 1e-3, REALISTIC)
    A_q, A_v = acceleration_jacobians(model, model.initial_state(ROBOT.s_nominal))
    rng = np.random.default_rng(5)
    q_ddot, innovations = None, []
    for k, reading in enumerate(_readings(kf, 6000, rng)):
        est = kf.update(reading, q_ddot)
        # the model's acceleration at the estimate (linear model about the origin), as the controller reports it
        q_ddot = A_q @ est.q_i + A_v @ est.q_i_dot
        if k > 500:
            innovations.append(kf.innovation)
    nu = np.array(innovations)
    S = kf.H @ kf.covariance @ kf.H.T + kf.R
    # normalized innovations: unit variance, uncorrelated in time
    w = nu @ np.linalg.inv(np.linalg.cholesky(S)).T
    assert np.mean(w**2) == pytest.approx(1.0, abs=0.05)
    N = len(w)
    for lag in (1, 2, 5, 10):
        rho = np.mean(np.sum(w[lag:] * w[:-lag], axis=1)) / np.mean(np.sum(w**2, axis=1))
        assert abs(rho) < 4 / np.sqrt(N * w.shape[1]), lag


def test_rigid_model_filter_and_the_factory():
    kf = make_estimator(rigid_model(ROBOT), 1e-3, EstimatorOptions(kind="kalman"), REALISTIC)
    assert isinstance(kf, KalmanEstimator) and not kf.has_disturbance
    rd = SensorReading(t=0.0, s=np.array([0.3, 0.7]), s_dot=np.array([0.1, 0.0]), strain=np.zeros(3), force=0.0)
    est = kf.update(rd)
    np.testing.assert_allclose(est.q_i, [0.3, 0.7])
    est = kf.update(SensorReading(t=1e-3, s=np.array([0.3001, 0.7]), s_dot=np.array([0.1, 0.0]),
                                  strain=np.zeros(3), force=0.0))
    assert 0.3 < est.q_i[0] < 0.3002
    opts = EstimatorOptions(kind="kalman", kalman={"elastic_acceleration": 1.0})
    assert opts.kalman == KalmanOptions(elastic_acceleration=1.0)
    with pytest.raises(ParameterError, match="estimator.kalman.elastic"):
        EstimatorOptions(kind="kalman", kalman={"elastic": 1.0})
    with pytest.raises(ParameterError, match="estimator.kind"):
        EstimatorOptions(kind="ukf")
    with pytest.raises(ParameterError, match="kalman.disturbance_rate"):
        KalmanOptions(disturbance_rate=0.0)
