"""The geometrically nonlinear plant: both links as Exudyn geometrically exact planar beams.

:class:`NonlinearPlant` is the robot of :class:`lambda_exu.plant.LambdaPlant` with the reduced FFRF links
replaced by chains of ``ObjectBeamGeometricallyExact2D`` elements (Simo-Reissner beams: large
displacements and rotations, axial, shear and bending strains; nodes ``NodeRigidBody2D`` with the
coordinates x, y, θ). A link's chord shortens when it bends (foreshortening), which the FFRF plant,
linear in its modal coordinates, cannot show. Everything else is the same robot and the same run:

* carriages: ``NodePoint2D`` + ``MassPoint2D`` on the rail (``CoordinateConstraint`` on y), drive
  ``LoadCoordinate`` on x saturated by the step hook, viscous (and optional regularized Coulomb)
  friction, optional compiled PD, optional locking, as in the FFRF plant;
* links: nodes at every key point of the FE mesh (:func:`fem_data.beam.mesh_nodes`: long A, the
  gauges, C, E; short B, C), section data from the robot (``EA``, ``κGA``, ``EI``, ``ρA``, ``ρI``),
  stiffness-proportional damping ``β EA``, ``β κGA``, ``β EI``: a damping matrix of exactly ``β K`` at
  the undeformed state (every mode ζ = π f β; tested);
* payloads: the bracket at C and the end-effector at E are ``ObjectRigidBody2D`` on the link's node
  (mass and rotary inertia: the node *is* the rigid body's node);
* pins A, B, C: ``ObjectJointRevolute2D`` on ``MarkerNodePosition`` (slider 1 with node A of the long
  link, slider 2 with node B of the short link, node C of the long link with node C of the short one);
* tool and wall: :class:`lambda_exu.contact.ContactLaw` in the step hook, applied as a force on node E
  and a torque on its rotation, as in the FFRF plant;
* the run: the same :class:`~lambda_exu.step_hook.StepHook` (controller with zero-order hold, checks,
  failures) and :class:`~lambda_exu.recorder.Recorder` (the same recorded keys) through the output map
  :class:`BeamOutputMap`. Every output of this plant is linear in its coordinates: the carriages, E,
  both points C and the tip rotation are node coordinates, a gauge strain is ``(t/2) θ'`` at the gauge
  node (the element curvature ``(θ_2 - θ_1)/L_e`` of the two elements beside it, interpolated linearly
  between their midpoints).

What differs in the recorded series: ``q_long`` and ``q_short`` are the links' node rotations relative
to their first node (rad, one column per node; the beam has no modal coordinates), ``alpha`` the
section angles at A and B (the FFRF frame angles are those of the links' clamped frame nodes, the
same at small deformation), ``coordinates``/``velocities`` this plant's ODE2 layout. See
docs/decisions/110-nonlinear-plant-beam-element.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from fem_data.beam import mesh_nodes
from fem_data.errors import ParameterError
from fem_data.parameters import Link, RobotParameters, Wall
from lambda_exu.kinematics import rigid_pose
from lambda_exu.outputs import I_RCL, I_RCS, I_RE, I_RZ, I_S1, N_LIN, OutputMap
from lambda_exu.plant import LambdaPlant, PlantOptions

__all__ = ["NonlinearPlant", "BeamOutputMap", "BeamChain", "add_beam_chain", "beam_mesh", "cantilever_tip",
           "DEFAULT_ELEMENT_LENGTH", "absolute_tolerance"]

#: default element length of the beam meshes in m (112 elements on the 0.70 m long link, 48 on the short one):
#: with the default step (:data:`lambda_exu.plant.DEFAULT_STEP_SIZES`) one refinement (elements x 2, step / 2)
#: changes the line-fast and known-surface metrics < 1 % (docs/decisions/111-nonlinear-plant-convergence.md)
DEFAULT_ELEMENT_LENGTH = 0.70 / 112
#: Newton's absolute tolerance of the beam plant with elements of 0.70/56 m (see :func:`absolute_tolerance`)
ABSOLUTE_TOLERANCE = 1e-6
_FFRF_ABS_TOL = PlantOptions().newton_absolute_tolerance


def absolute_tolerance(element_length: float) -> float:
    """Newton's absolute tolerance (residual norm) of beam elements of ``element_length`` m (the robot's section).

    The residual's round-off floor grows with the element stiffness ``EA / L_e`` (measured: from 56 to 112
    elements on the 0.70 m link x 4), so :data:`ABSOLUTE_TOLERANCE` (elements of 0.70/56 m) times
    ``max(1, (0.70/56) / element_length)^2``.
    """
    return ABSOLUTE_TOLERANCE * max(1.0, (0.70 / 56) / float(element_length)) ** 2


@dataclass(frozen=True)
class BeamChain:
    """One link as a chain of beam elements: its nodes and where their coordinates sit.

    Attributes
    ----------
    x_nodes : ndarray, shape (n,)
        Node positions along the undeformed link from its start in m.
    nodes : list of int
        Exudyn node numbers (``NodeRigidBody2D``), in order along the link.
    elements : list of int
        Exudyn object numbers of the beam elements.
    node_sets : dict of str to int
        Named nodes (index into ``nodes``): long ``A, C, E, G1..``, short ``B, C``.
    """

    x_nodes: np.ndarray
    nodes: list
    elements: list
    node_sets: dict


def beam_mesh(robot: RobotParameters, link: str, elements: int) -> tuple[np.ndarray, dict[str, int]]:
    """Node positions and named nodes of a link's beam mesh (nodes at every key point)."""
    if link == "long":
        par = robot.long_link
        named = {"A": 0.0, "C": float(robot.joint_c.position_on_long), "E": float(par.length)}
        named.update({f"G{i + 1}": float(g) for i, g in enumerate(robot.sensors.gauge_positions)})
    else:
        par = robot.short_link
        named = {"B": 0.0, "C": float(par.length)}
    x = mesh_nodes(sorted(set(named.values())), elements, f"plant.beam_elements ({link} link)")
    return x, {k: int(np.argmin(np.abs(x - v))) for k, v in named.items()}


