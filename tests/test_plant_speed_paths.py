"""The plant's fast paths equal the straightforward ones: the per-step truth, the vectorized
post-run truth, the cheap pin markers, the start-state option and the sample instants.

No timing here: speed is checked by ``lambda-exu bench --only plant``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lambda_exu.plant as plant_module
from fem_data.errors import ParameterError
from fem_data.parameters import Wall, default_robot
from lambda_exu.plant import HoldController, LambdaPlant, PDController, PlantOptions

ROBOT = default_robot()
TOL = 1e-12


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def _truth_reference(self: LambdaPlant, q: np.ndarray, v: np.ndarray) -> dict:
    """The straightforward numpy version of :meth:`LambdaPlant.truth_from_coordinates` (the test oracle),
    written independently of the plant's output map (:mod:`lambda_exu.outputs`).

    Returns a dictionary with ``s``, ``s_dot`` (2,), ``E``, ``E_dot`` (2,) in m and m/s, ``tip_angle``,
    ``tip_rate`` (rad, rad/s), ``q_long``, ``q_short`` (elastic coordinates), ``strain`` (gauges),
    ``loop_residual`` (m, distance of the two C points).
    """
    x = self._ref + q
    s = np.array([x[i] for i in self.i_slider_x])
    s_dot = np.array([v[i] for i in self.i_slider_x])
    lv, sv = self._long_view, self._short_view
    pl, phl = x[lv.frame][[0, 1]], x[lv.frame][5]
    vl, wl = v[lv.frame][[0, 1]], v[lv.frame][5]
    ql, qld = x[lv.modal], v[lv.modal]
    R = _rot(phl)
    rE = self._E_ref + self._E_rows @ ql
    E = pl + R @ rE
    vE_local = self._E_rows @ qld
    E_dot = vl + wl * np.array([-(R @ rE)[1], (R @ rE)[0]]) + R @ vE_local
    tip_angle = phl + float(self._E_rz_row @ ql)
    tip_rate = wl + float(self._E_rz_row @ qld)
    C_long = pl + R @ (self._C_long_ref + self._C_long_rows @ ql)
    ps, phs = x[sv.frame][[0, 1]], x[sv.frame][5]
    qs = x[sv.modal]
    C_short = ps + _rot(phs) @ (self._C_short_ref + self._C_short_rows @ qs)
    return {
        "s": s, "s_dot": s_dot, "E": E, "E_dot": E_dot, "tip_angle": tip_angle, "tip_rate": tip_rate,
        "q_long": ql.copy(), "q_short": qs.copy(), "strain": self._gauges @ ql,
        "loop_residual": float(np.linalg.norm(C_long - C_short)), "alpha1": phl, "alpha2": phs,
        "q_long_dot": qld.copy(),
    }


@pytest.fixture(scope="module")
def plant() -> LambdaPlant:
    return LambdaPlant(ROBOT)


@pytest.fixture(scope="module")
def moving_run(plant):
    return plant.simulate(HoldController((10.0, -5.0), until=0.1), 0.3)


def _random_states(plant, n, seed=0):
    rng = np.random.default_rng(seed)
    Q = rng.normal(0.0, 0.05, (n, plant.n_ode2))
    V = rng.normal(0.0, 0.5, (n, plant.n_ode2))
    return Q, V


def _assert_truth_equal(fast, ref):
    assert set(fast) == set(ref)
    for key in ref:
        np.testing.assert_allclose(np.asarray(fast[key], dtype=float), np.asarray(ref[key], dtype=float),
                                   rtol=0, atol=TOL, err_msg=key)
        assert np.shape(fast[key]) == np.shape(ref[key]), key


def test_truth_from_coordinates_equals_reference(plant, moving_run):
    Q, V = _random_states(plant, 20)
    Q = np.vstack([Q, moving_run["coordinates"][::30]])
    V = np.vstack([V, moving_run["velocities"][::30]])
    for q, v in zip(Q, V, strict=True):
        _assert_truth_equal(plant.truth_from_coordinates(q, v), _truth_reference(plant, q, v))


def test_truth_arrays_equal_reference(plant):
    Q, V = _random_states(plant, 15, seed=1)
    arrays = plant._truth_arrays(Q, V)
    for j, (q, v) in enumerate(zip(Q, V, strict=True)):
        ref = _truth_reference(plant, q, v)
        for key in ("s", "s_dot", "E", "E_dot", "tip_angle", "tip_rate", "q_long", "q_short", "strain",
                    "loop_residual"):
            np.testing.assert_allclose(arrays[key][j], ref[key], rtol=0, atol=TOL, err_msg=key)
        np.testing.assert_allclose(arrays["alpha"][j], (ref["alpha1"], ref["alpha2"]), rtol=0, atol=TOL)


def test_recorded_truth_equals_reference_of_recorded_state(plant, moving_run):
    res = moving_run
    assert res.ok and np.ptp(res["s"][:, 0]) > 1e-3
    l0 = ROBOT.tool.free_length
    for j in range(0, res.t.size, 7):
        ref = _truth_reference(plant, res["coordinates"][j], res["velocities"][j])
        for key in ("s", "s_dot", "E", "E_dot", "tip_angle", "q_long", "q_short", "strain", "loop_residual"):
            np.testing.assert_allclose(res[key][j], ref[key], rtol=0, atol=TOL, err_msg=key)
        np.testing.assert_allclose(res["alpha"][j], (ref["alpha1"], ref["alpha2"]), rtol=0, atol=TOL)
        d = np.array([np.cos(ref["tip_angle"]), np.sin(ref["tip_angle"])])
        np.testing.assert_allclose(res["tip"][j], ref["E"] + l0 * d, rtol=0, atol=TOL)
        # noise-free sensors are the truth
        np.testing.assert_allclose(res["sensor_s"][j], ref["s"], rtol=0, atol=TOL)
        np.testing.assert_allclose(res["sensor_strain"][j], ref["strain"], rtol=0, atol=TOL)
    assert not res["in_contact"].any() and np.all(res["contact_force"] == 0.0)


def test_with_a_wall_the_recorded_contact_is_the_contact_model(plant):
    from lambda_exu.contact import contact_force

    pose = plant.pose
    d = (pose.E - pose.A) / np.linalg.norm(pose.E - pose.A)
    wall = Wall(point=tuple(pose.E + (ROBOT.tool.free_length - 0.01) * d), normal=tuple(-d), stiffness=1e5,
                friction=0.1)
    p = LambdaPlant(ROBOT, wall=wall, options=PlantOptions(lock_sliders=True), bodies=(plant.long_body,
                                                                                       plant.short_body))
    res = p.simulate(None, 0.05)
    assert res["in_contact"].all()
    for j in range(0, res.t.size, 10):
        tr = _truth_reference(p, res["coordinates"][j], res["velocities"][j])
        dj = np.array([np.cos(tr["tip_angle"]), np.sin(tr["tip_angle"])])
        c = contact_force(ROBOT.tool, wall, tr["E"], tr["E_dot"], dj, tr["tip_rate"] * np.array([-dj[1], dj[0]]))
        np.testing.assert_allclose(res["contact_force"][j], c.force, rtol=1e-9, atol=TOL)
        np.testing.assert_allclose(res["tip"][j], c.tip, rtol=0, atol=TOL)
        assert res["sensor_force"][j] == pytest.approx(c.sensor_force, rel=1e-9, abs=TOL)


def test_frame_node_pin_markers_equal_mesh_point_markers(plant, monkeypatch):
    """Pins A and B on the frame nodes (cheap) give the same motion as on the mesh points."""
    ctrl = HoldController((10.0, -5.0), until=0.05)
    fast = plant.simulate(ctrl, 0.1)
    monkeypatch.setattr(plant_module, "_frame_or_point_marker", lambda mbs, h, name: h.position_marker(mbs, name))
    slow_plant = LambdaPlant(ROBOT, bodies=(plant.long_body, plant.short_body))
    slow = slow_plant.simulate(ctrl, 0.1)
    np.testing.assert_allclose(fast["coordinates"], slow["coordinates"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast["E"], slow["E"], rtol=0, atol=1e-12)


def test_initial_modal_deflection(plant):
    q0 = plant.modal_deflection(0.005, "fixed 1")
    tr0 = plant.truth_from_coordinates(q0, np.zeros(plant.n_ode2))
    assert tr0["loop_residual"] < 1e-12  # a fixed-interface mode keeps the joints
    res = plant.simulate(PDController(plant.s0), 0.2, initial_coordinates=q0)
    assert res.ok
    np.testing.assert_array_equal(res["coordinates"][0], q0)
    assert np.ptp(res["E"][:, 1]) > 1e-4  # it vibrates
    # the next run starts from rest again unless told otherwise
    rest = plant.simulate(None, 0.01)
    np.testing.assert_array_equal(rest["coordinates"][0], np.zeros(plant.n_ode2))
    with pytest.raises(ParameterError, match="initial_coordinates"):
        plant.simulate(None, 0.01, initial_coordinates=np.zeros(3))
    with pytest.raises(ParameterError, match="mode"):
        plant.modal_deflection(0.01, "fixed 99")


def test_sample_instants_are_robust_to_time_round_off():
    """With small steps Exudyn's accumulated time drifts by round-off; samples still come every Ts."""
    p = LambdaPlant(ROBOT, options=PlantOptions(step_size=5e-5))
    seen = []

    class Spy:
        sample_time = 1e-3

        def __call__(self, reading):
            seen.append(reading.t)
            return np.zeros(2)

    res = p.simulate(Spy(), 0.03)
    t = np.asarray(seen)
    assert t.size == 30
    np.testing.assert_array_equal(t, np.arange(30) * 1e-3)  # the nominal instants k Ts
    np.testing.assert_array_equal(res.t, np.arange(31) * 1e-3)


