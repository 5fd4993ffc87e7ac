"""State estimation for the controllers from the sensors only: ``q_i, q̇_i`` and the end-effector position.

Provides :class:`SensorEstimator` (the default :class:`Estimator`), its :class:`EstimatorOptions` and result
:class:`EstimatedState`, the two rate estimators :class:`ModalRateObserver` and :class:`FilteredDifferentiator`,
and :func:`modal_coordinate`. Nothing here reads plant state: the only input is
:class:`lambda_exu.sensors.SensorReading`.

* ``s, ṡ``: the carriage encoders (``SensorReading.s``, ``SensorReading.s_dot``), used as they are.
* ``q_e`` (flexible model): least-squares fit of the three strain-gauge readings to the mode's surface
  strain, ``ε_g = (t/2) φ''(x_g) q_e = g_g q_e`` ⇒ ``q_e = gᵀ ε / gᵀ g`` (one unknown, three equations; the
  residual ``ε − g q_e`` is what the other, unmodelled modes and the noise leave). With
  ``EstimatorOptions.ignored_modes = n`` the row ``g / gᵀg`` is replaced by the smallest ``w`` with ``wᵀ g = 1``
  that reads the long link's modes 2 … n + 1 as zero (:func:`control.kalman.gauge_modal_filter`).
* ``q̇_e`` (``EstimatorOptions.rate``), one of

  ``"observer"`` (default): a model-based observer of the modal oscillator (:class:`ModalRateObserver`).
  Between samples ``q_e`` moves with the flexible model's acceleration ``q̈_e = [M̄⁻¹ (f̄ + B̄ u)]_e`` under the
  held input (eq. 6; the controller passes it as the ``q_i_ddot`` argument of :meth:`SensorEstimator.update`
  after computing ``u``); the prediction ``q̂⁻ = q̂ + T q̂̇ + ½T² q̈_e``, ``q̂̇⁻ = q̂̇ + T q̈_e`` is corrected by the
  fitted ``q_e``: ``q̂ = q̂⁻ + l₁ (q_e − q̂⁻)``, ``q̂̇ = q̂̇⁻ + l₂ (q_e − q̂⁻)``, with ``l₁ = 1 − p²``,
  ``l₂ = (1 − p)²/T`` placing both error poles at ``z = p = exp(−ω_o T)`` (critically damped, bandwidth
  ``ω_o/2π`` = ``observer_hz``). By default (``observer_disturbance``) the observer has a third state, a
  constant error ``d`` of the model's acceleration (``q̈_e = q̈_e,model + d``, ``ḋ = 0``; gains by Ackermann's
  formula for a triple pole at ``p``), so that a model error does not leave a bias in ``q̂̇_e``; default
  ``observer_hz`` = 20 Hz. With the model's acceleration the observer has no lag for what the model predicts;
  only the model error (higher modes, parameter errors, contact forces the model does not see) passes through
  its error dynamics. Without a reported acceleration (``q̈_e = 0``) it is a kinematic α-β filter. It is a
  Luenberger observer with fixed poles rather than a Kalman filter, since the noise levels are a study
  parameter (noise off by default); the steady-state Kalman gain of this model is of the same form with ``p``
  set by the noise ratio. See docs/decisions/003-rate-observer.md for why an observer and the measurements.

  ``"differentiator"``: a second-order filtered differentiator of the fitted ``q_e``,

      H(s) = ω_f² s / (s² + 2 ζ ω_f s + ω_f²),

  discretized exactly for a zero-order-held input at the controller's sample time. Its group delay at low
  frequency is ``2 ζ / ω_f`` (with the defaults 40 Hz, ζ = 0.7: 5.6 ms, i.e. 5° of phase at 2.6 Hz, the first
  mode), its noise gain rises with ``ω_f``. It is a state filter ``[q̂_e, q̂̇_e]`` initialized at rest on the
  first sample. Needs no model; kept for comparison.
* ``x, ẋ``: forward kinematics of the controller's model, eqs. (7)-(8a), from the estimated ``q_i, q̇_i``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np
import scipy.linalg

from control.models import ControllerModel
from fem_data.errors import ParameterError
from lambda_exu.sensors import SensorReading, frozen_factory

__all__ = ["Estimator", "EstimatorOptions", "make_estimator", "EstimatedState", "FilteredDifferentiator",
           "ModalRateObserver", "SensorEstimator", "modal_coordinate"]


@dataclass(frozen=True)
class EstimatorOptions:
    """Which estimator the paper's controllers use (:func:`make_estimator`) and its options.

    Attributes
    ----------
    kind : {"gauge", "kalman"}
        ``"gauge"``: :class:`SensorEstimator` (encoders as they are, the gauges' least squares for ``q_e`` and
        a rate observer or differentiator for ``q̇_e``); ``"kalman"``: :class:`control.kalman.KalmanEstimator`
        (encoders and gauges fused on the model, measurement covariances from the sensors' data).
    kalman : KalmanOptions or mapping, optional
        The Kalman filter's tuning (``kind = "kalman"``); default :class:`control.kalman.KalmanOptions`.
    differentiator_hz : float
        Bandwidth ``ω_f / 2π`` of the filtered differentiator for ``q̇_e`` in Hz.
    differentiator_zeta : float
        Damping ratio ``ζ`` of the differentiator (-).
    filter_qe : bool
        Use the rate filter's ``q̂_e`` instead of the raw least-squares fit (less noise; for the differentiator
        a delay of ``2ζ/ω_f``). Default False.
    rate : {"observer", "differentiator"}
        How ``q̇_e`` is estimated (module docstring).
    observer_hz : float
        Bandwidth ``ω_o/2π`` of the observer's error poles in Hz (default 20 Hz; see
        docs/decisions/003-rate-observer.md).
    observer_disturbance : bool
        Add a constant acceleration error ``d`` (the model's error in ``q̈_e``) as a third observer state.
    velocity_filter_hz : float
        ``kind = "gauge"``: bandwidth in Hz of a complementary filter on the carriages' velocity signals, which
        predicts them with the model's ``q̈_s`` and corrects with the signal, ``v̂ ← v̂⁻ + a (ṡ − v̂⁻)``,
        ``v̂⁻ = v̂ + T q̈_s``, ``a = 1 − exp(−2π f T)``; 0 (the default): the signals as they are. The contact
        estimator uses 10 Hz (docs/decisions/017-contact-effort.md).
    ignored_modes : int
        ``kind = "gauge"``: how many of the long link's next modes (2, 3, …) the gauges' ``q_e`` is blind to:
        ``q_e = wᵀ ε`` with the smallest ``w`` such that ``wᵀ g = 1`` and ``wᵀ g_k = 0`` for those modes'
        strain patterns ``g_k`` (the projection of :func:`control.kalman.gauge_modal_filter`). Default 0: the
        least squares ``w = g / gᵀg``.
    """

    differentiator_hz: float = 40.0
    differentiator_zeta: float = 0.7
    filter_qe: bool = False
    rate: str = "observer"
    observer_hz: float = 20.0
    observer_disturbance: bool = True
    kind: str = "gauge"
    kalman: Any = None
    velocity_filter_hz: float = 0.0
    ignored_modes: int = 0

    def __post_init__(self) -> None:
        if self.kind not in ("gauge", "kalman"):
            raise ParameterError("estimator.kind", self.kind, "'gauge' or 'kalman'")
        if self.kalman is not None:
            from control.kalman import KalmanOptions

            if isinstance(self.kalman, Mapping):
                names = {f.name for f in fields(KalmanOptions)}
                unknown = sorted(set(self.kalman) - names)
                if unknown:
                    raise ParameterError(f"estimator.kalman.{unknown[0]}", self.kalman[unknown[0]],
                                         f"one of {sorted(names)}")
                object.__setattr__(self, "kalman", KalmanOptions(**self.kalman))
            elif not isinstance(self.kalman, KalmanOptions):
                raise ParameterError("estimator.kalman", self.kalman, "a KalmanOptions or a table of its fields")
        if self.rate not in ("observer", "differentiator"):
            raise ParameterError("estimator.rate", self.rate, "'observer' or 'differentiator'")
        if not self.observer_hz > 0:
            raise ParameterError("estimator.observer_hz", self.observer_hz, "> 0 Hz")
        if not self.differentiator_hz > 0:
            raise ParameterError("estimator.differentiator_hz", self.differentiator_hz, "> 0 Hz")
        if not self.differentiator_zeta > 0:
            raise ParameterError("estimator.differentiator_zeta", self.differentiator_zeta, "> 0")
        if not self.velocity_filter_hz >= 0:
            raise ParameterError("estimator.velocity_filter_hz", self.velocity_filter_hz, ">= 0 Hz")
        if isinstance(self.ignored_modes, bool) or not isinstance(self.ignored_modes, int) or self.ignored_modes < 0:
            raise ParameterError("estimator.ignored_modes", self.ignored_modes, "an integer >= 0")
        if self.kind == "kalman" and self.ignored_modes:
            raise ParameterError("estimator.ignored_modes", self.ignored_modes,
                                 "0 with kind = 'kalman' (the Kalman filter's own is estimator.kalman.ignored_modes)")


@dataclass(frozen=True, eq=False)
class EstimatedState:
    """The controller's view of the robot at one sample (what an :class:`Estimator` returns).

    Attributes
    ----------
    t : float
        Sample time in s.
    q_i, q_i_dot : ndarray, shape (n_i,)
        Independent coordinates ``[s1, s2(, q_e)]`` (m) and their rates (m/s).
    q_e_raw : float
        Least-squares ``q_e`` from the gauges in m (0 for the rigid model).
    qe_ddot_error : float
        Estimated error of the model's ``q̈_e`` in m/s² (the observer's disturbance state; 0 where the
        estimator has none).
    """

    t: float
    q_i: np.ndarray
    q_i_dot: np.ndarray
    q_e_raw: float
    qe_ddot_error: float = 0.0


#: :class:`EstimatedState` made fast (:func:`lambda_exu.sensors.frozen_factory`): ``make_estimate(t, q_i,
#: q_i_dot, q_e_raw[, qe_ddot_error])``
make_estimate = frozen_factory(EstimatedState)


@runtime_checkable
class Estimator(Protocol):
    """The estimator socket of the composed controllers: sensor readings in, the controller's state out.

    An estimator holds its own filter state. Each sample the controller calls :meth:`update` once, in time
    order, with this sample's reading and the model's prediction of ``q̈_i`` over the sample that just ended
    (eq. 6 under the input the controller held since its last call; None on the first call).
    :class:`SensorEstimator` is the default, :class:`control.kalman.KalmanEstimator` a Kalman filter; any
    object with these two methods fits.
    """

    def reset(self) -> None:
        """Forget the filter state (the next update starts again)."""
        ...

    def update(self, reading: SensorReading, q_i_ddot: Sequence[float] | None = None) -> EstimatedState:
        """The estimate at ``reading.t``."""
        ...


def modal_coordinate(strain: np.ndarray, gauge_strain: np.ndarray) -> float:
    """Least-squares modal amplitude from the gauge strains.

    Parameters
    ----------
    strain : ndarray, shape (n_g,)
        Measured bending strains (-).
    gauge_strain : ndarray, shape (n_g,)
        Strain per unit modal coordinate, ``(t/2) φ''(x_g)`` in 1/m.

    Returns
    -------
    float
        ``q_e = gᵀ ε / gᵀ g`` in m.
    """
    g = np.asarray(gauge_strain, dtype=float).reshape(-1)
    e = np.asarray(strain, dtype=float).reshape(-1)
    if e.shape != g.shape:
        raise ParameterError("strain", e.shape, f"{g.size} gauge readings (shape ({g.size},))")
    return float(g @ e / (g @ g))


class FilteredDifferentiator:
    """Discrete second-order filtered differentiator ``ω_f² s / (s² + 2ζω_f s + ω_f²)`` (ZOH-exact).

    Parameters
    ----------
    sample_time : float
        Sample period in s.
    bandwidth_hz : float
        ``ω_f / 2π`` in Hz.
    zeta : float
        Damping ratio.

    Notes
    -----
    State ``z = [y, ẏ]`` of ``ÿ = ω_f² (u − y) − 2ζω_f ẏ``; ``z_{k+1} = A_d z_k + b_d u_k`` with
    ``A_d = exp(A T)``, ``b_d = A⁻¹(A_d − I) b``. :meth:`update` returns ``(y, ẏ)`` after the step.
    """

    def __init__(self, sample_time: float, bandwidth_hz: float, zeta: float):
        w = 2.0 * np.pi * bandwidth_hz
        A = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
        b = np.array([0.0, w * w])
        big = np.zeros((3, 3))
        big[:2, :2] = A
        big[:2, 2] = b
        E = scipy.linalg.expm(big * sample_time)
        self.A_d = E[:2, :2]
        self.b_d = E[:2, 2]
        (self._a00, self._a01), (self._a10, self._a11) = self.A_d.tolist()
        self._b0, self._b1 = self.b_d.tolist()
        self.z: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the state (the next update initializes at rest on its input)."""
        self.z = None

    def update(self, u: float) -> tuple[float, float]:
        """Feed one sample ``u``; return the filtered value and its derivative (unit/s)."""
        u = float(u)
        if self.z is None:
            self.z = (u, 0.0)
            return u, 0.0
        y, yd = self.z
        self.z = (self._a00 * y + self._a01 * yd + self._b0 * u, self._a10 * y + self._a11 * yd + self._b1 * u)
        return self.z


