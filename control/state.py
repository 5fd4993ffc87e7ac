"""Per-sample state of the composed controllers, kept in one place (the Data half of a Model/Data split).

The parts of a controller (:mod:`control.estimation`, :mod:`control.setpoints`, :mod:`control.laws`) are
built once and do not change; what changes from sample to sample lives in one of these dataclasses, owned by
the controller and passed to the parts that need it. ``reset()`` of a controller replaces its state by a
fresh one.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ControllerState", "ImpedanceState", "IMPEDANCE_LOG_KEYS"]


@dataclass
class ControllerState:
    """What a position controller carries from one sample to the next.

    Attributes
    ----------
    estimate : EstimatedState or None
        The estimate used at the last sample.
    terms : ModelTerms or None
        The model terms evaluated there.
    q_i_ddot : tuple of float or None
        The model's ``q̈_i`` (m/s², eq. 6) under the input held since the last sample: the estimator's
        prediction input at the next sample (None before the first sample).
    history : list of tuple
        Per sample ``(t, q_i)``: the estimates, for evaluation after the run.
    """

    estimate: Any = None
    terms: Any = None
    q_i_ddot: tuple | None = None
    history: list = field(default_factory=list)


#: per-sample log of the impedance controller (:attr:`control.impedance.ImpedanceController.log`)
IMPEDANCE_LOG_KEYS = ("t", "phase", "contact", "force", "beta", "theta", "depth", "E_desired", "x_contact_desired",
                      "v_command", "E_estimate", "q_e", "q_e_desired")


@dataclass
class ImpedanceState(ControllerState):
    """What the hybrid force/position controller carries from one sample to the next (SI units).

    Attributes
    ----------
    f, f_detect : float
        The tool force for the force laws (low-passed before the contact, from
        :class:`control.impedance.ForceKalman` in contact) and the low-passed one of the contact detector, N.
    d : ndarray, shape (2,)
        Tool axis ``(sin β, cos β)`` at the last sample (eq. 12).
    q_e, q_e_dot : float
        Estimated elastic coordinate and rate at the last sample (0 for the rigid model).
    E_now : tuple of float or None
        Estimated end-effector position at the last sample, m (a pair of floats).
    tips : deque of tuple
        The last ``theta_samples + 1`` estimated contact points (eq. 13), pairs of floats (the set points also
        read 2-arrays).
    theta : float
        Direction of motion along the surface θ, rad (eq. 13: from +y toward +x).
    t_contact : float or None
        Time of the first detected contact, s.
    setpoint : Setpoint or None
        The set point computed at the last sample for this one (eq. 14).
    setpoint_floats : tuple or None
        ``(setpoint, floats)``: the surface set points' :attr:`setpoint` and its eight numbers
        ``(*x_d, *xd_dot, *xd_ddot, qe_d, qed_d)`` as floats, for the position law's float path (used only while
        ``setpoint_floats[0] is setpoint``).
    E_desired : ndarray or tuple of float, shape (2,), or None
        Desired end-effector position of that set point, m (the known surface: a pair of floats).
    v_path : tuple of float or None
        Planned contact-point velocity, m/s (the assumed friction acts against it), a pair of floats.
    Q_contact : ndarray, shape (n_i,) or None
        Estimated generalized contact force on the model's ``q_i``, N.
    qe_bar, qe_rate : float
        Elastic set point ``q_e,d`` (m) and its rate (m/s).
    qe_static, qe_residual, qe_prev : float or None
        Filter states of the elastic set point (:meth:`control.setpoints.SurfaceSetpoints.elastic_setpoint`).
    depth_prev : float or None
        Known surface: the press depth δ at the last sample, m.
    governor : tuple of float or None
        ``(t0, f0)``: when the force law took over (unknown surface: the contact's declaration; known surface:
        the start of the press) and the force then, s and N; the force reference ramps from ``f0`` to ``f_d``
        (:meth:`control.setpoints.SurfaceSetpoints.force_reference`).
    v_contact : float
        Unknown surface: the approach speed when the contact was declared, m/s (faded out over the ramp).
    tangent_offset : float
        Known surface: the integrated contact-point error along the path added to the set point, m.
    beta_rate : float
        Known surface: the tool's estimated rotation rate ``β̇``, low-passed, rad/s
        (:meth:`control.setpoints.KnownSurfaceSetpoints.rotation_rate`).
    u_command : ndarray, shape (2,) or None
        The drive forces commanded at this sample (unsaturated), N: the set point's anti-windup.
    x_ref : ndarray, shape (2,) or None
        Unknown surface: the integrated reference of eq. (17), m.
    slide_headroom, slide_rate, slide_lag : float
        Unknown surface: the drives' low-passed share of their limits (-), the rate of the slide's governed clock
        (-) and the time it has lost so far, s (:class:`control.setpoints.SlideGovernor`).
    slide_planned : bool
        Unknown surface: whether the slide's elastic feed-forward has been planned.
    slide_gain_cosine : float
        Unknown surface: the tool-wall cosine ``c`` of eq. (17)'s gain rescaling once sliding, fixed at the
        contact (:meth:`control.setpoints.UnknownSurfaceSetpoints.design_cosine`); 0: no rescaling.
    normal_estimated : bool
        Whether θ (eq. 13) has been updated from the contact point's motion at least once.
    feedforward, feedforward_path
        The slide's elastic feed-forward table and its path (flexible model with ``elastic_feedforward``).
    log : dict of list
        Per sample, the keys of :data:`IMPEDANCE_LOG_KEYS`.
    """

    f: float = 0.0
    f_detect: float = 0.0
    d: np.ndarray | None = None
    q_e: float = 0.0
    q_e_dot: float = 0.0
    E_now: tuple | None = None
    tips: deque = field(default_factory=deque)
    theta: float = 0.0
    t_contact: float | None = None
    setpoint: Any = None
    setpoint_floats: tuple | None = None
    E_desired: np.ndarray | tuple | None = None
    v_path: tuple | None = None
    Q_contact: np.ndarray | None = None
    qe_bar: float = 0.0
    qe_rate: float = 0.0
    qe_static: float | None = None
    qe_residual: float = 0.0
    qe_prev: float | None = None
    depth_prev: float | None = None
    governor: Any = None
    v_contact: float = 0.0
    tangent_offset: float = 0.0
    beta_rate: float = 0.0
    u_command: Any = None
    u_prev: Any = None
    x_ref: np.ndarray | None = None
    slide_headroom: float = 0.0
    slide_rate: float = 1.0
    slide_lag: float = 0.0
    slide_planned: bool = False
    slide_gain_cosine: float = 0.0
    normal_estimated: bool = False
    feedforward: Any = None
    feedforward_path: Any = None
    log: dict[str, list] = field(default_factory=lambda: {k: [] for k in IMPEDANCE_LOG_KEYS})
