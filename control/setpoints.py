"""Setpoint sources: what the position law tracks at each sample, one frozen :class:`Setpoint` per sample.

* :class:`LineSetpoints`: a rest-to-rest line of E (:class:`control.trajectory.LineTrajectory`), with the
  flexible model's elastic feed-forward (:class:`control.feedforward.ElasticFeedforward`) when given;
* :class:`KnownSurfaceSetpoints`: the known surface, eqs. (14)–(16) (the contact-point path ``y_d`` of
  :class:`KnownSurfacePath`, the press depth from the force law);
* :class:`UnknownSurfaceSetpoints`: the unknown surface, eqs. (17)–(19) (only ``v_d`` and ``f_d``: approach
  along the tool axis, press, slide along the direction θ of eq. 13 with a :class:`SpeedProfile`).

The surface sources compute the set point for the **next** sample (eq. 14: ``x'_d(t + Δt)``) from this
sample's estimate; they read and write the impedance controller's per-sample state
(:class:`control.state.ImpedanceState`) that is passed to them, and hold none of their own. The force laws
and the decisions on eqs. (13), (15), (16), (18) are documented in :mod:`control.force_laws`; where and why the
surface sources depart from the paper, in :mod:`control.impedance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import NamedTuple

import numpy as np

from control.force_laws import (
    TOOL_NORMAL_COSINE_MIN,
    direction,
    motion_angle,
    path_rotation,
    tool_length,
    tool_normal_cosine,
    wrap_angle,
)
from control.models import solve_floats
from control.trajectory import blend7
from fem_data.errors import ParameterError

__all__ = ["Setpoint", "SpeedProfile", "KnownSurfacePath", "StraightPath", "LineSetpoints",
           "KnownSurfaceSetpoints", "UnknownSurfaceSetpoints", "SlideGovernor", "PHASES"]

#: phase codes of the impedance controller's log
PHASES = {"approach": 0, "press": 1, "slide": 2, "hold": 3}

#: :class:`SlideGovernor`: the drives' (low-passed) share of their limit from which the slide is slowed (-)
GOVERNOR_ONSET = 0.9
#: :class:`SlideGovernor`: the slowest rate of the slide's clock (-), reached at the drive limit
GOVERNOR_MIN_RATE = 0.2
#: :class:`SlideGovernor`: the time in ramp times for the clock's rate to change by 1 (``|ṙ| ≤ 1 / (3 T_ramp)``)
GOVERNOR_RATE_RAMPS = 3.0
#: the unknown surface's desired contact point (none): one read-only array shared by every sample
_NAN2 = np.full(2, np.nan)
_NAN2.flags.writeable = False
#: no feed-forward correction: (velocity, acceleration) pairs of zeros (SurfaceSetpoints._ff_corrections)
_NO_FF = ((0.0, 0.0), (0.0, 0.0))


def _array2(a: float, b: float, _empty=np.empty) -> np.ndarray:
    """``np.array([a, b])`` of two Python floats (the same float64 array; filled instead of converted from a
    list, which costs numpy's dtype and shape discovery: ≈ 0.17 against 0.29 µs)."""
    x = _empty(2)
    x[0] = a
    x[1] = b
    return x


def _array3(a: float, b: float, c: float, _empty=np.empty) -> np.ndarray:
    """``np.array([a, b, c])`` of three Python floats, as :func:`_array2`."""
    x = _empty(3)
    x[0] = a
    x[1] = b
    x[2] = c
    return x


class Setpoint(NamedTuple):
    """What the position law tracks at one sample (frozen).

    Attributes
    ----------
    x_d, xd_dot, xd_ddot : ndarray, shape (2,)
        Desired controlled output ``x_μ`` (the end-effector E for the rigid model or μ = 1), its velocity and
        acceleration in m, m/s, m/s².
    qe_d, qed_d : float
        Desired elastic coordinate and rate in m, m/s (flexible model; 0 otherwise).
    """

    x_d: np.ndarray
    xd_dot: np.ndarray
    xd_ddot: np.ndarray
    qe_d: float = 0.0
    qed_d: float = 0.0


#: ``Setpoint`` of a 5-tuple ``(x_d, xd_dot, xd_ddot, qe_d, qed_d)`` without the Python-level ``__new__`` (the
#: per-sample path; the same object)
_setpoint = partial(tuple.__new__, Setpoint)


def _sigma(u: float) -> float:
    """σ of the 7th-order blend (:func:`control.trajectory.blend7`) as a float: the same number, without the call
    outside ``(0, 1)`` where blend7 clips ``u`` and σ is exactly 0 or 1 (NaN and the inside: blend7 itself)."""
    if u >= 1.0:
        return 1.0
    if u <= 0.0:
        return 0.0
    return float(blend7(u)[0])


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
    shaper_hz2 : float
        With ``shaper = "zv"``: a second ZV stage against a second mode of this frequency in Hz (0: none). The
        impulses are the convolution of both ZV shapers (¼ each at 0, Δ₁, Δ₂, Δ₁ + Δ₂; Δ half a period), so the
        acceleration has no energy at either frequency; the span ``Δ₁ + Δ₂`` must be shorter than ``ramp``.
    """

    speed: float
    length: float
    ramp: float = 0.15
    shaper: str = "none"
    shaper_hz: float = 2.6
    shaper_hz2: float = 0.0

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
            if not self.shaper_hz2 >= 0 or (self.shaper_hz2 > 0 and self.shaper != "zv"):
                raise ParameterError("shaper_hz2", self.shaper_hz2, ">= 0 Hz (> 0 only with the 'zv' shaper)")
            if not self.span < self.ramp:
                raise ParameterError("shaper_hz", self.shaper_hz, f"a span {self.span:.3g} s shorter than the ramp")
        # what sample() needs at every call, computed once (the same operations): whether shaped, the (base)
        # profile's ramp and cruise, the impulses' delays and amplitudes; and the duration
        cruise = self.cruise_time
        if self.shaper == "none" or self.length == 0:
            plan = (False, self.ramp, cruise, ())
        else:
            half = 0.5 / self.shaper_hz
            times, amps = _SHAPERS[self.shaper]
            impulses = tuple((tk * half, ak) for tk, ak in zip(times, amps, strict=True))
            if self.shaper_hz2 > 0:  # the convolution with a second ZV stage
                half2 = 0.5 / self.shaper_hz2
                impulses = tuple((tk + dk, ak * bk) for tk, ak in impulses for dk, bk in ((0.0, 0.5), (half2, 0.5)))
            plan = (True, self.ramp - self.span, cruise + self.span, impulses)
        object.__setattr__(self, "_plan", plan)
        object.__setattr__(self, "_duration", 0.0 if self.length == 0 else 2.0 * self.ramp + cruise)

    @property
    def span(self) -> float:
        """Time from the shaper's first to its last impulse in s (0 without a shaper)."""
        if self.shaper == "none":
            return 0.0
        span = _SHAPERS[self.shaper][0][-1] * 0.5 / self.shaper_hz
        return span + (0.5 / self.shaper_hz2 if self.shaper_hz2 > 0 else 0.0)

    @property
    def cruise_time(self) -> float:
        """Time at constant speed in s."""
        if self.length == 0:
            return 0.0
        return (self.length - self.speed * self.ramp) / self.speed

    @property
    def duration(self) -> float:
        """Total time in s (0 for no motion)."""
        return self._duration

    def sample(self, tau: float) -> tuple[float, float, float]:
        """Distance (m), speed (m/s) and acceleration (m/s²) at ``tau`` s after the start."""
        shaped, ramp, cruise, impulses = self._plan
        if not shaped:
            return self._sample_blend(tau, ramp, cruise)
        s = v = a = 0.0
        for delay, ak in impulses:
            sk, vk, acc = self._sample_blend(tau - delay, ramp, cruise)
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
        # the three 2-vectors as floats for sample_floats, and the phases' times (the same sums as before)
        object.__setattr__(self, "_floats", (*self.tip_start.tolist(), *self.contact_start.tolist(),
                                             *self.tangent.tolist()))
        t_press = self.t_start + self.approach_time
        t_slide = t_press + self.settle
        object.__setattr__(self, "_times", (t_press, t_slide, t_slide + self.profile.duration))
        # sample_floats' two latest times and results: the known surface's set point samples the path at t_next
        # and at t, and at the next sample at that t_next again as its t (a pure function of t: the same floats)
        object.__setattr__(self, "_last", [None, None, None, None])

    @property
    def t_press(self) -> float:
        """End of the approach in s."""
        return self._times[0]

    @property
    def t_slide(self) -> float:
        """Start of the slide in s."""
        return self._times[1]

    @property
    def t_slide_end(self) -> float:
        """End of the slide in s."""
        return self._times[2]

    def approach_fraction(self, t: float) -> float:
        """σ of the approach at ``t`` (0 before, 1 after)."""
        return _sigma((t - self.t_start) / self.approach_time)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired contact point, its velocity and acceleration at ``t`` (m, m/s, m/s²)."""
        x0, x1, v0, v1, a0, a1 = self.sample_floats(t)
        return np.array([x0, x1]), np.array([v0, v1]), np.array([a0, a1])

    def sample_floats(self, t: float) -> tuple[float, float, float, float, float, float]:
        """:meth:`sample` as six floats ``(x, y, v_x, v_y, a_x, a_y)``."""
        last = self._last
        if type(t) is not float:
            return self._sample_floats(t)
        if t == last[0]:
            return last[1]
        if t == last[2]:
            return last[3]
        out = self._sample_floats(t)
        t0 = last[0]
        if t0 is None or t > t0:  # (the two latest times kept: t_next replaces the older, t is then found)
            last[2], last[3], last[0], last[1] = t0, last[1], t, out
        else:
            last[2], last[3] = t, out
        return out

    def _sample_floats(self, t: float) -> tuple[float, float, float, float, float, float]:
        """:meth:`sample_floats` computed."""
        p0, p1, c0, c1, t0, t1 = self._floats
        t_press, t_slide, _ = self._times
        if t < t_press:
            T = self.approach_time
            s0, s1, s2, _ = blend7((t - self.t_start) / T)
            d0, d1 = c0 - p0, c1 - p1  # d = contact_start - tip_start
            s0 = float(s0)
            if 0.0 < (t - self.t_start) / T < 1.0:
                k1, k2 = float(s1) / T, float(s2) / T**2
                return p0 + s0 * d0, p1 + s0 * d1, k1 * d0, k1 * d1, k2 * d0, k2 * d1
            return p0 + s0 * d0, p1 + s0 * d1, 0.0, 0.0, 0.0, 0.0
        dist, v, a = self.profile.sample(t - t_slide)
        return c0 + dist * t0, c1 + dist * t1, v * t0, v * t1, a * t0, a * t1

    def phase(self, t: float) -> str:
        """``"approach"``, ``"press"``, ``"slide"`` or ``"hold"`` at ``t``."""
        t_press, t_slide, t_slide_end = self._times
        if t < t_press:
            return "approach"
        if t < t_slide:
            return "press"
        if t < t_slide_end:
            return "slide"
        return "hold"



class StraightPath:
    """A straight motion of E with a :class:`SpeedProfile` (for the elastic feed-forward)."""

    def __init__(self, start: np.ndarray, direction_: np.ndarray, profile: SpeedProfile, t_start: float):
        self.start = np.asarray(start, dtype=float)
        self.direction = np.asarray(direction_, dtype=float) / np.linalg.norm(direction_)
        self.profile = profile
        self.t_start = float(t_start)
        self.t_end = self.t_start + profile.duration

    def sample(self, t):
        """Position, velocity and acceleration of E at ``t`` (m, m/s, m/s²): shape (2,) for a scalar ``t``,
        (k, 2) for an array of k times."""
        if np.ndim(t) == 0:
            s, v, a = self.profile.sample(float(t) - self.t_start)
            return self.start + s * self.direction, v * self.direction, a * self.direction
        sva = np.array([self.profile.sample(float(x) - self.t_start) for x in np.asarray(t)])
        d = self.direction
        return (self.start + np.outer(sva[:, 0], d), np.outer(sva[:, 1], d), np.outer(sva[:, 2], d))



class LineSetpoints:
    """Set points along a line trajectory of E (:class:`control.trajectory.LineTrajectory`).

    Parameters
    ----------
    trajectory
        Anything with ``sample(t) -> (x_d, ẋ_d, ẍ_d)`` (m, m/s, m/s²).
    feedforward : ElasticFeedforward, optional
        Flexible model: the elastic feed-forward along ``trajectory`` (``sample(t) -> (x_μ,d, ẋ_μ,d, ẍ_μ,d,
        q_e,d, q̇_e,d)``); without it ``x_d`` is tracked with ``q_e,d = 0``.
    """

    def __init__(self, trajectory, feedforward=None):
        self.trajectory = trajectory
        self.feedforward = feedforward

    def __call__(self, t: float) -> Setpoint:
        """The set point at ``t`` (s)."""
        if self.feedforward is not None:
            return Setpoint(*self.feedforward.sample(t))
        x_d, xd_dot, xd_ddot = self.trajectory.sample(t)
        return Setpoint(x_d, xd_dot, xd_ddot, 0.0, 0.0)


def lowpass_coefficient(hz: float, dt: float) -> float:
    """Exact discretization of a first-order low-pass: ``y ← y + a (u − y)``, ``a = 1 − exp(−2π f dt)``."""
    return 1.0 - math.exp(-2.0 * math.pi * hz * dt)


class SurfaceSetpoints:
    """What the known- and the unknown-surface set points share (the impedance part's set point, Fig. 4).

    Parameters
    ----------
    model : ControllerModel
        The controller's model with its output weight μ.
    force_law : PaperLaw or JungLaw
        The force law (:mod:`control.force_laws`).
    options : ImpedanceOptions
    sample_time : float
        In s.
    """

    def __init__(self, model, force_law, options, sample_time: float):
        self.model = model
        self.robot = model.robot
        self.flexible = model.flexible
        self.mu = float(model.output_weight) if self.flexible else 1.0
        self.force_law = force_law
        self.options = options
        self.sample_time = dt = float(sample_time)
        self.k = self.robot.tool.stiffness
        self.l0 = self.robot.tool.free_length
        mode = model.inertia.mode
        self._k_e = mode.modal_stiffness
        self._d_e = self.robot.long_link.damping_beta * self._k_e
        self._a_qe = lowpass_coefficient(options.qe_filter_hz, dt)
        self._a_static = lowpass_coefficient(20.0, dt)
        self._a_theta = 1.0 - math.exp(-dt / options.theta_time_constant)
        self._limits = (float(self.robot.slider1.force_limit), float(self.robot.slider2.force_limit))
        # read once for the per-sample float paths: where the blocks start in the model's flat list
        # (ModelTerms.flat_list), the mode's tip displacement u_E and tip slope r (flexible model)
        ix = model._index
        self._ix_elastic = (ix["J"][0], ix["J_dot_q_dot"][0], ix["M_bar"][0], ix["f_bar"][0] + 2)
        self._ix_alpha1_dot = ix["q_dot"][0] + model.n_i
        self._u_E = model._u_E if self.flexible else (0.0, 0.0)
        self._tip_slope = float(mode.tip_slope) if self.flexible else 0.0

    def start(self, state) -> None:
        """Initialize ``state`` for a new run (θ, a planned feed-forward)."""

    @property
    def ramp_time(self) -> float:
        """Duration in s of the force reference's ramp when the force law takes over (0: none)."""
        return 0.0

    def force_reference(self, state, t: float) -> float | None:
        """The force reference of the force law at ``t`` (N): ``f_d``, or during the ramp (:attr:`ramp_time`
        s from ``state.governor = (t0, f0)``) the blend from the force ``f0`` measured when the force law took
        over to ``f_d``; None: ``f_d`` (no ramp)."""
        T = self.ramp_time
        if T <= 0 or state.governor is None:
            return None
        t0, f0 = state.governor
        s = _sigma((t - t0) / T)
        return f0 + (self.force_law.f_d - f0) * s

    def on_contact(self, state, t: float) -> None:
        """Called once at the first detected contact (time ``t`` in s)."""

    def saturated(self, state) -> bool:
        """Whether a drive force commanded at this sample (``state.u_command``) reaches its limit while
        ``options.anti_windup`` is on; the force reference's ramp is then held one sample (the reference governor:
        ``state.governor``'s start moves by a sample)."""
        u = state.u_command
        if not self.options.anti_windup or u is None:
            return False
        u0, u1 = float(u[0]), float(u[1])
        if abs(u0) < self._limits[0] and abs(u1) < self._limits[1]:
            return False
        if state.governor is not None:
            t0, f0 = state.governor
            state.governor = (t0 + self.sample_time, f0)
        return True

    def normal(self, state) -> np.ndarray:
        """Unit surface normal toward the robot (known, or estimated)."""
        raise NotImplementedError

    def _normal_floats(self, state) -> tuple[float, float]:
        """:meth:`normal` as a pair of floats."""
        n0, n1 = self.normal(state).tolist()
        return n0, n1

    def _normal_pair(self, state, d0: float, d1: float) -> tuple[float, float]:
        """:meth:`_normal_floats` with ``state.d`` given as the floats ``(d0, d1)`` (the per-sample path)."""
        return self._normal_floats(state)

    # ------------------------------------------------------------------ shared pieces
    def elastic_setpoint(self, state, terms, xd_ddot: np.ndarray, t_next: float | None = None) -> float:
        """The elastic set point ``q_e,d`` in m (flexible model; 0 for the rigid one); sets ``state.qe_rate``.

        Quasi-static: the q_e row of eq. (5) with ``q̈_e = q̇_e = 0`` under the estimated contact force and the
        commanded acceleration (``q̈_s`` from ``J_s q̈_s = ẍ'_d − J̇ q̇_i``),
        ``q_e* = q_e + (f̄_e + d_e q̇_e + Q_e − M̄_es q̈_s) / k_e``, low-passed at 20 Hz, plus the slowly
        (``qe_filter_hz``) low-passed rest ``q_e − q_e*`` (what the one-mode model misses). During a planned
        slide with the elastic feed-forward (:meth:`plan_slide`), the inertial part comes from its dynamic
        table instead (``M̄_es q̈_s`` is dropped here and the table's ``q_e,ff(t)`` added).
        """
        if not self.flexible:
            return 0.0
        # the model's blocks on floats (ModelTerms.flat_list; docs/decisions/104-speed.md)
        F = terms.flat_list
        a, b, m, fe = self._ix_elastic
        Q_e = float(state.Q_contact[2]) if state.Q_contact is not None else 0.0
        q_ff, qd_ff = 0.0, 0.0
        ff = self._ff_sample(state, t_next) if t_next is not None and state.feedforward is not None else None
        if ff is not None:
            q_ff, qd_ff = ff[3], ff[4]
            inertial = 0.0
        else:
            x0, x1 = float(xd_ddot[0]), float(xd_ddot[1])
            try:  # J_s q_dd_s = xd_ddot - J_dot q_dot (J_s the carriages' columns of J)
                a0, a1 = solve_floats((F[a], F[a + 1], F[a + 3], F[a + 4]), (x0 - F[b], x1 - F[b + 1]))
            except np.linalg.LinAlgError:
                a0 = a1 = 0.0
            inertial = F[m + 6] * a0 + F[m + 7] * a1
        q_e = state.q_e
        q_star = q_e + (F[fe] + self._d_e * state.q_e_dot + Q_e - inertial) / self._k_e - q_ff
        if state.qe_static is None:
            state.qe_static = q_star
        state.qe_static += self._a_static * (q_star - state.qe_static)
        state.qe_residual += self._a_qe * ((q_e - q_ff - state.qe_static) - state.qe_residual)
        q_slow = state.qe_static + state.qe_residual
        rate = 0.0 if state.qe_prev is None else (q_slow - state.qe_prev) / self.sample_time
        state.qe_prev = q_slow
        state.qe_rate = (rate + qd_ff) if self.options.elastic_rate else 0.0
        return q_slow + q_ff

    def plan_slide(self, state, E_start: np.ndarray, t_hat: np.ndarray, profile: SpeedProfile, t0: float) -> None:
        """Flexible model with ``options.elastic_feedforward``: the dynamic elastic feed-forward
        (:class:`control.feedforward.ElasticFeedforward`, stable inversion on the model) of the planned
        straight slide of E from ``E_start`` along ``t_hat`` with ``profile`` from ``t0`` (s). On failure the
        quasi-static set point is used."""
        state.feedforward = None
        if not (self.flexible and self.options.elastic_feedforward and profile.length > 0):
            return
        try:
            from control.feedforward import ElasticFeedforward

            state.feedforward_path = StraightPath(E_start, t_hat, profile, t0)
            state.feedforward = ElasticFeedforward(self.model, state.feedforward_path, self.mu, self.sample_time)
        except Exception:  # noqa: BLE001 - the feed-forward is an improvement, not a requirement
            state.feedforward = None

    def _ff_sample(self, state, t: float):
        """The feed-forward table at ``t`` or None outside it."""
        ff = state.feedforward
        if ff is None or not (ff.t[0] <= t <= ff.t[-1]):
            return None
        return ff.sample(t)

    def _ff_corrections(self, state, t: float) -> tuple:
        """Velocity and acceleration of ``−(1 − μ) Δ(q_e,ff)`` from the table (m/s, m/s²; arrays), pairs of zeros
        outside it."""
        ff = self._ff_sample(state, t) if state.feedforward is not None else None
        if ff is None:
            return _NO_FF
        _, v, a = state.feedforward_path.sample(t)
        return ff[1] - v, ff[2] - a

    def theta_update(self, state) -> None:
        """θ of eq. (13) from the contact point's motion over ``theta_samples``, low-passed."""
        if len(state.tips) <= self.options.theta_samples:
            return
        (a0, a1), (b0, b1) = state.tips[0], state.tips[-1]  # (pairs of floats, or arrays)
        if math.hypot(b0 - a0, b1 - a1) < 1e-9:
            return
        theta_m = motion_angle((b0, b1), (a0, a1))
        state.theta = wrap_angle(state.theta + self._a_theta * wrap_angle(theta_m - state.theta))
        state.normal_estimated = True

    def output_setpoint(self, E_d: np.ndarray, alpha1: float, qe_d: float) -> np.ndarray:
        """Desired controlled output ``x_μ,d = E_d − (1 − μ) Δ(α1, q_e,d)`` for a desired end-effector position
        ``E_d`` (m)."""
        if not self.flexible:
            return E_d
        return E_d - self.model.tip_deflection(alpha1, qe_d, 1.0 - self.mu)

    def _output_setpoint_floats(self, E0: float, E1: float, alpha1: float, qe_d: float) -> tuple[float, float]:
        """:meth:`output_setpoint` of ``E_d = (E0, E1)`` as a pair of floats (the same operations as
        :meth:`control.models.ControllerModel.tip_deflection` and the subtraction)."""
        if not self.flexible:
            return E0, E1
        ux, uy = self._u_E
        c, s = math.cos(alpha1), math.sin(alpha1)
        w = (1.0 - self.mu) * qe_d
        return E0 - w * (c * ux - s * uy), E1 - w * (s * ux + c * uy)

    def velocity_correction(self, state, e_v: np.ndarray) -> np.ndarray:
        """``R(θ) A_n R(θ)ᵀ e_v`` of eqs. (16)/(18) (m/s), on floats (:meth:`velocity_correction_reference`)."""
        return np.array(self._velocity_correction_floats(state, float(e_v[0]), float(e_v[1])))

    def _velocity_correction_floats(self, state, e0: float, e1: float) -> tuple[float, float]:
        """:meth:`velocity_correction` of ``e_v = (e0, e1)`` as a pair of floats."""
        a_t, a_n = self.options.velocity_gains.diagonal(math.hypot(e0, e1))
        s, c = math.sin(state.theta), math.cos(state.theta)  # R = [[s, -c], [c, s]] (path_rotation)
        p0, p1 = a_t * (s * e0 + c * e1), a_n * (-c * e0 + s * e1)
        return s * p0 - c * p1, c * p0 + s * p1

    def velocity_correction_reference(self, state, e_v: np.ndarray) -> np.ndarray:
        """:meth:`velocity_correction` in numpy (the reference of its float path)."""
        R = path_rotation(state.theta)
        A = self.options.velocity_gains.matrix(float(np.hypot(*e_v)))
        return R @ (A @ (R.T @ e_v))


class KnownSurfaceSetpoints(SurfaceSetpoints):
    """Known surface, eqs. (14)–(16): the contact point follows ``path`` while the force law sets the press
    depth δ along the tool axis (eq. 15, incremental: ``x'_d = x_c − (l0 − δ) d``).

    From the start of the press the force law's reference ramps from the force measured then to ``f_d`` over
    ``options.press_ramp`` (:meth:`SurfaceSetpoints.force_reference`); while sliding and holding, the
    estimated contact point's error along the path is integrated with the gain ``options.tangent_integral``
    (1/s) into the set point, so that a wall friction the controller is not told of leaves no lasting lag
    (docs/decisions/017-contact-effort.md).

    Parameters
    ----------
    path : KnownSurfacePath
    normal : ndarray, shape (2,), optional
        The surface's outward unit normal (toward the robot); default the normal of the path's tangent that
        points against the tool's approach.
    f_d : float
        Desired tool force in N.
    model, force_law, options, sample_time
        See :class:`SurfaceSetpoints`.
    """

    def __init__(self, path: KnownSurfacePath, normal, f_d: float, model, force_law, options, sample_time: float):
        super().__init__(model, force_law, options, sample_time)
        self.path = path
        self.f_d = float(f_d)
        if normal is None:
            tng = path.tangent
            tool = path.contact_start - path.tip_start
            normal = np.array([-tng[1], tng[0]])
            if float(normal @ tool) > 0:
                normal = -normal
        normal = np.asarray(normal, dtype=float).reshape(2)
        self.known_normal = normal / np.linalg.norm(normal)
        hz = options.known_rotation_hz
        self._a_rotation = lowpass_coefficient(hz, self.sample_time) if hz > 0 else 0.0
        self._known_normal_floats = tuple(self.known_normal.tolist())

    def start(self, state) -> None:
        if self.flexible:
            from lambda_exu.kinematics import rigid_pose

            path = self.path
            pose = rigid_pose(self.robot, *self.robot.s_nominal)
            d0 = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])
            E0 = path.contact_start - (self.l0 - self.f_d / self.k) * d0
            self.plan_slide(state, E0, path.tangent, path.profile, path.t_slide)
        t = self.path.tangent
        state.theta = math.atan2(t[0], t[1])

    @property
    def ramp_time(self) -> float:
        return self.options.press_ramp

    def normal(self, state) -> np.ndarray:
        return self.known_normal

    def _normal_floats(self, state) -> tuple[float, float]:
        return self._known_normal_floats

    def _normal_pair(self, state, d0: float, d1: float) -> tuple[float, float]:
        return self._known_normal_floats

    def slide_window(self, state) -> tuple[float, float]:
        """Start and end of the slide in s."""
        return self.path.t_slide, self.path.t_slide_end

    def rotation_rate(self, state, terms, depth: float, d: np.ndarray) -> np.ndarray:
        """The velocity of the set point ``E_d = x_c − (l0 − δ) d`` from the tool's rotation (m/s, shape (2,)).

        ``d = (sin β, cos β)`` turns with the long link (eq. 12: ``β = π/2 − (α1 + r q_e)``), so
        ``Ė_d = ẋ_c + δ̇ d − (l0 − δ) β̇ ∂d/∂β`` with ``∂d/∂β = (cos β, −sin β)``; this is the last term.
        ``β̇ = −(α̇1 + r q̇_e)`` from the estimated rates (``α̇1`` the model's from the estimated ``q̇_i``, ``q̇_e``
        the estimator's; ``r = 0`` for the rigid model), low-passed at ``options.known_rotation_hz`` into
        ``state.beta_rate``. Without it the velocity set point contradicts the position set point while the link
        bends
        (docs/decisions/503-contact-gains-from-the-model.md, fourth session)."""
        return np.array(self._rotation_rate_floats(state, terms, depth, float(d[0]), float(d[1])))

    def _rotation_rate_floats(self, state, terms, depth: float, d0: float, d1: float) -> tuple[float, float]:
        """:meth:`rotation_rate` for the tool axis ``(d0, d1)``, as a pair of floats (advances ``state.beta_rate``)."""
        alpha1_dot = terms.flat_list[self._ix_alpha1_dot]
        beta_dot = -(alpha1_dot + self._tip_slope * state.q_e_dot)
        state.beta_rate += self._a_rotation * (beta_dot - state.beta_rate)
        s = -(self.l0 - depth) * state.beta_rate
        return s * d1, -s * d0

    def tip_anchor(self, state, t: float, f: float, d: np.ndarray, E_dot: np.ndarray, v_c: np.ndarray,
                   offset: float = 0.0, offset_rate: float = 0.0) -> tuple[float, float]:
        """The shift ``s`` (m) of the set point along the tool axis that puts the press depth δ at the estimated
        contact point, and its rate (m/s): ``E_d = x_c − (l0 − δ) d − s d``.

        Eq. (15) sets ``E_d = x_c − (l0 − δ) d`` as if the tip were at the planned contact point ``x_c``; where it
        lags behind along the path by ``e = (x_c + o t̂ − x̂) · t̂`` (``x̂`` the estimated contact point
        ``E + (l0 − f/k) d``, the last of ``state.tips``; ``o`` the path integral added to the set point; ``t̂`` the
        path's tangent) the tool's length from ``E_d`` to the tip differs from ``l0 − δ`` by ``e (t̂ · d)``, and the
        force law has to make that up (the tool stands 43° off the nominal wall's normal: ``t̂ · d`` = 0.68). So
        ``s = e (t̂ · d)``; its rate ``ṡ = (v_c · t̂ + ȯ − v̂ · t̂)(t̂ · d)`` with the tip's estimated velocity
        ``v̂ = Ė + (l0 − f/k) β̇ ∂d/∂β`` (``Ė`` the estimator's, ``β̇`` the tool's filtered rotation rate
        ``state.beta_rate`` as of the last sample; the tool's compression rate, along ``d``, left out), ``d`` held
        (its rate is :meth:`rotation_rate`'s). ``x_c`` and ``v_c`` of ``t`` (the sample the tip was estimated at),
        ``v_c`` given (the set point's planned velocity). Flexible model only: the rigid model's contact point is
        off by the link's bending (its ``tip_estimate_rms`` 9.4 mm on the nominal known surface, the flexible
        one's 0.24 mm). Decision 503, fifth session."""
        return self._tip_anchor_floats(state, t, f, float(d[0]), float(d[1]), float(E_dot[0]), float(E_dot[1]),
                                       float(v_c[0]), float(v_c[1]), offset, offset_rate)

    def _tip_anchor_floats(self, state, t: float, f: float, d0: float, d1: float, ev0: float, ev1: float,
                           vc0: float, vc1: float, offset: float, offset_rate: float) -> tuple[float, float]:
        """:meth:`tip_anchor` on floats."""
        path = self.path
        xn0, xn1 = path.sample_floats(t)[:2]
        p0, p1 = state.tips[-1]  # (a pair of floats, or an array)
        g0, g1 = path._floats[4:6]  # the tangent
        gd = g0 * d0 + g1 * d1
        lag = (xn0 + offset * g0 - p0) * g0 + (xn1 + offset * g1 - p1) * g1
        lv = self.l0 - f / self.k
        br = state.beta_rate
        v_tip = (ev0 + lv * br * d1) * g0 + (ev1 - lv * br * d0) * g1
        return lag * gd, (vc0 * g0 + vc1 * g1 + offset_rate - v_tip) * gd

    def update(self, state, terms, t: float, t_next: float, f: float, d: np.ndarray, E_dot: np.ndarray,
               x_out: np.ndarray, alpha1: float):
        """The set point for ``t_next``; returns ``(Setpoint, phase, depth δ in m, desired contact point)``.

        The velocity set point is the rate of the position set point: the path's, the press depth's and, with
        ``options.known_rotation_hz`` > 0, the tool's rotation (:meth:`rotation_rate`).

        On plain floats (2-vectors as pairs, the same IEEE operations as the array expressions in the comments;
        a dot product as ``a0 b0 + a1 b1``, which differs from numpy's in the last bit where its BLAS fuses the
        second product and the sum); arrays are made only for what the state and the set point keep (decision
        104)."""
        path = self.path
        dt = self.sample_time
        d0, d1 = float(d[0]), float(d[1])
        xc0, xc1, vc0, vc1, ac0, ac1 = path.sample_floats(t_next)
        phase = path.phase(t_next)
        law = self.force_law
        held = False
        if phase == "approach":
            depth = law.f_d / law.k * path.approach_fraction(t_next)
            held = self.saturated(state)  # (no force reference yet: nothing else to hold)
        else:
            if state.governor is None:
                state.governor = (t, f)
            held = self.saturated(state)
            f_ref = self.force_reference(state, t)
            if held:
                depth = law.depth  # anti-windup: no integration while a drive saturates
            else:
                depth = law.known_depth(f, dt, f_ref) if law.name == "jung" else law.known_depth(f, f_ref)
        depth_rate = 0.0 if state.depth_prev is None else (depth - state.depth_prev) / dt
        state.depth_prev = depth
        ev0, ev1 = float(E_dot[0]), float(E_dot[1])
        if phase == "slide" and math.hypot(ev0, ev1) > 0.05:
            self.theta_update(state)
        # eq. (15), incremental: x'_d = x_d - l0 d + delta d
        ld = self.l0 - depth
        Ed0, Ed1 = xc0 - ld * d0, xc1 - ld * d1  # E_d = x_c - (l0 - depth) d
        ki = self.options.tangent_integral
        offset, offset_rate = 0.0, 0.0  # the path integral as added to E_d at this sample, and its rate
        if ki > 0 and phase in ("slide", "hold") and state.tips:
            # the contact point's error along the path, integrated (a friction the controller is not told of);
            # while a drive saturates the integration stops and the offset stays in E_d (anti-windup without a
            # jump of the set point)
            g0, g1 = path._floats[4:6]  # the tangent
            if not held:
                xn0, xn1 = path.sample_floats(t)[:2]
                p0, p1 = state.tips[-1]  # (a pair of floats, or an array)
                err = (xn0 - p0) * g0 + (xn1 - p1) * g1  # (x_now - tip) . tangent
                state.tangent_offset += ki * dt * err
                offset_rate = ki * err
            offset = state.tangent_offset
            Ed0, Ed1 = Ed0 + offset * g0, Ed1 + offset * g1
        Edd0, Edd1 = vc0 + depth_rate * d0, vc1 + depth_rate * d1  # E_d_dot = v_c + depth_rate d
        if self.flexible and self.options.known_tip_anchor and phase != "approach" and state.tips and not held:
            # the press depth at the estimated contact point: E_d moved along the tool axis by the tip's lag along
            # the path, with its rate (decision 503, fifth session); not while a drive saturates (8 N drives: force
            # NRMSE 3.7 %, held through the saturation 11.8 %)
            s_, r_ = self._tip_anchor_floats(state, t, f, d0, d1, ev0, ev1, vc0, vc1, offset, offset_rate)
            Ed0, Ed1 = Ed0 - s_ * d0, Ed1 - s_ * d1
            Edd0, Edd1 = Edd0 - r_ * d0, Edd1 - r_ * d1
        if self.options.known_rotation_hz > 0 and not held:
            # the set point's own rate: d turns with the link (beta of eq. 12), and E_d with it (not while a drive
            # saturates: the link's rotation is then the saturation's, which the rate would feed back)
            q0, q1 = self._rotation_rate_floats(state, terms, depth, d0, d1)
            Edd0, Edd1 = Edd0 + q0, Edd1 + q1
        # eq. (16): x'_d_dot = x_d_dot + R A_n R^T e_v
        state.v_path = (vc0, vc1)
        c0, c1 = self._velocity_correction_floats(state, Edd0 - ev0, Edd1 - ev1)
        state.E_desired = (Ed0, Ed1)
        state.qe_bar = qe_bar = self.elastic_setpoint(state, terms, (ac0, ac1), t_next)
        dv, da = self._ff_corrections(state, t_next)
        x0, x1 = self._output_setpoint_floats(Ed0, Ed1, alpha1, qe_bar)
        v0, v1 = Edd0 + c0 + float(dv[0]), Edd1 + c1 + float(dv[1])
        a0, a1 = ac0 + float(da[0]), ac1 + float(da[1])
        qe_rate = state.qe_rate
        sp = _setpoint((_array2(x0, x1), _array2(v0, v1), _array2(a0, a1), qe_bar, qe_rate))
        state.setpoint_floats = (sp, (x0, x1, v0, v1, a0, a1, float(qe_bar), float(qe_rate)))
        return sp, phase, depth, (xc0, xc1)


