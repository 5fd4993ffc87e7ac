"""The controller's float fast paths give the numbers of their numpy reference paths."""

from __future__ import annotations

import numpy as np
import pytest

from control.feedforward import _TipInverse
from control.models import flexible_model, rigid_model
from control.position import PositionController, PositionOptions
from control.setpoints import Setpoint
from control.trajectory import line_trajectory
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose

ROBOT = default_robot()
E0 = rigid_pose(ROBOT, *ROBOT.s_nominal).E
RNG = np.random.default_rng(7)


def _states(model, count=6):
    for _ in range(count):
        q_i = model.initial_state(ROBOT.s_nominal) + RNG.normal(0.0, 0.01, model.n_i)
        yield q_i, RNG.normal(0.0, 0.3, model.n_i)


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_evaluate_list_equals_evaluate(make):
    model = make(ROBOT)
    for q_i, q_i_dot in _states(model):
        terms = model.evaluate(q_i, q_i_dot)
        q, flat = model.evaluate_list(q_i.tolist(), q_i_dot.tolist())
        assert q == terms.q.tolist()
        assert flat == terms.flat_list == terms._flat.tolist()
        # given q_d, the same terms
        again = model.evaluate(q_i, q_i_dot, terms.q[model.n_i:])
        assert again.flat_list == flat
        np.testing.assert_array_equal(again.M_bar, terms.M_bar)


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
@pytest.mark.parametrize("compensate", [True, False])
def test_law_fast_paths_equal_reference(make, compensate):
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.1)
    c = PositionController(make(ROBOT), traj, options=PositionOptions(disturbance_compensation=compensate))
    law = c.law
    d = 0.37  # m/s², a nonzero estimate of the model's q_e acceleration error
    for (q_i, q_i_dot), t in zip(_states(c.model), (0.05, 0.12, 0.2, 0.3, 0.45, 0.6), strict=True):
        terms = c.model.evaluate(q_i, q_i_dot)
        x_d, v_d, a_d = traj.sample(t)
        qe_d, qed_d = (3e-3, -0.02) if c.model.flexible else (0.0, 0.0)
        v = law.desired_acceleration(terms, q_i, q_i_dot, x_d, v_d, a_d, qe_d, qed_d)
        v_ref = law.desired_acceleration_reference(terms, q_i, q_i_dot, x_d, v_d, a_d, qe_d, qed_d)
        np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
        fast, ref = law.solve(terms, v_ref, d), law.solve_reference(terms, v_ref, d)
        np.testing.assert_allclose(fast.u, ref.u, rtol=1e-11, atol=1e-9)
        np.testing.assert_allclose(fast.q_i_ddot, ref.q_i_ddot, rtol=1e-11, atol=1e-12)
        # the whole law (set point in, input out) is the composition of the two
        whole = law(terms, q_i, q_i_dot, Setpoint(x_d, v_d, a_d, qe_d, qed_d), d)
        np.testing.assert_array_equal(whole.u, law.solve(terms, v, d).u)
        if c.model.flexible:
            # the model's q_e acceleration: row 3 of eq. (6) under the clipped input, without the compensation
            lim = [ROBOT.slider1.force_limit, ROBOT.slider2.force_limit]
            expected = terms.q_i_ddot(np.clip(fast.u, np.negative(lim), lim))
            np.testing.assert_allclose(fast.q_i_ddot, expected, rtol=1e-10, atol=1e-12)
            # the compensation changes u exactly when it is on
            plain = law.solve(terms, v_ref, 0.0).u
            assert (np.linalg.norm(plain - fast.u) > 1e-6) == compensate


def test_feedforward_sample_equals_reference():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.1)
    ff = PositionController(flexible_model(ROBOT), traj).feedforward
    assert ff is not None
    for t in np.concatenate([[-1.0, 0.0, ff.t0, ff.t[-1], 5.0], RNG.uniform(0.0, 0.8, 50)]):
        fast, ref = ff.sample(t), ff._sample_reference(t)
        for a, b in zip(fast, ref, strict=True):
            np.testing.assert_array_equal(a, b)


