"""Scenarios known-surface and unknown-surface (paper Figs. 8 and 9): the tool pressing on a flat wall while
sliding along it.

Default wall (both scenarios). The robot starts at rest in its nominal pose ``robot.s_nominal`` (tool axis
= the long link's tip direction, ``α1 ≈ 46.5°`` against +x). The wall is the horizontal line ``gap`` = 10 mm
beyond the unloaded tool tip, with its outward normal ``(0, −1)`` toward the robot (SPEC section 2 wall:
penalty 1e5 N/m, 50 N s/m, μ = 0.1). The tool meets it at a moderate angle (≈ 43.5° from the normal, cos ≈
0.73) and the slide runs along +x, 0.20 m, which the mechanism does mainly by moving both carriages (E stays
at about the same height). ``tilt_deg`` rotates the wall about the point where the start tool axis meets it
(positive: the wall rises along the slide); ``wall_stiffness`` and ``tool_stiffness`` change the wall's
penalty and the tool spring k (the controller uses the tool's k, which it knows).

* known-surface (Fig. 8): the controller is given the wall (the contact-point path): it approaches along the
  tool axis in 0.4 s, presses with ``f_d`` for 0.3 s, slides 0.20 m at 0.3 m/s (smooth 0.5 s speed ramps,
  ≈ 1.3 periods of the first mode, 2.6 Hz; 0.17 s at full speed), holds 0.2 s. Metrics: ``position_nrmse``
  = rms ‖tip − x_d‖ / 0.20 m over the slide (ground-truth contact point against the desired one),
  ``force_nrmse`` over the slide.
* unknown-surface (Fig. 9): the controller is given only ``v_d`` = 0.3 m/s and ``f_d``; it approaches along the
  tool axis at 0.05 m/s until the force sensor shows contact, presses 0.3 s, then slides 0.20 m (initial guess
  of the direction +x, then θ from the measured motion, eq. 13), holds 0.2 s. Metrics: ``force_accuracy`` over
  the slide, ``velocity_accuracy_slide`` = 1 − rms(v − v_plan)/rms(v_plan) with v the ground-truth contact-point speed
  along the wall and v_plan the scenario's speed profile, over the whole slide (the asserted one), and
  ``velocity_accuracy`` = 1 − rms(v − v_d)/v_d over the profile's constant-speed part. The slide starts at the
  ground-truth first contact + ``settle`` (the scenario's window, not the controller's detection).

The force is the tool's spring force along its axis, what the force sensor measures (``k`` × true
compression: ground truth without the sensor noise); f_d = 1.0 N. Both scenarios also give the contact
losses after the first contact (count and time apart), the peak force, the time of the first contact, the
safety-stop samples and the saturated drive samples.

Robustness of the flexible controller (paper's law, defaults; unknown surface; one parameter changed at a
time; force accuracy = 1 − force NRMSE over the slide, velocity accuracy over the constant-speed part; no
contact loss, no stop, no drive saturation in any case):

================================  ==========================  ===========================  ===================
case                              force accuracy (paper law)  velocity accuracy            Jung law, force
================================  ==========================  ===========================  ===================
nominal (1e5 N/m, no tilt)        99.31 %                     99.8 %                       96.69 %
wall stiffness 1e3 / 1e4 N/m      99.24 / 99.32 %             99.8 / 99.8 %                96.63 / 96.67 %
wall stiffness 1e6 N/m            99.31 %                     99.8 %                       96.69 %
tilt −10 / −5°                    99.08 / 99.24 %             96.8 / 98.7 %                91.29 / 94.06 %
tilt +5 / +10°                    99.16 / 98.01 %             98.5 / 96.9 %                95.37 / 90.13 %
================================  ==========================  ===========================  ===================

(the former defaults gave 96.5–97.8 % force accuracy over the same cases). Known surface, flexible, paper's
law: force NRMSE 0.53–0.99 % and position NRMSE 0.71–1.63 % over the same cases (1.63 % at 1e3 N/m, in part
because the soft wall gives way by N / k ≈ 1.4 mm, which the position metric counts: it measures the
contact point against the desired path on the undeformed wall).

The controller is the configuration's (``config.controller``: ``"rigid"`` / ``"flexible"``, the impedance
controller on that model, or a user's factory; :mod:`control.registry`), given a
:class:`~control.registry.ControllerTask` (:func:`contact_task`). The metrics' windows (the slide, its
constant-speed part) and the planned speed profile are the scenario's, for every controller
(:func:`contact_metrics`): the known path's slide; on the unknown surface the ground-truth first contact +
``settle``, with ``SpeedProfile(speed, slide_length, ramp)``.

Before the run every task is checked against the controller's drive-force need (:func:`plan_contact`,
docs/decisions/506-contact-drive-need.md): a task that needs more than 80 % of a drive's limit is refused,
naming the limit, the need and the shortest feasible ``time_scale``, or with ``time_scale = "auto"`` stretched to
it; the row reports ``time_scale``, ``duration_s``, ``drive_need_n``, ``drive_feedforward_n``,
``drive_allowed_n``.

Known surface, ``controller.calibrate_wall = true``: before the task a probe pass on the same wall
(:func:`probe_wall`: a PD on the encoders follows the task's carriage path five times slower) gives
the wall's Coulomb coefficient from the drives' quasi-static balance (:mod:`control.friction_id`, sensor data
only); the task then runs with ``impedance.friction_estimate`` its lower 2σ bound and ``known_tip_lever`` on
(docs/decisions/020-wall-friction-probe.md). The row reports ``wall_friction_identified``, its ``_std``, the
``wall_friction_used`` and the probe's ``wall_friction_samples`` and ``wall_friction_residual``.

``run_contact(scenario, controller, ...) -> ScenarioOutcome``; :func:`plot_known` / :func:`plot_unknown` draw
the figures from several outcomes (rigid vs flexible).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from control.force_laws import FORCE_LAWS
from control.friction_id import (
    FrictionIdentification,
    FrictionIdentificationError,
    FrictionProbe,
    identify_wall_friction,
)
from control.impedance import ImpedanceOptions, KnownSurfacePath, SpeedProfile
from control.registry import ControllerTask, get_controller
from control.trajectory import (
    PLANNING_FRICTION,
    ContactMotion,
    DriveNeed,
    KeptResults,
    contact_drive_forces,
    contact_drive_need,
    plan_contact_scale,
)
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters, Wall, load_robot
from lambda_exu.kinematics import rigid_pose
from lambda_exu.plant import PlantOptions, SimulationError, shared_plant
from studies import metrics
from studies.line import (
    CONTROLLER_STYLES,
    REPLAY_SERIES,
    ScenarioOutcome,
    _plant_options,
    controller_model,
    effort_metrics,
)
from studies.scenarios import register

__all__ = ["ContactScenario", "CONTACT_SCENARIOS", "wall_for", "contact_task", "known_path", "approach_for",
           "contact_motion", "plan_contact", "run_contact",
           "contact_metrics", "describe_contact", "known_surface", "unknown_surface", "plot_known", "plot_unknown",
           "plot_contact"]


@dataclass(frozen=True)
class ContactScenario:
    """A press-and-slide task on a flat wall.

    Attributes
    ----------
    name : str
        ``"known-surface"`` or ``"unknown-surface"``.
    known : bool
        Whether the controller is given the wall.
    f_d : float
        Desired tool force in N.
    speed : float
        Sliding speed in m/s (``v_d``).
    slide_length : float
        Distance slid along the wall in m (0: a static press, no slide).
    ramp : float
        Duration of each speed ramp in s (see docs/decisions/203-contact-speed-ramps.md).
    gap : float
        Distance of the unloaded tool tip from the wall at the start, along the wall's normal, m.
    tilt_deg : float
        Wall rotation in degrees (positive: rising along the slide).
    wall_stiffness, wall_damping, wall_friction : float or None
        Wall penalty (N/m), damping (N s/m), Coulomb coefficient; None: SPEC section 2 (1e5, 50, 0.1).
    tool_stiffness : float or None
        Tool spring k in N/m; None: the robot's (100 N/m).
    approach_time : float
        Known surface: duration of the approach in s.
    settle : float
        Press time before the slide in s.
    hold : float
        Time after the slide in s.
    t_start : float
        Known surface: rest before the approach in s.
    force_law : str
        ``"paper"`` or ``"jung"``.
    time_scale : float or "auto"
        The task's timing is stretched by this factor (a number > 0; default 1, the task as above): the approach
        time and the slide's ramps times it, the sliding speed and the unknown surface's approach speed divided by
        it, its approach ramp times it (press and hold stay). Every task is checked before the run against the
        controller's drive-force need (:func:`plan_contact`: more than 80 % of a drive's limit is refused, naming
        the need and the shortest feasible time scale); ``"auto"`` stretches a refused task to that scale instead.
        The row reports ``time_scale``, ``duration_s`` and the need as run.
    check_drives : bool
        Refuse (or with ``"auto"`` stretch) a task over the drives' allowed force (default True); False runs the
        task as given whatever its need (saturation studies, e.g. the anti-windup's tests; the row still
        reports the need).
    """

    name: str
    known: bool
    f_d: float = 1.0
    speed: float = 0.3
    slide_length: float = 0.20
    ramp: float = 0.5
    gap: float = 0.01
    tilt_deg: float = 0.0
    wall_stiffness: float | None = None
    wall_damping: float | None = None
    wall_friction: float | None = None
    tool_stiffness: float | None = None
    approach_time: float = 0.4
    settle: float = 0.3
    hold: float = 0.2
    t_start: float = 0.05
    force_law: str = "paper"
    time_scale: float | str = 1.0
    check_drives: bool = True

    def __post_init__(self) -> None:
        if self.time_scale != "auto" and not (isinstance(self.time_scale, (int, float))
                                              and not isinstance(self.time_scale, bool)
                                              and math.isfinite(self.time_scale) and self.time_scale > 0):
            raise ParameterError("scenario.time_scale", self.time_scale, "a number > 0 or 'auto'")
        if not isinstance(self.check_drives, bool):
            raise ParameterError("scenario.check_drives", self.check_drives, "true or false")
        for key in ("f_d", "speed", "ramp", "gap", "approach_time"):
            if not getattr(self, key) > 0:
                raise ParameterError(f"scenario.{key}", getattr(self, key), "> 0")
        for key in ("settle", "hold", "t_start", "slide_length"):
            if not getattr(self, key) >= 0:
                raise ParameterError(f"scenario.{key}", getattr(self, key), ">= 0")
        if not abs(self.tilt_deg) <= 30.0:
            raise ParameterError("scenario.tilt_deg", self.tilt_deg, "within [-30, 30] degrees")
        if self.force_law not in FORCE_LAWS:
            raise ParameterError("scenario.force_law", self.force_law, f"one of {list(FORCE_LAWS)}")
        for key in ("wall_stiffness", "tool_stiffness"):
            v = getattr(self, key)
            if v is not None and not v > 0:
                raise ParameterError(f"scenario.{key}", v, "> 0 N/m")

    def robot_for(self, robot: RobotParameters) -> RobotParameters:
        """The robot with this scenario's tool stiffness."""
        if self.tool_stiffness is None:
            return robot
        return robot.replace(tool={"stiffness": float(self.tool_stiffness)})

    def scaled(self, scale: float) -> ContactScenario:
        """The task stretched in time by ``scale`` (``time_scale`` then 1): ``approach_time`` and ``ramp`` times
        it, ``speed`` divided by it (the slide's distance, the press and the hold unchanged); ``scale = 1``
        returns this scenario with ``time_scale = 1``. The unknown surface's approach is the controller's:
        :func:`approach_for`."""
        if scale == 1.0:
            return replace(self, time_scale=1.0)
        return replace(self, approach_time=self.approach_time * scale, speed=self.speed / scale,
                       ramp=self.ramp * scale, settle=self.settle * scale, time_scale=1.0)


