"""Cost of one controller sample (model evaluation + control law), measured on the machine it runs on.

Provides :func:`time_control_step`. Run ``python -m control.timing`` to print µs per call of
:meth:`ControllerModel.evaluate` and of a :class:`~control.position.PositionController` sample for both models.
Each figure is the best mean of ``batches`` batches (the minimum filters out other processes' load; the mean of
a batch averages timer noise). Recorded costs and the float fast paths: docs/decisions/009-float-fast-paths-and-cost.md.
"""

from __future__ import annotations

import json
import time

import numpy as np

from control.models import controller_model
from control.position import PositionController
from control.trajectory import line_trajectory
from fem_data.parameters import RobotParameters, default_robot
from lambda_exu.kinematics import rigid_pose
from lambda_exu.sensors import SensorReading

__all__ = ["time_control_step"]


def _best_mean(fn, calls: int, batches: int) -> float:
    best = float("inf")
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def time_control_step(robot: RobotParameters | None = None, kind: str = "flexible", calls: int = 200,
                      batches: int = 30) -> dict[str, float]:
    """Time the controller's per-sample work.

    Parameters
    ----------
    robot : RobotParameters, optional
        Default :func:`~fem_data.parameters.default_robot`.
    kind : {"rigid", "flexible"}
        Which model.
    calls, batches : int
        Calls per batch and number of batches.

    Returns
    -------
    dict
        ``evaluate_us`` (eqs. 1-9 at one state), ``controller_us`` (estimation + trajectory + evaluation +
        control law, one :class:`PositionController` call), in µs.
    """
    robot = robot or default_robot()
    model = controller_model(robot, kind)
    E0 = rigid_pose(robot, *robot.s_nominal).E
    traj = line_trajectory(robot, E0, E0 + [0.2, 0.0], 0.4)
    ctrl = PositionController(model, traj)
    g = model.inertia.mode.gauge_strain
    q_i = model.initial_state(robot.s_nominal)
    q_i_dot = np.full(model.n_i, 0.05)
    readings = [SensorReading(t=0.1 + 1e-3 * k, s=np.array(robot.s_nominal) + [1e-5 * k, 0.0],
                              s_dot=np.array([0.1, 0.05]), strain=g * 1e-3, force=0.0) for k in range(calls)]
    it = iter(())

    def step() -> None:
        nonlocal it
        try:
            r = next(it)
        except StopIteration:
            it = iter(readings)
            r = next(it)
        ctrl(r)

    step()
    return {"evaluate_us": _best_mean(lambda: model.evaluate(q_i, q_i_dot), calls, batches),
            "controller_us": _best_mean(step, calls, batches)}


if __name__ == "__main__":  # pragma: no cover
    print(json.dumps({kind: time_control_step(kind=kind) for kind in ("rigid", "flexible")}))