class ModalRateObserver:
    """Observer of ``[q_e, q̇_e]`` from the fitted ``q_e`` and the model's acceleration (see the module docstring).

    Parameters
    ----------
    sample_time : float
        Sample period ``T`` in s.
    bandwidth_hz : float
        ``ω_o/2π`` in Hz; all error poles at ``z = p = exp(−ω_o T)``.
    disturbance : bool
        Add the third state ``d``, a constant error of the acceleration (``q̈_e = acceleration + d``).

    Attributes
    ----------
    acceleration : float
        The model's ``q̈_e`` in m/s² over the coming sample, set by the caller before :meth:`update`.
    d : float
        The estimated acceleration error in m/s² (0 without ``disturbance``).

    Notes
    -----
    Error dynamics ``ε_k = (I − L H) Φ ε_{k−1} + w`` with ``Φ = [[1, T], [0, 1]]``, ``H = [1, 0]``,
    ``L = [l₁, l₂]``; its characteristic polynomial ``z² − (2 − l₁ − l₂T) z + 1 − l₁`` equals ``(z − p)²``.
    ``w`` is the model's acceleration error over the sample. With ``disturbance`` the state is ``[q, q̇, d]``
    with ``Φ = [[1, T, T²/2], [0, 1, T], [0, 0, 1]]``, and ``L = [l₁, l₂, l₃]`` is given by Ackermann's formula for
    the triple pole ``(z − p)³``.
    """

    def __init__(self, sample_time: float, bandwidth_hz: float, disturbance: bool = False):
        T = float(sample_time)
        p = float(np.exp(-2.0 * np.pi * bandwidth_hz * T))
        self.T = T
        self.poles = p
        self.disturbance = bool(disturbance)
        if self.disturbance:
            # triple pole at p for [q, q_dot, d] by Ackermann's formula on (Phi, H Phi): (I - L H) Phi = Phi - L H Phi
            Phi = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
            C = Phi[:1]
            O = np.vstack([C, C @ Phi, C @ Phi @ Phi])
            I3 = np.eye(3)
            alpha = (Phi - p * I3) @ (Phi - p * I3) @ (Phi - p * I3)
            L = alpha @ np.linalg.solve(O, np.array([0.0, 0.0, 1.0]))
            self.l1, self.l2, self.l3 = (float(v) for v in L)
        else:
            self.l1 = 1.0 - p * p
            self.l2 = (1.0 - p) ** 2 / T
            self.l3 = 0.0
        self.z: tuple[float, float] | None = None
        self.d = 0.0

    def reset(self) -> None:
        """Forget the state (the next update initializes at rest on its input)."""
        self.z = None
        self.d = 0.0

    def update(self, y: float, acceleration: float = 0.0) -> tuple[float, float]:
        """Feed the measured ``q_e`` (m) of this sample and the model's ``q̈_e`` (m/s²) over the sample that
        just ended; return ``(q̂_e, q̂̇_e)`` (m, m/s)."""
        y = float(y)
        if self.z is None:
            self.z = (y, 0.0)
            return self.z
        q, qd = self.z
        T, a = self.T, acceleration + self.d
        qp = q + T * qd + 0.5 * T * T * a
        qdp = qd + T * a
        r = y - qp
        self.z = (qp + self.l1 * r, qdp + self.l2 * r)
        if self.disturbance:
            self.d += self.l3 * r
        return self.z


