"""The wall's friction identified by a probe pass (control.friction_id, studies.contact.probe_wall; issue 12).

Independent truths: the tip Jacobian against central differences of the model's kinematics; the identified μ
against the simulated wall's Coulomb coefficient (which the identification never sees); the identified normal
force against the force sensor. The calibrated known surface against the targets is in tests/test_noise_targets.py.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import studies.contact as sc
from control.friction_id import (
    FrictionIdentificationError,
    identify_wall_friction,
    tip_force,
    tip_jacobian,
)
from control.models import flexible_model, long_link_mode
from fem_data.errors import ParameterError
from fem_data.parameters import load_robot, sensor_preset
from lambda_exu.plant import PlantOptions
from studies.config import ScenarioConfig
from studies.scenarios import run_scenario

KNOWN = sc.CONTACT_SCENARIOS["known-surface"]


def _tip(model, r, q_i, lever):
    terms = model.evaluate(np.asarray(q_i, dtype=float), np.zeros(3))
    beta = 0.5 * math.pi - (float(terms.q[model.n_i]) + r * q_i[2])
    return terms.x + lever * np.array([math.sin(beta), math.cos(beta)])


def test_tip_jacobian_matches_central_differences_of_the_kinematics():
    robot = load_robot()
    model, mode = flexible_model(robot), long_link_mode(robot)
    r = mode.tip_slope
    for q_i, lever in (((0.30, 0.70, 0.0), 0.05), ((0.36, 0.73, 2e-3), 0.04), ((0.25, 0.68, -3e-3), 0.045)):
        q_i = np.array(q_i)
        J = tip_jacobian(model, model.evaluate(q_i, np.zeros(3)), lever, r)
        h = 1e-6
        fd = np.column_stack([(_tip(model, r, q_i + h * e, lever) - _tip(model, r, q_i - h * e, lever)) / (2 * h)
                              for e in np.eye(3)])
        assert np.allclose(J, fd, rtol=1e-6, atol=1e-8)


def test_tip_force_inverts_the_drive_rows_of_the_statics():
    # the drive forces that hold a known tip force at rest (the drives' rows of M̄ q̈ = f̄ + B̄ u + J_tipᵀ F with
    # q̈ = q̇ = 0) give that force back
    robot = load_robot()
    model, mode = flexible_model(robot), long_link_mode(robot)
    q_i = np.array([0.33, 0.71, 1e-3])
    terms = model.evaluate(q_i, np.zeros(3))
    F = np.array([-0.31, -1.27])
    J = tip_jacobian(model, terms, 0.04, mode.tip_slope)
    u = np.linalg.solve(np.asarray(terms.B_bar)[:2], -(np.asarray(terms.f_bar)[:2] + J[:, :2].T @ F))
    assert np.allclose(tip_force(model, terms, u, 0.04, mode.tip_slope), F, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.3])
def test_probe_identifies_the_walls_friction_noise_free(mu):
    # measured: 0.0049 / 0.1031 / 0.2965 (std 0.006-0.016); residual against the force sensor 0.06-0.53 %
    ident = sc.probe_wall(replace(KNOWN, wall_friction=mu), load_robot())
    assert abs(ident.mu - mu) < 0.02
    assert ident.std < 0.02
    assert ident.residual < 0.01
    assert ident.samples >= 500


def test_probe_on_the_tool_with_axial_friction_and_its_residual_tells_the_tool_models_apart(monkeypatch):
    """On the plant whose tool spring carries the friction's axial share (``plant.tool_axial_friction``, the default
    since decision 112) the probe identifies the friction (measured 0.2965 ± 0.016 at μ = 0.3, residual 0.06 %);
    read with the former tool's sensor model the same kind of pass does not explain the sensor (residual 8 % at
    μ = 0.1) and is refused."""
    balanced = PlantOptions(tool_axial_friction=True)
    ident = sc.probe_wall(replace(KNOWN, wall_friction=0.3), load_robot(), plant_options=balanced)
    assert abs(ident.mu - 0.3) < 0.02 and ident.std < 0.03 and ident.residual < 0.01
    real = sc.identify_wall_friction
    monkeypatch.setattr(sc, "identify_wall_friction", lambda *args: real(*args[:6], False))
    with pytest.raises(FrictionIdentificationError, match="axial share"):
        sc.probe_wall(replace(KNOWN, wall_friction=0.1), load_robot(), plant_options=balanced)


@pytest.mark.slow
@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_probe_identifies_the_walls_friction_with_realistic_sensors(mu):
    # measured (seeds 11, 12): 0.0049 / 0.0062 and 0.3038 / 0.3053, std 0.010-0.011
    for seed in (11, 12):
        robot = load_robot().replace(sensors={**sensor_preset("realistic"), "seed": seed})
        ident = sc.probe_wall(replace(KNOWN, wall_friction=mu), robot)
        assert abs(ident.mu - mu) < 0.03 and ident.std < 0.03, (seed, ident)


@pytest.mark.parametrize("plant", [{}, {"tool_axial_friction": False}], ids=["plant-default", "tool-before-112"])
def test_calibrated_known_surface_beats_the_uncalibrated_one_on_the_rough_wall(plant):
    # mu = 0.3, noise-free, force / position NRMSE: the default tool (the friction's axial share in the spring,
    # decision 112) 1.56 / 1.71 % uncalibrated (target 1 %) against 0.85 / 0.48 % calibrated; the tool before 112
    # 1.22 / 1.16 % against 0.83 / 0.57 %
    wall = {"wall_friction": 0.3}
    plain = run_scenario(ScenarioConfig("known-surface", controller="flexible", scenario_options=wall, plant=plant))
    cal = run_scenario(ScenarioConfig("known-surface", controller="flexible", scenario_options=wall, plant=plant,
                                      controller_options={"calibrate_wall": True}))
    assert plain["status"] == cal["status"] == "ok"
    assert plain["position_nrmse"] > 0.01
    if plant:  # the option reaches the plant: 1.22 % force NRMSE against the default tool's 1.56 %
        assert plain["force_nrmse"] < 0.014
    assert cal["position_nrmse"] < 0.008 and cal["force_nrmse"] < 0.015
    assert cal["position_nrmse"] < 0.7 * plain["position_nrmse"]
    # the compensation uses the lower 2-sigma bound of the identified value
    assert cal["wall_friction_used"] == pytest.approx(
        max(0.0, cal["wall_friction_identified"] - 2 * cal["wall_friction_identified_std"]))
    assert cal["contact_losses"] == 0 and cal["saturated_samples"] == 0


def test_calibrate_wall_refused_where_it_does_not_apply():
    with pytest.raises(ParameterError, match="calibrate_wall"):
        sc.probe_wall(sc.CONTACT_SCENARIOS["unknown-surface"], load_robot())
    with pytest.raises(ParameterError, match="friction_estimate"):
        sc.run_contact(KNOWN, "flexible", load_robot(),
                       {"calibrate_wall": True, "impedance": {"friction_estimate": 0.1}})


def _recording(n=1000, force=1.0):
    robot = load_robot()
    return robot, {"t": np.arange(n) * 1e-3, "sensor_force": np.full(n, force), "u_command": np.zeros((n, 2)),
                   "sensor_s": np.tile(robot.s_nominal, (n, 1)), "sensor_s_dot": np.zeros((n, 2)),
                   "sensor_strain": np.zeros((n, len(robot.sensors.gauge_positions)))}


def test_identification_refuses_data_that_do_not_support_it():
    robot, rec = _recording()
    n, t = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    with pytest.raises(FrictionIdentificationError, match="fewer than 500"):
        identify_wall_friction(rec, robot, n, t, (0.0, 0.2))
    rec["sensor_force"][300] = 0.0
    with pytest.raises(FrictionIdentificationError, match="lost the wall at t = 0.300 s"):
        identify_wall_friction(rec, robot, n, t, (0.0, 0.9))
    rec["sensor_force"][300] = 1.0
    rec["u_command"][400] = (150.0, 0.0)
    with pytest.raises(FrictionIdentificationError, match="limit 150 N at t = 0.400 s"):
        identify_wall_friction(rec, robot, n, t, (0.0, 0.9), force_limit=150.0)
    # no drive force at all: no force on the tip, against a force sensor reading 1 N
    rec["u_command"][400] = (0.0, 0.0)
    with pytest.raises(FrictionIdentificationError, match="normal force"):
        identify_wall_friction(rec, robot, n, t, (0.0, 0.9))
