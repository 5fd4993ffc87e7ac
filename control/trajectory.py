"""Rest-to-rest straight-line trajectories of the end-effector E, and their feasibility check.

Path: ``x_d(t) = x_0 + (x_1 − x_0) σ(τ)``, ``τ = (t − t_0)/T`` clipped to [0, 1], with the 7th-order
blend

    σ(τ) = 35 τ⁴ − 84 τ⁵ + 70 τ⁶ − 20 τ⁷,

whose velocity, acceleration and jerk vanish at both ends, so the extended trajectory (at rest before
``t_0`` and after ``t_0 + T``) is C³ (the snap jumps). Peak values: ``σ' = 35/16``, ``|σ''| = 7.513``,
``|σ'''| = 52.5`` (per ``T``, ``T²``, ``T³``).

Joint space: the rigid inverse kinematics :func:`lambda_exu.kinematics.carriages_for_tip`; carriage
velocities and accelerations from the rigid model's ``J``, ``J̇`` (eq. 8): ``ṡ = J⁻¹ ẋ_d``,
``s̈ = J⁻¹ (ẍ_d − J̇ ṡ)``; drive forces from the rigid model's inverse dynamics (eq. 5),
``u = B̄⁻¹ (M̄ s̈ − f̄)``.

:func:`check_feasibility` refuses (raises :class:`TrajectoryError`, a
:class:`~fem_data.errors.ParameterError`) before any simulation a request that leaves the workspace, hits
the rail limits, exceeds ``robot.slider*.speed_limit`` or needs more than ``robot.slider*.force_limit``.

Drive-force need of the flexible controller (:func:`drive_need`, :func:`check_drive_need`,
:func:`shortest_feasible_duration`, :func:`plan_line`): the rigid inverse dynamics above is not what the flexible
controller asks of the drives. Its feed-forward follows the elastic feed-forward table
(:class:`control.feedforward.ElasticFeedforward`: the stable inverse of the tip output, ``q_e,d(t)``, with
pre-actuation before ``t_start``); the drive forces of that motion are the flexible model's inverse dynamics
(eq. 6, :meth:`ControllerModel.inverse_dynamics`) along ``q_i,d = [s_d, q_e,d]`` with the tip at ``x_d``. The
need is that feed-forward's peak plus a stated feedback margin (:data:`FEEDBACK_MARGIN` of it); a task whose
need exceeds :data:`DRIVE_FRACTION` (80 %) of a drive's limit is refused, naming the limit, the need and the
shortest feasible duration (bisection on the duration), or stretched to that duration on request. See
docs/decisions/501-drive-need-feasibility.md for the margin and its measurements.

Contact tasks (:class:`ContactMotion`, :func:`contact_drive_forces`, :func:`contact_drive_need`,
:func:`plan_contact_scale`): the planned path of the contact point (or of E) with the planned tool force; the
drive forces of the contact controller's position law without errors (its dynamic inverse at the quasi-static
deflection, the surface's force compensated), their peak over both drives times ``1 +``
:data:`CONTACT_FEEDBACK_MARGIN`, against the same 80 %; refused naming the shortest feasible time scale, or
stretched to it (docs/decisions/506-contact-drive-need.md).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np

from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters
from lambda_exu.kinematics import carriages_for_tip

__all__ = [
    "TrajectoryError",
    "blend7",
    "LineTrajectory",
    "JointTrajectory",
    "joint_trajectory",
    "check_feasibility",
    "line_trajectory",
    "DRIVE_FRACTION",
    "FEEDBACK_MARGIN",
    "DriveNeed",
    "feedforward_drive_forces",
    "KeptResults",
    "drive_need",
    "check_drive_need",
    "shortest_feasible_duration",
    "plan_line",
    "CONTACT_FEEDBACK_MARGIN",
    "PLANNING_FRICTION",
    "ContactMotion",
    "contact_drive_forces",
    "contact_drive_need",
    "shortest_feasible_scale",
    "plan_contact_scale",
]

_BLEND_PEAKS = (1.0, 35.0 / 16.0, 7.5132, 52.5)


class TrajectoryError(ParameterError):
    """A requested trajectory violates a limit; names the limit, the value and when (``t`` in s)."""

    def __init__(self, name: str, value: object, limit: str, t: float | None = None):
        self.t = t
        super().__init__(name, value, limit if t is None else f"{limit} (violated at t = {t:.4g} s)")


def blend7(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 7th-order rest-to-rest blend and its first three derivatives with respect to τ.

    Parameters
    ----------
    tau : float or ndarray
        Normalized time, clipped to [0, 1].

    Returns
    -------
    sigma, sigma_1, sigma_2, sigma_3 : ndarray
        ``σ, dσ/dτ, d²σ/dτ², d³σ/dτ³`` (same shape as ``tau``).
    """
    if type(tau) is float:  # a plain float: the same operations on floats (numpy's scalar overhead avoided)
        t = 0.0 if tau < 0.0 else 1.0 if tau > 1.0 else tau
    else:
        t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t2 = t * t
    t3 = t2 * t
    s0 = t3 * t * (35.0 - 84.0 * t + 70.0 * t2 - 20.0 * t3)
    s1 = 140.0 * t3 * (1.0 - t) ** 3
    s2 = 420.0 * t2 * (1.0 - t) ** 2 * (1.0 - 2.0 * t)
    s3 = 840.0 * t * (1.0 - t) * (5.0 * t2 - 5.0 * t + 1.0)
    return s0, s1, s2, s3