CONTACT_SCENARIOS = {
    "known-surface": ContactScenario("known-surface", known=True),
    "unknown-surface": ContactScenario("unknown-surface", known=False),
}


def wall_for(scenario: ContactScenario, robot: RobotParameters) -> tuple[Wall, dict[str, np.ndarray]]:
    """The scenario's wall and its geometry.

    Returns
    -------
    wall : Wall
    geometry : dict
        ``tip_start`` (unloaded tool tip at the start), ``contact_start`` (where the start tool axis meets the
        wall), ``normal`` (outward, unit), ``tangent`` (slide direction, unit), ``tool_axis`` (at the start), m.
    """
    pose = rigid_pose(robot, *robot.s_nominal)
    d0 = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])
    tip0 = pose.E + robot.tool.free_length * d0
    n0 = np.array([0.0, -1.0])
    contact = tip0 + scenario.gap / float(-(d0 @ n0)) * d0
    a = math.radians(scenario.tilt_deg)
    n = np.array([math.cos(a) * n0[0] - math.sin(a) * n0[1], math.sin(a) * n0[0] + math.cos(a) * n0[1]])
    tangent = np.array([-n[1], n[0]])
    if tangent[0] < 0:
        tangent = -tangent
    kw: dict[str, Any] = {"point": tuple(contact), "normal": tuple(n)}
    for key, attr in (("stiffness", "wall_stiffness"), ("damping", "wall_damping"), ("friction", "wall_friction")):
        v = getattr(scenario, attr)
        if v is not None:
            kw[key] = float(v)
    geometry = {"tip_start": tip0, "contact_start": contact, "normal": n, "tangent": tangent, "tool_axis": d0}
    return Wall(**kw), geometry