def _node_reference(prob, k, qe, qed, qedd, s):
    """The tip-inverse node residual on ModelTerms arrays (the former implementation)."""
    tip = prob.tip
    xd0, xd1 = prob.x_d[k]
    s0, s1 = s
    for _ in range(8):
        tm = tip.evaluate(np.array([s0, s1, qe]), np.zeros(3))
        (x0, x1), J = tm.x.tolist(), tm.J.tolist()
        a, b, c, d = J[0][0], J[0][1], J[1][0], J[1][1]
        det = a * d - b * c
        r0, r1 = x0 - xd0, x1 - xd1
        ds0, ds1 = (d * r0 - b * r1) / det, (-c * r0 + a * r1) / det
        s0, s1 = s0 - ds0, s1 - ds1
        if abs(ds0) + abs(ds1) < 1e-9:
            break
    v0, v1 = prob.v_d[k]
    w0, w1 = v0 - J[0][2] * qed, v1 - J[1][2] * qed
    sd0, sd1 = (d * w0 - b * w1) / det, (-c * w0 + a * w1) / det
    tm = tip.evaluate(np.array([s0, s1, qe]), np.array([sd0, sd1, qed]))
    J = tm.J.tolist()
    a, b, c, d = J[0][0], J[0][1], J[1][0], J[1][1]
    det = a * d - b * c
    jd0, jd1 = tm.J_dot_q_dot.tolist()
    a0, a1 = prob.a_d[k]
    w0, w1 = a0 - J[0][2] * qedd - jd0, a1 - J[1][2] * qedd - jd1
    sdd0, sdd1 = (d * w0 - b * w1) / det, (-c * w0 + a * w1) / det
    Mb = tm.M_bar
    res = Mb[2, 0] * sdd0 + Mb[2, 1] * sdd1 + Mb[2, 2] * qedd - tm.f_bar[2]
    return float(res), [s0, s1], float(tm.q[3])


def test_tip_inverse_node_equals_reference():
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.0)
    t = np.linspace(0.0, 0.4, 21)
    x_d, v_d, a_d = (np.asarray(v, dtype=float) for v in traj.sample(t))
    prob = _TipInverse(flexible_model(ROBOT), x_d, v_d, a_d, 0.02)
    s = list(ROBOT.s_nominal)
    for k in range(len(t)):
        args = (k, float(RNG.normal(0.0, 0.01)), float(RNG.normal(0.0, 0.1)), float(RNG.normal(0.0, 1.0)))
        fast, ref = prob.node(*args, s), _node_reference(prob, *args, s)
        assert fast == ref
        s = fast[1]


@pytest.mark.parametrize("flexible", [True, False])
@pytest.mark.parametrize("name", ["projected", "closure"])
def test_compiled_model_functions_equal_the_python_ones(flexible, name):
    """The numba-compiled model functions (control.compiled) give the Python functions' numbers, bit for bit."""
    from control._derivation import _compiled, generated_code
    from control.compiled import compiled_function, numba_enabled

    if not numba_enabled():
        pytest.skip("numba not installed or LAMBDA_EXU_NUMBA=0")
    fast = compiled_function(flexible, name, generated_code(flexible)["sources"][name])
    assert fast is not None
    slow = _compiled(flexible)[name]
    model = (flexible_model if flexible else rigid_model)(ROBOT)
    p = model.parameters
    for _ in range(300):
        q_i = model.initial_state(ROBOT.s_nominal) + RNG.normal(0.0, 0.01, model.n_i)
        q = model._closure_list(q_i.tolist())[0]
        if name == "closure":
            args = (q, p)
        else:
            args = (q, RNG.normal(0.0, 1.0, model.n_i).tolist(), p)
        assert fast(*args) == slow(*args)


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
@pytest.mark.parametrize("disturbance", [True, False])
def test_kalman_float_path_equals_reference(make, disturbance):
    """KalmanEstimator.update (floats) against update_reference (numpy), sample by sample from one state."""
    from control.kalman import KalmanEstimator, KalmanOptions
    from lambda_exu.sensors import SensorReading

    model = make(ROBOT)
    fast = KalmanEstimator(model, 1e-3, ROBOT.sensors, KalmanOptions(disturbance=disturbance))
    ref = KalmanEstimator(model, 1e-3, ROBOT.sensors, KalmanOptions(disturbance=disturbance))
    q_ddot = None
    for k in range(200):
        reading = SensorReading(t=k * 1e-3, s=np.asarray(ROBOT.s_nominal) + RNG.normal(0.0, 1e-3, 2),
                                s_dot=RNG.normal(0.0, 0.1, 2), strain=RNG.normal(0.0, 1e-5, 3), force=0.0)
        a, b = fast.update(reading, q_ddot), ref.update_reference(reading, q_ddot)
        for x, y in ((a.q_i, b.q_i), (a.q_i_dot, b.q_i_dot)):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-15)
        assert a.q_e_raw == pytest.approx(b.q_e_raw, rel=1e-12, abs=1e-18)
        assert a.qe_ddot_error == pytest.approx(b.qe_ddot_error, rel=1e-12, abs=1e-15)
        if k:
            np.testing.assert_allclose(fast.innovation, ref.innovation, rtol=1e-9, atol=1e-15)
        fast._z = list(ref._z)  # the next step from the same state
        q_ddot = tuple(RNG.normal(0.0, 1.0, model.n_i))


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_contact_compensation_float_path_equals_reference(make):
    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.1)
    law = PositionController(make(ROBOT), traj).law
    for q_i, q_i_dot in _states(law.model):
        terms = law.model.evaluate(q_i, q_i_dot)
        Q = RNG.normal(0.0, 2.0, law.model.n_i)
        np.testing.assert_allclose(law.contact_compensation(terms, Q), law.contact_compensation_reference(terms, Q),
                                   rtol=1e-11, atol=1e-11)


