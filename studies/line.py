"""Scenarios line-slow and line-fast (paper Fig. 7a/7b): a rest-to-rest straight line of the end-effector.

The line starts at the nominal pose's end-effector position and runs ``length`` (0.20 m) in the
direction ``direction_deg`` (default -45°: right and down, so the mechanism reconfigures: s2 - s1
grows from 0.40 m to 0.54 m and the long link swings), in ``duration`` (2.0 s slow, 0.4 s fast),
then holds for ``hold`` (1.0 s). The controller is the configuration's (``config.controller``: ``"rigid"`` or
``"flexible"``, the position controller of eq. 10 on that model, or a user's factory; see
:mod:`control.registry`), given a :class:`~control.registry.ControllerTask` of kind ``"line"``; it runs on
the 11-DOF plant; metrics come from ground truth (:mod:`studies.metrics`).

``run(config) -> ScenarioOutcome`` is a pure function of its configuration; :func:`plot` draws the
paper's figure from outcomes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from control.registry import ControllerTask, get_controller
from control.trajectory import DriveNeed, line_trajectory, plan_line
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters, load_robot, robot_to_dict
from lambda_exu.kinematics import carriages_for_tip, rigid_pose
from lambda_exu.plant import PlantOptions, SimulationError, shared_plant
from lambda_exu.result import SimulationResult
from studies import metrics
from studies.scenarios import register

__all__ = ["LineScenario", "LINE_SCENARIOS", "CONTROLLER_STYLES", "ScenarioOutcome", "line_task", "plan_task",
           "run_line", "describe_line", "line_slow", "line_fast", "plot_lines"]


@dataclass(frozen=True)
class LineScenario:
    """A rest-to-rest line of E.

    Attributes
    ----------
    name : str
    length : float
        Path length in m.
    duration : float
        Motion time in s.
    hold : float
        Hold time after the motion in s.
    direction_deg : float
        Direction of the line against +x in degrees.
    t_start : float
        Start of the motion in s; the robot is at rest before it, and the flexible controller uses the time to
        pre-actuate the link (the stable inverse of its non-minimum-phase tip output acts before the motion;
        :mod:`control.feedforward`). Default 0.1 s (≈ 9 time constants of the tip's zero dynamics); with 0 the
        feed-forward has to be faded in at the start, which swings the drives (docs/decisions/014-pre-actuation.md).
    time_scale : float or "auto"
        The motion time run is ``time_scale · duration`` (a number > 0; default 1). Every line is checked before
        the run against the flexible controller's drive-force need (:func:`control.trajectory.plan_line`: more
        than 80 % of a drive's limit is refused, naming the need and the shortest feasible duration);
        ``"auto"`` stretches a refused line to that shortest feasible duration instead (a feasible one is run
        as it is). The row reports ``duration_s`` and ``time_scale`` as run.
    """

    name: str
    length: float = 0.20
    duration: float = 2.0
    hold: float = 1.0
    direction_deg: float = -45.0
    t_start: float = 0.1
    time_scale: float | str = 1.0

    def __post_init__(self) -> None:
        for key in ("length", "duration"):
            if not getattr(self, key) > 0:
                raise ParameterError(f"scenario.{key}", getattr(self, key), "> 0")
        if not self.hold >= 0:
            raise ParameterError("scenario.hold", self.hold, ">= 0 s")
        if self.time_scale != "auto" and not (isinstance(self.time_scale, (int, float))
                                              and not isinstance(self.time_scale, bool)
                                              and math.isfinite(self.time_scale) and self.time_scale > 0):
            raise ParameterError("scenario.time_scale", self.time_scale, "a number > 0 or 'auto'")

    @property
    def planned_duration(self) -> float:
        """The motion time before the drive-need check: ``time_scale · duration`` ("auto": ``duration``), s."""
        return self.duration * (1.0 if self.time_scale == "auto" else float(self.time_scale))

    @property
    def t_end(self) -> float:
        return self.t_start + self.planned_duration + self.hold

    def endpoints(self, robot: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
        """Start and end of the line in m (start: the nominal pose's end-effector)."""
        E0 = rigid_pose(robot, *robot.s_nominal).E
        d = np.array([math.cos(math.radians(self.direction_deg)), math.sin(math.radians(self.direction_deg))])
        return E0, E0 + self.length * d


#: recorded series a study keeps so that a run can be animated later (lambda_exu.animation)
REPLAY_SERIES = ("coordinates", "s", "alpha")

#: line colour and the paper's short tag (r / f) of each controller in the figures
CONTROLLER_STYLES = {"rigid": ("tab:red", "r"), "flexible": ("tab:blue", "f")}

LINE_SCENARIOS = {
    "line-slow": LineScenario("line-slow", duration=2.0),
    "line-fast": LineScenario("line-fast", duration=0.4),
}


@dataclass
class ScenarioOutcome:
    """What one scenario run gives: metrics, the time series and what it was run with."""

    scenario: str
    controller: str
    metrics: dict[str, float]
    result: SimulationResult
    info: dict[str, Any] = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """Flat dictionary for a results table (scalars only)."""
        out = {"scenario": self.scenario, "controller": self.controller}
        out.update(self.metrics)
        out.update({k: v for k, v in self.info.items() if np.isscalar(v) or v is None})
        return out

    def study_row(self, info_keys: Sequence[str], series_keys: Sequence[str]) -> dict[str, Any]:
        """What a registered scenario function returns to the study runner: the metrics, the ``info_keys``
        and the time series ``series_keys`` (``"t"`` is the time axis).

        Raises
        ------
        SimulationError
            If the run failed (carrying the partial result), so the runner records it as failed.
        """
        if self.info["status"] != "ok":
            res = self.result
            raise SimulationError(self.info["status"], float(res.t[-1]) if res.t.size else 0.0,
                                  self.info["error"], res)
        row: dict[str, Any] = dict(self.metrics)
        row.update({k: self.info[k] for k in info_keys})
        for key in series_keys:
            row[key] = self.result.t if key == "t" else self.result[key]
        return row


def _model_robot(plant_robot: RobotParameters, controller_options: Mapping[str, Any]) -> RobotParameters:
    """The robot the controller's model is built from (:func:`controller_model` without its record)."""
    return controller_model(plant_robot, controller_options)[0]


def controller_model(plant_robot: RobotParameters,
                     controller_options: Mapping[str, Any]) -> tuple[RobotParameters, dict[str, Any]]:
    """The robot the controller's model is built from, and what the scenario's row records of it.

    * neither ``model_robot`` nor ``calibrate``: the plant's robot (the controller's model = the plant);
    * ``model_robot`` overrides: applied to the default robot, for model-error studies;
    * ``calibrate`` (true, or a table of :class:`control.calibration.ExperimentOptions` fields): the model is
      identified on this plant through its sensors (:func:`control.calibration.calibrate_cached`, cached on
      disk by the plant's hash), starting from the data sheet: the default robot with the ``model_robot``
      overrides, if any. One calibration per plant: the experiment's sensor noise is seeded with the
      experiment's ``seed`` (default 0), not with the run's. The record then holds ``calibrated_<value>`` and
      ``calibrated_<value>_std`` for ``EI``, ``end_effector_mass``, ``damping_beta``, ``first_mode_damping``, and
      ``calibration_residual`` (the gauges' residual rms over their signal's rms); a refused calibration raises its
      :class:`~control.calibration.CalibrationError` (the run fails, naming the cause).

    The sensors' data sheet (noise levels, gauge positions) is the plant's unless ``model_robot`` overrides
    ``sensors`` itself: a lab knows its sensors.
    """
    overrides = controller_options.get("model_robot")
    calibrate = controller_options.get("calibrate", False)
    if not isinstance(calibrate, (bool, Mapping)):
        raise ParameterError("controller.calibrate", calibrate,
                             "true, false or a table of the calibration experiment's options")
    plant_sensors = robot_to_dict(plant_robot)["sensors"]
    if not calibrate:
        if overrides is None:
            return plant_robot, {}
        overrides = dict(overrides)
        sensors = {**plant_sensors, **dict(overrides.get("sensors", {}))}
        return load_robot(None, {**overrides, "sensors": sensors}), {}
    from control.calibration import CalibrationError, calibrate_cached

    sheet = dict(overrides or {})
    sensors = {**plant_sensors, **dict(sheet.get("sensors", {}))}
    cal = calibrate_cached(*calibration_inputs(plant_robot, sheet, calibrate))
    if cal.status != "ok":
        raise CalibrationError(f"controller.calibrate: the calibration on this plant was refused: {cal.error}")
    record: dict[str, Any] = {}
    for key in ("EI", "end_effector_mass", "damping_beta", "first_mode_damping"):
        record[f"calibrated_{key}"] = cal.values[key]
        record[f"calibrated_{key}_std"] = cal.std[key]
    record["calibration_residual"] = cal.residual["gauges"]
    return load_robot(None, {**cal.model, "sensors": sensors}), record


def calibration_inputs(plant_robot: RobotParameters, sheet: Mapping[str, Any], calibrate: bool | Mapping[str, Any]):
    """``(plant, nominal, options)`` of the calibration :func:`controller_model` runs for ``controller.calibrate``.

    One calibration per plant, as a lab would do it: the experiment's sensor noise is seeded by the experiment's
    own ``seed`` (default 0), not by the run's, and the data sheet (``nominal``: the default robot with the
    ``sheet`` overrides and the plant's sensor data sheet) carries the same seed, so that every run on one plant,
    each with its own noise seed, finds the same cache entry (:func:`control.calibration.calibration_key`).
    """
    from control.calibration import ExperimentOptions

    try:
        options = ExperimentOptions(**dict(calibrate)) if isinstance(calibrate, Mapping) else ExperimentOptions()
    except TypeError as err:
        raise ParameterError("controller.calibrate", dict(calibrate),
                             f"a table of the calibration experiment's options ({err})") from None
    except ParameterError as err:
        raise ParameterError(f"controller.calibrate.{err.name}", err.value, err.limit) from None
    sensors = {**robot_to_dict(plant_robot)["sensors"], **dict(sheet.get("sensors", {})), "seed": options.seed}
    nominal = load_robot(None, {**sheet, "sensors": sensors})
    return plant_robot.replace(sensors={"seed": options.seed}), nominal, options


def plan_task(scenario: LineScenario, robot: RobotParameters,
              planning_robot: RobotParameters | None = None) -> tuple[LineScenario, ControllerTask, DriveNeed]:
    """The line as it will be run: the scenario with the duration run (``time_scale`` applied, ``"auto"``
    resolved to the shortest feasible duration when the line is refused), its task and its drive need.

    The drive need is the flexible controller's (:func:`control.trajectory.plan_line`), computed on
    ``planning_robot`` (the robot the controller knows; default ``robot``) for every controller, so that all
    controllers run the same task.

    Raises
    ------
    TrajectoryError
        The line is infeasible (workspace, rails, carriage speed) or, without ``"auto"``, needs more than 80 %
        of a drive's limit (the message names the limit, the need and the shortest feasible duration).
    """
    start, end = scenario.endpoints(robot)
    traj = line_trajectory(robot, start, end, scenario.planned_duration, t_start=scenario.t_start, check=False)
    traj, need = plan_line(planning_robot or robot, traj, stretch=scenario.time_scale == "auto")
    run_as = replace(scenario, duration=traj.duration, time_scale=1.0)
    return run_as, ControllerTask("line", start=start, trajectory=traj), need


def line_task(scenario: LineScenario, robot: RobotParameters,
              planning_robot: RobotParameters | None = None) -> ControllerTask:
    """What the line scenario gives the controller: ``kind="line"``, the start (E at the nominal pose) and the
    line's trajectory, checked (and with ``time_scale = "auto"`` stretched) by :func:`plan_task`."""
    return plan_task(scenario, robot, planning_robot)[1]


def effort_metrics(res, ctrl) -> dict[str, float]:
    """Control effort (:func:`studies.metrics.control_effort` of the applied drive forces, and the plant's
    ``saturated_samples``) and, for a controller that reports its estimates (``end_effector_estimates()``),
    ``tip_estimate_rms_m`` (:func:`studies.metrics.estimate_error` against the true E; NaN otherwise)."""
    out = metrics.control_effort(res["u_applied"] if res.t.size else np.zeros((0, 2)))
    out["saturated_samples"] = int(res.meta.get("saturated_samples", 0))
    estimates = getattr(ctrl, "end_effector_estimates", None)
    out["tip_estimate_rms_m"] = math.nan
    if callable(estimates) and res.t.size:
        t_est, E_est = estimates()
        out["tip_estimate_rms_m"] = metrics.estimate_error(res.t, res["E"], t_est, E_est)
    return out


def run_line(scenario: LineScenario, controller: str, robot: RobotParameters | None = None,
             controller_options: Mapping[str, Any] | None = None, plant_options: PlantOptions | None = None,
             raise_on_failure: bool = False) -> ScenarioOutcome:
    """Run one line scenario on the 11-DOF plant with the controller ``controller``.

    Parameters
    ----------
    scenario : LineScenario
    controller : str
        A controller reference (:func:`control.registry.get_controller`): ``"rigid"``, ``"flexible"``,
        ``"module:function"`` or ``"file.py:function"``. Its factory is given the robot of :func:`_model_robot`,
        the :func:`line_task`, ``robot.sample_time`` and ``controller_options``.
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
        ``metrics``: ``rms_m``, ``max_m``, ``osc_m``, ``nrmse`` (from ground truth E vs x_d) and
        :func:`effort_metrics`; ``result`` with ``x_desired`` added.
    """
    robot = robot or load_robot()
    controller_options = dict(controller_options or {})
    model_robot, model_record = controller_model(robot, controller_options)
    requested = scenario
    scenario, task, need = plan_task(scenario, robot, model_robot)
    traj = task.trajectory
    factory = get_controller(controller)
    ctrl = factory(model_robot, task, robot.sample_time, MappingProxyType(controller_options))
    s0 = carriages_for_tip(robot, task.start)
    plant = shared_plant(robot, s0=s0, options=plant_options)
    t0 = time.perf_counter()
    try:
        res = plant.simulate(ctrl, scenario.t_end, raise_on_failure=True)
    except SimulationError as err:
        if raise_on_failure or err.result is None:
            raise
        res = err.result
    wall = time.perf_counter() - t0
    x_d = np.array([traj.sample(t)[0] for t in res.t]) if res.t.size else np.zeros((0, 2))
    xd_dot = np.array([traj.sample(t)[1] for t in res.t]) if res.t.size else np.zeros((0, 2))
    res.data["x_desired"] = x_d
    res.data["x_desired_dot"] = xd_dot
    t_hold = scenario.t_start + scenario.duration
    m = {"rms": math.nan, "max": math.nan, "osc": math.nan, "nrmse": math.nan}
    if res.t.size:
        try:
            m = metrics.position_metrics(res.t, res["E"], x_d, t_hold, scenario.length)
        except ValueError:  # a run that failed before the hold: its error, not the metrics', is the news
            if res.meta["status"] == "ok":
                raise
    out = {"rms_m": m["rms"], "max_m": m["max"], "osc_m": m["osc"], "nrmse": m["nrmse"], **effort_metrics(res, ctrl),
           # the task as run (a stretched line: a longer duration) and its planned drive need
           "duration_s": traj.duration, "time_scale": traj.duration / requested.duration, **need.as_dict(),
           **model_record}
    info = {"status": res.meta["status"], "error": res.meta["error"], "wall_s": wall, "sim_s": scenario.t_end,
            "controller_s": res.meta.get("controller_s", math.nan),
            "controller_us_per_sample": res.meta.get("controller_us_per_sample", math.nan)}
    return ScenarioOutcome(scenario.name, controller, out, res, info)


def _scenario_from_config(name: str, options: Mapping[str, Any]) -> LineScenario:
    base = LINE_SCENARIOS[name]
    known = {"length", "duration", "hold", "direction_deg", "t_start", "time_scale"}
    unknown = set(options) - known
    if unknown:
        raise ParameterError(f"scenario.{sorted(unknown)[0]}", options[sorted(unknown)[0]],
                             f"a known option of {name} (one of {sorted(known)})")
    kw = {k: (v if k == "time_scale" and v == "auto" else _number(f"scenario.{k}", v)) for k, v in options.items()}
    return LineScenario(name, **{**{k: getattr(base, k) for k in known}, **kw})


def _number(name: str, value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "a number" + (" or 'auto'" if name.endswith("time_scale") else "")) from None


def _plant_options(plant: Mapping[str, Any]) -> PlantOptions | None:
    return PlantOptions(**dict(plant)) if plant else None


def _run_config(config) -> dict[str, Any]:
    scenario = _scenario_from_config(config.scenario, dict(config.scenario_options))
    robot = config.robot_parameters()
    if config.seed and robot.sensors.seed == 0:
        robot = robot.replace(sensors={"seed": int(config.seed)})
    outcome = run_line(scenario, config.controller, robot, dict(config.controller_options),
                       _plant_options(config.plant))
    return outcome.study_row(("status", "controller_s"), ("t", "E", "x_desired", "u_applied") + REPLAY_SERIES)


def plot_lines(outcomes: Sequence[ScenarioOutcome], title: str | None = None):
    """Paper Fig. 7: desired vs actual path and the tracking error over time, rigid (r) vs flexible (f).

    Returns a matplotlib Figure with two axes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(11, 4.2))
    drawn_desired = False
    for oc in outcomes:
        color, tag = CONTROLLER_STYLES.get(oc.controller, ("k", oc.controller))
        res = oc.result
        if not drawn_desired:
            ax_path.plot(res["x_desired"][:, 0], res["x_desired"][:, 1], "k--", lw=1.2, label="desired")
            drawn_desired = True
        ax_path.plot(res["E"][:, 0], res["E"][:, 1], color=color, lw=1.0, label=f"{oc.controller}")
        err = metrics.tracking_error(res["E"], res["x_desired"])
        m = oc.metrics
        ax_err.plot(res.t, err * 1e3, color=color, lw=1.0,
                    label=f"{tag}: rms {m['rms_m'] * 1e3:.2f} mm, max {m['max_m'] * 1e3:.2f} mm, "
                          f"osc {m['osc_m'] * 1e3:.2f} mm")
    ax_path.set_xlabel("x in m")
    ax_path.set_ylabel("y in m")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.legend(loc="best", fontsize=8)
    ax_path.set_title("end-effector path")
    ax_err.set_xlabel("t in s")
    ax_err.set_ylabel("tracking error ‖x − x_d‖ in mm")
    ax_err.legend(loc="best", fontsize=8)
    ax_err.set_title("tracking error")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def describe_line(config) -> dict[str, Any]:
    """The line scenario's parameters (``length``, ``duration``, ``hold``, ``direction_deg``, ``t_start``, ``t_end``)
    resolved from ``config``; raises :class:`~fem_data.errors.ParameterError` for an unknown or invalid option."""
    scenario = _scenario_from_config(config.scenario, dict(config.scenario_options))
    return {**{f.name: getattr(scenario, f.name) for f in fields(scenario)}, "t_end": scenario.t_end}


@register("line-slow", describe=describe_line, plot=plot_lines)
def line_slow(config) -> dict[str, Any]:
    """Registered scenario ``line-slow`` (paper Fig. 7a)."""
    return _run_config(config)


@register("line-fast", describe=describe_line, plot=plot_lines)
def line_fast(config) -> dict[str, Any]:
    """Registered scenario ``line-fast`` (paper Fig. 7b)."""
    return _run_config(config)
