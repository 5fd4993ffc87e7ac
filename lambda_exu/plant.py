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

The generalized coordinates are read once per step with two calls
(``GetODE2Coordinates`` and ``GetODE2Coordinates_t``); everything else
(end-effector pose, strain gauges, contact) is computed from them.

Speed (``lambda-exu bench --only plant``): per step the hook evaluates one precomputed
linear map of the coordinates (carriages, frames, points C and E in the link frames,
gauges) with scalar trigonometry for the checks, the contact (only with a wall) and the
controller's sensors, and appends raw copies of the state at the record instants; the
recorded ground truth is derived after the run in one vectorized pass. On the compiled
side the pins A and B sit on the links' frame nodes (cheaper than mesh-point markers,
identical for a Craig-Bampton basis), the contact loads exist only with a wall, and
Newton stops at a relative residual of 1e-5 (:class:`PlantOptions`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from fem_data.errors import LambdaExuError, ParameterError
from fem_data.parameters import RobotParameters, Wall
from lambda_exu.contact import ContactLaw
from lambda_exu.ffrf import add_reduced_body, planarize
from lambda_exu.kinematics import rigid_pose
from lambda_exu.outputs import N_LIN as _N_LIN
from lambda_exu.outputs import OutputMap, tool_tip
from lambda_exu.result import SimulationResult
from lambda_exu.sensors import Controller, SensorModel, SensorReading
from reduction import plant_bodies

__all__ = ["PlantOptions", "LambdaPlant", "SimulationError", "HoldController", "PDController"]

class SimulationError(LambdaExuError, RuntimeError):
    """A simulation failed; ``result`` keeps the time series computed up to ``time``.

    Attributes
    ----------
    reason : str
        What failed: ``"diverged"`` (Newton), ``"constraint violated"``, ``"not finite"``,
        ``"controller error"``, ``"limit hit"``.
    time : float
        Simulation time in s at which it failed.
    result : SimulationResult or None
        What was computed before the failure.
    """

    def __init__(self, reason: str, time: float, detail: str = "", result: SimulationResult | None = None):
        self.reason = reason
        self.time = time
        self.detail = detail
        self.result = result
        msg = f"simulation failed ({reason}) at t = {time:.6g} s"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


@dataclass(frozen=True)
class PlantOptions:
    """Numerical options of the plant.

    Attributes
    ----------
    step_size : float
        Integrator step in s (one Newton-solved step of the implicit integrator).
    integrator : str
        ``"generalized-alpha"`` or ``"trapezoidal"`` (Exudyn's TrapezoidalIndex2).
    spectral_radius : float
        Spectral radius at infinity of generalized-alpha (numerical damping of the kHz modes).
    newton_contractivity : float
        ``newton.modifiedNewtonContractivity`` (DESIGN_NOTES: 0.02 is ~20 % faster).
    newton_relative_tolerance : float
        ``newton.relativeTolerance``: Newton stops when the residual has dropped by this factor from
        its value at the start of the step (or is below ``newton_absolute_tolerance``). The default
        1e-5 (Exudyn's 1e-8 before) saves ~1 of ~4 iterations per step and most Jacobian updates;
        measured against a converged reference (h = 1e-4, tight full Newton) its own effect on the
        end-effector is <= 4e-8 m, against 8e-6 to 1.3e-4 m of time-discretization error at h = 1e-3
        (``lambda-exu bench --only plant`` times it).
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
    """

    step_size: float = 1e-3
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

    def __post_init__(self) -> None:
        if not (isinstance(self.step_size, (int, float)) and math.isfinite(self.step_size) and self.step_size > 0):
            raise ParameterError("step_size", self.step_size, "a finite number > 0 s")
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


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


@dataclass
class _BodyView:
    """Where a reduced body's state sits in the ODE2 vector, and its sensor rows."""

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
    """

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
        self.SC = exu.SystemContainer()
        mbs = self.SC.AddSystem()
        self.mbs = mbs
        ground = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0, 0, 0]))
        mGroundCoord = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        self._ground_coord_marker = mGroundCoord

        # carriages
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

        # contact load at E: a force (global) and a torque; only with a wall (without one they are
        # always zero, and their two markers on E cost ~15 % of every residual evaluation)
        self.contact_force_load: int | None = None
        self.contact_torque_load: int | None = None
        if self.wall is not None:
            mE_pos = self.long.position_marker(mbs, "E")
            mE_rig = self.long.rigid_marker(mbs, "E")
            self.contact_force_load = mbs.AddLoad(eii.LoadForceVector(markerNumber=mE_pos, loadVector=[0, 0, 0]))
            self.contact_torque_load = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=mE_rig, loadVector=[0, 0, 0]))

        mbs.Assemble()
        self._index_state()

    def _index_state(self) -> None:
        mbs = self.mbs
        self.i_slider_x = [mbs.GetNodeODE2Index(n) for n in self.slider_nodes]
        ref = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference))
        self._ref = ref
        self.n_ode2 = ref.size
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
        self._gauges = np.asarray(lb.gauge_strain_matrix)
        self.outputs = OutputMap(ref, tuple(self.i_slider_x), self._long_view.frame.start, self._long_view.modal,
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
        n_steps = max(1, int(round(t_end / opt.step_size)))
        sims.timeIntegration.numberOfSteps = n_steps
        sims.timeIntegration.endTime = n_steps * opt.step_size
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
            sims.solution.file.writePeriod = max(opt.step_size, 1e-3)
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
        The pre-step hook does per step only what the step needs: the two state reads, one
        matrix-vector product for the carriage positions and the loop closure (plus the
        end-effector kinematics when there is a wall), the controller at its samples and raw
        copies of the state at the record instants; the ground truth of the recorded samples
        (end-effector, tip, strains, ...) is computed afterwards from the recorded coordinates in
        one vectorized pass (equal to :meth:`truth_from_coordinates`, tested).
        """
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ParameterError("t_end", t_end, "a finite number > 0 s")
        robot, opt = self.robot, self.options
        h = opt.step_size
        Ts = float(controller.sample_time) if controller is not None else h
        if not (math.isfinite(Ts) and Ts > 0):
            raise ParameterError("controller.sample_time", Ts, "a finite number > 0 s")
        if Ts < h * (1 - 1e-9):
            raise ParameterError("controller.sample_time", Ts, f">= the plant step size {h:g} s")
        rec = Ts if record_period is None else float(record_period)
        if not rec > 0:
            raise ParameterError("record_period", rec, "> 0 s")
        q_init = self._state_vector("initial_coordinates", initial_coordinates)
        v_init = self._state_vector("initial_velocities", initial_velocities)
        mbs = self.mbs
        # reset to the initial state
        mbs.systemData.SetODE2Coordinates(q_init, configuration=exu.ConfigurationType.Initial)
        mbs.systemData.SetODE2Coordinates_t(v_init, configuration=exu.ConfigurationType.Initial)
        for ld in self.drive_loads:
            mbs.SetLoadParameter(ld, "load", 0.0)
        if self.contact_force_load is not None:
            mbs.SetLoadParameter(self.contact_force_load, "loadVector", [0.0, 0.0, 0.0])
            mbs.SetLoadParameter(self.contact_torque_load, "loadVector", [0.0, 0.0, 0.0])

        n_rec = int(math.floor(t_end / rec + 1e-9)) + 1
        n_g = self._gauges.shape[0]
        n = self.n_ode2
        tool, wall = robot.tool, self.wall
        # raw records appended by the hook (lists: cheapest per step); arrays and the ground truth are
        # derived after the run
        r_t: list[float] = []
        r_sensor: list[tuple] = []
        r_u: list[tuple] = []
        r_q: list[np.ndarray] = []
        r_v: list[np.ndarray] = []
        r_contact: list[Any] = []

        lim1, lim2 = float(robot.slider1.force_limit), float(robot.slider2.force_limit)
        r1min, r1max = robot.slider1.x_min, robot.slider1.x_max
        r2min, r2max = robot.slider2.x_min, robot.slider2.x_max
        tol = opt.loop_tolerance
        # sample and record instants k*Ts: Exudyn's time drifts by round-off over many steps, so
        # an instant counts as reached within a small fraction of a step
        eps = 1e-3 * h
        drive1, drive2 = self.drive_loads
        f_load, m_load = self.contact_force_load, self.contact_torque_load
        sd = mbs.systemData
        get_q, get_v = sd.GetODE2Coordinates, sd.GetODE2Coordinates_t
        set_load = mbs.SetLoadParameter
        lin_c, lin_dot = self.outputs.c, self.outputs.W.dot
        loop_residual, tool_frame = OutputMap.loop_residual, OutputMap.tool_frame
        isfinite, perf_counter = math.isfinite, time.perf_counter
        l0 = tool.free_length

        # hook state (closure variables, no dict on the hot path)
        k = 0  # records written
        n_samples = 0
        next_sample = 0.0
        next_record = 0.0
        saturated = 0
        controller_s = 0.0
        last_t = 0.0
        error: tuple[str, float, str] | None = None
        u_cmd = (0.0, 0.0)
        u_app = (0.0, 0.0)
        applied = [0.0, 0.0]  # drive loads as set in Exudyn
        was_in_contact = True

        i_s1, i_s2 = self.i_slider_x
        sdot_index = slice(i_s1, i_s2 + 1, i_s2 - i_s1) if i_s2 > i_s1 else np.array([i_s1, i_s2])
        read_sensors = SensorModel(robot.sensors, sdot_index, _N_LIN).read

        contact_law = ContactLaw(tool, wall) if wall is not None else None

        def evaluate_contact(y: list, yd: list) -> Any:
            """Tool and wall at the state ``y``, ``yd`` (the linear map's rows)."""
            return contact_law(*tool_frame(y, yd))

        def store(t: float, q: np.ndarray, v: np.ndarray, reading: SensorReading, contact) -> None:
            r_t.append(t)
            r_sensor.append((reading.s, reading.s_dot, reading.strain, reading.force))
            r_u.append(u_cmd + u_app)
            r_q.append(q)  # Exudyn returns fresh copies
            r_v.append(v)
            r_contact.append(contact)

        def prestep(mbs_, t_exu):
            nonlocal k, n_samples, next_sample, next_record, saturated, controller_s, last_t, error
            nonlocal u_cmd, u_app, was_in_contact
            # Exudyn passes the time at the END of the step about to be computed; the state read
            # here is the one at its start
            t = t_exu - h
            try:
                q = get_q()
                v = get_v()
                last_t = t
                if not isfinite(q.dot(q) + v.dot(v)) and not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                    error = ("not finite", t, "coordinates contain NaN or inf")
                    return False
                y_arr = lin_c + lin_dot(q)
                y = y_arr.tolist()
                s1, s2 = y[0], y[1]
                if s1 < r1min or s1 > r1max or s2 < r2min or s2 > r2max:
                    if s1 < r1min or s1 > r1max:
                        i, s_i, lo, hi = 0, s1, r1min, r1max
                    else:
                        i, s_i, lo, hi = 1, s2, r2min, r2max
                    error = ("limit hit", t, f"carriage {i + 1} at s{i + 1} = {s_i:.4g} m left the rail "
                             f"[{lo:g}, {hi:g}] m")
                    return False
                loop = loop_residual(y)
                if loop > tol:
                    error = ("constraint violated", t, f"loop closure at C off by {loop:.3g} m (> {tol:g} m)")
                    return False
                contact = None
                force = 0.0
                if wall is not None:
                    contact = evaluate_contact(y, lin_dot(v).tolist())
                    force = contact.sensor_force
                    if contact.in_contact:
                        set_load(f_load, "loadVector", [contact.force[0], contact.force[1], 0.0])
                        set_load(m_load, "loadVector", [0.0, 0.0, contact.moment])
                    elif was_in_contact:
                        set_load(f_load, "loadVector", [0.0, 0.0, 0.0])
                        set_load(m_load, "loadVector", [0.0, 0.0, 0.0])
                    was_in_contact = contact.in_contact
                reading = None
                if t >= next_sample - eps:
                    # the nominal instant k Ts, not Exudyn's time with its accumulated round-off
                    reading = read_sensors(next_sample if t - next_sample <= eps else t, y_arr, v,
                                           force)
                    if controller is not None:
                        t0 = perf_counter()
                        out = controller(reading)
                        controller_s += perf_counter() - t0
                        if type(out) is np.ndarray and out.shape == (2,):
                            c1, c2 = out.tolist()
                            c1, c2 = float(c1), float(c2)
                        else:
                            c1, c2 = np.asarray(out, dtype=float).reshape(2).tolist()
                        if not (isfinite(c1) and isfinite(c2)):
                            error = ("controller error", t, f"controller returned {np.array([c1, c2])}")
                            return False
                    else:
                        c1 = c2 = 0.0
                    a1 = min(max(c1, -lim1), lim1)
                    a2 = min(max(c2, -lim2), lim2)
                    n_samples += 1
                    if a1 != c1 or a2 != c2:
                        saturated += 1
                    u_cmd, u_app = (c1, c2), (a1, a2)
                    if a1 != applied[0]:
                        set_load(drive1, "load", a1)
                        applied[0] = a1
                    if a2 != applied[1]:
                        set_load(drive2, "load", a2)
                        applied[1] = a2
                    next_sample = n_samples * Ts
                if t >= next_record - eps and k < n_rec:
                    t_rec = next_record if t - next_record <= eps else t
                    if reading is None:
                        reading = read_sensors(t_rec, y_arr, v, force)
                    store(t_rec, q, v, reading, contact)
                    k += 1
                    next_record = k * rec
                return True
            except Exception as err:  # keep what was computed; report where it failed
                error = ("controller error" if "controller" in repr(err) else "hook error", t,
                         f"{type(err).__name__}: {err}")
                return False

        mbs.SetPreStepUserFunction(prestep)
        sims = self._settings(t_end)
        wall_t0, cpu_t0 = time.perf_counter(), time.thread_time()
        success = True
        solver_message = ""
        try:
            solver_type = (exu.DynamicSolverType.GeneralizedAlpha if opt.integrator == "generalized-alpha"
                           else exu.DynamicSolverType.TrapezoidalIndex2)
            success = bool(exu.SolveDynamic(mbs, sims, solverType=solver_type, showHints=False,
                                            showCausingItems=False, storeSolver=True))
        except Exception as err:  # Exudyn raises on a singular Jacobian / Newton failure
            success = False
            solver_message = f"{type(err).__name__}: {err}"
        mbs.SetPreStepUserFunction(0)
        newton = self._solver_statistics()
        # record the final state if the run completed
        if error is None and success and k < n_rec:
            q_fin = np.asarray(sd.GetODE2Coordinates())
            v_fin = np.asarray(sd.GetODE2Coordinates_t())
            t_fin = float(sd.GetTime())
            if t_fin >= next_record - eps:
                t_fin = next_record if t_fin - next_record <= eps else t_fin
                y_arr = lin_c + lin_dot(q_fin)
                yd_arr = lin_dot(v_fin)
                contact = evaluate_contact(y_arr.tolist(), yd_arr.tolist()) if wall is not None else None
                store(t_fin, q_fin, v_fin,
                      read_sensors(t_fin, y_arr, v_fin, contact.sensor_force if contact else 0.0),
                      contact)
                k += 1
        Q = np.array(r_q, dtype=float).reshape(k, n)
        V = np.array(r_v, dtype=float).reshape(k, n)
        U = np.array(r_u, dtype=float).reshape(k, 4)
        tr = self._truth_arrays(Q, V)
        if wall is None:  # no contact: the tool tip is at its free length along the tip direction
            phi, E = tr["tip_angle"], tr["E"]
            tip = np.column_stack(tool_tip(E[:, 0], E[:, 1], np.cos(phi), np.sin(phi), l0))
            cf, fn, comp = np.zeros((k, 2)), np.zeros(k), np.zeros(k)
            inc, stop = np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)
        else:
            tip = np.array([c.tip for c in r_contact], dtype=float).reshape(k, 2)
            cf = np.array([c.force for c in r_contact], dtype=float).reshape(k, 2)
            fn = np.array([c.normal_force for c in r_contact], dtype=float)
            comp = np.array([c.compression for c in r_contact], dtype=float)
            inc = np.array([c.in_contact for c in r_contact], dtype=bool)
            stop = np.array([c.stop_engaged for c in r_contact], dtype=bool)
        data = {
            "t": np.array(r_t, dtype=float),
            # sensors (what the controller sees)
            "sensor_s": np.array([r[0] for r in r_sensor], dtype=float).reshape(k, 2),
            "sensor_s_dot": np.array([r[1] for r in r_sensor], dtype=float).reshape(k, 2),
            "sensor_strain": np.array([r[2] for r in r_sensor], dtype=float).reshape(k, n_g),
            "sensor_force": np.array([r[3] for r in r_sensor], dtype=float),
            # inputs
            "u_command": U[:, :2].copy(), "u_applied": U[:, 2:].copy(),
            # ground truth
            "s": tr["s"], "s_dot": tr["s_dot"], "E": tr["E"], "E_dot": tr["E_dot"], "tip": tip,
            "tip_angle": tr["tip_angle"], "contact_force": cf, "normal_force": fn, "tool_compression": comp,
            "in_contact": inc, "stop_engaged": stop, "q_long": tr["q_long"], "q_short": tr["q_short"],
            "strain": tr["strain"], "loop_residual": tr["loop_residual"], "alpha": tr["alpha"],
            # all ODE2 coordinates (displacements from the reference) and velocities, for replay
            "coordinates": Q, "velocities": V,
        }
        # the run's time includes deriving the recorded series (work the hook no longer does per step)
        wall_s, cpu_s = time.perf_counter() - wall_t0, time.thread_time() - cpu_t0
        status = "ok"
        failure: SimulationError | None = None
        if error is not None:
            reason, t_fail, detail = error
            status = reason
            failure = SimulationError(reason, t_fail, detail)
        elif not success:
            status = "diverged"
            failure = SimulationError("diverged", last_t, solver_message or "Newton iteration did not converge")
        meta = {
            "status": status, "error": str(failure) if failure else "", "wall_s": wall_s, "cpu_s": cpu_s,
            "sim_s": float(t_end),
            "step_size": h, "sample_time": Ts, "controller_s": controller_s,
            "saturated_samples": saturated, "samples": n_samples,
            "dof": 2 + self.elastic_dof, "exudyn": exu.__version__, **newton,
        }
        result = SimulationResult(data=data, meta=meta)
        if failure is not None:
            failure.result = result
            if raise_on_failure:
                raise failure
        return result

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
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ParameterError("t_end", t_end, "a finite number > 0 s")
        mbs, opt = self.mbs, self.options
        sd = mbs.systemData
        sd.SetODE2Coordinates(self._state_vector("initial_coordinates", initial_coordinates),
                              configuration=exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(self._state_vector("initial_velocities", initial_velocities),
                                configuration=exu.ConfigurationType.Initial)
        mbs.SetPreStepUserFunction(0)
        for ld in self.drive_loads:
            mbs.SetLoadParameter(ld, "load", 0.0)
        if self.contact_force_load is not None:
            mbs.SetLoadParameter(self.contact_force_load, "loadVector", [0.0, 0.0, 0.0])
            mbs.SetLoadParameter(self.contact_torque_load, "loadVector", [0.0, 0.0, 0.0])
        sims = self._settings(t_end)
        solver_type = (exu.DynamicSolverType.GeneralizedAlpha if opt.integrator == "generalized-alpha"
                       else exu.DynamicSolverType.TrapezoidalIndex2)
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


def _frame_or_point_marker(mbs: exu.MainSystem, handles: Any, node_name: str) -> int:
    """Position marker of a link's joint node: on the frame node if the node is the frame origin.

    With a Craig-Bampton basis the frame node (A, B) is clamped in every mode and its mesh point
    sits at the frame origin, so its position *is* the frame node's position and a
    ``MarkerNodePosition`` on the frame node gives the same constraint as a
    ``MarkerSuperElementPosition`` on the mesh point, but is much cheaper to evaluate. Otherwise
    (a free-free modal basis moves the point) the super-element marker is used.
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
