"""Beam FE of the links (fem_data.beam) against analytic beam theory and hand-computed mass properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from fem_data.beam import (
    analytic_eb_beta_l,
    analytic_eb_frequencies_hz,
    assemble_beam,
    element_shape_functions,
    link_fe,
    mesh_nodes,
)
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot

ROBOT = default_robot()

# textbook beta*L roots (the brief's table), independent of the code's root finder
BETA_L = {
    "clamped-free": [1.875104, 4.694091, 7.854757, 10.995541],
    "pinned-pinned": [math.pi * k for k in (1, 2, 3, 4)],
    "free-free": [4.730041, 7.853205, 10.995608, 14.137165],
}


def _fixed_dofs(fe, bc):
    last = fe.n_nodes - 1
    return {"clamped-free": [0, 1, 2], "pinned-pinned": [0, 1, 3 * last + 1], "free-free": []}[bc]


def bending_frequencies(fe, bc, n=4):
    """Lowest n bending frequencies (Hz) of the full FE model, by a dense solve written here.

    Reciprocal problem M x = mu (K + s M) x, lambda = 1/mu - s: accurate lowest eigenvalues although the
    spectrum spans ~10 decades; the shift s > 0 admits the rigid-body modes of free-free.
    """
    M, K = fe.M.toarray(), fe.K.toarray()
    free = np.setdiff1d(np.arange(fe.n_dof), _fixed_dofs(fe, bc))
    s = 100.0
    m = min(free.size, n + 8)  # the lowest n + 8 cover rigid-body and any axial modes below the nth bending one
    mu, V = scipy.linalg.eigh(M[np.ix_(free, free)], K[np.ix_(free, free)] + s * M[np.ix_(free, free)],
                              subset_by_index=[free.size - m, free.size - 1])
    lam, V = 1.0 / mu[::-1] - s, V[:, ::-1]
    full = np.zeros((fe.n_dof, m))
    full[free] = V
    axial = np.abs(full[0::3]).max(axis=0) > 1e-6 * np.abs(full[1::3]).max(axis=0)
    keep = (~axial) & (lam > 1e-3)  # drop axial and rigid-body modes (lam ~ 0)
    assert keep.sum() >= n
    return np.sqrt(lam[keep][:n]) / (2 * math.pi)


def classical(fe, bc, n=4):
    bl = np.asarray(BETA_L[bc][:n])
    return bl**2 * math.sqrt(fe.EI / (fe.rhoA * fe.length**4)) / (2 * math.pi)


def rayleigh_frequencies(fe, bc, n=4):
    """Exact frequencies (Hz) of the Rayleigh beam (EB + rotary inertia), from the 4x4 frequency determinant.

    EI v'''' + rho I w^2 v'' - rho A w^2 v = 0, v = C1 cosh(a x) + C2 sinh(a x) + C3 cos(b x) + C4 sin(b x);
    clamped: v = v' = 0; pinned: v = v'' = 0; free: v'' = 0 and EI v''' + rho I w^2 v' = 0.
    """
    EI, rhoA, L = fe.EI, fe.rhoA, fe.length
    rhoI = fe.material.rho * fe.section.I_bending

    def rows(kind, x, a, b, w2):
        ch, sh, c, s = math.cosh(a * x), math.sinh(a * x), math.cos(b * x), math.sin(b * x)
        d0 = [ch, sh, c, s]
        d1 = [a * sh, a * ch, -b * s, b * c]
        d2 = [a * a * ch, a * a * sh, -b * b * c, -b * b * s]
        d3 = [a**3 * sh, a**3 * ch, b**3 * s, -(b**3) * c]
        if kind == "clamped":
            return [d0, d1]
        if kind == "pinned":
            return [d0, d2]
        return [d2, [EI * p + rhoI * w2 * q for p, q in zip(d3, d1, strict=True)]]

    ends = {"clamped-free": ("clamped", "free"), "pinned-pinned": ("pinned", "pinned"), "free-free": ("free", "free")}
    k0, k1 = ends[bc]

    def det(f):
        w2 = (2 * math.pi * f) ** 2
        b_ = rhoI * w2
        D = math.sqrt(b_ * b_ + 4 * EI * rhoA * w2)
        a = math.sqrt((-b_ + D) / (2 * EI))
        b = math.sqrt((b_ + D) / (2 * EI))
        A = np.array(rows(k0, 0.0, a, b, w2) + rows(k1, L, a, b, w2))
        A /= np.abs(A).max(axis=1, keepdims=True)
        return np.linalg.det(A)

    out = []
    for f_eb in classical(fe, bc, n):
        out.append(scipy.optimize.brentq(det, 0.99 * f_eb, 1.000001 * f_eb, xtol=1e-14 * f_eb, rtol=1e-15))
    return np.array(out)


def test_analytic_roots_match_table():
    for bc, table in BETA_L.items():
        np.testing.assert_allclose(analytic_eb_beta_l(bc, 4), table, rtol=2e-7)


@pytest.mark.parametrize("link", ["long", "short"])
@pytest.mark.parametrize("bc", ["clamped-free", "pinned-pinned", "free-free"])
def test_default_mesh_matches_classical_eb(link, bc):
    """Without rotary inertia the FE is the classical EB beam: first 4 bending frequencies within 1e-4."""
    fe = link_fe(ROBOT, link, payload=False, rotary_inertia=False)
    f = bending_frequencies(fe, bc)
    err = np.abs(f / classical(fe, bc) - 1)
    assert err.max() <= 1e-4, err
    assert np.all(f >= classical(fe, bc) * (1 - 1e-12))  # conforming FE: from above


@pytest.mark.parametrize("link", ["long", "short"])
@pytest.mark.parametrize("bc", ["clamped-free", "pinned-pinned", "free-free"])
def test_default_mesh_matches_rayleigh_beam(link, bc):
    """With rotary inertia (the default) the FE converges to the Rayleigh beam: within 1e-4 on 4 modes."""
    fe = link_fe(ROBOT, link, payload=False)
    f = bending_frequencies(fe, bc)
    fr = rayleigh_frequencies(fe, bc)
    assert np.abs(f / fr - 1).max() <= 1e-4
    # and the determinant solution agrees with the closed form where there is one (pinned-pinned)
    if bc == "pinned-pinned":
        beta = np.arange(1, 5) * math.pi / fe.length
        rhoI = fe.material.rho * fe.section.I_bending
        closed = np.sqrt(fe.EI * beta**4 / (fe.rhoA + rhoI * beta**2)) / (2 * math.pi)
        np.testing.assert_allclose(fr, closed, rtol=1e-10)


def test_convergence_order_h4():
    """EB frequency error ~ h^4 under uniform refinement (observed order in [3.7, 4.3]).

    The reference needs more digits than the 7-digit table: the roots of cos(bL) cosh(bL) = -1 to 1e-15
    (checked against the table above).
    """
    errs = []
    for n in (14, 28, 56):
        fe = link_fe(ROBOT, "long", elements=n, payload=False, rotary_inertia=False)
        exact = analytic_eb_frequencies_hz("clamped-free", 4, fe.length, fe.EI, fe.rhoA)
        errs.append(bending_frequencies(fe, "clamped-free") / exact - 1)
    errs = np.array(errs)
    assert np.all(errs > 0)
    order = np.log2(errs[:-1] / errs[1:])
    # mode 1 on the finest mesh has a discretisation error ~6e-10, the size of the round-off of the discrete
    # problem itself (stiffness entries ~1e7 cancel to a modal stiffness ~1e2): judged on the first step only
    assert 3.7 < order[0, 0] < 4.3, order
    assert np.all((3.7 < order[:, 1:]) & (order[:, 1:] < 4.3)), order


def test_mesh_has_key_points_and_is_uniform_when_possible():
    fe = link_fe(ROBOT, "long")
    assert fe.n_elements == ROBOT.long_link.elements
    for name, x in {"A": 0.0, "G1": 0.10, "G2": 0.25, "C": 0.35, "G3": 0.45, "E": 0.70}.items():
        assert fe.x_nodes[fe.node_sets[name]] == pytest.approx(x, abs=1e-12)
    h = np.diff(link_fe(ROBOT, "long", elements=28).x_nodes)
    np.testing.assert_allclose(h, 0.025, rtol=1e-12)
    h = np.diff(link_fe(ROBOT, "long", elements=20).x_nodes)
    assert h.max() / h.min() < 1.2 and h.sum() == pytest.approx(0.70)
    short = link_fe(ROBOT, "short")
    assert dict(short.node_sets) == {"B": 0, "C": short.n_nodes - 1}
    np.testing.assert_allclose(np.diff(short.x_nodes), 0.30 / short.n_elements, rtol=1e-12)


def test_mesh_nodes_minimises_largest_element():
    x = mesh_nodes([0.0, 0.1, 0.7], 7)
    assert np.diff(x).max() == pytest.approx(0.1)  # 1 + 6 elements of 0.1 m


@pytest.mark.parametrize("elements", [4, 1, 0, -3, 2.5])
def test_too_few_elements_is_a_parameter_error(elements):
    with pytest.raises(ParameterError) as err:
        link_fe(ROBOT, "long", elements=elements)
    assert "elements" in err.value.name and ">= 5" in err.value.limit


def test_bad_link_and_formulation():
    with pytest.raises(ParameterError):
        link_fe(ROBOT, "middle")
    with pytest.raises(ParameterError):
        link_fe(ROBOT, "long", formulation="euler")


def test_mass_properties_from_rigid_body_modes():
    """Total mass, centre of mass and rotary inertia about A of strip + bracket + end-effector, by hand."""
    fe = link_fe(ROBOT, "long")
    R = fe.rigid_body_modes()
    G = R.T @ (fe.M @ R)
    L, t, h, rho = 0.70, 1.5e-3, 0.040, 7850.0
    m_strip = rho * t * h * L
    mb, Jb, xb = 0.10, 2e-5, 0.35
    me, Je, xe = 0.25, 1e-4, 0.70
    m = m_strip + mb + me
    first = m_strip * L / 2 + mb * xb + me * xe
    J_A = m_strip * L**2 / 3 + rho * L * h * t**3 / 12 + mb * xb**2 + Jb + me * xe**2 + Je
    assert G[0, 0] == pytest.approx(m, rel=1e-12) and G[1, 1] == pytest.approx(m, rel=1e-12)
    assert G[1, 2] / m == pytest.approx(first / m, rel=1e-12)  # centre of mass x
    assert G[0, 2] == pytest.approx(0.0, abs=1e-14)
    assert G[2, 2] == pytest.approx(J_A, rel=1e-12)
    # rigid-body modes are stress-free
    assert np.abs(fe.K @ R).max() < 1e-9 * abs(fe.K).max()


def test_bare_strip_and_short_link_have_no_payload():
    assert link_fe(ROBOT, "long", payload=False).payloads == ()
    assert link_fe(ROBOT, "short", payload=True).payloads == ()
    fe = link_fe(ROBOT, "short")
    R = fe.rigid_body_modes()
    assert (R.T @ fe.M @ R)[0, 0] == pytest.approx(ROBOT.short_link.mass, rel=1e-12)


def test_curvature_and_displacement_rows_reproduce_a_cubic_field():
    """Hermite elements represent v = a x^3 + b x exactly: rows give v, v', v'' = 6 a x at any x (nodes too)."""
    fe = link_fe(ROBOT, "long")
    a, b, c = 0.3, -0.02, 1e-3
    x = fe.x_nodes
    u = np.zeros(fe.n_dof)
    u[0::3] = c * x  # linear axial field
    u[1::3] = a * x**3 + b * x
    u[2::3] = 3 * a * x**2 + b
    for xp in (0.0, 0.1, 0.123, 0.35, 0.6999, 0.70):
        ux, uy = fe.displacement_rows(xp) @ u
        assert ux == pytest.approx(c * xp, abs=1e-15)
        assert uy == pytest.approx(a * xp**3 + b * xp, abs=1e-14)
        assert fe.slope_row(xp) @ u == pytest.approx(3 * a * xp**2 + b, abs=1e-13)
        assert fe.curvature_row(xp) @ u == pytest.approx(6 * a * xp, abs=1e-11)
    with pytest.raises(ParameterError):
        fe.curvature_row(0.8)


