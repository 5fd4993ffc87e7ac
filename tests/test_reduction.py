"""Modal and Craig-Bampton reduction and the point-cloud bridge, against the full FE model and beam statics."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from reduction import craig_bampton, modal_reduction, plant_bodies, point_cloud

ROBOT = default_robot()


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LAMBDA_EXU_CACHE", str(tmp_path / "cache"))


def full_frequencies(fe, fixed_dofs, n=12):
    """The lowest n frequencies (Hz) of the full FE model with the given DOFs fixed, rigid-body modes dropped.

    Solved as the reciprocal problem M x = mu (K + s M) x, mu = 1 / (lambda + s), which keeps the lowest
    eigenvalues accurate although the spectrum spans ~10 decades (s > 0 only to allow rigid-body modes).
    """
    free = np.setdiff1d(np.arange(fe.n_dof), fixed_dofs)
    K, M = fe.K.toarray()[np.ix_(free, free)], fe.M.toarray()[np.ix_(free, free)]
    s = 100.0
    m = min(free.size, n + 3)
    lam = np.sort(1.0 / scipy.linalg.eigh(M, K + s * M, eigvals_only=True,
                                           subset_by_index=[free.size - m, free.size - 1]) - s)
    return np.sqrt(lam[lam > 1e-3]) / (2 * math.pi)


# ---- point cloud ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("link, payload, formulation", [
    ("long", True, "euler-bernoulli"), ("long", False, "euler-bernoulli"), ("short", True, "euler-bernoulli"),
    ("long", True, "timoshenko"),
])
def test_point_cloud_reproduces_the_fe_mass(link, payload, formulation):
    robot = ROBOT.replace(long_link={"section": {"thickness": 0.01}}) if formulation == "timoshenko" else ROBOT
    fe = link_fe(robot, link, payload=payload, formulation=formulation)
    pc = point_cloud(fe)
    M_points = (pc.T.T @ sp.diags(np.repeat(pc.masses, 3)) @ pc.T).toarray()
    M = fe.M.toarray()
    assert np.abs(M_points - M).max() <= 1e-10 * np.abs(M).max()
    assert pc.masses.sum() == pytest.approx(fe.rhoA * fe.length + sum(p.mass for p in fe.payloads), rel=1e-12)
    # interface points sit at the nodes, massless, with the section offsets
    c = pc.node_points[:, 0]
    np.testing.assert_allclose(pc.points[c, 0], fe.x_nodes)
    assert np.all(pc.masses[pc.node_points.ravel()] == 0)
    np.testing.assert_allclose(pc.points[pc.node_points[:, 1], 1], fe.section.thickness / 2)
    np.testing.assert_allclose(pc.points[pc.node_points[:, 3], 2], fe.section.height / 2)


def test_point_displacements_are_rigid_for_rigid_body_modes():
    fe = link_fe(ROBOT, "long")
    pc = point_cloud(fe)
    theta = 1e-3
    u = fe.rigid_body_modes() @ np.array([0.0, 0.0, theta])
    du = (pc.T @ u).reshape(-1, 3)
    # small rotation about the start node: (-theta y, theta x, 0)
    np.testing.assert_allclose(du[:, 0], -theta * pc.points[:, 1], atol=1e-15)
    np.testing.assert_allclose(du[:, 1], theta * pc.points[:, 0], atol=1e-15)
    assert np.all(du[:, 2] == 0)


# ---- Craig-Bampton --------------------------------------------------------------------------------------

def test_craig_bampton_with_all_fixed_modes_is_the_full_model():
    fe = link_fe(ROBOT, "long")
    n_interior = fe.n_dof - 3 - 2
    body = craig_bampton(fe, "A", {"C": ("ux", "uy")}, n_interior)
    f_full = full_frequencies(fe, [0, 1, 2])
    np.testing.assert_allclose(body.frequencies_hz[:10], f_full[:10], rtol=1e-6)
    # clamped frame + pinned C: drop the "static C uy" coordinate, compare with the FE held at C uy
    keep = [i for i, lab in enumerate(body.mode_labels) if lab != "static C uy"]
    f_red = np.sqrt(scipy.linalg.eigh(body.K_reduced[np.ix_(keep, keep)], body.M_reduced[np.ix_(keep, keep)],
                                      eigvals_only=True)) / (2 * math.pi)
    np.testing.assert_allclose(f_red[:10], full_frequencies(fe, [0, 1, 2, fe.dof("C", "uy")])[:10], rtol=1e-6)


def test_craig_bampton_with_enough_modes_matches_to_1e6():
    fe = link_fe(ROBOT, "long")
    body = craig_bampton(fe, "A", {"C": ("ux", "uy")}, 30)
    np.testing.assert_allclose(body.frequencies_hz[:4], full_frequencies(fe, [0, 1, 2])[:4], rtol=1e-6)


def test_craig_bampton_converges_monotonically():
    fe = link_fe(ROBOT, "long")
    f_full = full_frequencies(fe, [0, 1, 2])
    f = np.array([craig_bampton(fe, "A", {"C": ("ux", "uy")}, k).frequencies_hz[:4] for k in range(2, 11)])
    err = f / f_full[:4] - 1
    assert np.all(err > -1e-10)  # Rayleigh-Ritz: from above
    assert np.all(f[1:] <= f[:-1] * (1 + 1e-12))  # nested subspaces: no eigenvalue rises
    assert np.all(err[1:, 1:] < err[:-1, 1:])  # and the error strictly falls (modes 2-4)
    assert err[-1, 1:].max() < 5e-5


def test_craig_bampton_basis_structure():
    fe = link_fe(ROBOT, "long")
    body = craig_bampton(fe, "A", {"C": ("ux", "uy")}, 4)
    assert body.mode_labels == ("static C ux", "static C uy", "fixed 1", "fixed 2", "fixed 3", "fixed 4")
    assert body.frame_node == 0 and dict(body.interface_nodes) == {"C": fe.node_sets["C"]}
    assert body.boundary == "frame A clamped; interfaces C(ux,uy)"
    Psi = body.Psi
    assert np.all(Psi[0:3] == 0)  # frame node clamped in every mode
    bC = [fe.dof("C", "ux"), fe.dof("C", "uy")]
    np.testing.assert_allclose(Psi[bC], np.hstack([np.eye(2), np.zeros((2, 4))]), atol=1e-15)
    # fixed-interface modes are mass-normalised
    np.testing.assert_allclose(body.M_reduced[2:, 2:], np.eye(4), atol=1e-10)
    np.testing.assert_allclose(body.M_reduced, Psi.T @ fe.M @ Psi, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(body.K_reduced, Psi.T @ fe.K @ Psi, rtol=1e-12, atol=1e-6)


def test_static_modes_and_gauge_strains_give_beam_statics():
    """Cantilever with a tip load, CB interface at E: the tip deflection is PL^3/3EI and the gauge strains
    are (t/2) P (L - x_g) / EI (EB FE is nodally exact; the curvature is linear within elements)."""
    fe = link_fe(ROBOT, "long", payload=False)
    body = craig_bampton(fe, "A", {"E": ("ux", "uy")}, 2)
    P = 0.05
    f = np.zeros(fe.n_dof)
    f[fe.dof("E", "uy")] = P
    q = np.linalg.solve(body.K_reduced, body.Psi.T @ f)
    L, EI, t = fe.length, fe.EI, fe.section.thickness
    assert (body.Psi @ q)[fe.dof("E", "uy")] == pytest.approx(P * L**3 / (3 * EI), rel=1e-10)
    xg = np.array(ROBOT.sensors.gauge_positions)
    np.testing.assert_allclose(body.gauge_strain_matrix @ q, 0.5 * t * P * (L - xg) / EI, rtol=1e-9)
    np.testing.assert_allclose(body.displacement_matrix(0.5) @ q,
                               [0.0, P * 0.5**2 * (3 * L - 0.5) / (6 * EI)], rtol=1e-10, atol=1e-15)


# ---- modal ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bc", ["clamped-free", "pinned-pinned", "free-free"])
def test_modal_reduction_named_bcs(bc):
    fe = link_fe(ROBOT, "long")
    body = modal_reduction(fe, bc, 5)
    last = fe.n_nodes - 1
    fixed = {"clamped-free": [0, 1, 2], "pinned-pinned": [0, 1, 3 * last + 1], "free-free": []}[bc]
    np.testing.assert_allclose(body.frequencies_hz, full_frequencies(fe, fixed)[:5], rtol=1e-9)
    np.testing.assert_allclose(body.M_reduced, np.eye(5), atol=1e-10)
    assert np.all(body.Psi[fixed] == 0)
    assert body.boundary == bc and body.method == "modal"
    assert body.frame_node == (0 if bc == "clamped-free" else None)
    if bc == "free-free":  # only elastic modes: M-orthogonal to the rigid-body motions (mean-axis frame)
        R = fe.rigid_body_modes()
        assert np.abs(R.T @ fe.M @ body.Psi).max() < 1e-10
        assert body.frequencies_hz[0] > 1.0


@pytest.mark.parametrize("bc", ["clamped-free", "free-free"])
@pytest.mark.parametrize("link", ["long", "short"])
def test_modes_of_the_straight_strip_are_pure_bending(link, bc):
    """Axial and bending DOFs of a straight beam decouple exactly: the low modes carry no ux at all, and each
    mode satisfies K phi = w^2 M phi to round-off (a check on the eigenvectors, not only the eigenvalues)."""
    fe = link_fe(ROBOT, link, payload=False)
    body = modal_reduction(fe, bc, 6)
    P = body.Psi
    assert np.abs(P[0::3]).max() < 1e-12 * np.abs(P[1::3]).max()
    w2 = (2 * math.pi * body.frequencies_hz) ** 2
    residual = fe.K @ P - (fe.M @ P) * w2
    fixed = [0, 1, 2] if bc == "clamped-free" else []
    residual[fixed] = 0.0  # reactions at the clamp
    assert np.abs(residual).max() < 1e-9 * np.abs(fe.K @ P).max()


def test_modal_reduction_controller_case():
    """The long link's first mode, A pinned (ux, uy), C supported (uy): the controller model's coordinate."""
    fe = link_fe(ROBOT, "long")
    body = modal_reduction(fe, [("A", "ux"), ("A", "uy"), ("C", "uy")], 1)
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    assert body.frequencies_hz[0] == pytest.approx(full_frequencies(fe, fixed)[0], rel=1e-10)
    assert body.boundary == "fixed A ux, A uy, C uy" and dict(body.interface_nodes) == {"A": 0, "C": 14}
    assert body.gauge_strain_matrix.shape == (3, 1)
    # the same constraints given by index give the same key
    same = modal_reduction(fe, [(0, "uy"), (14, "uy"), ("A", "ux")], 1)
    assert same.key == body.key
    assert modal_reduction(fe, "pinned-pinned", 1).key != body.key


def test_reduction_errors_name_the_parameter():
    fe = link_fe(ROBOT, "long")
    for bad in (0, -1, 1.5):
        with pytest.raises(ParameterError) as err:
            modal_reduction(fe, "clamped-free", bad)
        assert err.value.name == "n_modes"
    with pytest.raises(ParameterError):
        modal_reduction(fe, "clamped-clamped-free", 2)
    with pytest.raises(ParameterError):
        modal_reduction(fe, [("Q", "ux")], 2)
    with pytest.raises(ParameterError) as err:
        modal_reduction(fe, "clamped-free", 10_000)
    assert err.value.name == "n_modes"
    with pytest.raises(ParameterError):
        craig_bampton(fe, "A", {"A": ("ux",)}, 2)
    with pytest.raises(ParameterError):
        craig_bampton(fe, "A", {"C": ("uz",)}, 2)
    with pytest.raises(ParameterError):
        craig_bampton(fe, "A", {"C": ("ux",)}, -1)


# ---- plant bodies ---------------------------------------------------------------------------------------

def test_plant_bodies_follow_the_reduction_settings():
    long_body, short_body = plant_bodies(ROBOT)
    assert long_body.method == short_body.method == "craig-bampton"
    assert long_body.n_modes == ROBOT.reduction.long_modes and short_body.n_modes == ROBOT.reduction.short_modes
    assert long_body.mode_labels[:2] == ("static C ux", "static C uy")
    assert long_body.frame_node == 0 and short_body.frame_node == 0
    assert short_body.interface_nodes["C"] == short_body.x_nodes.size - 1
    assert long_body.fe.total_mass == pytest.approx(ROBOT.long_link.mass + 0.10 + 0.25, rel=1e-12)
    assert long_body.point_masses.sum() == pytest.approx(long_body.fe.total_mass, rel=1e-12)
    assert short_body.gauge_strain_matrix.shape == (0, 3)
    modal = plant_bodies(ROBOT.replace(reduction={"method": "modal", "long_modes": 3, "short_modes": 2}))
    assert [b.method for b in modal] == ["modal", "modal"] and [b.n_modes for b in modal] == [3, 2]


def test_point_mode_basis_is_T_Psi_and_body_is_immutable_and_picklable():
    fe = link_fe(ROBOT, "long")
    body = craig_bampton(fe, "A", {"C": ("ux", "uy")}, 4)
    np.testing.assert_allclose(body.point_mode_basis, point_cloud(fe).T @ body.Psi, rtol=0, atol=0)
    with pytest.raises(ValueError):
        body.Psi[0, 0] = 1.0
    with pytest.raises(AttributeError):
        body.name = "x"  # type: ignore[misc]
    with pytest.raises(TypeError):
        body.node_sets["Z"] = 3  # type: ignore[index]
    clone = pickle.loads(pickle.dumps(body))
    assert clone.key == body.key and clone.mode_labels == body.mode_labels
    np.testing.assert_array_equal(clone.point_mode_basis, body.point_mode_basis)
    assert dict(clone.node_sets) == dict(body.node_sets) and clone.fe.payloads[0].mass == 0.10
