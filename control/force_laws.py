"""Force laws of the impedance part (paper Section 4, eqs. 12–19) and a standard baseline.

Provides the geometry of eqs. (12), (13), (16)/(18) (:func:`tool_angle_beta`, :func:`tool_axis`,
:func:`motion_angle`, :func:`direction`, :func:`path_rotation`, :func:`wrap_angle`), the gain schedules
(:class:`ForceGainSchedule`, :class:`VelocityGainSchedule`), the paper's law :class:`PaperLaw`, the baseline
:class:`JungLaw` with :class:`JungParameters`, and :func:`make_force_law` (by name, :data:`FORCE_LAWS`).

Angles and frames (paper Fig. 6)
--------------------------------
All angles are measured **from the +y axis toward +x**, the paper's convention, so a unit vector at angle γ
is ``(sin γ, cos γ)``:

* β, eq. (12): ``β = π/2 − (α1 + r q_e)`` is the angle of the tool axis ``d = (sin β, cos β)``; ``α1 + r q_e``
  is the tool axis against +x (``α1`` the long link's chord angle, ``r`` the elastic mode's tip slope per
  unit ``q_e`` in rad/m, :attr:`control.models.LongLinkMode.tip_slope`; ``r q_e = 0`` for the rigid model).
* θ, eq. (13): the direction of motion of the contact point, ``(sin θ, cos θ) ∥ x_t − x_{t−Δt}``, i.e.
  ``θ = atan2(x_x,t − x_x,t−Δt, x_y,t − x_y,t−Δt)`` (:func:`motion_angle`). **Decision:** the paper prints
  ``arctan(x_x,t / x_y,t) − arctan(x_x,t−Δt / x_y,t−Δt)``, the change of the polar angle of the position seen
  from the origin, which is ≈ 0 for any motion over one sample and is no direction at all; eqs. (18)–(19)
  use ``v_d (sin θ, cos θ)`` as the desired velocity along the surface, so θ must be the direction of the
  motion, the arctan of the *differences* of the coordinates (measured from +y like β).
* The matrix of eqs. (16)/(18), :func:`path_rotation`. **Decision:** the printed ``[[cos θ, sin θ],
  [sin θ, cos θ]]`` has determinant ``cos 2θ`` and is no rotation (it scales lengths, and is singular at
  θ = 45°). We use the rotation from the path frame (tangent, normal) to the world frame whose first column
  is the direction of motion: ``R(θ) = [t̂ n̂] = [[sin θ, −cos θ], [cos θ, sin θ]]`` with ``t̂ = (sin θ, cos θ)``
  and ``n̂`` = t̂ turned by +90°; this is the standard rotation by ``ψ = π/2 − θ`` (the direction against +x),
  i.e. the printed matrix with θ measured from +y and the lost minus sign restored. The gain matrix ``A_n``
  is diagonal in the path frame, ``A_n = diag(a_t, a_n)``, and acts as ``R A_n Rᵀ`` on a world-frame velocity
  error (with ``a_t = a_n`` the rotation drops out, so the rotation only matters because the gain differs
  along and across the motion).

The paper's law (:class:`PaperLaw`)
-----------------------------------
Known surface, eq. (15): ``x'_d = x_d − l0 d + (P_j/k) f_e d``. **Decision: incremental.** Taken as an absolute
law, a rigid wall at ``x_d`` gives the tool compression ``P f_e / k``, i.e. ``f = P (f_d − f)`` and the steady
force ``f = P f_d / (1 + P)`` (an error of ``f_d/(1+P)`` for any finite gain). We read the last term as the
per-sample increment of the press depth ``δ`` along the tool axis,

    x'_d(t+Δt) = x_d(t+Δt) − l0 d + δ(t+Δt) d,      δ(t+Δt) = δ(t) + (P_j / k) f_e(t),

started at the feed-forward ``δ = f_d / k`` (the compression that gives ``f_d`` on a rigid wall at the known
place): a discrete integrator of the force error, whose static press converges to ``f_d`` exactly.

Unknown surface, eq. (17): ``x'_d = x + (P_j/k) f_e d`` with ``x`` the *measured* position. This is already an
integrator through the position controller (the desired point is re-anchored on the measured one every
sample, so along d the PD of eq. (10) gives ``ẍ = K_P (P_j/k) f_e − K_D ẋ``: the press velocity is
proportional to f_e, and the static press converges). It is implemented as printed **along the tool axis**,
with ``x`` advanced by the commanded velocity over the sample (``x + ẋ'_d Δt``) so that re-anchoring does not
brake the slide. **Across the tool axis** the set point integrates the commanded slide velocity instead of
being re-anchored on the measurement: re-anchored there too, any steady disturbance of the position loop
(e.g. the one-mode model's error in the elastic force under load) becomes a steady drift of the tool along
the surface (see docs/decisions/013-surface-setpoint-anchoring.md).

Gain scheduling: ``P_j`` by the sign and the size of f_e (:class:`ForceGainSchedule`), ``A_n`` by ‖e_v‖
(:class:`VelocityGainSchedule`).

Gains for the robot at hand (:func:`force_loop_scale`, docs/decisions/503-contact-gains-from-the-model.md): the
known surface's integrator is a force loop of crossover ``ω_f = P/T`` (rad/s, on a rigid chain). It is limited
twice: by the sampling, ``P ≤`` :data:`FORCE_LOOP_PER_SAMPLE` (a decade below the sample rate), and by the long
link's second elastic mode, which the one-mode model does not know and whose resonance the loop passes twice
(the drives excite it, the tool spring reads it): ``ω_f ≤`` :data:`SECOND_MODE_FACTOR` ``· (2ζ₂)² ω₂``
(``ω₂`` its frequency, ``ζ₂ = β ω₂ / 2`` its damping, both from the controller's FE model of the link). The
ratio of the two, ``σ ≤ 1``, scales both schedules (:meth:`ForceGainSchedule.scaled`); the nominal robot is
limited by the sampling (``σ = 1``: its schedules unchanged).

The baseline (:class:`JungLaw`)
-------------------------------
Jung, Hsia & Bonitz (2004), "Force tracking impedance control of robot manipulators under unknown
environment", IEEE TCST 12(3): a target impedance with zero stiffness in the force direction and an adaptive
term for the unknown environment position,

    m ë + b (ė + Φ(t)) = f_e,       Φ(t) = Φ(t − λ) + η f_e(t − λ) / b,

with ``λ`` the sample time and ``η`` the adaptation rate. Here it is written in admittance form on the press
depth ``δ`` along the tool axis (``e`` is the press depth beyond the reference, so ``ë, ė`` are ``δ̈, δ̇``; on
the unknown surface the set point integrates ``δ̇`` along the tool axis, a position-based impedance):
``m δ̈ = f_e − b δ̇ + b Φ``; ``Φ`` (in m/s) estimates the rate at which the environment moves along the
tool axis (a tilted or receding surface while sliding), so the force error of a moving environment is
driven to zero as well. The structure (zero target stiffness, the one-step adaptive offset) is as
published; the parameter values are ours (:class:`JungParameters`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fem_data.errors import ParameterError

__all__ = [
    "tool_angle_beta",
    "TOOL_NORMAL_COSINE_MIN",
    "tool_normal_cosine",
    "tool_length",
    "tool_axis",
    "motion_angle",
    "direction",
    "path_rotation",
    "wrap_angle",
    "ForceGainSchedule",
    "VelocityGainSchedule",
    "FORCE_LOOP_PER_SAMPLE",
    "SECOND_MODE_FACTOR",
    "second_mode",
    "force_loop_scale",
    "JungParameters",
    "PaperLaw",
    "JungLaw",
    "FORCE_LAWS",
    "make_force_law",
]


# ---------------------------------------------------------------------------------------------- geometry
#: smallest ``|n̂ · d|`` (tool axis against the surface normal) the contact's geometry divides by: a tool nearly
#: parallel to the surface would otherwise turn a small axial force into an unbounded normal one
TOOL_NORMAL_COSINE_MIN = 0.2


def tool_normal_cosine(n0: float, n1: float, d0: float, d1: float) -> float:
    """``n̂ · d`` of the unit surface normal ``(n0, n1)`` (toward the robot) and the unit tool axis ``(d0, d1)``,
    bounded above by ``−TOOL_NORMAL_COSINE_MIN`` (the tool points into the surface: ``n̂ · d < 0``)."""
    return min(n0 * d0 + n1 * d1, -TOOL_NORMAL_COSINE_MIN)


def tool_length(f: float, k: float, l0: float) -> float:
    """The tool's loaded length in m: its free length ``l0`` less the spring's compression ``f / k`` (axial force
    ``f`` in N, stiffness ``k`` in N/m), the compression bounded to ``0 … l0``."""
    return l0 - min(max(f / k, 0.0), l0)


def tool_angle_beta(alpha1: float, q_e: float = 0.0, r: float = 0.0) -> float:
    """β of eq. (12): ``π/2 − (α1 + r q_e)``, the tool axis' angle from +y toward +x, in rad.

    Parameters
    ----------
    alpha1 : float
        Angle of the long link (its chord A→C) against +x in rad.
    q_e : float
        Elastic coordinate of the long link in m (0 for the rigid model).
    r : float
        Tip slope of the elastic mode per unit ``q_e`` in rad/m.
    """
    return 0.5 * math.pi - (float(alpha1) + float(r) * float(q_e))


def direction(angle: float) -> np.ndarray:
    """Unit vector ``(sin γ, cos γ)`` of an angle γ measured from +y toward +x (the paper's convention)."""
    return np.array([math.sin(angle), math.cos(angle)])


def tool_axis(beta: float) -> np.ndarray:
    """Unit vector of the tool axis ``d = (sin β, cos β)`` (eq. 15)."""
    return direction(beta)


def motion_angle(x_t: np.ndarray, x_prev: np.ndarray) -> float:
    """θ of eq. (13): the direction of the motion from ``x_prev`` to ``x_t``, from +y toward +x, in rad.

    ``θ = atan2(x_t[0] − x_prev[0], x_t[1] − x_prev[1])`` (see the module docstring for why not the printed
    difference of polar angles). Moving along +x gives π/2, along +y gives 0, along −x gives −π/2.

    Raises
    ------
    ValueError
        If the two points coincide (no direction).
    """
    dx = float(x_t[0]) - float(x_prev[0])
    dy = float(x_t[1]) - float(x_prev[1])
    if dx == 0.0 and dy == 0.0:
        raise ValueError("motion_angle: the two positions coincide, the direction of motion is undefined")
    return math.atan2(dx, dy)


def path_rotation(theta: float) -> np.ndarray:
    """The rotation of eqs. (16)/(18): path frame (tangent, normal) → world frame, shape (2, 2).

    ``R(θ) = [[sin θ, −cos θ], [cos θ, sin θ]]``: first column the direction of motion ``(sin θ, cos θ)``,
    second column that direction turned by +90°. Orthogonal with determinant +1 (a rotation by π/2 − θ).
    """
    s, c = math.sin(theta), math.cos(theta)
    return np.array([[s, -c], [c, s]])


def wrap_angle(a: float) -> float:
    """The angle ``a`` wrapped to (−π, π]."""
    return math.atan2(math.sin(a), math.cos(a))


# ---------------------------------------------------------------------------------------------- gains
#: the known surface's largest per-sample gain ``P`` of eq. (15): a force loop of crossover ``P/T``, a decade
#: below the sample rate (:func:`force_loop_scale`)
FORCE_LOOP_PER_SAMPLE = 0.1

#: the force loop's crossover over the long link's second mode's squared damping bandwidth, ``ω_f ≤ c (2ζ₂)² ω₂``
#: (:func:`force_loop_scale`; docs/decisions/503-contact-gains-from-the-model.md)
SECOND_MODE_FACTOR = 72.0


def second_mode(robot) -> tuple[float, float]:
    """The long link's second elastic mode (A pinned, C pinned transversally, payloads included, the FE model of
    :func:`control.models.long_link_mode`): its frequency ``ω₂`` in rad/s and its damping ratio
    ``ζ₂ = β ω₂ / 2`` (the link's stiffness-proportional damping ``β = robot.long_link.damping_beta``)."""
    from control.models import long_link_frequencies

    w2 = float(long_link_frequencies(robot, 2)[1])
    return w2, 0.5 * float(robot.long_link.damping_beta) * w2


def force_loop_scale(robot, sample_time: float) -> float:
    """The factor ``σ`` (0, 1] of the force laws' gains for ``robot`` (module docstring):
    ``σ = min(1, c (2ζ₂)² ω₂ T / P_max)`` with ``c`` = :data:`SECOND_MODE_FACTOR`, ``P_max`` =
    :data:`FORCE_LOOP_PER_SAMPLE`, ``ω₂, ζ₂`` from :func:`second_mode` and ``T`` the sample time in s."""
    if not sample_time > 0:
        raise ParameterError("sample_time", sample_time, "> 0 s")
    w2, zeta2 = second_mode(robot)
    return min(1.0, SECOND_MODE_FACTOR * (2.0 * zeta2) ** 2 * w2 * float(sample_time) / FORCE_LOOP_PER_SAMPLE)


@dataclass(frozen=True)
class ForceGainSchedule:
    """The gain ``P_j`` of eqs. (15)/(17), scheduled on the sign and size of ``f_e = f_d − f`` (paper Fig. 6).

    The situations ``j``: pressing (``f_e > 0``, the tool presses too little or is apart) or releasing
    (``f_e < 0``, too much force), each split by the size ``|f_e|`` at the thresholds ``bands``.

    Attributes
    ----------
    press : tuple of float
        ``P_j`` for ``f_e ≥ 0`` with ``|f_e|`` up to each of ``bands`` and, last, beyond them (-).
    release : tuple of float
        The same for ``f_e < 0``; the last (largest errors) backs off quickly before the tool's safety stop.
    bands : tuple of float
        Increasing thresholds of ``|f_e|`` in N; one fewer than the gains.
    """

    press: tuple[float, ...]
    release: tuple[float, ...]
    bands: tuple[float, ...] = (0.2,)

    def __post_init__(self) -> None:
        for name in ("press", "release", "bands"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        for name in ("press", "release"):
            gains = getattr(self, name)
            if len(gains) != len(self.bands) + 1:
                raise ParameterError(f"force_gains.{name}", gains, f"{len(self.bands) + 1} gains (one more than bands)")
            if not all(math.isfinite(v) and v >= 0 for v in gains):
                raise ParameterError(f"force_gains.{name}", gains, "finite numbers >= 0")
        steps = np.diff(self.bands) if len(self.bands) > 1 else np.ones(1)
        if not all(b > 0 for b in self.bands) or np.any(steps <= 0):
            raise ParameterError("force_gains.bands", self.bands, "increasing values > 0 N")

    def gain(self, f_e: float) -> float:
        """``P_j`` for the force error ``f_e`` in N."""
        gains = self.press if f_e >= 0.0 else self.release
        size = abs(f_e)
        for n, band in enumerate(self.bands):
            if size <= band:
                return gains[n]
        return gains[-1]

    def scaled(self, factor: float) -> ForceGainSchedule:
        """The schedule with every gain times ``factor`` (> 0; the bands unchanged)."""
        if not (math.isfinite(factor) and factor > 0):
            raise ParameterError("force_gains.factor", factor, "a finite number > 0")
        return ForceGainSchedule(press=tuple(factor * g for g in self.press),
                                 release=tuple(factor * g for g in self.release), bands=self.bands)

    @classmethod
    def uniform(cls, P: float) -> ForceGainSchedule:
        """The same ``P`` in every situation."""
        return cls(press=(P, P), release=(P, P))

    @classmethod
    def known_default(cls) -> ForceGainSchedule:
        """Defaults of the incremental eq. (15), per sample of 1 ms (an integrator of time constant ``T_s/P``
        on a rigid wall): 0.1 up to 0.2 N; beyond, 0.01 pressing (≤ 0.1 m/s of press rate, no drive
        saturation when the contact comes late) and 0.1 releasing from large overshoots.

        Tuned on the 11-DOF plant with the flexible controller (see
        docs/decisions/007-force-filter-and-force-gains.md for the measurements)."""
        return cls(press=(0.1, 0.1, 0.01), release=(0.1, 0.1, 0.1), bands=(0.03, 0.2))

    @classmethod
    def unknown_default(cls) -> ForceGainSchedule:
        """Defaults of eq. (17): 6.0 up to 0.2 N, beyond 1.5 pressing (the force is still building up) and 3.0
        releasing.

        Along the tool axis the closed loop is ``s² + K_D s + K_P P`` (K_P ≈ 1000/s², K_D ≈ 60–80/s) with the
        force filter's lag in the loop, so ``P`` is limited by the stability on a tilted wall. Both controllers
        use the same schedule (the comparison differs in the model only). Tuned on the 11-DOF plant with the
        flexible controller (see docs/decisions/007-force-filter-and-force-gains.md for the measurements)."""
        return cls(press=(6.0, 1.5), release=(6.0, 3.0), bands=(0.2,))


@dataclass(frozen=True)
class VelocityGainSchedule:
    """The gain ``A_n = diag(a_t, a_n)`` of eqs. (16)/(18) in the path frame, scheduled on ‖e_v‖.

    Attributes
    ----------
    tangential : tuple of float
        ``a_t`` (-) for ‖e_v‖ below each threshold of ``thresholds`` and, last, beyond them; one more entry
        than ``thresholds``.
    normal : float
        ``a_n`` (-), across the motion (0: leave the normal direction to the force law).
    thresholds : tuple of float
        Increasing ‖e_v‖ thresholds in m/s.
    """

    tangential: tuple[float, ...] = (1.0, 0.5)
    normal: float = 0.0
    thresholds: tuple[float, ...] = (0.03,)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tangential", tuple(float(v) for v in self.tangential))
        object.__setattr__(self, "thresholds", tuple(float(v) for v in self.thresholds))
        if len(self.tangential) != len(self.thresholds) + 1:
            raise ParameterError("velocity_gains.tangential", self.tangential,
                                 f"{len(self.thresholds) + 1} gains (one more than thresholds)")
        steps = np.diff(self.thresholds) if len(self.thresholds) > 1 else np.ones(1)
        if np.any(steps <= 0) or any(t <= 0 for t in self.thresholds):
            raise ParameterError("velocity_gains.thresholds", self.thresholds, "increasing values > 0 m/s")
        if any(v < 0 for v in self.tangential) or self.normal < 0:
            raise ParameterError("velocity_gains", (self.tangential, self.normal), "gains >= 0")

    def scaled(self, factor: float) -> VelocityGainSchedule:
        """The schedule with ``a_t`` and ``a_n`` times ``factor`` (> 0; the thresholds unchanged)."""
        if not (math.isfinite(factor) and factor > 0):
            raise ParameterError("velocity_gains.factor", factor, "a finite number > 0")
        return VelocityGainSchedule(tangential=tuple(factor * g for g in self.tangential),
                                    normal=factor * self.normal, thresholds=self.thresholds)

    def matrix(self, e_v_norm: float) -> np.ndarray:
        """``A_n`` (path frame, 2×2) for the velocity-error size ‖e_v‖ in m/s."""
        return np.diag(self.diagonal(e_v_norm))

    def diagonal(self, e_v_norm: float) -> tuple[float, float]:
        """``(a_t, a_n)``, the diagonal of :meth:`matrix`."""
        n = 0
        while n < len(self.thresholds) and e_v_norm > self.thresholds[n]:
            n += 1
        return self.tangential[n], self.normal


@dataclass(frozen=True)
class JungParameters:
    """Parameters of the baseline (Jung, Hsia & Bonitz 2004) in admittance form on the press depth.

    Attributes
    ----------
    mass : float
        Target mass ``m`` in kg.
    damping : float
        Target damping ``b`` in N s/m (with the tool stiffness k the force settles with ``b/k``).
    eta : float
        Adaptation rate ``η`` per sample (-).
    max_rate : float
        Largest press rate ``|δ̇|`` in m/s (limits the approach speed).
    adapt_band : float
        ``Φ`` adapts only while ``|f_e| ≤ adapt_band`` (N): near the target, where the environment's rate is
        what is left to estimate; during the force build-up it would wind up and overshoot (ours).
    """

    mass: float = 0.2
    damping: float = 10.0
    eta: float = 0.005
    max_rate: float = 0.1
    adapt_band: float = 0.2

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "max_rate"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"jung.{name}", getattr(self, name), "> 0")
        if not self.eta >= 0:
            raise ParameterError("jung.eta", self.eta, ">= 0")


# ---------------------------------------------------------------------------------------------- laws
class PaperLaw:
    """The paper's force law: eq. (15) incremental (known surface) and eq. (17) (unknown surface).

    Parameters
    ----------
    k : float
        Tool spring stiffness in N/m.
    f_d : float
        Desired force in N.
    known : ForceGainSchedule, optional
        ``P_j`` of eq. (15); default :meth:`ForceGainSchedule.known_default`.
    unknown : ForceGainSchedule, optional
        ``P_j`` of eq. (17); default :meth:`ForceGainSchedule.unknown_default`.
    depth_limits : tuple of float
        Bounds of the press depth δ in m (anti-windup; the upper one keeps the tool off its stop).
    """

    name = "paper"

    def __init__(self, k: float, f_d: float, known: ForceGainSchedule | None = None,
                 unknown: ForceGainSchedule | None = None, depth_limits: tuple[float, float] = (-0.02, 0.02)):
        if not k > 0:
            raise ParameterError("k", k, "> 0 N/m")
        self.k = float(k)
        self.f_d = float(f_d)
        self.known_gains = known or ForceGainSchedule.known_default()
        self.unknown_gains = unknown or ForceGainSchedule.unknown_default()
        self.depth_limits = (float(depth_limits[0]), float(depth_limits[1]))
        self.reset()

    def reset(self) -> None:
        """Start again: the press depth at the feed-forward ``f_d / k``."""
        self.depth = self.f_d / self.k

    def known_depth(self, f: float, f_ref: float | None = None) -> float:
        """One sample of the incremental eq. (15): ``δ ← δ + (P_j/k) f_e``, ``f_e = f_ref − f`` (``f_ref``
        default ``f_d``); returns δ in m."""
        f_e = (self.f_d if f_ref is None else f_ref) - f
        d = self.depth + self.known_gains.gain(f_e) * f_e / self.k
        self.depth = min(max(d, self.depth_limits[0]), self.depth_limits[1])
        return self.depth

    def unknown_step(self, f: float, dt: float, f_ref: float | None = None) -> tuple[float, float]:
        """Eq. (17): the displacement ``(P_j/k) f_e`` along the tool axis from the measured position (m), and
        the press rate along it (0 m/s: eq. 18 has no velocity along the tool axis); ``f_e = f_ref − f``
        (``f_ref`` default ``f_d``)."""
        f_e = (self.f_d if f_ref is None else f_ref) - f
        return self.unknown_gains.gain(f_e) * f_e / self.k, 0.0

    def on_contact(self, approach_speed: float) -> None:
        """Called once when contact is first detected (nothing to do for the paper's law)."""


class JungLaw:
    """Baseline: Jung, Hsia & Bonitz (2004) adaptive force-tracking impedance, on the press depth.

    ``m δ̈ = f_e − b δ̇ + b Φ``, ``Φ ← Φ + η f_e / b`` each sample in contact (see the module docstring).

    Parameters
    ----------
    k : float
        Tool spring stiffness in N/m (only for the feed-forward depth ``f_d/k`` of the known surface).
    f_d : float
        Desired force in N.
    parameters : JungParameters, optional
    depth_limits : tuple of float
        Bounds of the press depth in m (known surface).
    """

    name = "jung"

    def __init__(self, k: float, f_d: float, parameters: JungParameters | None = None,
                 depth_limits: tuple[float, float] = (-0.02, 0.02)):
        if not k > 0:
            raise ParameterError("k", k, "> 0 N/m")
        self.k = float(k)
        self.f_d = float(f_d)
        self.parameters = parameters or JungParameters()
        self.depth_limits = (float(depth_limits[0]), float(depth_limits[1]))
        self.reset()

    def reset(self) -> None:
        """Start again: depth ``f_d/k``, at rest, ``Φ = 0``."""
        self.depth = self.f_d / self.k
        self.rate = 0.0
        self.phi = 0.0
        self.adapting = True

    def _advance(self, f: float, dt: float, f_ref: float | None = None) -> float:
        p = self.parameters
        f_e = (self.f_d if f_ref is None else f_ref) - f
        # semi-implicit Euler on the damping term (unconditionally stable for any b dt / m)
        rate = (self.rate + dt * (f_e + p.damping * self.phi) / p.mass) / (1.0 + dt * p.damping / p.mass)
        self.rate = min(max(rate, -p.max_rate), p.max_rate)
        if self.adapting and abs(f_e) <= p.adapt_band:
            self.phi += p.eta * f_e / p.damping
            self.phi = min(max(self.phi, -p.max_rate), p.max_rate)
        return self.rate * dt

    def known_depth(self, f: float, dt: float = 1e-3, f_ref: float | None = None) -> float:
        """One sample of the admittance on the known surface; returns the press depth δ in m."""
        d = self.depth + self._advance(f, dt, f_ref)
        self.depth = min(max(d, self.depth_limits[0]), self.depth_limits[1])
        if self.depth in self.depth_limits:
            self.rate = 0.0
        return self.depth

    def unknown_step(self, f: float, dt: float, f_ref: float | None = None) -> tuple[float, float]:
        """One admittance sample on the unknown surface: no displacement from the set point (0 m) and the press
        rate ``δ̇`` (m/s) along the tool axis, which the impedance part integrates into its set point."""
        self.depth += self._advance(f, dt, f_ref)
        return 0.0, self.rate

    def on_contact(self, approach_speed: float) -> None:
        """At first contact on the unknown surface: continue from the approach speed (no jump of the commanded
        rate), ``Φ = 0``."""
        self.rate = float(approach_speed)
        self.phi = 0.0


FORCE_LAWS = ("paper", "jung")


def make_force_law(name: str, k: float, f_d: float, **options) -> PaperLaw | JungLaw:
    """The force law by name: ``"paper"`` (:class:`PaperLaw`) or ``"jung"`` (:class:`JungLaw`).

    ``options`` go to the law's constructor (``known``/``unknown`` schedules, ``parameters``, ``depth_limits``).
    """
    if name == "paper":
        return PaperLaw(k, f_d, **options)
    if name == "jung":
        return JungLaw(k, f_d, **options)
    raise ParameterError("force_law", name, "one of 'paper', 'jung'")