@dataclass(frozen=True, eq=False)
class LineTrajectory:
    """Rest-to-rest straight line of E from ``start`` to ``end`` in ``duration`` s from ``t_start``.

    Attributes
    ----------
    start, end : ndarray, shape (2,)
        End points in m.
    duration : float
        Motion time ``T`` in s (> 0).
    t_start : float
        Start time ``t_0`` in s (at rest at ``start`` before).
    """

    start: np.ndarray
    end: np.ndarray
    duration: float
    t_start: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float).reshape(2))
        object.__setattr__(self, "end", np.asarray(self.end, dtype=float).reshape(2))
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise TrajectoryError("duration", self.duration, "> 0 s")

    @property
    def t_end(self) -> float:
        """End of the motion (start of the hold phase) in s."""
        return self.t_start + self.duration

    @property
    def path_length(self) -> float:
        """Length of the path in m."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def peak_speed(self) -> float:
        """Largest end-effector speed in m/s (``35/16 · length / T``)."""
        return _BLEND_PEAKS[1] * self.path_length / self.duration

    def _derivs(self, t: np.ndarray | float):
        t = np.asarray(t, dtype=float)
        tau = (t - self.t_start) / self.duration
        s0, s1, s2, s3 = blend7(tau)
        T = self.duration
        d = self.end - self.start
        inside = ((tau > 0.0) & (tau < 1.0)).astype(float)
        return (self.start + np.multiply.outer(s0, d), np.multiply.outer(inside * s1 / T, d),
                np.multiply.outer(inside * s2 / T**2, d), np.multiply.outer(inside * s3 / T**3, d))

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity and acceleration of E.

        Parameters
        ----------
        t : float or ndarray, shape (k,)
            Time(s) in s.

        Returns
        -------
        x_d, x_d_dot, x_d_ddot : ndarray, shape (2,) or (k, 2)
            m, m/s, m/s².
        """
        if isinstance(t, (float, int)):
            return self._sample_scalar(float(t))
        x, v, a, _ = self._derivs(t)
        return x, v, a

    def _sample_scalar(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fast path of :meth:`sample` for one time (plain floats; called every controller sample)."""
        T = self.duration
        tau = (t - self.t_start) / T
        d = self.end - self.start
        if tau <= 0.0:
            return self.start.copy(), np.zeros(2), np.zeros(2)
        if tau >= 1.0:
            return self.end.copy(), np.zeros(2), np.zeros(2)
        t2 = tau * tau
        t3 = t2 * tau
        s0 = t3 * tau * (35.0 - 84.0 * tau + 70.0 * t2 - 20.0 * t3)
        s1 = 140.0 * t3 * (1.0 - tau) ** 3 / T
        s2 = 420.0 * t2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau) / (T * T)
        return self.start + s0 * d, s1 * d, s2 * d

    def jerk(self, t: np.ndarray | float) -> np.ndarray:
        """Desired jerk of E in m/s³, shape (2,) or (k, 2)."""
        return self._derivs(t)[3]


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A trajectory mapped to joint space (rigid inverse kinematics and dynamics) on a time grid.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Times in s.
    x, x_dot, x_ddot : ndarray, shape (k, 2)
        End-effector position (m), velocity (m/s), acceleration (m/s²).
    s, s_dot, s_ddot : ndarray, shape (k, 2)
        Carriage positions (m), velocities (m/s), accelerations (m/s²).
    u : ndarray, shape (k, 2)
        Drive forces of the rigid model's inverse dynamics in N.
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_ddot: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    u: np.ndarray


def joint_trajectory(robot: RobotParameters, trajectory: LineTrajectory, n_samples: int = 201) -> JointTrajectory:
    """Map a workspace trajectory to joint space with the rigid model (IK, eqs. 8 and 5).

    Parameters
    ----------
    robot : RobotParameters
    trajectory : LineTrajectory
    n_samples : int
        Number of equally spaced samples over ``[t_start, t_end]``.

    Returns
    -------
    JointTrajectory

    Raises
    ------
    TrajectoryError
        If a point is outside the workspace or off the rails (from the inverse kinematics).
    """
    from control.models import rigid_model

    model = rigid_model(robot)
    t = np.linspace(trajectory.t_start, trajectory.t_end, int(n_samples))
    x, xd, xdd = trajectory.sample(t)
    k = len(t)
    s = np.zeros((k, 2))
    s_dot = np.zeros((k, 2))
    s_ddot = np.zeros((k, 2))
    u = np.zeros((k, 2))
    for j in range(k):
        try:
            s[j] = carriages_for_tip(robot, x[j])
        except ParameterError as err:
            raise TrajectoryError(err.name, err.value, err.limit, float(t[j])) from None
        terms = model.evaluate(s[j], np.zeros(2))
        s_dot[j] = np.linalg.solve(terms.J, xd[j])
        terms = model.evaluate(s[j], s_dot[j])
        s_ddot[j] = np.linalg.solve(terms.J, xdd[j] - terms.J_dot_q_dot)
        u[j] = np.linalg.solve(terms.B_bar, terms.M_bar @ s_ddot[j] - terms.f_bar)
    return JointTrajectory(t=t, x=x, x_dot=xd, x_ddot=xdd, s=s, s_dot=s_dot, s_ddot=s_ddot, u=u)


def check_feasibility(robot: RobotParameters, trajectory: LineTrajectory, n_samples: int = 201) -> JointTrajectory:
    """Refuse a trajectory that the robot cannot follow, before any simulation.

    Checks, on ``n_samples`` points over the motion: workspace and rail limits (inverse kinematics), carriage
    speeds ``|ṡ_k| ≤ robot.slider{k}.speed_limit``, drive forces ``|F_k| ≤ robot.slider{k}.force_limit`` (rigid
    inverse dynamics incl. friction).

    Returns
    -------
    JointTrajectory
        The joint-space trajectory, if feasible.

    Raises
    ------
    TrajectoryError
        Names the limit (e.g. ``slider1.speed_limit``), the value reached and the time.
    """
    jt = joint_trajectory(robot, trajectory, n_samples)
    for k, slider in ((0, robot.slider1), (1, robot.slider2)):
        j = int(np.argmax(np.abs(jt.s_dot[:, k])))
        if abs(jt.s_dot[j, k]) > slider.speed_limit:
            raise TrajectoryError(f"slider{k + 1}.speed_limit", float(abs(jt.s_dot[j, k])),
                                  f"carriage {k + 1} speed <= {slider.speed_limit:g} m/s", float(jt.t[j]))
        j = int(np.argmax(np.abs(jt.u[:, k])))
        if abs(jt.u[j, k]) > slider.force_limit:
            raise TrajectoryError(f"slider{k + 1}.force_limit", float(abs(jt.u[j, k])),
                                  f"drive force |F{k + 1}| <= {slider.force_limit:g} N", float(jt.t[j]))
    return jt


def line_trajectory(robot: RobotParameters, start: np.ndarray | tuple[float, float],
                    end: np.ndarray | tuple[float, float], duration: float, t_start: float = 0.0,
                    check: bool = True) -> LineTrajectory:
    """A rest-to-rest line of E, checked with :func:`check_feasibility` unless ``check=False``.

    Parameters
    ----------
    robot : RobotParameters
    start, end : array_like, shape (2,)
        End points of the line in m.
    duration : float
        Motion time in s.
    t_start : float
        Start of the motion in s.
    check : bool
        Run the feasibility check (default True).

    Returns
    -------
    LineTrajectory

    Raises
    ------
    TrajectoryError
        If infeasible.
    """
    traj = LineTrajectory(np.asarray(start, float), np.asarray(end, float), float(duration), float(t_start))
    if check:
        check_feasibility(robot, traj)
    return traj


# ---------------------------------------------------------------------------------------------------------------
# the flexible controller's drive-force need (module docstring; docs/decisions/501-drive-need-feasibility.md)
# ---------------------------------------------------------------------------------------------------------------
#: fraction of a drive's force limit a planned task may need (SPEC section 7: a design that uses more than 80 %
#: of the limit has no margin)
DRIVE_FRACTION = 0.8

#: the flexible controller's feedback on top of its feed-forward, as a fraction of the feed-forward's peak
#: (measured: docs/decisions/501-drive-need-feasibility.md)
FEEDBACK_MARGIN = 0.25

#: grid step of the feed-forward table in the check, s (the table converges: 1 ms vs 2 ms differ by < 0.3 %)
_CHECK_STEP = 2e-3


@dataclass(frozen=True, eq=False)
class DriveNeed:
    """What a line asks of the drives under the flexible controller, against the allowed part of the limits.

    Attributes
    ----------
    duration : float
        Motion time of the trajectory checked, s.
    feedforward_n : ndarray, shape (2,)
        Peak ``|F_k|`` of the feed-forward (inverse dynamics along the elastic feed-forward table), N.
    rigid_n : ndarray, shape (2,)
        Peak ``|F_k|`` of the rigid model's inverse dynamics (:func:`joint_trajectory`), N.
    need_n : ndarray, shape (2,)
        ``max(feedforward_n, rigid_n) · (1 + margin)``, N.
    limit_n : ndarray, shape (2,)
        ``fraction · force_limit`` per drive, N.
    force_limit_n : ndarray, shape (2,)
        The drives' limits, N.
    margin, fraction : float
        The feedback margin and the allowed fraction of the limit used.
    pooled : bool
        The need is the largest estimate over both drives and both models times ``1 + margin``, the same for each
        drive (contact tasks, :func:`contact_drive_need`); False: per drive (lines).
    """

    duration: float
    feedforward_n: np.ndarray
    rigid_n: np.ndarray
    need_n: np.ndarray
    limit_n: np.ndarray
    force_limit_n: np.ndarray
    margin: float
    fraction: float
    pooled: bool = False

    @property
    def estimate_n(self) -> float:
        """The estimate the worst drive's need is taken from (the feed-forward or rigid peak; pooled: over both
        drives), N."""
        if self.pooled:
            return float(max(np.max(self.feedforward_n), np.max(self.rigid_n)))
        k = self.worst
        return float(max(self.feedforward_n[k], self.rigid_n[k]))

    @property
    def worst(self) -> int:
        """Index (0, 1) of the drive with the largest need relative to its allowed force."""
        return int(np.argmax(self.need_n / self.limit_n))

    @property
    def ratio(self) -> float:
        """Largest ``need / allowed`` over the drives (≤ 1: feasible)."""
        return float(np.max(self.need_n / self.limit_n))

    @property
    def feasible(self) -> bool:
        return self.ratio <= 1.0

    @property
    def peak_need_n(self) -> float:
        """The need of the worst drive, N."""
        return float(self.need_n[self.worst])

    def as_dict(self) -> dict[str, float]:
        """Scalars for a results row: ``drive_need_n``, ``drive_feedforward_n``, ``drive_allowed_n`` (pooled: the
        feed-forward is :attr:`estimate_n`)."""
        k = self.worst
        ff = self.estimate_n if self.pooled else float(self.feedforward_n[k])
        return {"drive_need_n": float(self.need_n[k]), "drive_feedforward_n": ff,
                "drive_allowed_n": float(self.limit_n[k])}


class KeptResults:
    """The ``size`` most recently used results of a computation, kept per process under a hashable key (least
    recently used dropped first): the line's feed-forward here, a contact task's plan
    (:func:`studies.contact.plan_contact`)."""

    def __init__(self, size: int) -> None:
        self.size = int(size)
        self._kept: OrderedDict = OrderedDict()

    def get(self, key_of, compute):
        """``compute()``, or the result kept under ``key_of()``; a key that cannot be made or hashed (anything
        unusual in the arguments) is computed and not kept."""
        try:
            key = key_of()
            hash(key)
        except Exception:  # noqa: BLE001 - anything unusual: not kept
            return compute()
        hit = self._kept.pop(key, None)
        if hit is None:
            hit = compute()
        self._kept[key] = hit
        while len(self._kept) > self.size:
            self._kept.popitem(last=False)
        return hit

    def clear(self) -> None:
        self._kept.clear()

    def __len__(self) -> int:
        return len(self._kept)


#: the :func:`feedforward_drive_forces` results a process keeps
_drive_forces = KeptResults(16)


def feedforward_drive_forces(robot: RobotParameters, trajectory: LineTrajectory,
                             dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_feedforward_drive_forces`, kept per process for the same robot mechanics, line and grid step.

    A study checks each line once per run (rigid and flexible controller, noise-free and noisy sensors): the
    same numbers each time, computed once (copies returned). The key is the robot with its sensors' noise
    fields zeroed (the feed-forward reads the mechanics only), the line's end points, duration and start, and
    ``dt``. See docs/decisions/104-speed.md.
    """
    t, u = _drive_forces.get(
        lambda: (robot.with_noise_free_sensors(), tuple(trajectory.start.tolist()), tuple(trajectory.end.tolist()),
                 float(trajectory.duration), float(trajectory.t_start), None if dt is None else float(dt)),
        lambda: _feedforward_drive_forces(robot, trajectory, dt))
    return t.copy(), u.copy()