def _t_end(scenario: ContactScenario, geometry: dict[str, np.ndarray], approach: tuple[float, float]) -> float:
    """The simulated time of the task; the unknown surface's approach at ``approach = (speed m/s, ramp s)``."""
    prof = SpeedProfile(scenario.speed, scenario.slide_length, scenario.ramp)
    if scenario.known:
        return scenario.t_start + scenario.approach_time + scenario.settle + prof.duration + scenario.hold
    dist = float(np.linalg.norm(geometry["contact_start"] - geometry["tip_start"]))
    speed, ramp = approach
    t_contact = ramp / 2 + dist / speed + 0.05
    return t_contact + scenario.settle + prof.duration + scenario.hold + 0.1


def contact_task(scenario: ContactScenario, robot: RobotParameters, geometry: dict[str, np.ndarray],
                 approach: tuple[float, float] | None = None) -> ControllerTask:
    """What the contact scenario gives the controller.

    Both surfaces: ``start`` (E at the nominal pose), ``f_d``, ``v_d``, ``slide_length``, ``slide_ramp``,
    ``settle``, ``force_law``. Known surface: ``known_path`` (approach along the tool axis, press, slide along the
    wall; :func:`known_path`). Unknown surface: ``slide_direction = 0`` (the only hint: slide toward +x; the
    controller finds the wall's tangent from the measured motion, eq. 13) and, for a stretched task,
    ``approach = (approach_speed, approach_ramp)`` (:func:`approach_for`; None: the controller's own).
    """
    common = {"start": rigid_pose(robot, *robot.s_nominal).E, "f_d": scenario.f_d, "v_d": scenario.speed,
              "slide_length": scenario.slide_length, "slide_ramp": scenario.ramp, "settle": scenario.settle,
              "force_law": scenario.force_law}
    if scenario.known:
        return ControllerTask("known-surface", known_path=known_path(scenario, geometry), **common)
    if approach is not None:
        common.update(approach_speed=float(approach[0]), approach_ramp=float(approach[1]))
    return ControllerTask("unknown-surface", slide_direction=0.0, **common)


def _profile(scenario: ContactScenario) -> SpeedProfile:
    return SpeedProfile(scenario.speed, scenario.slide_length, scenario.ramp)


def known_path(scenario: ContactScenario, geometry: dict[str, np.ndarray]) -> KnownSurfacePath:
    """The desired contact-point path on the known wall (:func:`wall_for`'s geometry)."""
    return KnownSurfacePath(geometry["tip_start"], geometry["contact_start"], geometry["tangent"], _profile(scenario),
                            t_start=scenario.t_start, approach_time=scenario.approach_time, settle=scenario.settle)


#: grid step of the contact tasks' drive-need estimate at time scale 1, s (times the scale for a stretched task;
#: the nominal tasks' estimate differs by < 0.01 % from 1 ms's, docs/decisions/506-contact-drive-need.md)
_NEED_STEP = 4e-3


def approach_for(scenario: ContactScenario, controller_options: Mapping[str, Any] | None,
                 scale: float = 1.0) -> tuple[float, float]:
    """The unknown surface's approach speed (m/s) and ramp (s) at the time scale ``scale``: the controller's own
    (``controller_options["impedance"]``'s ``approach_speed`` / ``approach_ramp``, else the
    :class:`~control.impedance.ImpedanceOptions` defaults, 0.05 m/s and 0.2 s) divided / multiplied by ``scale``."""
    given = dict((controller_options or {}).get("impedance", {}) or {})
    base = ImpedanceOptions()
    speed = float(given.get("approach_speed", base.approach_speed))
    ramp = float(given.get("approach_ramp", base.approach_ramp))
    return speed / scale, ramp * scale


