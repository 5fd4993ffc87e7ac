"""Controller models, eqs. (1)-(9): structure, loop closure, Jacobians, energy, rigid limit, frequency."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from control.models import flexible_model, link_inertia, long_link_mode, rigid_model
from fem_data.beam import link_fe
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose

ROBOT = default_robot()
MODELS = {"rigid": rigid_model(ROBOT), "flexible": flexible_model(ROBOT)}


def _state(model, s=(0.32, 0.69), qe=4e-3, rates=(0.3, -0.2, 0.05)):
    q_i = model.initial_state(s, qe)
    q_i_dot = np.asarray(rates[: model.n_i], dtype=float)
    return q_i, q_i_dot


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_mass_matrices_symmetric_positive_definite(kind):
    model = MODELS[kind]
    q_i, q_i_dot = _state(model)
    t = model.evaluate(q_i, q_i_dot)
    for A in (t.M, t.M_bar):
        np.testing.assert_allclose(A, A.T, atol=1e-14)
        assert np.linalg.eigvalsh(A).min() > 0
    # J_c^T C^T = 0 (eq. 4): the projection removes the constraint forces
    np.testing.assert_allclose(t.J_c.T @ t.C.T, 0.0, atol=1e-14)


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_loop_closure_residual_after_solve(kind):
    model = MODELS[kind]
    rng = np.random.default_rng(3)
    for _ in range(20):
        s1 = rng.uniform(0.1, 0.5)
        s2 = s1 + rng.uniform(0.3, 0.6)
        q_i = model.initial_state((s1, s2), rng.uniform(-0.02, 0.02))
        q = np.concatenate([q_i, model.q_dependent(q_i)])
        assert np.max(np.abs(model.constraint(q))) <= 1e-12
        assert q[-2] > 0 and q[-1] > 0  # C above the rail


def test_rigid_pose_matches_kinematics_module():
    model = MODELS["rigid"]
    s = (0.31, 0.72)
    p = rigid_pose(ROBOT, *s)
    np.testing.assert_allclose(model.q_dependent(np.array(s)), [p.alpha1, p.alpha2], atol=1e-13)
    np.testing.assert_allclose(model.forward_kinematics(np.array(s)), p.E, atol=1e-13)


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_jacobians_against_finite_differences(kind):
    model = MODELS[kind]
    q_i, q_i_dot = _state(model)
    t = model.evaluate(q_i, q_i_dot)
    h = 1e-6
    J_fd = np.column_stack([(model.forward_kinematics(q_i + h * e) - model.forward_kinematics(q_i - h * e)) / (2 * h)
                            for e in np.eye(model.n_i)])
    np.testing.assert_allclose(t.J, J_fd, atol=1e-8)
    # J_dot along the motion q_i(t) = q_i + t q_i_dot
    Jp = model.evaluate(q_i + h * q_i_dot, q_i_dot).J
    Jm = model.evaluate(q_i - h * q_i_dot, q_i_dot).J
    np.testing.assert_allclose(t.J_dot, (Jp - Jm) / (2 * h), atol=1e-7)
    # b'' (eq. 3): with q_i_ddot = 0 the full acceleration is b''
    qdp = model.evaluate(q_i + h * q_i_dot, q_i_dot).q_dot
    qdm = model.evaluate(q_i - h * q_i_dot, q_i_dot).q_dot
    np.testing.assert_allclose(t.b_dd, (qdp - qdm) / (2 * h), atol=1e-7)


def _unforced_robot():
    return ROBOT.replace(slider1={"viscous": 0.0}, slider2={"viscous": 0.0}, long_link={"damping_beta": 0.0})


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_energy_conserved_without_friction(kind):
    robot = _unforced_robot()
    model = rigid_model(robot) if kind == "rigid" else flexible_model(robot)
    q_i0, q_i_dot0 = _state(model, rates=(0.4, -0.3, 0.2))
    n_i = model.n_i

    def rhs(_t, y):
        t = model.evaluate(y[:n_i], y[n_i:])
        return np.concatenate([y[n_i:], t.q_i_ddot(np.zeros(2))])

    sol = solve_ivp(rhs, (0.0, 0.4), np.concatenate([q_i0, q_i_dot0]), method="DOP853", rtol=1e-11, atol=1e-13)
    assert sol.success
    energies = []
    for y in sol.y.T[:: max(1, sol.y.shape[1] // 40)]:
        q, q_dot = model.full_state(y[:n_i], y[n_i:])
        energies.append(sum(model.energy(q, q_dot)))
    energies = np.array(energies)
    assert energies[0] > 0.05  # something moves
    assert np.max(np.abs(energies - energies[0])) < 1e-8 * energies[0]
    # and the motion is not trivial: the carriages travel
    assert abs(sol.y[0, -1] - sol.y[0, 0]) > 0.05


def test_energy_test_would_catch_the_printed_f_bar_sign():
    """With the paper's printed f_bar = J_c^T (f + M b'') energy drifts: the sign check has teeth."""
    robot = _unforced_robot()
    model = rigid_model(robot)
    q_i0, q_i_dot0 = _state(model, rates=(0.4, -0.3))

    def rhs(_t, y):
        t = model.evaluate(y[:2], y[2:])
        f_bar_printed = t.J_c.T @ (t.f + t.M @ t.b_dd)
        return np.concatenate([y[2:], np.linalg.solve(t.M_bar, f_bar_printed)])

    sol = solve_ivp(rhs, (0.0, 0.4), np.concatenate([q_i0, q_i_dot0]), rtol=1e-10, atol=1e-12)
    e = [sum(model.energy(*model.full_state(y[:2], y[2:]))) for y in (sol.y[:, 0], sol.y[:, -1])]
    assert abs(e[1] - e[0]) > 1e-4 * e[0]


