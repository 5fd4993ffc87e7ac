"""Reduced bodies in Exudyn (lambda_exu.ffrf): eigenfrequencies, statics, markers, planar constraints."""

from __future__ import annotations

import math

import exudyn as exu
import numpy as np
import pytest

from fem_data.beam import link_fe
from fem_data.parameters import default_robot
from lambda_exu.ffrf import FFRFHandles, add_reduced_body, constrain_frame, planarize
from reduction import craig_bampton, modal_reduction, plant_bodies

ROBOT = default_robot()


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LAMBDA_EXU_CACHE", str(tmp_path / "cache"))


def _settings():
    s = exu.SimulationSettings()
    s.linearSolver.solverType = exu.LinearSolverType.EXUdense
    s.solution.file.write = False
    s.staticSolver.verboseMode = 0
    return s


def _dense(container):
    """Dense matrix of an Exudyn MatrixContainer (its sparse triplets)."""
    d = container.GetPythonObject()
    A = np.zeros((d["numberOfRows"], d["numberOfColumns"]))
    for r, c, v in np.asarray(d["triplets"]).reshape(-1, 3):
        A[int(r), int(c)] += v
    return A


def _system():
    sc = exu.SystemContainer()
    return sc, sc.AddSystem()


def _exudyn_frequencies(mbs):
    f, _ = mbs.ComputeODE2Eigenvalues(_settings(), useSparseSolver=False, convert2Frequencies=True)
    return np.sort(np.asarray(f))


@pytest.mark.parametrize("which", ["long CB", "short CB", "long modal pinned", "long clamped-free"])
def test_frame_fixed_exudyn_frequencies_equal_the_reduced_body(which):
    long_body, short_body = plant_bodies(ROBOT)
    fe = link_fe(ROBOT, "long")
    body = {"long CB": long_body, "short CB": short_body,
            "long modal pinned": modal_reduction(fe, [("A", "ux"), ("A", "uy"), ("C", "uy")], 4),
            "long clamped-free": modal_reduction(fe, "clamped-free", 5)}[which]
    sc, mbs = _system()
    h = add_reduced_body(mbs, body, position=(0.3, 0.05), angle=0.8)
    constrain_frame(mbs, h, range(6))
    mbs.Assemble()
    f = _exudyn_frequencies(mbs)
    f = f[f > 1e-6 * f.max()]  # ComputeODE2Eigenvalues reports the constrained frame coordinates as 0 Hz
    np.testing.assert_allclose(f, body.frequencies_hz, rtol=1e-6)
    assert h.n_modes == body.n_modes


def test_exudyn_reduced_mass_is_the_fe_reduced_mass():
    long_body, _ = plant_bodies(ROBOT)
    sc, mbs = _system()
    h = add_reduced_body(mbs, long_body)
    obj = mbs.GetObject(h.object)
    M_exu = _dense(obj["massMatrixReduced"])
    np.testing.assert_allclose(M_exu, long_body.M_reduced, rtol=1e-9, atol=1e-12 * np.abs(long_body.M_reduced).max())
    assert obj["mass"] == pytest.approx(long_body.fe.total_mass, rel=1e-12)
    # centre of mass of strip + bracket + end-effector, along the link
    L = 0.70
    m_s = ROBOT.long_link.mass
    x_cm = (m_s * L / 2 + 0.10 * 0.35 + 0.25 * L) / (m_s + 0.35)
    np.testing.assert_allclose(obj["centerOfMass"], [x_cm, 0, 0], atol=1e-12)


def test_tip_load_gives_the_cantilever_deflection():
    fe = link_fe(ROBOT, "long", payload=False)
    body = craig_bampton(fe, "A", {"E": ("ux", "uy")}, 2)
    sc, mbs = _system()
    h = add_reduced_body(mbs, body)
    constrain_frame(mbs, h, range(6))
    P = 0.01  # N; small, the FFRF body is geometrically linear in its modal coordinates
    mE = h.position_marker(mbs, "E")
    mbs.AddLoad(exu.itemInterface.LoadForceVector(markerNumber=mE, loadVector=[0.0, P, 0.0]))
    mbs.Assemble()
    mbs.SolveStatic(_settings())
    q = mbs.GetNodeOutput(h.modal_node, exu.OutputVariableType.Coordinates)
    tip = mbs.GetMarkerOutput(mE, exu.OutputVariableType.Position)
    expected = P * fe.length**3 / (3 * fe.EI)
    assert tip[1] == pytest.approx(expected, rel=1e-9)
    assert (body.Psi @ q)[fe.dof("E", "uy")] == pytest.approx(expected, rel=1e-9)