def contact_motion(scenario: ContactScenario, robot: RobotParameters, geometry: dict[str, np.ndarray],
                   approach: tuple[float, float] | None = None, friction: float = PLANNING_FRICTION,
                   step: float = _NEED_STEP) -> ContactMotion:
    """The task's planned motion for the drive-need estimate (:func:`control.trajectory.contact_drive_need`),
    from what the controller is given: the robot's tool, ``f_d``, the planned path and the wall as the task gives
    it (never the simulated wall's friction: the tangential force is planned with ``friction``).

    * Known surface: the contact point on the :func:`known_path` (approach, press, slide with its ramps, hold) at
      the tool's planned length ``l0 − δ``, the press depth ``δ = (f_d/k) σ`` ramping with the approach as the
      controller's (then ``f_d/k``); the axial force is the planned compression's, ``k (σ (L + f_d/k) − L)``
      once the unloaded tip passes the wall (``L`` the approach's length), ``f_d`` from the press on.
    * Unknown surface (the controller does not know the wall; the nominal plan on the guessed one, the normal ⊥
      the slide's +x): E approaches along the start tool axis at ``approach`` (speed, ramp; default the
      controller's, :func:`approach_for`) for the scenario's gap plus ``f_d/k`` (a rest-to-rest
      :class:`~control.impedance.SpeedProfile`, its final ramp standing for the contact ramp's fade-out), the
      force rising as the tip passes the gap; the press; E slides along +x with the scenario's profile; hold.

    The contact point's planned velocity (the friction's direction) is the path's.
    """
    tool = robot.tool
    k_tool = tool.stiffness
    f_d = scenario.f_d
    l0 = tool.free_length
    L = float(np.linalg.norm(geometry["contact_start"] - geometry["tip_start"]))
    if scenario.known:
        path = known_path(scenario, geometry)
        t_end = path.t_slide_end + scenario.hold
        t = np.arange(0.0, t_end + 0.5 * step, step)
        sampled = [path.sample_floats(float(x)) for x in t]
        point = np.array([v[:2] for v in sampled])
        velocity = np.array([v[2:4] for v in sampled])
        acceleration = np.array([v[4:6] for v in sampled])
        sigma = np.array([path.approach_fraction(float(x)) if x < path.t_press else 1.0 for x in t])
        depth = f_d / k_tool * sigma
        force = np.where(t < path.t_press, k_tool * np.maximum(0.0, sigma * (L + f_d / k_tool) - L), f_d)
        normal = np.tile(geometry["normal"], (t.size, 1))
        return ContactMotion(t, point, l0 - depth, force, normal, velocity, acceleration, float(t_end), friction)
    speed, ramp = approach if approach is not None else approach_for(scenario, None)
    d0 = geometry["tool_axis"]
    E0 = rigid_pose(robot, *robot.s_nominal).E
    travel = L + f_d / k_tool
    app = SpeedProfile(speed, travel, min(ramp, travel / speed))
    slide = _profile(scenario)
    t_press = app.duration
    t_slide = t_press + scenario.settle
    t_end = t_slide + slide.duration + scenario.hold
    t = np.arange(0.0, t_end + 0.5 * step, step)
    tangent = np.array([1.0, 0.0])  # the task's hint, slide_direction = 0
    normal0 = np.array([-tangent[1], tangent[0]])
    normal0 = -normal0 if float(normal0 @ d0) > 0 else normal0
    point = np.zeros((t.size, 2))
    velocity = np.zeros((t.size, 2))
    acceleration = np.zeros((t.size, 2))
    force = np.zeros(t.size)
    for j, x in enumerate(t):
        a_dist, _, a_acc = app.sample(float(x))
        s_dist, s_speed, s_acc = slide.sample(float(x) - t_slide)
        point[j] = E0 + a_dist * d0 + s_dist * tangent
        velocity[j] = s_speed * tangent  # the tip slides with E (friction against the slide)
        acceleration[j] = a_acc * d0 + s_acc * tangent
        force[j] = f_d if x >= t_press else k_tool * max(0.0, a_dist - L)
    normal = np.tile(normal0, (t.size, 1))
    return ContactMotion(t, point, np.zeros(t.size), force, normal, velocity, acceleration, float(t_end), friction)


#: the :func:`plan_contact` results a process keeps
_plans = KeptResults(16)
_probes = KeptResults(16)

#: the friction probe's slide: the task's time stretched by this factor (its speed divided by it; the nominal
#: task's 0.17 s at full speed become 1.5 s at 0.06 m/s)
PROBE_TIME_SCALE = 5.0
#: the probe's window: the constant-speed part without its first fifth (the ramp's transient)
PROBE_SKIP = 0.2
#: the probe's sensor-noise seed is the run's plus this (an experiment of its own, not the task's noise)
PROBE_SEED_OFFSET = 7919
#: the known surface's compensation uses ``μ̂ − PROBE_SIGMAS σ`` (at least 0): decision 020
PROBE_SIGMAS = 2.0


def plan_contact(scenario: ContactScenario, robot: RobotParameters, planning_robot: RobotParameters | None = None,
                 controller_options: Mapping[str, Any] | None = None
                 ) -> tuple[ContactScenario, float, tuple[float, float] | None, DriveNeed]:
    """The contact task as it will be run (:func:`_plan_contact`), kept per process for the same robot mechanics,
    scenario and approach.

    A study plans each contact task once per run (rigid and flexible controller, noise-free and noisy sensors):
    the same numbers each time, computed once (0.17-0.19 s per task; decision 506). The key is the planning robot
    (``planning_robot``, default ``robot``, with the scenario's tool) with noise-free sensors
    (:meth:`~fem_data.parameters.RobotParameters.with_noise_free_sensors`: the plan reads the mechanics only), the
    scenario and the controller's approach (:func:`approach_for`). A refused task is not kept (it raises every
    time).
    """
    plan_robot = scenario.robot_for(planning_robot or robot)
    return _plans.get(
        lambda: (plan_robot.with_noise_free_sensors(), scenario, approach_for(scenario, controller_options)),
        lambda: _plan_contact(scenario, plan_robot, controller_options))


