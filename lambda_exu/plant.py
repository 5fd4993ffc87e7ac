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
(end-effector pose, strain gauges, contact) is computed from them with numpy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from fem_data.errors import LambdaExuError, ParameterError
from fem_data.parameters import RobotParameters, Wall
from lambda_exu.contact import contact_force
from lambda_exu.ffrf import add_reduced_body, planarize
from lambda_exu.kinematics import rigid_pose
from lambda_exu.result import SimulationResult
from lambda_exu.sensors import Controller, SensorReading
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
    loop_tolerance : float
        Largest admissible loop-closure residual at C in m before the run is stopped as
        "constraint violated".
    structural_damping : bool
        Stiffness-proportional damping of the links on (robot ``damping_beta``).
    friction : bool
        Carriage friction on.
    lock_sliders : bool
        Carriages fixed to the rail (for identification and tests).
    solution_file : str or None
        Write an Exudyn solution file there (replay with ``exudyn.interactive.SolutionViewer``).
    """

    step_size: float = 1e-3
    integrator: str = "generalized-alpha"
    spectral_radius: float = 0.8
    newton_contractivity: float = 0.02
    loop_tolerance: float = 1e-5
    structural_damping: bool = True
    friction: bool = True
    lock_sliders: bool = False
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


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


@dataclass
class _BodyView:
    """Where a reduced body's state sits in the ODE2 vector, and its sensor rows."""

    frame: slice  # 6 coordinates x, y, z, rx, ry, rz of the frame node
    modal: slice
    ref: np.ndarray = field(default_factory=lambda: np.zeros(0))  # reference coordinates (frame + modal)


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
        mA = self.long.position_marker(mbs, "A")
        mB = self.short.position_marker(mbs, "B")
        mC_long = self.long.position_marker(mbs, "C")
        mC_short = self.short.position_marker(mbs, "C")
        self.joints = [
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mA_slider, mA])),
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mB_slider, mB])),
            mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mC_long, mC_short])),
        ]

        # contact load at E: a force (global) and a torque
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
        ``tip_rate`` (rad, rad/s), ``q_long``, ``q_short`` (elastic coordinates), ``strain`` (gauges),
        ``loop_residual`` (m, distance of the two C points).
        """
        x = self._ref + q
        s = np.array([x[i] for i in self.i_slider_x])
        s_dot = np.array([v[i] for i in self.i_slider_x])
        lv, sv = self._long_view, self._short_view
        pl, phl = x[lv.frame][[0, 1]], x[lv.frame][5]
        vl, wl = v[lv.frame][[0, 1]], v[lv.frame][5]
        ql, qld = x[lv.modal], v[lv.modal]
        R = _rot(phl)
        rE = self._E_ref + self._E_rows @ ql
        E = pl + R @ rE
        vE_local = self._E_rows @ qld
        E_dot = vl + wl * np.array([-(R @ rE)[1], (R @ rE)[0]]) + R @ vE_local
        tip_angle = phl + float(self._E_rz_row @ ql)
        tip_rate = wl + float(self._E_rz_row @ qld)
        C_long = pl + R @ (self._C_long_ref + self._C_long_rows @ ql)
        ps, phs = x[sv.frame][[0, 1]], x[sv.frame][5]
        qs = x[sv.modal]
        C_short = ps + _rot(phs) @ (self._C_short_ref + self._C_short_rows @ qs)
        return {
            "s": s, "s_dot": s_dot, "E": E, "E_dot": E_dot, "tip_angle": tip_angle, "tip_rate": tip_rate,
            "q_long": ql.copy(), "q_short": qs.copy(), "strain": self._gauges @ ql,
            "loop_residual": float(np.linalg.norm(C_long - C_short)), "alpha1": phl, "alpha2": phs,
            "q_long_dot": qld.copy(),
        }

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
        sims.timeIntegration.newton.useModifiedNewton = True
        sims.timeIntegration.newton.modifiedNewtonContractivity = opt.newton_contractivity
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
                 raise_on_failure: bool = True) -> SimulationResult:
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

        Returns
        -------
        SimulationResult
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
        mbs = self.mbs
        # reset to the initial state
        mbs.systemData.SetODE2Coordinates(np.zeros(self.n_ode2), configuration=exu.ConfigurationType.Initial)
        mbs.systemData.SetODE2Coordinates_t(np.zeros(self.n_ode2), configuration=exu.ConfigurationType.Initial)
        for ld in self.drive_loads:
            mbs.SetLoadParameter(ld, "load", 0.0)
        mbs.SetLoadParameter(self.contact_force_load, "loadVector", [0.0, 0.0, 0.0])
        mbs.SetLoadParameter(self.contact_torque_load, "loadVector", [0.0, 0.0, 0.0])

        n_rec = int(math.floor(t_end / rec + 1e-9)) + 1
        n_g = self._gauges.shape[0]
        ml, ms = self.long_body.K_reduced.shape[0], self.short_body.K_reduced.shape[0]
        buf = {
            "t": np.full(n_rec, np.nan),
            # sensors (what the controller sees)
            "sensor_s": np.full((n_rec, 2), np.nan), "sensor_s_dot": np.full((n_rec, 2), np.nan),
            "sensor_strain": np.full((n_rec, n_g), np.nan), "sensor_force": np.full(n_rec, np.nan),
            # inputs
            "u_command": np.full((n_rec, 2), np.nan), "u_applied": np.full((n_rec, 2), np.nan),
            # ground truth
            "s": np.full((n_rec, 2), np.nan), "s_dot": np.full((n_rec, 2), np.nan),
            "E": np.full((n_rec, 2), np.nan), "E_dot": np.full((n_rec, 2), np.nan),
            "tip": np.full((n_rec, 2), np.nan), "tip_angle": np.full(n_rec, np.nan),
            "contact_force": np.full((n_rec, 2), np.nan), "normal_force": np.full(n_rec, np.nan),
            "tool_compression": np.full(n_rec, np.nan), "in_contact": np.zeros(n_rec, dtype=bool),
            "stop_engaged": np.zeros(n_rec, dtype=bool),
            "q_long": np.full((n_rec, ml), np.nan), "q_short": np.full((n_rec, ms), np.nan),
            "strain": np.full((n_rec, n_g), np.nan), "loop_residual": np.full(n_rec, np.nan),
            "alpha": np.full((n_rec, 2), np.nan),
            # all ODE2 coordinates (displacements from the reference) and velocities, for replay
            "coordinates": np.full((n_rec, self.n_ode2), np.nan), "velocities": np.full((n_rec, self.n_ode2), np.nan),
        }
        sensors = robot.sensors
        rng = np.random.default_rng(sensors.seed)
        limits = np.array([robot.slider1.force_limit, robot.slider2.force_limit])
        state = {"next_sample": 0.0, "next_record": 0.0, "k": 0, "u_cmd": np.zeros(2), "u": np.zeros(2),
                 "error": None, "saturated_samples": 0, "samples": 0, "controller_s": 0.0, "last_t": 0.0}
        tool, wall = robot.tool, self.wall
        rail_min = np.array([robot.slider1.x_min, robot.slider2.x_min])
        rail_max = np.array([robot.slider1.x_max, robot.slider2.x_max])
        tol = opt.loop_tolerance
        eps = 1e-9 * h
        drive_loads = self.drive_loads
        f_load, m_load = self.contact_force_load, self.contact_torque_load
        sd = mbs.systemData

        def read_sensors(t: float, tr: dict[str, Any], contact) -> SensorReading:
            s = tr["s"].copy()
            s_dot = tr["s_dot"].copy()
            strain = tr["strain"].copy()
            force = contact.sensor_force
            if sensors.encoder_noise > 0:
                s = s + rng.normal(0.0, sensors.encoder_noise, 2)
            if sensors.encoder_velocity_noise > 0:
                s_dot = s_dot + rng.normal(0.0, sensors.encoder_velocity_noise, 2)
            if sensors.encoder_resolution > 0:
                s = np.round(s / sensors.encoder_resolution) * sensors.encoder_resolution
            if sensors.strain_noise > 0:
                strain = strain + rng.normal(0.0, sensors.strain_noise, strain.size)
            if sensors.force_noise > 0:
                force = force + float(rng.normal(0.0, sensors.force_noise))
            return SensorReading(t=t, s=s, s_dot=s_dot, strain=strain, force=float(force))

        def record(t, q, v, tr, contact, reading) -> None:
            if reading is None:
                reading = read_sensors(t, tr, contact)
            k = state["k"]
            buf["t"][k] = t
            buf["sensor_s"][k] = reading.s
            buf["sensor_s_dot"][k] = reading.s_dot
            buf["sensor_strain"][k] = reading.strain
            buf["sensor_force"][k] = reading.force
            buf["u_command"][k] = state["u_cmd"]
            buf["u_applied"][k] = state["u"]
            for key in ("s", "s_dot", "E", "E_dot", "tip_angle", "q_long", "q_short", "strain", "loop_residual"):
                buf[key][k] = tr[key]
            buf["alpha"][k] = (tr["alpha1"], tr["alpha2"])
            buf["coordinates"][k] = q
            buf["velocities"][k] = v
            buf["tip"][k] = contact.tip
            buf["contact_force"][k] = contact.force
            buf["normal_force"][k] = contact.normal_force
            buf["tool_compression"][k] = contact.compression
            buf["in_contact"][k] = contact.in_contact
            buf["stop_engaged"][k] = contact.stop_engaged
            state["k"] = k + 1

        def evaluate_contact(tr):
            phi = tr["tip_angle"]
            d = np.array([math.cos(phi), math.sin(phi)])
            d_dot = tr["tip_rate"] * np.array([-d[1], d[0]])
            return contact_force(tool, wall, tr["E"], tr["E_dot"], d, d_dot)

        def prestep(mbs_, t_exu):
            # Exudyn passes the time at the END of the step about to be computed; the state read
            # here is the one at its start
            t = t_exu - h
            try:
                q = np.asarray(sd.GetODE2Coordinates())
                v = np.asarray(sd.GetODE2Coordinates_t())
                state["last_t"] = t
                if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                    state["error"] = ("not finite", t, "coordinates contain NaN or inf")
                    return False
                tr = self.truth_from_coordinates(q, v)
                s_now = tr["s"]
                if np.any(s_now < rail_min) or np.any(s_now > rail_max):
                    i = int(np.argmax((s_now < rail_min) | (s_now > rail_max)))
                    state["error"] = ("limit hit", t, f"carriage {i + 1} at s{i + 1} = {s_now[i]:.4g} m left the rail "
                                      f"[{rail_min[i]:g}, {rail_max[i]:g}] m")
                    return False
                if tr["loop_residual"] > tol:
                    state["error"] = ("constraint violated", t,
                                      f"loop closure at C off by {tr['loop_residual']:.3g} m (> {tol:g} m)")
                    return False
                contact = evaluate_contact(tr)
                if contact.in_contact:
                    mbs_.SetLoadParameter(f_load, "loadVector", [contact.force[0], contact.force[1], 0.0])
                    mbs_.SetLoadParameter(m_load, "loadVector", [0.0, 0.0, contact.moment])
                elif state.get("was_in_contact", True):
                    mbs_.SetLoadParameter(f_load, "loadVector", [0.0, 0.0, 0.0])
                    mbs_.SetLoadParameter(m_load, "loadVector", [0.0, 0.0, 0.0])
                state["was_in_contact"] = contact.in_contact
                reading = None
                if t >= state["next_sample"] - eps:
                    reading = read_sensors(t, tr, contact)
                    if controller is not None:
                        t0 = time.perf_counter()
                        u_cmd = np.asarray(controller(reading), dtype=float).reshape(2)
                        state["controller_s"] += time.perf_counter() - t0
                        if not np.all(np.isfinite(u_cmd)):
                            state["error"] = ("controller error", t, f"controller returned {u_cmd}")
                            return False
                    else:
                        u_cmd = np.zeros(2)
                    u = np.clip(u_cmd, -limits, limits)
                    state["samples"] += 1
                    if np.any(u != u_cmd):
                        state["saturated_samples"] += 1
                    state["u_cmd"], state["u"] = u_cmd, u
                    mbs_.SetLoadParameter(drive_loads[0], "load", float(u[0]))
                    mbs_.SetLoadParameter(drive_loads[1], "load", float(u[1]))
                    state["next_sample"] += Ts
                if t >= state["next_record"] - eps and state["k"] < n_rec:
                    record(t, q, v, tr, contact, reading)
                    state["next_record"] += rec
                return True
            except Exception as err:  # keep what was computed; report where it failed
                state["error"] = ("controller error" if "controller" in repr(err) else "hook error", t,
                                  f"{type(err).__name__}: {err}")
                return False

        mbs.SetPreStepUserFunction(prestep)
        sims = self._settings(t_end)
        wall_t0 = time.perf_counter()
        success = True
        solver_message = ""
        try:
            solver_type = (exu.DynamicSolverType.GeneralizedAlpha if opt.integrator == "generalized-alpha"
                           else exu.DynamicSolverType.TrapezoidalIndex2)
            success = bool(exu.SolveDynamic(mbs, sims, solverType=solver_type, showHints=False,
                                            showCausingItems=False))
        except Exception as err:  # Exudyn raises on a singular Jacobian / Newton failure
            success = False
            solver_message = f"{type(err).__name__}: {err}"
        wall_s = time.perf_counter() - wall_t0
        mbs.SetPreStepUserFunction(0)
        # record the final state if the run completed
        if state["error"] is None and success and state["k"] < n_rec:
            q_fin = np.asarray(mbs.systemData.GetODE2Coordinates())
            v_fin = np.asarray(mbs.systemData.GetODE2Coordinates_t())
            t_fin = float(mbs.systemData.GetTime())
            if t_fin >= state["next_record"] - eps:
                tr = self.truth_from_coordinates(q_fin, v_fin)
                record(t_fin, q_fin, v_fin, tr, evaluate_contact(tr), None)
        k = state["k"]
        data = {key: val[:k] for key, val in buf.items()}
        status = "ok"
        error: SimulationError | None = None
        if state["error"] is not None:
            reason, t_fail, detail = state["error"]
            status = reason
            error = SimulationError(reason, t_fail, detail)
        elif not success:
            status = "diverged"
            error = SimulationError("diverged", state["last_t"],
                                    solver_message or "Newton iteration did not converge")
        meta = {
            "status": status, "error": str(error) if error else "", "wall_s": wall_s, "sim_s": float(t_end),
            "step_size": h, "sample_time": Ts, "controller_s": state["controller_s"],
            "saturated_samples": state["saturated_samples"], "samples": state["samples"],
            "dof": 2 + self.elastic_dof, "exudyn": exu.__version__,
        }
        result = SimulationResult(data=data, meta=meta)
        if error is not None:
            error.result = result
            if raise_on_failure:
                raise error
        return result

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
        return self.kp * (self.s_ref - reading.s) - self.kd * reading.s_dot
