"""Rigid-link closed-loop kinematics of the λ-robot (pure numpy, no Exudyn).

Geometry (SPEC section 2), all in m and rad, plane x along the rail, y perpendicular::

    A = (s1, 0)                       joint of the long link on carriage 1
    B = (s2, 0)                       joint of the short link on carriage 2
    C = A + a (cos α1, sin α1)        joint C on the long link, a = robot.joint_c.position_on_long
    E = A + L (cos α1, sin α1)        tip, L = robot.long_link.length
    |C - B| = b                       b = robot.short_link.length, C = B + b (cos α2, sin α2)

α1 is the angle of the long link (A→E) against +x, α2 the angle of the short link (B→C).
Assembly branch: s1 < s2 and C above the rail (y > 0); for a given pair (s1, s2) this fixes the pose
uniquely (intersection of the circles about A and B with y > 0).

The inverse kinematics works on the *working mode* α1 ∈ (0, π/2) and s2 > C_x (the short link leans back
toward A, α2 ∈ (π/2, π)); the nominal pose ``robot.s_nominal = (0.30, 0.70)`` is in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters

__all__ = [
    "RigidPose",
    "loop_angles",
    "rigid_pose",
    "carriages_for_tip",
    "in_working_mode",
]


@dataclass(frozen=True)
class RigidPose:
    """The rigid-link pose of the mechanism for one carriage pair.

    Attributes
    ----------
    s1, s2 : float
        Carriage positions in m.
    A, B, C, E : ndarray, shape (2,)
        Joint A, joint B, joint C and the tip E in m.
    alpha1 : float
        Angle of the long link (A→E) against +x in rad.
    alpha2 : float
        Angle of the short link (B→C) against +x in rad.
    """

    s1: float
    s2: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    alpha1: float
    alpha2: float

    def to_dict(self) -> dict[str, object]:
        """Plain dictionary (lists of floats), for JSON."""
        return {
            "s1": self.s1, "s2": self.s2,
            "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(), "E": self.E.tolist(),
            "alpha1": self.alpha1, "alpha2": self.alpha2,
        }


def loop_angles(s1: float, s2: float, a: float, b: float) -> tuple[float, float]:
    """Closed-form loop closure: the angles (α1, α2) on the assembly branch (C above the rail).

    Parameters
    ----------
    s1, s2 : float
        Carriage positions in m, ``s1 < s2``.
    a : float
        Distance A→C in m (for the flexible model the deformed chord length).
    b : float
        Short-link length B→C in m.

    Returns
    -------
    alpha1, alpha2 : float
        Angles of A→C and B→C against +x in rad.

    Raises
    ------
    ParameterError
        If ``s2 - s1`` is outside the open interval (|a - b|, a + b) (the triangle A-B-C cannot close,
        or is degenerate).
    """
    d = s2 - s1
    lo, hi = abs(a - b), a + b
    if not (lo < d < hi):
        raise ParameterError("(s1, s2)", (float(s1), float(s2)),
                             f"with s2 - s1 = {d:g} m in the open interval ({lo:g}, {hi:g}) m "
                             f"(|a - b| < s2 - s1 < a + b, else joint C is unreachable)")
    xc = (d * d + a * a - b * b) / (2.0 * d)  # C_x - s1
    yc = math.sqrt(max(a * a - xc * xc, 0.0))
    return math.atan2(yc, xc), math.atan2(yc, xc - d)


def _check_rail(robot: RobotParameters, s1: float, s2: float) -> None:
    for name, s, sl in (("s1", s1, robot.slider1), ("s2", s2, robot.slider2)):
        if not (sl.x_min <= s <= sl.x_max):
            raise ParameterError(name, float(s), f"within the rail limits [{sl.x_min:g}, {sl.x_max:g}] m")


def rigid_pose(robot: RobotParameters, s1: float, s2: float) -> RigidPose:
    """Forward kinematics of the rigid mechanism.

    Parameters
    ----------
    robot : RobotParameters
        The robot (lengths from ``long_link``, ``short_link``, ``joint_c``; rail limits from the sliders).
    s1, s2 : float
        Carriage positions in m.

    Returns
    -------
    RigidPose

    Raises
    ------
    ParameterError
        If a carriage is off its rail, or ``s2 - s1`` is outside (|a − b|, a + b) (names ``(s1, s2)``,
        the value and the limit).
    """
    s1 = float(s1)
    s2 = float(s2)
    _check_rail(robot, s1, s2)
    a = robot.joint_c.position_on_long
    b = robot.short_link.length
    L = robot.long_link.length
    alpha1, alpha2 = loop_angles(s1, s2, a, b)
    e1 = np.array([math.cos(alpha1), math.sin(alpha1)])
    A = np.array([s1, 0.0])
    B = np.array([s2, 0.0])
    return RigidPose(s1=s1, s2=s2, A=A, B=B, C=A + a * e1, E=A + L * e1, alpha1=alpha1, alpha2=alpha2)


def in_working_mode(pose: RigidPose) -> bool:
    """True if the pose is in the inverse kinematics' working mode (α1 ∈ (0, π/2), s2 > C_x)."""
    return 0.0 < pose.alpha1 < 0.5 * math.pi and pose.s2 > pose.C[0]


def carriages_for_tip(robot: RobotParameters, E: np.ndarray | tuple[float, float]) -> tuple[float, float]:
    """Inverse kinematics: the carriage positions that put the rigid tip at ``E``.

    On the working mode α1 ∈ (0, π/2), s2 > C_x: ``sin α1 = E_y / L``, ``s1 = E_x − L cos α1``,
    ``s2 = C_x + sqrt(b² − C_y²)``.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    E : array_like, shape (2,)
        Tip position [x, y] in m.

    Returns
    -------
    s1, s2 : float
        Carriage positions in m.

    Raises
    ------
    ParameterError
        Named ``"E"`` if the point is outside the workspace (0 < E_y < min(L, L b / a)) or
        the carriages would leave their rails (named ``"s1"``/``"s2"``).
    """
    E = np.asarray(E, dtype=float).reshape(2)
    a = robot.joint_c.position_on_long
    b = robot.short_link.length
    L = robot.long_link.length
    y_max = L * min(1.0, b / a)
    if not (0.0 < E[1] < y_max) or not np.all(np.isfinite(E)):
        raise ParameterError("E", E.tolist(),
                             f"a tip position with 0 < E_y < {y_max:g} m (workspace of the working mode: "
                             f"the short link of length {b:g} m must reach joint C)")
    sin1 = E[1] / L
    cos1 = math.sqrt(1.0 - sin1 * sin1)
    s1 = float(E[0] - L * cos1)
    cx, cy = s1 + a * cos1, a * sin1
    s2 = float(cx + math.sqrt(b * b - cy * cy))
    for name, s, sl in (("s1", s1, robot.slider1), ("s2", s2, robot.slider2)):
        if not (sl.x_min <= s <= sl.x_max):
            raise ParameterError(name, s, f"within the rail limits [{sl.x_min:g}, {sl.x_max:g}] m "
                                          f"(tip E = {E.tolist()} m is outside the rail's workspace)")
    return s1, s2
