"""Workspace position controller of the λ-robot, eq. (10): feedback linearization with a left inverse of B̄.

The controller imposes a desired end-effector acceleration through the rigid or the flexible controller model
(:mod:`control.models`), from sensor readings only, to follow a rest-to-rest line (:mod:`control.trajectory`).

Provides :class:`PositionController` (a :class:`lambda_exu.sensors.Controller`), its :class:`PositionGains` and
:class:`PositionOptions`, the gain design (:func:`lqr_gains`, :func:`default_gains`, :func:`error_dynamics`,
:func:`tip_output_map`), :data:`DEFAULT_OUTPUT_WEIGHT`, and :func:`line_position_controller` and
:func:`rest_state`. The law itself is :class:`control.laws.PositionLaw`.

Derivation
----------
Eq. (9) gives the end-effector acceleration ``ẍ = J M̄⁻¹ (f̄ + B̄ u) + J̇ q̇_i``. A desired acceleration
``v`` is imposed by the input solving ``J M̄⁻¹ B̄ u = v − J̇ q̇_i − J M̄⁻¹ f̄``. With the stable choice

    v = ẍ_d − K_D ė − K_P e,         e = x − x_d,  ė = ẋ − ẋ_d,

the error obeys ``ë + K_D ė + K_P e = 0`` (exponentially stable for positive definite K_P, K_D).

**Sign decision.** The paper prints ``u = −B̄⁻¹ (f̄ + M̄ J⁻¹ (J̇ q̇_i − K_P e − K_D ė))``. For the rigid model
(B̄, J square) it yields ``ẍ = K_P e + K_D ė``, i.e. ``ë − K_D ė − K_P e = −ẍ_d``, which has a root with
positive real part for any positive gains: positive feedback. We implement
``u = B̄⁻¹ (M̄ J⁻¹ (v − J̇ q̇_i) − f̄)`` with the ``v`` above (``ẍ_d`` as feedforward); the literal printed law
is available as ``PositionOptions(sign="paper")`` only to demonstrate (and test) its instability.

Rigid model (q_i = [s1, s2])
    ``J`` (2×2) and ``B̄`` (2×2) are invertible away from singular poses: ``u = B̄⁻¹ (M̄ J⁻¹ (v − J̇q̇_i) − f̄)``.

Flexible model (q_i = [s1, s2, q_e])
    ``B̄ = J_cᵀ B`` is 3×2 (its q_e row is zero, since the drives act on s only and ``J_c = [I; ·]``) and
    ``J`` is 2×3 (x depends on q_e through the mode's deflection at E). Two inputs can impose two of the
    three accelerations. Writing eq. (10) as ``u = B̄⁺ (M̄ q̈_i* − f̄)`` with any ``q̈_i*`` satisfying
    ``J q̈_i* = v − J̇ q̇_i``, the left inverse matters:

    * ``inverse="dynamic"`` (default): ``B̄⁺ = (J M̄⁻¹ B̄)⁻¹ J M̄⁻¹``, a left inverse (``B̄⁺ B̄ = I``) that makes
      ``ẍ = v`` exactly, independent of which ``q̈_i*`` is chosen: input-output linearization of x, with the
      elastic coordinate left as internal dynamics. For the tip E these zero dynamics are unstable
      (non-minimum phase: a real pair ≈ ±87 rad/s at the nominal pose), so the flexible controller adds
      state feedback of the elastic coordinate, ``v = ẍ_d − K_P e − K_D ė − K_E [q_e; q̇_e]``, designed by LQR on
      the linearized error dynamics including the q_e oscillator (:func:`lqr_gains`).
    * ``inverse="moore-penrose"`` (the paper, literally): ``B̄⁺ = (B̄ᵀB̄)⁻¹B̄ᵀ`` and ``q̈_i* = J⁺ (v − J̇ q̇_i)``
      (minimum-norm). Since ``B̄ = [I₂; 0]`` it just drops the q_e row: the s-rows of eq. (5) get
      ``M̄_ss q̈_s + M̄_se q̈_e = M̄_ss q̈_s* + M̄_se q̈_e*`` while q̈_e follows its own row, so ẍ ≠ v in general
      (the error depends on the elastic motion). Kept for comparison
      (see docs/decisions/010-dynamic-left-inverse.md).

For the rigid model both inverses coincide.

Output redefinition (the paper controls E). With the tip itself (μ = 1) the fast unstable zero dynamics put a
closed-loop pole near −1000 rad/s, faster than the 1 ms sampling allows, so the flexible controller controls
``x_μ = A + R(α1) [L + μ u_xE q_e, μ u_yE q_e]`` (:meth:`ControllerModel.with_output_weight`) with
μ = ``DEFAULT_OUTPUT_WEIGHT`` = 0.7, whose zero dynamics are a stable, lightly damped oscillation (≈ 5 Hz) that
the K_E feedback damps (see docs/decisions/001-output-redefinition.md). The tip deviates from x_μ by
``(1 − μ)`` times the elastic deflection; the elastic feed-forward (:mod:`control.feedforward`, option
``elastic_feedforward``, default on) supplies ``q_e,d(t)`` and the shifted target
``x_μ,d = x_d − (1 − μ) Δ(q_e,d)``, and the feedback acts on ``q_e − q_e,d``, so that the tip follows x_d while
the link deflects as the motion requires. ``q_e,d`` is by default the stable inversion of the *tip* output on
the model (``feedforward_method="dynamic"``): the tip's unstable zero dynamics are solved as a boundary-value
problem along the whole trajectory in advance, which is possible off-line although not by feedback; the
feedback itself only sees the (stable) μ-output (see docs/decisions/002-dynamic-elastic-feedforward.md).

Rate estimate. The K_E feedback needs ``q̇_e``; the law reports the model's ``q̈_e`` under the input it just
computed (row 3 of eq. 6, with the input clipped to the drive limits as the plant does) to the estimator, whose
default model-based observer (:class:`control.estimation.ModalRateObserver`) predicts with it. See
docs/decisions/003-rate-observer.md for the measurements and docs/decisions/011-line-fast-residual-error.md for
what limits the remaining line-fast error: the bent link's second-order geometry, which ``PositionOptions(geometry=
"foreshortening")`` adds to the feed-forward and the tip estimate (:mod:`control.geometry`,
docs/decisions/504-line-residual-any-robot.md).

Disturbance compensation (``disturbance_compensation``, default on). The observer's third state ``d`` is the
error of the model's ``q̈_e``; read as a generalized force in the q_e row (what an error in the link's stiffness,
damping or mass distribution mostly is), it is ``δf_e = d / [M̄⁻¹]_ee`` and is added to ``f̄_e`` in the law, so
that the dynamic inverse imposes ``ẍ_μ = v`` on the plant as observed rather than on the model. The
acceleration reported to the observer stays the model's own (the observer adds ``d`` itself). The impedance part
reaches the same law through :meth:`control.laws.PositionLaw.input_for`; set the option off there if the contact
force, which the observer also sees as a disturbance, should not be compensated. See
docs/decisions/005-disturbance-compensation.md.

Gains: :meth:`PositionGains.hand_tuned` (a critically damped pair per axis, ``K_P = ω² I``,
``K_D = 2ζω I``) or :func:`lqr_gains` (``scipy.linalg.solve_continuous_are``). The flexible model's default
is LQR with the *tip* error in the cost (``cost="tip"``), since the benchmarks measure the tip and ``x_μ`` is
only a means to a stable loop: it weights ``e_tip = e_μ + (1 − μ) R(α1) u_E (q_e − q_e,d)`` (1.5 mm, 10 mm/s)
and only lightly ``q_e`` itself (100 mm, 30 mm/s). See docs/decisions/004-lqr-tip-cost.md. The input weight
is the robot's own: ``R = I / a_max²`` with ``a_max = e_v ω_c`` and the rate-loop bandwidth ``ω_c`` =
:data:`BANDWIDTH_PER_MODE` (2) times the first elastic mode of the robot at hand (:func:`loop_bandwidth`), so the
loop stays far below the link's second mode on any robot (docs/decisions/502-gains-from-the-model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from control.estimation import Estimator, EstimatorOptions, make_estimator
from control.feedforward import ElasticFeedforward
from control.geometry import GEOMETRIES, foreshortening, tip_correction
from control.laws import PositionLaw
from control.models import ControllerModel, controller_model
from control.setpoints import LineSetpoints, Setpoint
from control.state import ControllerState
from control.trajectory import LineTrajectory
from fem_data.errors import ParameterError
from lambda_exu.kinematics import carriages_for_tip
from lambda_exu.sensors import SensorReading

__all__ = [
    "PositionGains",
    "PositionOptions",
    "PositionController",
    "error_dynamics",
    "lqr_gains",
    "tip_output_map",
    "default_gains",
    "DEFAULT_OUTPUT_WEIGHT",
    "BANDWIDTH_PER_MODE",
    "loop_bandwidth",
    "line_position_controller",
    "rest_state",
]

#: the flexible position loop's rate bandwidth over the robot's first elastic mode (:func:`loop_bandwidth`,
#: docs/decisions/502-gains-from-the-model.md)
BANDWIDTH_PER_MODE = 2.0

#: default output weight μ of the flexible controller (module docstring; docs/decisions/001-output-redefinition.md)
DEFAULT_OUTPUT_WEIGHT = 0.7


def _mat2(value: object, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape == ():
        a = a * np.eye(2)
    elif a.shape == (2,):
        a = np.diag(a)
    if a.shape != (2, 2) or not np.all(np.isfinite(a)):
        raise ParameterError(name, value, "a scalar, a 2-vector (diagonal) or a 2x2 matrix of finite numbers")
    return a


@dataclass(frozen=True, eq=False)
class PositionGains:
    """Feedback gains of the position controller.

    Attributes
    ----------
    K_P : ndarray, shape (2, 2)
        Position gain in 1/s².
    K_D : ndarray, shape (2, 2)
        Velocity gain in 1/s.
    K_E : ndarray, shape (2, 2)
        Elastic-coordinate gains (flexible model only): columns for ``q_e`` (1/s²) and ``q̇_e`` (1/s), acting
        on ``[q_e − q_e,d, q̇_e − q̇_e,d]`` (``q_e,d`` from the elastic feed-forward, else 0); zeros for the
        rigid model.
    """

    K_P: np.ndarray
    K_D: np.ndarray
    K_E: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_P", _mat2(self.K_P, "gains.K_P"))
        object.__setattr__(self, "K_D", _mat2(self.K_D, "gains.K_D"))
        K_E = np.asarray(self.K_E, dtype=float)
        if K_E.shape != (2, 2) or not np.all(np.isfinite(K_E)):
            raise ParameterError("gains.K_E", self.K_E, "a 2x2 matrix (columns for q_e and q_e_dot)")
        object.__setattr__(self, "K_E", K_E)

    @classmethod
    def hand_tuned(cls, bandwidth_hz: float = 5.0, zeta: float = 1.0,
                   K_E: np.ndarray | None = None) -> PositionGains:
        """``K_P = ω² I``, ``K_D = 2ζω I`` with ``ω = 2π·bandwidth_hz``; ``K_E`` as given (zeros)."""
        if not bandwidth_hz > 0:
            raise ParameterError("gains.bandwidth_hz", bandwidth_hz, "> 0 Hz")
        if not zeta > 0:
            raise ParameterError("gains.zeta", zeta, "> 0")
        w = 2.0 * math.pi * bandwidth_hz
        return cls(K_P=w * w * np.eye(2), K_D=2.0 * zeta * w * np.eye(2),
                   K_E=np.zeros((2, 2)) if K_E is None else K_E)

    @property
    def K(self) -> np.ndarray:
        """The state-feedback matrix on ``[e, q_e, ė, q̇_e]`` (2×6) or ``[e, ė]`` (2×4 when K_E is zero)."""
        return np.hstack([self.K_P, self.K_E[:, :1], self.K_D, self.K_E[:, 1:]])


@dataclass(frozen=True)
class PositionOptions:
    """Options of :class:`PositionController`.

    Attributes
    ----------
    sign : {"stable", "paper"}
        ``"stable"``: ``v = ẍ_d − K_D ė − K_P e`` (default); ``"paper"``: the printed eq. (10),
        ``v = K_P e + K_D ė`` — unstable, for demonstration only.
    inverse : {"dynamic", "moore-penrose"}
        The left inverse of B̄ (see the module docstring).
    output_weight : float or None
        μ of the controlled output ``x_μ`` (flexible model only; 1 = the end-effector E); None:
        ``DEFAULT_OUTPUT_WEIGHT`` for the flexible model.
    feedforward : bool
        Use ``ẍ_d`` in ``v`` (default True).
    elastic_feedforward : bool
        Flexible model: follow the elastic feed-forward of :mod:`control.feedforward` (``x_μ,d`` and ``q_e,d``
        along the trajectory) instead of ``x_d`` with ``q_e,d = 0`` (default True).
    feedforward_method : {"dynamic", "quasi-static"}
        How the elastic feed-forward gets ``q_e,d`` (:class:`control.feedforward.ElasticFeedforward`).
    disturbance_compensation : bool
        Flexible model with the estimator's disturbance state: add the estimated error of the model's
        ``q̈_e`` as a generalized force ``d / [M̄⁻¹]_ee`` to the q_e row of ``f̄`` in eq. (10) (module docstring).
    geometry : {"linear", "foreshortening"}
        Flexible model: the model the elastic feed-forward and the tip estimate use. ``"linear"`` (default): the
        model as it is, first order in ``q_e``; ``"foreshortening"``: with the bent link's second-order shortening
        along its chord (:mod:`control.geometry`): the tip target is ``x_d`` minus the shortening's share of the
        real tip, and the planned ``q_e,d`` carries the shortening's generalized force
        (:class:`control.feedforward.ElasticFeedforward`). The law itself stays on the linear model. Better on a
        geometrically exact plant, worse on the FFRF plant, whose links are linear in a frame at A
        (docs/decisions/504-line-residual-any-robot.md).
    """

    sign: str = "stable"
    inverse: str = "dynamic"
    output_weight: float | None = None
    feedforward: bool = True
    elastic_feedforward: bool = True
    feedforward_method: str = "dynamic"
    disturbance_compensation: bool = True
    geometry: str = "linear"

    def __post_init__(self) -> None:
        if self.sign not in ("stable", "paper"):
            raise ParameterError("position.sign", self.sign, "'stable' or 'paper'")
        if self.inverse not in ("dynamic", "moore-penrose"):
            raise ParameterError("position.inverse", self.inverse, "'dynamic' or 'moore-penrose'")
        if self.output_weight is not None and not 0.0 <= self.output_weight <= 1.0:
            raise ParameterError("position.output_weight", self.output_weight, "in [0, 1]")
        if self.feedforward_method not in ("dynamic", "quasi-static"):
            raise ParameterError("position.feedforward_method", self.feedforward_method,
                                 "'dynamic' or 'quasi-static'")
        if self.geometry not in GEOMETRIES:
            raise ParameterError("position.geometry", self.geometry, " or ".join(repr(g) for g in GEOMETRIES))


def error_dynamics(model: ControllerModel, q_i: np.ndarray, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Linearized error dynamics of the feedback-linearized model at rest at ``q_i``.

    With ``u`` from the dynamic left inverse, ``ë = v`` exactly; for the flexible model the elastic
    coordinate adds ``q̈_e = a_q [δq_i] + a_v v`` (finite differences of eq. 6 through the control law).

    Parameters
    ----------
    model : ControllerModel
        The model (with its output weight).
    q_i : ndarray, shape (n_i,)
        Operating point (at rest).
    h : float
        Finite-difference step.

    Returns
    -------
    A, B : ndarray
        Rigid: state ``[e, ė]``, A 4×4, B 4×2. Flexible: state ``[e, q_e, ė, q̇_e]``, A 6×6, B 6×2.
    """
    q_i = np.asarray(q_i, dtype=float)
    n_i = model.n_i
    A = np.zeros((2 * n_i, 2 * n_i))
    A[:n_i, n_i:] = np.eye(n_i)
    B = np.zeros((2 * n_i, 2))
    B[n_i:n_i + 2] = np.eye(2)
    if not model.flexible:
        return A, B

    def qe_ddot(qi: np.ndarray, qid: np.ndarray, v: np.ndarray) -> float:
        t = model.evaluate(qi, qid)
        Mi = np.linalg.inv(t.M_bar)
        u = np.linalg.solve(t.J @ Mi @ t.B_bar, v - t.J_dot_q_dot - t.J @ Mi @ t.f_bar)
        return float(np.linalg.solve(t.M_bar, t.f_bar + t.B_bar @ u)[2])

    zero = np.zeros(n_i)
    a_q = np.array([(qe_ddot(q_i + h * e, zero, np.zeros(2)) - qe_ddot(q_i - h * e, zero, np.zeros(2))) / (2 * h)
                    for e in np.eye(n_i)])
    a_qd = np.array([(qe_ddot(q_i, h * e, np.zeros(2)) - qe_ddot(q_i, -h * e, np.zeros(2))) / (2 * h)
                     for e in np.eye(n_i)])
    a_v = np.array([(qe_ddot(q_i, zero, h * e) - qe_ddot(q_i, zero, -h * e)) / (2 * h) for e in np.eye(2)])
    # coordinates: [e, q_e] = T [s, q_e] locally, T = [[J_s, J_e], [0, 1]]
    J = model.evaluate(q_i, zero).J
    T = np.vstack([J, [0.0, 0.0, 1.0]])
    Tinv = np.linalg.inv(T)
    A[n_i + 2, :n_i] = a_q @ Tinv
    A[n_i + 2, n_i:] = a_qd @ Tinv
    B[n_i + 2] = a_v
    return A, B