def test_a_push_until_a_sample_instant_ends_there_at_any_step_size():
    """HoldController(until=0.1) stops at the sample t = 0.1 s also with small steps (Exudyn's time is
    then a little below 0.1)."""
    for h in (1e-4, 5e-5):
        p = LambdaPlant(ROBOT, options=PlantOptions(step_size=h))
        res = p.simulate(HoldController((10.0, -5.0), until=0.01), 0.012)
        np.testing.assert_array_equal(res["u_applied"][:, 0], [10.0] * 10 + [0.0] * 3)


def test_solver_statistics_in_meta(moving_run):
    meta = moving_run.meta
    assert meta["steps"] == 300
    assert meta["newton_iterations"] >= meta["steps"] and meta["jacobians"] >= 1


def test_newton_options_validated():
    with pytest.raises(ParameterError, match="newton_relative_tolerance"):
        PlantOptions(newton_relative_tolerance=0.0)
    with pytest.raises(ParameterError, match="newton_absolute_tolerance"):
        PlantOptions(newton_absolute_tolerance=float("nan"))


def test_plant_benchmark_reports_its_keys():
    """The benchmark's contract (no speed assertion: the machine is shared; the goal is checked by running it)."""
    from lambda_exu.commands import bench

    res = bench.run_benchmarks(ROBOT, ["plant"], repeat=1)["plant"]
    for key in bench.PLANT_HEADLINE + ("plant_python_pd_cpu_s_per_s", "plant_cpp_pd_cpu_s_per_s", "hook_share_cpu",
                                       "newton_iterations_per_step", "jacobians_per_step", "meets_goal"):
        assert key in res, key
    assert res["plant_python_pd_s_per_s"] > 0 and res["plant_cpp_pd_s_per_s"] > 0
    assert res["realtime_factor_python_pd"] == pytest.approx(1.0 / res["plant_python_pd_s_per_s"])
    assert res["hook_share"] < 1.0
    assert res["steps"] == 1000 and res["end_effector_motion_m"] > 1e-3  # it moved
    # the same motion with the PD in Python (1 ms ZOH) and in C++: close, not equal
    assert res["final_E_python_vs_cpp_m"] < 1e-3
    # same Newton work per step: the hook adds Python time only
    assert res["newton_iterations_per_step"] == pytest.approx(res["cpp_newton_iterations_per_step"], rel=0.05)


