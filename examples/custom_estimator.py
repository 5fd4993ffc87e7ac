"""A custom estimator swapped into the flexible controller, compared with the default on line-fast.

    python examples/custom_estimator.py [--out DIR]

The estimator socket (:class:`control.Estimator`) takes ``update(reading, q_i_ddot) -> EstimatedState`` and
``reset()``. This one needs no model: ``q_e`` by the gauges' least squares, ``q̇_e`` by a backward difference
low-passed at ``cutoff_hz``. The flexible controller's default, a Kalman filter (:mod:`control.kalman`),
predicts with the model's acceleration (``q_i_ddot``) and so has no lag for what the model knows.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from control import EstimatedState, PositionController, controller_model, line_trajectory  # noqa: E402
from control.estimation import modal_coordinate  # noqa: E402
from lambda_exu import LambdaPlant, load_robot  # noqa: E402
from lambda_exu.kinematics import carriages_for_tip, rigid_pose  # noqa: E402
from studies.metrics import position_metrics  # noqa: E402


class LowPassDifferenceEstimator:
    """``q̇_e`` as a low-passed backward difference of the least-squares ``q_e`` (no model)."""

    def __init__(self, gauge_strain, sample_time: float, cutoff_hz: float = 30.0):
        self.g, self.dt = np.asarray(gauge_strain, dtype=float), float(sample_time)
        self.a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * self.dt)
        self.reset()

    def reset(self) -> None:
        self.q_prev, self.rate = None, 0.0

    def update(self, reading, q_i_ddot=None) -> EstimatedState:
        q_e = modal_coordinate(reading.strain, self.g)
        if self.q_prev is not None:
            self.rate += self.a * ((q_e - self.q_prev) / self.dt - self.rate)
        self.q_prev = q_e
        s, s_dot = np.asarray(reading.s, dtype=float), np.asarray(reading.s_dot, dtype=float)
        return EstimatedState(reading.t, np.r_[s, q_e], np.r_[s_dot, self.rate], q_e)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="examples/out", help="output directory")
    args = p.parse_args(argv)
    robot = load_robot()
    E0 = rigid_pose(robot, *robot.s_nominal).E
    end = E0 + 0.2 * np.array([math.cos(-math.pi / 4), math.sin(-math.pi / 4)])
    traj = line_trajectory(robot, E0, end, 0.4, t_start=0.1)  # line-fast: rest, 0.20 m in 0.4 s, 1 s hold
    model = controller_model(robot, "flexible")
    estimators = {"default (Kalman filter)": None,
                  "low-passed difference": LowPassDifferenceEstimator(model.inertia.mode.gauge_strain, 1e-3)}
    rows, fig = {}, plt.figure(figsize=(6, 3.2))
    for name, estimator in estimators.items():
        ctrl = PositionController(model, traj, estimator=estimator)
        res = LambdaPlant(robot, s0=carriages_for_tip(robot, E0)).simulate(ctrl, 1.5)
        x_d = np.array([traj.sample(t)[0] for t in res.t])
        rows[name] = position_metrics(res.t, res["E"], x_d, 0.5, 0.2)
        plt.plot(res.t, 1e3 * np.linalg.norm(res["E"] - x_d, axis=1), label=name)
    print(f"{'estimator':32s} {'NRMSE %':>8s} {'max mm':>8s} {'osc mm':>8s}")
    for name, m in rows.items():
        print(f"{name:32s} {100 * m['nrmse']:8.3f} {1e3 * m['max']:8.3f} {1e3 * m['osc']:8.3f}")
    plt.gca().set(xlabel="t (s)", ylabel="|E - x_d| (mm)", title="line-fast, flexible controller")
    plt.legend()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(Path(args.out) / "custom_estimator.png", dpi=120)
    return rows


if __name__ == "__main__":
    main()
