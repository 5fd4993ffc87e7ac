"""The registered controllers ``"rigid"`` and ``"flexible"``: the paper's controllers on the rigid or the flexible
model, as factories of :mod:`control.registry`.

Line task: the position controller of eq. (10) (:class:`~control.position.PositionController`). Contact tasks
(known or unknown surface): the impedance part (eqs. 11-19) around it
(:class:`~control.impedance.ImpedanceController`).

Options (the run's ``controller_options``):

line
    any field of :class:`~control.position.PositionOptions` (``inverse``, ``output_weight``, ``feedforward``,
    ``feedforward_method``, ...) passes through; ``gains = "lqr"``: the LQR gains of
    :func:`~control.position.lqr_gains` at the line's start instead of the default gains; ``estimator``: of
    :class:`~control.estimation.EstimatorOptions` (``kind = "kalman"`` for the Kalman filter).
known / unknown surface
    ``impedance``: overrides of :class:`~control.impedance.ImpedanceOptions` (nested ``known_gains``,
    ``unknown_gains``, ``velocity_gains``, ``jung`` tables allowed; ``settle`` defaults to the task's);
    ``position_gains``: ``"output"`` (default) or ``"default"`` (:func:`position_gains`); ``position_cost``: the
    four Bryson scales of the ``"output"`` design (default :data:`OUTPUT_COST`); ``estimator``: of
    :class:`~control.estimation.EstimatorOptions`; ``position``: of :class:`~control.position.PositionOptions`.

both
    ``model_robot`` (which the scenario applies to the robot it gives) and ``estimator``.

Any other key is refused (:func:`check_options`: a :class:`~fem_data.errors.ParameterError` naming
``controller.<key>``), not ignored: a misspelt option must not leave the default silently in place.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

import numpy as np

from control.registry import ControllerTask, register_controller
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters

__all__ = ["OUTPUT_COST", "rigid", "flexible", "paper_controller", "impedance_options", "position_gains",
           "accepted_options", "check_options"]

#: Bryson weights of the flexible position controller's LQR on the controlled output (0.5 mm, 30 mm/s on
#: x_μ and its rate; 10 mm, 30 mm/s on q_e and its rate): the design the contact scenarios were tuned with
#: (the position controller's former default has 1 mm; the stiffer loop halves the force error in the ramps)
OUTPUT_COST = (0.5e-3, 3e-2, 1e-2, 3e-2)


#: options of the paper's controllers for every task (model_robot: read by the scenario)
_COMMON_OPTIONS = ("model_robot", "estimator")
#: options of the line task besides the fields of PositionOptions
_LINE_OPTIONS = ("gains",)
#: options of the contact tasks
_CONTACT_OPTIONS = ("impedance", "position_gains", "position_cost", "position")


def accepted_options(task_kind: str | None = None) -> list[str]:
    """The ``controller_options`` keys the paper's controllers read for a task of ``task_kind`` (``"line"``,
    ``"known-surface"``, ``"unknown-surface"``; None: for any task), sorted."""
    from control.position import PositionOptions

    line = {*_LINE_OPTIONS, *(f.name for f in fields(PositionOptions))}
    keys = set(_COMMON_OPTIONS)
    if task_kind in (None, "line"):
        keys |= line
    if task_kind != "line":
        keys |= set(_CONTACT_OPTIONS)
    return sorted(keys)


def check_options(options: Mapping[str, Any], task_kind: str | None = None, controller: str = "paper") -> None:
    """Refuse a ``controller_options`` key the paper's controllers do not read for ``task_kind`` (None: for any
    task), and ``gains`` other than ``"default"``/``"lqr"``.

    Raises
    ------
    ParameterError
        Naming ``controller.<key>``, its value and the accepted keys.
    """
    accepted = accepted_options(task_kind)
    for key in sorted(options or {}):
        if key not in accepted:
            task = f" for a {task_kind} task" if task_kind else ""
            raise ParameterError(f"controller.{key}", options[key],
                                 f"an option of the {controller} controller{task} (one of {', '.join(accepted)})")
    gains = (options or {}).get("gains")
    if gains is not None and gains not in ("default", "lqr"):
        raise ParameterError("controller.gains", gains, "'default' or 'lqr'")


@register_controller("rigid")
def rigid(robot: RobotParameters, task: ControllerTask, sample_time: float, options: Mapping[str, Any]):
    """The paper's controller on the rigid model (eqs. 1-5): see :func:`paper_controller`."""
    return paper_controller(robot, "rigid", task, sample_time, options)


@register_controller("flexible")
def flexible(robot: RobotParameters, task: ControllerTask, sample_time: float, options: Mapping[str, Any]):
    """The paper's controller on the flexible model (eqs. 6-9): see :func:`paper_controller`."""
    return paper_controller(robot, "flexible", task, sample_time, options)