@pytest.mark.slow
def test_scalar_contact_equals_contact_force():
    """The contact law on floats (what the hook calls) equals its numpy wrapper contact_force in every branch."""
    from lambda_exu.contact import ContactLaw, contact_force

    tool = ROBOT.tool
    rng = np.random.default_rng(7)
    branches = set()
    for wall in (Wall(point=(0.4, 0.8), normal=(0.1, -1.0), stiffness=1e5, damping=50.0, friction=0.1),
                 Wall(point=(0.4, 0.8), normal=(0.0, -2.0), stiffness=3e3, damping=500.0, friction=0.5)):
        n = np.asarray(wall.unit_normal)
        for _ in range(3000):
            phi = rng.uniform(0.0, 2 * np.pi)
            d = np.array([np.cos(phi), np.sin(phi)])
            # put E so that the unloaded tip lies between 5 cm outside and 5 cm inside the wall
            E = np.asarray(wall.point) + rng.uniform(-0.3, 0.3) * np.array([-n[1], n[0]]) \
                - tool.free_length * d + rng.uniform(-0.05, 0.05) * n
            E_dot = rng.normal(0.0, 0.5, 2)
            rate = rng.normal(0.0, 3.0)
            d_dot = rate * np.array([-d[1], d[0]])
            ref = contact_force(tool, wall, E, E_dot, d, d_dot)
            fast = ContactLaw(tool, wall)(*E, *E_dot, *d, *d_dot)
            branches.add((ref.in_contact, ref.stop_engaged, ref.normal_force == 0.0))
            assert fast.in_contact == ref.in_contact and fast.stop_engaged == ref.stop_engaged
            for key in ("compression", "sensor_force", "normal_force", "moment"):
                assert getattr(fast, key) == pytest.approx(getattr(ref, key), rel=1e-12, abs=TOL), key
            np.testing.assert_allclose(fast.force, ref.force, rtol=1e-12, atol=TOL)
            np.testing.assert_allclose(fast.tip, ref.tip, rtol=0, atol=TOL)
    # apart, in contact, safety stop, and damping clamped to zero force were all exercised
    assert {(False, False, True), (True, False, False), (True, True, False), (True, False, True)} <= branches


