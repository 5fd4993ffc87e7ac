"""The registered controllers ``"rigid"`` and ``"flexible"``: the paper's controllers on the rigid or the flexible
model, as factories of :mod:`control.registry`.

Line task: the position controller of eq. (10) (:class:`~control.position.PositionController`). Contact tasks
(known or unknown surface): the impedance part (eqs. 11-19) around it
(:class:`~control.impedance.ImpedanceController`).

Options (the run's ``controller_options``):

line
    any field of :class:`~control.position.PositionOptions` (``inverse``, ``output_weight``, ``feedforward``,
    ``feedforward_method``, ...) passes through; ``gains = "lqr"``: the LQR gains of
    :func:`~control.position.lqr_gains` at the line's start instead of the default gains (``"lqr-output"``: with
    the former ``cost="output"``; ``"pd"``: :meth:`~control.position.PositionGains.hand_tuned`, the paper's
    K_P, K_D without q_e feedback, the rigid model's default); ``estimator``: of
    :class:`~control.estimation.EstimatorOptions` (``kind = "kalman"`` for the Kalman filter).
known / unknown surface
    ``impedance``: overrides of :class:`~control.impedance.ImpedanceOptions` (nested ``known_gains``,
    ``unknown_gains``, ``velocity_gains``, ``jung`` tables allowed; ``settle`` defaults to the task's);
    ``position_gains``: ``"output"`` (default) or ``"default"`` (:func:`position_gains`); ``position_cost``: the
    four Bryson scales of the ``"output"`` design (default :data:`OUTPUT_COST`); ``estimator``: of
    :class:`~control.estimation.EstimatorOptions`; ``position``: of :class:`~control.position.PositionOptions`.
    ``position_gains = "pd"``: the hand-tuned PD of the paper's eq. (10), no q_e feedback (ablation).
    Flexible model, unknown surface: unless ``impedance.slide_shaper`` or ``slide_shaper_hz`` is given, the
    slide's ramps are ZV-shaped at :func:`slide_shaper_frequency` (decision 503; ablation key ``slide-shaper``);
    with ``impedance.slide_shaper_modes = 2`` a second ZV stage at the loop's second pole pair (decision 019).

both
    ``model_robot`` and ``calibrate`` (which the scenario applies to the robot it gives:
    :func:`studies.line.controller_model`) and ``estimator``.

known surface
    ``calibrate_wall``: the wall's friction identified by a probe pass first (read by the scenario:
    :func:`studies.contact.probe_wall`), then told to the controller as ``impedance.friction_estimate`` with
    ``impedance.known_tip_lever`` on.

Presets (:data:`DEPARTURES`, :func:`preset_options`): ``flexible-paper`` is the flexible controller as the
paper prints it, with only the changes it cannot run without (the stable sign of eq. 10, f̄ from eq. 4, the
rotation of eqs. 16/18, the incremental eq. 15, the slide integrated across the tool axis); ``flexible-printed``
is it with the printed sign of eq. (10) too (unstable); ``flexible-paper+<k>-<key>`` adds the first k
departures of :data:`DEPARTURES` in their order (k = 13 is ``flexible``), ``flexible-no-<key>`` is ``flexible``
without one; ``rigid-paper``, ``rigid-paper+<k>-<key>`` and ``rigid-no-<key>`` the same for the departures
that apply to the rigid model.
A user's options are merged over a preset's (theirs win). See studies/ablation.py for the measurements.

Any other key is refused (:func:`check_options`: a :class:`~fem_data.errors.ParameterError` naming
``controller.<key>``), not ignored: a misspelt option must not leave the default silently in place.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from control.registry import ControllerTask, register_controller
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters

__all__ = ["OUTPUT_COST", "rigid", "flexible", "paper_controller", "impedance_options", "position_gains",
           "contact_loop_bandwidth",
           "accepted_options", "check_options", "Departure", "DEPARTURES", "PRINTED_SIGN", "preset_options",
           "merge_options", "PRESETS"]

#: Bryson weights of the flexible position controller's LQR on the controlled output (0.5 mm, 30 mm/s on
#: x_μ and its rate; 10 mm, 30 mm/s on q_e and its rate): the design the contact scenarios were tuned with
#: (the position controller's former default has 1 mm; the stiffer loop halves the force error in the ramps)
OUTPUT_COST = (0.5e-3, 3e-2, 1e-2, 3e-2)


#: options of the paper's controllers for every task (model_robot, calibrate: read by the scenario)
_COMMON_OPTIONS = ("model_robot", "calibrate", "estimator")
#: options of the line task besides the fields of PositionOptions
_LINE_OPTIONS = ("gains",)
#: options of the contact tasks
_CONTACT_OPTIONS = ("impedance", "position_gains", "position_cost", "position")
#: options of the known-surface task only (calibrate_wall: read by the scenario, studies.contact.probe_wall)
_KNOWN_OPTIONS = ("calibrate_wall",)
#: the line task's ``gains`` choices
_GAIN_CHOICES = ("default", "lqr", "lqr-output", "pd")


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
    if task_kind in (None, "known-surface"):
        keys |= set(_KNOWN_OPTIONS)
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
    if gains is not None and gains not in _GAIN_CHOICES:
        raise ParameterError("controller.gains", gains, "one of " + ", ".join(repr(g) for g in _GAIN_CHOICES))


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
    from control.position import PositionController, PositionGains, PositionOptions, lqr_gains
    from lambda_exu.kinematics import carriages_for_tip

    names = {f.name for f in fields(PositionOptions)}
    opts = {k: v for k, v in options.items() if k in names}
    est = options.get("estimator")
    choice = options.get("gains")
    ctrl = PositionController(model, task.trajectory, options=PositionOptions(**opts) if opts else None,
                              gains=PositionGains.hand_tuned() if choice == "pd" else None,
                              sample_time=sample_time,
                              estimator_options=_options(EstimatorOptions, est, "estimator") if est else None)
    if choice in ("lqr", "lqr-output") and ctrl.gains is not None:
        q0 = ctrl.model.initial_state(carriages_for_tip(model.robot, task.trajectory.sample(0.0)[0]))
        ctrl.gains = lqr_gains(ctrl.model, q0, cost="tip" if choice == "lqr" else "output")
    return ctrl


def _options(cls, given: Mapping[str, Any], name: str, base=None):
    """``cls(**given)`` (or ``dataclasses.replace(base, **given)``) for the ``controller.<name>`` table; a key that
    is not a field of ``cls`` is a :class:`~fem_data.errors.ParameterError` naming ``controller.<name>.<key>`` and
    the accepted keys (not a ``TypeError``)."""
    if not isinstance(given, Mapping):
        raise ParameterError(f"controller.{name}", given, "a table")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(given) - names)
    if unknown:
        raise ParameterError(f"controller.{name}.{unknown[0]}", given[unknown[0]], f"one of {sorted(names)}")
    try:
        return replace(base, **dict(given)) if base is not None else cls(**dict(given))
    except ParameterError as err:  # a nested table's error (estimator.kalman.*) under the controller's name
        if err.name.startswith("controller."):
            raise
        raise ParameterError(f"controller.{err.name}", err.value, err.limit) from None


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
            given[key] = _options(cls, given[key], f"impedance.{key}")
    defaults = {} if settle is None else {"settle": settle}
    return ImpedanceOptions(**{**defaults, **given})


def contact_loop_bandwidth(model, scale: float) -> float:
    """The flexible position loop's rate bandwidth in contact, rad/s: the lines' ``2 ω₁``
    (:func:`control.position.loop_bandwidth`, decision 502) times ``√σ``, ``σ`` the force laws' factor
    (:func:`control.force_laws.force_loop_scale`): where the long link's second mode slows the force loop, the
    position loop under it slows by the geometric mean (docs/decisions/503-contact-gains-from-the-model.md)."""
    from control.position import loop_bandwidth

    if not 0.0 < scale <= 1.0:
        raise ParameterError("controller.impedance.gain_scale", scale, "in (0, 1]")
    return loop_bandwidth(model) * float(scale) ** 0.5


def position_gains(model, robot: RobotParameters, choice: str, cost=OUTPUT_COST, scale: float = 1.0):
    """Gains of eq. (10) inside the impedance controller.

    ``"output"`` (default): the LQR with ``cost`` (default :data:`OUTPUT_COST`, the Bryson scales
    ``e_p, e_v, q_p, q_v`` in m, m/s) on the flexible model at ``robot.s_nominal``, the input weight
    ``R = I / a_max²`` with ``a_max = e_v ω_c`` and ``ω_c`` = :func:`contact_loop_bandwidth` for the force
    laws' factor ``scale`` (the lines' rule of decision 502 with the contact's ``e_v``; nominal robot:
    ``a_max`` = 0.99 m/s², the former fixed 1 m/s²); rigid: the position controller's default; ``"default"``:
    the position controller's current default; ``"pd"``: the hand-tuned PD
    (:meth:`~control.position.PositionGains.hand_tuned`, no q_e feedback; the rigid model's default).
    """
    if choice not in ("output", "default", "pd"):
        raise ParameterError("controller.position_gains", choice, "'output', 'default' or 'pd'")
    if choice == "default" or not model.flexible:
        return None
    if choice == "pd":
        from control.position import PositionGains

        return PositionGains.hand_tuned()
    from control.position import DEFAULT_OUTPUT_WEIGHT, lqr_gains

    ep, ev, qp, qv = (float(v) for v in cost)
    Q = np.diag([1 / ep**2, 1 / ep**2, 1 / qp**2, 1 / ev**2, 1 / ev**2, 1 / qv**2])
    m = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT)
    a_max = ev * contact_loop_bandwidth(m, scale)
    return lqr_gains(m, m.initial_state(robot.s_nominal), Q=Q, R=np.eye(2) / a_max**2)


def slide_shaper_frequency(model, robot: RobotParameters, gains) -> float | None:
    """The natural frequency in Hz of the contact position loop's least damped closed-loop mode: the
    eigenvalues of ``A − B K`` of the linearized error dynamics (:func:`control.position.error_dynamics`) at
    ``robot.s_nominal``, where :func:`position_gains` designs ``K``, the complex pair of the smallest damping
    ratio (flexible model; the first mode under the loop, ζ ≈ 0.35 on the zoo's robots). The unknown surface's
    slide ramps are ZV-shaped against it (:class:`control.setpoints.SpeedProfile`, decision 503). None when the
    loop has no complex pole pair (nothing to shape against)."""
    freqs = slide_shaper_frequencies(model, robot, gains)
    return freqs[0] if freqs else None


def slide_shaper_frequencies(model, robot: RobotParameters, gains) -> list[float]:
    """The natural frequencies in Hz of all complex pole pairs of the contact position loop (as
    :func:`slide_shaper_frequency`), least damped first (nominal robot: 3.62 Hz at ζ 0.37, 7.08 Hz at ζ 0.80)."""
    from control.position import DEFAULT_OUTPUT_WEIGHT, error_dynamics

    m = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT)
    A, B = error_dynamics(m, m.initial_state(robot.s_nominal))
    poles = np.linalg.eigvals(A - B @ gains.K)
    pairs = sorted((p for p in poles if p.imag > 1e-9 * abs(p)), key=lambda p: -p.real / abs(p))
    return [float(abs(p) / (2.0 * np.pi)) for p in pairs]


def _impedance_controller(model, robot: RobotParameters, task: ControllerTask, sample_time: float,
                          options: Mapping[str, Any]):
    from control.estimation import EstimatorOptions
    from control.force_laws import force_loop_scale
    from control.impedance import CONTACT_ESTIMATOR, ImpedanceController
    from control.position import PositionOptions

    imp = impedance_options(task.settle, options)
    if task.approach_speed is not None:  # a stretched task's approach (studies.contact: scenario.time_scale)
        imp = replace(imp, approach_speed=float(task.approach_speed),
                      approach_ramp=float(task.approach_ramp if task.approach_ramp is not None else imp.approach_ramp))
    est = options.get("estimator")
    # given fields over the contact default
    est = _options(EstimatorOptions, est, "estimator", base=CONTACT_ESTIMATOR) if est else None
    pos = options.get("position")
    pos = _options(PositionOptions, pos, "position") if pos else None
    scale = force_loop_scale(robot, sample_time) if imp.gain_scale is None else float(imp.gain_scale)
    gains = position_gains(model, robot, options.get("position_gains", "output"),
                           options.get("position_cost", OUTPUT_COST), scale)
    given = options.get("impedance") or {}
    if (task.kind == "unknown-surface" and model.flexible and gains is not None and "slide_shaper" not in given
            and "slide_shaper_hz" not in given):
        # the slide's ramps shaped against the contact loop's least damped mode (decision 503)
        freqs = slide_shaper_frequencies(model, robot, gains)
        f_s = freqs[0] if freqs else None
        if f_s is not None and 0.5 / f_s < task.slide_ramp:  # a ZV span shorter than the ramp (SpeedProfile)
            imp = replace(imp, slide_shaper="zv", slide_shaper_hz=f_s)
            if imp.slide_shaper_modes == 2 and len(freqs) > 1 and 0.5 / f_s + 0.5 / freqs[1] < task.slide_ramp:
                # a second ZV stage against the loop's second pair (decision 019, fifth session; off by default)
                imp = replace(imp, slide_shaper_hz2=freqs[1])
    common = {"force_law": task.force_law or "paper", "options": imp, "start": task.start,
              "sample_time": sample_time, "estimator_options": est, "position_gains": gains,
              "position_options": pos}
    if task.kind == "known-surface":
        return ImpedanceController(model, task.f_d, known_path=task.known_path, **common)
    return ImpedanceController(model, task.f_d, v_d=task.v_d, slide_length=task.slide_length,
                               slide_ramp=task.slide_ramp, slide_direction=task.slide_direction, **common)


# ---------------------------------------------------------------------------------------------------------------
# presets: the paper's controller as printed, and our departures from it one at a time (studies/ablation.py)
# ---------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Departure:
    """One of our departures from the paper's controller as printed, as the options that switch it off.

    Attributes
    ----------
    key : str
        Short name (``"dynamic-inverse"``), used in the preset names.
    title : str
        What the departure is, in words.
    decision : str
        The decision record(s) under docs/decisions/ with its reasons.
    line, contact : mapping
        The ``controller_options`` that give the paper's choice instead, for the line task and for the contact
        tasks (empty: the departure does not exist for that task, or the default already is the paper's).
    rigid : bool
        Whether it applies to the rigid-model controller too.
    """

    key: str
    title: str
    decision: str
    line: Mapping[str, Any]
    contact: Mapping[str, Any]
    rigid: bool = False


#: our departures, in the order the ablation adds them to the paper's controller as printed (flexible-paper);
#: with all of them the options are empty: the default flexible controller. Where two switch the same option,
#: the earlier one's paper value holds while it is off (without q_e feedback there is no LQR cost to choose)
DEPARTURES: tuple[Departure, ...] = (
    Departure("mu", "controlled output x_μ at μ = 0.7 instead of the tip E (μ = 1)", "001",
              {"output_weight": 1.0}, {"position": {"output_weight": 1.0}}),
    Departure("lqr", "LQR gains with state feedback K_E of q_e, q̇_e instead of the PD K_P, K_D of eq. (10)", "004",
              {"gains": "pd"}, {"position_gains": "pd"}),
    Departure("dynamic-inverse", "dynamic left inverse of B̄ instead of the Moore-Penrose inverse", "010",
              {"inverse": "moore-penrose"}, {"position": {"inverse": "moore-penrose"}}),
    Departure("accel-ff", "ẍ_d feed-forward in eq. (10) (the printed law has K_P e + K_D ė only)", "—",
              {"feedforward": False}, {"position": {"feedforward": False}}, rigid=True),
    Departure("observer", "model-based q̇_e (rate observer) instead of differentiating the gauges' q_e", "003",
              {"estimator": {"kind": "gauge", "rate": "differentiator"}}, {"estimator": {"rate": "differentiator"}}),
    Departure("kalman", "Kalman filter instead of the gauges' least squares and the observer (line)", "015",
              {"estimator": {"kind": "gauge"}}, {}),
    Departure("disturbance-comp", "the estimated q_e disturbance compensated in f̄ (line)", "005",
              {"disturbance_compensation": False}, {}),
    Departure("tip-cost", "the tip error in the LQR cost instead of the controlled output's (line)", "004",
              {"gains": "lqr-output"}, {}),
    Departure("elastic-ff", "dynamic elastic feed-forward by stable inversion, with pre-actuation (line)", "002, 014",
              {"elastic_feedforward": False}, {}),
    Departure("contact-comp", "the estimated contact force in the model of eq. (6) (contact)", "006",
              {}, {"impedance": {"compensate_contact_force": False}}, rigid=True),
    Departure("contact-onset", "the unknown surface's press and slide timed from the contact's estimated onset "
              "instead of its declaration (contact)", "016", {}, {"impedance": {"contact_onset": False}}, rigid=True),
    Departure("contact-effort", "ramped force reference, Kalman filter of the tool force, 8 Hz observer with "
              "filtered q_e and velocities, the known path's error integrated (contact)", "017", {},
              {"impedance": {"contact_ramp": 0.0, "press_ramp": 0.0, "force_estimator": "lowpass",
                             "tangent_integral": 0.0},
               "estimator": {"observer_hz": 20.0, "filter_qe": False, "velocity_filter_hz": 0.0}}, rigid=True),
    Departure("slide-shaper", "the unknown surface's slide ramps ZV-shaped against the contact position loop's "
              "least damped closed-loop mode (contact)", "503", {}, {"impedance": {"slide_shaper": "none"}}),
    Departure("slide-gain", "the unknown surface's eq. (17) gain rescaled from the guessed wall to the one estimated "
              "while sliding, (n̂·d / c)² (contact)", "019", {}, {"impedance": {"slide_gain_rescale": False}},
              rigid=True),
)

#: the printed sign of eq. (10) (unstable; the one change the paper's controller cannot run without)
PRINTED_SIGN: Mapping[str, Mapping[str, Any]] = {"line": {"sign": "paper"}, "contact": {"position": {"sign": "paper"}}}


def merge_options(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged on top (nested tables merged key by key, ``over`` wins)."""
    out = {k: (merge_options({}, v) if isinstance(v, Mapping) else v) for k, v in (base or {}).items()}
    for key, value in (over or {}).items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_options(out[key], value)
        else:
            out[key] = merge_options({}, value) if isinstance(value, Mapping) else value
    return out


def preset_options(task_kind: str, off: tuple[str, ...] | list[str], model_kind: str = "flexible",
                   printed_sign: bool = False) -> dict[str, Any]:
    """The ``controller_options`` of the default controller with the departures named in ``off`` switched off
    (the paper's choice), for a task of ``task_kind``; for the rigid model only the departures that apply to it.

    Raises
    ------
    ParameterError
        For a key not in :data:`DEPARTURES`.
    """
    keys = {d.key for d in DEPARTURES}
    for key in off:
        if key not in keys:
            raise ParameterError("departure", key, f"one of {', '.join(d.key for d in DEPARTURES)}")
    part = "line" if task_kind == "line" else "contact"
    options: dict[str, Any] = {}
    for dep in reversed(DEPARTURES):  # earlier departures merged last: their paper values hold
        if dep.key in off and (model_kind == "flexible" or dep.rigid):
            options = merge_options(options, getattr(dep, part))
    if printed_sign:
        options = merge_options(options, PRINTED_SIGN[part])
    return options


def _preset(model_kind: str, off: tuple[str, ...], printed_sign: bool = False):
    def make(robot: RobotParameters, task: ControllerTask, sample_time: float, options: Mapping[str, Any]):
        opts = merge_options(preset_options(task.kind, off, model_kind, printed_sign), options or {})
        return paper_controller(robot, model_kind, task, sample_time, opts)

    return make


def _register_presets() -> dict[str, tuple[str, tuple[str, ...], bool]]:
    """Register the presets (module docstring); returns name -> (model kind, departures off, printed sign)."""
    every = tuple(d.key for d in DEPARTURES)
    presets: dict[str, tuple[str, tuple[str, ...], bool]] = {
        "flexible-paper": ("flexible", every, False),
        "flexible-printed": ("flexible", every, True),
        "rigid-paper": ("rigid", tuple(d.key for d in DEPARTURES if d.rigid), False),
    }
    for k in range(1, len(DEPARTURES)):
        presets[f"flexible-paper+{k}-{DEPARTURES[k - 1].key}"] = ("flexible", every[k:], False)
    rigid_keys = tuple(d.key for d in DEPARTURES if d.rigid)
    for k in range(1, len(rigid_keys)):
        presets[f"rigid-paper+{k}-{rigid_keys[k - 1]}"] = ("rigid", rigid_keys[k:], False)
    for dep in DEPARTURES:
        presets[f"flexible-no-{dep.key}"] = ("flexible", (dep.key,), False)
        if dep.rigid:
            presets[f"rigid-no-{dep.key}"] = ("rigid", (dep.key,), False)
    for name, (kind, off, sign) in presets.items():
        factory = _preset(kind, off, sign)
        factory.__name__ = factory.__qualname__ = "preset_" + name.replace("-", "_").replace("+", "_")
        factory.__doc__ = (f"The {kind} controller with {'no departure' if not off else ', '.join(off)} of "
                           f"DEPARTURES switched off{' and the printed sign' if sign else ''}.")
        register_controller(name)(factory)
    return presets


#: the registered presets: name -> (model kind, the departures switched off, printed sign of eq. 10)
PRESETS = _register_presets()