def _plan_contact(scenario: ContactScenario, plan_robot: RobotParameters,
                  controller_options: Mapping[str, Any] | None = None
                  ) -> tuple[ContactScenario, float, tuple[float, float] | None, DriveNeed]:
    """The contact task as it will be run: the scenario at the time scale run (``time_scale`` applied, ``"auto"``
    resolved to the shortest feasible scale when the task is refused), that scale, the unknown surface's approach
    for the task (None at scale 1: the controller's own) and the drive need.

    The need (:func:`control.trajectory.plan_contact_scale` of :func:`contact_motion`) is computed on
    ``plan_robot`` (the robot the controller is given, with the scenario's tool) for every controller, so that all
    controllers run the same task.

    With ``scenario.check_drives`` False the task is run at its ``time_scale`` (``"auto"``: 1) whatever its need.

    Raises
    ------
    TrajectoryError
        Without ``"auto"``, a task that needs more than 80 % of a drive's limit (the message names the limit, the
        need and the shortest feasible time scale).
    """
    _, geo = wall_for(scenario, plan_robot)

    def motion_at(x: float) -> ContactMotion:
        # the grid stretched with the task: the same samples per ramp at every scale
        return contact_motion(scenario.scaled(x), plan_robot, geo, approach_for(scenario, controller_options, x),
                              step=_NEED_STEP * max(1.0, x))

    auto = scenario.time_scale == "auto"
    scale = 1.0 if auto else float(scenario.time_scale)
    if scenario.check_drives:
        scale, need = plan_contact_scale(plan_robot, motion_at, scale, stretch=auto, what=scenario.name)
    else:  # run as given; the need is reported
        need = contact_drive_need(plan_robot, motion_at(scale))
    approach = None if scale == 1.0 or scenario.known else approach_for(scenario, controller_options, scale)
    return scenario.scaled(scale), scale, approach, need


def probe_wall(scenario: ContactScenario, robot: RobotParameters, model_robot: RobotParameters | None = None,
               plant_options: PlantOptions | None = None) -> FrictionIdentification:
    """The known wall's Coulomb coefficient, identified from a probe pass on the plant (kept per process).

    The pass is the known-surface task's carriage path on the same wall, its time stretched by
    :data:`PROBE_TIME_SCALE`, followed by a PD on the encoders (:class:`control.friction_id.FrictionProbe`: no force
    feedback, no gauges, no friction assumed; decision 020); its sensor noise is seeded apart from the task's
    (:data:`PROBE_SEED_OFFSET`). :func:`control.friction_id.identify_wall_friction` reads the coefficient from the
    commanded forces, encoders, gauges and force sensor over the planned constant-speed part (less its first
    :data:`PROBE_SKIP`), with the robot the controller believes (``model_robot``, default ``robot``) and the wall's
    known geometry.

    Parameters
    ----------
    scenario : ContactScenario
        A known-surface scenario (its wall and path; its own time scale is not used).
    robot : RobotParameters
        The plant's robot.
    model_robot : RobotParameters, optional
        The robot the controller believes.
    plant_options : PlantOptions, optional
        The run's plant options: the probe runs on the same plant (step, formulation, tool model); with
        ``tool_axial_friction`` the identification's residual compares the sensor with the whole axial force.

    Raises
    ------
    ParameterError
        For an unknown-surface scenario (its wall is not known; it estimates μ online, decision 018).
    FrictionIdentificationError
        A probe whose data do not support the identification (the cause named).
    """
    if not scenario.known:
        raise ParameterError("controller.calibrate_wall", True, "a known-surface task (the unknown surface's wall "
                             "is not known to probe; it estimates its friction online, decision 018)")
    model_robot = model_robot or robot
    probe = scenario.scaled(PROBE_TIME_SCALE)  # the scenario's own time_scale is not used
    plant = robot.replace(sensors={"seed": robot.sensors.seed + PROBE_SEED_OFFSET}) if robot.sensors.seed else robot
    return _probes.get(lambda: (plant, probe, scenario.robot_for(model_robot), plant_options),
                       lambda: _probe_wall(probe, plant, scenario.robot_for(model_robot), plant_options))


def _probe_wall(scaled: ContactScenario, plant_robot: RobotParameters, model_robot: RobotParameters,
                plant_options: PlantOptions | None) -> FrictionIdentification:
    """The probe pass of the already stretched ``scaled`` scenario on the plant, and its identification."""
    wall, geo = wall_for(scaled, plant_robot)
    # the planned carriage path from the controller's robot and the known wall (no friction planned)
    motion = contact_motion(scaled, model_robot, geo, friction=0.0, step=model_robot.sample_time)
    _, poses = contact_drive_forces(model_robot, motion, flexible=True, poses=True)
    ctrl = FrictionProbe(motion.t, poses[:, :2], plant_robot.sample_time)
    plant = shared_plant(plant_robot, s0=plant_robot.s_nominal, wall=wall, options=plant_options)
    try:
        res = plant.simulate(ctrl, float(motion.t[-1]), raise_on_failure=True)
    except SimulationError as err:
        raise FrictionIdentificationError(f"friction probe: the probe pass failed: {err}") from None
    path = known_path(scaled, geo)
    profile = _profile(scaled)
    start = path.t_slide + profile.ramp
    window = (start + PROBE_SKIP * profile.cruise_time, start + profile.cruise_time)
    limit = min(model_robot.slider1.force_limit, model_robot.slider2.force_limit)  # the data sheet's
    axial = (plant_options or PlantOptions()).tool_axial_friction  # the tool's construction
    return identify_wall_friction(res.data, model_robot, geo["normal"], geo["tangent"], window, limit, axial)


