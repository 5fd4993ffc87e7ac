"""The geometrically nonlinear plant (lambda_exu.nonlinear) against independent truths.

* small-amplitude eigenfrequencies (sliders locked) vs the unreduced FE of the locked mechanism and the
  FFRF plant; stiffness-proportional damping: every mode ζ = π f β;
* a large-deflection cantilever vs the elastica (shooting with scipy here, checked against the published
  Bisshopp-Drucker values);
* the locked mechanism under a transverse tip force vs an elastica of the long link with the short link
  as a pinned strut (shooting), and the foreshortening quadratic in the force;
* energy conserved without damping and friction;
* at small amplitude the same sensors and truth as the FFRF plant on a slow line with the same controller.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, fsolve

from fem_data.assembly import assemble_locked_mechanism
from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.nonlinear import NonlinearPlant, cantilever_tip
from lambda_exu.plant import LambdaPlant, PlantOptions

ROBOT = default_robot()
NONLINEAR = PlantOptions(formulation="nonlinear")
LOCKED = PlantOptions(formulation="nonlinear", lock_sliders=True)


# ---------------------------------------------------------------------------------------------- elastica
def elastica_cantilever(k: float) -> tuple[float, float]:
    """Tip (u, v)/L of an inextensible clamped cantilever under a fixed transverse tip force, k = P L^2/EI.

    θ'' = -k cos θ on s in [0, 1], θ(0) = 0, θ'(1) = 0 (no tip moment); shooting on θ'(0).
    """
    def rhs(s, y):
        return [y[1], -k * math.cos(y[0]), math.cos(y[0]), math.sin(y[0])]

    def end(kappa0):
        return solve_ivp(rhs, (0, 1), [0.0, kappa0, 0.0, 0.0], rtol=1e-12, atol=1e-12).y[:, -1]

    kappa0 = brentq(lambda c: end(c)[1], 1e-9, k)
    y = end(kappa0)
    return 1.0 - y[2], y[3]


# Tabulated elastica (Mattiasson 1981, elliptic integrals; the vertical values are Bisshopp-Drucker's
# 0.3017 and 0.4935). The horizontal values sometimes quoted with them, 0.0566 and 0.1597, are off by
# 2e-4 and 9e-4: this shooting reproduces the 5-digit table at every load.
@pytest.mark.parametrize("k, u_pub, v_pub", [(1.0, 0.05643, 0.30172), (2.0, 0.16064, 0.49346),
                                             (3.0, 0.25442, 0.60325), (5.0, 0.38763, 0.71379)])
def test_elastica_shooting_matches_published_table(k, u_pub, v_pub):
    u, v = elastica_cantilever(k)
    assert abs(u - u_pub) < 1e-5 and abs(v - v_pub) < 1e-5


@pytest.mark.parametrize("k", [1.0, 2.0])
def test_large_deflection_cantilever_matches_elastica(k):
    u, v = elastica_cantilever(k)
    tip = cantilever_tip(ROBOT.long_link, 56, k)
    # measured (56 elements): u within 1.1e-4, v within 2.4e-5 relative
    assert tip["u"] == pytest.approx(u, rel=5e-3)
    assert tip["v"] == pytest.approx(v, rel=5e-3)


def elastica_locked_mechanism(robot, pose, F: np.ndarray) -> np.ndarray:
    """Displacement of E (m) of the locked mechanism under a global force F (N) at E, by shooting.

    The long link is an extensible elastica from the moment-free pin A, with the short link's force at C
    and F at E (no moment at E); the short link, pinned at B and C and unloaded between, is a straight
    strut of axial stiffness EA/L_s. Unknowns: the slope at A and the force the link carries from A.
    """
    lk, sk = robot.long_link, robot.short_link
    EI = lk.material.E * lk.section.I_bending
    EA = lk.material.E * lk.section.area
    EA_s = sk.material.E * sk.section.area
    sC, L, Ls = robot.joint_c.position_on_long, lk.length, sk.length

    def integrate(y0, s0, s1, n):
        def rhs(s, y):
            c, si = math.cos(y[2]), math.sin(y[2])
            eps = (n[0] * c + n[1] * si) / EA
            return [(1 + eps) * c, (1 + eps) * si, y[3] / EI, -((1 + eps) * (c * n[1] - si * n[0]))]
        return solve_ivp(rhs, (s0, s1), y0, rtol=1e-12, atol=1e-14).y[:, -1]

    def residual(z, F):
        th_A, nx, ny = z
        nA = np.array([nx, ny])
        yC = integrate([pose.A[0], pose.A[1], th_A, 0.0], 0.0, sC, nA)
        FC = nA - F
        d = yC[:2] - pose.B
        ell = math.hypot(*d)
        u = d / ell
        T = -(FC @ u)
        yE = integrate(list(yC), sC, L, F)
        return [FC @ np.array([-u[1], u[0]]), ell - Ls * (1 + T / EA_s), yE[3]], yE

    z = np.array([pose.alpha1, 0.0, 0.0])
    for frac in (0.25, 0.5, 0.75, 1.0):  # continuation in the load
        z = fsolve(lambda zz, f=frac: residual(zz, f * F)[0], z, xtol=1e-13)
    res, yE = residual(z, F)
    assert max(abs(r) for r in res) < 1e-9
    return yE[:2] - pose.E


# ---------------------------------------------------------------------------------------------- interface
def test_factory_returns_the_nonlinear_plant_and_ffrf_stays_default():
    p = LambdaPlant(ROBOT, options=NONLINEAR)
    assert type(p) is NonlinearPlant and isinstance(p, LambdaPlant)
    assert type(LambdaPlant(ROBOT)) is LambdaPlant
    assert PlantOptions().formulation == "ffrf"
    assert p.degrees_of_freedom()["redundant_constraints"] == 0
    with pytest.raises(ParameterError, match="formulation"):
        PlantOptions(formulation="linear")
    with pytest.raises(ParameterError, match="beam_elements"):
        PlantOptions(formulation="nonlinear", beam_elements=(2, 2))
    with pytest.raises(ParameterError, match="modal"):
        p.modal_deflection(1e-3)
    assert type(LambdaPlant(ROBOT).with_options(formulation="nonlinear")) is NonlinearPlant


def test_failure_modes_give_errors_naming_parameter_value_and_limit():
    from lambda_exu.animation import plant_for_result
    from lambda_exu.plant import DEFAULT_STEP_SIZES
    from lambda_exu.result import SimulationResult

    cases = [
        (lambda: PlantOptions(formulation="linear"), ["formulation", "'linear'", "'ffrf'", "'nonlinear'"]),
        (lambda: PlantOptions(formulation="nonlinear", beam_elements=(500, 48)), ["beam_elements", "500", "[4, 400]"]),
        (lambda: PlantOptions(formulation="nonlinear", beam_elements=(112,)), ["beam_elements", "(long, short)"]),
        (lambda: PlantOptions(formulation="nonlinear", step_size=True), ["step_size", "True", "> 0 s"]),
        (lambda: NonlinearPlant(ROBOT, options=PlantOptions()), ["options.formulation", "'ffrf'", "'nonlinear'"]),
        (lambda: LambdaPlant(ROBOT, options=NONLINEAR).modal_deflection(1e-3), ["modal coordinates", "FFRF"]),
        (lambda: LambdaPlant(ROBOT, options=NONLINEAR).static_response((1.0, 0.0)), ["lock_sliders", "False"]),
        (lambda: LambdaPlant(ROBOT, options=LOCKED).static_response((math.nan, 0.0)), ["force", "finite"]),
        (lambda: plant_for_result(SimulationResult(data={}, meta={"formulation": "nonlinear"})),
         ["plant.formulation", "'nonlinear'", "'ffrf' for a replay"]),
    ]
    for make, words in cases:
        with pytest.raises(ParameterError) as err:
            make()
        for word in words:
            assert word in str(err.value), (str(err.value), word)
    with pytest.raises(ParameterError, match="load_steps"):
        LambdaPlant(ROBOT, options=LOCKED).static_response((1.0, 0.0), load_steps=0)
    # the step: None is the formulation's default; the FFRF plant keeps 1 ms
    assert PlantOptions().step == DEFAULT_STEP_SIZES["ffrf"] == 1e-3
    assert NONLINEAR.step == DEFAULT_STEP_SIZES["nonlinear"] == 5e-4
    assert PlantOptions(formulation="nonlinear", step_size=1e-3).step == 1e-3


def test_recorded_keys_equal_the_ffrf_plants():
    from lambda_exu.plant import PDController

    ffrf = LambdaPlant(ROBOT).simulate(PDController(ROBOT.s_nominal), 0.01)
    nl = LambdaPlant(ROBOT, options=NONLINEAR).simulate(PDController(ROBOT.s_nominal), 0.01)
    assert set(nl.data) == set(ffrf.data)
    for key in ("t", "E", "tip", "s", "sensor_strain", "u_applied", "in_contact", "tool_compression", "alpha"):
        assert nl[key].shape == ffrf[key].shape, key
    np.testing.assert_allclose(nl["E"], ffrf["E"], atol=1e-12)  # at rest: the same pose
    np.testing.assert_allclose(nl["alpha"], ffrf["alpha"], atol=1e-12)


# ---------------------------------------------------------------------------------------------- linear
def test_small_amplitude_frequencies_equal_fe_and_ffrf():
    plant = LambdaPlant(ROBOT, options=LOCKED)
    f = np.array(plant.eigenfrequencies()["frequencies_hz"][:5])
    pose = plant.pose
    fe = assemble_locked_mechanism(link_fe(ROBOT, "long", elements=112), link_fe(ROBOT, "short", elements=48),
                                   pose.alpha1, pose.alpha2).frequencies_hz(5)
    f_ffrf = np.array(LambdaPlant(ROBOT, options=PlantOptions(lock_sliders=True)).eigenfrequencies()
                      ["frequencies_hz"][:5])
    # measured (default 112/48 elements): vs FE +3.1e-5 ... +8.9e-4 (2.62, 28.3, 38.7, 43.1, 95.8 Hz); vs FFRF
    # |.| <= 3.1e-4 on the first four; the FFRF plant's fifth is itself 4.0e-3 above the FE (its reduction)
    np.testing.assert_allclose(f, fe, rtol=1e-3)  # the 0.1 %
    np.testing.assert_allclose(f[:4], f_ffrf[:4], rtol=1e-3)
    np.testing.assert_allclose(f[4], f_ffrf[4], rtol=5e-3)


def test_damping_is_beta_k_and_zeta_is_pi_f_beta():
    import exudyn as exu
    from exudyn.solver import ComputeLinearizedSystem
    from scipy.linalg import eig

    plant = LambdaPlant(ROBOT, options=LOCKED)
    sims = exu.SimulationSettings()
    sims.linearSolver.solverType = exu.LinearSolverType.EXUdense
    M, K, D, _, N = ComputeLinearizedSystem(plant.mbs, sims, projectIntoConstraintNullspace=False,
                                            returnConstraintJacobian=True, returnConstraintNullspace=True)
    N = np.asarray(N).T
    Mn, Kn, Dn = (N.T @ np.asarray(X) @ N for X in (M, K, D))
    beta = ROBOT.long_link.damping_beta
    assert np.abs(Dn - beta * Kn).max() <= 1e-12 * np.abs(beta * Kn).max()
    n = Mn.shape[0]
    # the inverse of the state matrix [[0, I], [-M^-1 K, -M^-1 D]]: its largest eigenvalues are 1/λ of the
    # slowest modes, computed to round-off relative to those (the axial modes' kHz would swamp them in A)
    Ainv = np.block([[-np.linalg.solve(Kn, Dn), -np.linalg.solve(Kn, Mn)], [np.eye(n), np.zeros((n, n))]])
    lam = 1.0 / eig(Ainv, right=False)
    lam = lam[lam.imag > 0]
    wn = np.abs(lam)
    order = np.argsort(wn)[:4]
    zeta = -lam.real[order] / wn[order]
    f = wn[order] / (2 * math.pi)
    print(f"zeta / (pi f beta) - 1: {np.abs(zeta / (math.pi * f * beta) - 1).max():.3g}")
    np.testing.assert_allclose(zeta, math.pi * f * beta, rtol=1e-6)  # measured 5.7e-9 (112/48 elements)


# ---------------------------------------------------------------------------------------------- nonlinear statics
def test_foreshortening_under_transverse_tip_force_matches_elastica():
    plant = LambdaPlant(ROBOT, options=LOCKED)
    pose = plant.pose
    t = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])  # along the long link, A -> E
    n = np.array([-t[1], t[0]])
    along = {}
    for F in (1.0, 2.0, 4.0):
        dE = np.asarray(plant.static_response(tuple(F * n))["dE"])
        truth = elastica_locked_mechanism(ROBOT, pose, F * n)
        # measured: |dE - elastica| <= 2.5e-4 |dE| at 4 N
        assert np.linalg.norm(dE - truth) < 2e-3 * np.linalg.norm(truth)
        assert dE @ t == pytest.approx(truth @ t, rel=5e-3, abs=2e-6)
        along[F] = dE @ t
    # the FFRF plant (linear) has almost no along-link motion; the nonlinear one's is ~quadratic in F
    lin = LambdaPlant(ROBOT, options=PlantOptions(lock_sliders=True)).static_tip_displacement(tuple(4.0 * n))
    assert abs(np.asarray(lin["dE"]) @ t) < 0.1 * abs(along[4.0])
    assert along[4.0] / along[1.0] == pytest.approx(16.0, rel=0.1)
    assert along[2.0] / along[1.0] == pytest.approx(4.0, rel=0.05)


# ---------------------------------------------------------------------------------------------- dynamics
@pytest.mark.slow
def test_energy_conserved_without_damping_and_friction():
    from lambda_exu.plant import HoldController

    plant = LambdaPlant(ROBOT, options=PlantOptions(formulation="nonlinear", structural_damping=False,
                                                    friction=False, spectral_radius=1.0))
    res = plant.simulate(HoldController((20.0, -20.0), until=0.05), 2.0, record_period=0.01)
    e = np.array([plant.energy(q, v)["total"] for q, v in zip(res["coordinates"], res["velocities"], strict=True)])
    after = e[res.t >= 0.06]
    assert after.max() > 0.05  # the push put energy in
    # measured: see docs/decisions/110-nonlinear-plant-beam-element.md
    drift = (after.max() - after.min()) / after.mean()
    print(f"energy: mean {after.mean():.4g} J, drift (max - min) / mean {drift:.3g}")
    assert (after.max() - after.min()) < 2e-3 * after.mean()


@pytest.mark.slow
def test_slow_line_matches_ffrf_plant_at_small_amplitude():
    from control import PositionController, controller_model, line_trajectory
    from lambda_exu.kinematics import carriages_for_tip, rigid_pose

    E0 = rigid_pose(ROBOT, *ROBOT.s_nominal).E
    traj = line_trajectory(ROBOT, E0, E0 + [0.14, -0.14], 2.0)
    model = controller_model(ROBOT, "flexible")
    s0 = carriages_for_tip(ROBOT, E0)
    ref = LambdaPlant(ROBOT, s0=s0).simulate(PositionController(model, traj), 2.5)
    nl = LambdaPlant(ROBOT, s0=s0, options=NONLINEAR).simulate(PositionController(model, traj), 2.5)
    dE = np.linalg.norm(nl["E"] - ref["E"], axis=1).max()
    ds = np.abs(nl["sensor_s"] - ref["sensor_s"]).max()
    dstrain = np.abs(nl["sensor_strain"] - ref["sensor_strain"]).max()
    print(f"slow line: max |dE| {dE:.3g} m, max |ds| {ds:.3g} m, max |dstrain| {dstrain:.3g}, "
          f"strain peak {np.abs(ref['sensor_strain']).max():.3g}")
    # measured: |dE| 7.7 um, |ds| 3.7 um, |dstrain| 4.6e-8 of a 9.4e-6 peak (the same with 112/48 elements:
    # not the beam mesh; the FFRF reduction and the plants' different kinematics)
    assert dE < 1.5e-5
    assert ds < 1e-5
    assert dstrain < 0.02 * np.abs(ref["sensor_strain"]).max()


# ---------------------------------------------------------------------------------------------- convergence
_CRITERION_METRICS = {"line-fast": ("nrmse", "rms_m", "max_m", "osc_m", "peak_drive_force_n"),
                      "known-surface": ("force_nrmse", "position_nrmse")}


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["flexible", "rigid"])
@pytest.mark.parametrize("scenario", ["line-fast", "known-surface"])
def test_defaults_are_converged_under_one_refinement(scenario, controller):
    """Issue 13: one refinement (elements x 2, step / 2) of the default mesh and step changes the line-fast and
    known-surface metrics < 1 % (measured: docs/decisions/111-nonlinear-plant-convergence.md, at most 0.44 %)."""
    from lambda_exu.plant import DEFAULT_STEP_SIZES
    from studies.config import ScenarioConfig
    from studies.scenarios import run_scenario

    mesh = NonlinearPlant(ROBOT, options=NONLINEAR).beam_elements
    refined = {"formulation": "nonlinear", "beam_elements": [2 * mesh[0], 2 * mesh[1]],
               "step_size": DEFAULT_STEP_SIZES["nonlinear"] / 2}
    base = run_scenario(ScenarioConfig(scenario, controller=controller, plant={"formulation": "nonlinear"}))
    fine = run_scenario(ScenarioConfig(scenario, controller=controller, plant=refined))
    assert base["status"] == fine["status"] == "ok"
    changes = {m: fine[m] / base[m] - 1 for m in _CRITERION_METRICS[scenario]}
    print(f"{scenario}/{controller}: " + ", ".join(f"{m} {100 * c:+.3f} %" for m, c in changes.items()))
    assert all(abs(c) < 0.01 for c in changes.values()), changes