def test_run_compiled_starts_from_zero_drive_forces(plant):
    """run_compiled has no controller: a force left in the drives by a previous simulate() is reset."""
    plant.simulate(HoldController((50.0, -50.0)), 0.01)
    out = plant.run_compiled(0.05)
    assert out["ok"] and out["steps"] == 50
    np.testing.assert_allclose(out["truth"]["s"], plant.s0, rtol=0, atol=1e-12)  # at rest, nothing pushes
    q0 = plant.modal_deflection(0.005)
    moved = plant.run_compiled(0.05, initial_coordinates=q0)
    assert np.abs(moved["truth"]["E"] - plant.pose.E).max() > 1e-4


def test_a_shared_plant_gives_a_fresh_plants_results_bit_for_bit():
    """shared_plant keeps one plant per arguments; a reused plant's runs equal a fresh plant's exactly (a wall, so
    the contact loads are reset too; a push, so the drives are)."""
    from lambda_exu.kinematics import rigid_pose
    from lambda_exu.plant import shared_plant

    pose = rigid_pose(ROBOT, *ROBOT.s_nominal)
    d = (pose.E - pose.A) / np.linalg.norm(pose.E - pose.A)
    wall = Wall(point=tuple(pose.E + (ROBOT.tool.free_length - 0.005) * d), normal=tuple(-d), stiffness=1e5,
                friction=0.1)  # the tool pressed from the start
    first = shared_plant(ROBOT, wall=wall)
    assert shared_plant(ROBOT, wall=wall) is first
    assert shared_plant(ROBOT) is not first
    push = HoldController([30.0, 30.0], until=0.1)
    runs = [first.simulate(push, 0.3), first.simulate(PDController(first.s0), 0.2), first.simulate(push, 0.3)]
    fresh = LambdaPlant(ROBOT, wall=wall).simulate(push, 0.3)
    assert fresh["in_contact"].any()
    for run in (runs[0], runs[2]):
        assert run.meta["status"] == fresh.meta["status"]
        assert set(run.data) == set(fresh.data)
        for key, value in fresh.data.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(run.data[key], value, err_msg=key)
    # the nonlinear formulation is never shared
    opts = PlantOptions(formulation="nonlinear")
    assert plant_module.shared_plant(ROBOT, options=opts) is not plant_module.shared_plant(ROBOT, options=opts)