def paper_controller(robot: RobotParameters, model_kind: str, task: ControllerTask, sample_time: float,
                     options: Mapping[str, Any]):
    """The position controller (line) or the impedance controller (contact tasks) on the ``model_kind``
    (``"rigid"`` | ``"flexible"``) model of ``robot``; options as in the module docstring."""
    from control.models import controller_model

    if model_kind not in ("rigid", "flexible"):
        raise ParameterError("controller", model_kind, "'rigid' or 'flexible'")
    task.require("line", "known-surface", "unknown-surface", controller=f"the {model_kind} controller")
    options = dict(options or {})
    check_options(options, task.kind, model_kind)
    model = controller_model(robot, model_kind)
    if task.kind == "line":
        return _position_controller(model, task, sample_time, options)
    return _impedance_controller(model, robot, task, sample_time, options)


def _position_controller(model, task: ControllerTask, sample_time: float, options: Mapping[str, Any]):
    from control.estimation import EstimatorOptions
    from control.position import PositionController, PositionOptions, lqr_gains
    from lambda_exu.kinematics import carriages_for_tip

    names = {f.name for f in fields(PositionOptions)}
    opts = {k: v for k, v in options.items() if k in names}
    est = options.get("estimator")
    ctrl = PositionController(model, task.trajectory, options=PositionOptions(**opts) if opts else None,
                              sample_time=sample_time, estimator_options=EstimatorOptions(**dict(est)) if est else None)
    if options.get("gains") == "lqr" and ctrl.gains is not None:
        q0 = ctrl.model.initial_state(carriages_for_tip(model.robot, task.trajectory.sample(0.0)[0]))
        ctrl.gains = lqr_gains(ctrl.model, q0)
    return ctrl


def impedance_options(settle: float | None, controller_options: Mapping[str, Any]):
    """:class:`~control.impedance.ImpedanceOptions` from ``controller_options["impedance"]`` (``settle``: the
    default press time in s, None: the options' default); an unknown key is a
    :class:`~fem_data.errors.ParameterError`."""
    from control.force_laws import ForceGainSchedule, JungParameters, VelocityGainSchedule
    from control.impedance import ImpedanceOptions

    names = {f.name for f in fields(ImpedanceOptions)}
    given = dict(controller_options.get("impedance", {}))
    unknown = set(given) - names
    if unknown:
        key = sorted(unknown)[0]
        raise ParameterError(f"controller.impedance.{key}", given[key], f"one of {sorted(names)}")
    nested = {"known_gains": ForceGainSchedule, "unknown_gains": ForceGainSchedule,
              "velocity_gains": VelocityGainSchedule, "jung": JungParameters}
    for key, cls in nested.items():
        if isinstance(given.get(key), Mapping):
            given[key] = cls(**given[key])
    defaults = {} if settle is None else {"settle": settle}
    return ImpedanceOptions(**{**defaults, **given})


def position_gains(model, robot: RobotParameters, choice: str, cost=OUTPUT_COST):
    """Gains of eq. (10) inside the impedance controller.

    ``"output"`` (default): the LQR with ``cost`` (default :data:`OUTPUT_COST`, the Bryson scales
    ``e_p, e_v, q_p, q_v`` in m, m/s) on the flexible model at ``robot.s_nominal`` (rigid: the position
    controller's default); ``"default"``: the position controller's current default.
    """
    if choice == "default" or not model.flexible:
        return None
    if choice != "output":
        raise ParameterError("controller.position_gains", choice, "'output' or 'default'")
    from control.position import DEFAULT_OUTPUT_WEIGHT, lqr_gains

    ep, ev, qp, qv = (float(v) for v in cost)
    Q = np.diag([1 / ep**2, 1 / ep**2, 1 / qp**2, 1 / ev**2, 1 / ev**2, 1 / qv**2])
    m = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT)
    return lqr_gains(m, m.initial_state(robot.s_nominal), Q=Q)


def _impedance_controller(model, robot: RobotParameters, task: ControllerTask, sample_time: float,
                          options: Mapping[str, Any]):
    from dataclasses import replace

    from control.impedance import CONTACT_ESTIMATOR, ImpedanceController
    from control.position import PositionOptions

    imp = impedance_options(task.settle, options)
    est = options.get("estimator")
    est = replace(CONTACT_ESTIMATOR, **dict(est)) if est else None  # given fields over the contact default
    pos = options.get("position")
    pos = PositionOptions(**dict(pos)) if pos else None
    gains = position_gains(model, robot, options.get("position_gains", "output"),
                           options.get("position_cost", OUTPUT_COST))
    common = {"force_law": task.force_law or "paper", "options": imp, "start": task.start,
              "sample_time": sample_time, "estimator_options": est, "position_gains": gains,
              "position_options": pos}
    if task.kind == "known-surface":
        return ImpedanceController(model, task.f_d, known_path=task.known_path, **common)
    return ImpedanceController(model, task.f_d, v_d=task.v_d, slide_length=task.slide_length,
                               slide_ramp=task.slide_ramp, slide_direction=task.slide_direction, **common)