def test_solve_small_equals_numpy_solve():
    from control.models import solve_small

    for n in (2, 3):
        for _ in range(200):
            A = RNG.normal(size=(n, n)) + n * np.eye(n)
            b = RNG.normal(size=n)
            np.testing.assert_allclose(solve_small(A, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-13)
        with pytest.raises(np.linalg.LinAlgError):
            solve_small(np.zeros((n, n)), np.ones(n))


def test_blend7_float_path_equals_the_array_path():
    from control.trajectory import blend7

    for tau in [*RNG.uniform(-0.5, 1.5, 2000).tolist(), 0.0, 1.0, 0.5]:
        fast, ref = blend7(float(tau)), blend7(np.float64(tau))
        assert [float(v) for v in fast] == [float(v) for v in ref]


def test_velocity_correction_float_path_equals_reference():
    from types import SimpleNamespace

    from control.impedance import ImpedanceOptions
    from control.setpoints import SurfaceSetpoints

    sp = SurfaceSetpoints(flexible_model(ROBOT), None, ImpedanceOptions(), 1e-3)
    for _ in range(500):
        state = SimpleNamespace(theta=float(RNG.uniform(-np.pi, np.pi)))
        e_v = RNG.normal(0.0, 0.05, 2)
        np.testing.assert_allclose(sp.velocity_correction(state, e_v), sp.velocity_correction_reference(state, e_v),
                                   rtol=1e-12, atol=1e-15)


def test_the_fast_estimate_constructor_makes_the_dataclass():
    from control.estimation import EstimatedState, make_estimate

    a = make_estimate(0.1, np.ones(3), np.zeros(3), 2e-3, 0.5)
    b = EstimatedState(0.1, a.q_i, a.q_i_dot, 2e-3, 0.5)
    assert type(a) is EstimatedState and vars(a) == vars(b)
    assert make_estimate(0.1, a.q_i, a.q_i_dot, 2e-3).qe_ddot_error == 0.0
    with pytest.raises(AttributeError):
        a.t = 1.0  # still frozen


def test_kept_feedforward_drive_forces_equal_a_fresh_computation():
    """feedforward_drive_forces keeps its result per process: the same numbers as computing it again for a robot
    that differs only in its sensors' noise, and copies (a caller's change does not reach the next call)."""
    from control.trajectory import _feedforward_drive_forces, feedforward_drive_forces

    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.1)
    t, u = feedforward_drive_forces(ROBOT, traj)
    noisy = ROBOT.replace(sensors={"strain_noise": 2e-6, "encoder_noise": 1e-5, "seed": 3})
    t_ref, u_ref = _feedforward_drive_forces(noisy, traj)
    u[:] = 0.0
    t2, u2 = feedforward_drive_forces(noisy, traj)
    np.testing.assert_array_equal(t2, t_ref)
    np.testing.assert_array_equal(u2, u_ref)
    assert np.abs(u_ref).max() > 1.0