def tip_output_map(model: ControllerModel, q_i: np.ndarray) -> np.ndarray:
    """``C_tip`` (2×3) with ``δx_tip ≈ C_tip [δx_μ; δq_e]`` at ``q_i``: ``[I₂, (1 − μ) R(α1) u_E]``.

    The tip deviates from the controlled output ``x_μ`` by ``(1 − μ) R(α1) u_E q_e`` (see
    :meth:`ControllerModel.with_output_weight`); linearized at ``q_i`` (α1 from the loop closure there).
    """
    alpha1 = float(model.q_dependent(np.asarray(q_i, dtype=float))[0])
    _, d = model.tip_deflection_jacobian(alpha1, 0.0)
    return np.column_stack([np.eye(2), (1.0 - model.output_weight) * d])


def loop_bandwidth(model: ControllerModel) -> float:
    """The flexible position loop's rate bandwidth ``ω_c`` in rad/s: :data:`BANDWIDTH_PER_MODE` times the
    first elastic mode of the robot's long link (``2π · model.inertia.mode.frequency_hz``, A and C pinned).

    The LQR's input weight follows from it (:func:`lqr_gains`): ``a_max = e_v ω_c``, so that the velocity
    loop (its fast poles ≈ ``a_max / e_v``) damps the first mode but stays a decade below the link's second
    mode (≈ 10 ω₁ for this link), which the one-mode model does not know (docs/decisions/502-gains-from-the-model.md).
    """
    if not model.flexible:
        raise ParameterError("model", model.name, "a flexible model (the loop bandwidth is set by its elastic mode)")
    return BANDWIDTH_PER_MODE * 2.0 * math.pi * float(model.inertia.mode.frequency_hz)


