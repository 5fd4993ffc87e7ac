"""The impedance part of the hybrid force/position controller (paper Fig. 4, eqs. 11–19).

It sits between the feedforward and the position controller of eq. (10): from the desired values ``y_d``
(known surface: the contact-point path ``x_d, ẋ_d`` and ``f_d``; unknown surface: only ``v_d`` and ``f_d``),
the sensor readings (encoders, strain gauges → ``q_i, q̇_i``; the tool force sensor → ``f``) and the forward
kinematics, it computes the new desired end-effector position and velocity ``x'_d, ẋ'_d`` for the **next**
sample (eq. 14: ``x'_d(t + Δt)``), which the position controller then tracks. The force laws and the
decisions on eqs. (13), (15), (16), (18) are documented in :mod:`control.force_laws`.

Provides :class:`ImpedanceController` (a :class:`lambda_exu.sensors.Controller`), :class:`ImpedanceOptions`,
:class:`ContactDetector` and :func:`contact_force_estimate`; :class:`SpeedProfile`, :class:`KnownSurfacePath`
and :data:`PHASES` are those of :mod:`control.setpoints`. Nothing here reads plant state: only
:class:`lambda_exu.sensors.SensorReading`.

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
``q_e,d`` (:meth:`control.setpoints.SurfaceSetpoints.elastic_setpoint`: the quasi-static deflection under the
estimated contact force and the commanded acceleration, plus the slowly low-passed rest), which is also the set
point of the ``K_E`` feedback: the link may stay bent by the contact force and the motion's inertial load, the
feedback only damps the oscillation about that deflection (pulling ``q_e`` to 0 would fight the contact
force and leave a position error of several mm).

Additions to the paper (each switchable):

* the contact force in the model of eq. (6): the paper's model has none; we estimate it
  (:func:`contact_force_estimate`) from the measured tool force, the (known or estimated) surface normal and an
  assumed Coulomb friction ``μ̂`` against the planned sliding motion (``friction_estimate``, default 0: a
  frictionless wall) and add it in the position law, because without it a 1.4 N tip force leaves a static error of
  ≈ 6 mm with the 5 Hz position loop (see docs/decisions/006-contact-force-estimate.md);
* unknown surface: eq. (17) is applied as printed along the tool axis; across it the set point integrates the
  commanded slide, which removes a drift of several cm/s from steady disturbances (:mod:`control.force_laws`;
  docs/decisions/013-surface-setpoint-anchoring.md);
* the rate of ``q_e`` comes from the model-based rate observer *without* its disturbance state, fed with the
  model's acceleration including the estimated contact force, since the three-state observer sees the contact
  force as a model error (see docs/decisions/012-observer-in-contact.md); at 8 Hz with its filtered ``q̂_e``
  and the carriages' velocity signals through a 10 Hz complementary filter on the model's acceleration
  (:data:`CONTACT_ESTIMATOR`), which keeps the gauges' and the encoders' noise out of the drive forces;
* in contact the tool force comes from a Kalman filter on the motion (:class:`ForceKalman`): with the tip on
  the surface the end-effector's motion along the normal predicts the force's change, the sensor corrects it
  at a gain set by its noise;
* the force law's reference ramps when the law takes over (unknown surface: over ``contact_ramp`` from the
  contact's declaration, with the approach speed faded out; known surface: over ``press_ramp`` from the start
  of the press), instead of stepping; the known surface integrates the contact point's error
  along the path (``tangent_integral``), which leaves no lasting lag from the wall's friction the controller
  is not told of (docs/decisions/017-contact-effort.md).
* the assumed friction ``μ̂`` is estimated online while sliding (flexible model): an observer of the gauges'
  ``q_e`` finds the bending the model without friction does not explain, its sensitivity to ``μ`` turns it
  into ``μ̂`` (docs/decisions/018-online-friction-estimate.md); with noisier gauges its bandwidths are lowered
  by the Kalman scaling (``friction_strain_floor``);
* the tool's rotation about E changes its compression: the force filter's model includes it, and while sliding
  on the unknown surface the set point moves along the tool axis by what the link's bending rotates in
  (``rotation_feedforward``; docs/decisions/019-force-estimate-under-noise.md).

The force filter and the ``P_j`` schedules are tuned with these (docs/decisions/007-force-filter-and-force-gains.md).
The elastic feed-forward of the planned slide and input shaping of its speed ramps are available and off by
default (docs/decisions/008-slide-feedforward-and-input-shaping.md); the cost per sample is in
docs/decisions/009-float-fast-paths-and-cost.md.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from control.estimation import EstimatorOptions, ModalRateObserver, make_estimator
from control.force_laws import (
    ForceGainSchedule,
    JungParameters,
    VelocityGainSchedule,
    force_loop_scale,
    make_force_law,
    tool_angle_beta,
    tool_length,
    tool_normal_cosine,
)
from control.laws import PositionLaw, friction_sensitivity, impedance_sample, tool_lever_force_floats
from control.models import ControllerModel, solve_floats
from control.noise_bandwidth import noise_scale
from control.position import DEFAULT_OUTPUT_WEIGHT, PositionGains, PositionOptions, default_gains
from control.setpoints import (
    PHASES,
    KnownSurfacePath,
    KnownSurfaceSetpoints,
    Setpoint,
    SpeedProfile,
    UnknownSurfaceSetpoints,
    _array2,
    _array3,
    lowpass_coefficient,
)
from control.state import IMPEDANCE_LOG_KEYS, ImpedanceState
from fem_data.errors import ParameterError
from lambda_exu.kinematics import carriages_for_tip
from lambda_exu.sensors import SensorReading

__all__ = [
    "SpeedProfile",
    "KnownSurfacePath",
    "ContactDetector",
    "ImpedanceOptions",
    "ImpedanceController",
    "contact_force_estimate",
    "CONTACT_ESTIMATOR",
    "PHASES",
]


@dataclass(frozen=True)
class ImpedanceOptions:
    """Options of :class:`ImpedanceController` (SI units).

    Attributes
    ----------
    force_filter_hz : float
        First-order low-pass of the force sensor in Hz for the force laws and the contact-force estimate
        (100 Hz: a 1.6 ms lag in the force loop). See docs/decisions/007-force-filter-and-force-gains.md.
    detector_filter_hz : float
        First-order low-pass of the force sensor in Hz for the contact detector (30 Hz: no false contact with
        0.03 N noise, tested).
    qe_filter_hz : float
        First-order low-pass in Hz of the part of ``q_e`` the quasi-static model misses, added to ``q_e,d``
        (flexible model, :meth:`control.setpoints.SurfaceSetpoints.elastic_setpoint`).
    theta_samples : int
        Samples between the two contact-point positions of eq. (13).
    theta_time_constant : float
        Time constant in s of the low-pass on θ (known surface; the unknown surface's with
        ``theta_ramp_fraction`` = 0).
    theta_ramp_fraction : float
        Unknown surface: θ's time constant as this fraction of the slide's ramp time (0.2: five time constants in
        a ramp, so that the direction of a wall other than the guessed one is found within the first ramp, and
        turned no faster than that needs; 0: ``theta_time_constant``). See
        docs/decisions/019-force-estimate-under-noise.md (fifth session).
    theta_min_speed : float
        θ is updated only while the commanded speed exceeds this fraction of ``v_d`` (-).
    approach_speed : float
        Unknown surface: speed along the tool axis toward the surface until contact, m/s.
    approach_ramp : float
        Time in s of the smooth ramp of the approach speed.
    settle : float
        Unknown surface: press time after the first contact before sliding, s.
    velocity_gains : VelocityGainSchedule
        ``A_n`` of eqs. (16)/(18). The default schedule on the unknown surface is multiplied by ``√σ``
        (``gain_scale``) where ``σ < 1``, as the contact position loop it adds to (decision 503); a schedule other
        than the default is used as it is.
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
        (:meth:`control.setpoints.SurfaceSetpoints.plan_slide`). Off by default: the free-motion stable
        inversion does not hold in contact (see docs/decisions/008-slide-feedforward-and-input-shaping.md).
    compensate_contact_force : bool
        Add the estimated contact force to the model of eq. (6) in the position law
        (:meth:`control.laws.PositionLaw.contact_compensation`); False: eq. (10) as is.
    friction_estimate : float
        ``μ̂``, the Coulomb coefficient assumed for the surface in the contact-force estimate
        (:func:`contact_force_estimate`); 0 (the default): frictionless. A lab does not know its wall's friction;
        the former default 0.1 was the simulated wall's (see docs/decisions/006-contact-force-estimate.md). The
        start value of the online estimate (``friction_adapt_hz``), which then replaces it.
    friction_velocity : float
        Regularization speed ``v_reg`` in m/s of the assumed friction, ``tanh(|v_p| / v_reg)`` of the planned
        contact-point speed ``v_p`` (docs/decisions/006-contact-force-estimate.md).
    slide_shaper : {"none", "zv", "zvd"}
        Unknown surface: input shaper of the slide's speed ramps (:class:`SpeedProfile`; the ramp time, the
        cruise window and the distance are unchanged). Off by default here (see
        docs/decisions/008-slide-feedforward-and-input-shaping.md); the registered flexible controller
        (:mod:`control.factories`) sets ``"zv"`` at its contact position loop's least damped closed-loop mode
        unless told otherwise (docs/decisions/503-contact-gains-from-the-model.md).
    slide_shaper_hz : float
        Frequency in Hz the shaper cancels.
    slide_shaper_hz2 : float
        With ``"zv"``: a second ZV stage at this frequency in Hz (0: none; :class:`SpeedProfile`).
    slide_shaper_modes : int
        For the registered flexible controller's rule (:mod:`control.factories`): shape against the contact
        position loop's 1 (default) or 2 least damped complex pole pairs (the second a ZV stage at the second
        pair's natural frequency; decision 019, fifth session: off, a trade).
    contact_onset : bool
        Time the unknown surface's press and slide from the contact's estimated onset
        (:attr:`ContactDetector.onset`) instead of the moment it is declared.
    contact_ramp : float
        Unknown surface: duration in s of the force law's reference ramp from the contact's declaration (a
        7th-order blend from the force measured then to ``f_d``, the approach speed faded out over the same
        time); 0: a step to ``f_d`` and a stop. 0.2 s, within the 0.3 s press (docs/decisions/017-contact-effort.md).
    press_ramp : float
        Known surface: the same ramp from the start of the press (the approach's feed-forward depth has brought
        the force near ``f_d`` by then); 0.1 s.
    force_estimator : {"kalman", "lowpass"}
        In contact, the tool force for the force laws and the contact-force estimate: ``"kalman"`` the
        :class:`ForceKalman` (the motion predicts the force's fast part, the sensor corrects at a gain set by
        its noise, ``robot.sensors.force_noise``); ``"lowpass"`` the ``force_filter_hz`` low-pass (before
        the contact both use the low-pass).
    force_rate_noise, force_bias_noise : float
        Process noise of :class:`ForceKalman`: N per sample on the force, N/s per sample on its rate bias.
    force_noise_floor : float
        Smallest force-sensor noise the filter assumes, N (a noise-free sensor: a gain of 0.96 on the
        measurement).
    friction_adapt_hz, friction_observer_hz : float
        Unknown surface, flexible model: the online friction estimate ``μ̂`` (it starts at ``friction_estimate``):
        the bandwidth in Hz of the observer of the gauges' ``q_e`` whose disturbance state is the bending the
        model does not explain, and the corner of the low-pass ``μ̂`` follows that disturbance over its
        sensitivity to ``μ`` while sliding (:meth:`ImpedanceController._adapt_friction`); 0 Hz: off, ``μ̂``
        stays ``friction_estimate`` (docs/decisions/018-online-friction-estimate.md). 30 / 5 Hz.
    known_friction_adapt_hz, known_friction_observer_hz : float
        The same on the known surface; off (0 Hz) by default / 10 Hz: 10 / 10 Hz meets the μ = 0.3 wall's known
        targets but leaves the known force NRMSE not converged in the plant (decision 018).
    known_tip_lever : bool
        Known surface, flexible model: the estimated contact force acts at the tool's tip, i.e. with the moment
        ``l d × F_c`` of the tool's lever on the link's end (:func:`control.laws.tool_lever_force_floats`; the
        plant applies it, the friction estimate's observer models it), in the drives' compensation, the model's
        ``q̈`` and the elastic set point; off (the default): at E. Off because on it is worse with the default
        ``μ̂ = 0`` (SPEC wall position NRMSE 0.381 → 0.748 %); with a friction estimate it is what makes the
        compensation want ``μ̂ ≈ 0.75 μ`` instead of ``≈ 0.5 μ`` (docs/decisions/018, fifth session).
    friction_max : float
        Upper bound of ``μ̂`` (-); 0.5.
    friction_strain_floor : float
        Strain-gauge noise (rms strain, -) up to which the friction estimate keeps the bandwidths above; with
        noisier gauges (``robot.sensors.strain_noise``) both are multiplied by ``(floor / strain_noise)^½``
        (:func:`control.noise_bandwidth.noise_scale`, the Kalman scaling): 0.72 µε, i.e. 3 / 18 Hz with the
        realistic preset's 2 µε (docs/decisions/019-force-estimate-under-noise.md).
    rotation_feedforward : bool
        Unknown surface, flexible model, while sliding: move the set point along the tool axis by the rate at
        which the link's bending rotates the tool and so changes its compression at a fixed end-effector
        (:meth:`control.setpoints.UnknownSurfaceSetpoints.rotation_feedforward`;
        docs/decisions/019-force-estimate-under-noise.md).
    rotation_feedforward_rate : {"estimate", "setpoint"}
        The bending rate of the rotation feed-forward: the estimator's ``q̇_e`` (the tool's actual rotation; the
        default) or the elastic set point's ``q̇_e,d`` (decision 019's first form).
    gain_scale : float or None
        The factor ``σ`` of the default ``P_j`` schedules (``known_gains``/``unknown_gains`` None; given
        schedules are used as they are): the known surface's times ``σ``, the unknown surface's times ``√σ``
        (with the position loop's ``√σ``, decision 503, its along-axis loop keeps its damping), and the unknown
        surface's default ``velocity_gains`` times ``√σ``; None (the
        default) from the robot's model,
        :func:`control.force_laws.force_loop_scale` (1 on the nominal robot, below 1 where the long link's second
        mode limits the force loop); a number in (0, 1]: that factor
        (docs/decisions/503-contact-gains-from-the-model.md).
    anti_windup : bool
        While a drive saturates, hold the force law's integration (known surface: the press depth δ and the
        path integral; unknown surface: the rotation feed-forward) and the force reference's ramp (a reference
        governor: the reference advances only while the drives have room), so that saturation does not wind the
        set point into the wall or away from it (decision 503). The unknown surface's eq. 17 keeps re-anchoring
        on the measured position (it has no memory to wind up; holding it made the set point stay while the
        robot moved and jump by ``P f_e / k`` when released: docs/decisions/505-slide-governor.md).
    slide_governor : bool
        Unknown surface: a reference governor on the slide (:class:`control.setpoints.SlideGovernor`): while the
        drive forces it commands stay, low-passed, above 90 % of their limits, the slide's profile runs on a
        slower clock (time dilation of the planned, shaped or unshaped, profile; down to 0.2 of its speed at the
        limit, the distance unchanged), so that the set point does not run away from a robot the drives cannot
        move as planned; below that the planned profile, sample for sample (docs/decisions/505-slide-governor.md).
    slide_gain_rescale : bool
        Unknown surface: once the slide has estimated the wall's normal (eq. 13), eq. (17)'s gain times
        ``(n̂ · d / c)²``, ``c`` the guessed wall's tool-wall cosine at the contact, so that a tilted wall gets the
        loop gain of the guessed one (:meth:`control.setpoints.UnknownSurfaceSetpoints.slide_gain_factor`; on by
        default; off: the paper's constant ``P_j``, ablation key ``slide-gain``;
        docs/decisions/019-force-estimate-under-noise.md).
    slide_gain_cosine : float
        A given ``c`` instead of the guessed wall's (0, the default: the guessed wall's).
    known_rotation_hz : float
        Known surface: the velocity set point includes the rate at which the tool's rotation (the link's angle
        and bending, eq. 12) moves the set point ``E_d = x_c − (l0 − δ) d``
        (:meth:`control.setpoints.KnownSurfaceSetpoints.rotation_rate`), its estimate low-passed at this corner in
        Hz; 0: off, ``ẋ_c + δ̇ d`` only, as before. 10 Hz, the contact estimator's velocity corner
        (``CONTACT_ESTIMATOR.velocity_filter_hz``): the rate is a velocity estimate, kept below the long link's
        second mode (docs/decisions/503-contact-gains-from-the-model.md, fourth session).
    known_tip_anchor : bool
        Known surface, flexible model, from the press on: the set point ``E_d`` of eq. (15) moved along the tool
        axis by the estimated contact point's lag behind the planned one along the path times ``t̂ · d``, with its
        rate, so that the press depth δ is set at the tip where it is, not where it was planned
        (:meth:`control.setpoints.KnownSurfaceSetpoints.tip_anchor`); False: eq. (15) as before
        (docs/decisions/503-contact-gains-from-the-model.md, fifth session).
    tangent_integral : float
        Known surface: gain in 1/s of the integral of the estimated contact point's error along the path
        added to the set point while sliding and holding (0: off). 3/s, below the first mode and the position
        loop (docs/decisions/017-contact-effort.md).
    """

    force_filter_hz: float = 100.0
    qe_filter_hz: float = 0.5
    theta_samples: int = 10
    theta_time_constant: float = 0.05
    theta_min_speed: float = 0.5
    theta_ramp_fraction: float = 0.2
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
    friction_estimate: float = 0.0
    friction_velocity: float = 0.003
    detector_filter_hz: float = 30.0
    slide_shaper: str = "none"
    slide_shaper_hz: float = 5.0
    slide_shaper_hz2: float = 0.0
    slide_shaper_modes: int = 1
    contact_onset: bool = True
    contact_ramp: float = 0.2
    press_ramp: float = 0.1
    tangent_integral: float = 3.0
    known_rotation_hz: float = 10.0
    known_tip_anchor: bool = False
    force_estimator: str = "kalman"
    force_rate_noise: float = 5e-4
    force_bias_noise: float = 0.02
    force_noise_floor: float = 1e-4
    friction_adapt_hz: float = 30.0
    friction_observer_hz: float = 5.0
    known_friction_adapt_hz: float = 0.0
    known_friction_observer_hz: float = 10.0
    known_tip_lever: bool = False
    friction_max: float = 0.5
    friction_strain_floor: float = 0.72e-6
    rotation_feedforward: bool = True
    rotation_feedforward_rate: str = "estimate"
    gain_scale: float | None = None
    anti_windup: bool = True
    slide_governor: bool = True
    slide_gain_cosine: float = 0.0
    slide_gain_rescale: bool = True

    def __post_init__(self) -> None:
        for name in ("force_filter_hz", "detector_filter_hz", "qe_filter_hz", "theta_time_constant", "approach_speed",
                     "approach_ramp", "max_depth", "friction_velocity"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), "> 0")
        if not self.theta_ramp_fraction >= 0:
            raise ParameterError("impedance.theta_ramp_fraction", self.theta_ramp_fraction, ">= 0 (0: off)")
        if not (isinstance(self.theta_samples, int) and self.theta_samples >= 1):
            raise ParameterError("impedance.theta_samples", self.theta_samples, "an integer >= 1")
        if not self.settle >= 0:
            raise ParameterError("impedance.settle", self.settle, ">= 0 s")
        for name in ("contact_ramp", "press_ramp"):
            if not getattr(self, name) >= 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), ">= 0 s")
        if self.rotation_feedforward_rate not in ("estimate", "setpoint"):
            raise ParameterError("impedance.rotation_feedforward_rate", self.rotation_feedforward_rate,
                                 "'estimate' or 'setpoint'")
        if self.force_estimator not in ("kalman", "lowpass"):
            raise ParameterError("impedance.force_estimator", self.force_estimator, "'kalman' or 'lowpass'")
        for name in ("force_rate_noise", "force_bias_noise", "force_noise_floor"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), "> 0")
        for name in ("friction_adapt_hz", "known_friction_adapt_hz"):
            if not getattr(self, name) >= 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), ">= 0 Hz")
        if not self.known_rotation_hz >= 0:
            raise ParameterError("impedance.known_rotation_hz", self.known_rotation_hz, ">= 0 Hz (0: off)")
        for name in ("friction_observer_hz", "known_friction_observer_hz"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"impedance.{name}", getattr(self, name), "> 0 Hz")
        if self.slide_shaper_modes not in (1, 2):
            raise ParameterError("impedance.slide_shaper_modes", self.slide_shaper_modes, "1 or 2")
        if not 0.0 <= self.slide_gain_cosine <= 1.0:
            raise ParameterError("impedance.slide_gain_cosine", self.slide_gain_cosine, "in [0, 1] (0: off)")
        if not self.friction_strain_floor > 0:
            raise ParameterError("impedance.friction_strain_floor", self.friction_strain_floor, "> 0")
        if not 0.0 <= self.friction_max < 1.0:
            raise ParameterError("impedance.friction_max", self.friction_max, "in [0, 1)")
        if not 0.0 <= self.friction_estimate < 1.0:
            raise ParameterError("impedance.friction_estimate", self.friction_estimate, "in [0, 1)")
        if self.gain_scale is not None and not (isinstance(self.gain_scale, (int, float))
                                                and 0.0 < self.gain_scale <= 1.0):
            raise ParameterError("impedance.gain_scale", self.gain_scale, "None or a number in (0, 1]")




class ContactDetector:
    """Contact from the measured tool force, with hysteresis and a persistence count (robust to noise).

    Contact is declared when the (low-passed) force exceeds ``on`` for ``samples`` consecutive samples and
    released when it stays below ``off`` for as many. The declaration comes late by the persistence, the time
    the force needs to rise to ``on`` and the filter's lag; :attr:`onset` estimates when the contact began: the
    force's rise from the last sample below ``off`` to the declaration extrapolated back to zero, minus the
    filter's time constant ``lag``.

    Parameters
    ----------
    on, off : float
        Thresholds in N (``off < on``). Choose ``on`` several standard deviations of the filtered sensor noise
        above zero (defaults 0.1 N / 0.05 N: for a 1 N task and up to ~0.03 N sensor noise).
    samples : int
        Persistence in samples.
    lag : float
        Time constant in s of the low-pass the force has been through (0: unfiltered).
    """

    def __init__(self, on: float = 0.1, off: float = 0.05, samples: int = 5, lag: float = 0.0):
        if not 0.0 < off < on:
            raise ParameterError("contact.off", off, f"in (0, on = {on:g}) N")
        if not (isinstance(samples, int) and samples >= 1):
            raise ParameterError("contact.samples", samples, "an integer >= 1")
        if not lag >= 0:
            raise ParameterError("contact.lag", lag, ">= 0 s")
        self.on, self.off, self.samples, self.lag = float(on), float(off), samples, float(lag)
        self.reset()

    def reset(self) -> None:
        self.in_contact = False
        self._count = 0
        self._quiet: tuple[float, float] | None = None  # (t, f) of the last sample below `off` while apart
        self.onset: float | None = None

    def update(self, f: float, t: float | None = None) -> bool:
        """Feed one filtered force sample (N) at time ``t`` (s; needed for :attr:`onset`); returns whether the tool
        is in contact."""
        crossing = (f < self.off) if self.in_contact else (f > self.on)
        self._count = self._count + 1 if crossing else 0
        if not self.in_contact and f <= self.off and t is not None:
            self._quiet = (t, f)
        if self._count >= self.samples:
            self.in_contact = not self.in_contact
            self._count = 0
            if self.in_contact and t is not None:
                self.onset = self._onset(f, t)
        return self.in_contact

    def _onset(self, f: float, t: float) -> float:
        if self._quiet is None:
            return t
        t_q, f_q = self._quiet
        slope = (f - f_q) / (t - t_q) if t > t_q else 0.0
        start = t_q - max(f_q, 0.0) / slope if slope > 0 else t_q
        return min(start - self.lag, t_q)



#: the estimator of the impedance controller unless told otherwise: the two-state rate observer (no disturbance
#: state; the contact force is in the acceleration it is given) at 8 Hz with its q̂_e, and the carriages'
#: velocity signals through a 10 Hz complementary filter, see the module docstring and
#: docs/decisions/017-contact-effort.md
CONTACT_ESTIMATOR = EstimatorOptions(rate="observer", observer_disturbance=False, observer_hz=8.0, filter_qe=True,
                                     velocity_filter_hz=10.0)


def contact_force_estimate(f: float, d: np.ndarray, normal: np.ndarray, v_path: np.ndarray | None,
                           friction: float, friction_velocity: float) -> np.ndarray:
    """Force of the surface on the tool from the measured (filtered) tool force.

    ``F_c = N (n̂ + μ̂ w)`` with ``n̂`` the surface normal (toward the robot), ``w = −tanh(|v_p| / v_reg) t̂_p``
    the direction of the sliding friction against the planned motion ``v_p`` of the contact point (``t̂_p`` its
    direction in the surface plane), ``μ̂`` = ``friction`` and ``N`` from the measured axial force
    ``f = −F_c · d`` (``d`` the tool axis), i.e. ``N = f / (−d · (n̂ + μ̂ w))`` with the denominator bounded
    below by 0.2 (a tool nearly parallel to the surface). Against the planned motion the friction term is a
    feed-forward (docs/decisions/006-contact-force-estimate.md).

    Parameters
    ----------
    f : float
        Measured axial tool force in N (compression positive).
    d : ndarray, shape (2,)
        Unit tool axis.
    normal : ndarray, shape (2,)
        Unit surface normal toward the robot.
    v_path : ndarray, shape (2,) or None
        Planned contact-point velocity in m/s; None: frictionless.
    friction : float
        ``μ̂`` (-).
    friction_velocity : float
        ``v_reg`` in m/s.

    Returns
    -------
    ndarray, shape (2,)
        ``F_c`` in N.
    """
    return np.array(_contact_force_floats(f, d, normal, v_path, friction, friction_velocity))


def _contact_force_floats(f: float, d, normal, v_path, friction: float,
                          friction_velocity: float) -> tuple[float, float]:
    """:func:`contact_force_estimate` as a pair of floats (2-vectors: arrays or pairs)."""
    # plain floats: a handful of 2-vector operations cost less than numpy's per-call overhead
    n0, n1 = normal.tolist() if isinstance(normal, np.ndarray) else normal
    d0, d1 = d.tolist() if isinstance(d, np.ndarray) else d
    g0, g1 = n0, n1  # n_hat + mu w
    if friction > 0.0 and v_path is not None:
        p0, p1 = v_path.tolist() if isinstance(v_path, np.ndarray) else v_path
        vn = p0 * n0 + p1 * n1
        t0, t1 = p0 - vn * n0, p1 - vn * n1
        speed = math.hypot(t0, t1)
        if speed > 1e-12:
            c = -friction * math.tanh(speed / friction_velocity) / speed
            g0, g1 = n0 + c * t0, n1 + c * t1
    scale = f / -tool_normal_cosine(g0, g1, d0, d1)
    return scale * g0, scale * g1


class ForceKalman:
    """Steady-state Kalman filter of the tool force in contact, the motion as its known input.

    State ``[f, b]``: the axial tool force (N) and a bias ``b`` (N/s) of its predicted rate. With the tip held on
    the surface (massless tip, SPEC section 2) the tool spring is compressed by the end-effector's motion toward
    the surface and by the tool's rotation about E: from ``n̂ · (E + l d) = const`` (``l = l0 − f/k`` the loaded
    tool length), ``ḟ = k (Ė · n̂ + l β̇ (n̂ · d⊥)) / (n̂ · d)`` (``n̂`` the surface normal toward the robot,
    ``d = (sin β, cos β)`` the tool axis, ``d⊥ = ∂d/∂β``, ``β̇`` the tool's rotation rate given by the caller;
    ``n̂ · d`` bounded above by −0.2, :func:`control.force_laws.tool_normal_cosine`). Per sample ``T``::

        f⁻ = f + T (ḟ − b),   b⁻ = b,   y = f + v   (the force sensor)

    with white errors of standard deviation ``rate_noise`` (N per sample) on ``f`` and ``bias_noise`` (N/s per
    sample) on ``b``, and the measurement noise ``force_noise`` (the sensors' data, ``robot.sensors``) or
    ``floor`` if larger. The gain is the steady-state Kalman gain (``scipy.linalg.solve_discrete_are``). With
    the realistic preset's 0.02 N both error poles lie at about 4 Hz (the sensor's noise is averaged over
    ~40 ms while the motion carries the fast part of the force); on a noise-free sensor the gain on ``f`` is
    0.96 (the measurement, nearly unfiltered). The bias state takes up what the rate model misses (the
    estimated q̇_e's bias, a soft wall). See docs/decisions/017-contact-effort.md and, for the rotation term,
    docs/decisions/019-force-estimate-under-noise.md.

    Parameters
    ----------
    k : float
        Tool stiffness in N/m.
    sample_time : float
        In s.
    force_noise, rate_noise, bias_noise, floor : float
        Standard deviations (N, N per sample, N/s per sample, N).
    """

    def __init__(self, k: float, sample_time: float, force_noise: float, rate_noise: float, bias_noise: float,
                 floor: float):
        import scipy.linalg

        T = self.sample_time = float(sample_time)
        self.k = float(k)
        F = np.array([[1.0, -T], [0.0, 1.0]])
        H = np.array([[1.0, 0.0]])
        Q = np.diag([float(rate_noise) ** 2, float(bias_noise) ** 2])
        R = np.array([[max(float(force_noise), float(floor)) ** 2]])
        P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
        K = P @ H.T / float((H @ P @ H.T + R)[0, 0])
        self.gain = (float(K[0, 0]), float(K[1, 0]))
        self.bias = 0.0

    def reset(self) -> None:
        """Forget the bias (the force restarts from the caller's value)."""
        self.bias = 0.0

    def update(self, f: float, y: float, E_dot: np.ndarray, d: np.ndarray, normal: np.ndarray,
               beta_dot: float = 0.0, length: float = 0.0) -> float:
        """The force (N) at this sample from the last estimate ``f`` (N), the measurement ``y`` (N), the estimated
        end-effector velocity ``E_dot`` (m/s), the tool axis ``d``, the surface normal ``normal`` (2-vectors: arrays
        or pairs), the tool's rotation rate ``beta_dot`` (rad/s) and its loaded length ``length`` (m; 0: no rotation
        term)."""
        n0, n1 = normal.tolist() if isinstance(normal, np.ndarray) else normal
        d0, d1 = float(d[0]), float(d[1])
        nd = tool_normal_cosine(n0, n1, d0, d1)
        rate = self.k * (n0 * float(E_dot[0]) + n1 * float(E_dot[1]) + length * beta_dot * (n0 * d1 - n1 * d0)) / nd
        pred = f + (rate - self.bias) * self.sample_time
        e = y - pred
        self.bias += self.gain[1] * e
        return pred + self.gain[0] * e


class ImpedanceController:
    """Hybrid force/position controller: the impedance part in front of the position law (Fig. 4).

    A :class:`lambda_exu.sensors.Controller` (``sample_time`` + ``__call__(reading) -> [F1, F2]``), composed of
    an estimator (:class:`~control.estimation.SensorEstimator`), a contact detector, a surface set-point
    source (:class:`~control.setpoints.KnownSurfaceSetpoints` or
    :class:`~control.setpoints.UnknownSurfaceSetpoints`, with the force law) and the position law of eq. (10)
    (:class:`~control.laws.PositionLaw`); the per-sample state is :attr:`state`
    (:class:`~control.state.ImpedanceState`).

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
        Gains of eq. (10); default :func:`control.position.default_gains` at the start pose.
    position_options : PositionOptions, optional
    start : ndarray, shape (2,), optional
        End-effector position at rest at the start (for the position law's default gains), m; default the
        rigid pose of ``model.robot.s_nominal``.
    sample_time : float, optional
        Default ``model.robot.sample_time``.
    estimator_options : EstimatorOptions, optional
        Options of the state estimator; default the two-state model-based rate observer for ``q̇_e``
        (``EstimatorOptions(rate="observer", observer_disturbance=False)``, module docstring).

    Attributes
    ----------
    model : ControllerModel
        The model with the output weight μ used.
    estimator, detector, setpoints, law
        The parts.
    state : ImpedanceState
        Everything that changes per sample, including the log.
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
        if v_d is not None and not v_d > 0:
            raise ParameterError("v_d", v_d, "> 0 m/s")
        self.options = opt = options or ImpedanceOptions()
        robot = model.robot
        self.robot = robot
        self.sample_time = dt = float(robot.sample_time if sample_time is None else sample_time)
        self.f_d = float(f_d)
        self.k = robot.tool.stiffness
        self.l0 = robot.tool.free_length
        self.known = known_path is not None
        # the default schedules scaled for the robot at hand (force_laws.force_loop_scale, decision 503)
        self.gain_scale = (force_loop_scale(robot, dt) if opt.gain_scale is None else float(opt.gain_scale))
        known_gains = opt.known_gains or ForceGainSchedule.known_default().scaled(self.gain_scale)
        unknown_gains = opt.unknown_gains or ForceGainSchedule.unknown_default().scaled(math.sqrt(self.gain_scale))
        if known_path is None and self.gain_scale < 1.0 and opt.velocity_gains == VelocityGainSchedule():
            # eq. (18)'s A_n is a velocity feedback of the contact loop: slowed by √σ with it (decision 503)
            self.options = opt = replace(opt, velocity_gains=opt.velocity_gains.scaled(math.sqrt(self.gain_scale)))
        laws = {"paper": {"known": known_gains, "unknown": unknown_gains}, "jung": {"parameters": opt.jung}}
        if force_law not in laws:
            raise ParameterError("force_law", force_law, "one of 'paper', 'jung'")
        law_opts = {k: v for k, v in laws[force_law].items() if v is not None}
        self.force_law = make_force_law(force_law, self.k, self.f_d, depth_limits=(-opt.max_depth, opt.max_depth),
                                        **law_opts)
        if start is None:
            from lambda_exu.kinematics import rigid_pose

            start = rigid_pose(robot, *robot.s_nominal).E
        start = np.asarray(start, dtype=float).reshape(2)
        if estimator_options is None:
            estimator_options = CONTACT_ESTIMATOR
        position_options = position_options or PositionOptions()
        mu = position_options.output_weight
        self.model = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT if mu is None else mu)
        self.flexible = self.model.flexible
        self.mu = float(self.model.output_weight) if self.flexible else 1.0
        if position_gains is None:
            position_gains = default_gains(self.model, self.model.initial_state(carriages_for_tip(robot, start)))
        self.law = PositionLaw(self.model, position_gains, position_options)
        self.estimator = make_estimator(self.model, dt, estimator_options)
        self.r = float(self.model.inertia.mode.tip_slope) if self.flexible else 0.0
        # where the blocks the sample reads start in the model's flat output (ModelTerms.flat_list)
        ix = self.model._index
        self._offsets = {name: ix[name][0] for name in ("q_dot", "x", "J", "J_dot_q_dot", "f_bar", "M_bar", "J_c")}
        self._ix_friction = (self._offsets["J_c"] + self.model.n_i * self.model.n_i, self._offsets["M_bar"])
        self._force_limits = np.array([robot.slider1.force_limit, robot.slider2.force_limit])
        self._force_limits_list = self._force_limits.tolist()
        self._a_force = lowpass_coefficient(opt.force_filter_hz, dt)
        self._a_detect = lowpass_coefficient(opt.detector_filter_hz, dt)
        self.force_filter = (ForceKalman(self.k, dt, robot.sensors.force_noise, opt.force_rate_noise,
                                         opt.force_bias_noise, opt.force_noise_floor)
                             if opt.force_estimator == "kalman" else None)
        # the online friction estimate: the link's unexplained bending acceleration (an observer of the gauges'
        # q_e with a disturbance state on the model's prediction) over its sensitivity to mu
        adapt_hz, observer_hz = ((opt.known_friction_adapt_hz, opt.known_friction_observer_hz) if self.known
                                 else (opt.friction_adapt_hz, opt.friction_observer_hz))
        # noisier gauges: both bandwidths lowered by the Kalman scaling (noise_scale; decision 019)
        scale = noise_scale(robot.sensors.strain_noise, opt.friction_strain_floor)
        adapt_hz, observer_hz = adapt_hz * scale, observer_hz * scale
        self._mu_observer = (ModalRateObserver(dt, observer_hz, disturbance=True)
                             if adapt_hz > 0.0 and self.model.flexible else None)
        self._a_mu = lowpass_coefficient(adapt_hz, dt) if adapt_hz > 0.0 else 0.0
        self.detector = ContactDetector(opt.contact_on, opt.contact_off, opt.contact_samples,
                                        lag=1.0 / (2.0 * math.pi * opt.detector_filter_hz))
        if self.known:
            self.setpoints = KnownSurfaceSetpoints(known_path, known_normal, self.f_d, self.model, self.force_law,
                                                   opt, dt)
            self.profile = known_path.profile
        else:
            self.profile = SpeedProfile(float(v_d), float(slide_length), float(slide_ramp), opt.slide_shaper,
                                        opt.slide_shaper_hz, opt.slide_shaper_hz2)
            self.setpoints = UnknownSurfaceSetpoints(float(v_d), self.profile, slide_direction, self.model,
                                                     self.force_law, opt, dt)
        self.reset()

    @property
    def known_path(self) -> KnownSurfacePath | None:
        """The known surface's contact-point path (None for the unknown surface)."""
        return self.setpoints.path if self.known else None

    @property
    def known_normal(self) -> np.ndarray | None:
        """The known surface's unit normal toward the robot (None for the unknown surface)."""
        return self.setpoints.known_normal if self.known else None

    @property
    def gains(self) -> PositionGains:
        """The gains of eq. (10)."""
        return self.law.gains

    @property
    def log(self) -> dict[str, list]:
        """Per-sample log (``state.log``)."""
        return self.state.log

    def reset(self) -> None:
        """Start again (estimator, detector, force law, per-sample state)."""
        self.estimator.reset()
        self.detector.reset()
        if self.force_filter is not None:
            self.force_filter.reset()
        self.force_law.reset()
        if self._mu_observer is not None:
            self._mu_observer.reset()
        self.mu_hat = self.options.friction_estimate
        self._qe_lever = 0.0
        self._lever_in = None
        self._log_appends = None
        self.state = ImpedanceState(tips=deque(maxlen=self.options.theta_samples + 1))
        self.setpoints.start(self.state)

    @property
    def t_first_contact(self) -> float | None:
        """Time of the first detected contact in s (None: none yet)."""
        return self.state.t_contact

    def slide_window(self) -> tuple[float, float] | None:
        """Start and end of the slide (the commanded motion along the surface) in s; None before contact
        (unknown surface)."""
        return self.setpoints.slide_window(self.state)

    def cruise_window(self) -> tuple[float, float] | None:
        """The constant-speed part of the slide in s (None as :meth:`slide_window`)."""
        w = self.slide_window()
        if w is None:
            return None
        prof = self.profile
        return w[0] + prof.ramp, w[0] + prof.ramp + prof.cruise_time

    def end_effector_estimates(self) -> tuple[np.ndarray, np.ndarray]:
        """The controller's own estimate of the end-effector E at each sample so far: times (s) and positions
        (m, shape (k, 2))."""
        log = self.state.log
        return np.asarray(log["t"], dtype=float), np.asarray(log["E_estimate"], dtype=float).reshape(-1, 2)

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log as arrays (one row per controller sample)."""
        return {k: np.asarray(v) for k, v in self.state.log.items()}

    # ------------------------------------------------------------------ the sample
    def __call__(self, reading: SensorReading) -> np.ndarray:
        """Drive forces ``u = [F1, F2]`` in N (unsaturated; the plant saturates and reports).

        1. estimate ``q_i, q̇_i``, evaluate the model (eqs. 1–9), E and Ė from the controlled output;
        2. filter the force, update the contact detector;
        3. β (eq. 12) and the tool axis ``d = (sin β, cos β)``;
        4. ``u`` from eq. (10) for the set point computed at the previous sample, minus the estimated contact
           force's share; the model's ``q̈_e`` (with that force) for the estimator's next prediction;
        5. the contact point ``E + (l0 − f/k) d``, then the set point for ``t + Δt`` (eqs. 13–19).
        """
        st = self.state
        model = self.model
        est = self.estimator.update(reading, st.q_i_ddot)
        q_i, q_i_dot = est.q_i, est.q_i_dot
        if type(q_i) is np.ndarray and type(q_i_dot) is np.ndarray and q_i.dtype == q_i_dot.dtype == np.float64:
            # the model evaluated with the estimate's lists (ControllerModel.evaluate_arrays_lists: the same terms)
            qd = q_i_dot.tolist()
            terms, q_list = model.evaluate_arrays_lists(q_i, q_i_dot, q_i.tolist(), qd)
        else:
            terms = model.evaluate(q_i, q_i_dot)
            qd, q_list = terms.q_i_dot.tolist(), terms.q.tolist()
        st.estimate, st.terms = est, terms
        t = float(est.t)
        mu_obs = self._mu_observer
        if mu_obs is not None:
            # the friction estimate's observer: this sample's gauges, the prediction of the last sample
            mu_obs.update(est.q_e_raw, (0.0 if st.q_i_ddot is None else float(st.q_i_ddot[2])) + self._qe_lever)
            self._qe_lever = 0.0
        # on plain floats from here: the model's blocks read from its flat list (ModelTerms.flat_list), 2-vectors
        # as pairs of floats, arrays made only where the state and the set points keep them (decision 104)
        F = terms.flat_list
        ix = self._offsets
        n_i = model.n_i
        flexible = self.flexible
        alpha1 = q_list[n_i]
        alpha1_dot = F[ix["q_dot"] + n_i]
        q_e = q_list[2] if flexible else 0.0
        q_e_dot = qd[2] if flexible else 0.0
        st.q_e, st.q_e_dot = q_e, q_e_dot
        a = ix["x"]
        x0, x1 = F[a], F[a + 1]
        a = ix["J"]
        J = F[a:a + 2 * n_i]
        # E from the controlled output: E = x_mu + (1 - mu) Delta(alpha1, q_e)  (mu = 1: E itself); E_dot likewise
        w = 1.0 - self.mu
        if flexible:
            xd0 = J[0] * qd[0] + J[1] * qd[1] + J[2] * qd[2]
            xd1 = J[3] * qd[0] + J[4] * qd[1] + J[5] * qd[2]
            # Delta and its Jacobian (ControllerModel.tip_deflection / tip_deflection_jacobian)
            ux, uy = model._u_E
            c, s = math.cos(alpha1), math.sin(alpha1)
            dq0, dq1 = c * ux - s * uy, s * ux + c * uy
            da0, da1 = q_e * (-s * ux - c * uy), q_e * (c * ux - s * uy)
            wq = w * q_e
            E0, E1 = x0 + wq * (c * ux - s * uy), x1 + wq * (s * ux + c * uy)
            Ed0 = xd0 + w * (dq0 * q_e_dot + alpha1_dot * da0)
            Ed1 = xd1 + w * (dq1 * q_e_dot + alpha1_dot * da1)
        else:
            E0, E1 = x0, x1
            Ed0 = J[0] * qd[0] + J[1] * qd[1]
            Ed1 = J[2] * qd[0] + J[3] * qd[1]
        # force, contact, tool axis
        f_raw = float(reading.force)
        beta = tool_angle_beta(alpha1, q_e, self.r)
        d0, d1 = math.sin(beta), math.cos(beta)  # direction(beta)
        st.d = _array2(d0, d1)
        st.f_detect += self._a_detect * (f_raw - st.f_detect)
        was = self.detector.in_contact
        contact = self.detector.update(st.f_detect, t)
        normal = None
        if self.force_filter is not None and was:
            # in contact: the tool force from the Kalman filter on the motion (ForceKalman)
            normal = self.setpoints._normal_pair(st, d0, d1)
            # the tool's rotation: the link's angle and its bending at the elastic set point's rate (decision 019)
            st.f = self.force_filter.update(st.f, f_raw, (Ed0, Ed1), (d0, d1), normal,
                                            -(alpha1_dot + self.r * st.qe_rate),
                                            tool_length(st.f, self.k, self.l0))
        else:
            st.f += self._a_force * (f_raw - st.f)
        f = st.f
        lever = tool_length(f, self.k, self.l0)  # the tool's loaded length at this sample's force
        if contact and not was and st.t_contact is None:
            # the contact began before it was declared: the slide is timed from the estimated onset
            st.t_contact = self.detector.onset if self.options.contact_onset else t
            self.setpoints.on_contact(st, t)
            normal = None
        # u for the set point computed at the previous sample (x'_d(t) = g(..., t - dt))
        if st.setpoint is None:
            st.setpoint = Setpoint(np.array([x0, x1]), np.zeros(2), np.zeros(2), q_e, 0.0)
        law = self.law
        touching = f > 0.0
        v_path = st.v_path
        F_c = None
        if touching:
            if normal is None:
                normal = self.setpoints._normal_pair(st, d0, d1)
            F_c = _contact_force_floats(f, (d0, d1), normal, v_path, self.mu_hat, self.options.friction_velocity)
        if flexible and law.floats:
            # eq. (10), J_E, Q = J_E^T F_c, its compensation and the model's q_i_ddot in one float function
            # (control.laws.impedance_sample_floats; compiled by numba when enabled)
            sp = st.setpoint
            pf = st.setpoint_floats
            if pf is not None and pf[0] is sp:  # the set point's floats, kept by the surface set points
                spf = pf[1]
            else:
                x_d, xd_dot, xd_ddot = sp.x_d, sp.xd_dot, sp.xd_ddot
                spf = ((*x_d.tolist(), *xd_dot.tolist(), *xd_ddot.tolist(), float(sp.qe_d), float(sp.qed_d))
                       if type(x_d) is np.ndarray and type(xd_dot) is np.ndarray and type(xd_ddot) is np.ndarray
                       else (*map(float, x_d), *map(float, xd_dot), *map(float, xd_ddot), float(sp.qe_d),
                             float(sp.qed_d)))
            KP, KD, KE = law._gains4
            a, b, m, c = ix["J_dot_q_dot"], ix["f_bar"], ix["M_bar"], ix["J_c"] + 9
            Fc0, Fc1 = F_c if touching else (0.0, 0.0)
            (u0, u1, Q0, Q1, Q2, a0, a1, a2, E00, E01, E02, E10, E11, E12) = impedance_sample()(
                x0, x1, tuple(J), (F[a], F[a + 1]), tuple(F[m:m + 9]), (F[b], F[b + 1], F[b + 2]),
                (F[c], F[c + 1], F[c + 2]), KP, KD, KE, law._force_limits, q_e, qd[0], qd[1], qd[2], spf,
                float(est.qe_ddot_error), law._compensate, touching, bool(self.options.compensate_contact_force),
                w, da0, da1, dq0, dq1, Fc0, Fc1)
            lever_acc = None
            if touching and self.known and self.options.known_tip_lever:
                # the contact force at the tool's tip (decision 018, fifth session): the lever's generalized force
                ja, mb, fa = ix["J_c"] + n_i * n_i, ix["M_bar"], ix["f_bar"]
                L0, L1, L2 = tool_lever_force_floats((F[ja], F[ja + 1], F[ja + 2]), self.r, lever, d0, d1, Fc0, Fc1)
                if self.options.compensate_contact_force:
                    c0, c1 = law.contact_compensation_floats(F, (L0, L1, L2))
                    u0, u1 = u0 - c0, u1 - c1
                Q0, Q1, Q2 = Q0 + L0, Q1 + L1, Q2 + L2
                lim0, lim1 = self._force_limits_list
                a0, a1, a2 = solve_floats(F[mb:mb + 9], (F[fa] + min(max(u0, -lim0), lim0) + Q0,
                                                         F[fa + 1] + min(max(u1, -lim1), lim1) + Q1, F[fa + 2] + Q2))
                lever_acc = solve_floats(F[mb:mb + 9], (L0, L1, L2))[2]
            self._lever_in = lever_acc
            st.Q_contact = _array3(Q0, Q1, Q2) if touching else np.zeros(3)
            if touching and mu_obs is not None and was and v_path is not None:
                self._adapt_friction(f, (d0, d1), normal, v_path, ((E00, E01, E02), (E10, E11, E12)), terms, F_c,
                                     lever)
            st.q_i_ddot = (a0, a1, a2)
        else:
            if law.floats:
                u0, u1, _ = law.drive_floats(F, q_e, qd, st.setpoint, est.qe_ddot_error)
            else:
                u0, u1 = law(terms, est.q_i, est.q_i_dot, st.setpoint, est.qe_ddot_error).u.tolist()
            if touching:
                # the end-effector Jacobian J_E = dE/dq_i: the output's J plus the (1 - mu) Delta part
                if flexible:
                    a = ix["J_c"] + n_i * n_i  # the row of alpha1 in J_c
                    j0, j1, j2 = F[a:a + 3]
                    J_E = ((J[0] + w * (da0 * j0), J[1] + w * (da0 * j1), J[2] + w * (da0 * j2 + dq0)),
                           (J[3] + w * (da1 * j0), J[4] + w * (da1 * j1), J[5] + w * (da1 * j2 + dq1)))
                else:
                    J_E = ((J[0], J[1]), (J[2], J[3]))
                if mu_obs is not None and was and v_path is not None:
                    self._adapt_friction(f, (d0, d1), normal, v_path, J_E, terms, F_c, lever)
                Fc0, Fc1 = F_c
                Q = [J_E[0][k] * Fc0 + J_E[1][k] * Fc1 for k in range(n_i)]
                st.Q_contact = np.array(Q)
                if self.options.compensate_contact_force:
                    if law.floats:
                        c0, c1 = law.contact_compensation_floats(F, Q)
                    else:
                        c0, c1 = law.contact_compensation(terms, st.Q_contact).tolist()
                    u0, u1 = u0 - c0, u1 - c1
            else:
                Q = [0.0] * n_i
                st.Q_contact = np.zeros(n_i)
            if flexible:
                # the rate observer predicts q_e with the model's acceleration: include the contact force
                lim0, lim1 = self._force_limits_list
                a, b = ix["f_bar"], ix["M_bar"]
                fb0, fb1, fb2 = F[a:a + 3]
                st.q_i_ddot = solve_floats(F[b:b + 9], (fb0 + min(max(u0, -lim0), lim0) + Q[0],
                                                        fb1 + min(max(u1, -lim1), lim1) + Q[1], fb2 + 0.0 + Q[2]))
        st.u_command = (u0, u1)  # for the set point's anti-windup (SurfaceSetpoints.saturated)
        # the contact point, E and the 2-vectors passed to the set points as pairs of floats (they read floats)
        st.tips.append((E0 + lever * d0, E1 + lever * d1))
        st.E_now = E = (E0, E1)
        t_next = t + self.sample_time
        sp, phase, depth, x_c = self.setpoints.update(st, terms, t, t_next, f, (d0, d1), (Ed0, Ed1), (x0, x1),
                                                      alpha1)
        st.setpoint = sp
        self._log(st, t, phase, contact, f, beta, depth, x_c, sp, E, q_e)
        return _array2(u0, u1)

    def _adapt_friction(self, f: float, d, normal, v_path, J_E, terms, F_c, lever: float | None = None) -> None:
        """Update ``μ̂`` (:attr:`mu_hat`) from the link's bending the model does not explain (in contact).

        The observer ``_mu_observer`` fits the gauges' ``q_e`` with the model's ``q̈_e`` and a disturbance state
        ``d_e``; its prediction (set here for the next sample) is the model's with the contact force at the
        tool's tip (the contact point's Jacobian: the tool's lever on the link's end) and without the assumed
        friction, so that ``d_e`` is the bending acceleration of all the friction there is. Its sensitivity to
        ``μ`` is ``s = [M̄⁻¹ J_tipᵀ ∂F_c/∂μ]_e``; while the planned contact point slides (faster than
        ``3 v_reg``) ``μ̂`` follows ``d_e / s`` through a ``friction_adapt_hz`` low-pass, bounded to
        ``0 … friction_max`` (docs/decisions/018-online-friction-estimate.md).

        On floats: ``d``, ``normal``, ``v_path`` and ``F_c`` 2-vectors (arrays or pairs), ``J_E`` the
        end-effector Jacobian (2 rows of 3), ``terms`` the model's terms (:class:`control.models.ModelTerms`);
        ``lever`` the tool's loaded length at ``f`` if known (:func:`control.force_laws.tool_length`).
        """
        opt = self.options
        dmu = 0.01
        G0, G1 = _contact_force_floats(f, d, normal, v_path, self.mu_hat + dmu, opt.friction_velocity)
        F0, F1 = F_c.tolist() if isinstance(F_c, np.ndarray) else F_c
        dF0, dF1 = (G0 - F0) / dmu, (G1 - F1) / dmu
        if lever is None:
            lever = tool_length(f, self.k, self.l0)
        F = terms.flat_list
        a, m = self._ix_friction  # the row of alpha1 in J_c; M_bar
        (E00, E01, E02), (E10, E11, E12) = J_E[0], J_E[1]
        # the lever's share of the estimated contact force and the sensitivity s (control.laws)
        lever_acc, s = friction_sensitivity()(tuple(F[m:m + 9]), (F[a], F[a + 1], F[a + 2]), self.r, lever,
                                              float(d[1]), -float(d[0]), (E00, E01, E02, E10, E11, E12),
                                              F0, F1, dF0, dF1)
        # (with known_tip_lever the model's q_e_ddot has the lever's share already)
        self._qe_lever = (lever_acc if self._lever_in is None else 0.0) - self.mu_hat * s
        vp0, vp1 = v_path.tolist() if isinstance(v_path, np.ndarray) else v_path
        if s == 0.0 or math.hypot(vp0, vp1) < 3.0 * opt.friction_velocity:
            return
        target = self._mu_observer.d / s
        self.mu_hat = min(max(self.mu_hat + self._a_mu * (target - self.mu_hat), 0.0), opt.friction_max)

    def _log(self, st: ImpedanceState, t, phase, contact, f, beta, depth, x_c, sp, E, q_e) -> None:
        log = st.log
        appends = self._log_appends
        if appends is None or appends[0] is not log:
            # the lists' append methods, bound once per log (IMPEDANCE_LOG_KEYS' order)
            appends = self._log_appends = (log, *(log[k].append for k in IMPEDANCE_LOG_KEYS))
        (_, a_t, a_phase, a_contact, a_force, a_beta, a_theta, a_depth, a_E_desired, a_x_contact, a_v_command,
         a_E_estimate, a_q_e, a_q_e_desired) = appends
        a_t(t)
        a_phase(PHASES[phase])
        a_contact(contact)
        a_force(f)
        a_beta(beta)
        a_theta(st.theta)
        a_depth(depth)
        a_E_desired(st.E_desired)
        a_x_contact(x_c)
        a_v_command(sp[1])
        a_E_estimate(E)
        a_q_e(q_e)
        a_q_e_desired(st.qe_bar)
