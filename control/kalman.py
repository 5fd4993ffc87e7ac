"""A Kalman filter for the controllers' state: encoders and strain gauges fused on the controller's model.

:class:`KalmanEstimator` is an :class:`~control.estimation.Estimator` (the socket of the composed
controllers). Its state is ``z = [q_i, q̇_i, d]`` (``q_i = [s1, s2, q_e]`` for the flexible model,
``[s1, s2]`` for the rigid one; ``d`` the error of the model's ``q̈_e``, flexible only). Per sample ``T``:

* **prediction** with the model's own acceleration under the input held since the last sample (eq. 6, passed
  in by the controller as ``q_i_ddot``), i.e. the nonlinear model as a known input::

      q_i⁻ = q_i + T q̇_i + ½T² (q̈_i,model + D d),   q̇_i⁻ = q̇_i + T (q̈_i,model + D d),   d⁻ = d

* **correction** with the measurements ``y = [s, ṡ, ε]`` (encoders, their velocity signal, the gauge strains
  ``ε = g q_e``, ``g`` the mode's strain per unit ``q_e``): ``z = z⁻ + K (y − H z⁻)``.

The gain ``K`` is the steady-state Kalman gain (``scipy.linalg.solve_discrete_are``) of the model linearized at
the nominal pose at rest (``F = exp(A T)`` with ``A`` from finite differences of eq. 6: the elastic mode's
stiffness and damping and its couplings to the carriages), so that the covariance sees how a q_e error grows
between samples while the mean follows the nonlinear model. Measurement covariances come from the sensors'
data (``robot.sensors``: encoder noise and quantization ``res²/12``, velocity-signal noise, strain noise), each
with a floor (:class:`KalmanOptions`) so the filter stays well posed on a noise-free plant and covers what the
one-mode model cannot represent (the gauges also see the plant's higher modes). The process noise is the
tuning: white acceleration errors on the carriages and on ``q_e`` and a random walk of ``d``.

The gauges' correction goes through a modal filter designed from the robot's FE model
(:func:`gauge_modal_filter`, option ``ignored_modes``, default 1): the gain's strain columns are multiplied by
``P = g wᵀ``, ``w`` the smallest gauge weighting that reads the modelled mode's strain pattern ``g`` as it is
and the long link's second mode as zero, so that the second mode (which the one-mode model does not know, a
decade above the first) does not reach ``q̂_e`` and through ``K_E`` the drives (observation spillover;
docs/decisions/502-gains-from-the-model.md).

This is a linear Kalman filter with a constant linearization (an extended Kalman filter whose Jacobian is
frozen at the nominal pose), not a time-varying one: the flexible model's linearization changes little over
the workspace of the paper's tasks (the first mode moves by a few per cent).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from control.estimation import EstimatedState, make_estimate
from control.models import ControllerModel
from fem_data.errors import ParameterError
from fem_data.parameters import Sensors
from lambda_exu.sensors import SensorReading

__all__ = ["KalmanOptions", "KalmanEstimator", "acceleration_jacobians", "gauge_modal_filter", "higher_mode_strains"]


@dataclass(frozen=True)
class KalmanOptions:
    """Tuning of :class:`KalmanEstimator` (SI units; spectral densities as standard deviations per sample).

    Attributes
    ----------
    carriage_acceleration : float
        Standard deviation of the model's carriage-acceleration error per sample, m/s².
    elastic_acceleration : float
        Standard deviation of the model's ``q̈_e`` error per sample (white part), m/s².
    disturbance_rate : float
        Standard deviation of the random walk of ``d`` per sample, m/s².
    encoder_floor, velocity_floor, strain_floor : float
        Smallest measurement standard deviations (m, m/s, strain) used whatever the sensor data say.
    disturbance : bool
        Estimate ``d``, the error of the model's ``q̈_e`` (flexible model), as a state.
    ignored_modes : int
        The long link's next higher modes (2nd, 3rd, ...) the gauges' correction is made blind to (flexible
        model; :func:`gauge_modal_filter`; 0: the gauges as they are). Default 1: the second mode, the first the
        one-mode model does not know (docs/decisions/502-gains-from-the-model.md).
    """

    carriage_acceleration: float = 0.2
    elastic_acceleration: float = 0.5
    disturbance_rate: float = 0.01
    encoder_floor: float = 1e-6
    velocity_floor: float = 1e-4
    strain_floor: float = 3e-7
    disturbance: bool = True
    ignored_modes: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.disturbance, bool):
            raise ParameterError("kalman.disturbance", self.disturbance, "true or false")
        if isinstance(self.ignored_modes, bool) or not isinstance(self.ignored_modes, int) or self.ignored_modes < 0:
            raise ParameterError("kalman.ignored_modes", self.ignored_modes, "an integer >= 0")
        for name in ("carriage_acceleration", "elastic_acceleration", "disturbance_rate", "encoder_floor",
                     "velocity_floor", "strain_floor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"kalman.{name}", value, "a finite number > 0")


def higher_mode_strains(robot, n: int) -> np.ndarray:
    """Bending strain at the gauges of the long link's modes 2 … n + 1 (A pinned, C pinned transversally, the
    eigenproblem of :func:`control.models.long_link_mode`), each mode scaled to a unit tip deflection; shape
    (n, n_gauges)."""
    from fem_data.beam import link_fe

    fe = link_fe(robot, "long", payload=True)
    M, K = fe.M.toarray(), fe.K.toarray()
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    _, V = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], subset_by_index=[1, n])
    t = fe.section.thickness
    rows = []
    for j in range(n):
        phi = np.zeros(fe.n_dof)
        phi[free] = V[:, j]
        phi = phi / (fe.displacement_rows(fe.length) @ phi)[1]
        rows.append([0.5 * t * (fe.curvature_row(x) @ phi) for x in robot.sensors.gauge_positions])
    return np.array(rows, dtype=float).reshape(n, -1)


def gauge_modal_filter(robot, gauge_strain: np.ndarray, ignored_modes: int = 1,
                       parameter: str = "kalman.ignored_modes") -> np.ndarray:
    """The projection ``P = g wᵀ`` of the gauge strains onto the modelled mode's pattern ``g``, with the smallest
    ``w`` such that ``wᵀ g = 1`` and ``wᵀ g_k = 0`` for the ``ignored_modes`` next modes of the long link
    (:func:`higher_mode_strains`): a strain pattern of the modelled mode passes unchanged, one of an ignored mode
    not at all. ``ignored_modes = 0``: the least squares ``w = g / (g·g)``.

    Raises
    ------
    ParameterError
        ``parameter`` (the option's name, default ``kalman.ignored_modes``) if the gauges cannot separate that
        many modes (fewer gauges than modes, or patterns that are nearly dependent).
    """
    g = np.asarray(gauge_strain, dtype=float)
    if ignored_modes == 0:
        return np.outer(g, g / (g @ g))
    if ignored_modes + 1 > g.size:
        raise ParameterError(parameter, ignored_modes,
                             f"at most {g.size - 1} (the robot's {g.size} gauges must also see the modelled mode)")
    G = np.vstack([g, higher_mode_strains(robot, ignored_modes)])
    scaled = G / np.linalg.norm(G, axis=1, keepdims=True)
    if np.linalg.cond(scaled) > 1e6:
        raise ParameterError(parameter, ignored_modes,
                             "fewer: the gauges' strain patterns of these modes are nearly dependent")
    w = np.linalg.lstsq(G, np.eye(G.shape[0])[0], rcond=None)[0]
    return np.outer(g, w)


def acceleration_jacobians(model: ControllerModel, q_i: np.ndarray, u: np.ndarray | None = None,
                           h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """``∂q̈_i/∂q_i`` and ``∂q̈_i/∂q̇_i`` of eq. (6) at ``q_i`` at rest under the input ``u`` (N; default 0),
    by central differences (1/s², 1/s), each shape (n_i, n_i)."""
    q_i = np.asarray(q_i, dtype=float)
    n = model.n_i
    u = np.zeros(2) if u is None else np.asarray(u, dtype=float)
    zero = np.zeros(n)

    def acc(q, v):
        return model.evaluate(q, v).q_i_ddot(u)

    A_q = np.column_stack([(acc(q_i + h * e, zero) - acc(q_i - h * e, zero)) / (2 * h) for e in np.eye(n)])
    A_v = np.column_stack([(acc(q_i, h * e) - acc(q_i, -h * e)) / (2 * h) for e in np.eye(n)])
    return A_q, A_v


#: numpy's float64 dtype (the dtype of a float array is this object: an identity test, cheaper than ``==``)
_FLOAT64 = np.dtype(np.float64)


def _floats(values, size: int | None) -> list:
    """A reading's vector (ndarray or sequence) as a list of floats, of length ``size`` (None: any)."""
    if type(values) is np.ndarray and values.ndim == 1 and values.dtype is _FLOAT64:
        out = values.tolist()
    else:
        out = np.asarray(values, dtype=float).reshape(-1).tolist()
    if size is not None and len(out) != size:
        raise ParameterError("reading", np.shape(values), f"{size} values")
    return out


def _step_source(gain: np.ndarray, T: float, n: int, gauges: Sequence[float], disturbance: bool) -> str:
    """The source of ``kalman_step(z, a, y) -> (z, ν)``: one sample of the filter (prediction with the model's
    acceleration ``a``, innovation ``ν = y − H z⁻``, correction ``z⁻ + K ν``) on tuples of floats, unrolled, with
    the gain, ``T`` and the gauges' strains per ``q_e`` as exact literals (``repr``); the gain products summed
    left to right per row. ``y = (s1, s2, ṡ1, ṡ2, ε...)``."""
    lit = repr
    nz, ny = gain.shape
    half = 0.5 * T * T
    lines = ["def kalman_step(z, a, y):",
             f"    {', '.join(f'z{k}' for k in range(nz))}, = z",
             f"    {', '.join(f'a{k}' for k in range(n))}, = a",
             f"    {', '.join(f'y{k}' for k in range(ny))}, = y"]
    if disturbance:
        lines.append(f"    a2 = a2 + z{2 * n}")
    for k in range(n):  # q_i += T q_i_dot + T^2/2 a, q_i_dot += T a (d kept)
        lines.append(f"    p{k} = z{k} + ({lit(T)} * z{n + k} + {lit(half)} * a{k})")
    for k in range(n):
        lines.append(f"    p{n + k} = z{n + k} + {lit(T)} * a{k}")
    for k in range(2 * n, nz):
        lines.append(f"    p{k} = z{k}")
    inn = ["y0 - p0", "y1 - p1", f"y2 - p{n}", f"y3 - p{n + 1}"]
    inn += [f"y{4 + j} - {lit(float(g))} * p2" for j, g in enumerate(gauges)]
    lines += [f"    v{j} = {e}" for j, e in enumerate(inn)]
    rows = [f"p{i} + (" + " + ".join(f"{lit(float(gain[i, j]))} * v{j}" for j in range(ny)) + ")" for i in range(nz)]
    lines.append(f"    return ({', '.join(rows)},), ({', '.join(f'v{j}' for j in range(ny))},)")
    return "\n".join(lines) + "\n"


def _step_function(source: str):
    """:func:`_step_source`'s function compiled by numba (:func:`control.compiled.compiled_source`), or the
    Python function executed from the same source when numba is off or unavailable (the same numbers)."""
    from control.compiled import compiled_source

    compiled = compiled_source("kalman-step", source, "kalman_step")
    if compiled is not None:
        return compiled
    namespace: dict = {}
    exec(compile(source, "<kalman-step>", "exec"), namespace)  # noqa: S102 - generated from numbers only
    return namespace["kalman_step"]


class KalmanEstimator:
    """Steady-state Kalman filter of ``[q_i, q̇_i, d]`` from the encoders and the gauges (module docstring).

    Parameters
    ----------
    model : ControllerModel
        The controller's model (rigid or flexible).
    sample_time : float
        Controller sample time in s.
    sensors : Sensors
        The sensors' data sheet: noise levels and gauge positions (``robot.sensors`` of the robot the
        controller knows).
    options : KalmanOptions, optional

    Attributes
    ----------
    gain : ndarray, shape (n_z, n_y)
        The steady-state Kalman gain.
    covariance : ndarray, shape (n_z, n_z)
        The steady-state a-priori error covariance.
    F, H, Q, R : ndarray
        The discrete model the gain is designed for: transition, measurement, process and measurement
        covariances (state ``[q_i, q̇_i, d]``, measurements ``[s, ṡ, ε]``).
    innovation : ndarray, shape (n_y,) or None
        ``y − H z⁻`` of the last update (None before the second).
    """

    def __init__(self, model: ControllerModel, sample_time: float, sensors: Sensors,
                 options: KalmanOptions | None = None):
        self.model = model
        self.options = opt = options or KalmanOptions()
        T = self.sample_time = float(sample_time)
        if not (math.isfinite(T) and T > 0):
            raise ParameterError("sample_time", sample_time, "a finite number > 0 s")
        n = model.n_i
        self.flexible = model.flexible
        g = np.asarray(model.inertia.mode.gauge_strain, dtype=float) if self.flexible else np.zeros(0)
        if self.flexible and g.size != len(sensors.gauge_positions):
            raise ParameterError("sensors.gauge_positions", sensors.gauge_positions,
                                 f"{g.size} gauges (the model's)")
        self._g = g
        self._ls_row = g / (g @ g) if self.flexible else g
        self._disturbance = self.flexible and opt.disturbance
        nd = 1 if self._disturbance else 0
        nz = 2 * n + nd
        # continuous linearization at the nominal pose at rest: z' = A z (+ the model's acceleration as input)
        A_q, A_v = acceleration_jacobians(model, model.initial_state(model.robot.s_nominal))
        A = np.zeros((nz, nz))
        A[:n, n:2 * n] = np.eye(n)
        A[n:2 * n, :n] = A_q
        A[n:2 * n, n:2 * n] = A_v
        if self._disturbance:
            A[n + 2, 2 * n] = 1.0  # d acts on q_e's acceleration
        F = scipy.linalg.expm(A * T)
        # process noise: acceleration errors (white per sample) enter like the acceleration input
        sig = [opt.carriage_acceleration] * 2 + ([opt.elastic_acceleration] if self.flexible else [])
        G = np.zeros((nz, n))
        G[:n] = 0.5 * T * T * np.eye(n)
        G[n:2 * n] = T * np.eye(n)
        Q = G @ np.diag(np.square(sig)) @ G.T
        if self._disturbance:
            Q[2 * n, 2 * n] = opt.disturbance_rate**2
        # measurements: s (2), s_dot (2), strains (n_g)
        ng = g.size
        H = np.zeros((4 + ng, nz))
        H[0:2, 0:2] = np.eye(2)
        H[2:4, n:n + 2] = np.eye(2)
        if self.flexible:
            H[4:, 2] = g
        enc = math.hypot(max(sensors.encoder_noise, opt.encoder_floor), sensors.encoder_resolution / math.sqrt(12))
        vel = max(sensors.encoder_velocity_noise, opt.velocity_floor)
        strain = math.hypot(sensors.strain_noise, opt.strain_floor)
        R = np.diag([enc**2] * 2 + [vel**2] * 2 + [strain**2] * ng)
        P = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
        self.gain = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        if self.flexible:
            # the gauges' innovation through the modal filter: K [.., P (ε − g q_e)] with P g = g, so the gain
            # itself takes P and the per-sample update is unchanged
            self.modal_filter = gauge_modal_filter(model.robot, g, opt.ignored_modes)
            self.gain[:, 4:] = self.gain[:, 4:] @ self.modal_filter
        self.covariance = P
        self.F, self.H, self.Q, self.R = F, H, Q, R
        self._n, self._nz = n, nz
        # the float path: one generated step (numba-compiled when enabled) and the least-squares row as a list
        self._step_source = _step_source(self.gain, T, n, g.tolist(), self._disturbance)
        self._step = _step_function(self._step_source)
        self._ls_list = self._ls_row.tolist()
        self._g_list = g.tolist()
        self.reset()

    @property
    def has_disturbance(self) -> bool:
        """Whether :attr:`EstimatedState.qe_ddot_error` is estimated."""
        return self._disturbance

    def reset(self) -> None:
        """Forget the state (the next update initializes on its measurements, at rest in ``q_e``)."""
        self._z = None
        self._innovation = None

    @property
    def innovation(self) -> np.ndarray | None:
        """``y − H z⁻`` of the last update, shape (n_y,) (None before the second)."""
        return None if self._innovation is None else np.array(self._innovation, dtype=float)

    def update(self, reading: SensorReading, q_i_ddot: np.ndarray | None = None) -> EstimatedState:
        """The estimate at ``reading.t`` from this sample's reading and the model's ``q̈_i`` (m/s²) over the
        sample that just ended (None: zero).

        Runs on plain floats (the state is at most 7 numbers; numpy's per-call overhead costs more than the
        arithmetic): one generated step (:func:`_step_source`; numba-compiled when enabled, the same numbers);
        :meth:`update_reference` is the same filter in numpy, and
        ``tests/test_controller_fast_paths.py`` checks that the two agree (docs/decisions/104-speed.md).
        """
        n = self._n
        s0, s1 = _floats(reading.s, 2)
        v0, v1 = _floats(reading.s_dot, 2)
        if self.flexible:
            eps = _floats(reading.strain, None)
            if len(eps) != len(self._g_list):
                raise ParameterError("strain", np.shape(reading.strain), f"{self._g.size} gauge readings")
            q_e_raw = 0.0
            for r_k, e_k in zip(self._ls_list, eps, strict=True):
                q_e_raw += r_k * e_k
        else:
            eps = []
            q_e_raw = 0.0
        z = self._z
        if z is None:
            z = [0.0] * self._nz
            z[0], z[1], z[n], z[n + 1] = s0, s1, v0, v1
            if self.flexible:
                z[2] = q_e_raw
        else:
            a = (0.0,) * n if q_i_ddot is None else tuple(_floats(q_i_ddot, n))
            z, self._innovation = self._step(tuple(z), a, (s0, s1, v0, v1, *eps))
        self._z = z
        d = z[2 * n] if self._disturbance else 0.0
        return make_estimate(float(reading.t), np.array(z[:n]), np.array(z[n:2 * n]), q_e_raw, d)

    def update_reference(self, reading: SensorReading, q_i_ddot: np.ndarray | None = None) -> EstimatedState:
        """:meth:`update` in numpy (the reference of its float path; shares the filter state with it)."""
        n, T = self._n, self.sample_time
        s = np.asarray(reading.s, dtype=float).reshape(2)
        s_dot = np.asarray(reading.s_dot, dtype=float).reshape(2)
        if self.flexible:
            strain = np.asarray(reading.strain, dtype=float)
            if strain.shape != self._g.shape:
                raise ParameterError("strain", strain.shape, f"{self._g.size} gauge readings")
            q_e_raw = float(self._ls_row @ strain)
            y = np.concatenate([s, s_dot, strain])
        else:
            q_e_raw = 0.0
            y = np.concatenate([s, s_dot])
        z = None if self._z is None else np.array(self._z, dtype=float)
        if z is None:
            z = np.zeros(self._nz)
            z[:2], z[n:n + 2] = s, s_dot
            if self.flexible:
                z[2] = q_e_raw
        else:
            a = np.zeros(n) if q_i_ddot is None else np.asarray(q_i_ddot, dtype=float).reshape(n)
            if self._disturbance:
                a = a.copy()
                a[2] += z[2 * n]
            z = z.copy()
            z[:n] += T * z[n:2 * n] + 0.5 * T * T * a
            z[n:2 * n] += T * a
            self._innovation = y - self.H @ z
            z += self.gain @ self._innovation
        self._z = z
        d = float(z[2 * n]) if self._disturbance else 0.0
        return EstimatedState(float(reading.t), z[:n].copy(), z[n:2 * n].copy(), q_e_raw, d)
