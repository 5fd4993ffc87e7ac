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
"""

from __future__ import annotations

from dataclasses import dataclass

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