class SensorEstimator:
    """The default :class:`Estimator`: ``q_i, q̇_i`` from a :class:`~lambda_exu.sensors.SensorReading`.

    Encoders as they are (the velocity signals through the complementary filter of
    ``options.velocity_filter_hz`` if set); ``q_e`` by the gauges' least squares (:func:`modal_coordinate`;
    blind to the long link's next modes with ``options.ignored_modes``; the observer's ``q̂_e`` with
    ``options.filter_qe``); ``q̇_e`` by the model-based rate observer or the
    filtered differentiator (``options.rate``, module docstring).

    Parameters
    ----------
    model : ControllerModel
        The controller's model (rigid: ``q_i = s``; flexible: ``q_i = [s, q_e]``).
    sample_time : float
        Controller sample time in s.
    options : EstimatorOptions, optional
    """

    def __init__(self, model: ControllerModel, sample_time: float, options: EstimatorOptions | None = None):
        self.model = model
        self.options = options or EstimatorOptions()
        self.sample_time = float(sample_time)
        self.gauge_strain = model.inertia.mode.gauge_strain
        g = np.asarray(self.gauge_strain, dtype=float)
        self._ls_row = g / (g @ g)  # q_e = g^T eps / g^T g
        if model.flexible and self.options.ignored_modes > 0:
            from control.kalman import gauge_modal_filter

            # q_e = g^T P eps / g^T g = w^T eps, P = g w^T: the gauges blind to the ignored modes
            P = gauge_modal_filter(model.robot, g, self.options.ignored_modes, parameter="estimator.ignored_modes")
            self._ls_row = g @ P / (g @ g)
        self._ls_list = self._ls_row.tolist()
        self._observer = self.options.rate == "observer"
        self._flexible, self._filter_qe = bool(model.flexible), bool(self.options.filter_qe)
        hz = self.options.velocity_filter_hz
        self._a_vel = 1.0 - float(np.exp(-2.0 * np.pi * hz * self.sample_time)) if hz > 0 else 0.0
        self._v: tuple[float, float] | None = None
        if self._observer:
            self._rate = ModalRateObserver(sample_time, self.options.observer_hz, self.options.observer_disturbance)
        else:
            self._rate = FilteredDifferentiator(sample_time, self.options.differentiator_hz,
                                                self.options.differentiator_zeta)

    @property
    def has_disturbance(self) -> bool:
        """Whether :attr:`EstimatedState.qe_ddot_error` is estimated (the observer's third state)."""
        return self._observer and self.options.observer_disturbance and self.model.flexible

    def reset(self) -> None:
        """Reset the filter state."""
        self._rate.reset()
        self._v = None

    def update(self, reading: SensorReading, q_i_ddot: Sequence[float] | None = None) -> EstimatedState:
        """Estimate the independent state at this sample (call once per sample, in time order).

        Parameters
        ----------
        reading : SensorReading
            This sample's sensors.
        q_i_ddot : sequence of float, optional
            The model's ``q̈_i`` (m/s²) over the sample that just ended; its ``q̈_e`` is the observer's
            prediction (ignored by the differentiator and the rigid model; None: 0).
        """
        # on plain floats: numpy's per-call overhead costs more than this arithmetic
        s, s_dot = reading.s, reading.s_dot
        if not self._flexible:
            return make_estimate(float(reading.t), np.array(s, dtype=float), np.array(s_dot, dtype=float), 0.0)
        strain = reading.strain
        if type(strain) is not np.ndarray or strain.shape != self._ls_row.shape:
            strain = np.asarray(strain, dtype=float)
            if strain.shape != self._ls_row.shape:
                raise ParameterError("strain", strain.shape, f"{self._ls_row.size} gauge readings")
        qe = 0.0
        for r_k, e_k in zip(self._ls_list, strain.tolist(), strict=True):
            qe += r_k * e_k
        rate = self._rate
        if self._observer:
            qe_f, qe_dot = rate.update(qe, 0.0 if q_i_ddot is None else float(q_i_ddot[2]))
            d = rate.d
        else:
            qe_f, qe_dot = rate.update(qe)
            d = 0.0
        qe_use = qe_f if self._filter_qe else qe
        s0, s1 = s.tolist() if type(s) is np.ndarray else _floats2(s)
        sd0, sd1 = s_dot.tolist() if type(s_dot) is np.ndarray else _floats2(s_dot)
        if self._a_vel > 0.0:
            if self._v is None or q_i_ddot is None:
                self._v = (sd0, sd1)
            else:
                # the velocity signal low-passed around the model's prediction (complementary filter)
                a, T = self._a_vel, self.sample_time
                v0, v1 = self._v[0] + T * float(q_i_ddot[0]), self._v[1] + T * float(q_i_ddot[1])
                self._v = (v0 + a * (sd0 - v0), v1 + a * (sd1 - v1))
            sd0, sd1 = self._v
        return make_estimate(float(reading.t), _array3(s0, s1, qe_use), _array3(sd0, sd1, qe_dot), qe, d)


def _array3(a: float, b: float, c: float, _empty=np.empty) -> np.ndarray:
    """``np.array([a, b, c])`` of three numbers, one of them a float (the same float64 array; filled instead of
    converted from a list: numpy's dtype and shape discovery costs about as much as the rest of the call)."""
    x = _empty(3)
    x[0] = a
    x[1] = b
    x[2] = c
    return x


def _floats2(a) -> list:
    """Two numbers (an array or a sequence) as a list of floats."""
    if type(a) is np.ndarray:
        return a.tolist()
    return [float(a[0]), float(a[1])]


def make_estimator(model: ControllerModel, sample_time: float, options: EstimatorOptions | None = None,
                   sensors=None) -> Estimator:
    """The estimator ``options.kind`` names, for ``model`` at ``sample_time`` (s).

    ``sensors`` (:class:`fem_data.parameters.Sensors`, default ``model.robot.sensors``): the sensors' data the
    Kalman filter takes its measurement covariances from.
    """
    options = options or EstimatorOptions()
    if options.kind == "kalman":
        from control.kalman import KalmanEstimator

        return KalmanEstimator(model, sample_time, model.robot.sensors if sensors is None else sensors,
                               options.kalman)
    return SensorEstimator(model, sample_time, options)