def test_flexible_with_frozen_qe_equals_rigid():
    rig, flex = MODELS["rigid"], MODELS["flexible"]
    s, s_dot = np.array([0.3, 0.68]), np.array([0.25, -0.4])
    tr = rig.evaluate(s, s_dot)
    tf = flex.evaluate(np.r_[s, 0.0], np.r_[s_dot, 0.0])
    np.testing.assert_allclose(tf.M_bar[:2, :2], tr.M_bar, rtol=1e-12)
    np.testing.assert_allclose(tf.f_bar[:2], tr.f_bar, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(tf.x, tr.x, atol=1e-14)
    np.testing.assert_allclose(tf.J[:, :2], tr.J, atol=1e-13)
    np.testing.assert_allclose(tf.J_dot_q_dot, tr.J_dot_q_dot, atol=1e-12)


def test_rigid_mass_properties_from_fe():
    inert = link_inertia(ROBOT)
    r = ROBOT
    strip = r.long_link.mass
    m = strip + r.joint_c.bracket_mass + r.end_effector.mass
    assert inert.long_mass == pytest.approx(m, rel=1e-12)
    com = (strip * r.long_link.length / 2 + r.joint_c.bracket_mass * r.joint_c.position_on_long
           + r.end_effector.mass * r.long_link.length) / m
    assert inert.long_com == pytest.approx(com, rel=1e-12)
    J_A = (strip * r.long_link.length**2 / 3 + r.joint_c.bracket_mass * r.joint_c.position_on_long**2
           + r.end_effector.mass * r.long_link.length**2 + r.joint_c.bracket_Jz + r.end_effector.Jz)
    # + the strip's section rotary inertia rho I L (tiny)
    J_A += r.long_link.material.rho * r.long_link.section.I_bending * r.long_link.length
    assert inert.long_inertia_A == pytest.approx(J_A, rel=1e-10)


def _rot3(angle, n_nodes):
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return scipy.linalg.block_diag(*([R] * n_nodes))


def test_locked_slider_frequency_matches_fe_of_locked_mechanism():
    """Carriages locked: the model's q_e oscillator vs the assembled FE of both flexible links.

    The model is a one-mode Ritz approximation with a rigid short link, so its frequency is an upper
    bound; the FE mechanism differs only by the short link's flexibility (axial, and its own bending
    which is far above, ~40 Hz) and by C's freedom along the link, both tiny for this mode (measured
    2.62355 vs 2.62354 Hz). Tolerance 1e-3: loose enough for other meshes/robots, tight enough that a
    wrong modal mass, coupling or loop closure (each worth percents) fails.
    """
    flex = MODELS["flexible"]
    s = np.array(ROBOT.s_nominal)
    q_i = np.r_[s, 0.0]
    t0 = flex.evaluate(q_i, np.zeros(3))
    h = 1e-6
    k_eff = -(flex.evaluate(q_i + [0, 0, h], np.zeros(3)).f_bar[2]
              - flex.evaluate(q_i - [0, 0, h], np.zeros(3)).f_bar[2]) / (2 * h)
    f_model = math.sqrt(k_eff / t0.M_bar[2, 2]) / (2 * math.pi)

    pose = rigid_pose(ROBOT, *s)
    fl, fs = link_fe(ROBOT, "long"), link_fe(ROBOT, "short")
    Tl, Ts = _rot3(pose.alpha1, fl.n_nodes), _rot3(pose.alpha2, fs.n_nodes)
    nl, ns = fl.n_dof, fs.n_dof
    M = scipy.linalg.block_diag(Tl @ fl.M.toarray() @ Tl.T, Ts @ fs.M.toarray() @ Ts.T)
    K = scipy.linalg.block_diag(Tl @ fl.K.toarray() @ Tl.T, Ts @ fs.K.toarray() @ Ts.T)
    # joint C: short-link C translations = long-link C translations; A and B pinned
    T = np.eye(nl + ns)
    for d in ("ux", "uy"):
        T[:, nl + fs.dof("C", d)] = 0.0
        T[nl + fs.dof("C", d), fl.dof("C", d)] = 1.0
    drop = [nl + fs.dof("C", "ux"), nl + fs.dof("C", "uy"), fl.dof("A", "ux"), fl.dof("A", "uy"),
            nl + fs.dof("B", "ux"), nl + fs.dof("B", "uy")]
    T = np.delete(T, drop, axis=1)
    w2 = scipy.linalg.eigh(T.T @ K @ T, T.T @ M @ T, eigvals_only=True, subset_by_index=[0, 0])[0]
    f_fe = math.sqrt(w2) / (2 * math.pi)
    assert f_model >= f_fe * (1 - 1e-9)
    assert f_model == pytest.approx(f_fe, rel=1e-3)
    # the locked mechanism's frequency is close to the constrained link's own mode
    assert f_model == pytest.approx(long_link_mode(ROBOT).frequency_hz, rel=0.05)


def test_mode_normalization_and_gauges():
    mode = long_link_mode(ROBOT)
    assert mode.u_E[1] == pytest.approx(1.0)
    assert abs(mode.u_C[1]) < 1e-14
    assert mode.modal_stiffness == pytest.approx((2 * math.pi * mode.frequency_hz) ** 2 * mode.modal_mass, rel=1e-6)
    assert mode.gauge_strain.shape == (3,)
    assert np.all(np.abs(mode.gauge_strain) > 0)


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_inverse_dynamics_round_trip(kind):
    model = MODELS[kind]
    q_i, q_i_dot = _state(model)
    u = np.array([12.0, -7.0])
    acc = model.q_i_ddot(q_i, q_i_dot, u)
    np.testing.assert_allclose(model.inverse_dynamics(q_i, q_i_dot, acc), u, rtol=1e-9)


def test_mode_agrees_with_reduction_package():
    from reduction.modal import modal_reduction

    fe = link_fe(ROBOT, "long", payload=True)
    body = modal_reduction(fe, [("A", "ux"), ("A", "uy"), ("C", "uy")], 1)
    mode = long_link_mode(ROBOT)
    # eigenvalue vs Rayleigh quotient of the eigenvector: equal to the eigensolver's accuracy
    assert float(np.ravel(body.frequencies_hz)[0]) == pytest.approx(mode.frequency_hz, rel=1e-6)
    psi = np.asarray(body.Psi)[:, 0]
    scale = (psi @ mode.phi) / (psi @ psi)  # phi = scale * psi
    np.testing.assert_allclose(scale * psi, mode.phi, atol=1e-6 * np.abs(mode.phi).max())
    np.testing.assert_allclose(scale * np.asarray(body.gauge_strain_matrix)[:, 0], mode.gauge_strain, rtol=1e-6)


def test_output_weight_is_relative_to_the_tip():
    m = flexible_model(default_robot())
    q_i = m.initial_state((0.3, 0.7)).copy()
    q_i[2] = 0.01
    qd = np.zeros(3)
    x_tip = m.evaluate(q_i, qd).x
    x_07 = m.with_output_weight(0.7).evaluate(q_i, qd).x
    x_00 = m.with_output_weight(0.0).evaluate(q_i, qd).x
    # x_mu is linear in mu between the chord's extension (mu = 0) and the tip (mu = 1)
    np.testing.assert_allclose(x_07, x_00 + 0.7 * (x_tip - x_00), atol=1e-12)
    # re-weighting a weighted model refers to the tip, not to the weighted point
    np.testing.assert_allclose(m.with_output_weight(0.7).with_output_weight(1.0).evaluate(q_i, qd).x, x_tip,
                               atol=1e-12)
    np.testing.assert_allclose(m.with_output_weight(0.5).with_output_weight(0.7).evaluate(q_i, qd).x, x_07,
                               atol=1e-12)