def lqr_gains(model: ControllerModel, q_i: np.ndarray | None = None, Q: np.ndarray | None = None,
              R: np.ndarray | None = None, cost: str = "tip") -> PositionGains:
    """LQR gains on the linearized error dynamics (:func:`error_dynamics`), ``scipy.linalg.solve_continuous_are``.

    Parameters
    ----------
    model : ControllerModel
        Rigid or flexible model (with the output weight used by the controller).
    q_i : ndarray, shape (n_i,), optional
        Operating point; default ``robot.s_nominal`` with ``q_e = 0``.
    Q : ndarray, optional
        State weight (Bryson's rule); overrides ``cost``. Default: rigid ``diag(1/e_p², 1/e_p², 1/e_v², 1/e_v²)``
        with ``e_p = 1 mm``, ``e_v = 30 mm/s``; flexible see ``cost``.
    R : ndarray, shape (2, 2), optional
        Input weight on ``v`` (m/s²)⁻²; default ``I / a_max²``: rigid ``a_max = 1 m/s²``; flexible
        ``a_max = e_v · ω_c`` with the rate-loop bandwidth ``ω_c`` = :data:`BANDWIDTH_PER_MODE` times the
        robot's first elastic mode (:func:`loop_bandwidth`), ``e_v`` the tip-rate scale of ``cost``.
    cost : {"tip", "output"}
        Flexible model, default ``Q``. ``"tip"`` (default): the error that counts is the tip's,
        ``e_tip = C_tip [e; q_e]`` (:func:`tip_output_map`), so ``Q = C_tipᵀC_tip/e_p² + (same for the rates)/e_v²
        + diag(0, 0, 1/q_p², 0, 0, 1/q_v²)`` with ``e_p = 1.5 mm``, ``e_v = 10 mm/s`` on the tip and a light
        ``q_p = 100 mm``, ``q_v = 30 mm/s`` on the elastic coordinate itself. ``"output"``: the former
        default, ``diag`` with ``e_p = 1 mm``, ``e_v = 30 mm/s`` on the controlled output ``x_μ`` and
        ``q_p = 10 mm``, ``q_v = 30 mm/s`` on ``q_e, q̇_e``. See docs/decisions/004-lqr-tip-cost.md for the
        measured difference.

    Returns
    -------
    PositionGains
    """
    if cost not in ("tip", "output"):
        raise ParameterError("lqr.cost", cost, "'tip' or 'output'")
    if q_i is None:
        q_i = model.initial_state(model.robot.s_nominal)
    A, B = error_dynamics(model, q_i)
    n = A.shape[0]
    if Q is None:
        if not model.flexible:
            ep, ev = 1e-3, 3e-2
            Q = np.diag([1 / ep**2, 1 / ep**2, 1 / ev**2, 1 / ev**2])
        elif cost == "output":
            ep, ev, qp, qv = 1e-3, 3e-2, 1e-2, 3e-2
            Q = np.diag([1 / ep**2, 1 / ep**2, 1 / qp**2, 1 / ev**2, 1 / ev**2, 1 / qv**2])
        else:
            ep, ev, qp, qv = 1.5e-3, 1e-2, 1e-1, 3e-2
            C = tip_output_map(model, q_i)
            Q = np.zeros((6, 6))
            Q[:3, :3] = C.T @ C / ep**2
            Q[3:, 3:] = C.T @ C / ev**2
            Q[2, 2] += 1 / qp**2
            Q[5, 5] += 1 / qv**2
    if R is None:
        a_max = 1.0
        if model.flexible:
            a_max = (1e-2 if cost == "tip" else 3e-2) * loop_bandwidth(model)
        R = np.eye(2) / a_max**2
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    if Q.shape != (n, n):
        raise ParameterError("lqr.Q", Q.shape, f"a {n}x{n} matrix")
    if R.shape != (2, 2):
        raise ParameterError("lqr.R", R.shape, "a 2x2 matrix")
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    if model.flexible:
        return PositionGains(K_P=K[:, :2], K_D=K[:, 3:5], K_E=np.column_stack([K[:, 2], K[:, 5]]))
    return PositionGains(K_P=K[:, :2], K_D=K[:, 2:4])


