"""A controller of one's own: a joint-space PD on the rigid inverse kinematics, in one file.

Nothing else needs an edit; name the factory ``make`` by its file:

    lambda-exu run line-fast --controller examples/custom_controller.py:make --set controller.kp=800
    # or in a study TOML:  controller = "examples/custom_controller.py:make"  ([base.controller_options] kp, kd)

Run as a script, it compares itself with the paper's rigid and flexible controllers on line-fast (through the
study runner) and writes a table and a figure: ``python examples/custom_controller.py [--quick] [--out DIR]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lambda_exu.kinematics import carriages_for_tip

# N/m and N s/m per carriage. Soft on purpose: stiffer joints excite the long link more and E tracks worse
# (line-fast, NRMSE with kp = 300 / 500 / 1000 / 2000: 0.24 / 0.25 / 0.27 / 0.29; the rigid model's 0.28)
DEFAULTS = {"kp": 500.0, "kd": 150.0}


class JointPD:
    """u = kp (s_d - s) + kd (ṡ_d - ṡ) with s_d = IK(x_d(t)), ṡ_d by a difference of IK; encoders only."""

    def __init__(self, robot, trajectory, sample_time: float, kp: float, kd: float):
        self.robot, self.trajectory, self.sample_time, self.kp, self.kd = robot, trajectory, sample_time, kp, kd

    def s_desired(self, t: float) -> np.ndarray:
        return np.array(carriages_for_tip(self.robot, self.trajectory.sample(t)[0]))

    def __call__(self, reading) -> np.ndarray:
        s_d = self.s_desired(reading.t)
        s_d_dot = (self.s_desired(reading.t + 1e-4) - s_d) / 1e-4
        return self.kp * (s_d - reading.s) + self.kd * (s_d_dot - reading.s_dot)


def make(robot, task, sample_time, options):
    """Factory (see the README, 'Your own controller'): line tasks only; options ``kp``, ``kd``."""
    task.require("line", controller="the joint PD")
    gains = {k: float(options.get(k, v)) for k, v in DEFAULTS.items()}
    return JointPD(robot, task.trajectory, sample_time, **gains)


def main(argv=None) -> int:
    from studies.config import ScenarioConfig, StudyConfig
    from studies.line import plot_lines
    from studies.report import outcomes_for, save_figure
    from studies.runner import DEFAULT_RUN_FUNCTION, run_study

    p = argparse.ArgumentParser(description="joint PD vs the rigid and flexible controllers on line-fast")
    p.add_argument("--quick", action="store_true", help="a short hold (0.3 s instead of 1.0 s)")
    p.add_argument("--out", default=str(Path(__file__).parent / "out"), help="output directory")
    args = p.parse_args(argv)
    ours = f"{Path(__file__).resolve()}:make"
    base = ScenarioConfig("line-fast", scenario_options={"hold": 0.3} if args.quick else {})
    study = StudyConfig("custom-controller", base, grid={"controller": [ours, "rigid", "flexible"]})
    table = run_study(study, DEFAULT_RUN_FUNCTION, args.out, backend="serial", progress=False)
    table["name"] = ["joint PD (this file)" if c == ours else c for c in table["controller"]]
    cols = ["name", "status", "nrmse", "max_m", "osc_m", "peak_drive_force_n"]
    print(table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    outcomes = outcomes_for(args.out, table, "line-fast", controllers=[ours, "rigid", "flexible"])
    for oc in outcomes:
        oc.controller = "joint PD" if oc.controller == ours else oc.controller
    files = save_figure(plot_lines(outcomes, title="line-fast: joint PD vs rigid vs flexible"),
                        Path(args.out) / "custom_controller")
    print(f"figure: {files[0]}")
    return 0 if (table["status"] == "ok").all() else 1


if __name__ == "__main__":
    raise SystemExit(main())