def run_contact(scenario: ContactScenario, controller: str, robot: RobotParameters | None = None,
                controller_options: Mapping[str, Any] | None = None, plant_options: PlantOptions | None = None,
                raise_on_failure: bool = False) -> ScenarioOutcome:
    """Run one contact scenario on the 11-DOF plant with the controller ``controller``.

    Parameters
    ----------
    scenario : ContactScenario
    controller : str
        A controller reference (:func:`control.registry.get_controller`): ``"rigid"``, ``"flexible"`` (the
        impedance controller on that model; options in :mod:`control.factories`), ``"module:function"`` or
        ``"file.py:function"``. Its factory is given the robot of :func:`studies.line.controller_model` with the
        scenario's tool stiffness, the :func:`contact_task`, ``robot.sample_time`` and ``controller_options``.
    robot : RobotParameters, optional
        The plant's robot (default :func:`fem_data.parameters.load_robot`).
    controller_options : mapping, optional
        Passed to the factory; ``model_robot`` (overrides for the robot the controller is given) is read here.
    plant_options : PlantOptions, optional
    raise_on_failure : bool
        Raise a failed simulation instead of returning its partial result.

    Returns
    -------
    ScenarioOutcome
        ``metrics`` (see the module docstring and :func:`contact_metrics`) and ``result`` with
        ``x_contact_desired``, ``tool_force`` and ``tangential_speed`` added, and, from a controller with a log
        (``log_arrays()``, ours), ``E_desired``, ``phase``, ``detected_contact``, ``force_filtered``, ``theta``,
        ``beta``, ...

    Notes
    -----
    The simulated time of the unknown surface allows for the approach at the controller's
    ``options.approach_speed`` / ``approach_ramp`` (an :class:`~control.impedance.ImpedanceOptions`), else at
    the defaults of :class:`~control.impedance.ImpedanceOptions`.
    """
    robot = scenario.robot_for(robot or load_robot())
    controller_options = dict(controller_options or {})
    model_robot, model_record = controller_model(robot, controller_options)
    if controller_options.pop("calibrate_wall", False):
        impedance = dict(controller_options.get("impedance", {}))
        if "friction_estimate" in impedance:  # refused before the probe's work
            raise ParameterError("controller.impedance.friction_estimate", impedance["friction_estimate"],
                                 "not given with controller.calibrate_wall (the probe identifies it)")
        ident = probe_wall(scenario, robot, model_robot, plant_options)
        impedance.setdefault("known_tip_lever", True)
        impedance["friction_estimate"] = ident.lower_bound(PROBE_SIGMAS)
        controller_options["impedance"] = impedance
        model_record = {**model_record, **ident.to_dict(), "wall_friction_used": impedance["friction_estimate"]}
    scenario, scale, approach, need = plan_contact(scenario, robot, model_robot, controller_options)
    wall, geo = wall_for(scenario, robot)
    task = contact_task(scenario, robot, geo, approach)
    factory = get_controller(controller)
    ctrl = factory(scenario.robot_for(model_robot), task, robot.sample_time,
                   MappingProxyType(controller_options))
    plant = shared_plant(robot, s0=robot.s_nominal, wall=wall, options=plant_options)
    opts = _approach_options(ctrl)
    t_end = _t_end(scenario, geo, (opts.approach_speed, opts.approach_ramp))
    t0 = time.perf_counter()
    try:
        res = plant.simulate(ctrl, t_end, raise_on_failure=True)
    except SimulationError as err:
        if raise_on_failure or err.result is None:
            raise
        res = err.result
    wall_s = time.perf_counter() - t0
    _attach_log(res, ctrl, robot, geo, task)
    m = {**contact_metrics(res, ctrl, scenario, robot, geo, task),
         # the task as run (a stretched one: a longer duration) and its planned drive need
         "duration_s": need.duration, "time_scale": scale, **need.as_dict(), **model_record}
    info = {"status": res.meta["status"], "error": res.meta["error"], "wall_s": wall_s, "sim_s": t_end,
            "controller_s": res.meta.get("controller_s", math.nan),
            "controller_us_per_sample": res.meta.get("controller_us_per_sample", math.nan),
            "force_law": scenario.force_law, "known": scenario.known, "tilt_deg": scenario.tilt_deg,
            "wall_stiffness": wall.stiffness, "tool_stiffness": robot.tool.stiffness, "f_d": scenario.f_d,
            "v_d": scenario.speed}
    return ScenarioOutcome(scenario.name, controller, m, res, info)


def _approach_options(ctrl) -> ImpedanceOptions:
    opts = getattr(ctrl, "options", None)
    return opts if isinstance(opts, ImpedanceOptions) else ImpedanceOptions()


