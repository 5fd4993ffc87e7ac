"""The impedance part without the plant: geometry of eqs. (12), (13), (16)/(18), the force laws on ideal
environments (analytic fixed points), the contact detector under noise, the speed profile and the path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.force_laws import (
    ForceGainSchedule,
    JungLaw,
    JungParameters,
    PaperLaw,
    VelocityGainSchedule,
    direction,
    make_force_law,
    motion_angle,
    path_rotation,
    tool_angle_beta,
    tool_axis,
)
from control.impedance import ContactDetector, KnownSurfacePath, SpeedProfile
from fem_data.errors import ParameterError

# ---------------------------------------------------------------------------------------- eqs. (16)/(18)


def test_path_rotation_preserves_length_and_is_a_rotation():
    rng = np.random.default_rng(1)
    for theta in rng.uniform(-2 * math.pi, 2 * math.pi, 50):
        R = path_rotation(theta)
        np.testing.assert_allclose(R.T @ R, np.eye(2), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        v = rng.normal(size=2)
        assert np.linalg.norm(R @ v) == pytest.approx(np.linalg.norm(v), rel=1e-13)
        # the first column is the direction of motion (sin th, cos th) of eq. (18)
        np.testing.assert_allclose(R @ [1.0, 0.0], [math.sin(theta), math.cos(theta)], atol=1e-14)
        # it is the standard rotation by pi/2 - theta
        psi = 0.5 * math.pi - theta
        np.testing.assert_allclose(R, [[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]], atol=1e-14)


def test_printed_matrix_is_no_rotation():
    # the matrix printed in eqs. (16)/(18) changes lengths (det = cos 2 theta): why we do not use it
    theta = 0.3
    P = np.array([[math.cos(theta), math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    v = np.array([1.0, 1.0]) / math.sqrt(2)
    assert np.linalg.norm(P @ v) == pytest.approx(math.cos(theta) + math.sin(theta))
    assert np.linalg.norm(P @ v) > 1.2


def test_gain_in_path_frame_acts_along_the_motion_only():
    gains = VelocityGainSchedule(tangential=(0.8, 0.4), normal=0.0, thresholds=(0.05,))
    theta = math.radians(70.0)
    R = path_rotation(theta)
    t_hat = direction(theta)
    n_hat = np.array([-t_hat[1], t_hat[0]])
    A = R @ gains.matrix(0.01) @ R.T
    np.testing.assert_allclose(A @ t_hat, 0.8 * t_hat, atol=1e-14)
    np.testing.assert_allclose(A @ n_hat, 0.0, atol=1e-14)
    assert gains.matrix(0.2)[0, 0] == 0.4  # scheduled on |e_v|


# ---------------------------------------------------------------------------------------- eqs. (12), (13)


@pytest.mark.parametrize("step, expected", [((1.0, 0.0), 0.5 * math.pi), ((0.0, 1.0), 0.0),
                                            ((-1.0, 0.0), -0.5 * math.pi), ((1.0, 1.0), 0.25 * math.pi),
                                            ((0.0, -2.0), math.pi)])
def test_theta_is_the_direction_of_motion(step, expected):
    x_prev = np.array([0.8, 0.55])
    x_t = x_prev + 1e-4 * np.asarray(step)
    th = motion_angle(x_t, x_prev)
    assert math.atan2(math.sin(th - expected), math.cos(th - expected)) == pytest.approx(0.0, abs=1e-12)
    # the unit vector of eq. (18) points along the motion
    np.testing.assert_allclose(direction(th), np.asarray(step) / np.linalg.norm(step), atol=1e-12)


def test_theta_on_a_circle_is_the_tangent():
    # a point moving counter-clockwise on a circle: direction of motion = tangent (independent truth)
    c, r, w, dt = np.array([0.7, 0.4]), 0.1, 2.0, 1e-3
    for t in np.linspace(0, 3, 7):
        x = lambda s: c + r * np.array([math.cos(w * s), math.sin(w * s)])  # noqa: E731
        th = motion_angle(x(t), x(t - dt))
        tangent = np.array([-math.sin(w * (t - dt / 2)), math.cos(w * (t - dt / 2))])
        np.testing.assert_allclose(direction(th), tangent, atol=1e-9)


def test_theta_undefined_without_motion():
    with pytest.raises(ValueError, match="undefined"):
        motion_angle(np.ones(2), np.ones(2))


def test_beta_gives_the_tool_axis():
    alpha1 = math.radians(46.5)
    d = direction(tool_angle_beta(alpha1))
    np.testing.assert_allclose(d, [math.cos(alpha1), math.sin(alpha1)], atol=1e-15)
    # with the elastic rotation r q_e the axis turns by r q_e
    d2 = direction(tool_angle_beta(alpha1, q_e=-0.01, r=3.5))
    assert math.atan2(d2[1], d2[0]) == pytest.approx(alpha1 - 0.035, abs=1e-14)


# ---------------------------------------------------------------------------------------- force laws


def _press(law, k_env: float, wall: float, k: float = 100.0, n: int = 3000, dt: float = 1e-3):
    """Ideal press: the tool tip is where the law puts it (depth delta beyond the point where contact starts,
    ``wall``); the force is k_series * (delta - wall) (tool in series with the wall)."""
    k_series = k * k_env / (k + k_env)
    f = 0.0
    for _ in range(n):
        depth = law.known_depth(f) if isinstance(law, PaperLaw) else law.known_depth(f, dt)
        f = max(0.0, k_series * (depth - wall))
    return f


@pytest.mark.parametrize("name", ["paper", "jung"])
@pytest.mark.parametrize("k_env, wall", [(1e5, 0.0), (1e3, 0.004), (1e6, -0.003)])
def test_static_press_converges_on_an_ideal_environment(name, k_env, wall):
    law = make_force_law(name, 100.0, 1.0)
    assert _press(law, k_env, wall, n=6000) == pytest.approx(1.0, rel=1e-3)


def test_literal_absolute_eq15_leaves_the_predicted_error():
    # eq. (15) taken absolutely on a rigid wall at x_d: f = P f_e  =>  f = P f_d / (1 + P); ours converges to f_d
    P, k, f_d = 0.5, 100.0, 1.0
    f = 0.0
    for _ in range(200):
        f = k * (P / k) * (f_d - f)  # compression (P/k) f_e, force k * compression (contraction for P < 1)
    assert f == pytest.approx(P * f_d / (1 + P), rel=1e-9)
    law = PaperLaw(k, f_d, known=ForceGainSchedule.uniform(P))
    assert _press(law, 1e9, 0.0) == pytest.approx(f_d, rel=1e-9)


def test_gain_schedule_by_sign_and_size():
    g = ForceGainSchedule(press=(1.0, 2.0), release=(3.0, 4.0), bands=(0.2,))
    assert [g.gain(0.1), g.gain(0.5), g.gain(-0.1), g.gain(-0.5)] == [1.0, 2.0, 3.0, 4.0]
    g3 = ForceGainSchedule(press=(1.0, 2.0, 3.0), release=(4.0, 5.0, 6.0), bands=(0.03, 0.2))
    assert [g3.gain(0.01), g3.gain(0.1), g3.gain(0.9), g3.gain(-0.01), g3.gain(-0.1), g3.gain(-0.9)] == [
        1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    with pytest.raises(ParameterError, match="force_gains.press"):
        ForceGainSchedule(press=(-1.0, 1.0), release=(1.0, 1.0))
    with pytest.raises(ParameterError, match="force_gains.bands"):
        ForceGainSchedule(press=(1.0, 1.0, 1.0), release=(1.0, 1.0, 1.0), bands=(0.2, 0.1))


def test_jung_adaptive_term_removes_the_error_on_a_receding_environment():
    # environment moving away along the tool axis at v_e: the zero-stiffness impedance alone lags with the
    # force error b v_e; the adaptive offset Phi of Jung et al. (2004) drives it to zero
    k, f_d, v_e, dt = 100.0, 1.0, 0.01, 1e-3
    errors = {}
    for eta in (0.0, 0.005):
        law = JungLaw(k, f_d, JungParameters(eta=eta), depth_limits=(-1.0, 1.0))
        f, wall = 0.0, 0.0
        for _ in range(20000):
            depth = law.known_depth(f, dt)
            wall += v_e * dt
            f = max(0.0, k * (depth - wall))
        errors[eta] = f_d - f
    b = JungParameters().damping
    assert errors[0.0] == pytest.approx(b * v_e, rel=0.02)
    assert abs(errors[0.005]) < 1e-3 * b * v_e


def test_depth_is_limited():
    law = PaperLaw(100.0, 1.0, depth_limits=(-0.01, 0.015))
    for _ in range(10000):
        law.known_depth(0.0)  # no force at all: the integrator would run away
    assert law.depth == 0.015


# ---------------------------------------------------------------------------------------- detector


def test_no_false_contact_from_noise():
    rng = np.random.default_rng(7)
    det = ContactDetector()
    a = 1.0 - math.exp(-2 * math.pi * 30.0 * 1e-3)  # the controller's 30 Hz force filter
    f = 0.0
    hits = 0
    for z in rng.normal(0.0, 0.03, 20000):  # 20 s of 0.03 N sensor noise, no force
        f += a * (z - f)
        hits += det.update(f)
    assert hits == 0


def test_contact_found_and_released_with_hysteresis():
    det = ContactDetector(on=0.1, off=0.05, samples=5)
    states = [det.update(v) for v in [0.0] * 10 + [0.2] * 4]
    assert not any(states)
    assert det.update(0.2) is True  # 5th sample above `on`
    assert all(det.update(0.07) for _ in range(20))  # between off and on: stays in contact
    assert [det.update(0.0) for _ in range(5)][-1] is False


# ---------------------------------------------------------------------------------------- profile, path


def test_speed_profile_distance_is_the_integral_of_speed():
    prof = SpeedProfile(0.3, 0.2, 0.4)
    t = np.linspace(0.0, prof.duration + 0.1, 20001)
    s, v, a = np.array([prof.sample(x) for x in t]).T
    assert s[-1] == pytest.approx(0.2, rel=1e-12)
    assert v.max() == pytest.approx(0.3, rel=1e-12)
    np.testing.assert_allclose(np.gradient(s, t), v, atol=2e-4)
    np.testing.assert_allclose(np.gradient(v, t), a, atol=5e-3)
    assert SpeedProfile(0.3, 0.0).duration == 0.0
    with pytest.raises(ParameterError, match="length"):
        SpeedProfile(0.3, 0.05, 0.4)


def _shaped_profile_grid(prof: SpeedProfile, plain: SpeedProfile, ramp: float, cruise_time: float) -> np.ndarray:
    """Check a shaped profile against its plain twin (the same windows, the distance, rates consistent, the same
    constant-speed window) and return its time grid."""
    assert (prof.duration, prof.cruise_time) == pytest.approx((plain.duration, plain.cruise_time), rel=1e-12)
    t = np.linspace(0.0, prof.duration + 0.2, 40001)
    s, v, a = np.array([prof.sample(x) for x in t]).T
    assert s[-1] == pytest.approx(0.2, rel=1e-12)
    np.testing.assert_allclose(np.gradient(s, t), v, atol=2e-4)
    np.testing.assert_allclose(np.gradient(v, t), a, atol=5e-3)
    cruise = (t > ramp + 1e-6) & (t < ramp + cruise_time - 1e-6)
    np.testing.assert_allclose(v[cruise], 0.3, rtol=1e-12)  # the same constant-speed window
    return t


def _residual(prof: SpeedProfile, f: float, t: np.ndarray) -> float:
    """Independent truth: an undamped oscillator at ``f`` Hz driven by the profile's acceleration on ``t``
    (x'' + w^2 x = a); its residual amplitude after the grid is |integral of a(t) exp(-i w t) dt| / w."""
    w = 2.0 * math.pi * f
    acc = np.array([prof.sample(x)[2] for x in t])
    return abs(np.trapezoid(acc * np.exp(-1j * w * t), t)) / w


@pytest.mark.parametrize("shaper", ["zv", "zvd"])
def test_shaped_speed_profile_keeps_the_windows_and_leaves_no_residual_oscillation(shaper):
    f_n, T, Tc = 5.0, 0.5, 1.0 / 6.0
    plain = SpeedProfile(0.3, 0.2, T)
    prof = SpeedProfile(0.3, 0.2, T, shaper=shaper, shaper_hz=f_n)
    t = _shaped_profile_grid(prof, plain, T, Tc)
    up = t[t <= T]  # after the first ramp
    assert _residual(prof, f_n, up) < 1e-3 * _residual(plain, f_n, up)
    with pytest.raises(ParameterError, match="shaper_hz"):
        SpeedProfile(0.3, 0.2, 0.1, shaper="zvd", shaper_hz=2.0)  # span 0.5 s longer than the ramp
    with pytest.raises(ParameterError, match="shaper"):
        SpeedProfile(0.3, 0.2, 0.5, shaper="ei")


def test_two_stage_zv_profile_leaves_no_residual_oscillation_at_either_mode():
    # decision 019, fifth session: a second ZV stage (shaper_hz2) convolved with the first; independent truth as
    # above (undamped oscillators at both frequencies driven by the first ramp's acceleration), the windows kept
    f1, f2, T, Tc = 3.62, 7.08, 0.5, 1.0 / 6.0
    plain = SpeedProfile(0.3, 0.2, T)
    one = SpeedProfile(0.3, 0.2, T, shaper="zv", shaper_hz=f1)
    two = SpeedProfile(0.3, 0.2, T, shaper="zv", shaper_hz=f1, shaper_hz2=f2)
    assert two.span == pytest.approx(0.5 / f1 + 0.5 / f2, rel=1e-12)
    t = _shaped_profile_grid(two, plain, T, Tc)
    up = t[t <= T]
    for f in (f1, f2):
        assert _residual(two, f, up) < 1e-3 * _residual(plain, f, up)
    assert _residual(one, f2, up) > 0.1 * _residual(plain, f2, up)  # one stage leaves the second mode excited
    assert SpeedProfile(0.3, 0.2, T, shaper="zv", shaper_hz=f1, shaper_hz2=0.0).sample(0.2) == one.sample(0.2)
    with pytest.raises(ParameterError, match="shaper_hz2"):
        SpeedProfile(0.3, 0.2, T, shaper="zvd", shaper_hz=f1, shaper_hz2=f2)
    with pytest.raises(ParameterError, match="shaper_hz"):
        SpeedProfile(0.3, 0.2, T, shaper="zv", shaper_hz=2.0, shaper_hz2=1.5)  # span 0.58 s > the ramp


def test_known_path_approaches_then_slides_along_the_tangent():
    prof = SpeedProfile(0.3, 0.2, 0.4)
    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.0], prof, t_start=0.05, approach_time=0.4,
                            settle=0.3)
    np.testing.assert_allclose(path.sample(0.0)[0], [0.8, 0.54])
    np.testing.assert_allclose(path.sample(path.t_press)[0], [0.81, 0.555], atol=1e-12)
    np.testing.assert_allclose(path.sample(path.t_slide_end + 1)[0], [1.01, 0.555], atol=1e-12)
    assert path.phase(0.2) == "approach" and path.phase(path.t_slide + 0.1) == "slide"


# ---------------------------------------------------------------------------------------- contact metric


def test_contact_events_counts_losses_after_first_contact():
    from studies.metrics import contact_events

    t = np.arange(12) * 0.01
    c = np.array([0, 0, 1, 1, 0, 0, 1, 1, 1, 0, 1, 1], dtype=bool)
    ev = contact_events(t, c)
    assert ev["first_contact"] == pytest.approx(0.02)
    assert ev["losses"] == 2
    assert ev["time_apart"] == pytest.approx(0.03)
    assert contact_events(t, np.zeros(12, dtype=bool))["losses"] == 0


# ---------------------------------------------------------------------------------------- contact-force estimate


def test_contact_force_estimate_with_assumed_friction_reproduces_the_measured_axial_force():
    from control.impedance import ImpedanceController, ImpedanceOptions, contact_force_estimate
    from control.models import controller_model
    from fem_data.parameters import default_robot

    robot = default_robot()
    tangent = np.array([1.0, 0.0])
    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], tangent, SpeedProfile(0.3, 0.2, 0.5))
    ctrl = ImpedanceController(controller_model(robot, "rigid"), 1.0, known_path=path,
                               options=ImpedanceOptions(friction_estimate=0.1, friction_velocity=0.003))
    n_hat = ctrl.known_normal  # toward the robot: (0, -1)
    np.testing.assert_allclose(n_hat, [0.0, -1.0], atol=1e-12)
    d = direction(math.radians(43.5))  # tool axis 43.5 deg from +y, toward the wall
    opt = ctrl.options
    for v_path, sign in ((0.3 * tangent, -1.0), (-0.3 * tangent, 1.0), (np.zeros(2), 0.0)):
        F = contact_force_estimate(1.2, d, n_hat, v_path, opt.friction_estimate, opt.friction_velocity)
        N = float(F @ n_hat)
        assert -float(F @ d) == pytest.approx(1.2, rel=1e-12)  # the measured axial force
        # Coulomb friction against the motion along the surface, mu * N (tanh(0.3 / 0.003) = 1)
        assert float(F @ tangent) == pytest.approx(sign * 0.1 * N, rel=1e-9, abs=1e-15)
        assert N > 0
    # before the first set point (no planned motion): frictionless, F = (f / cos a) n
    F = contact_force_estimate(1.2, d, n_hat, None, opt.friction_estimate, opt.friction_velocity)
    np.testing.assert_allclose(F, 1.2 / math.cos(math.radians(43.5)) * n_hat, rtol=1e-12)


# ---------------------------------------------------------------------------------------------- ForceKalman
def _force_kalman(noise: float):
    from control.impedance import ForceKalman

    return ForceKalman(100.0, 1e-3, noise, 5e-4, 0.02, 1e-4)


def test_force_kalman_gain_is_the_riccati_solution_with_the_sensor_noise():
    import scipy.linalg

    T = 1e-3
    F, H = np.array([[1.0, -T], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    for noise in (0.02, 0.0):
        kf = _force_kalman(noise)
        R = max(noise, 1e-4) ** 2
        P = scipy.linalg.solve_discrete_are(F.T, H.T, np.diag([5e-4**2, 0.02**2]), np.array([[R]]))
        K = P @ H.T / (P[0, 0] + R)
        assert kf.gain == pytest.approx(tuple(K.ravel()), rel=1e-12)
        # the closed error dynamics: both poles at ~4 Hz with the realistic 0.02 N, a near-unit gain noise-free
        poles = np.abs(np.linalg.eigvals((np.eye(2) - K @ H) @ F))
        hz = -np.log(poles) / (2 * np.pi * T)
        if noise:
            assert np.all((3.5 < hz) & (hz < 4.5))
        else:
            assert kf.gain[0] > 0.95


def test_force_kalman_follows_the_motion_and_removes_a_rate_bias():
    # a tool pressed at 5 mm/s along the normal: f rises at k * 5e-3 = 0.5 N/s; the motion reported 20 % fast
    # (a rate bias of 0.1 N/s) and the sensor noisy (0.02 N): the estimate tracks the true force without the
    # bias and with a fraction of the sensor's noise
    rng = np.random.default_rng(1)
    kf = _force_kalman(0.02)
    n, d = np.array([0.0, 1.0]), np.array([0.0, -1.0])
    f_hat, errors, biases = 0.5, [], []
    for k in range(3000):
        f_true = 0.5 + 0.5 * k * 1e-3
        f_hat = kf.update(f_hat, f_true + 0.02 * rng.standard_normal(), np.array([0.0, -1.2 * 5e-3]), d, n)
        if k > 1500:
            errors.append(f_hat - f_true)
            biases.append(kf.bias)
    errors = np.asarray(errors)
    assert abs(errors.mean()) < 2e-3
    assert errors.std() < 0.3 * 0.02
    assert np.mean(biases) == pytest.approx(0.1, rel=0.2)  # N/s


def test_contact_ramp_options_are_checked():
    from control.impedance import ImpedanceOptions

    for bad in ({"contact_ramp": -0.1}, {"press_ramp": -1.0}, {"force_estimator": "median"},
                {"force_rate_noise": 0.0}):
        with pytest.raises(ParameterError):
            ImpedanceOptions(**bad)


# ---------------------------------------------------------------------------------------- gains for the robot (503)
def test_scaled_schedule_multiplies_every_gain_and_keeps_the_bands():
    base = ForceGainSchedule.known_default()
    half = base.scaled(0.5)
    assert half.bands == base.bands
    assert half.press == tuple(0.5 * g for g in base.press) and half.release == tuple(0.5 * g for g in base.release)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ParameterError, match="force_gains.factor"):
            base.scaled(bad)


def _variant(**changes):
    from fem_data.parameters import default_robot

    return default_robot().replace(**changes)


def test_second_mode_is_the_link_fe_models_second_eigenfrequency():
    # independent truth: the modal reduction of the long link's FE model under the same constraints
    from control.force_laws import second_mode
    from fem_data.beam import link_fe
    from reduction.modal import modal_reduction

    for robot in (_variant(), _variant(long_link={"length": 0.805})):
        body = modal_reduction(link_fe(robot, "long", payload=True), [("A", "ux"), ("A", "uy"), ("C", "uy")], 2)
        w2, zeta2 = second_mode(robot)
        assert w2 == pytest.approx(2 * math.pi * body.frequencies_hz[1], rel=1e-6)
        assert zeta2 == pytest.approx(0.5 * robot.long_link.damping_beta * w2)
    # decision 502's numbers: 28.3 Hz nominal, 20.2 Hz for the long link +15 % with C at 0.35 m
    assert second_mode(_variant())[0] / (2 * math.pi) == pytest.approx(28.3, abs=0.05)
    assert second_mode(_variant(long_link={"length": 0.805}))[0] / (2 * math.pi) == pytest.approx(20.2, abs=0.05)


def test_force_loop_scale_gives_the_nominal_gains_back_and_slows_the_softer_links():
    from control.force_laws import FORCE_LOOP_PER_SAMPLE, SECOND_MODE_FACTOR, force_loop_scale, second_mode

    T = 1e-3
    assert force_loop_scale(_variant(), T) == 1.0  # the nominal robot: limited by the sampling, P = 0.1
    assert ForceGainSchedule.known_default().press[0] == FORCE_LOOP_PER_SAMPLE
    thin = {"section": {"thickness": 1.2e-3}}
    for changes in ({"long_link": {"length": 0.805}}, {"long_link": thin, "short_link": thin}):
        robot = _variant(**changes)
        w2, zeta2 = second_mode(robot)
        sigma = SECOND_MODE_FACTOR * (2 * zeta2) ** 2 * w2 * T / FORCE_LOOP_PER_SAMPLE
        assert 0.2 < sigma < 0.6 and force_loop_scale(robot, T) == pytest.approx(sigma)
    with pytest.raises(ParameterError, match="sample_time"):
        force_loop_scale(_variant(), 0.0)


def test_controller_takes_the_scaled_schedules_and_given_ones_as_they_are():
    from control.impedance import ImpedanceController, ImpedanceOptions
    from control.models import controller_model

    soft = _variant(long_link={"length": 0.805})
    ctrl = ImpedanceController(controller_model(soft, "flexible"), 1.0, v_d=0.3)
    s = ctrl.gain_scale
    assert 0.2 < s < 0.6
    assert ctrl.force_law.known_gains == ForceGainSchedule.known_default().scaled(s)
    assert ctrl.force_law.unknown_gains == ForceGainSchedule.unknown_default().scaled(math.sqrt(s))
    nominal = ImpedanceController(controller_model(_variant(), "flexible"), 1.0, v_d=0.3)
    assert nominal.gain_scale == 1.0
    assert nominal.force_law.known_gains == ForceGainSchedule.known_default()
    assert nominal.force_law.unknown_gains == ForceGainSchedule.unknown_default()
    given = ForceGainSchedule.uniform(2.0)
    ctrl = ImpedanceController(controller_model(soft, "flexible"), 1.0, v_d=0.3,
                               options=ImpedanceOptions(unknown_gains=given, gain_scale=0.5))
    assert ctrl.force_law.unknown_gains == given and ctrl.gain_scale == 0.5
    for bad in (0.0, 1.5, "auto"):
        with pytest.raises(ParameterError, match="impedance.gain_scale"):
            ImpedanceOptions(gain_scale=bad)


def test_unknown_surface_velocity_gains_slowed_by_the_square_root_of_the_scale():
    # decision 503, fourth session: eq. (18)'s A_n is a velocity feedback of the contact loop, slowed by the
    # position loop's sqrt(sigma); the default schedule only, the unknown surface only, the nominal robot as before
    from control.force_laws import VelocityGainSchedule
    from control.impedance import ImpedanceController, ImpedanceOptions
    from control.models import controller_model

    default = VelocityGainSchedule()
    assert default.tangential == (1.0, 0.5) and default.normal == 0.0
    soft = controller_model(_variant(long_link={"length": 0.805}), "flexible")
    ctrl = ImpedanceController(soft, 1.0, v_d=0.3)
    r = math.sqrt(ctrl.gain_scale)
    assert 0.45 < r < 0.8
    got = ctrl.setpoints.options.velocity_gains
    assert got.tangential == pytest.approx((r, 0.5 * r), rel=1e-12) and got.thresholds == default.thresholds
    assert ImpedanceController(controller_model(_variant(), "flexible"), 1.0,
                               v_d=0.3).setpoints.options.velocity_gains == default
    given = VelocityGainSchedule(tangential=(0.8, 0.4))
    ctrl = ImpedanceController(soft, 1.0, v_d=0.3, options=ImpedanceOptions(velocity_gains=given))
    assert ctrl.setpoints.options.velocity_gains == given
    with pytest.raises(ParameterError, match="velocity_gains.factor"):
        default.scaled(0.0)


def test_contact_position_loop_is_the_lines_rule_slowed_by_the_square_root_of_the_scale():
    from control.factories import OUTPUT_COST, contact_loop_bandwidth, position_gains
    from control.models import controller_model
    from control.position import loop_bandwidth

    model = controller_model(_variant(), "flexible")
    w = contact_loop_bandwidth(model, 1.0)
    assert w == pytest.approx(2 * 2 * math.pi * model.inertia.mode.frequency_hz)
    assert contact_loop_bandwidth(model, 0.25) == pytest.approx(0.5 * loop_bandwidth(model))
    # the nominal robot: a_max = e_v 2 ω₁ within 2 % of the former fixed 1 m/s² (R = I)
    assert OUTPUT_COST[1] * w == pytest.approx(1.0, rel=0.02)
    slow, fast = (position_gains(model, model.robot, "output", scale=s) for s in (0.25, 1.0))
    assert np.all(np.abs(np.diag(slow.K_P)) < np.abs(np.diag(fast.K_P)))
    with pytest.raises(ParameterError, match="gain_scale"):
        contact_loop_bandwidth(model, 0.0)


def test_slide_gain_factor_keeps_the_loop_gain_through_the_contact_geometry():
    # decision 019: eq. (17)'s gain times (n.d / c)^2 once the normal is estimated, c the guessed wall's cosine at
    # the contact. The tool at 40 deg to the guessed wall, normal (0, 1): c = cos 40 deg; a wall found 10 deg
    # steeper to the tool (its normal turned by 10 deg): (cos 50 / cos 40)^2 = 0.704, 10 deg shallower:
    # (cos 30 / cos 40)^2 = 1.278
    from types import SimpleNamespace

    from control.impedance import ImpedanceController, ImpedanceOptions
    from control.models import controller_model

    model = controller_model(_variant(), "flexible")
    ctrl = ImpedanceController(model, 1.0, v_d=0.3)
    b = math.radians(40.0)
    state = SimpleNamespace(theta=math.pi / 2, d=np.array([math.sin(b), -math.cos(b)]))
    assert ctrl.setpoints.normal(state) @ state.d == pytest.approx(-math.cos(b))
    state.slide_gain_cosine = ctrl.setpoints.design_cosine(state)
    assert state.slide_gain_cosine == pytest.approx(math.cos(b), rel=1e-12)
    assert ctrl.setpoints.slide_gain_factor(state, state.d) == pytest.approx(1.0, rel=1e-12)
    for turn, factor in ((10.0, 0.704), (-10.0, 1.278)):
        state.theta = math.pi / 2 + math.radians(turn)  # the normal estimated from the motion, turned
        assert ctrl.setpoints.slide_gain_factor(state, state.d) == pytest.approx(factor, abs=1e-3)
    # a given c, and off
    c = math.cos(math.radians(50.0))
    given = ImpedanceController(model, 1.0, v_d=0.3, options=ImpedanceOptions(slide_gain_cosine=c))
    assert given.setpoints.design_cosine(state) == c
    off = ImpedanceController(model, 1.0, v_d=0.3, options=ImpedanceOptions(slide_gain_rescale=False))
    assert off.setpoints.design_cosine(state) == 0.0
    assert ImpedanceOptions().slide_gain_rescale and ImpedanceOptions().slide_gain_cosine == 0.0
    for bad in (-0.1, 1.5):
        with pytest.raises(ParameterError, match="impedance.slide_gain_cosine"):
            ImpedanceOptions(slide_gain_cosine=bad)


def _unknown_surface_controller(controller: str, robot, options=None):
    from control.registry import ControllerTask, get_controller
    from lambda_exu.kinematics import rigid_pose

    task = ControllerTask("unknown-surface", start=rigid_pose(robot, *robot.s_nominal).E, f_d=1.0, v_d=0.3,
                          slide_length=0.2, slide_ramp=0.5, slide_direction=0.0, settle=0.5, force_law="paper")
    return get_controller(controller)(robot, task, 1e-3, options or {})


def test_slide_shaper_at_the_contact_loops_least_damped_mode():
    from control.factories import OUTPUT_COST, position_gains, slide_shaper_frequency
    from control.force_laws import force_loop_scale
    from control.models import controller_model
    from control.position import DEFAULT_OUTPUT_WEIGHT, error_dynamics

    for robot in (_variant(), _variant(long_link={"length": 0.805})):
        model = controller_model(robot, "flexible")
        gains = position_gains(model, robot, "output", OUTPUT_COST, force_loop_scale(robot, 1e-3))
        f = slide_shaper_frequency(model, robot, gains)
        # a closed-loop pole: det(s I - (A - B K)) = 0 at s = -zeta w + i w sqrt(1 - zeta^2), its damping the least
        m = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT)
        A, B = error_dynamics(m, m.initial_state(robot.s_nominal))
        poles = np.linalg.eigvals(A - B @ gains.K)
        least = min((p for p in poles if p.imag > 0), key=lambda p: -p.real / abs(p))
        assert f == pytest.approx(abs(least) / (2 * math.pi), rel=1e-12)
        zeta = -least.real / abs(least)
        # the first mode under the loop: above the open-loop first mode, below the loop's bandwidth 2 w1, damped
        # well below critical (nominal: 3.6 Hz, zeta 0.37)
        f1 = model.inertia.mode.frequency_hz
        assert f1 < f < 2 * f1 and 0.2 < zeta < 0.5
        ctrl = _unknown_surface_controller("flexible", robot)
        assert ctrl.profile.shaper == "zv" and ctrl.profile.shaper_hz == pytest.approx(f, rel=1e-12)
    # the rigid controller, a given shaper and the ablation's preset without it: as asked
    assert _unknown_surface_controller("rigid", _variant()).profile.shaper == "none"
    given = _unknown_surface_controller("flexible", _variant(), {"impedance": {"slide_shaper": "zvd"}})
    assert given.profile.shaper == "zvd" and given.profile.shaper_hz == 5.0
    assert _unknown_surface_controller("flexible-no-slide-shaper", _variant()).profile.shaper == "none"


def test_slide_shaper_second_stage_at_the_contact_loops_second_pole_pair():
    # off by default (decision 019, fifth session); with slide_shaper_modes = 2 the second stage is at the natural
    # frequency of the loop's second complex pair, from the same eigenvalues as the first
    from control.factories import OUTPUT_COST, position_gains, slide_shaper_frequencies
    from control.force_laws import force_loop_scale
    from control.impedance import ImpedanceOptions
    from control.models import controller_model
    from control.position import DEFAULT_OUTPUT_WEIGHT, error_dynamics

    robot = _variant()
    model = controller_model(robot, "flexible")
    gains = position_gains(model, robot, "output", OUTPUT_COST, force_loop_scale(robot, 1e-3))
    m = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT)
    A, B = error_dynamics(m, m.initial_state(robot.s_nominal))
    pairs = sorted((p for p in np.linalg.eigvals(A - B @ gains.K) if p.imag > 0), key=lambda p: -p.real / abs(p))
    freqs = slide_shaper_frequencies(model, robot, gains)
    assert freqs == pytest.approx([abs(p) / (2 * math.pi) for p in pairs], rel=1e-12) and len(freqs) >= 2
    assert freqs[0] < freqs[1]  # nominal: 3.6 Hz (zeta 0.37), 7.1 Hz (zeta 0.80)
    assert _unknown_surface_controller("flexible", robot).profile.shaper_hz2 == 0.0
    two = _unknown_surface_controller("flexible", robot, {"impedance": {"slide_shaper_modes": 2}}).profile
    assert (two.shaper, two.shaper_hz, two.shaper_hz2) == ("zv", pytest.approx(freqs[0], rel=1e-12),
                                                          pytest.approx(freqs[1], rel=1e-12))
    with pytest.raises(ParameterError, match="slide_shaper_modes"):
        ImpedanceOptions(slide_shaper_modes=3)


@pytest.mark.parametrize("kind", ["flexible", "rigid"])
def test_known_surface_rotation_rate_is_the_rate_of_the_set_points_tool_axis_term(kind):
    # decision 503, fourth session: E_d = x_c - (l0 - delta) d(beta) with beta = pi/2 - (alpha1 + r q_e) (eq. 12)
    # turns with the link; its rate is checked against a central difference of that term along a motion of the
    # model's coordinates (the link's angle from the model's kinematics), once the low-pass has settled
    from types import SimpleNamespace

    from control.impedance import ImpedanceController, ImpedanceOptions
    from control.models import controller_model
    from fem_data.parameters import default_robot

    robot = default_robot()
    model = controller_model(robot, kind)
    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.0], SpeedProfile(0.3, 0.2, 0.5))
    sp = ImpedanceController(model, 1.0, known_path=path).setpoints
    q = model.initial_state(robot.s_nominal, 2e-3)
    q_dot = np.array([0.2, -0.1, 0.05])[:model.n_i]
    depth, r = 8e-3, (float(model.inertia.mode.tip_slope) if model.flexible else 0.0)

    def axis_term(qq):
        alpha1 = float(model.evaluate(qq, np.zeros(model.n_i)).q[model.n_i])
        q_e = float(qq[2]) if model.flexible else 0.0
        return -(robot.tool.free_length - depth) * tool_axis(tool_angle_beta(alpha1, q_e, r))

    h = 1e-6
    expected = (axis_term(q + h * q_dot) - axis_term(q - h * q_dot)) / (2 * h)
    terms = model.evaluate(q, q_dot)
    state = SimpleNamespace(q_e_dot=float(q_dot[2]) if model.flexible else 0.0, beta_rate=0.0)
    d = axis_term(q) / -(robot.tool.free_length - depth)
    for _ in range(400):
        rate = sp.rotation_rate(state, terms, depth, d)
    assert np.linalg.norm(expected) > 1e-3  # the tool turns: mm/s of set point
    np.testing.assert_allclose(rate, expected, rtol=1e-6, atol=1e-9)
    with pytest.raises(ParameterError, match="impedance.known_rotation_hz"):
        ImpedanceOptions(known_rotation_hz=-1.0)
