"""The noise scaling of the estimators' bandwidths (control.noise_bandwidth) against the Kalman filter it follows."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from control.noise_bandwidth import noise_scale
from fem_data.errors import ParameterError


def _kalman_bandwidth(sigma_a: float, sigma_y: float, T: float = 1e-3) -> float:
    # steady-state Kalman filter of a sampled double integrator driven by white acceleration noise, position
    # measured: the error poles' |ln z| / T in rad/s
    F = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([[0.5 * T * T], [T]])
    H = np.array([[1.0, 0.0]])
    P = scipy.linalg.solve_discrete_are(F.T, H.T, sigma_a**2 * (G @ G.T), np.array([[sigma_y**2]]))
    K = F @ P @ H.T / float((H @ P @ H.T)[0, 0] + sigma_y**2)
    poles = np.linalg.eigvals(F - K @ H)
    return float(np.mean(np.abs(np.log(poles)))) / T


def test_four_times_the_noise_halves_the_kalman_bandwidth_as_the_scale_does():
    # the independent truth: the Riccati solution; the scale's square-root law within 2 %
    base = _kalman_bandwidth(1.0, 1e-4)
    for ratio in (4.0, 16.0):
        measured = _kalman_bandwidth(1.0, ratio * 1e-4) / base
        assert measured == pytest.approx(noise_scale(ratio * 1e-4, 1e-4), rel=0.02)


def test_the_noise_free_tuning_is_kept_up_to_the_floor():
    assert noise_scale(0.0, 0.72e-6) == 1.0
    assert noise_scale(0.72e-6, 0.72e-6) == 1.0
    assert noise_scale(2e-6, 0.72e-6) == pytest.approx(0.6)


@pytest.mark.parametrize("noise,floor", [(-1.0, 1.0), (float("nan"), 1.0), (1.0, 0.0), (1.0, -2.0)])
def test_bad_input_is_refused(noise, floor):
    with pytest.raises(ParameterError):
        noise_scale(noise, floor)
