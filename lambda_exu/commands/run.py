"""``lambda-exu run``: one scenario of the paper with one controller on the 11-DOF plant."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lambda_exu.commands._common import add_robot_argument, emit_json, robot_from_args

NAME = "run"
HELP = "run one scenario (line-slow, line-fast, ...) with the rigid or flexible controller"
DESCRIPTION = (
    "Run a scenario of the paper's Section 5 on the 11-DOF plant with the rigid-model or flexible-model "
    "controller and print its metrics (from ground truth). With --out, write the time series "
    "(timeseries.npz/.csv, meta.json, metrics.json) and the figure (PNG and PDF)."
)

SCENARIOS = ("line-slow", "line-fast")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", choices=SCENARIOS, help="the scenario")
    p.add_argument("--controller", choices=("rigid", "flexible"), default="flexible",
                   help="the controller's model (default: flexible)")
    p.add_argument("--gains", choices=("default", "lqr"), default="default", help="position-controller gains")
    p.add_argument("--duration", type=float, default=None, help="override the motion time in s")
    p.add_argument("--step", type=float, default=None, help="plant integrator step in s (default 1e-3)")
    p.add_argument("--out", default=None, help="directory for the time series and the figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_robot_argument(p)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from lambda_exu.plant import PlantOptions
    from studies.line import LINE_SCENARIOS, plot_lines, run_line

    robot = robot_from_args(args)
    scenario = LINE_SCENARIOS[args.scenario]
    if args.duration is not None:
        scenario = replace(scenario, duration=args.duration)
    copts = {"gains": "lqr"} if args.gains == "lqr" else {}
    popts = PlantOptions(step_size=args.step) if args.step else None
    outcome = run_line(scenario, args.controller, robot, copts, popts)
    out = {"scenario": outcome.scenario, "controller": outcome.controller, **outcome.metrics,
           "status": outcome.info["status"], "error": outcome.info["error"], "wall_s": outcome.info["wall_s"],
           "sim_s": outcome.info["sim_s"], "controller_s": outcome.info["controller_s"]}
    if args.out:
        d = Path(args.out)
        outcome.result.meta["robot"] = robot.to_dict()
        outcome.result.save(d)
        (d / "metrics.json").write_text(json.dumps({k: v for k, v in out.items()}, indent=2, default=float))
        fig = plot_lines([outcome], title=f"{outcome.scenario}, {outcome.controller} controller")
        fig.savefig(d / f"{outcome.scenario}_{outcome.controller}.png", dpi=130)
        fig.savefig(d / f"{outcome.scenario}_{outcome.controller}.pdf")
        out["out"] = str(d)
    if args.json:
        emit_json(out)
    else:
        print(f"{out['scenario']} / {out['controller']}: {out['status']}; rms {out['rms_m'] * 1e3:.3f} mm, "
              f"max {out['max_m'] * 1e3:.3f} mm, osc {out['osc_m'] * 1e3:.3f} mm, NRMSE {out['nrmse'] * 100:.3f} %; "
              f"{out['sim_s']:g} s simulated in {out['wall_s']:.2f} s")
        if out["error"]:
            print(out["error"])
    return 0 if out["status"] == "ok" else 1