class SlideGovernor:
    """A reference governor on the unknown surface's slide: the slide's profile runs on a clock whose rate
    ``r`` the drives' headroom sets (time dilation of the planned, shaped or unshaped, profile).

    The profile is sampled at the governed time ``τ_g = τ − λ`` (``τ`` the planned time since the slide's
    start, ``λ`` the time lost so far, ``λ ← λ + (1 − r) Δt``) with speed and acceleration dilated,
    ``v = r v_p(τ_g)``, ``a = r² a_p(τ_g) + ṙ v_p(τ_g)``: a shaped profile (a sum of delayed ramps,
    :class:`SpeedProfile`) stays the same sum on the governed clock, and the distance is the planned one.

    The headroom is the controller's own: ``h = max_i |u_i| / u_max,i`` of the drive forces commanded at each
    sample (``state.u_command``) against the data sheet's limits, low-passed at ``1 / T_ramp`` Hz (2 Hz for the
    0.5 s ramps: sustained demand, not the force loop's sample-to-sample swings). The target rate
    ``r* = clip((1 − h) / (1 − ρ), r_min, 1)`` is 1 up to ``h = ρ`` (:data:`GOVERNOR_ONSET`) and ``r_min``
    (:data:`GOVERNOR_MIN_RATE`) at the limit: the clock never stops, so the slide cannot deadlock at a frozen
    speed. ``r`` follows ``r*`` at ``|ṙ| ≤ 1 / (c T_ramp)`` (``c`` = :data:`GOVERNOR_RATE_RAMPS`), so that the
    dilation's own acceleration ``ṙ v_p`` stays below ~15 % of the ramps' peak ``2.19 v / T_ramp`` (a faster
    rate change saturates the drives by itself and locks the clock at ``r_min``). Only while sliding
    (``0 < τ_g <`` the profile's duration); while ``r = 1`` the profile is the planned one, sample for sample
    (docs/decisions/505-slide-governor.md).

    Parameters
    ----------
    limits : tuple of float
        The drives' force limits in N (data sheet).
    ramp : float
        The slide's ramp time ``T_ramp`` in s.
    sample_time : float
        In s.
    """

    def __init__(self, limits: tuple[float, float], ramp: float, sample_time: float):
        self.limits = (float(limits[0]), float(limits[1]))
        self.sample_time = dt = float(sample_time)
        self._step = dt / (GOVERNOR_RATE_RAMPS * float(ramp))
        self._a_headroom = lowpass_coefficient(1.0 / float(ramp), dt)

    def target_rate(self, h: float) -> float:
        """``r*`` for the drives' share ``h`` of their limits (-)."""
        if h <= GOVERNOR_ONSET:
            return 1.0
        return min(max((1.0 - h) / (1.0 - GOVERNOR_ONSET), GOVERNOR_MIN_RATE), 1.0)

    def sample(self, state, profile: SpeedProfile, tau: float) -> tuple[float, float, float]:
        """The governed time ``τ_g`` (s), speed (m/s) and acceleration (m/s²) of ``profile`` for the planned
        time ``tau`` (s since the slide's start); updates ``state.slide_headroom``, ``slide_rate``,
        ``slide_lag``."""
        tau_g = tau - state.slide_lag
        r_prev = state.slide_rate
        r = 1.0
        if 0.0 < tau_g < profile.duration:
            u = state.u_command
            if u is not None:
                h = max(abs(float(u[0])) / self.limits[0], abs(float(u[1])) / self.limits[1])
                state.slide_headroom += self._a_headroom * (h - state.slide_headroom)
            r = min(max(self.target_rate(state.slide_headroom), r_prev - self._step), r_prev + self._step)
        if r == 1.0 and r_prev == 1.0:
            _, v, a = profile.sample(tau_g)
            return tau_g, v, a
        state.slide_rate = r
        state.slide_lag += (1.0 - r) * self.sample_time
        tau_g = tau - state.slide_lag
        _, v, a = profile.sample(tau_g)
        return tau_g, r * v, r * r * a + (r - r_prev) / self.sample_time * v


