"""The impedance part of the hybrid force/position controller (paper Fig. 4, eqs. 11–19).

It sits between the feedforward and the position controller of eq. (10): from the desired values ``y_d``
(known surface: the contact-point path ``x_d, ẋ_d`` and ``f_d``; unknown surface: only ``v_d`` and ``f_d``),
the sensor readings (encoders, strain gauges → ``q_i, q̇_i``; the tool force sensor → ``f``) and the forward
kinematics, it computes the new desired end-effector position and velocity ``x'_d, ẋ'_d`` for the **next**
sample (eq. 14: ``x'_d(t + Δt)``), which the position controller then tracks. The force laws and the
decisions on eqs. (13), (15), (16), (18) are documented in :mod:`control.force_laws`.

Per sample (:meth:`ImpedanceController.__call__`):

1. estimate ``q_i, q̇_i`` (:class:`~control.estimation.SensorEstimator`), evaluate the model (eqs. 1–9);
2. ``u`` from eq. (10) for the set point computed at the previous sample;
3. filter the force, update the contact detector (:class:`ContactDetector`);
4. β (eq. 12) from the estimated ``α1`` and ``q_e``, the tool axis ``d = (sin β, cos β)``; the end-effector
   E and the contact point (``E + (l0 − f/k) d``) from the forward kinematics; θ (eq. 13) from the motion of
   the contact point;
5. the set point for ``t + Δt``: known surface eqs. (15)/(16), unknown surface eqs. (17)–(19).

The flexible controller's output is ``x_μ = E − (1 − μ) Δ(α1, q_e)`` (``Δ = R(α1) u_E q_e`` the mode's tip
deflection, :mod:`control.position`). A desired E is converted to ``x_μ,d`` with the elastic set point
``q_e,d`` (:meth:`ImpedanceController._elastic_setpoint`: the quasi-static deflection under the estimated
contact force and the commanded acceleration, plus the slowly low-passed rest), which is also the set point
of the ``K_E`` feedback: the link may stay bent by the contact force and the motion's inertial load, the
feedback only damps the oscillation about that deflection (pulling ``q_e`` to 0 would fight the contact
force and leave a position error of several mm).

Additions to the paper (each documented where it is implemented, each switchable or measured):

* the contact force, estimated from the measured tool force, the (known or estimated) surface normal and an
  assumed Coulomb friction ``μ̂`` against the planned sliding motion (``friction_estimate``, default 0.1, the
  SPEC wall's), enters the model of eq. (6) in the position law (the paper's model has no contact force;
  without it a 1.4 N tip force leaves a static error of ≈ 6 mm with the 5 Hz position loop);
* unknown surface: across the tool axis the set point integrates the commanded slide (eq. 17 is applied as
  printed along the tool axis), which removes a drift of several cm/s from steady disturbances;
* the rate of ``q_e`` comes from the position controller's model-based rate observer *without* its
  disturbance state (``EstimatorOptions(rate="observer", observer_disturbance=False)``), fed with the
  model's acceleration including the estimated contact force.

Where the force error came from and what removed it (flexible controller, paper's law, default scenarios on
the 11-DOF plant, noise off; force NRMSE known / unknown surface, velocity accuracy unknown). Each row adds
to the one above:

=============================================================  ===========  ===========  ========
step                                                           known        unknown      velocity
=============================================================  ===========  ===========  ========
former defaults (differentiator, 30 Hz force filter, no μ̂)    2.27 %       2.59 %       96.7 %
two-state observer instead of the differentiator               1.82 %       2.27 %       99.6 %
+ friction ``μ̂`` = 0.1 in the contact-force estimate           1.32 %       1.67 %       99.9 %
+ force filter 100 Hz (the detector keeps 30 Hz)               1.36 %       1.59 %       99.9 %
+ faster ``P_j`` (known 0.1, unknown 6.0 up to 0.2 N)          0.55 %       0.69 %       99.8 %
=============================================================  ===========  ===========  ========

Why: with the filtered differentiator (5.6 ms lag) the ~6 Hz zero dynamics of the μ-output stay lightly
damped in contact (the force error's spectrum peaked at 5.9 Hz, ``q_e − q_e,d`` too); the observer damps
them. The three-state observer (disturbance state, the position controller's default) with its compensation
saturated the drives in contact (77 samples, unknown surface) and, with the compensation off, the known-surface
law oscillated at ≈ 7 Hz (4.1 % force NRMSE); the two-state observer does neither. Without wall friction the
unknown-surface error was 1.32 % instead of 2.20 % (observer, former gains): the friction force (≈ 0.14 N
along the wall at the start of the slide, not seen by the force sensor, which measures along the tool axis
only) bends the link; assumed as ``μ̂ N`` against the *planned* contact-point velocity it is a pure feed-forward.
Taken against the *measured* velocity (0.003 m/s regularization) it was better on paper (1.15 %) but is
negative damping at rest: the tool crept along the wall at up to 45 mm/s during the press, so it is not used.
``v_reg`` = 0.003 / 0.01 / 0.03 / 0.1 m/s gave 1.67 / 1.75 / 1.75 / 2.13 % (unknown). The assumption is not
critical (final defaults, ``μ̂`` = 0.1): a wall with μ = 0 / 0.2 gives 0.67 / 0.82 % (known) and 0.70 / 0.89 %
(unknown) against 0.55 / 0.69 % at μ = 0.1; ``μ̂`` = 0.08 / 0.12 on the nominal wall 0.72 / 0.67 % (unknown).
With the faster force loop the limit is the stability on a tilted wall
(:meth:`control.force_laws.ForceGainSchedule.unknown_default`). What is left (unknown surface, 0.69 %): 73 %
of the squared error in the first 0.5 s of the slide window, of which a part is the press phase's ripple
(±0.02 N at ≈ 18 Hz, decaying) that the 0.3 s settle has not removed when the window opens; stiffer position
gains (LQR ``e_p`` 0.4 mm: 0.58 %), ``P_j`` 7 / 8 (0.65 / 0.56 %) or an asymmetric schedule lose the wall
tilted by +10° (2.7 % / contact lost), a slower approach (0.02 m/s) gains nothing (0.67 %).

Cost per sample (replaying one run's readings through :meth:`ImpedanceController.__call__`, best of 5 × 3
on a shared machine): flexible 197 → 200 µs (known), 192 → 197 µs (unknown), rigid 119 → 123 / 119 → 119 µs
before → after these changes; the contact-force estimate is written on floats for that.

Tried and not kept (measured on the same scenarios):

* the dynamic elastic feed-forward of the planned slide (``elastic_feedforward``): with the former defaults
  2.27 → 2.41 % / 2.59 → 2.81 % (position NRMSE 0.52 → 1.10 %), with the final ones 0.55 → 0.85 % /
  0.69 → 0.96 % (position NRMSE 0.88 → 1.35 %, velocity 99.8 → 97.9 %); the free-motion stable inversion
  does not describe the link in contact;
* input shaping of the slide's speed ramps (``slide_shaper``, :class:`SpeedProfile`; the ramp time, the
  cruise window and the distance are kept): against the open-loop first mode (2.6 Hz) it made the unknown
  surface worse (ZV 4.40 %, ZVD 10.9 %, differentiator; the closed loop's oscillation is at ≈ 6 Hz, and the
  shaped ramp's steeper parts excite it), against the closed loop's 5–6 Hz it gained little (ZVD 5 Hz
  2.59 → 2.37 % with the differentiator, 1.67 → 1.64 % with the observer and μ̂, 0.69 → 0.66 % with the
  final defaults; ZV at 5.9 Hz 0.73 %). The known surface's path is the scenario's given ``y_d`` and is not
  shaped;
* re-anchoring eq. (17) on the estimated end-effector E instead of the controlled output (2.21 % against
  2.20 %), and the tool axis of the set point from ``q_e,d`` instead of the measured ``q_e`` (known surface,
  observer: no change of the oscillation);
* a 40 Hz observer (drive saturation), 10 / 30 Hz (no better than 20 Hz: 1.75 / 1.70 % against 1.67 %).

Nothing here reads plant state: only :class:`lambda_exu.sensors.SensorReading`.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field

import numpy as np

from control.estimation import EstimatorOptions
from control.force_laws import (
    ForceGainSchedule,
    JungParameters,
    VelocityGainSchedule,
    direction,
    make_force_law,
    motion_angle,
    path_rotation,
    tool_angle_beta,
    wrap_angle,
)
from control.models import ControllerModel, flexible_model
from control.position import PositionController, PositionGains, PositionOptions
from control.trajectory import blend7
from fem_data.errors import ParameterError
from lambda_exu.sensors import SensorReading

__all__ = [
    "SpeedProfile",
    "KnownSurfacePath",
    "ContactDetector",
    "ImpedanceOptions",
    "ImpedanceController",
    "PHASES",
]

#: phase codes of the controller's log
PHASES = {"approach": 0, "press": 1, "slide": 2, "hold": 3}


def _blend_integral(u: float) -> float:
    """∫₀ᵘ σ(w) dw of the 7th-order blend σ (:func:`control.trajectory.blend7`)."""
    u = min(max(u, 0.0), 1.0)
    return u**5 * (7.0 - 14.0 * u + 10.0 * u * u - 2.5 * u**3)


#: impulse sequences (times in half periods of the shaped mode, amplitudes) of the input shapers
_SHAPERS = {"none": ((0.0,), (1.0,)), "zv": ((0.0, 1.0), (0.5, 0.5)), "zvd": ((0.0, 1.0, 2.0), (0.25, 0.5, 0.25))}


@dataclass(frozen=True)
class SpeedProfile:
    """A rest-to-rest motion along a path: smooth ramp up, constant speed, smooth ramp down.

    The speed ramps follow the 7th-order blend σ (C³ position), so the distance covered by each ramp is
    ``speed · ramp / 2``.

    With ``shaper`` (input shaping against one lightly damped mode of ``shaper_hz``; Singer & Seering 1990),
    the profile is the convolution of a base profile with the shaper's impulses (ZV: ½, ½ at 0 and half a
    period Δ; ZVD: ¼, ½, ¼ at 0, Δ, 2Δ), whose base ramp is shortened by the shaper's span (Δ or 2Δ) so that the
    shaped ramp still lasts ``ramp``, the constant-speed part is the same window ``[ramp, ramp + cruise_time]``
    and the distance the same ``length``: only the shape of the speed inside the ramps changes, so that the
    acceleration has no energy at ``shaper_hz`` (no residual oscillation of an undamped mode at that
    frequency after each ramp).

    Attributes
    ----------
    speed : float
        Cruise speed in m/s.
    length : float
        Distance in m (>= speed · ramp, or 0: no motion, a pure press).
    ramp : float
        Duration of each speed ramp in s.
    shaper : {"none", "zv", "zvd"}
        Input shaper of the ramps.
    shaper_hz : float
        Frequency of the shaped mode in Hz (its span ``1/(2 f)`` per step must be shorter than ``ramp``).
    """

    speed: float
    length: float
    ramp: float = 0.15
    shaper: str = "none"
    shaper_hz: float = 2.6

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ParameterError("speed", self.speed, "> 0 m/s")
        if not self.ramp > 0:
            raise ParameterError("ramp", self.ramp, "> 0 s")
        if self.length != 0 and not self.length >= self.speed * self.ramp:
            raise ParameterError("length", self.length, f">= speed * ramp = {self.speed * self.ramp:g} m")
        if self.shaper not in _SHAPERS:
            raise ParameterError("shaper", self.shaper, f"one of {sorted(_SHAPERS)}")
        if self.shaper != "none":
            if not self.shaper_hz > 0:
                raise ParameterError("shaper_hz", self.shaper_hz, "> 0 Hz")
            if not self.span < self.ramp:
                raise ParameterError("shaper_hz", self.shaper_hz, f"a span {self.span:.3g} s shorter than the ramp")

    @property
    def span(self) -> float:
        """Time from the shaper's first to its last impulse in s (0 without a shaper)."""
        times = _SHAPERS[self.shaper][0]
        return times[-1] * 0.5 / self.shaper_hz if self.shaper != "none" else 0.0

    @property
    def cruise_time(self) -> float:
        """Time at constant speed in s."""
        if self.length == 0:
            return 0.0
        return (self.length - self.speed * self.ramp) / self.speed

    @property
    def duration(self) -> float:
        """Total time in s (0 for no motion)."""
        if self.length == 0:
            return 0.0
        return 2.0 * self.ramp + self.cruise_time

    def sample(self, tau: float) -> tuple[float, float, float]:
        """Distance (m), speed (m/s) and acceleration (m/s²) at ``tau`` s after the start."""
        if self.shaper == "none" or self.length == 0:
            return self._sample_blend(tau, self.ramp, self.cruise_time)
        times, amps = _SHAPERS[self.shaper]
        half = 0.5 / self.shaper_hz
        ramp = self.ramp - self.span
        cruise = self.cruise_time + self.span
        s = v = a = 0.0
        for tk, ak in zip(times, amps, strict=True):
            sk, vk, acc = self._sample_blend(tau - tk * half, ramp, cruise)
            s, v, a = s + ak * sk, v + ak * vk, a + ak * acc
        return s, v, a

    def _sample_blend(self, tau: float, T: float, Tc: float) -> tuple[float, float, float]:
        """The unshaped profile with ramp ``T`` and cruise ``Tc`` (s) at ``tau``."""
        v = self.speed
        if tau <= 0.0 or self.length == 0:
            return 0.0, 0.0, 0.0
        if tau < T:
            s0, s1, _, _ = blend7(tau / T)
            return v * T * _blend_integral(tau / T), v * float(s0), v * float(s1) / T
        if tau < T + Tc:
            return v * T / 2 + v * (tau - T), v, 0.0
        if tau < 2 * T + Tc:
            u = (tau - T - Tc) / T
            s0, s1, _, _ = blend7(1.0 - u)
            dist = v * T / 2 + v * Tc + v * T * (0.5 - _blend_integral(1.0 - u))
            return dist, v * float(s0), -v * float(s1) / T
        return self.length, 0.0, 0.0