def test_dof_numbering():
    fe = link_fe(ROBOT, "long")
    c = fe.node_sets["C"]
    assert fe.dof("C", "ux") == 3 * c and fe.dof("C", "uy") == 3 * c + 1 and fe.dof(c, "rz") == 3 * c + 2
    with pytest.raises(ParameterError):
        fe.dof("Z", "ux")
    with pytest.raises(ParameterError):
        fe.dof("A", "rx")


# ---- Timoshenko --------------------------------------------------------------------------------------------

def _timoshenko_pinned_pinned(fe, n):
    """Exact simply-supported Timoshenko frequencies (lower branch) in Hz."""
    s, m = fe.section, fe.material
    kGA = s.shear_factor * m.G * s.area
    EI, rhoA, rhoI = m.E * s.I_bending, m.rho * s.area, m.rho * s.I_bending
    out = []
    for k in range(1, n + 1):
        a = k * math.pi / fe.length
        # det [[kGA a^2 - rhoA w2, -kGA a], [-kGA a, EI a^2 + kGA - rhoI w2]] = 0
        c2 = rhoA * rhoI
        c1 = -(rhoA * (EI * a * a + kGA) + rhoI * kGA * a * a)
        c0 = kGA * a * a * EI * a * a
        w2 = (-c1 - math.sqrt(c1 * c1 - 4 * c2 * c0)) / (2 * c2)
        out.append(math.sqrt(w2) / (2 * math.pi))
    return np.array(out)