def test_a_shared_plant_serves_robots_that_differ_in_sensor_noise_only():
    """Robots that differ only in their sensors' noise, quantization and seed share one plant (its build does not
    read them), which runs with the sensors of the robot it was asked for: the same bits as a fresh plant of that
    robot; other gauge positions make another plant."""
    from fem_data.parameters import SENSOR_PRESETS
    from lambda_exu.plant import shared_plant

    noisy = [ROBOT.replace(sensors={**SENSOR_PRESETS["realistic"], "seed": seed}) for seed in (11, 12)]
    first = shared_plant(ROBOT)
    for robot in noisy:
        plant = shared_plant(robot)
        assert plant is first and plant.robot is robot
        push = HoldController([30.0, 30.0], until=0.1)
        run, fresh = plant.simulate(push, 0.2), LambdaPlant(robot).simulate(push, 0.2)
        for key, value in fresh.data.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(run.data[key], value, err_msg=key)
    assert not np.array_equal(shared_plant(noisy[0]).simulate(None, 0.05)["sensor_s"],
                              shared_plant(noisy[1]).simulate(None, 0.05)["sensor_s"])  # each its own noise
    moved = ROBOT.replace(sensors={"gauge_positions": (0.12, 0.25, 0.45)})
    assert shared_plant(moved) is not first


def _moment_generalized_forces(plant: LambdaPlant, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At the coordinates ``q``: the generalized forces of a unit moment about z at E applied (a) as a torque on a
    MarkerSuperElementRigid at E (the contact moment's former implementation) and (b) as the plant applies it."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    mbs = plant.mbs
    torque = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=plant.long.rigid_marker(mbs, "E"), loadVector=[0, 0, 0]))
    mbs.Assemble()
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, plant._settings(0.01))
    n = plant.n_ode2

    def rhs() -> np.ndarray:
        mbs.systemData.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Current)
        solver.ComputeODE2RHS(mbs)
        return np.array(solver.GetSystemResidual())[:n]

    zero = rhs()
    mbs.SetLoadParameter(torque, "loadVector", [0.0, 0.0, 1.0])
    marker = rhs() - zero
    mbs.SetLoadParameter(torque, "loadVector", [0.0, 0.0, 0.0])
    mbs.SetObjectParameter(plant.contact_moment_object, "forceVector", plant.contact_moment_row)
    ours = rhs() - zero
    mbs.SetObjectParameter(plant.contact_moment_object, "forceVector", [0.0] * len(plant.contact_moment_row))
    return marker, ours


@pytest.mark.parametrize("method", ["craig-bampton", "modal"])
def test_the_contact_moment_is_the_rigid_marker_torque(method):
    """The contact moment at E as generalized forces (an ObjectGenericODE2 force vector: M on the long frame's
    rotation, M psi_rz(E) on its modal coordinates) equals a torque on a rigid marker at E, deformed and rotated."""
    robot = ROBOT.replace(reduction={"method": method})
    plant = LambdaPlant(robot, wall=Wall(point=(0.4, 0.8), normal=(0.0, -1.0)))
    rng = np.random.default_rng(3)
    view = plant._long_view
    for k in range(3):
        q = np.zeros(plant.n_ode2)
        q[view.modal] = rng.normal(0.0, 0.01, view.modal.stop - view.modal.start) * (k > 0)
        q[view.frame.start + 5] = 0.3 * (k > 1)
        marker, ours = _moment_generalized_forces(plant, q)
        np.testing.assert_allclose(ours, marker, rtol=0, atol=1e-11 * np.abs(marker).max())
        assert np.abs(marker).max() > 0.5