class UnknownSurfaceSetpoints(SurfaceSetpoints):
    """Unknown surface, eqs. (17)–(19): approach along the tool axis until contact, press for
    ``options.settle``, slide along θ (eq. 13) with ``profile``, hold.

    From the contact's declaration the force law's reference ramps from the force measured then to ``f_d``
    over ``options.contact_ramp`` while the approach speed fades out over the same time (paper's law; the
    Jung law continues from the approach speed itself), instead of a step of both in one sample
    (docs/decisions/017-contact-effort.md).

    Parameters
    ----------
    v_d : float
        Sliding speed in m/s.
    profile : SpeedProfile
        The slide's speed profile (``v_d``, length, ramps).
    slide_direction : float
        Initial guess of the sliding direction, angle against +x in rad.
    model, force_law, options, sample_time
        See :class:`SurfaceSetpoints`.
    """

    def __init__(self, v_d: float, profile: SpeedProfile, slide_direction: float, model, force_law, options,
                 sample_time: float):
        super().__init__(model, force_law, options, sample_time)
        self.v_d = float(v_d)
        self.profile = profile
        self.slide_direction = float(slide_direction)
        self.governor = (SlideGovernor(self._limits, profile.ramp, self.sample_time) if options.slide_governor
                         else None)
        if options.theta_ramp_fraction > 0 and profile.ramp > 0:
            # θ's low-pass from the slide's ramp: five time constants in a ramp (decision 019, fifth session)
            self._a_theta = 1.0 - math.exp(-self.sample_time / (options.theta_ramp_fraction * profile.ramp))

    def start(self, state) -> None:
        state.theta = math.pi / 2 - self.slide_direction

    def approach_speed(self, t: float) -> float:
        """Commanded approach speed along the tool axis at ``t`` (m/s), ramped in."""
        opt = self.options
        return opt.approach_speed * _sigma(t / opt.approach_ramp)

    @property
    def ramp_time(self) -> float:
        return self.options.contact_ramp

    def on_contact(self, state, t: float) -> None:
        self.force_law.on_contact(self.approach_speed(t))
        state.governor = (t, state.f)
        state.v_contact = self.approach_speed(t)
        state.slide_gain_cosine = self.design_cosine(state)

    def design_cosine(self, state) -> float:
        """The tool-wall cosine ``c`` that eq. (17)'s gain is designed for, fixed when the contact is declared.

        ``|n̂ · d|`` of the task's guessed wall (``n̂`` from ``slide_direction``, the only hint the controller has;
        ``d`` the tool axis estimated at the contact): ``P_j`` holds for the wall the task names. Once the slide
        has estimated the wall's normal from the motion (``state.normal_estimated``), :meth:`slide_gain_factor`
        rescales the gain to the wall found; without a slide (a static press) it is never rescaled.
        ``options.slide_gain_cosine`` (> 0) overrides ``c``; 0 with ``options.slide_gain_rescale`` off.
        """
        opt = self.options
        if not opt.slide_gain_rescale:
            return 0.0
        if opt.slide_gain_cosine > 0.0:
            return opt.slide_gain_cosine
        n0, n1 = self._normal_floats(state)
        d0, d1 = state.d.tolist()
        return max(abs(n0 * d0 + n1 * d1), TOOL_NORMAL_COSINE_MIN)

    def normal(self, state) -> np.ndarray:
        """⊥ to the direction of motion θ, toward the robot (against the tool axis)."""
        return np.array(self._normal_floats(state))

    def _normal_floats(self, state) -> tuple[float, float]:
        """:meth:`normal` as a pair of floats."""
        d0, d1 = state.d.tolist()
        return self._normal_pair(state, d0, d1)

    def _normal_pair(self, state, d0: float, d1: float) -> tuple[float, float]:
        """:meth:`_normal_floats` with ``state.d`` given as the floats ``(d0, d1)``."""
        s, c = math.sin(state.theta), math.cos(state.theta)  # t_hat = direction(theta) = (s, c), n_hat = (-c, s)
        return (-c, s) if -c * d0 + s * d1 < 0 else (c, -s)

    def rotation_feedforward(self, state, f: float, d: np.ndarray) -> np.ndarray:
        """Velocity along the tool axis (m/s) that keeps the tool's compression while the link's bending rotates it.

        The tip on the surface: ``n̂ · (E + l d) = const`` with ``l = l0 − f/k``; a rotation ``β̇`` of the tool
        about E at a fixed E changes the compression by ``l β̇ (n̂ · d⊥) / (n̂ · d)`` per second (``d⊥ = ∂d/∂β``).
        The rotation is the bending's, ``β̇ = −r q̇_e`` (eq. 12; ``r`` the mode's tip slope, ``q̇_e`` the
        estimator's bending rate, or with ``options.rotation_feedforward_rate = "setpoint"`` the elastic set point's
        ``q̇_e,d`` of the last sample); E moves along ``d`` by ``s = −l β̇ (n̂ · d⊥) / (n̂ · d)``,
        which leaves the tip where it is and the compression as it was
        (docs/decisions/019-force-estimate-under-noise.md).
        """
        return np.array(self._rotation_feedforward_floats(state, f, float(d[0]), float(d[1])))

    def _rotation_feedforward_floats(self, state, f: float, d0: float, d1: float,
                                     normal: tuple[float, float] | None = None) -> tuple[float, float]:
        """:meth:`rotation_feedforward` for the tool axis ``(d0, d1)``, as a pair of floats (``normal``: this
        sample's :meth:`_normal_floats` if already known)."""
        n0, n1 = self._normal_floats(state) if normal is None else normal
        nd = tool_normal_cosine(n0, n1, d0, d1)
        q_rate = state.q_e_dot if self.options.rotation_feedforward_rate == "estimate" else state.qe_rate
        beta_dot = -self._tip_slope * q_rate
        length = tool_length(f, self.k, self.l0)
        s = -length * beta_dot * (n0 * d1 - n1 * d0) / nd
        return s * d0, s * d1

    def slide_gain_factor(self, state, d: np.ndarray) -> float:
        """The factor ``(n̂ · d / c)²`` of eq. (17)'s gain once the wall's normal is estimated (``c`` =
        ``state.slide_gain_cosine``, :meth:`design_cosine`).

        With the tip on the surface a displacement ``δ`` of the link's end along ``n̂`` compresses the tool by
        ``δ / |n̂ · d|``, and the axial force ``f`` loads the link with ``f / |n̂ · d|``: the along-axis loop's
        gain through the link's compliance goes with ``1 / (n̂ · d)²``. A wall steeper to the tool than the
        guessed one gets a smaller gain, a shallower one a larger, each the loop gain of the guessed wall
        (docs/decisions/019-force-estimate-under-noise.md: on a wall tilted by +10° the default ``P`` = 6 is at
        its static stability limit and a long hold after the slide limit-cycles without this factor).
        """
        n0, n1 = self._normal_floats(state)
        return self._slide_gain_factor_floats(state, n0, n1, float(d[0]), float(d[1]))

    @staticmethod
    def _slide_gain_factor_floats(state, n0: float, n1: float, d0: float, d1: float) -> float:
        """:meth:`slide_gain_factor` for the normal ``(n0, n1)`` and the tool axis ``(d0, d1)``."""
        cos = min(abs(n0 * d0 + n1 * d1), 1.0)
        return (cos / state.slide_gain_cosine) ** 2

    def slide_window(self, state) -> tuple[float, float] | None:
        """Start and end of the slide in s; None before contact."""
        if state.t_contact is None:
            return None
        t0 = state.t_contact + self.options.settle
        return t0, t0 + self.profile.duration + state.slide_lag

    def update(self, state, terms, t: float, t_next: float, f: float, d: np.ndarray, E_dot: np.ndarray,
               x_out: np.ndarray, alpha1: float):
        """The set point for ``t_next``; returns ``(Setpoint, phase, nan, nan contact point)``.

        On plain floats (2-vectors as pairs, the same IEEE operations as the array expressions in the comments;
        a dot product as ``a0 b0 + a1 b1``, which differs from numpy's in the last bit where its BLAS fuses the
        second product and the sum); arrays are made only for what the state and the set point keep (decision
        104)."""
        opt = self.options
        dt = self.sample_time
        d0, d1 = float(d[0]), float(d[1])
        if state.x_ref is None:
            state.x_ref = np.array(x_out, dtype=float)  # (a copy; x_out an array or a pair)
        r0, r1 = state.x_ref.tolist()
        if state.t_contact is None:
            # approach along the tool axis at a (ramped) speed until contact is detected
            v_app = self.approach_speed(t_next)
            a_app = (v_app - self.approach_speed(t)) / dt
            xd0, xd1 = v_app * d0, v_app * d1  # xd_dot = v_app d
            state.x_ref = x_next = _array2(r0 + xd0 * dt, r1 + xd1 * dt)  # x_ref + xd_dot dt
            state.E_desired = x_next
            aa0, aa1 = a_app * d0, a_app * d1
            state.qe_bar = self.elastic_setpoint(state, terms, (aa0, aa1))
            return (_setpoint((x_next, _array2(xd0, xd1), _array2(aa0, aa1), state.qe_bar, state.qe_rate)),
                    "approach", math.nan, _NAN2)
        tau = t_next - state.t_contact - opt.settle
        if self.governor is not None:  # the slide's clock governed by the drives' headroom (SlideGovernor)
            tau, v, a = self.governor.sample(state, self.profile, tau)
        else:
            _, v, a = self.profile.sample(tau)
        if tau <= 0:
            phase = "press"
        elif tau < self.profile.duration:
            phase = "slide"
        else:
            phase = "hold"
        if phase == "slide" and v > opt.theta_min_speed * self.v_d:
            self.theta_update(state)
        th0, th1 = math.sin(state.theta), math.cos(state.theta)  # t_hat = direction(theta)
        if phase == "press" and tau + dt > 0 and not state.slide_planned:
            # the slide starts next sample: plan it (straight along the current direction estimate)
            state.slide_planned = True
            self.plan_slide(state, state.E_now, direction(state.theta), self.profile, t_next)
        # eq. (19): e_v = v_d (sin th, cos th) - [v_x, v_y];  eq. (18): x'_d_dot = v_d t_hat + R A_n R^T e_v
        vc0, vc1 = v * th0, v * th1  # v_cmd
        state.v_path = (vc0, vc1)
        xd0, xd1 = vc0, vc1
        if v > 0:
            c0, c1 = self._velocity_correction_floats(state, vc0 - float(E_dot[0]), vc1 - float(E_dot[1]))
            xd0, xd1 = vc0 + c0, vc1 + c1
        f_ref = self.force_reference(state, t)
        if f_ref is not None and self.force_law.name == "paper":
            # the approach speed fades out over the contact ramp instead of stopping in one sample
            fade = 1.0 - _sigma((t_next - state.governor[0]) / opt.contact_ramp)
            vf = state.v_contact * fade
            xd0, xd1 = xd0 + vf * d0, xd1 + vf * d1
        held = self.saturated(state)
        normal = None  # this sample's estimated normal (θ and d do not change below), read once
        if phase == "slide" and opt.rotation_feedforward and self.flexible and not held:
            # (not while a drive saturates: the feed-forward would push the set point on, as the law's integral)
            normal = self._normal_pair(state, d0, d1)
            c0, c1 = self._rotation_feedforward_floats(state, f, d0, d1, normal)
            xd0, xd1 = xd0 + c0, xd1 + c1
        f_ref = self.force_reference(state, t) if held else f_ref
        offset, rate = self.force_law.unknown_step(f, dt, f_ref)
        if state.normal_estimated and state.slide_gain_cosine > 0.0:
            n0, n1 = self._normal_pair(state, d0, d1) if normal is None else normal
            offset *= self._slide_gain_factor_floats(state, n0, n1, d0, d1)
        if self.force_law.name == "jung":
            # position-based impedance: the set point integrates the press rate along d and the slide
            xd0, xd1 = xd0 + rate * d0, xd1 + rate * d1
            x_next = _array2(r0 + (vc0 + rate * d0) * dt, r1 + (vc1 + rate * d1) * dt)
        else:
            # eq. (17) along the tool axis: the measured position (advanced over the sample) + (P_j/k) f_e;
            # across it the set point integrates the commanded slide (no drift from a steady disturbance)
            r0, r1 = r0 + vc0 * dt, r1 + vc1 * dt  # x_ref + v_cmd dt
            # (re-anchored also while a drive saturates: eq. 17 has no memory to wind up; decision 505)
            o0, o1 = float(x_out[0]), float(x_out[1])  # (x_out + xd_dot dt + offset d - x_ref) . d
            along = (o0 + xd0 * dt + offset * d0 - r0) * d0 + (o1 + xd1 * dt + offset * d1 - r1) * d1
            x_next = _array2(r0 + along * d0, r1 + along * d1)
        state.x_ref = state.E_desired = x_next  # (replaced, never changed in place)
        at0, at1 = a * th0, a * th1
        state.qe_bar = self.elastic_setpoint(state, terms, (at0, at1), t_next)
        dv, da = self._ff_corrections(state, t_next)
        v0, v1 = xd0 + float(dv[0]), xd1 + float(dv[1])
        a0, a1 = at0 + float(da[0]), at1 + float(da[1])
        qe_bar, qe_rate = state.qe_bar, state.qe_rate
        sp = _setpoint((x_next, _array2(v0, v1), _array2(a0, a1), qe_bar, qe_rate))
        x0, x1 = x_next.tolist()
        state.setpoint_floats = (sp, (x0, x1, v0, v1, a0, a1, float(qe_bar), float(qe_rate)))
        return sp, phase, math.nan, _NAN2