def add_beam_chain(mbs: Any, par: Link, x_nodes: np.ndarray, node_sets: dict, start: tuple[float, float],
                   angle: float, damping_beta: float, name: str) -> BeamChain:
    """Add a straight undeformed link from ``start`` at ``angle`` as geometrically exact beam elements.

    Section data: ``EA``, ``κGA`` (κ = 5/6), ``EI``, ``ρA``, ``ρI``; damping ``β`` times each stiffness.
    """
    sec, mat = par.section, par.material
    EA, EI, GA = mat.E * sec.area, mat.E * sec.I_bending, sec.shear_factor * mat.G * sec.area
    rhoA, rhoI = mat.rho * sec.area, mat.rho * sec.I_bending
    c, s = math.cos(angle), math.sin(angle)
    nodes = [mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[start[0] + c * x, start[1] + s * x, angle],
                                             initialCoordinates=[0.0, 0.0, 0.0], initialVelocities=[0.0, 0.0, 0.0],
                                             name=f"{name}_node{i}"))
             for i, x in enumerate(x_nodes)]
    elements = []
    for i in range(len(nodes) - 1):
        elements.append(mbs.AddObject(eii.ObjectBeamGeometricallyExact2D(
            nodeNumbers=[nodes[i], nodes[i + 1]], length=float(x_nodes[i + 1] - x_nodes[i]), massPerLength=rhoA,
            crossSectionInertia=rhoI, bendingStiffness=EI, axialStiffness=EA, shearStiffness=GA,
            bendingDamping=damping_beta * EI, axialDamping=damping_beta * EA, shearDamping=damping_beta * GA)))
    return BeamChain(x_nodes=np.asarray(x_nodes, dtype=float), nodes=nodes, elements=elements,
                     node_sets=dict(node_sets))


def _gauge_rows(x_nodes: np.ndarray, node: int, half_thickness: float) -> tuple[list[int], list[float]]:
    """Node indices and weights of the strain ``(t/2) θ'`` at a node from the rotations of its neighbours.

    The elements' curvatures ``(θ_{i+1} - θ_i)/L_i`` are taken at the element midpoints and interpolated
    linearly to the node (exact for a moment linear along the link, as in statics between loads).
    """
    n = x_nodes.size
    if node == 0 or node == n - 1:  # an end: the curvature of the one element there
        i = 0 if node == 0 else n - 2
        L = x_nodes[i + 1] - x_nodes[i]
        return [i, i + 1], [-half_thickness / L, half_thickness / L]
    L1, L2 = x_nodes[node] - x_nodes[node - 1], x_nodes[node + 1] - x_nodes[node]
    w1, w2 = L2 / (L1 + L2), L1 / (L1 + L2)  # midpoints at -L1/2, +L2/2
    return ([node - 1, node, node + 1],
            [-half_thickness * w1 / L1, half_thickness * (w1 / L1 - w2 / L2), half_thickness * w2 / L2])