def _attach_log(res, ctrl, robot: RobotParameters, geo: dict[str, np.ndarray], task: ControllerTask) -> None:
    """Add the controller's log (aligned on the recorded times; a controller without ``log_arrays()``: the
    desired contact point of the known path at ``t``, NaN on the unknown surface; ours logs the set point it
    commands for the next sample) and derived ground truth to ``res.data``."""
    t = res.t
    n = t.size
    log = ctrl.log_arrays() if callable(getattr(ctrl, "log_arrays", None)) else None
    if log is None:
        if task.known_path is not None and n:
            res.data["x_contact_desired"] = np.array([task.known_path.sample(float(tt))[0] for tt in t])
        else:
            res.data["x_contact_desired"] = np.full((n, 2), np.nan)
    elif n and log["t"].size:
        idx = np.clip(np.searchsorted(log["t"], t - 1e-9), 0, log["t"].size - 1)
        for key, name in (("x_contact_desired", "x_contact_desired"), ("E_desired", "E_desired"),
                          ("phase", "phase"), ("contact", "detected_contact"), ("force", "force_filtered"),
                          ("theta", "theta"), ("beta", "beta"), ("depth", "press_depth"),
                          ("E_estimate", "E_estimate"), ("q_e", "q_e_estimate"), ("q_e_desired", "q_e_desired")):
            res.data[name] = log[key][idx]
    tool = robot.tool
    comp = np.asarray(res["tool_compression"], dtype=float) if n else np.zeros(0)
    res.data["tool_force"] = tool.stiffness * np.clip(comp, 0.0, tool.stroke)
    if n > 2:
        v_tip = np.gradient(res["tip"], t, axis=0)
        res.data["tangential_speed"] = v_tip @ geo["tangent"]
    else:
        res.data["tangential_speed"] = np.zeros(n)


def _windows(scenario: ContactScenario, task: ControllerTask, first_contact: float):
    """The slide window, its constant-speed part and the slide's planned speed profile, all from the scenario
    (SPEC section 7: windows belong to the scenario, never to the controller under test).

    Known surface: the known path's slide ``t_slide`` .. ``t_slide_end``. Unknown surface: from the ground-truth
    first contact + ``scenario.settle`` for the duration of the scenario's
    :class:`~control.impedance.SpeedProfile` ``(speed, slide_length, ramp)``; no window without a contact. The
    profile is the scenario's (unshaped) one for every controller, whatever the controller plans internally.
    """
    profile = _profile(scenario)
    if task.known_path is not None:
        window = (task.known_path.t_slide, task.known_path.t_slide_end)
    elif math.isfinite(first_contact):
        t0 = first_contact + scenario.settle
        window = (t0, t0 + profile.duration)
    else:
        return None, None, profile
    return window, (window[0] + profile.ramp, window[0] + profile.ramp + profile.cruise_time), profile


def contact_metrics(res, ctrl, scenario: ContactScenario, robot: RobotParameters, geo: dict[str, np.ndarray],
                    task: ControllerTask) -> dict[str, float]:
    """The contact-scenario metrics from ground truth (``math.nan`` where a window is empty); the windows are the
    scenario's (:func:`_windows`), the same for every controller.

    ``velocity_accuracy_slide`` (the asserted velocity accuracy) compares the contact point's speed along the
    wall with the planned profile over the whole slide; ``velocity_accuracy`` compares it with ``v_d`` over the
    profile's constant-speed part only."""
    t = res.t
    nan = math.nan
    out: dict[str, float] = {"force_nrmse": nan, "force_accuracy": nan, "position_nrmse": nan,
                             "velocity_accuracy": nan, "velocity_accuracy_slide": nan, "force_nrmse_contact": nan}
    out.update(effort_metrics(res, ctrl))
    if t.size == 0:
        out.update(contact_losses=0, time_apart_s=nan, first_contact_s=nan, peak_force_n=nan, stop_samples=0)
        return out
    f = res["tool_force"]
    in_contact = np.asarray(res["in_contact"], dtype=bool)
    ev = metrics.contact_events(t, in_contact)
    out.update(contact_losses=ev["losses"], time_apart_s=ev["time_apart"], first_contact_s=ev["first_contact"])
    out["peak_force_n"] = float(np.max(f))
    out["peak_normal_force_n"] = float(np.nanmax(res["normal_force"]))
    out["stop_samples"] = int(np.sum(res["stop_engaged"]))
    window, cruise, prof = _windows(scenario, task, ev["first_contact"])
    if window is not None:
        slide = (t >= window[0]) & (t <= window[1])
        if slide.any() and scenario.slide_length > 0:
            out["force_nrmse"] = metrics.force_nrmse(f, scenario.f_d, slide)
            out["force_accuracy"] = 1.0 - out["force_nrmse"]
            if scenario.known:
                out["position_nrmse"] = metrics.position_nrmse(res["tip"], res["x_contact_desired"],
                                                               scenario.slide_length, slide)
            else:
                v_prof = np.array([prof.sample(tt - window[0])[1] for tt in t[slide]])
                out["velocity_accuracy_slide"] = metrics.velocity_accuracy(res["tangential_speed"][slide], v_prof)
        sel = (t >= cruise[0]) & (t <= cruise[1])
        if not scenario.known and sel.any() and scenario.slide_length > 0:
            out["velocity_accuracy"] = metrics.velocity_accuracy(res["tangential_speed"], scenario.speed, sel)
        if math.isfinite(ev["first_contact"]):
            after = t >= ev["first_contact"] + scenario.settle
            if after.any():
                out["force_nrmse_contact"] = metrics.force_nrmse(f, scenario.f_d, after)
    return out


# ---------------------------------------------------------------------------------------------- configuration
def _scenario_from_config(name: str, options: Mapping[str, Any]) -> ContactScenario:
    base = CONTACT_SCENARIOS[name]
    known = {f.name for f in fields(ContactScenario)} - {"name", "known"}
    unknown = set(options) - known
    if unknown:
        key = sorted(unknown)[0]
        raise ParameterError(f"scenario.{key}", options[key], f"a known option of {name} (one of {sorted(known)})")
    kw = {k: (v if k in ("force_law", "check_drives") or v is None or (k == "time_scale" and v == "auto")
              else _number(k, v)) for k, v in options.items()}
    return replace(base, **kw)


def _number(key: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"scenario.{key}", value,
                             "a number" + (" > 0 or 'auto'" if key == "time_scale" else "")) from None