def default_gains(model: ControllerModel, q_i: np.ndarray | None = None) -> PositionGains:
    """The default gains: hand-tuned (5 Hz, critically damped) for the rigid model; LQR with the default
    weights at ``q_i`` (default the nominal pose) for the flexible model, whose elastic coordinate needs
    state feedback (see the module docstring)."""
    if model.flexible:
        return lqr_gains(model, q_i)
    return PositionGains.hand_tuned()


class PositionController:
    """The workspace position controller, eq. (10) with the stable sign; a :class:`lambda_exu.sensors.Controller`.

    Composed of three parts and one state: an :class:`~control.estimation.Estimator` (sensor readings →
    ``q_i, q̇_i``), a :class:`~control.setpoints.LineSetpoints` source (the trajectory, with the elastic
    feed-forward for the flexible model) and the :class:`~control.laws.PositionLaw` of eq. (10); what changes
    per sample is in :attr:`state` (:class:`~control.state.ControllerState`).

    Parameters
    ----------
    model : ControllerModel
        ``control.models.rigid_model(robot)`` or ``flexible_model(robot)``.
    trajectory : LineTrajectory
        Desired motion of E (anything with ``sample(t) -> (x_d, ẋ_d, ẍ_d)``).
    gains : PositionGains, optional
        Default :func:`default_gains` (for the flexible model computed for the options' output weight).
    options : PositionOptions, optional
    estimator : Estimator, optional
        Default ``make_estimator(model, sample_time, estimator_options)``.
    sample_time : float, optional
        Default ``model.robot.sample_time`` (1 ms).
    estimator_options : EstimatorOptions, optional
        Default: the Kalman filter (:class:`control.kalman.KalmanEstimator`) for the flexible model, the
        encoders as they are (:class:`SensorEstimator`) for the rigid one (docs/decisions/015-kalman-filter.md).

    Attributes
    ----------
    sample_time : float
        Sample period in s (the plant holds u for this long).
    model : ControllerModel
        The model with the output weight μ used.
    estimator, setpoints, law
        The parts.
    state : ControllerState
        The last estimate and model terms, and the model's ``q̈_e`` reported to the estimator.

    Examples
    --------
    >>> from control.models import flexible_model
    >>> from control.trajectory import line_trajectory
    >>> from fem_data.parameters import load_robot
    >>> from lambda_exu.kinematics import rigid_pose
    >>> robot = load_robot()
    >>> E0 = rigid_pose(robot, *robot.s_nominal).E
    >>> traj = line_trajectory(robot, E0, E0 + [0.1, -0.1], 0.4, t_start=0.1)
    >>> ctrl = PositionController(flexible_model(robot), traj)      # or rigid_model(robot)
    >>> ctrl.sample_time
    0.001
    """

    def __init__(self, model: ControllerModel, trajectory: LineTrajectory, gains: PositionGains | None = None,
                 options: PositionOptions | None = None, estimator: Estimator | None = None,
                 sample_time: float | None = None, estimator_options: EstimatorOptions | None = None):
        self.options = options or PositionOptions()
        mu = self.options.output_weight
        self.model = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT if mu is None else mu)
        self.trajectory = trajectory
        self.sample_time = float(model.robot.sample_time if sample_time is None else sample_time)
        if not self.sample_time > 0:
            raise ParameterError("sample_time", self.sample_time, "> 0 s")
        if gains is None:
            gains = default_gains(self.model, rest_state(self.model, trajectory))
        self.law = PositionLaw(self.model, gains, self.options)
        feedforward = None
        if (self.model.flexible and self.options.elastic_feedforward and self.options.sign == "stable"
                and hasattr(trajectory, "t_start") and hasattr(trajectory, "t_end")):
            feedforward = ElasticFeedforward(self.model, trajectory, self.model.output_weight, self.sample_time,
                                             method=self.options.feedforward_method,
                                             geometry=self.options.geometry)
        self.setpoints = LineSetpoints(trajectory, feedforward)
        if estimator_options is None:
            estimator_options = EstimatorOptions(kind="kalman") if self.model.flexible else EstimatorOptions()
        self.estimator = estimator or make_estimator(self.model, self.sample_time, estimator_options)
        self.state = ControllerState()

    @property
    def gains(self) -> PositionGains:
        """The feedback gains (assignable: the law is rebuilt with the new gains)."""
        return self.law.gains

    @gains.setter
    def gains(self, value: PositionGains) -> None:
        self.law = self.law.with_gains(value)

    @property
    def feedforward(self):
        """The elastic feed-forward (flexible model) or None."""
        return self.setpoints.feedforward

    def reset(self) -> None:
        """Start again: the estimator's filter state and the per-sample state."""
        self.estimator.reset()
        self.state = ControllerState()

    def __call__(self, reading: SensorReading) -> np.ndarray:
        """Drive forces ``u = [F1, F2]`` in N for this sample (unsaturated; the plant saturates)."""
        return self.control_input(reading, self.setpoints(float(reading.t)))

    def control_input(self, reading: SensorReading, setpoint: Setpoint) -> np.ndarray:
        """Drive forces (N) for a given set point, for callers that modify the target online.

        Parameters
        ----------
        reading : SensorReading
            This sample's sensors (updates the estimator: call once per sample).
        setpoint : Setpoint
            Desired controlled output, its rates and the elastic set point.

        Returns
        -------
        ndarray, shape (2,)
            ``[F1, F2]`` in N.
        """
        state = self.state
        est = self.estimator.update(reading, state.q_i_ddot)
        terms = self.model.evaluate(est.q_i, est.q_i_dot)
        out = self.law(terms, est.q_i, est.q_i_dot, setpoint, est.qe_ddot_error)
        state.estimate, state.terms, state.q_i_ddot = est, terms, out.q_i_ddot
        state.history.append((est.t, est.q_i))
        return out.u

    def end_effector_estimates(self) -> tuple[np.ndarray, np.ndarray]:
        """The controller's own estimate of the end-effector E at each sample so far: times (s, shape (k,)) and
        positions (m, shape (k, 2)), the forward kinematics of the tip (μ = 1) at the estimated ``q_i`` (with
        ``geometry = "foreshortening"`` plus the foreshortening's :func:`control.geometry.tip_correction`)."""
        if not self.state.history:
            return np.zeros(0), np.zeros((0, 2))
        tip = controller_model(self.model.robot, self.model.name)
        t = np.array([h[0] for h in self.state.history])
        E = np.array([tip.forward_kinematics(q) for _, q in self.state.history])
        if self.model.flexible and self.options.geometry == "foreshortening":
            f = foreshortening(self.model.robot)
            E += np.array([tip_correction(f, float(q[0]), float(q[1]), float(q[2])) for _, q in self.state.history])
        return t, E

    def output_target(self, x_d: np.ndarray, qe_d: float) -> np.ndarray:
        """The controlled-output target ``x_μ,d = x_d − (1 − μ) Δ(α1, q_e,d)`` for a desired tip position
        ``x_d`` (m) and elastic coordinate ``q_e,d`` (m), with α1 from the last estimate (at rest at the
        trajectory's start before the first sample). Returns ``x_d`` unchanged for the rigid model or μ = 1."""
        x_d = np.asarray(x_d, dtype=float)
        mu = self.model.output_weight
        if not self.model.flexible or mu == 1.0:
            return x_d
        if self.state.terms is not None:
            alpha1 = float(self.state.terms.q[3])
        else:
            alpha1 = float(self.model.q_dependent(rest_state(self.model, self.trajectory))[0])
        return x_d - self.model.tip_deflection(alpha1, qe_d, 1.0 - mu)