def test_markers_follow_a_rigid_frame_motion():
    long_body, _ = plant_bodies(ROBOT)
    sc, mbs = _system()
    phi, pos = 0.6, np.array([0.2, -0.1])
    h = add_reduced_body(mbs, long_body, position=tuple(pos), angle=phi)
    assert isinstance(h, FFRFHandles)
    mC = h.position_marker(mbs, "C")
    mE = h.rigid_marker(mbs, "E")
    constrain_frame(mbs, h, range(6))
    mbs.Assemble()
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    pC = mbs.GetMarkerOutput(mC, exu.OutputVariableType.Position, exu.ConfigurationType.Initial)
    np.testing.assert_allclose(pC[:2], pos + rot @ [0.35, 0.0], atol=1e-14)
    pE = mbs.GetMarkerOutput(mE, exu.OutputVariableType.Position, exu.ConfigurationType.Initial)
    np.testing.assert_allclose(pE[:2], pos + rot @ [0.70, 0.0], atol=1e-14)
    A = np.asarray(mbs.GetMarkerOutput(mE, exu.OutputVariableType.RotationMatrix,
                                       exu.ConfigurationType.Initial)).reshape(3, 3)
    np.testing.assert_allclose(A[:2, :2], rot, atol=1e-12)
    assert h.node_point("C") == long_body.node_points[long_body.node_sets["C"], 0]


def test_planarized_free_body_has_three_rigid_motions_and_free_free_elastic_frequencies():
    """A free planar body with an elastic free-free basis (mean-axis frame): 3 zero frequencies (x, y, rot z),
    then exactly the free-free beam's elastic ones (the frame motion and the modes are M-orthogonal)."""
    fe = link_fe(ROBOT, "long", payload=False)
    body = modal_reduction(fe, "free-free", 4)
    sc, mbs = _system()
    h = add_reduced_body(mbs, body)
    planarize(mbs, h)
    mbs.Assemble()
    f = _exudyn_frequencies(mbs)
    zero = f < 1e-3
    assert zero.sum() == 3  # rigid planar motions x, y, rot z (the constrained coordinates are projected out)
    np.testing.assert_allclose(f[~zero], body.frequencies_hz, rtol=1e-6)


def test_damping_is_stiffness_proportional():
    long_body, _ = plant_bodies(ROBOT)
    sc, mbs = _system()
    h = add_reduced_body(mbs, long_body, damping_beta=5e-4)
    obj = mbs.GetObject(h.object)
    D = _dense(obj["dampingMatrixReduced"])
    np.testing.assert_allclose(D, 5e-4 * long_body.K_reduced, rtol=1e-9, atol=1e-12 * np.abs(D).max())


def test_free_flexible_body_conserves_the_point_cloud_energy():
    """A free planar CB body (payloads on), spinning and vibrating, no damping: the kinetic energy of the
    point cloud, 1/2 sum m_p |v_p|^2 with v_p = v_0 + ω × R x_p + R u_p' evaluated here from the points, plus
    1/2 q^T K q, stays constant under the energy-conserving Newmark rule (spectral radius 1)."""
    long_body, _ = plant_bodies(ROBOT)
    sc, mbs = _system()
    h = add_reduced_body(mbs, long_body, position=(0.1, 0.2), angle=0.3, velocity=(0.2, -0.1), angular_velocity=3.0)
    planarize(mbs, h)
    mbs.Assemble()
    mbs.SetNodeParameter(h.modal_node, "initialCoordinates_t", [0.0, 0.0, 0.05, -0.02, 0.01, 0.0])
    mbs.Assemble()
    P, x_ref, m = long_body.point_mode_basis, long_body.points, long_body.point_masses
    out = exu.OutputVariableType

    def energy():
        q = np.asarray(mbs.GetNodeOutput(h.modal_node, out.Coordinates))
        q_t = np.asarray(mbs.GetNodeOutput(h.modal_node, out.Coordinates_t))
        v0 = np.asarray(mbs.GetNodeOutput(h.rigid_node, out.Velocity))
        R = np.asarray(mbs.GetNodeOutput(h.rigid_node, out.RotationMatrix)).reshape(3, 3)
        w = np.asarray(mbs.GetNodeOutput(h.rigid_node, out.AngularVelocity))
        x = (x_ref + (P @ q).reshape(-1, 3)) @ R.T
        v = v0 + np.cross(w, x) + (P @ q_t).reshape(-1, 3) @ R.T
        return 0.5 * np.sum(m[:, None] * v * v) + 0.5 * q @ long_body.K_reduced @ q

    energies = []
    mbs.SetPreStepUserFunction(lambda mbs_, t: energies.append(energy()) or True)
    s = _settings()
    s.timeIntegration.numberOfSteps = 1000
    s.timeIntegration.endTime = 0.5
    s.timeIntegration.verboseMode = 0
    s.timeIntegration.generalizedAlpha.spectralRadius = 1.0
    mbs.SolveDynamic(s)
    energies = np.array(energies)
    assert energies.size >= 1000 and energies[0] > 0.5
    assert np.ptp(energies) / energies[0] < 3e-4  # measured 7e-5