def test_timoshenko_element_stiffness_from_energy():
    """The closed-form element stiffness equals EI ∫ θ'^2 + kappa G A ∫ (v' - θ)^2 of the shape functions."""
    robot = ROBOT.replace(short_link={"section": {"thickness": 0.05}})
    fe = link_fe(robot, "short", elements=4, payload=False, formulation="timoshenko")
    Le, phi = fe.element_lengths[0], fe.shear_phi[0]
    assert phi > 1.0
    xi, w = np.polynomial.legendre.leggauss(6)
    xi, w = 0.5 * (xi + 1), 0.5 * w * Le
    _, N_v, N_t, N_k = element_shape_functions(xi, Le, phi)
    d = 1e-6  # v' by central differences of the (cubic) N_v: exact to round-off
    dNv = (element_shape_functions(xi + d, Le, phi)[1] - element_shape_functions(xi - d, Le, phi)[1]) / (2 * d * Le)
    gamma = dNv - N_t
    kGA = fe.section.shear_factor * fe.material.G * fe.section.area
    K_energy = fe.EI * (N_k.T * w) @ N_k + kGA * (gamma.T * w) @ gamma
    _, K_one = assemble_beam(np.array([0.0, Le]), fe.section, fe.material, "timoshenko")
    K_fe = K_one.toarray()[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])]
    np.testing.assert_allclose(K_fe, K_energy, rtol=1e-6, atol=1e-8 * np.abs(K_fe).max())
    # and shear strain is constant along the element (the interdependent interpolation)
    assert np.ptp(gamma, axis=0).max() < 1e-6 * np.abs(gamma).max()


