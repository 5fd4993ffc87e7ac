"""The 11-DOF Exudyn plant against independent truths: DOF analysis, an unreduced FE assembly of the
locked mechanism, beam statics, energy conservation, the series-spring tool."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from fem_data.assembly import assemble_locked_mechanism
from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import Wall, default_robot
from lambda_exu.plant import HoldController, LambdaPlant, PDController, PlantOptions, SimulationError
from lambda_exu.sensors import SensorReading

ROBOT = default_robot()


@pytest.fixture(scope="module")
def plant() -> LambdaPlant:
    return LambdaPlant(ROBOT)


@pytest.fixture(scope="module")
def locked(plant) -> LambdaPlant:
    return plant.with_options(lock_sliders=True)


@pytest.fixture(scope="module")
def full_fe(plant):
    return assemble_locked_mechanism(link_fe(ROBOT, "long"), link_fe(ROBOT, "short"),
                                     plant.pose.alpha1, plant.pose.alpha2)


def test_dof_and_redundancy(plant, locked):
    info = plant.degrees_of_freedom()
    assert info["dof"] == 11 == 2 + plant.elastic_dof
    assert info["redundant_constraints"] == 0
    assert locked.degrees_of_freedom()["dof"] == 9
    eig = plant.eigenfrequencies()
    assert eig["mechanism_modes"] == 2 and len(eig["frequencies_hz"]) == 9


def test_locked_frequencies_match_unreduced_fe(locked, full_fe):
    f_plant = np.asarray(locked.eigenfrequencies()["frequencies_hz"][:4])
    f_fe = full_fe.frequencies_hz(4)
    np.testing.assert_allclose(f_plant, f_fe, rtol=5e-3)
    # a reduced model is stiffer than the full one (Rayleigh-Ritz)
    assert np.all(f_plant >= f_fe * (1 - 1e-9))


@pytest.mark.slow
def test_locked_frequencies_converge_with_modes(full_fe):
    f_fe = full_fe.frequencies_hz(5)
    errors = []
    for n_long, n_short in ((4, 3), (6, 3), (8, 4), (12, 6)):
        robot = ROBOT.replace(reduction={"long_modes": n_long, "short_modes": n_short})
        p = LambdaPlant(robot, options=PlantOptions(lock_sliders=True))
        f = np.asarray(p.eigenfrequencies()["frequencies_hz"][:5])
        errors.append(float(np.max(np.abs(f / f_fe - 1))))
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)), errors
    assert errors[-1] < 1e-3


def test_static_tip_displacement_matches_unreduced_fe(locked, full_fe):
    for F in ((1.0, 0.0), (0.0, 1.0), (-0.3, 0.7)):
        dE = np.asarray(locked.static_tip_displacement(F)["dE"])
        ref = full_fe.static_tip_displacement(np.asarray(F))
        np.testing.assert_allclose(dE, ref, rtol=1e-4, atol=1e-9)


def test_gauge_strains_match_beam_statics(locked):
    """Tip force F across the long link: A and C are pins, so M(x) = F (L-a) x / a on A-C and
    F (L-x) on C-E; strain = M (t/2) / EI."""
    L = ROBOT.long_link.length
    a = ROBOT.joint_c.position_on_long
    EI = ROBOT.long_link.material.E * ROBOT.long_link.section.I_bending
    t = ROBOT.long_link.section.thickness
    al = locked.pose.alpha1
    F = 0.5
    res = locked.static_tip_displacement((-F * math.sin(al), F * math.cos(al)))
    expected = []
    for x in ROBOT.sensors.gauge_positions:
        M = F * (L - a) * x / a if x <= a else F * (L - x)
        expected.append(M * (t / 2) / EI)
    np.testing.assert_allclose(res["strain"], expected, rtol=1e-2)


def test_loop_closure_over_a_moving_run(plant):
    res = plant.simulate(HoldController((15.0, -10.0), until=0.2), 2.0)
    assert res.ok
    assert np.nanmax(res["loop_residual"]) <= 1e-9
    assert np.ptp(res["s"][:, 0]) > 0.05  # it did move


def test_energy_is_conserved_without_damping_and_friction():
    p = LambdaPlant(ROBOT, options=PlantOptions(structural_damping=False, friction=False))
    res = p.simulate(HoldController((10.0, -5.0), until=0.1), 2.1)
    sel = res.t > 0.1 + 1e-9
    energy = np.array([p.energy(q, v)["total"] for q, v in zip(res["coordinates"][sel], res["velocities"][sel],
                                                                 strict=True)])
    assert energy[0] > 0.1  # J: the push put energy in
    assert np.abs(res["q_long"]).max() > 1e-3  # and the links vibrate
    assert np.ptp(energy) / energy[0] <= 1e-3


def test_energy_decays_with_friction(plant):
    res = plant.simulate(HoldController((20.0, -10.0), until=0.1), 1.0)
    e = [plant.energy(q, v)["total"] for q, v in zip(res["coordinates"], res["velocities"], strict=True)]
    i0 = int(np.searchsorted(res.t, 0.11))
    assert e[-1] < 0.5 * e[i0]


def _press_plant(gap_to_wall: float, k_wall: float = 1e5, step: float = 1e-3) -> tuple[LambdaPlant, float]:
    """Locked plant with a wall across the tool axis, ``gap_to_wall`` from E along the axis."""
    pose = LambdaPlant(ROBOT, options=PlantOptions(lock_sliders=True)).pose
    d = (pose.E - pose.A) / np.linalg.norm(pose.E - pose.A)
    wall = Wall(point=tuple(pose.E + gap_to_wall * d), normal=tuple(-d), stiffness=k_wall, friction=0.0)
    opts = PlantOptions(lock_sliders=True, step_size=step)
    return LambdaPlant(ROBOT, wall=wall, options=opts), float(np.linalg.norm(d))


def test_tool_static_press_is_three_springs_in_series():
    """Tool, wall and the robot's own compliance along the tool axis in series; the force sensor reads
    k times the tool compression."""
    gap = ROBOT.tool.free_length - 0.01  # 1 cm overlap at the undeformed pose
    p, _ = _press_plant(gap)
    d = (p.pose.E - p.pose.A) / np.linalg.norm(p.pose.E - p.pose.A)
    compliance = float(d @ np.asarray(p.static_tip_displacement(tuple(d))["dE"]))  # m/N along the axis
    k, kw = ROBOT.tool.stiffness, 1e5
    F_expected = 0.01 / (1 / k + 1 / kw + compliance)
    res = p.simulate(None, 3.0)
    assert res.ok
    f_end = res["sensor_force"][-200:]
    assert np.ptp(f_end) < 1e-3 * F_expected  # settled
    assert f_end.mean() == pytest.approx(F_expected, rel=2e-3)
    np.testing.assert_allclose(res["sensor_force"][-1], k * res["tool_compression"][-1], rtol=1e-12)
    assert not res["stop_engaged"].any()


def test_no_contact_force_when_apart():
    p, _ = _press_plant(ROBOT.tool.free_length + 0.02)
    res = p.simulate(None, 0.5)
    assert not res["in_contact"].any()
    assert np.all(res["sensor_force"] == 0.0) and np.all(res["contact_force"] == 0.0)


def test_safety_stop_engages_beyond_the_stroke():
    # the stop is stiff (1e5 N/m) and the contact force is applied explicitly per step: a stop
    # contact needs a small step (documented in lambda_exu.plant)
    gap = ROBOT.tool.free_length - ROBOT.tool.stroke - 0.005  # 5 mm beyond the stroke
    p, _ = _press_plant(gap, step=1e-4)
    res = p.simulate(None, 0.3, record_period=1e-3)
    assert res["stop_engaged"][-1]
    assert res["sensor_force"][-1] == pytest.approx(ROBOT.tool.stiffness * ROBOT.tool.stroke)
    assert res["normal_force"][-1] > 2 * ROBOT.tool.stiffness * ROBOT.tool.stroke


def test_controller_sees_only_sensors(plant):
    seen: list[SensorReading] = []

    class Spy:
        sample_time = 2e-3

        def __call__(self, reading):
            seen.append(reading)
            return np.zeros(2)

    plant.simulate(Spy(), 0.02)
    assert len(seen) == 10  # 0, 2, ..., 18 ms
    assert {f.name for f in fields(seen[0])} == {"t", "s", "s_dot", "strain", "force"}
    assert all(type(r) is SensorReading for r in seen)
    assert seen[0].strain.shape == (len(ROBOT.sensors.gauge_positions),)


def test_drive_saturation_is_applied_and_counted(plant):
    res = plant.simulate(HoldController((1000.0, 0.0), until=0.01), 0.02)
    assert res.meta["saturated_samples"] == 10
    assert np.max(np.abs(res["u_applied"][:, 0])) == ROBOT.slider1.force_limit
    assert res["u_command"][0, 0] == 1000.0


def test_pd_hold_keeps_the_pose(plant):
    res = plant.simulate(PDController(plant.s0), 0.5)
    np.testing.assert_allclose(res["E"][-1], plant.pose.E, atol=1e-9)


def test_noise_is_seeded():
    robot = ROBOT.replace(sensors={"encoder_noise": 1e-5, "strain_noise": 1e-7, "seed": 3})
    p = LambdaPlant(robot)
    a = p.simulate(None, 0.01)["sensor_s"]
    b = p.simulate(None, 0.01)["sensor_s"]
    np.testing.assert_array_equal(a, b)
    assert 2e-6 < np.std(a[:, 0] - a[0, 0] + np.mean(a[:, 0] - a[0, 0])) < 5e-5


def test_failed_run_keeps_its_time_series(plant):
    class Bad:
        sample_time = 1e-3

        def __call__(self, reading):
            return np.array([np.nan, 0.0]) if reading.t > 0.05 else np.zeros(2)

    with pytest.raises(SimulationError) as err:
        plant.simulate(Bad(), 0.2)
    e = err.value
    assert e.reason == "controller error" and 0.05 <= e.time <= 0.052
    assert e.result is not None and e.result.t.size >= 50 and np.all(np.isfinite(e.result["E"]))
    assert "0.05" in str(e)


def test_constraint_drift_is_detected():
    p = LambdaPlant(ROBOT, options=PlantOptions(integrator="trapezoidal", loop_tolerance=1e-12))
    with pytest.raises(SimulationError) as err:
        p.simulate(HoldController((20.0, -10.0), until=0.1), 0.5)
    assert err.value.reason == "constraint violated"


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"s0": (0.3, 1.1)}, "s"),
        ({"s0": (0.6, 0.3)}, "s"),
        ({"options": "step"}, "step_size"),
    ],
)
def test_bad_input(kwargs, name):
    with pytest.raises(ParameterError) as err:
        if kwargs.get("options") == "step":
            PlantOptions(step_size=0.0)
        else:
            LambdaPlant(ROBOT, **kwargs)
    assert name in err.value.name


def test_wall_inside_robot_at_start_is_refused(plant):
    with pytest.raises(ParameterError, match="wall"):
        LambdaPlant(ROBOT, wall=Wall(point=(0.0, 0.3), normal=(0.0, -1.0)))


def test_leaving_the_rail_is_a_limit_hit(plant):
    with pytest.raises(SimulationError) as err:
        plant.simulate(HoldController((150.0, 150.0)), 2.0)
    assert err.value.reason == "limit hit" and "carriage 2" in str(err.value)
    assert err.value.result.t.size > 10


def test_bad_sample_time(plant):
    with pytest.raises(ParameterError, match="sample_time"):
        plant.simulate(HoldController(sample_time=0.0), 0.1)
    with pytest.raises(ParameterError, match="t_end"):
        plant.simulate(None, -1.0)