@dataclass(frozen=True, eq=False)
class KnownSurfacePath:
    """The desired contact-point path on a known flat surface (the known-surface ``y_d`` of Fig. 4).

    Rest at ``tip_start`` until ``t_start``; approach along a straight line to ``contact_start`` on the surface in
    ``approach_time`` (7th-order blend, the press depth's feed-forward ramps with it); press for ``settle``;
    slide along ``tangent`` with ``profile``; then hold.

    Attributes
    ----------
    tip_start : ndarray, shape (2,)
        Contact point (unloaded tool tip) at the start, m.
    contact_start : ndarray, shape (2,)
        Where the tip meets the surface, m.
    tangent : ndarray, shape (2,)
        Unit direction of the slide along the surface.
    profile : SpeedProfile
        The slide.
    t_start, approach_time, settle : float
        In s.
    """

    tip_start: np.ndarray
    contact_start: np.ndarray
    tangent: np.ndarray
    profile: SpeedProfile
    t_start: float = 0.05
    approach_time: float = 0.4
    settle: float = 0.3

    def __post_init__(self) -> None:
        object.__setattr__(self, "tip_start", np.asarray(self.tip_start, dtype=float).reshape(2))
        object.__setattr__(self, "contact_start", np.asarray(self.contact_start, dtype=float).reshape(2))
        t = np.asarray(self.tangent, dtype=float).reshape(2)
        object.__setattr__(self, "tangent", t / np.linalg.norm(t))

    @property
    def t_press(self) -> float:
        """End of the approach in s."""
        return self.t_start + self.approach_time

    @property
    def t_slide(self) -> float:
        """Start of the slide in s."""
        return self.t_press + self.settle

    @property
    def t_slide_end(self) -> float:
        """End of the slide in s."""
        return self.t_slide + self.profile.duration

    def approach_fraction(self, t: float) -> float:
        """σ of the approach at ``t`` (0 before, 1 after)."""
        return float(blend7((t - self.t_start) / self.approach_time)[0])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired contact point, its velocity and acceleration at ``t`` (m, m/s, m/s²)."""
        if t < self.t_press:
            T = self.approach_time
            s0, s1, s2, _ = blend7((t - self.t_start) / T)
            d = self.contact_start - self.tip_start
            inside = 0.0 < (t - self.t_start) / T < 1.0
            return (self.tip_start + float(s0) * d, (float(s1) / T * d) if inside else np.zeros(2),
                    (float(s2) / T**2 * d) if inside else np.zeros(2))
        dist, v, a = self.profile.sample(t - self.t_slide)
        return self.contact_start + dist * self.tangent, v * self.tangent, a * self.tangent

    def phase(self, t: float) -> str:
        """``"approach"``, ``"press"``, ``"slide"`` or ``"hold"`` at ``t``."""
        if t < self.t_press:
            return "approach"
        if t < self.t_slide:
            return "press"
        if t < self.t_slide_end:
            return "slide"
        return "hold"


class ContactDetector:
    """Contact from the measured tool force, with hysteresis and a persistence count (robust to noise).

    Contact is declared when the (low-passed) force exceeds ``on`` for ``samples`` consecutive samples and
    released when it stays below ``off`` for as many.

    Parameters
    ----------
    on, off : float
        Thresholds in N (``off < on``). Choose ``on`` several standard deviations of the filtered sensor noise
        above zero (defaults 0.1 N / 0.05 N: for a 1 N task and up to ~0.03 N sensor noise).
    samples : int
        Persistence in samples.
    """

    def __init__(self, on: float = 0.1, off: float = 0.05, samples: int = 5):
        if not 0.0 < off < on:
            raise ParameterError("contact.off", off, f"in (0, on = {on:g}) N")
        if not (isinstance(samples, int) and samples >= 1):
            raise ParameterError("contact.samples", samples, "an integer >= 1")
        self.on, self.off, self.samples = float(on), float(off), samples
        self.reset()

    def reset(self) -> None:
        self.in_contact = False
        self._count = 0

    def update(self, f: float) -> bool:
        """Feed one filtered force sample (N); returns whether the tool is in contact."""
        crossing = (f < self.off) if self.in_contact else (f > self.on)
        self._count = self._count + 1 if crossing else 0
        if self._count >= self.samples:
            self.in_contact = not self.in_contact
            self._count = 0
        return self.in_contact


@dataclass(frozen=True)
class ImpedanceOptions:
    """Options of :class:`ImpedanceController` (SI units).

    Attributes
    ----------
    force_filter_hz : float
        First-order low-pass of the force sensor in Hz for the force laws and the contact-force estimate.
        100 Hz (1.6 ms lag) lets the faster ``P_j`` defaults act; measured with the flexible controller
        (observer, friction estimate, P_j = 4 on the unknown surface): 30 / 100 / 150 / 200 Hz gave force NRMSE
        1.49 / 1.03 / 1.04 / 1.05 %. With sensor noise the laws see more of it than at 30 Hz.
    detector_filter_hz : float
        First-order low-pass of the force sensor in Hz for the contact detector (30 Hz: no false contact with
        0.03 N noise, tested).
    qe_filter_hz : float
        First-order low-pass in Hz of the part of ``q_e`` the quasi-static model misses, added to ``q_e,d``
        (flexible model, :meth:`ImpedanceController._elastic_setpoint`).
    theta_samples : int
        Samples between the two contact-point positions of eq. (13).
    theta_time_constant : float
        Time constant in s of the low-pass on θ (unknown surface).
    theta_min_speed : float
        θ is updated only while the commanded speed exceeds this fraction of ``v_d`` (-).
    approach_speed : float
        Unknown surface: speed along the tool axis toward the surface until contact, m/s.
    approach_ramp : float
        Time in s of the smooth ramp of the approach speed.
    settle : float
        Unknown surface: press time after the first contact before sliding, s.
    velocity_gains : VelocityGainSchedule
        ``A_n`` of eqs. (16)/(18).
    known_gains, unknown_gains : ForceGainSchedule or None
        ``P_j`` of eqs. (15)/(17) (paper's law); None: the defaults.
    jung : JungParameters
        The baseline's parameters.
    contact_on, contact_off : float
        Detector thresholds in N.
    contact_samples : int
        Detector persistence in samples.
    max_depth : float
        Largest commanded press depth δ in m (keeps the tool off its safety stop, stroke 0.03 m).
    elastic_rate : bool
        Pass the rate of ``q_e,d`` (finite differences) to the ``K_E`` feedback (else 0).
    elastic_feedforward : bool
        Flexible model: the dynamic elastic feed-forward of the planned slide
        (:meth:`ImpedanceController._plan_slide`). Off by default: the free-motion stable inversion does not
        hold in contact (measured with the defaults: force NRMSE known 0.55 → 0.85 %, unknown 0.69 → 0.96 %;
        module docstring).
    compensate_contact_force : bool
        Add the estimated contact force to the model of eq. (6) in the position law
        (:meth:`ImpedanceController._contact_compensation`); False: eq. (10) as is.
    friction_estimate : float
        ``μ̂``, the Coulomb coefficient assumed for the surface in the contact-force estimate
        (:meth:`ImpedanceController._contact_force_estimate`); 0: frictionless. Default 0.1, the SPEC wall's.
    friction_velocity : float
        Regularization speed ``v_reg`` in m/s of the assumed friction, ``tanh(|v_p| / v_reg)`` of the planned
        contact-point speed ``v_p``.
    slide_shaper : {"none", "zv", "zvd"}
        Unknown surface: input shaper of the slide's speed ramps (:class:`SpeedProfile`; the ramp time, the
        cruise window and the distance are unchanged). Off by default (measured in the module docstring).
    slide_shaper_hz : float
        Frequency in Hz the shaper cancels.
    """

    force_filter_hz: float = 100.0
    qe_filter_hz: float = 0.5
    theta_samples: int = 10
    theta_time_constant: float = 0.05
    theta_min_speed: float = 0.5
    approach_speed: float = 0.05
    approach_ramp: float = 0.2
    settle: float = 0.3
    velocity_gains: VelocityGainSchedule = field(default_factory=VelocityGainSchedule)
    known_gains: ForceGainSchedule | None = None
    unknown_gains: ForceGainSchedule | None = None
    jung: JungParameters = field(default_factory=JungParameters)
    contact_on: float = 0.1
    contact_off: float = 0.05
    contact_samples: int = 5
    max_depth: float = 0.02
    compensate_contact_force: bool = True
    elastic_rate: bool = True
    elastic_feedforward: bool = False
    friction_estimate: float = 0.1
    friction_velocity: float = 0.003
    detector_filter_hz: float = 30.0
    slide_shaper: str = "none"
    slide_shaper_hz: float = 5.0

    def __post_init__(self) -> None:
        for name in ("force_filter_hz", "detector_filter_hz", "qe_filter_hz", "theta_time_constant", "approach_speed",
                     "approach_ramp", "max_depth", "friction_velocity"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), "> 0")
        if not (isinstance(self.theta_samples, int) and self.theta_samples >= 1):
            raise ParameterError("impedance.theta_samples", self.theta_samples, "an integer >= 1")
        if not self.settle >= 0:
            raise ParameterError("impedance.settle", self.settle, ">= 0 s")
        if not 0.0 <= self.friction_estimate < 1.0:
            raise ParameterError("impedance.friction_estimate", self.friction_estimate, "in [0, 1)")


def _lowpass_coefficient(hz: float, dt: float) -> float:
    """Exact discretization of a first-order low-pass: ``y ← y + a (u − y)``, ``a = 1 − exp(−2π f dt)``."""
    return 1.0 - math.exp(-2.0 * math.pi * hz * dt)


class ImpedanceController:
    """Hybrid force/position controller: the impedance part in front of the position controller (Fig. 4).

    A :class:`lambda_exu.sensors.Controller` (``sample_time`` + ``__call__(reading) -> [F1, F2]``).

    Parameters
    ----------
    model : ControllerModel
        Rigid or flexible controller model (:func:`control.models.controller_model`).
    f_d : float
        Desired tool force in N (along the tool axis, what the force sensor measures).
    known_path : KnownSurfacePath, optional
        Known surface (eqs. 14–16): the desired contact-point path. Exactly one of ``known_path`` and ``v_d``.
    known_normal : ndarray, shape (2,), optional
        Known surface: its outward unit normal (toward the robot); default: the normal of the path's
        tangent (the normal of the tangent pointing against the tool axis).
    v_d : float, optional
        Unknown surface (eqs. 17–19): the sliding speed in m/s.
    slide_length : float
        Unknown surface: distance to slide in m.
    slide_ramp : float
        Unknown surface: duration of the speed ramps in s (:class:`SpeedProfile`).
    slide_direction : float
        Unknown surface: initial guess of the sliding direction, angle against +x in rad (θ is then measured).
    force_law : {"paper", "jung"}
        The force law (:mod:`control.force_laws`).
    options : ImpedanceOptions, optional
    position_gains : PositionGains, optional
        Gains of eq. (10); default those of :class:`~control.position.PositionController`.
    position_options : PositionOptions, optional
    start : ndarray, shape (2,), optional
        End-effector position at rest at the start (for the position controller's gains), m; default the
        rigid pose of ``model.robot.s_nominal``.
    sample_time : float, optional
        Default ``model.robot.sample_time``.
    estimator_options : EstimatorOptions, optional
        Options of the position controller's state estimator; default the two-state model-based rate observer
        for ``q̇_e`` (``EstimatorOptions(rate="observer", observer_disturbance=False)``, module docstring).

    Attributes
    ----------
    position : PositionController
        The position controller of eq. (10) (its ``trajectory`` is unused: the set point comes from here).
    log : dict of list
        Per sample: ``t``, ``phase``, ``contact`` (detected), ``force`` (filtered, N), ``beta``, ``theta`` (rad),
        ``depth`` (m, press depth δ, known surface), ``E_desired`` (m), ``x_contact_desired`` (m, known) ...
    """

    def __init__(self, model: ControllerModel, f_d: float, known_path: KnownSurfacePath | None = None,
                 known_normal: np.ndarray | None = None,
                 v_d: float | None = None, slide_length: float = 0.2, slide_ramp: float = 0.15,
                 slide_direction: float = 0.0,
                 force_law: str = "paper", options: ImpedanceOptions | None = None,
                 position_gains: PositionGains | None = None, position_options: PositionOptions | None = None,
                 start: np.ndarray | None = None, sample_time: float | None = None,
                 estimator_options: EstimatorOptions | None = None):
        if (known_path is None) == (v_d is None):
            raise ParameterError("known_path/v_d", (known_path, v_d), "exactly one of them (known or unknown surface)")
        if not f_d > 0:
            raise ParameterError("f_d", f_d, "> 0 N")
        self.options = opt = options or ImpedanceOptions()
        robot = model.robot
        self.robot = robot
        self.sample_time = float(robot.sample_time if sample_time is None else sample_time)
        self.f_d = float(f_d)
        self.k = robot.tool.stiffness
        self.l0 = robot.tool.free_length
        self.known_path = known_path
        self.known = known_path is not None
        self.known_normal = None
        if self.known:
            if known_normal is None:
                tng = known_path.tangent
                tool = known_path.contact_start - known_path.tip_start
                known_normal = np.array([-tng[1], tng[0]])
                if float(known_normal @ tool) > 0:
                    known_normal = -known_normal
            known_normal = np.asarray(known_normal, dtype=float).reshape(2)
            self.known_normal = known_normal / np.linalg.norm(known_normal)
        if v_d is not None and not v_d > 0:
            raise ParameterError("v_d", v_d, "> 0 m/s")
        self.v_d = None if v_d is None else float(v_d)
        self.profile = None if v_d is None else SpeedProfile(float(v_d), float(slide_length), float(slide_ramp),
                                                             opt.slide_shaper, opt.slide_shaper_hz)
        self.slide_direction = float(slide_direction)
        laws = {"paper": {"known": opt.known_gains, "unknown": opt.unknown_gains}, "jung": {"parameters": opt.jung}}
        if force_law not in laws:
            raise ParameterError("force_law", force_law, "one of 'paper', 'jung'")
        law_opts = {k: v for k, v in laws[force_law].items() if v is not None}
        self.force_law = make_force_law(force_law, self.k, self.f_d, depth_limits=(-opt.max_depth, opt.max_depth),
                                        **law_opts)
        if start is None:
            from lambda_exu.kinematics import rigid_pose

            start = rigid_pose(robot, *robot.s_nominal).E
        self._start = np.asarray(start, dtype=float).reshape(2)
        if estimator_options is None:
            # the two-state rate observer (contact force in the reported acceleration): the differentiator's
            # 5.6 ms lag leaves the ~6 Hz zero dynamics of the mu-output lightly damped in contact, and the
            # observer's disturbance state (the position controller's default) rings with the known-surface law
            # (module docstring, measured)
            estimator_options = EstimatorOptions(rate="observer", observer_disturbance=False)
        self.position = PositionController(model, _FixedPoint(self._start), gains=position_gains,
                                           options=position_options, sample_time=self.sample_time,
                                           estimator_options=estimator_options)
        self.model = self.position.model  # with the output weight μ
        self.flexible = self.model.flexible
        self.mu = float(self.model.output_weight) if self.flexible else 1.0
        mode = flexible_model(robot).inertia.mode
        self.r = float(mode.tip_slope) if self.flexible else 0.0
        self.u_E = np.asarray(mode.u_E, dtype=float)
        self._mode = mode
        self._force_limits = np.array([robot.slider1.force_limit, robot.slider2.force_limit])
        params = inspect.signature(self.position.desired_acceleration).parameters
        self._law_has_qe_d = "qe_d" in params
        dt = self.sample_time
        self._a_force = _lowpass_coefficient(opt.force_filter_hz, dt)
        self._a_detect = _lowpass_coefficient(opt.detector_filter_hz, dt)
        self._a_qe = _lowpass_coefficient(opt.qe_filter_hz, dt)
        self._a_static = _lowpass_coefficient(20.0, dt)
        self._a_theta = 1.0 - math.exp(-dt / opt.theta_time_constant)
        self.detector = ContactDetector(opt.contact_on, opt.contact_off, opt.contact_samples)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Start again (filters, detector, force law, set point, log)."""
        self.position.reset()
        self.detector.reset()
        self.force_law.reset()
        self._f = 0.0
        self._f_detect = 0.0
        self._qe_bar = 0.0  # q_e,d, the elastic set point (m)
        self._qe_static = None  # low-passed quasi-static q_e of the contact force and the commanded motion
        self._qe_residual = 0.0  # low-passed q_e - quasi-static q_e
        self._qe_prev = None
        self._qe_rate = 0.0  # its rate, m/s
        self._ff = None
        self._ff_path = None
        if self.known and self.flexible:
            path = self.known_path
            from lambda_exu.kinematics import rigid_pose

            pose = rigid_pose(self.robot, *self.robot.s_nominal)
            d0 = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])
            E0 = path.contact_start - (self.l0 - self.f_d / self.k) * d0
            self._plan_slide(E0, path.tangent, path.profile, path.t_slide)
        self._Q_contact = None
        self._v_path = None
        self._setpoint = None
        self._tips: list[np.ndarray] = []
        self._theta = math.pi / 2 - self.slide_direction
        if self.known:
            t = self.known_path.tangent
            self._theta = math.atan2(t[0], t[1])
        self._t_contact = None
        self._depth_prev = None
        self._x_ref = None
        self._slide_planned = False
        self._E_now = None
        keys = ("t", "phase", "contact", "force", "beta", "theta", "depth", "E_desired", "x_contact_desired",
                "v_command", "E_estimate", "q_e", "q_e_desired")
        self.log: dict[str, list] = {k: [] for k in keys}

    @property
    def t_first_contact(self) -> float | None:
        """Time of the first detected contact in s (None: none yet)."""
        return self._t_contact

    def slide_window(self) -> tuple[float, float] | None:
        """Start and end of the slide (the commanded motion along the surface) in s; None before contact
        (unknown surface)."""
        if self.known:
            return self.known_path.t_slide, self.known_path.t_slide_end
        if self._t_contact is None:
            return None
        t0 = self._t_contact + self.options.settle
        return t0, t0 + self.profile.duration

    def cruise_window(self) -> tuple[float, float] | None:
        """The constant-speed part of the slide in s (None as :meth:`slide_window`)."""
        w = self.slide_window()
        if w is None:
            return None
        prof = self.known_path.profile if self.known else self.profile
        return w[0] + prof.ramp, w[0] + prof.ramp + prof.cruise_time

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log as arrays (one row per controller sample)."""
        return {k: np.asarray(v) for k, v in self.log.items()}

    # ------------------------------------------------------------------ the sample
    def __call__(self, reading: SensorReading) -> np.ndarray:
        """Drive forces ``u = [F1, F2]`` in N (unsaturated; the plant saturates and reports)."""
        pc = self.position
        state = pc.estimator.update(reading)
        terms = pc.model.evaluate(state.q_i, state.q_i_dot)
        pc.last_state, pc.last_terms = state, terms
        t = float(state.t)
        q_i, q_i_dot = state.q_i, state.q_i_dot
        n_i = self.model.n_i
        alpha1 = float(terms.q[n_i])
        alpha1_dot = float(terms.q_dot[n_i])
        q_e = float(q_i[2]) if self.flexible else 0.0
        q_e_dot = float(q_i_dot[2]) if self.flexible else 0.0
        self._q_e, self._q_e_dot = q_e, q_e_dot
        x_out = terms.x
        x_out_dot = terms.J @ q_i_dot
        # E from the controlled output: E = x_mu + (1 - mu) R(alpha1) u_E q_e  (mu = 1: E itself)
        c1, s1 = math.cos(alpha1), math.sin(alpha1)
        R1 = np.array([[c1, -s1], [s1, c1]])
        dR1 = np.array([[-s1, -c1], [c1, -s1]])
        E = x_out + (1.0 - self.mu) * (R1 @ self.u_E) * q_e
        E_dot = x_out_dot + (1.0 - self.mu) * (R1 @ self.u_E * q_e_dot + alpha1_dot * (dR1 @ self.u_E) * q_e)
        self._E_now = E
        # force, contact, angles
        f_raw = float(reading.force)
        self._f += self._a_force * (f_raw - self._f)
        self._f_detect += self._a_detect * (f_raw - self._f_detect)
        f = self._f
        was = self.detector.in_contact
        contact = self.detector.update(self._f_detect)
        if contact and not was and self._t_contact is None:
            self._t_contact = t
            if not self.known:
                self.force_law.on_contact(self._approach_speed(t))
        beta = tool_angle_beta(alpha1, q_e, self.r)
        d = direction(beta)
        self._d = d
        # u for the set point computed at the previous sample (x'_d(t) = g(..., t - dt))
        if self._setpoint is None:
            self._setpoint = (x_out.copy(), np.zeros(2), np.zeros(2), q_e, 0.0)
        u = self._law(terms, q_i, q_i_dot, *self._setpoint)
        self._J_E = self._end_effector_jacobian(terms, alpha1, q_e)
        self._Q_contact = self._J_E.T @ self._contact_force_estimate() if f > 0.0 else np.zeros(self.model.n_i)
        if self.options.compensate_contact_force and f > 0.0:
            u = u - self._contact_compensation(terms, self._Q_contact)
        report = getattr(pc.estimator, "set_acceleration", None) if self.flexible else None
        if report is not None:
            # the estimator's rate observer predicts q_e with the model's acceleration: include the contact force
            u_sat = np.clip(u, -self._force_limits, self._force_limits)
            report(float(np.linalg.solve(terms.M_bar, terms.f_bar + terms.B_bar @ u_sat + self._Q_contact)[2]))
        compression = min(max(f / self.k, 0.0), self.l0)
        tip = E + (self.l0 - compression) * d
        self._tips.append(tip)
        if len(self._tips) > self.options.theta_samples + 1:
            self._tips.pop(0)
        t_next = t + self.sample_time
        if self.known:
            sp, phase, depth, x_c = self._known_setpoint(terms, t_next, f, d, E, E_dot, alpha1, tip)
        else:
            sp, phase, depth, x_c = self._unknown_setpoint(terms, t, t_next, f, d, x_out, E_dot, alpha1)
        self._setpoint = sp
        log = self.log
        log["t"].append(t)
        log["phase"].append(PHASES[phase])
        log["contact"].append(contact)
        log["force"].append(f)
        log["beta"].append(beta)
        log["theta"].append(self._theta)
        log["depth"].append(depth)
        log["E_desired"].append(self._E_desired)
        log["x_contact_desired"].append(x_c)
        log["v_command"].append(sp[1])
        log["E_estimate"].append(E)
        log["q_e"].append(q_e)
        log["q_e_desired"].append(self._qe_bar)
        return u

    def _law(self, terms, q_i, q_i_dot, x_d, xd_dot, xd_ddot, qe_d, qed_d) -> np.ndarray:
        """Eq. (10) of the position controller for the given set point (desired output, its rates, q_e,d)."""
        pc = self.position
        if self._law_has_qe_d:
            v = pc.desired_acceleration(terms, q_i, q_i_dot, x_d, xd_dot, xd_ddot, qe_d, qed_d)
        else:  # a position controller without an elastic set point: K_E acts on q_e - q_e,d anyway
            v = pc.desired_acceleration(terms, q_i, q_i_dot, x_d, xd_dot, xd_ddot)
            if self.flexible:
                v = v + pc.gains.K_E @ np.array([qe_d, qed_d])
        return pc.input_for(terms, v)

    def _contact_force_estimate(self) -> np.ndarray:
        """Force of the surface on the tool from the measured (filtered) tool force, N, shape (2,).

        ``F_c = N (n̂ + μ̂ w)`` with ``n̂`` the surface normal (the known one, or the normal of the estimated
        direction of motion θ), ``w = −tanh(|v_p| / v_reg) t̂_p`` the direction of the sliding friction
        against the planned motion ``v_p`` of the contact point (``t̂_p`` its direction in the surface
        plane), ``μ̂`` = ``friction_estimate`` and ``N`` from the measured axial force ``f = −F_c · d``.
        """
        # plain floats: a handful of 2-vector operations cost less than numpy's per-call overhead
        n0, n1 = self._normal_estimate().tolist()
        d0, d1 = self._d.tolist()
        mu = self.options.friction_estimate
        v_p = self._v_path
        g0, g1 = n0, n1  # n_hat + mu w
        if mu > 0.0 and v_p is not None:
            p0, p1 = v_p.tolist()
            vn = p0 * n0 + p1 * n1
            t0, t1 = p0 - vn * n0, p1 - vn * n1
            speed = math.hypot(t0, t1)
            if speed > 1e-12:
                c = -mu * math.tanh(speed / self.options.friction_velocity) / speed
                g0, g1 = n0 + c * t0, n1 + c * t1
        scale = self._f / max(-(d0 * g0 + d1 * g1), 0.2)
        return np.array([scale * g0, scale * g1])

    def _end_effector_jacobian(self, terms, alpha1: float, q_e: float) -> np.ndarray:
        """``J_E = ∂E/∂q_i`` (2 × n_i): the output's J plus, for the flexible model, the (1 − μ) Δ part."""
        J = terms.J
        if not self.flexible:
            return J
        n_i = self.model.n_i
        dalpha = terms.J_c[n_i]
        c1, s1 = math.cos(alpha1), math.sin(alpha1)
        ux, uy = self.u_E
        dR_u = np.array([-s1 * ux - c1 * uy, c1 * ux - s1 * uy])
        R_u = np.array([c1 * ux - s1 * uy, s1 * ux + c1 * uy])
        return J + (1.0 - self.mu) * (np.outer(dR_u * q_e, dalpha) + np.outer(R_u, [0.0, 0.0, 1.0]))

    def _contact_compensation(self, terms, Q: np.ndarray) -> np.ndarray:
        """Drive forces (N) that cancel the estimated contact force in the model's eq. (6).

        The model of eqs. (5)–(9) has no contact force; with it, ``M̄ q̈_i = f̄ + B̄ u + Q``, ``Q = J_Eᵀ F_c``
        (:meth:`_contact_force_estimate`). Feedback linearization with the same left inverse as eq. (10) then
        needs ``u − (J M̄⁻¹ B̄)⁻¹ J M̄⁻¹ Q``; this returns the subtracted term.
        """
        JM = terms.J @ np.linalg.inv(terms.M_bar)
        return np.linalg.solve(JM @ terms.B_bar, JM @ Q)

    def _elastic_setpoint(self, terms, xd_ddot: np.ndarray, t_next: float | None = None) -> float:
        """The elastic set point ``q_e,d`` in m (flexible model; 0 for the rigid one); sets its rate too.

        Quasi-static: the q_e row of eq. (5) with ``q̈_e = q̇_e = 0`` under the estimated contact force and the
        commanded acceleration (``q̈_s`` from ``J_s q̈_s = ẍ'_d − J̇ q̇_i``),
        ``q_e* = q_e + (f̄_e + d_e q̇_e + Q_e − M̄_es q̈_s) / k_e``, low-passed at 20 Hz, plus the slowly
        (``qe_filter_hz``) low-passed rest ``q_e − q_e*`` (what the one-mode model misses). During a planned
        slide with the elastic feed-forward (:meth:`_plan_slide`), the inertial part comes from its dynamic
        table instead (``M̄_es q̈_s`` is dropped here and the table's ``q_e,ff(t)`` added).
        """
        if not self.flexible:
            return 0.0
        mode = self._mode
        k_e = mode.modal_stiffness
        d_e = self.robot.long_link.damping_beta * k_e
        M_bar, f_bar = terms.M_bar, terms.f_bar
        Q_e = float(self._Q_contact[2]) if self._Q_contact is not None else 0.0
        q_ff, qd_ff = 0.0, 0.0
        ff = self._ff_sample(t_next) if t_next is not None else None
        if ff is not None:
            q_ff, qd_ff = ff[3], ff[4]
            inertial = 0.0
        else:
            try:
                qdd_s = np.linalg.solve(terms.J[:, :2], np.asarray(xd_ddot, dtype=float) - terms.J_dot_q_dot)
            except np.linalg.LinAlgError:
                qdd_s = np.zeros(2)
            inertial = float(M_bar[2, :2] @ qdd_s)
        q_star = self._q_e + (float(f_bar[2]) + d_e * self._q_e_dot + Q_e - inertial) / k_e - q_ff
        if self._qe_static is None:
            self._qe_static = q_star
        self._qe_static += self._a_static * (q_star - self._qe_static)
        self._qe_residual += self._a_qe * ((self._q_e - q_ff - self._qe_static) - self._qe_residual)
        q_slow = self._qe_static + self._qe_residual
        rate = 0.0 if self._qe_prev is None else (q_slow - self._qe_prev) / self.sample_time
        self._qe_prev = q_slow
        self._qe_rate = (rate + qd_ff) if self.options.elastic_rate else 0.0
        return q_slow + q_ff

    def _plan_slide(self, E_start: np.ndarray, t_hat: np.ndarray, profile: SpeedProfile, t0: float) -> None:
        """Flexible model: the dynamic elastic feed-forward (:class:`control.feedforward.ElasticFeedforward`,
        stable inversion on the model) of the planned straight slide of E from ``E_start`` along ``t_hat`` with
        ``profile`` from ``t0`` (s). Without the module, or on failure, the quasi-static set point is used."""
        self._ff = None
        if not (self.flexible and self.options.elastic_feedforward and profile.length > 0):
            return
        try:
            from control.feedforward import ElasticFeedforward

            self._ff_path = _StraightPath(E_start, t_hat, profile, t0)
            self._ff = ElasticFeedforward(self.model, self._ff_path, self.mu, self.sample_time)
        except Exception:  # noqa: BLE001 - the feed-forward is an improvement, not a requirement
            self._ff = None

    def _ff_sample(self, t: float):
        """The feed-forward table at ``t`` or None outside it."""
        ff = self._ff
        if ff is None or not (ff.t[0] <= t <= ff.t[-1]):
            return None
        return ff.sample(t)

    def _ff_corrections(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and acceleration of ``−(1 − μ) Δ(q_e,ff)`` from the table (m/s, m/s²), zeros outside it."""
        ff = self._ff_sample(t)
        if ff is None:
            return np.zeros(2), np.zeros(2)
        _, v, a = self._ff_path.sample(t)
        return ff[1] - v, ff[2] - a

    def _normal_estimate(self) -> np.ndarray:
        """Unit surface normal toward the robot: the known one, or ⊥ to the direction of motion θ."""
        if self.known:
            return self.known_normal
        t_hat = direction(self._theta)
        n_hat = np.array([-t_hat[1], t_hat[0]])
        return n_hat if float(n_hat @ self._d) < 0 else -n_hat

    def _theta_update(self) -> None:
        """θ of eq. (13) from the contact point's motion over ``theta_samples``, low-passed."""
        if len(self._tips) <= self.options.theta_samples:
            return
        a, b = self._tips[0], self._tips[-1]
        if np.hypot(*(b - a)) < 1e-9:
            return
        theta_m = motion_angle(b, a)
        self._theta = wrap_angle(self._theta + self._a_theta * wrap_angle(theta_m - self._theta))

    def _output_setpoint(self, E_d: np.ndarray, alpha1: float) -> np.ndarray:
        """Desired controlled output ``x_μ,d`` for a desired end-effector position (flexible: minus the
        quasi-static deflection (1 − μ) Δ(α1, q_e,d))."""
        if not self.flexible:
            return E_d
        c1, s1 = math.cos(alpha1), math.sin(alpha1)
        return E_d - (1.0 - self.mu) * np.array([c1 * self.u_E[0] - s1 * self.u_E[1],
                                                  s1 * self.u_E[0] + c1 * self.u_E[1]]) * self._qe_bar

    def _velocity_correction(self, e_v: np.ndarray) -> np.ndarray:
        """``R(θ) A_n R(θ)ᵀ e_v`` of eqs. (16)/(18) (m/s)."""
        R = path_rotation(self._theta)
        A = self.options.velocity_gains.matrix(float(np.hypot(*e_v)))
        return R @ (A @ (R.T @ e_v))

    # ------------------------------------------------------------------ known surface, eqs. (14)-(16)
    def _known_setpoint(self, terms, t_next, f, d, E, E_dot, alpha1, tip):
        path = self.known_path
        x_c, v_c, a_c = path.sample(t_next)
        phase = path.phase(t_next)
        law = self.force_law
        if phase == "approach":
            depth = law.f_d / law.k * path.approach_fraction(t_next)
        elif law.name == "jung":
            depth = law.known_depth(f, self.sample_time)
        else:
            depth = law.known_depth(f)
        depth_rate = 0.0 if self._depth_prev is None else (depth - self._depth_prev) / self.sample_time
        self._depth_prev = depth
        if phase == "slide" and np.hypot(*E_dot) > 0.05:
            self._theta_update()
        # eq. (15), incremental: x'_d = x_d - l0 d + delta d
        E_d = x_c - (self.l0 - depth) * d
        E_d_dot = v_c + depth_rate * d
        # eq. (16): x'_d_dot = x_d_dot + R A_n R^T e_v
        self._v_path = v_c
        e_v = E_d_dot - E_dot
        xd_dot = E_d_dot + self._velocity_correction(e_v)
        self._E_desired = E_d
        self._qe_bar = self._elastic_setpoint(terms, a_c, t_next)
        dv, da = self._ff_corrections(t_next)
        sp = (self._output_setpoint(E_d, alpha1), xd_dot + dv, a_c + da, self._qe_bar, self._qe_rate)
        return sp, phase, depth, x_c

    # ------------------------------------------------------------------ unknown surface, eqs. (17)-(19)
    def _approach_speed(self, t: float) -> float:
        opt = self.options
        return opt.approach_speed * float(blend7(t / opt.approach_ramp)[0])

    def _unknown_setpoint(self, terms, t, t_next, f, d, x_out, E_dot, alpha1):
        opt = self.options
        dt = self.sample_time
        nan2 = np.full(2, np.nan)
        if self._x_ref is None:
            self._x_ref = x_out.copy()
        if self._t_contact is None:
            # approach along the tool axis at a (ramped) speed until contact is detected
            v_app = self._approach_speed(t_next)
            a_app = (v_app - self._approach_speed(t)) / dt
            xd_dot = v_app * d
            self._x_ref = self._x_ref + xd_dot * dt
            x_next = self._x_ref.copy()
            self._E_desired = x_next
            self._qe_bar = self._elastic_setpoint(terms, a_app * d)
            return (x_next, xd_dot, a_app * d, self._qe_bar, self._qe_rate), "approach", math.nan, nan2
        tau = t_next - self._t_contact - opt.settle
        _, v, a = self.profile.sample(tau)
        if tau <= 0:
            phase = "press"
        elif tau < self.profile.duration:
            phase = "slide"
        else:
            phase = "hold"
        if phase == "slide" and v > opt.theta_min_speed * self.v_d:
            self._theta_update()
        t_hat = direction(self._theta)
        if phase == "press" and tau + dt > 0 and not self._slide_planned:
            # the slide starts next sample: plan it (straight along the current direction estimate)
            self._slide_planned = True
            self._plan_slide(self._E_now, t_hat, self.profile, t_next)
        # eq. (19): e_v = v_d (sin th, cos th) - [v_x, v_y];  eq. (18): x'_d_dot = v_d t_hat + R A_n R^T e_v
        v_cmd = v * t_hat
        self._v_path = v_cmd
        xd_dot = v_cmd
        if v > 0:
            xd_dot = v_cmd + self._velocity_correction(v_cmd - E_dot)
        offset, rate = self.force_law.unknown_step(f, dt)
        if self.force_law.name == "jung":
            # position-based impedance: the set point integrates the press rate along d and the slide
            xd_dot = xd_dot + rate * d
            self._x_ref = self._x_ref + (v_cmd + rate * d) * dt
            x_next = self._x_ref.copy()
        else:
            # eq. (17) along the tool axis: the measured position (advanced over the sample) + (P_j/k) f_e;
            # across it the set point integrates the commanded slide (no drift from a steady disturbance)
            self._x_ref = self._x_ref + v_cmd * dt
            along = float((x_out + xd_dot * dt + offset * d - self._x_ref) @ d)
            x_next = self._x_ref + along * d
            self._x_ref = x_next.copy()
        self._E_desired = x_next
        self._qe_bar = self._elastic_setpoint(terms, a * t_hat, t_next)
        dv, da = self._ff_corrections(t_next)
        return (x_next, xd_dot + dv, a * t_hat + da, self._qe_bar, self._qe_rate), phase, math.nan, nan2


class _StraightPath:
    """A straight motion of E with a :class:`SpeedProfile` (for the elastic feed-forward)."""

    def __init__(self, start: np.ndarray, direction_: np.ndarray, profile: SpeedProfile, t_start: float):
        self.start = np.asarray(start, dtype=float)
        self.direction = np.asarray(direction_, dtype=float) / np.linalg.norm(direction_)
        self.profile = profile
        self.t_start = float(t_start)
        self.t_end = self.t_start + profile.duration

    def sample(self, t):
        if np.ndim(t) == 0:
            s, v, a = self.profile.sample(float(t) - self.t_start)
            return self.start + s * self.direction, v * self.direction, a * self.direction
        sva = np.array([self.profile.sample(float(x) - self.t_start) for x in np.asarray(t)])
        d = self.direction
        return (self.start + np.outer(sva[:, 0], d), np.outer(sva[:, 1], d), np.outer(sva[:, 2], d))


class _FixedPoint:
    """A stand-in trajectory (rest at one point) for the position controller's construction (its gains at
    the start pose); the impedance part provides the set point."""

    def __init__(self, x: np.ndarray):
        self.x = np.asarray(x, dtype=float)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.x.copy(), np.zeros(2), np.zeros(2)
