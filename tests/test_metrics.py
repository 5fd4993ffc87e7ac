"""Metrics on synthetic signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from studies.metrics import (
    force_accuracy,
    force_nrmse,
    max_error,
    position_metrics,
    position_nrmse,
    residual_oscillation,
    rms_error,
    tracking_error,
    velocity_accuracy,
)

t = np.linspace(0.0, 3.0, 3001)
x_d = np.column_stack([0.7 + 0.1 * t, 0.4 + 0.0 * t])


def test_constant_offset():
    off = np.array([3e-3, -4e-3])  # |off| = 5 mm
    x = x_d + off
    assert rms_error(x, x_d) == pytest.approx(5e-3, rel=1e-12)
    assert max_error(x, x_d) == pytest.approx(5e-3, rel=1e-12)
    assert position_nrmse(x, x_d, 0.2) == pytest.approx(0.025, rel=1e-12)
    # a static offset from a resting point is not an oscillation
    rest = np.column_stack([np.full_like(t, 0.9), np.full_like(t, 0.4)]) + off
    assert residual_oscillation(t, rest, 2.0) == pytest.approx(0.0, abs=1e-15)


def test_sine_offset_rms_and_osc():
    A = 2e-3
    omega = 2 * np.pi * 5.0  # whole periods over [0, 3] s
    n = np.array([0.6, 0.8])
    x = x_d + A * np.sin(omega * t)[:, None] * n
    # rms of a sine over whole periods: A/sqrt(2) (sample mean, endpoints double count one zero -> tiny bias)
    assert rms_error(x, x_d) == pytest.approx(A / np.sqrt(2), rel=1e-3)
    assert max_error(x, x_d) == pytest.approx(A, rel=1e-6)
    hold = np.column_stack([np.full_like(t, 0.9), np.full_like(t, 0.4)]) + A * np.sin(omega * t)[:, None] * n
    assert residual_oscillation(t, hold, 2.0) == pytest.approx(A, rel=1e-6)


@pytest.mark.slow
def test_circular_oscillation_osc_is_radius():
    A = 1e-3
    x = np.column_stack([0.9 + A * np.cos(7 * t), 0.4 + A * np.sin(7 * t)])
    assert residual_oscillation(t, x, 0.0) == pytest.approx(A, rel=1e-4)


def test_step_in_hold_phase():
    x = np.column_stack([np.where(t < 2.5, 0.9, 0.904), np.full_like(t, 0.4)])
    assert residual_oscillation(t, x, 2.0) == pytest.approx(0.002, rel=1e-12)
    assert residual_oscillation(t, x, 2.6) == 0.0


def test_tracking_error_shape_checks():
    with pytest.raises(ValueError):
        tracking_error(np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError):
        tracking_error(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError):
        residual_oscillation(t, x_d, 5.0)


def test_force_metrics():
    f_d = 1.0
    contact = t > 1.0
    f = np.where(contact, 1.0 + 0.05 * np.sign(np.sin(2 * np.pi * 4 * t)), 0.0)  # square wave +-5 %
    assert force_nrmse(f, f_d, contact) == pytest.approx(0.05, rel=1e-2)
    assert force_accuracy(f, f_d, contact) == pytest.approx(0.95, rel=1e-3)
    assert force_accuracy(np.full_like(t, 1.2), f_d) == pytest.approx(0.8, rel=1e-12)
    with pytest.raises(ValueError):
        force_nrmse(f, 0.0)


def test_velocity_accuracy_scalar_and_vectors():
    v_d = 0.3
    assert velocity_accuracy(np.full_like(t, 0.27), v_d) == pytest.approx(0.9, rel=1e-12)
    vel = np.column_stack([np.full_like(t, 0.18), np.full_like(t, 0.24)])  # speed 0.3
    assert velocity_accuracy(vel, v_d) == pytest.approx(1.0, abs=1e-12)
    sliding = t > 2.0
    v = np.where(sliding, 0.3, 0.0)
    assert velocity_accuracy(v, v_d, sliding) == pytest.approx(1.0)
    assert velocity_accuracy(v, v_d) < 0.5


def test_position_metrics_dict():
    x = x_d + np.array([0.0, 1e-3])
    m = position_metrics(t, x, x_d, 2.0, 0.2)
    assert m["rms"] == pytest.approx(1e-3)
    assert m["max"] == pytest.approx(1e-3)
    assert m["nrmse"] == pytest.approx(5e-3)
    # x moves along x_d in the hold window here (x_d is not stopped): osc = half the path length in the window
    assert m["osc"] == pytest.approx(0.5 * 0.1 * 1.0, rel=1e-9)


def test_control_effort_of_known_signals():
    from studies.metrics import control_effort

    k = np.arange(1000)
    u = np.column_stack([3.0 * np.sin(2 * np.pi * k / 100), np.full(1000, -2.0)])  # whole periods
    e = control_effort(u)
    assert e["drive_force_rms_n"] == pytest.approx(np.sqrt((4.5 + 4.0) / 2), rel=1e-9)
    # the change per sample of A sin(w k) has amplitude 2 A sin(w / 2); the constant drive does not change
    step = 2 * 3.0 * np.sin(np.pi / 100)
    assert e["drive_force_step_rms_n"] == pytest.approx(np.sqrt(step**2 / 2 / 2), rel=1e-3)
    assert e["peak_drive_force_n"] == pytest.approx(3.0, rel=1e-6)
    assert np.isnan(control_effort(np.zeros((0, 2)))["drive_force_rms_n"])


def test_estimate_error_aligns_times():
    from studies.metrics import estimate_error

    t = np.arange(0, 1.0, 1e-3)
    x = np.column_stack([t, np.zeros_like(t)])
    t_est = t[::2]
    x_est = np.column_stack([t_est + 2e-3, np.full_like(t_est, 1e-3)])  # 2 mm along x, 1 mm along y off
    assert estimate_error(t, x, t_est, x_est) == pytest.approx(np.hypot(2e-3, 1e-3), rel=1e-9)
    assert np.isnan(estimate_error(t, x, np.zeros(0), np.zeros((0, 2))))