def _feedforward_drive_forces(robot: RobotParameters, trajectory: LineTrajectory,
                              dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The flexible controller's feed-forward drive forces along a line: the flexible model's inverse dynamics
    (eq. 6) along its elastic feed-forward table.

    The table (:class:`control.feedforward.ElasticFeedforward`, the controller's defaults: dynamic inverse,
    μ = :data:`control.position.DEFAULT_OUTPUT_WEIGHT`, pre-actuation) gives ``q_e,d(t)``; the carriages
    ``s_d(t)`` put the deflected tip at ``x_d(t)`` (Newton on the flexible model's kinematics); the rates come
    from central differences on the grid; ``u = B̄⁺ (M̄ q̈_i,d − f̄)``.

    Parameters
    ----------
    robot : RobotParameters
    trajectory : LineTrajectory
    dt : float, optional
        Grid step in s (default 2 ms, or finer for a short motion).

    Returns
    -------
    t : ndarray, shape (k,)
        Grid times in s (from the pre-actuation to the table's tail).
    u : ndarray, shape (k, 2)
        Drive forces in N.
    """
    from control.feedforward import ElasticFeedforward
    from control.models import flexible_model
    from control.position import DEFAULT_OUTPUT_WEIGHT

    if dt is None:
        dt = min(_CHECK_STEP, trajectory.duration / 100.0)
    model = flexible_model(robot)
    ff = ElasticFeedforward(model.with_output_weight(DEFAULT_OUTPUT_WEIGHT), trajectory, DEFAULT_OUTPUT_WEIGHT,
                            dt)
    t = ff.t
    x_d = np.asarray(trajectory.sample(t)[0], dtype=float)
    q_e = ff.q_e
    n = len(t)
    S = np.zeros((n, 2))
    try:
        s = np.asarray(carriages_for_tip(robot, x_d[0]), dtype=float)
    except ParameterError as err:
        raise TrajectoryError(err.name, err.value, err.limit, float(t[0])) from None
    zero = np.zeros(3)
    for k in range(n):
        for _ in range(12):  # the deflected tip at x_d (warm-started Newton on the carriages)
            terms = model.evaluate(np.array([s[0], s[1], q_e[k]]), zero)
            ds = np.linalg.solve(terms.J[:, :2], terms.x - x_d[k])
            s = s - ds
            if abs(ds[0]) + abs(ds[1]) < 1e-11:
                break
        S[k] = s
    S_dot = np.gradient(S, dt, axis=0)
    S_ddot = np.gradient(S_dot, dt, axis=0)
    qe_dot = np.gradient(q_e, dt)
    qe_ddot = np.gradient(qe_dot, dt)
    u = np.array([model.inverse_dynamics(np.r_[S[k], q_e[k]], np.r_[S_dot[k], qe_dot[k]],
                                         np.r_[S_ddot[k], qe_ddot[k]]) for k in range(n)])
    return t, u


def drive_need(robot: RobotParameters, trajectory: LineTrajectory, margin: float = FEEDBACK_MARGIN,
               fraction: float = DRIVE_FRACTION) -> DriveNeed:
    """The drive-force need of a line under the flexible controller (module docstring).

    ``need = max(peak |F_k| of the feed-forward, peak |F_k| of the rigid inverse dynamics) · (1 + margin)`` per
    drive, against ``fraction · force_limit``. Also raises what :func:`check_feasibility` raises (workspace,
    rails, carriage speed, the rigid need above the full limit).
    """
    if not (math.isfinite(margin) and margin >= 0):
        raise ParameterError("feasibility.margin", margin, "a finite number >= 0")
    if not (0 < fraction <= 1):
        raise ParameterError("feasibility.fraction", fraction, "in (0, 1]")
    jt = check_feasibility(robot, trajectory)
    _, u = feedforward_drive_forces(robot, trajectory)
    ff = np.abs(u).max(axis=0)
    rigid = np.abs(jt.u).max(axis=0)
    limits = np.array([robot.slider1.force_limit, robot.slider2.force_limit])
    return DriveNeed(duration=float(trajectory.duration), feedforward_n=ff, rigid_n=rigid,
                     need_n=np.maximum(ff, rigid) * (1.0 + margin), limit_n=fraction * limits,
                     force_limit_n=limits, margin=float(margin), fraction=float(fraction))


def _with_duration(trajectory: LineTrajectory, duration: float) -> LineTrajectory:
    return LineTrajectory(trajectory.start, trajectory.end, float(duration), trajectory.t_start)


def _feasible(robot: RobotParameters, trajectory: LineTrajectory, margin: float, fraction: float) -> bool:
    try:
        return drive_need(robot, trajectory, margin, fraction).feasible
    except TrajectoryError as err:
        if err.name.startswith("slider") and err.name.endswith(("speed_limit", "force_limit")):
            return False  # too fast for the carriages or the full limit: a longer duration may do
        raise


def shortest_feasible_duration(robot: RobotParameters, trajectory: LineTrajectory, margin: float = FEEDBACK_MARGIN,
                               fraction: float = DRIVE_FRACTION, rtol: float = 2e-3,
                               max_duration: float = 60.0) -> float:
    """The shortest motion time of ``trajectory``'s line (same ends and start) whose :func:`drive_need` is feasible,
    by bisection on the duration (the need falls as the line slows; rtol relative on the duration).

    Returns the feasible end of the final bracket (feasible at it, infeasible ``rtol`` below).

    Raises
    ------
    TrajectoryError
        If the line is infeasible for a reason time does not cure (workspace, rails), or still infeasible at
        ``max_duration``.
    """
    def feasible(duration: float) -> bool:
        return _feasible(robot, _with_duration(trajectory, duration), margin, fraction)

    lo = float(trajectory.duration)
    if _feasible(robot, trajectory, margin, fraction):
        hi = lo
        lo = hi / 2.0
        while feasible(lo):
            hi, lo = lo, lo / 2.0
            if lo < 1e-3:
                return hi
        return _bisect(feasible, lo, hi, rtol)
    return _double_and_bisect(feasible, lo, max_duration, rtol, "duration",
                              f"a feasible duration <= {max_duration:g} s")


def _bisect(feasible, lo: float, hi: float, rtol: float) -> float:
    """Bisection of ``[lo, hi]`` (``feasible(lo)`` false, ``feasible(hi)`` true) to relative width ``rtol``; the
    feasible end."""
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if feasible(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _double_and_bisect(feasible, lo: float, limit: float, rtol: float, name: str, wanted: str) -> float:
    """From an infeasible ``lo``: doubling until ``feasible``, then :func:`_bisect`; a
    :class:`TrajectoryError` named ``name`` (``wanted`` its limit) when the doubling passes ``limit``."""
    hi = 2.0 * lo
    while not feasible(hi):
        lo, hi = hi, 2.0 * hi
        if hi > limit:
            raise TrajectoryError(name, hi, f"{wanted} (the drives' need does not fall below the allowed force)")
    return _bisect(feasible, lo, hi, rtol)


def check_drive_need(robot: RobotParameters, trajectory: LineTrajectory, margin: float = FEEDBACK_MARGIN,
                     fraction: float = DRIVE_FRACTION) -> DriveNeed:
    """Refuse a line whose :func:`drive_need` exceeds ``fraction`` of a drive's limit, before any simulation.

    Returns
    -------
    DriveNeed
        If feasible.

    Raises
    ------
    TrajectoryError
        ``slider{k}.force_limit`` with the need as its value; the message names the drive limit, the allowed
        part of it, the feed-forward and the margin, and the shortest feasible duration (or why there is none).
    """
    try:
        need = drive_need(robot, trajectory, margin, fraction)
    except TrajectoryError as err:
        if not (err.name.startswith("slider") and err.name.endswith(("speed_limit", "force_limit"))):
            raise
        shortest = _shortest_text(robot, trajectory, margin, fraction)
        raise TrajectoryError(err.name, err.value, f"{err.limit}; {shortest}") from None
    if need.feasible:
        return need
    k = need.worst
    raise _refusal(need, "the flexible controller", f"{trajectory.duration:.4g} s line",
                   f"feed-forward {max(need.feedforward_n[k], need.rigid_n[k]):.4g} N",
                   _shortest_text(robot, trajectory, margin, fraction))


def _refusal(need: DriveNeed, who: str, task: str, estimate: str, shortest: str) -> TrajectoryError:
    """The refusal of a task whose ``need`` is over the allowed part of a drive's limit: named
    ``slider{k}.force_limit`` (the worst drive), the need as its value; the message names the limit, the allowed
    part, the need (``estimate`` + the margin) and ``shortest`` (the shortest feasible duration or time scale)."""
    k = need.worst
    return TrajectoryError(
        f"slider{k + 1}.force_limit", round(need.peak_need_n, 3),
        f"a need of at most {100 * need.fraction:g} % of the drive limit {need.force_limit_n[k]:g} N "
        f"(= {need.limit_n[k]:.4g} N): {who} needs {need.peak_need_n:.4g} N for this {task} ({estimate} + "
        f"{100 * need.margin:g} % feedback margin); {shortest}")


def _shortest_text(robot, trajectory, margin, fraction) -> str:
    try:
        T = shortest_feasible_duration(robot, trajectory, margin, fraction)
    except TrajectoryError as err:
        return f"no feasible duration ({err})"
    return (f"shortest feasible duration {T:.4g} s (time scale {T / trajectory.duration:.4g}; "
            "scenario.time_scale = 'auto' stretches the task to it)")


def plan_line(robot: RobotParameters, trajectory: LineTrajectory, stretch: bool = False,
              margin: float = FEEDBACK_MARGIN, fraction: float = DRIVE_FRACTION) -> tuple[LineTrajectory, DriveNeed]:
    """The line as it will be run: ``trajectory`` if its :func:`drive_need` is feasible; else refused
    (:func:`check_drive_need`), or with ``stretch`` the same line at its :func:`shortest_feasible_duration`.

    Returns
    -------
    trajectory : LineTrajectory
        The given one, or the stretched one (same ends and start, a longer duration).
    need : DriveNeed
        Of the returned trajectory.
    """
    if not stretch:
        return trajectory, check_drive_need(robot, trajectory, margin, fraction)
    try:
        need = drive_need(robot, trajectory, margin, fraction)
        if need.feasible:
            return trajectory, need
    except TrajectoryError as err:
        if not (err.name.startswith("slider") and err.name.endswith(("speed_limit", "force_limit"))):
            raise
    T = shortest_feasible_duration(robot, trajectory, margin, fraction)
    stretched = _with_duration(trajectory, T)
    return stretched, drive_need(robot, stretched, margin, fraction)


# ---------------------------------------------------------------------------------------------------------------
# contact tasks: the drive-force need of a press-and-slide task (docs/decisions/506-contact-drive-need.md)
# ---------------------------------------------------------------------------------------------------------------
#: contact tasks: the closed loop's peak drive force over the pre-run estimate's peak, as a fraction of the
#: estimate (measured on the nominal robot and the zoo's variants: docs/decisions/506-contact-drive-need.md)
CONTACT_FEEDBACK_MARGIN = 3.0

#: the Coulomb coefficient a contact task is planned for (the tangential force ``μ N`` against the planned
#: sliding): the controller does not know its wall's friction (its own prior, ``ImpedanceOptions.friction_estimate``,
#: is 0); 0.3 bounds the walls of the studies (SPEC's 0.1, the friction study's 0.3). Decision 506.
PLANNING_FRICTION = 0.3


@dataclass(frozen=True, eq=False)
class ContactMotion:
    """A contact task's planned motion, on a time grid: the point ``point`` at ``lever`` along the tool axis from
    E follows its path while the surface pushes on the tool with ``force``.

    Known surface: ``point`` is the desired contact point and ``lever = l0 − δ`` (the tool's planned length, δ the
    press depth), so ``E = point − lever d`` (eq. 15, ``d`` the tool axis of the deflected link, eq. 12); unknown
    surface: ``point`` is E itself and ``lever = 0``.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Equally spaced times in s.
    point : ndarray, shape (k, 2)
        The point's path in m.
    lever : ndarray, shape (k,)
        Its distance from E along the tool axis in m.
    tool_force : ndarray, shape (k,)
        The planned axial tool force in N (compression positive; 0 off the surface).
    normal : ndarray, shape (k, 2)
        The surface's unit normal toward the robot as the task gives it (the unknown surface: the guessed wall's).
    velocity : ndarray, shape (k, 2)
        The planned velocity of the contact point in m/s (the friction acts against it).
    acceleration : ndarray, shape (k, 2)
        The planned acceleration the controller commands, m/s² (the path's).
    duration : float
        The task's duration in s (what the need's message names).
    friction : float
        The Coulomb coefficient planned for (:data:`PLANNING_FRICTION`).
    friction_velocity : float
        Its regularization speed in m/s (the controller's, ``ImpedanceOptions.friction_velocity``).

    The surface's force on the tool is :func:`control.impedance.contact_force_estimate` of these (the
    controller's own map from the axial force to the contact force), acting at E.
    """

    t: np.ndarray
    point: np.ndarray
    lever: np.ndarray
    tool_force: np.ndarray
    normal: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    duration: float
    friction: float = PLANNING_FRICTION
    friction_velocity: float = 0.003

    def __post_init__(self) -> None:
        names = (("t", (-1,)), ("point", (-1, 2)), ("lever", (-1,)), ("tool_force", (-1,)), ("normal", (-1, 2)),
                 ("velocity", (-1, 2)), ("acceleration", (-1, 2)))
        for name, shape in names:
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(shape))
        k = self.t.size
        if k < 3 or any(len(getattr(self, name)) != k for name, _ in names):
            raise ParameterError("contact motion", k, "at least 3 samples, the same number in every series")

    def contact_force(self, k: int, d: np.ndarray) -> np.ndarray:
        """The surface's force on the tool at sample ``k`` for the tool axis ``d`` (N, shape (2,))."""
        from control.impedance import contact_force_estimate

        f = float(self.tool_force[k])
        if f <= 0.0:
            return np.zeros(2)
        return contact_force_estimate(f, d, self.normal[k], self.velocity[k], self.friction, self.friction_velocity)


def _pose_for_point(model, robot: RobotParameters, s: np.ndarray, q_e: float, point: np.ndarray,
                    lever: float) -> tuple[np.ndarray, np.ndarray]:
    """The carriages that put ``E + lever d`` at ``point`` for the elastic coordinate ``q_e`` (Newton, warm
    started at ``s``; ``d = (cos φ, sin φ)``, ``φ = α1 + r q_e`` the tool axis of eq. 12), and ``d``."""
    from control.models import solve_floats

    flexible = model.flexible
    n_i = model.n_i
    r = float(model.inertia.mode.tip_slope) if flexible else 0.0
    zero = np.zeros(n_i)
    ix = model._index  # the blocks' offsets in the model's flat output (ModelTerms.flat_list)
    ox, oJ, oc = ix["x"][0], ix["J"][0], ix["J_c"][0] + n_i * n_i  # x, J, the row of alpha1 in J_c
    p0, p1 = float(point[0]), float(point[1])
    lever = float(lever)
    s0, s1 = float(s[0]), float(s[1])
    for _ in range(30):
        terms = model.evaluate(np.array([s0, s1, q_e]) if flexible else np.array([s0, s1]), zero)
        F = terms.flat_list
        phi = float(terms.q[n_i]) + r * q_e
        c, sn = math.cos(phi), math.sin(phi)
        # A = J[:, :2] + lever (d_perp ⊗ J_c[alpha1, :2]), d_perp = (-sin, cos); rhs = x + lever d - point
        j0, j1 = F[oc], F[oc + 1]
        A = (F[oJ] - lever * sn * j0, F[oJ + 1] - lever * sn * j1,
             F[oJ + n_i] + lever * c * j0, F[oJ + n_i + 1] + lever * c * j1)
        ds0, ds1 = solve_floats(A, (F[ox] + lever * c - p0, F[ox + 1] + lever * sn - p1))
        s0, s1 = s0 - ds0, s1 - ds1
        if abs(ds0) + abs(ds1) < 1e-11:
            break
    return np.array([s0, s1]), np.array([c, sn])


def contact_drive_forces(robot: RobotParameters, motion: ContactMotion, flexible: bool = True,
                         poses: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """The drive forces a contact task's planned motion asks of the contact controller's position law: its
    dynamic inverse (eq. 10 without errors) with the surface's force compensated.

    Along the grid, the carriages put the planned point where :class:`ContactMotion` says (the deflected link's
    E and tool axis, :func:`_pose_for_point`). The flexible model's ``q_e`` is the quasi-static deflection that the
    contact controller's elastic set point commands (:meth:`control.setpoints.SurfaceSetpoints.elastic_setpoint`):
    the elastic row of eq. (6) with ``q̈_e = q̇_e = 0`` under the contact force and the commanded acceleration
    (``q̈_s`` from ``J_s q̈_s = a``, ``a`` the planned acceleration). The rates ``q̇_i`` are central differences
    of the poses. Then, as the position law does (:class:`control.laws.PositionLaw`, on the output ``x_μ`` of
    :data:`control.position.DEFAULT_OUTPUT_WEIGHT` for the flexible model),

        ``u = (J_μ M̄⁻¹ B̄)⁻¹ (a − J̇_μ q̇_i − J_μ M̄⁻¹ (f̄ + Q))``,  ``Q = J_Eᵀ F_c``

    (``F_c`` the surface's force on the tool at E, :meth:`ContactMotion.contact_force`; gravity and friction as
    the model has them). No second differences: a kink of the planned force (the tip meeting the wall) does
    not become a spike.

    Parameters
    ----------
    robot : RobotParameters
        The robot the controller is given.
    motion : ContactMotion
    flexible : bool
        The flexible model (True) or the rigid one (``q_e = 0``, output E).
    poses : bool
        Also return the independent coordinates found.

    Returns
    -------
    u : ndarray, shape (k, 2)
        Drive forces in N on ``motion.t``.
    q_i : ndarray, shape (k, n_i)
        With ``poses``: ``[s1, s2, q_e]`` (flexible) or ``[s1, s2]`` per sample, m.

    Raises
    ------
    TrajectoryError
        The start outside the workspace or off the rails (from its inverse kinematics).
    """
    from control.models import flexible_model, rigid_model
    from control.position import DEFAULT_OUTPUT_WEIGHT

    model = flexible_model(robot) if flexible else rigid_model(robot)
    out_model = model.with_output_weight(DEFAULT_OUTPUT_WEIGHT) if flexible else model
    n_i = model.n_i
    t = motion.t
    n = t.size
    dt = float(t[1] - t[0])
    try:
        s = np.asarray(carriages_for_tip(robot, motion.point[0] - motion.lever[0] * _start_axis(robot)), dtype=float)
    except ParameterError as err:
        raise TrajectoryError(err.name, err.value, err.limit, float(t[0])) from None
    k_e = float(model.inertia.mode.modal_stiffness) if flexible else 1.0
    zero = np.zeros(n_i)
    Q_all = np.zeros((n, n_i))
    q_all = np.zeros((n, n_i))
    qe = 0.0
    for k in range(n):
        a = motion.acceleration[k]
        for _ in range(30):  # flexible: the elastic row, quasi-static, and the pose that goes with q_e
            s, d = _pose_for_point(model, robot, s, qe, motion.point[k], motion.lever[k])
            q = np.array([s[0], s[1], qe]) if flexible else s.copy()
            terms = model.evaluate(q, zero)
            F_c = motion.contact_force(k, d)
            Q = terms.J.T @ F_c
            if not flexible:
                break
            try:
                a_s = np.linalg.solve(terms.J[:, :2], a)
            except np.linalg.LinAlgError:
                a_s = np.zeros(2)
            step = (float(terms.f_bar[2]) + float(Q[2]) - float(terms.M_bar[2, :2] @ a_s)) / k_e
            qe += step
            if abs(step) < 1e-10:
                break
        q_all[k], Q_all[k] = q, Q
    q_dot = np.gradient(q_all, dt, axis=0)
    u = np.zeros((n, 2))
    for k in range(n):
        terms = out_model.evaluate(q_all[k], q_dot[k])
        JM = terms.J @ np.linalg.inv(terms.M_bar)
        rhs = motion.acceleration[k] - terms.J_dot_q_dot - JM @ (terms.f_bar + Q_all[k])
        u[k] = np.linalg.solve(JM @ terms.B_bar, rhs)
    return (u, q_all) if poses else u


def _start_axis(robot: RobotParameters) -> np.ndarray:
    """The unloaded tool axis at the nominal pose (rigid kinematics), for the first pose's guess."""
    from lambda_exu.kinematics import rigid_pose

    pose = rigid_pose(robot, *robot.s_nominal)
    return np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])


def contact_drive_need(robot: RobotParameters, motion: ContactMotion, margin: float = CONTACT_FEEDBACK_MARGIN,
                       fraction: float = DRIVE_FRACTION) -> DriveNeed:
    """The drive-force need of a contact task (:func:`contact_drive_forces`): the largest ``|F_k|`` of the flexible
    and of the rigid model over both drives, with the planned friction ``motion.friction`` and without (the friction
    is a bound, not a value: the forces are affine in it, so the ends of ``[0, μ]`` bound them; the friction raises
    one drive's force and lowers the other's), times ``1 + margin``, for each drive, against ``fraction ·
    force_limit`` (a task is planned once, for every controller). Pooled over the drives because what the margin
    stands for, the closed loop's reaction to the contact's onset and to the phases' switches, lands on either
    drive, not in proportion to each drive's feed-forward (decision 506). ``DriveNeed.duration`` is
    ``motion.duration``."""
    if not (math.isfinite(margin) and margin >= 0):
        raise ParameterError("feasibility.margin", margin, "a finite number >= 0")
    if not (0 < fraction <= 1):
        raise ParameterError("feasibility.fraction", fraction, "in (0, 1]")
    ff = np.abs(contact_drive_forces(robot, motion, flexible=True)).max(axis=0)
    rigid = np.abs(contact_drive_forces(robot, motion, flexible=False)).max(axis=0)
    if motion.friction > 0.0:  # the forces are affine in μ: the bound of [0, μ] is at its ends
        frictionless = replace(motion, friction=0.0)
        ff = np.maximum(ff, np.abs(contact_drive_forces(robot, frictionless, flexible=True)).max(axis=0))
        rigid = np.maximum(rigid, np.abs(contact_drive_forces(robot, frictionless, flexible=False)).max(axis=0))
    limits = np.array([robot.slider1.force_limit, robot.slider2.force_limit])
    peak = max(float(np.max(ff)), float(np.max(rigid)))
    return DriveNeed(duration=float(motion.duration), feedforward_n=ff, rigid_n=rigid,
                     need_n=np.full(2, peak * (1.0 + margin)), limit_n=fraction * limits,
                     force_limit_n=limits, margin=float(margin), fraction=float(fraction), pooled=True)


def shortest_feasible_scale(feasible, rtol: float = 2e-3, max_scale: float = 20.0) -> float:
    """The smallest time scale ``x`` (≥ 1) with ``feasible(x)`` true, by doubling and bisection (the need falls
    as the task slows); the feasible end of the final bracket (relative width ``rtol``).

    Raises
    ------
    TrajectoryError
        Still infeasible at ``max_scale``.
    """
    if feasible(1.0):
        return 1.0
    return _double_and_bisect(feasible, 1.0, max_scale, rtol, "scenario.time_scale",
                              f"a feasible time scale <= {max_scale:g}")


def plan_contact_scale(robot: RobotParameters, motion_at, scale: float = 1.0, stretch: bool = False,
                       margin: float = CONTACT_FEEDBACK_MARGIN, fraction: float = DRIVE_FRACTION,
                       what: str = "contact task") -> tuple[float, DriveNeed]:
    """The time scale a contact task is run at, and its :func:`contact_drive_need`.

    Parameters
    ----------
    robot : RobotParameters
        The robot the controller is given.
    motion_at : callable
        ``motion_at(scale) -> ContactMotion``: the task's planned motion at a time scale (1: as given).
    scale : float
        The time scale asked for (a number > 0).
    stretch : bool
        A task over the allowed part is stretched to the shortest feasible scale (≥ ``scale``) instead of refused.
    margin, fraction : float
        See :func:`contact_drive_need`.
    what : str
        The task's name in the message.

    Returns
    -------
    scale : float
        ``scale``, or the stretched one.
    need : DriveNeed
        At the returned scale.

    Raises
    ------
    TrajectoryError
        Without ``stretch``, a need over ``fraction`` of a drive's limit: ``slider{k}.force_limit`` with the need
        as its value; the message names the drive limit, the allowed part, the need (estimate + margin) and the
        shortest feasible time scale with its duration.
    """
    need = contact_drive_need(robot, motion_at(scale), margin, fraction)
    if need.feasible:
        return scale, need

    def feasible(x: float) -> bool:
        return contact_drive_need(robot, motion_at(scale * x), margin, fraction).feasible

    try:
        shortest = scale * shortest_feasible_scale(feasible)
        text = (f"shortest feasible time scale {shortest:.4g}, a duration of {motion_at(shortest).duration:.4g} s "
                "(scenario.time_scale = 'auto' stretches the task to it)")
    except TrajectoryError as err:
        if stretch:
            raise
        shortest, text = math.nan, f"no feasible time scale ({err})"
    if stretch:
        return shortest, contact_drive_need(robot, motion_at(shortest), margin, fraction)
    raise _refusal(need, "the controller", f"{need.duration:.4g} s {what} at time scale {scale:.4g}",
                   f"estimate {need.estimate_n:.4g} N", text)