def test_timoshenko_cantilever_static_tip_deflection_is_exact():
    robot = ROBOT.replace(short_link={"section": {"thickness": 0.02}})
    fe = link_fe(robot, "short", elements=6, payload=False, formulation="timoshenko")
    K = fe.K.toarray()
    free = np.arange(3, fe.n_dof)
    f = np.zeros(fe.n_dof)
    P = 10.0
    f[fe.dof("C", "uy")] = P
    u = np.zeros(fe.n_dof)
    u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
    kGA = fe.section.shear_factor * fe.material.G * fe.section.area
    L = fe.length
    assert u[fe.dof("C", "uy")] == pytest.approx(P * L**3 / (3 * fe.EI) + P * L / kGA, rel=1e-10)


@pytest.mark.slow
def test_timoshenko_thick_strip_matches_analytic_and_is_softer():
    robot = ROBOT.replace(short_link={"section": {"thickness": 0.03}})  # L / t = 10
    fe_t = link_fe(robot, "short", elements=96, payload=False, formulation="timoshenko")
    fe_b = link_fe(robot, "short", elements=96, payload=False)
    f_t = bending_frequencies(fe_t, "pinned-pinned", 3)
    f_b = bending_frequencies(fe_b, "pinned-pinned", 3)
    assert np.abs(f_t / _timoshenko_pinned_pinned(fe_t, 3) - 1).max() < 1e-4
    assert np.all(f_t < f_b * (1 - 0.01)) and f_t[2] < 0.95 * f_b[2]
    # refinement: the error falls by > 3.5x per halving of h
    coarse = bending_frequencies(link_fe(robot, "short", elements=24, payload=False, formulation="timoshenko"),
                                 "pinned-pinned", 3)
    fine = bending_frequencies(link_fe(robot, "short", elements=48, payload=False, formulation="timoshenko"),
                               "pinned-pinned", 3)
    exact = _timoshenko_pinned_pinned(fe_t, 3)
    assert np.all(np.abs(coarse / exact - 1) > 3.5 * np.abs(fine / exact - 1))


def test_timoshenko_tends_to_euler_bernoulli_for_slender_strips():
    """The Timoshenko-EB difference is small for the robot's strip and shrinks like (t/L)^2."""
    diffs = []
    for t in (1.5e-3, 0.75e-3):
        robot = ROBOT.replace(long_link={"section": {"thickness": t}})
        f_t = bending_frequencies(link_fe(robot, "long", payload=False, formulation="timoshenko"), "clamped-free")
        f_b = bending_frequencies(link_fe(robot, "long", payload=False), "clamped-free")
        diffs.append(1 - f_t / f_b)
    diffs = np.array(diffs)
    assert np.all(diffs > 0)  # Timoshenko is softer
    assert diffs[0].max() < 2e-4
    np.testing.assert_allclose(diffs[0] / diffs[1], 4.0, rtol=0.02)