def _run_config(config) -> dict[str, Any]:
    scenario = _scenario_from_config(config.scenario, dict(config.scenario_options))
    robot = config.robot_parameters()
    if config.seed and robot.sensors.seed == 0:
        robot = robot.replace(sensors={"seed": int(config.seed)})
    outcome = run_contact(scenario, config.controller, robot, dict(config.controller_options),
                          _plant_options(config.plant))
    return outcome.study_row(("status", "controller_s", "force_law"),
                             ("t", "tip", "x_contact_desired", "tool_force", "tangential_speed", "in_contact", "E",
                              "u_applied", "contact_force") + REPLAY_SERIES)


# ---------------------------------------------------------------------------------------------- figures
_STYLES = CONTROLLER_STYLES


def _force_axis(ax, outcomes: Sequence[ScenarioOutcome], f_d: float) -> None:
    for oc in outcomes:
        color, tag = _STYLES.get(oc.controller, ("k", oc.controller))
        res = oc.result
        m = oc.metrics
        ax.plot(res.t, res["tool_force"], color=color, lw=1.0,
                label=f"{tag} ({oc.info.get('force_law', '')}): NRMSE {100 * m['force_nrmse']:.2f} %")
    ax.axhline(f_d, color="k", ls="--", lw=1.0, label="desired")
    ax.set_xlabel("t in s")
    ax.set_ylabel("tool force in N")
    ax.legend(loc="best", fontsize=8)


def plot_known(outcomes: Sequence[ScenarioOutcome], title: str | None = None):
    """Paper Fig. 8: (a) the force on the known surface, (b) the contact-point position along it, desired vs
    actual, rigid (r) vs flexible (f). Returns a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_f, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2))
    f_d = float(outcomes[0].info.get("f_d", 1.0)) if outcomes else 1.0
    _force_axis(ax_f, outcomes, f_d)
    ax_f.set_title("(a) acting force on a known surface")
    drawn = False
    for oc in outcomes:
        color, tag = _STYLES.get(oc.controller, ("k", oc.controller))
        res = oc.result
        xd = res["x_contact_desired"]
        ok = np.all(np.isfinite(xd), axis=1)
        if not drawn:
            ax_p.plot(res.t[ok], xd[ok, 0], "k--", lw=1.2, label="desired x")
            drawn = True
        ax_p.plot(res.t, res["tip"][:, 0], color=color, lw=1.0,
                  label=f"{tag}: NRMSE {100 * oc.metrics['position_nrmse']:.2f} %")
    ax_p.set_xlabel("t in s")
    ax_p.set_ylabel("contact point x in m")
    ax_p.legend(loc="best", fontsize=8)
    ax_p.set_title("(b) contact part position on the surface")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_unknown(outcomes: Sequence[ScenarioOutcome], title: str | None = None):
    """Paper Fig. 9: (a) the force on the unknown surface, (b) the tracking velocity along it, rigid (r) vs
    flexible (f). Returns a matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_f, ax_v) = plt.subplots(1, 2, figsize=(11, 4.2))
    _force_axis(ax_f, outcomes, 1.0 if not outcomes else float(outcomes[0].info.get("f_d", 1.0)))
    ax_f.set_title("(a) acting force on an unknown surface")
    for oc in outcomes:
        color, tag = _STYLES.get(oc.controller, ("k", oc.controller))
        res = oc.result
        ax_v.plot(res.t, res["tangential_speed"], color=color, lw=1.0,
                  label=f"{tag}: accuracy {100 * oc.metrics['velocity_accuracy']:.1f} %")
    if outcomes:
        ax_v.axhline(float(outcomes[0].info.get("v_d", 0.3)), color="k", ls="--", lw=1.0, label="desired")
    ax_v.set_xlabel("t in s")
    ax_v.set_ylabel("contact point speed along the surface in m/s")
    ax_v.legend(loc="best", fontsize=8)
    ax_v.set_title("(b) tracking velocity on the surface")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_contact(outcomes: Sequence[ScenarioOutcome], title: str | None = None):
    """:func:`plot_known` or :func:`plot_unknown` by the outcomes' scenario."""
    if outcomes and outcomes[0].scenario == "unknown-surface":
        return plot_unknown(outcomes, title)
    return plot_known(outcomes, title)


# ---------------------------------------------------------------------------------------------- registry
def describe_contact(config) -> dict[str, Any]:
    """The contact scenario's parameters resolved from ``config`` (every :class:`ContactScenario` field, with
    ``wall_stiffness`` and ``tool_stiffness`` as they act: the wall's penalty in N/m, the tool's k in N/m) and
    ``t_end``, the simulated time at the time scale asked for (:func:`studies.config.check_run` bounds it);
    raises :class:`~fem_data.errors.ParameterError` for an unknown or invalid option."""
    scenario = _scenario_from_config(config.scenario, dict(config.scenario_options))
    robot = scenario.robot_for(config.robot_parameters())
    wall, geo = wall_for(scenario, robot)
    out = {f.name: getattr(scenario, f.name) for f in fields(scenario)}
    out.update(wall_stiffness=wall.stiffness, tool_stiffness=robot.tool.stiffness)
    # the simulated time at the time scale asked for ("auto": as given; its stretch is bounded by the planner)
    scale = 1.0 if scenario.time_scale == "auto" else float(scenario.time_scale)
    out["t_end"] = _t_end(scenario.scaled(scale), geo, approach_for(scenario, config.controller_options, scale))
    return out


@register("known-surface", describe=describe_contact, plot=plot_contact)
def known_surface(config) -> dict[str, Any]:
    """Registered scenario ``known-surface`` (paper Fig. 8)."""
    return _run_config(config)


@register("unknown-surface", describe=describe_contact, plot=plot_contact)
def unknown_surface(config) -> dict[str, Any]:
    """Registered scenario ``unknown-surface`` (paper Fig. 9)."""
    return _run_config(config)