def rest_state(model: ControllerModel, trajectory) -> np.ndarray:
    """``q_i`` at rest at the start of ``trajectory`` (rigid inverse kinematics of its first point, ``q_e = 0``)."""
    x0 = np.asarray(trajectory.sample(float(getattr(trajectory, "t_start", 0.0)))[0], dtype=float)
    return model.initial_state(carriages_for_tip(model.robot, x0))


def line_position_controller(robot, kind: str, start: np.ndarray, end: np.ndarray, duration: float,
                             t_start: float = 0.0, gains: PositionGains | None = None,
                             options: PositionOptions | None = None) -> PositionController:
    """The position controller for a rest-to-rest line of E (feasibility-checked), on the ``kind`` model.

    Parameters
    ----------
    robot : RobotParameters
    kind : {"rigid", "flexible"}
    start, end : array_like, shape (2,)
        End points of the line in m.
    duration : float
        Motion time in s.
    t_start : float
        Start of the motion in s.
    gains, options
        See :class:`PositionController`.

    Returns
    -------
    PositionController
    """
    from control.models import controller_model
    from control.trajectory import line_trajectory

    traj = line_trajectory(robot, start, end, duration, t_start=t_start)
    return PositionController(controller_model(robot, kind), traj, gains=gains, options=options)