class BeamOutputMap(OutputMap):
    """:class:`~lambda_exu.outputs.OutputMap` of the beam plant: the same rows, all linear in the coordinates.

    The rows of the links' "frames" (x, y, angle) are zero, so ``E``, ``C`` and the tip angle are read as
    absolute node coordinates through the same point functions (``R(0) r = r``); the hook's checks,
    contact and sensors work unchanged.
    """

    def __init__(self, ref: np.ndarray, slider_x: tuple[int, int], E: int, C_long: int, C_short: int,
                 long_rot: np.ndarray, short_rot: np.ndarray, gauges: list[tuple[list[int], list[float]]]):
        self.ref = ref
        self.n_ode2 = ref.size
        self.n_gauges = len(gauges)
        self.long_rot, self.short_rot = np.asarray(long_rot), np.asarray(short_rot)
        # q_long/q_short: slices are not possible (node coordinates interleave), keep index arrays
        self.long_modal, self.short_modal = self.long_rot, self.short_rot
        W = np.zeros((N_LIN + self.n_gauges, self.n_ode2))
        W[I_S1, slider_x[0]] = 1.0
        W[I_S1 + 1, slider_x[1]] = 1.0
        for row, i0 in ((I_RE, E), (I_RCL, C_long), (I_RCS, C_short)):
            W[row, i0] = 1.0
            W[row + 1, i0 + 1] = 1.0
        W[I_RZ, E + 2] = 1.0
        for g, (idx, w) in enumerate(gauges):
            W[N_LIN + g, self.long_rot[idx]] = w
        self.c, self.W = W @ ref, W

    def _angles(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Section angles at A and B, and the node rotations relative to them (absolute coordinates X)."""
        th_l, th_s = X[..., self.long_rot], X[..., self.short_rot]
        return th_l[..., 0], th_s[..., 0], (th_l - th_l[..., :1], th_s - th_s[..., :1])

    def truth(self, q: np.ndarray, v: np.ndarray) -> dict[str, Any]:
        out = super().truth(q, v)
        x = self.ref + np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        a1, a2, (ql, qs) = self._angles(x)
        out.update({"alpha1": float(a1), "alpha2": float(a2), "q_long": ql, "q_short": qs,
                    "q_long_dot": v[self.long_rot] - v[self.long_rot[0]]})
        return out

    def truth_arrays(self, Q: np.ndarray, V: np.ndarray) -> dict[str, np.ndarray]:
        out = super().truth_arrays(Q, V)
        X = self.ref + np.asarray(Q, dtype=float).reshape(-1, self.n_ode2)
        a1, a2, (ql, qs) = self._angles(X)
        out.update({"alpha": np.column_stack([a1, a2]), "q_long": ql, "q_short": qs})
        return out


class NonlinearPlant(LambdaPlant):
    """The λ-robot with geometrically exact beam links: :class:`LambdaPlant`'s interface, nonlinear links.

    Made by ``LambdaPlant(robot, ..., options=PlantOptions(formulation="nonlinear"))`` (or directly).

    Parameters
    ----------
    robot, s0, wall, options
        As for :class:`LambdaPlant`; ``options.formulation`` must be ``"nonlinear"`` (default options:
        the nonlinear ones). ``options.beam_elements`` sets the mesh (default: elements of about
        :data:`DEFAULT_ELEMENT_LENGTH`).
    bodies
        Not used (the links are not reduced); accepted so that :meth:`with_options` of an FFRF plant can
        switch the formulation.

    Notes
    -----
    :meth:`simulate`, :meth:`run_compiled`, :meth:`eigenfrequencies`, :meth:`static_tip_displacement`
    (linear, at the undeformed state) and :meth:`degrees_of_freedom` are the FFRF plant's, on this
    system; :meth:`static_response` is the nonlinear static solution; :meth:`energy` is computed from the
    beam's strains and velocities independently of Exudyn. :meth:`modal_deflection` does not exist here
    (no modal coordinates): start states are given as node displacements.
    """

    def __init__(self, robot: RobotParameters, s0: tuple[float, float] | None = None, wall: Wall | None = None,
                 options: PlantOptions | None = None, bodies: tuple[Any, Any] | None = None):
        options = options if options is not None else PlantOptions(formulation="nonlinear")
        if options.formulation != "nonlinear":
            raise ParameterError("options.formulation", options.formulation, "'nonlinear' for a NonlinearPlant")
        self.robot = robot
        self.options = options
        self.s0 = tuple(float(v) for v in (robot.s_nominal if s0 is None else s0))
        self.wall = wall
        self.pose = rigid_pose(robot, *self.s0)
        if options.beam_elements is not None:
            n_long, n_short = options.beam_elements
        else:
            n_long = max(4, int(math.ceil(robot.long_link.length / DEFAULT_ELEMENT_LENGTH - 1e-9)))
            n_short = max(2, int(math.ceil(robot.short_link.length / DEFAULT_ELEMENT_LENGTH - 1e-9)))
        self.beam_elements = (int(n_long), int(n_short))
        if wall is not None:
            self._check_wall_apart()
        self._build()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        robot, opt, pose = self.robot, self.options, self.pose
        mbs, mGroundCoord = self._start_system()  # ground and carriages: the FFRF plant's

        # links
        beta_l = robot.long_link.damping_beta if opt.structural_damping else 0.0
        beta_s = robot.short_link.damping_beta if opt.structural_damping else 0.0
        xl, sets_l = beam_mesh(robot, "long", self.beam_elements[0])
        xs, sets_s = beam_mesh(robot, "short", self.beam_elements[1])
        self.long = add_beam_chain(mbs, robot.long_link, xl, sets_l, tuple(pose.A), pose.alpha1, beta_l, "long")
        self.short = add_beam_chain(mbs, robot.short_link, xs, sets_s, tuple(pose.B), pose.alpha2, beta_s, "short")
        nC, nE = self.long.nodes[sets_l["C"]], self.long.nodes[sets_l["E"]]

        # payloads: rigid bodies on the nodes C and E of the long link
        jc, ee = robot.joint_c, robot.end_effector
        for node, m, J in ((nC, jc.bracket_mass, jc.bracket_Jz), (nE, ee.mass, ee.Jz)):
            if m > 0 or J > 0:
                mbs.AddObject(eii.ObjectRigidBody2D(nodeNumber=node, mass=float(m), inertia=float(J)))

        # pins
        pos = [mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=n)) for n in
               (self.slider_nodes[0], self.long.nodes[sets_l["A"]], self.slider_nodes[1],
                self.short.nodes[sets_s["B"]], nC, self.short.nodes[sets_s["C"]])]
        self.joints = [mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[pos[k], pos[k + 1]]))
                       for k in (0, 2, 4)]

        # loads at E: the contact force and moment (only with a wall) and a static tip force
        mE_pos = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nE))
        mE_rig = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nE))
        self.contact_force_load: int | None = None
        self.contact_torque_load: int | None = None
        if self.wall is not None:
            self.contact_force_load = mbs.AddLoad(eii.LoadForceVector(markerNumber=mE_pos, loadVector=[0, 0, 0]))
            self.contact_torque_load = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=mE_rig, loadVector=[0, 0, 0]))
        self._tip_load = mbs.AddLoad(eii.LoadForceVector(markerNumber=mE_pos, loadVector=[0, 0, 0]))
        mbs.Assemble()
        self._index_state()

    def _index_state(self) -> None:
        self._index_ode2()
        mbs = self.mbs
        self._i_long = np.array([mbs.GetNodeODE2Index(n) for n in self.long.nodes])
        self._i_short = np.array([mbs.GetNodeODE2Index(n) for n in self.short.nodes])
        sl, ss = self.long.node_sets, self.short.node_sets
        half_t = 0.5 * self.robot.long_link.section.thickness
        gauges = [_gauge_rows(self.long.x_nodes, sl[f"G{g + 1}"], half_t)
                  for g in range(len(self.robot.sensors.gauge_positions))]
        self.outputs = BeamOutputMap(self._ref, tuple(self.i_slider_x), int(self._i_long[sl["E"]]),
                                     int(self._i_long[sl["C"]]), int(self._i_short[ss["C"]]), self._i_long + 2,
                                     self._i_short + 2, gauges)

    def _settings(self, t_end: float) -> exu.SimulationSettings:
        """The FFRF plant's settings with the sparse linear solver and the beam's absolute Newton tolerance.

        The beams' axial stiffness puts the residual's round-off floor near 1e-7 (N, per coordinate), so
        Exudyn's default absolute tolerance (1e-10, the FFRF plant's) cannot be met: left at that default,
        :func:`absolute_tolerance` of the long link's elements is used (an explicitly different value is used
        as given). See docs/decisions/110-nonlinear-plant-beam-element.md.
        """
        sims = super()._settings(t_end)
        sims.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        tol = self.options.newton_absolute_tolerance
        if tol == _FFRF_ABS_TOL:
            tol = absolute_tolerance(self.robot.long_link.length / self.beam_elements[0])
        sims.timeIntegration.newton.absoluteTolerance = tol
        return sims

    # ------------------------------------------------------------------ info
    @property
    def elastic_dof(self) -> int:
        """Coordinates of the links beyond their rigid motion: 3 per node minus 3 per link."""
        return 3 * (len(self.long.nodes) + len(self.short.nodes)) - 6

    def with_options(self, **changes: Any) -> LambdaPlant:
        """A new plant with changed :class:`PlantOptions` (same robot, start and wall)."""
        return LambdaPlant(self.robot, self.s0, self.wall, replace(self.options, **changes))

    def modal_deflection(self, amplitude: float, mode: int | str = "fixed 1", link: str = "long") -> np.ndarray:
        raise ParameterError("modal_deflection", mode, "an FFRF plant (the nonlinear plant has no modal coordinates)")

    def _strain_matrix(self) -> np.ndarray:
        return self.outputs.W[N_LIN:].copy()

    # ------------------------------------------------------------------ energy
    def energy(self, q: np.ndarray, v: np.ndarray) -> dict[str, float]:
        """Mechanical energy in J from the ODE2 coordinates and velocities, independently of Exudyn.

        Kinetic: carriages, payloads (``m |v|^2 / 2 + J ω^2 / 2`` of their node) and the beams with
        their velocities and angular rates interpolated linearly along each element (``ρA`` and ``ρI``).
        Elastic: per element, at its midpoint (one-point rule, as the element), the axial strain ε and
        shear strain γ of ``R(θ_m)^T r' - e_x`` and the curvature ``κ = (θ_2 - θ_1)/L``:
        ``L (EA ε^2 + κGA γ^2 + EI κ^2) / 2``.
        """
        x = self._ref + np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        kin = 0.0
        for i, slider in zip(self.i_slider_x, (self.robot.slider1, self.robot.slider2), strict=True):
            kin += 0.5 * slider.mass * v[i] ** 2
        el = 0.0
        for chain, idx, par in ((self.long, self._i_long, self.robot.long_link),
                                (self.short, self._i_short, self.robot.short_link)):
            sec, mat = par.section, par.material
            EA, EI, GA = mat.E * sec.area, mat.E * sec.I_bending, sec.shear_factor * mat.G * sec.area
            rhoA, rhoI = mat.rho * sec.area, mat.rho * sec.I_bending
            X = x[idx[:, None] + np.arange(3)]
            V = v[idx[:, None] + np.arange(3)]
            L = np.diff(chain.x_nodes)
            a, b = V[:-1], V[1:]
            quad = (a * a + a * b + b * b) / 3.0  # ∫ (linear interpolation)^2 over [0, 1]
            kin += 0.5 * float(L @ (rhoA * (quad[:, 0] + quad[:, 1]) + rhoI * quad[:, 2]))
            d = np.diff(X[:, :2], axis=0) / L[:, None]
            th = 0.5 * (X[:-1, 2] + X[1:, 2])
            c, s = np.cos(th), np.sin(th)
            eps = c * d[:, 0] + s * d[:, 1] - 1.0
            gam = -s * d[:, 0] + c * d[:, 1]
            kap = np.diff(X[:, 2]) / L
            el += 0.5 * float(L @ (EA * eps**2 + GA * gam**2 + EI * kap**2))
        sl = self.long.node_sets
        jc, ee = self.robot.joint_c, self.robot.end_effector
        for node, m, J in ((sl["C"], jc.bracket_mass, jc.bracket_Jz), (sl["E"], ee.mass, ee.Jz)):
            i0 = self._i_long[node]
            kin += 0.5 * m * (v[i0] ** 2 + v[i0 + 1] ** 2) + 0.5 * J * v[i0 + 2] ** 2
        return {"kinetic": kin, "elastic": el, "total": kin + el}

    # ------------------------------------------------------------------ nonlinear statics
    def static_response(self, force: tuple[float, float], load_steps: int = 20) -> dict[str, Any]:
        """Nonlinear static equilibrium under a global force at E (N), from the undeformed start pose.

        Needs locked sliders. The force is applied in ``load_steps`` equal increments (Newton per step).

        Returns
        -------
        dict
            ``E`` (start, m), ``dE`` (displacement of E, m), ``tip_angle`` change (rad), ``strain`` (gauges)
            and ``coordinates`` (ODE2 displacements).
        """
        if not self.options.lock_sliders:
            raise ParameterError("lock_sliders", False, "True for a static solution (free carriages are a mechanism)")
        F = np.asarray(force, dtype=float).reshape(2)
        if not np.all(np.isfinite(F)):
            raise ParameterError("force", force, "two finite numbers in N")
        if not (isinstance(load_steps, int) and load_steps >= 1):
            raise ParameterError("load_steps", load_steps, "an integer >= 1")
        mbs = self.mbs
        mbs.SetPreStepUserFunction(0)
        self._reset(np.zeros(self.n_ode2), np.zeros(self.n_ode2))
        mbs.SetLoadParameter(self._tip_load, "loadVector", [float(F[0]), float(F[1]), 0.0])
        sims = _static_settings(load_steps, absolute_tolerance(self.robot.long_link.length / self.beam_elements[0]))
        try:
            ok = bool(exu.SolveStatic(mbs, sims, showHints=False, showCausingItems=False))
        except Exception:  # Exudyn raises when Newton fails
            ok = False
        finally:
            mbs.SetLoadParameter(self._tip_load, "loadVector", [0.0, 0.0, 0.0])
        if not ok:
            from lambda_exu.result import SimulationError

            raise SimulationError("diverged", 0.0, f"static solution under F = {F.tolist()} N did not converge")
        q = np.asarray(mbs.systemData.GetODE2Coordinates())
        z = np.zeros(self.n_ode2)
        tr0, tr = self.truth_from_coordinates(z, z), self.truth_from_coordinates(q, z)
        return {"E": tr0["E"].tolist(), "dE": (tr["E"] - tr0["E"]).tolist(),
                "tip_angle": float(tr["tip_angle"] - tr0["tip_angle"]), "strain": tr["strain"].tolist(),
                "coordinates": q}


def cantilever_tip(link: Link, elements: int, load_parameter: float, load_steps: int = 20,
                   tip_mass: float = 0.0) -> dict[str, float]:
    """Tip of a clamped straight link (the plant's beam elements) under a transverse tip force.

    The link lies along +x from the clamp at the origin; the force ``P = load_parameter EI / L^2`` acts
    along +y (fixed direction). Returns the tip's ``u`` (along x, toward the clamp positive) and ``v``
    (along y) divided by ``L``, and the tip rotation ``theta`` (rad): the elastica's quantities.
    """
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    x = np.linspace(0.0, link.length, elements + 1)
    chain = add_beam_chain(mbs, link, x, {}, (0.0, 0.0), 0.0, 0.0, "cantilever")
    ground = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0, 0, 0]))
    mg = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    for c in range(3):
        mc = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=chain.nodes[0], coordinate=c))
        mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[mg, mc]))
    EI = link.material.E * link.section.I_bending
    P = load_parameter * EI / link.length**2
    mtip = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=chain.nodes[-1]))
    mbs.AddLoad(eii.LoadForceVector(markerNumber=mtip, loadVector=[0.0, P, 0.0]))
    mbs.Assemble()
    sims = _static_settings(load_steps, absolute_tolerance(link.length / elements))
    if not exu.SolveStatic(mbs, sims, showHints=False, showCausingItems=False):
        raise RuntimeError("cantilever static solution did not converge")
    u = mbs.GetNodeOutput(chain.nodes[-1], exu.OutputVariableType.Displacement)
    th = mbs.GetNodeOutput(chain.nodes[-1], exu.OutputVariableType.Rotation)
    return {"u": -float(u[0]) / link.length, "v": float(u[1]) / link.length, "theta": float(np.ravel(th)[-1])}


def _static_settings(load_steps: int, tolerance: float) -> exu.SimulationSettings:
    """Exudyn's static solver as the nonlinear plant uses it: ``load_steps`` load steps, tight relative Newton
    tolerance, the beams' absolute ``tolerance`` (:func:`absolute_tolerance`), dense solver, no solution file."""
    sims = exu.SimulationSettings()
    sims.staticSolver.numberOfLoadSteps = int(load_steps)
    sims.staticSolver.newton.relativeTolerance = 1e-10
    sims.staticSolver.newton.absoluteTolerance = float(tolerance)
    sims.staticSolver.verboseMode = 0
    sims.linearSolver.solverType = exu.LinearSolverType.EXUdense
    sims.solution.file.write = False
    return sims
