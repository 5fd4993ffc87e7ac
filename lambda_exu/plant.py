"""The 11-DOF plant: the reduced links as Exudyn FFRF bodies in the closed planar loop.

Assembly (DESIGN_NOTES):

* carriages: ``NodePoint2D`` + ``MassPoint2D``; the rail is a ``CoordinateConstraint``
  on y; the drive is a ``LoadCoordinate`` on x (saturated at the drive limit);
  viscous (and optional regularized Coulomb) friction is a ``CoordinateSpringDamper``
  with zero stiffness;
* links: ``ObjectFFRFreducedOrder`` bodies from :func:`reduction.plant_bodies`
  (Craig-Bampton by default: long link clamped at its frame node A, pin interface
  at C; short link clamped at B, pin interface at C), made planar by
  ``CoordinateConstraint`` on their frame coordinates z, rot_x, rot_y;
* pins A, B, C: ``ObjectJointRevolute2D`` on position markers;
* the contact tool and wall (:mod:`lambda_exu.contact`): evaluated once per plant
  step in the pre-step hook and applied as a force and a moment at E for that step
  (explicit in the contact, implicit in everything else). With the soft tool spring
  (100 N/m) in series this is stable and accurate at the default 1 ms step; when the
  stiff safety stop carries load, the step must be reduced (~1e-4 s);
* the controller: called in the same pre-step hook at its sample time; its output
  is held (zero-order hold).

One run (:meth:`LambdaPlant.simulate`) is composed of named parts:

* the **output map** (:class:`lambda_exu.outputs.OutputMap`): carriages, E, joint C, the tool
  axis and the gauges from the generalized coordinates (one linear map plus planar
  kinematics, written once, on floats per step and on arrays after the run);
* the **sensor model** (:class:`lambda_exu.sensors.SensorModel`): encoders, strain gauges and
  the tool force sensor with seeded noise and quantization, a :class:`SensorReading`;
* the **contact law** (:class:`lambda_exu.contact.ContactLaw`);
* the **step hook** (:class:`lambda_exu.step_hook.StepHook`), Exudyn's pre-step function: the
  two state reads (``GetODE2Coordinates``, ``GetODE2Coordinates_t``), the checks (finite
  state, rails, loop closure), the contact, the controller at its samples with zero-order
  hold and raw records at the record instants;
* the **recorder** (:class:`lambda_exu.recorder.Recorder`): the recorded series, the ground
  truth of the recorded states in one vectorized pass after the run, status and meta.

On the compiled side the pins A and B sit on the links' frame nodes when the basis keeps
those nodes at the frame origin (:func:`_frame_or_point_marker`), the contact loads exist
only with a wall, and Newton stops at a relative residual of 1e-5 (:class:`PlantOptions`).
See docs/decisions/101-plant-step-fast-paths.md and docs/decisions/103-newton-tolerance.md.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from fem_data.errors import ParameterError
from fem_data.parameters import MAX_ELEMENTS, RobotParameters, Wall
from lambda_exu.ffrf import add_reduced_body, planarize
from lambda_exu.kinematics import rigid_pose
from lambda_exu.outputs import OutputMap
from lambda_exu.recorder import Recorder
from lambda_exu.result import SimulationError, SimulationResult
from lambda_exu.sensors import Controller, SensorReading
from lambda_exu.step_hook import StepHook
from reduction import plant_bodies

__all__ = ["PlantOptions", "LambdaPlant", "SimulationError", "HoldController", "PDController", "FORMULATIONS",
           "DEFAULT_STEP_SIZES", "shared_plant", "SHARED_PLANTS"]

#: plant formulations: the reduced FFRF links, or geometrically exact beams (lambda_exu.nonlinear)
FORMULATIONS = ("ffrf", "nonlinear")
#: the integrator step of each formulation when ``PlantOptions.step_size`` is None, in s: one refinement
#: (step / 2, and for the nonlinear plant elements x 2) changes the line-fast and known-surface metrics
#: < 1 % (docs/decisions/111-nonlinear-plant-convergence.md)
DEFAULT_STEP_SIZES = {"ffrf": 1e-3, "nonlinear": 5e-4}


@dataclass(frozen=True)
class PlantOptions:
    """Numerical options of the plant.

    Attributes
    ----------
    step_size : float or None
        Integrator step in s (one Newton-solved step of the implicit integrator); ``None``: the
        formulation's default (:data:`DEFAULT_STEP_SIZES`: 1 ms FFRF, 0.5 ms nonlinear), read as
        :attr:`step`.
    integrator : str
        ``"generalized-alpha"`` or ``"trapezoidal"`` (Exudyn's TrapezoidalIndex2).
    spectral_radius : float
        Spectral radius at infinity of generalized-alpha (numerical damping of the kHz modes).
    newton_contractivity : float
        ``newton.modifiedNewtonContractivity``: the largest contractivity (residual after an iteration
        over the one before) the modified Newton iteration accepts with its kept Jacobian; above it the
        Jacobian is updated. See docs/decisions/103-newton-tolerance.md.
    newton_relative_tolerance : float
        ``newton.relativeTolerance``: Newton stops when the residual has dropped by this factor from
        its value at the start of the step (or is below ``newton_absolute_tolerance``). Its effect on the
        end-effector is far below the time-discretization error at the default step; see
        docs/decisions/103-newton-tolerance.md.
    newton_absolute_tolerance : float
        ``newton.absoluteTolerance`` (residual norm, N and m mixed as Exudyn does).
    modified_newton : bool
        ``newton.useModifiedNewton``: keep the factorized Jacobian over iterations and steps while
        the iteration contracts (full Newton otherwise).
    loop_tolerance : float
        Largest admissible loop-closure residual at C in m before the run is stopped as
        "constraint violated".
    structural_damping : bool
        Stiffness-proportional damping of the links on (robot ``damping_beta``).
    friction : bool
        Carriage friction on.
    lock_sliders : bool
        Carriages fixed to the rail (for identification and tests).
    carriage_pd : (float, float) or None
        ``(k_p, k_d)`` in N/m and N s/m: a PD on each carriage computed inside Exudyn
        (``CoordinateSpringDamper`` to its start position), in addition to the drives; for
        benchmarks (the same plant with its controller in C++, see :meth:`LambdaPlant.run_compiled`)
        and as a continuous-time reference. ``None``: off.
    solution_file : str or None
        Write an Exudyn solution file there (replay with ``exudyn.interactive.SolutionViewer``).
    formulation : str
        ``"ffrf"`` (default): the reduced links as ``ObjectFFRFreducedOrder`` bodies, linear in their
        modal coordinates; ``"nonlinear"``: both links as geometrically exact beams
        (:class:`lambda_exu.nonlinear.NonlinearPlant`, same interface). See
        docs/decisions/110-nonlinear-plant-beam-element.md.
    beam_elements : (int, int) or None
        Elements of the (long, short) link of the nonlinear plant; ``None``: its converged default.
        Not used by the FFRF plant.
    tool_axial_friction : bool
        The tool spring (and its force sensor) carries the wall friction's share along the tool axis too, as the
        massless tip's balance says (:class:`lambda_exu.contact.ContactLaw`, ``axial_friction``; the default);
        False: only the normal force's share, the plant's tool before docs/decisions/112-tool-axial-balance.md.
    """

    step_size: float | None = None
    integrator: str = "generalized-alpha"
    spectral_radius: float = 0.8
    newton_contractivity: float = 0.02
    newton_relative_tolerance: float = 1e-5
    newton_absolute_tolerance: float = 1e-10
    modified_newton: bool = True
    loop_tolerance: float = 1e-5
    structural_damping: bool = True
    friction: bool = True
    lock_sliders: bool = False
    carriage_pd: tuple[float, float] | None = None
    solution_file: str | None = None
    formulation: str = "ffrf"
    beam_elements: tuple[int, int] | None = None
    tool_axial_friction: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.tool_axial_friction, bool):
            raise ParameterError("tool_axial_friction", self.tool_axial_friction, "true or false")
        if self.formulation not in FORMULATIONS:
            raise ParameterError("formulation", self.formulation, f"one of {', '.join(map(repr, FORMULATIONS))}")
        if self.beam_elements is not None:
            counts = tuple(self.beam_elements) if isinstance(self.beam_elements, (list, tuple)) else ()
            if (len(counts) != 2 or not all(isinstance(n, int) and not isinstance(n, bool) for n in counts)
                    or not 4 <= counts[0] <= MAX_ELEMENTS or not 2 <= counts[1] <= MAX_ELEMENTS):
                raise ParameterError("beam_elements", self.beam_elements,
                                     f"None or (long, short) integers in [4, {MAX_ELEMENTS}] and [2, {MAX_ELEMENTS}]")
            object.__setattr__(self, "beam_elements", counts)
        if self.step_size is not None and (isinstance(self.step_size, bool)
                                           or not isinstance(self.step_size, (int, float))
                                           or not math.isfinite(self.step_size) or self.step_size <= 0):
            raise ParameterError("step_size", self.step_size, "None or a finite number > 0 s")
        if self.integrator not in ("generalized-alpha", "trapezoidal"):
            raise ParameterError("integrator", self.integrator, "'generalized-alpha' or 'trapezoidal'")
        if not 0.0 <= self.spectral_radius <= 1.0:
            raise ParameterError("spectral_radius", self.spectral_radius, "in [0, 1]")
        if not self.loop_tolerance > 0:
            raise ParameterError("loop_tolerance", self.loop_tolerance, "> 0 m")
        if self.carriage_pd is not None:
            gains = tuple(self.carriage_pd)
            if len(gains) != 2 or not all(isinstance(g, (int, float)) and math.isfinite(g) and g >= 0 for g in gains):
                raise ParameterError("carriage_pd", self.carriage_pd, "None or (k_p, k_d), finite numbers >= 0")
        for name in ("newton_relative_tolerance", "newton_absolute_tolerance"):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ParameterError(name, val, "a finite number > 0")

    @property
    def step(self) -> float:
        """The integrator step in s: :attr:`step_size`, or the formulation's default where it is None."""
        return float(self.step_size) if self.step_size is not None else DEFAULT_STEP_SIZES[self.formulation]


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


@dataclass
class _BodyView:
    """Where a reduced body's state sits in the ODE2 vector."""

    frame: slice  # 6 coordinates x, y, z, rx, ry, rz of the frame node
    modal: slice


class LambdaPlant:
    """The λ-robot as an Exudyn system.

    Parameters
    ----------
    robot : RobotParameters
        The robot (geometry, masses, links, tool, sensors, reduction).
    s0 : tuple of float, optional
        Initial carriage positions (s1, s2) in m; default ``robot.s_nominal``. The links
        start undeformed on the assembly branch (C above the rail).
    wall : Wall or None
        The environment; ``None``: free motion.
    options : PlantOptions
        Numerical options.
    bodies : tuple of ReducedBody, optional
        (long, short) reduced links; default :func:`reduction.plant_bodies` (cached).

    Notes
    -----
    A plant holds one Exudyn ``SystemContainer``; :meth:`simulate` can be called
    several times, each run starting again from the initial state.

    With ``options.formulation == "nonlinear"`` the constructor returns a
    :class:`lambda_exu.nonlinear.NonlinearPlant` (a subclass: the same interface, geometrically exact
    beam links; ``bodies`` is not used).
    """

    def __new__(cls, robot: RobotParameters, s0: tuple[float, float] | None = None, wall: Wall | None = None,
                options: PlantOptions | None = None, bodies: tuple[Any, Any] | None = None):
        if cls is LambdaPlant and options is not None and options.formulation == "nonlinear":
            from lambda_exu.nonlinear import NonlinearPlant

            return super().__new__(NonlinearPlant)
        return super().__new__(cls)

    def __init__(
        self,
        robot: RobotParameters,
        s0: tuple[float, float] | None = None,
        wall: Wall | None = None,
        options: PlantOptions | None = None,
        bodies: tuple[Any, Any] | None = None,
    ):
        self.robot = robot
        self.options = options or PlantOptions()
        self.s0 = tuple(float(v) for v in (robot.s_nominal if s0 is None else s0))
        self.wall = wall
        self.pose = rigid_pose(robot, *self.s0)
        self.long_body, self.short_body = bodies if bodies is not None else plant_bodies(robot)
        if wall is not None:
            self._check_wall_apart()
        self._build()

    # ------------------------------------------------------------------ build
    def _check_wall_apart(self) -> None:
        n = np.asarray(self.wall.unit_normal)
        w = np.asarray(self.wall.point)
        pose = self.pose
        # the robot itself must start outside the wall; the tool may start pressed
        for name, p in (("A", pose.A), ("B", pose.B), ("C", pose.C), ("E", pose.E)):
            if (p - w) @ n < 0.0:
                raise ParameterError("wall.point", self.wall.point,
                                     f"a wall with the robot outside it at the start; joint {name} = "
                                     f"[{p[0]:.4g}, {p[1]:.4g}] m is inside")

    def _build(self) -> None:
        robot, opt, pose = self.robot, self.options, self.pose
        mbs, mGroundCoord = self._start_system()

        # links
        beta_l = robot.long_link.damping_beta if opt.structural_damping else 0.0
        beta_s = robot.short_link.damping_beta if opt.structural_damping else 0.0
        self.long = add_reduced_body(mbs, self.long_body, position=tuple(pose.A), angle=pose.alpha1,
                                     damping_beta=beta_l, name="long")
        self.short = add_reduced_body(mbs, self.short_body, position=tuple(pose.B), angle=pose.alpha2,
                                      damping_beta=beta_s, name="short")
        planarize(mbs, self.long)
        planarize(mbs, self.short)

        # pins
        mA_slider = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=self.slider_nodes[0]))
        mB_slider = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=self.slider_nodes[1]))
        mA = _frame_or_point_marker(mbs, self.long, "A")
        mB = _frame_or_point_marker(mbs, self.short, "B")
        mC_long = self.long.position_marker(mbs, "C")
        mC_short = self.short.position_marker(mbs, "C")
        self.joints = [
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mA_slider, mA])),
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mB_slider, mB])),
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mC_long, mC_short])),
        ]

        # contact loads at E, only with a wall (without one they are always zero; see
        # docs/decisions/101-plant-step-fast-paths.md): the force (global) on E's position marker; the moment
        # about z as its generalized forces on the long link's coordinates, M on the frame's rotation and
        # M psi_rz(E) on the modal coordinates (what a torque on a rigid marker at E gives, constant in this
        # linear-in-q_m formulation; an ObjectGenericODE2 force vector is far cheaper, docs/decisions/104-speed.md)
        self.contact_force_load: int | None = None
        self.contact_torque_load: int | None = None
        self.contact_moment_object: int | None = None
        if self.wall is not None:
            mE_pos = self.long.position_marker(mbs, "E")
            self.contact_force_load = mbs.AddLoad(eii.LoadForceVector(markerNumber=mE_pos, loadVector=[0, 0, 0]))
            self.contact_moment_object = mbs.AddObject(eii.ObjectGenericODE2(
                nodeNumbers=[self.long.rigid_node, self.long.modal_node],
                forceVector=[0.0] * (6 + self.long_body.K_reduced.shape[0])))

        mbs.Assemble()
        self._index_state()

    def _start_system(self) -> tuple[exu.MainSystem, int]:
        """A new system with the ground (its coordinate marker in :attr:`_ground_coord_marker`) and the carriages,
        what every plant formulation starts from; returns the system and the ground marker."""
        self.SC = exu.SystemContainer()
        mbs = self.SC.AddSystem()
        self.mbs = mbs
        ground = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0, 0, 0]))
        mGroundCoord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        self._ground_coord_marker = mGroundCoord
        self._add_carriages(mbs, self.robot, self.options, mGroundCoord)
        return mbs, mGroundCoord

    def _add_carriages(self, mbs: exu.MainSystem, robot, opt: PlantOptions, ground_marker: int) -> None:
        """The two carriages: point masses on the rail (a constraint on y), friction, the optional PD hold, the
        drive loads; sets :attr:`slider_nodes`, :attr:`drive_loads`, :attr:`slider_x_markers`."""
        mGroundCoord = ground_marker
        self.slider_nodes = []
        self.drive_loads = []
        self.slider_x_markers = []
        for i, (slider, s) in enumerate(((robot.slider1, self.s0[0]), (robot.slider2, self.s0[1]))):
            n = mbs.AddNode(eii.NodePoint2D(referenceCoordinates=[s, 0.0], initialCoordinates=[0, 0],
                                            initialVelocities=[0, 0], name=f"slider{i + 1}"))
            mbs.AddObject(eii.MassPoint2D(mass=slider.mass, nodeNumber=n))
            mx = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=n, coordinate=0))
            my = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=n, coordinate=1))
            mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[mGroundCoord, my]))
            if opt.lock_sliders:
                mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[mGroundCoord, mx]))
            if opt.friction and slider.coulomb > 0:
                # regularized Coulomb (Stribeck zone) plus viscous friction
                mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamperExt(
                    markerNumbers=[mGroundCoord, mx], stiffness=0.0, damping=0.0,
                    dynamicFrictionForce=slider.coulomb, frictionProportionalZone=slider.coulomb_velocity,
                    viscousFrictionFactor=slider.viscous))
            elif opt.friction and slider.viscous > 0:
                mbs.AddObject(eii.CoordinateSpringDamper(markerNumbers=[mGroundCoord, mx], stiffness=0.0,
                                                         damping=slider.viscous))
            if opt.carriage_pd is not None:
                kp, kd = opt.carriage_pd
                mbs.AddObject(eii.CoordinateSpringDamper(markerNumbers=[mGroundCoord, mx], stiffness=float(kp),
                                                         damping=float(kd)))
            self.drive_loads.append(mbs.AddLoad(eii.LoadCoordinate(markerNumber=mx, load=0.0)))
            self.slider_nodes.append(n)
            self.slider_x_markers.append(mx)

    def _index_ode2(self) -> None:
        """The carriages' ODE2 indices, the reference configuration and the ODE2 count of the assembled system
        (both formulations)."""
        mbs = self.mbs
        self.i_slider_x = [mbs.GetNodeODE2Index(n) for n in self.slider_nodes]
        self._ref = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference))
        self.n_ode2 = self._ref.size

    def _index_state(self) -> None:
        self._index_ode2()
        mbs = self.mbs
        views = []
        for h, body in ((self.long, self.long_body), (self.short, self.short_body)):
            i0 = mbs.GetNodeODE2Index(h.rigid_node)
            j0 = mbs.GetNodeODE2Index(h.modal_node)
            m = body.K_reduced.shape[0]
            views.append(_BodyView(frame=slice(i0, i0 + 6), modal=slice(j0, j0 + m)))
        self._long_view, self._short_view = views
        # rows for the end-effector, joint C and the gauges
        lb, sb = self.long_body, self.short_body
        self._E_ref, self._E_rows = _point_rows(lb, "E")
        self._C_long_ref, self._C_long_rows = _point_rows(lb, "C")
        self._C_short_ref, self._C_short_rows = _point_rows(sb, "C")
        self._E_rz_row = lb.Psi[3 * lb.node_sets["E"] + 2, :]
        #: generalized force of a unit moment about z at E on (long frame node, long modal node), see _build
        self.contact_moment_row = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *np.asarray(self._E_rz_row, dtype=float).tolist()]
        self._gauges = np.asarray(lb.gauge_strain_matrix)
        self.outputs = OutputMap(self._ref, tuple(self.i_slider_x), self._long_view.frame.start, self._long_view.modal,
                                 self._short_view.frame.start, self._short_view.modal, (self._E_ref, self._E_rows),
                                 (self._C_long_ref, self._C_long_rows), (self._C_short_ref, self._C_short_rows),
                                 self._E_rz_row, self._gauges)

    # ------------------------------------------------------------------ info
    @property
    def elastic_dof(self) -> int:
        """Number of elastic coordinates (long + short link)."""
        return self.long_body.K_reduced.shape[0] + self.short_body.K_reduced.shape[0]

    def degrees_of_freedom(self) -> dict[str, int]:
        """Exudyn's numerical DOF analysis: ``dof``, ``redundant_constraints``, ``ode2``, ``constraints``."""
        from exudyn.solver import ComputeSystemDegreeOfFreedom

        info = ComputeSystemDegreeOfFreedom(self.mbs, verbose=False)
        return {"dof": int(info["degreeOfFreedom"]), "redundant_constraints": int(info["redundantConstraints"]),
                "ode2": int(info["nODE2"]), "constraints": int(info["nAE"])}

    # ------------------------------------------------------------------ state maps
    def truth_from_coordinates(self, q: np.ndarray, v: np.ndarray) -> dict[str, Any]:
        """Ground truth from the full ODE2 coordinate and velocity vectors (displacements from reference).

        Returns a dictionary with ``s``, ``s_dot`` (2,), ``E``, ``E_dot`` (2,) in m and m/s, ``tip_angle``,
        ``tip_rate`` (rad, rad/s), ``q_long``, ``q_short``, ``q_long_dot`` (elastic coordinates and rates),
        ``strain`` (gauges), ``loop_residual`` (m, distance of the two C points), ``alpha1``, ``alpha2``
        (frame angles, rad).

        Notes
        -----
        Evaluated by the plant's output map (:meth:`lambda_exu.outputs.OutputMap.truth`): one linear map
        of the coordinates and scalar trigonometry. ``tests/test_plant_speed_paths.py`` checks it against
        a straightforward numpy statement of the same kinematics.
        """
        return self.outputs.truth(q, v)

    def _truth_arrays(self, Q: np.ndarray, V: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`truth_from_coordinates` for many states (rows), vectorized (:meth:`.OutputMap.truth_arrays`)."""
        return self.outputs.truth_arrays(Q, V)

    def energy(self, q: np.ndarray, v: np.ndarray) -> dict[str, float]:
        """Mechanical energy in J from the ODE2 coordinates and velocities, computed independently of
        Exudyn's FFRF terms: kinetic energy summed over the links' mass points (velocity of each point
        from the frame motion and the modal velocities) and the carriages, elastic energy
        ``q^T K_reduced q / 2`` of each link.

        Returns ``kinetic``, ``elastic`` and ``total``.
        """
        x = self._ref + q
        kin = 0.0
        for i, slider in zip(self.i_slider_x, (self.robot.slider1, self.robot.slider2), strict=True):
            kin += 0.5 * slider.mass * v[i] ** 2  # the rail constraint keeps v_y = 0
        el = 0.0
        for view, body in ((self._long_view, self.long_body), (self._short_view, self.short_body)):
            phi = x[view.frame][5]
            vel0 = v[view.frame][[0, 1]]
            omega = v[view.frame][5]
            qm, qmd = x[view.modal], v[view.modal]
            m = body.point_masses
            heavy = m > 0
            P = np.asarray(body.point_mode_basis)
            r = body.points[heavy, :2] + (P @ qm).reshape(-1, 3)[heavy, :2]
            r_dot = (P @ qmd).reshape(-1, 3)[heavy, :2]
            R = _rot(phi)
            rg = r @ R.T
            vel = vel0 + omega * np.column_stack([-rg[:, 1], rg[:, 0]]) + r_dot @ R.T
            kin += 0.5 * float(m[heavy] @ np.sum(vel * vel, axis=1))
            el += 0.5 * float(qm @ body.K_reduced @ qm)
        return {"kinetic": kin, "elastic": el, "total": kin + el}

    def current_truth(self) -> dict[str, Any]:
        """Ground truth of the current Exudyn state."""
        sd = self.mbs.systemData
        return self.truth_from_coordinates(np.asarray(sd.GetODE2Coordinates()), np.asarray(sd.GetODE2Coordinates_t()))

    # ------------------------------------------------------------------ simulate
    def _settings(self, t_end: float) -> exu.SimulationSettings:
        opt = self.options
        sims = exu.SimulationSettings()
        n_steps = max(1, int(round(t_end / opt.step)))
        sims.timeIntegration.numberOfSteps = n_steps
        sims.timeIntegration.endTime = n_steps * opt.step
        sims.timeIntegration.verboseMode = 0
        sims.show.computationTime = False
        sims.show.statistics = False
        sims.timeIntegration.newton.useModifiedNewton = bool(opt.modified_newton)
        sims.timeIntegration.newton.modifiedNewtonContractivity = opt.newton_contractivity
        sims.timeIntegration.newton.relativeTolerance = opt.newton_relative_tolerance
        sims.timeIntegration.newton.absoluteTolerance = opt.newton_absolute_tolerance
        sims.linearSolver.solverType = exu.LinearSolverType.EXUdense
        if opt.integrator == "generalized-alpha":
            sims.timeIntegration.generalizedAlpha.spectralRadius = opt.spectral_radius
        if opt.solution_file:
            sims.solution.file.write = True
            sims.solution.file.name = opt.solution_file
            sims.solution.file.writePeriod = max(opt.step, 1e-3)
        else:
            sims.solution.file.write = False
        return sims

    def simulate(self, controller: Controller | None, t_end: float, record_period: float | None = None,
                 raise_on_failure: bool = True, initial_coordinates: np.ndarray | None = None,
                 initial_velocities: np.ndarray | None = None) -> SimulationResult:
        """Run the plant with ``controller`` in the loop from the initial state to ``t_end``.

        Parameters
        ----------
        controller : Controller or None
            Called at ``controller.sample_time`` with a :class:`SensorReading`; returns [F1, F2] in N.
            ``None``: zero drive forces.
        t_end : float
            End time in s (> 0).
        record_period : float, optional
            Recording period in s; default the controller's sample time (or the step size).
        raise_on_failure : bool
            Raise :class:`SimulationError` (carrying the partial result) on failure; else return
            the partial result with ``status`` set.
        initial_coordinates, initial_velocities : ndarray, shape (n_ode2,), optional
            Start state as ODE2 displacements from the reference and velocities (the layout of the
            recorded ``coordinates``); default zero (the undeformed rigid pose at rest). A start state
            must satisfy the joints (e.g. a fixed-interface mode of a link deflected; see
            :meth:`modal_deflection`).

        Returns
        -------
        SimulationResult

        Notes
        -----
        The run is composed of the :class:`~lambda_exu.step_hook.StepHook` (Exudyn's pre-step
        function: state reads, checks, contact, the controller at its samples with zero-order hold,
        raw records) and the :class:`~lambda_exu.recorder.Recorder` (the recorded series, the ground
        truth of the recorded states from the output map in one vectorized pass after the run, equal
        to :meth:`truth_from_coordinates`, tested; status and meta). ``meta["wall_s"]`` and
        ``meta["cpu_s"]`` span the solve and that post-processing.
        """
        sample_time, record_period = self._periods(controller, t_end, record_period)
        self._reset(self._state_vector("initial_coordinates", initial_coordinates),
                    self._state_vector("initial_velocities", initial_velocities))
        h = self.options.step
        recorder = Recorder(self.outputs, self.robot.tool.free_length, self.wall is not None, record_period, t_end,
                            1e-3 * h)
        hook = StepHook(self, controller, sample_time, recorder)
        mbs = self.mbs
        mbs.SetPreStepUserFunction(hook.step)
        sims = self._settings(t_end)
        wall_t0, cpu_t0 = time.perf_counter(), time.thread_time()
        success = True
        solver_message = ""
        try:
            success = bool(exu.SolveDynamic(mbs, sims, solverType=self._solver_type(), showHints=False,
                                            showCausingItems=False, storeSolver=True))
        except Exception as err:  # Exudyn raises on a singular Jacobian / Newton failure
            success = False
            solver_message = f"{type(err).__name__}: {err}"
        mbs.SetPreStepUserFunction(0)
        newton = self._solver_statistics()
        error = hook.error
        if error is None and success:
            hook.record_final()
        elif error is None:
            error = ("diverged", hook.last_t, solver_message or "Newton iteration did not converge")
        run_meta = {
            "sim_s": float(t_end), "step_size": h, "formulation": self.options.formulation,
            "sample_time": sample_time, "controller_s": hook.controller_s,
            "controller_us_per_sample": (statistics.median(hook.controller_times) * 1e6 if hook.controller_times
                                         else math.nan),
            "saturated_samples": hook.saturated, "samples": hook.samples, "dof": 2 + self.elastic_dof,
            "exudyn": exu.__version__, **newton,
        }
        result, failure = recorder.finalize(error, run_meta, wall_t0, cpu_t0)
        if failure is not None and raise_on_failure:
            raise failure
        return result

    def _periods(self, controller: Controller | None, t_end: float,
                 record_period: float | None) -> tuple[float, float]:
        """The controller's sample time and the record period of a run, validated with ``t_end``."""
        _check_t_end(t_end)
        h = self.options.step
        Ts = float(controller.sample_time) if controller is not None else h
        if not (math.isfinite(Ts) and Ts > 0):
            raise ParameterError("controller.sample_time", Ts, "a finite number > 0 s")
        if Ts < h * (1 - 1e-9):
            raise ParameterError("controller.sample_time", Ts, f">= the plant step size {h:g} s")
        rec = Ts if record_period is None else float(record_period)
        if not rec > 0:
            raise ParameterError("record_period", rec, "> 0 s")
        return Ts, rec

    def _reset(self, q0: np.ndarray, v0: np.ndarray) -> None:
        """Initial state ``q0``, ``v0`` (ODE2 displacements and velocities); drive and contact loads zero."""
        mbs = self.mbs
        mbs.systemData.SetODE2Coordinates(q0, configuration=exu.ConfigurationType.Initial)
        mbs.systemData.SetODE2Coordinates_t(v0, configuration=exu.ConfigurationType.Initial)
        for ld in self.drive_loads:
            mbs.SetLoadParameter(ld, "load", 0.0)
        if self.contact_force_load is not None:
            mbs.SetLoadParameter(self.contact_force_load, "loadVector", [0.0, 0.0, 0.0])
        if self.contact_torque_load is not None:
            mbs.SetLoadParameter(self.contact_torque_load, "loadVector", [0.0, 0.0, 0.0])
        if getattr(self, "contact_moment_object", None) is not None:
            mbs.SetObjectParameter(self.contact_moment_object, "forceVector", [0.0] * len(self.contact_moment_row))

    def _solver_type(self) -> exu.DynamicSolverType:
        return (exu.DynamicSolverType.GeneralizedAlpha if self.options.integrator == "generalized-alpha"
                else exu.DynamicSolverType.TrapezoidalIndex2)

    def run_compiled(self, t_end: float, initial_coordinates: np.ndarray | None = None,
                     initial_velocities: np.ndarray | None = None) -> dict[str, Any]:
        """Integrate without any Python hook: no controller, no sensors, no checks, no recording.

        The drive and contact forces are zero; a controller can only be the compiled
        :attr:`PlantOptions.carriage_pd`. This is the cost of the compiled plant alone (the
        benchmark's baseline for the hook's share).

        Parameters
        ----------
        t_end : float
            End time in s (> 0).
        initial_coordinates, initial_velocities : ndarray, shape (n_ode2,), optional
            Start state, as in :meth:`simulate`.

        Returns
        -------
        dict
            ``ok``, ``wall_s``, ``cpu_s`` (this thread's CPU time), ``steps``, ``newton_iterations``,
            ``jacobians`` and the final ``coordinates``, ``velocities`` and ``truth``
            (:meth:`truth_from_coordinates`).
        """
        _check_t_end(t_end)
        mbs = self.mbs
        sd = mbs.systemData
        q0 = self._state_vector("initial_coordinates", initial_coordinates)
        v0 = self._state_vector("initial_velocities", initial_velocities)
        mbs.SetPreStepUserFunction(0)
        self._reset(q0, v0)
        sims = self._settings(t_end)
        solver_type = self._solver_type()
        wall_t0, cpu_t0 = time.perf_counter(), time.thread_time()
        try:
            ok = bool(exu.SolveDynamic(mbs, sims, solverType=solver_type, showHints=False, showCausingItems=False,
                                       storeSolver=True))
        except Exception:  # a failed solve is reported, not raised (benchmarks)
            ok = False
        wall_s, cpu_s = time.perf_counter() - wall_t0, time.thread_time() - cpu_t0
        q = np.array(sd.GetODE2Coordinates())
        v = np.array(sd.GetODE2Coordinates_t())
        return {"ok": ok, "wall_s": wall_s, "cpu_s": cpu_s, **self._solver_statistics(), "coordinates": q,
                "velocities": v, "truth": self.truth_from_coordinates(q, v)}

    def _solver_statistics(self) -> dict[str, Any]:
        """Newton statistics of the last solve: ``steps``, ``newton_iterations`` and ``jacobians`` (totals)."""
        try:
            it = self.mbs.sys["dynamicSolver"].it
            # Exudyn counts the initial step in currentStepIndex
            return {"steps": max(0, int(it.currentStepIndex) - 1), "newton_iterations": int(it.newtonStepsCount),
                    "jacobians": int(it.newtonJacobiCount)}
        except Exception:  # statistics are informative only
            return {}

    def _state_vector(self, name: str, value: np.ndarray | None) -> np.ndarray:
        """A start state vector (n_ode2,), zero if ``value`` is None; validated."""
        if value is None:
            return np.zeros(self.n_ode2)
        x = np.array(value, dtype=float).reshape(-1)
        if x.size != self.n_ode2 or not np.all(np.isfinite(x)):
            raise ParameterError(name, np.shape(value), f"{self.n_ode2} finite ODE2 values")
        return x

    def modal_deflection(self, amplitude: float, mode: int | str = "fixed 1", link: str = "long") -> np.ndarray:
        """ODE2 start coordinates with one elastic coordinate of a link deflected, all else at rest.

        Parameters
        ----------
        amplitude : float
            Value of the modal coordinate (the basis' unit).
        mode : int or str
            Column of the link's basis, by index or label (``body.mode_labels``, e.g. ``"fixed 1"``).
            A fixed-interface mode keeps the joints where they are, so the start state is consistent.
        link : str
            ``"long"`` or ``"short"``.

        Returns
        -------
        ndarray, shape (n_ode2,)
            For ``simulate(..., initial_coordinates=...)``.
        """
        if link not in ("long", "short"):
            raise ParameterError("link", link, "'long' or 'short'")
        body, view = (self.long_body, self._long_view) if link == "long" else (self.short_body, self._short_view)
        labels = list(body.mode_labels)
        if isinstance(mode, str):
            if mode not in labels:
                raise ParameterError("mode", mode, f"one of {labels}")
            j = labels.index(mode)
        else:
            j = int(mode)
            if not 0 <= j < len(labels):
                raise ParameterError("mode", mode, f"an index in [0, {len(labels) - 1}]")
        q0 = np.zeros(self.n_ode2)
        q0[view.modal.start + j] = float(amplitude)
        return q0

    # ------------------------------------------------------------------ linear analysis
    def _linearized(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from exudyn.solver import ComputeLinearizedSystem

        sims = exu.SimulationSettings()
        sims.linearSolver.solverType = exu.LinearSolverType.EXUdense
        M, K, D, C, N = ComputeLinearizedSystem(self.mbs, sims, projectIntoConstraintNullspace=False,
                                                returnConstraintJacobian=True, returnConstraintNullspace=True)
        # Exudyn returns the null-space basis as rows (dof x n_ode2); use columns
        return np.asarray(M), np.asarray(K), np.asarray(N).T

    def eigenfrequencies(self, zero_tol_hz: float = 1e-3) -> dict[str, Any]:
        """Undamped eigenfrequencies of the linearization at the initial configuration.

        Returns
        -------
        dict
            ``frequencies_hz`` (ascending, the nonzero ones), ``mechanism_modes`` (count of
            ~0 Hz modes: the carriage motion when the sliders are free), ``dof``.
        """
        from scipy.linalg import eigh

        M, K, N = self._linearized()
        Mn = N.T @ M @ N
        Kn = N.T @ K @ N
        Mn = 0.5 * (Mn + Mn.T)
        Kn = 0.5 * (Kn + Kn.T)
        lam = eigh(Kn, Mn, eigvals_only=True)
        f = np.sqrt(np.abs(lam)) / (2 * math.pi)
        f.sort()
        zero = f < zero_tol_hz
        return {"frequencies_hz": f[~zero].tolist(), "mechanism_modes": int(zero.sum()), "dof": int(N.shape[1])}

    def static_tip_displacement(self, force: tuple[float, float]) -> dict[str, Any]:
        """Linear static displacement of E under a force at E, from the reference configuration.

        Solves ``(N^T K N) z = N^T f`` in the constraint null space ``N`` (needs locked sliders,
        else the mechanism is not statically determined).
        """
        if not self.options.lock_sliders:
            raise ParameterError("lock_sliders", False, "True for a static solution (free carriages are a mechanism)")
        M, K, N = self._linearized()
        f_vec = self._tip_force_vector(np.asarray(force, dtype=float))
        Kn = N.T @ K @ N
        z = np.linalg.solve(0.5 * (Kn + Kn.T), N.T @ f_vec)
        dq = N @ z
        tr0 = self.truth_from_coordinates(np.zeros(self.n_ode2), np.zeros(self.n_ode2))
        J = self._E_jacobian()
        return {"dE": (J @ dq).tolist(), "E": tr0["E"].tolist(), "dq": dq,
                "strain": (self._strain_matrix() @ dq).tolist()}

    def _E_jacobian(self, eps: float = 1e-7) -> np.ndarray:
        """d E / d q at the reference configuration (central differences of the exact map), shape (2, n)."""
        n = self.n_ode2
        J = np.zeros((2, n))
        z = np.zeros(n)
        for i in range(n):
            dq = np.zeros(n)
            dq[i] = eps
            J[:, i] = (self.truth_from_coordinates(dq, z)["E"] - self.truth_from_coordinates(-dq, z)["E"]) / (2 * eps)
        return J

    def _strain_matrix(self) -> np.ndarray:
        S = np.zeros((self._gauges.shape[0], self.n_ode2))
        S[:, self._long_view.modal] = self._gauges
        return S

    def _tip_force_vector(self, F: np.ndarray) -> np.ndarray:
        """Generalized force of a global force F at E: J_E^T F (virtual work)."""
        return self._E_jacobian().T @ F

    def with_options(self, **changes: Any) -> LambdaPlant:
        """A new plant with changed :class:`PlantOptions` (same robot, bodies, start and wall)."""
        return LambdaPlant(self.robot, self.s0, self.wall, replace(self.options, **changes),
                           bodies=(self.long_body, self.short_body))


#: how many plants :func:`shared_plant` keeps per process (least recently used dropped first)
SHARED_PLANTS = 8
_shared: OrderedDict = OrderedDict()


def shared_plant(robot: RobotParameters, s0: tuple[float, float] | None = None, wall: Wall | None = None,
                 options: PlantOptions | None = None) -> LambdaPlant:
    """``LambdaPlant(robot, s0, wall, options)``, built once per process and kept for the next call with the
    same arguments (the :data:`SHARED_PLANTS` most recently used).

    The scenarios of a study run in long-lived workers; the runs of one plant (e.g. the rigid and the flexible
    controller on one scenario) then share its Exudyn system instead of building it again (about 0.1-0.2 s
    each). :meth:`LambdaPlant.simulate` starts every run from the initial state with zero loads, and the
    recorded results of a reused plant are bit-identical to a fresh one's (tested). Robots that differ only in
    their sensors' noise, quantization and seed (every run of a study has its own seed) share a plant: the build
    does not read them, and the returned plant's :attr:`robot` is this call's, whose sensors the run's sensor model
    uses. The nonlinear formulation is always built afresh. See docs/decisions/104-speed.md.
    """
    if options is not None and options.formulation != "ffrf":
        return LambdaPlant(robot, s0=s0, wall=wall, options=options)
    try:
        # a plant's build does not read the sensors' noise, quantization or seed (only a run's sensor model does,
        # from ``plant.robot``): zeroed in the key
        key = (robot.with_noise_free_sensors(), None if s0 is None else tuple(float(v) for v in s0), wall,
               options)
        plant = _shared.pop(key)
    except KeyError:
        plant = LambdaPlant(robot, s0=s0, wall=wall, options=options)
    except (TypeError, ValueError, AttributeError):  # unhashable or unusual arguments: not shared
        return LambdaPlant(robot, s0=s0, wall=wall, options=options)
    plant.robot = robot
    _shared[key] = plant
    while len(_shared) > SHARED_PLANTS:
        _shared.popitem(last=False)
    return plant


def _check_t_end(t_end: float) -> None:
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ParameterError("t_end", t_end, "a finite number > 0 s")


def _frame_or_point_marker(mbs: exu.MainSystem, handles: Any, node_name: str) -> int:
    """Position marker of a link's joint node: on the frame node if the node is the frame origin.

    With a Craig-Bampton basis the frame node (A, B) is clamped in every mode and its mesh point
    sits at the frame origin, so its position *is* the frame node's position and a
    ``MarkerNodePosition`` on the frame node gives the same constraint as a
    ``MarkerSuperElementPosition`` on the mesh point, but is much cheaper to evaluate. Otherwise
    (a free-free modal basis moves the point) the super-element marker is used.
    See docs/decisions/101-plant-step-fast-paths.md.
    """
    body = handles.body
    p = int(body.node_points[body.node_sets[node_name], 0])
    if not np.any(body.points[p]) and not np.any(body.point_mode_basis[3 * p:3 * p + 3, :]):
        return int(mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=handles.rigid_node)))
    return handles.position_marker(mbs, node_name)