def _impedance_inputs(law, model, terms, q_i, q_i_dot, touching):
    """Random but consistent inputs of control.laws.impedance_sample_floats at one model state."""
    F, ix = terms.flat_list, model._index
    a = lambda name, k: tuple(F[ix[name][0]:ix[name][0] + k])  # noqa: E731
    jc = tuple(F[ix["J_c"][0] + 9:ix["J_c"][0] + 12])
    sp = tuple(RNG.normal(0.0, 0.05, 8).tolist())
    KP, KD, KE = law._gains4
    w, da0, da1, dq0, dq1 = RNG.normal(0.0, 1.0, 5).tolist()
    Fc0, Fc1 = RNG.normal(0.0, 2.0, 2).tolist()
    x0, x1 = a("x", 2)
    return (x0, x1, a("J", 6), a("J_dot_q_dot", 2), a("M_bar", 9), a("f_bar", 3), jc, KP, KD, KE,
            law._force_limits, float(q_i[2]), *q_i_dot.tolist(), sp, 0.37, True, touching, True, w, da0, da1, dq0,
            dq1, Fc0, Fc1)


@pytest.mark.parametrize("touching", [True, False])
def test_impedance_sample_equals_the_numpy_reference(touching):
    """The flexible impedance controller's per-sample arithmetic (control.laws.impedance_sample_floats, and its
    numba compilation) against the same equations in numpy: eq. (10) by the law's reference paths, J_E by outer
    products, Q = J_E^T F_c, its compensation and M_bar^-1 (f_bar + B_bar u_sat + Q) by np.linalg.solve."""
    from control.laws import impedance_sample, impedance_sample_floats

    traj = line_trajectory(ROBOT, E0, E0 + [0.2, 0.0], 0.4, t_start=0.1)
    law = PositionController(flexible_model(ROBOT), traj, options=PositionOptions(disturbance_compensation=True)).law
    model = law.model
    compiled = impedance_sample()
    for q_i, q_i_dot in _states(model, 20):
        terms = model.evaluate(q_i, q_i_dot)
        args = _impedance_inputs(law, model, terms, q_i, q_i_dot, touching)
        out = impedance_sample_floats(*args)
        assert compiled(*args) == out  # numba (when enabled): the same operations, the same numbers
        sp = np.array(args[15])
        w, da, dq, F_c = args[20], np.array(args[21:23]), np.array(args[23:25]), np.array(args[25:27])
        v = law.desired_acceleration_reference(terms, q_i, q_i_dot, sp[0:2], sp[2:4], sp[4:6], sp[6], sp[7])
        u = law.solve_reference(terms, v, 0.37).u
        J_E = terms.J + w * (np.outer(da, terms.J_c[model.n_i]) + np.outer(dq, [0.0, 0.0, 1.0]))
        Q = J_E.T @ F_c if touching else np.zeros(3)
        if touching:
            u = u - law.contact_compensation_reference(terms, Q)
        u_sat = np.clip(u, -law._force_limits_arr, law._force_limits_arr)
        q_dd = np.linalg.solve(terms.M_bar, terms.f_bar + terms.B_bar @ u_sat + Q)
        np.testing.assert_allclose(out[0:2], u, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(out[2:5], Q, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out[5:8], q_dd, rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(np.reshape(out[8:14], (2, 3)), J_E if touching else np.zeros((2, 3)),
                                   rtol=1e-13, atol=1e-15)


def test_friction_sensitivity_float_path_equals_reference():
    """The online friction estimate's float path (ImpedanceController._adapt_friction) against its former numpy
    statement: the q_e row of np.linalg.solve(M_bar, [J_lever^T F_c, (J_E + J_lever)^T dF/dmu])."""
    from control.impedance import ImpedanceController, contact_force_estimate

    ctrl = ImpedanceController(flexible_model(ROBOT), 1.0, v_d=0.3)
    if ctrl._mu_observer is None:
        pytest.skip("the friction estimate is off by default")
    model = ctrl.model
    for q_i, q_i_dot in _states(model, 10):
        terms = model.evaluate(q_i, q_i_dot)
        beta = float(RNG.uniform(0.3, 1.2))
        d = np.array([np.sin(beta), np.cos(beta)])
        normal, v_path = np.array([0.0, -1.0]), np.array([0.3, 0.01])
        f, J_E = 1.2, terms.J + RNG.normal(0.0, 0.01, (2, 3))
        ctrl.mu_hat = mu = 0.05
        F_c = contact_force_estimate(f, d, normal, v_path, mu, ctrl.options.friction_velocity)
        ctrl._adapt_friction(f, d, normal, v_path, J_E, terms, F_c)
        dF = (contact_force_estimate(f, d, normal, v_path, mu + 0.01, ctrl.options.friction_velocity) - F_c) / 0.01
        lever = ctrl.l0 - min(max(f / ctrl.k, 0.0), ctrl.l0)
        dbeta = -(terms.J_c[model.n_i] + np.array([0.0, 0.0, ctrl.r]))
        J_lever = lever * np.outer([d[1], -d[0]], dbeta)
        lever_acc, s = np.linalg.solve(terms.M_bar, np.column_stack((J_lever.T @ F_c, (J_E + J_lever).T @ dF)))[2]
        assert ctrl._qe_lever == pytest.approx(lever_acc - mu * s, rel=1e-10, abs=1e-12)


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_kalman_step_compiled_equals_the_python_step(make):
    """The Kalman filter's generated step: numba's compilation (when enabled) and the Python function executed
    from the same source give the same numbers, bit for bit."""
    from control.kalman import KalmanEstimator

    est = KalmanEstimator(make(ROBOT), 1e-3, ROBOT.sensors)
    namespace: dict = {}
    exec(compile(est._step_source, "<kalman-step>", "exec"), namespace)  # noqa: S102 - the estimator's own source
    python = namespace["kalman_step"]
    n, ny = est._n, est.gain.shape[1]
    for _ in range(300):
        z = tuple(RNG.normal(0.0, 1e-2, est._nz).tolist())
        a = tuple(RNG.normal(0.0, 1.0, n).tolist())
        y = tuple(RNG.normal(0.0, 1e-2, ny).tolist())
        assert est._step(z, a, y) == python(z, a, y)


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_fused_evaluate_equals_the_two_step_path(make):
    """ControllerModel.evaluate with the closure's iteration and eqs. (1)-(9) in one numba call (when numba is
    enabled) gives the numbers of the closure iteration followed by the projected function, bit for bit."""
    model = make(ROBOT)
    for q_i, q_i_dot in _states(model, 200):
        q_list, _ = model._closure_list(q_i.tolist())
        terms = model.evaluate(q_i, q_i_dot)
        assert terms.q.tolist() == q_list
        assert terms.flat_list == list(model._projected(q_list, q_i_dot.tolist(), model.parameters))


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_fused_evaluate_equals_the_python_functions_bit_for_bit(make):
    """evaluate and evaluate_list (numba, when enabled: the closed-form start, the closure's iteration and eqs.
    (1)-(9) in one call writing into an array) give the bits of the plain Python functions (every float's hex,
    the signs of zeros included), and an unreachable pose still raises the Python path's error."""
    from control._derivation import _compiled
    from fem_data.errors import ParameterError

    model = make(ROBOT)
    python = _compiled(model.flexible)["projected"]
    for q_i, q_i_dot in _states(model, 300):
        q_list, _ = model._closure_list(q_i.tolist())
        ref = [float(v).hex() for v in python(q_list, q_i_dot.tolist(), model.parameters)]
        terms = model.evaluate(q_i, q_i_dot)
        assert [v.hex() for v in terms.q.tolist()] == [v.hex() for v in q_list]
        assert [float(v).hex() for v in terms.flat_list] == ref
        q, flat = model.evaluate_list(q_i.tolist(), q_i_dot.tolist())
        assert q == q_list and [float(v).hex() for v in flat] == ref
    far = model.initial_state((0.0, 3.0))  # the carriages too far apart: C unreachable
    with pytest.raises(ParameterError, match="unreachable"):
        model.evaluate(far, np.zeros(model.n_i))


def test_friction_sensitivity_compiled_equals_python():
    """The friction estimate's model terms: numba's compilation (when enabled) equals the Python function."""
    from control.laws import friction_sensitivity, friction_sensitivity_floats

    compiled = friction_sensitivity()
    model = flexible_model(ROBOT)
    for q_i, q_i_dot in _states(model, 50):
        F, ix = model.evaluate(q_i, q_i_dot).flat_list, model._index
        m, a = ix["M_bar"][0], ix["J_c"][0] + 9
        args = (tuple(F[m:m + 9]), tuple(F[a:a + 3]), 2.1, 0.08, *RNG.normal(0.0, 1.0, 2).tolist(),
                tuple(RNG.normal(0.0, 1.0, 6).tolist()), *RNG.normal(0.0, 2.0, 4).tolist())
        assert compiled(*args) == friction_sensitivity_floats(*args)


def _hex(values):
    return [float(v).hex() for v in values]


def test_blend_sigma_shortcut_equals_blend7_bit_for_bit():
    """control.setpoints._sigma (no blend7 call outside (0, 1)) gives blend7's σ, the sign of a zero included."""
    from control.setpoints import _sigma
    from control.trajectory import blend7

    us = [-1e300, -2.0, -1e-300, -0.0, 0.0, 1e-300, 1e-9, 0.25, 0.5, 1.0 - 1e-16, 1.0, 1.0 + 1e-16, 3.0, 1e300,
          *RNG.uniform(-0.5, 1.5, 300).tolist()]
    assert _hex(_sigma(u) for u in us) == _hex(float(blend7(u)[0]) for u in us)
    assert np.isnan(_sigma(float("nan"))) and np.isnan(float(blend7(float("nan"))[0]))


def test_known_path_sample_floats_once_per_time_equals_a_fresh_sample():
    """KnownSurfacePath.sample_floats keeps its last two samples: a repeated time gives the floats of a fresh call
    (as the known surface's set point samples it: t + dt and t at each sample)."""
    from control.setpoints import KnownSurfacePath, SpeedProfile

    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.2], SpeedProfile(0.3, 0.2, 0.15))
    fresh = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.2], SpeedProfile(0.3, 0.2, 0.15))
    ts = [0.0, 0.05, 0.2, 0.449, 0.45, 0.75, 0.8, 1.0, path.t_slide_end, 2.0, *RNG.uniform(0.0, 2.0, 200).tolist()]
    for t in ts:
        first = path.sample_floats(t)
        assert _hex(path.sample_floats(t)) == _hex(first) == _hex(fresh._sample_floats(t))
        assert _hex(path.sample_floats(np.float64(t))) == _hex(first)  # (another type: sampled, not kept)
    for t in np.arange(0.0, 2.0, 1e-3).tolist():
        for tt in (t + 1e-3, t, t + 1e-3):
            assert _hex(path.sample_floats(tt)) == _hex(fresh._sample_floats(tt))


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_output_setpoint_float_path_equals_reference(make):
    """SurfaceSetpoints._output_setpoint_floats gives output_setpoint's array (the tip deflection and the
    subtraction) bit for bit, and _array2 is np.array of the pair."""
    from control.impedance import ImpedanceController
    from control.setpoints import KnownSurfacePath, SpeedProfile, _array2

    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.0], SpeedProfile(0.3, 0.2, 0.5))
    sp = ImpedanceController(make(ROBOT), 1.0, known_path=path).setpoints
    for E_d, alpha1, qe_d in zip(RNG.normal(0.5, 0.3, (50, 2)), RNG.uniform(-3.0, 3.0, 50),
                                 RNG.normal(0.0, 0.01, 50), strict=True):
        ref = sp.output_setpoint(E_d, float(alpha1), float(qe_d))
        fast = _array2(*sp._output_setpoint_floats(*E_d.tolist(), float(alpha1), float(qe_d)))
        assert fast.dtype == ref.dtype and fast.shape == ref.shape and _hex(fast) == _hex(ref)
        assert _array2(*E_d.tolist()).tobytes() == np.array(E_d.tolist()).tobytes()


@pytest.mark.parametrize("make", [rigid_model, flexible_model])
def test_evaluate_with_the_estimates_lists_equals_evaluate_bit_for_bit(make):
    """ControllerModel.evaluate_arrays_lists (the impedance controller's per-sample call) gives evaluate's terms
    and q, and leaves the lists it is given as they were."""
    model = make(ROBOT)
    for q_i, q_i_dot in _states(model, 100):
        ref = model.evaluate(q_i, q_i_dot)
        qi, qid = q_i.tolist(), q_i_dot.tolist()
        terms, q = model.evaluate_arrays_lists(q_i, q_i_dot, qi, qid)
        assert qi == q_i.tolist() and qid == q_i_dot.tolist()
        assert _hex(q) == _hex(ref.q.tolist()) == _hex(terms.q.tolist())
        assert _hex(terms.flat_list) == _hex(ref.flat_list)
        assert terms.q_i_dot is q_i_dot
