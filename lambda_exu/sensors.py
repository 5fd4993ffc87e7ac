"""What a controller is given: the robot's sensors, and nothing else.

The plant's pre-step hook builds one :class:`SensorReading` per controller sample
and passes it to the controller; ground truth (end-effector position, elastic
coordinates, contact point) is recorded separately for evaluation and never
reaches a controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["SensorReading", "Controller"]


@dataclass(frozen=True)
class SensorReading:
    """One sample of the robot's sensors.

    Attributes
    ----------
    t : float
        Sample time in s.
    s : ndarray, shape (2,)
        Carriage positions [s1, s2] from the encoders in m.
    s_dot : ndarray, shape (2,)
        Carriage velocities in m/s.
    strain : ndarray, shape (n_gauges,)
        Bending strain (-) of the long link's strain-gauge bridges, ordered as
        ``robot.sensors.gauge_positions``; ``strain = (t/2) * v''(x_g)`` with ``t`` the
        strip thickness and ``v`` the in-plane deflection (positive curvature toward +y
        of the link frame).
    force : float
        Tool force sensor in N: the tool spring's compression force (>= 0; 0 when apart).
    """

    t: float
    s: np.ndarray
    s_dot: np.ndarray
    strain: np.ndarray
    force: float


@runtime_checkable
class Controller(Protocol):
    """A sampled controller the plant calls from its pre-step hook.

    Attributes
    ----------
    sample_time : float
        Sample period in s; the plant holds the returned input for this long (zero-order hold).
    """

    sample_time: float

    def __call__(self, reading: SensorReading) -> np.ndarray:
        """Return the drive forces ``u = [F1, F2]`` in N (the plant saturates them)."""
        ...