def _point_rows(body: Any, node_name: str) -> tuple[np.ndarray, np.ndarray]:
    """Reference position (2,) and mode rows (2, m) of a node's centre point in the body frame."""
    p = int(body.node_points[body.node_sets[node_name], 0])
    return np.asarray(body.points[p, :2], dtype=float), np.asarray(body.point_mode_basis[3 * p:3 * p + 2, :])


class HoldController:
    """Zero drive forces, or constant ones: the free (or pushed) plant.

    Parameters
    ----------
    forces : array_like, shape (2,)
        Constant [F1, F2] in N, applied while ``t < until`` (s), zero after.
    """

    def __init__(self, forces=(0.0, 0.0), until: float = math.inf, sample_time: float = 1e-3):
        self.forces = np.asarray(forces, dtype=float)
        self.until = until
        self.sample_time = sample_time

    def __call__(self, reading: SensorReading) -> np.ndarray:
        return self.forces if reading.t < self.until else np.zeros(2)


class PDController:
    """Joint-space PD on the carriages holding them at ``s_ref``: the minimal Python controller.

    ``F = K_p (s_ref - s) - K_d s_dot`` per carriage, from encoder readings only.
    """

    def __init__(self, s_ref, kp: float = 4000.0, kd: float = 300.0, sample_time: float = 1e-3):
        self.s_ref = np.asarray(s_ref, dtype=float)
        self.kp, self.kd, self.sample_time = kp, kd, sample_time

    def __call__(self, reading: SensorReading) -> np.ndarray:
        kp, kd = self.kp, self.kd
        if not (isinstance(kp, (int, float)) and isinstance(kd, (int, float)) and self.s_ref.shape == (2,)):
            return kp * (self.s_ref - reading.s) - kd * reading.s_dot
        # scalar gains: the same IEEE operations per carriage as the array expression, faster
        kp, kd = float(kp), float(kd)
        r1, r2 = self.s_ref.tolist()
        s1, s2 = reading.s.tolist()
        v1, v2 = reading.s_dot.tolist()
        return np.array([kp * (r1 - s1) - kd * v1, kp * (r2 - s2) - kd * v2])
