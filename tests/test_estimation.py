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
