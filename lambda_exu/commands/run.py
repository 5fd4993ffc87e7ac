"""``lambda-exu run``: one scenario of the paper with one (or both) controllers on the 11-DOF plant."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from lambda_exu.commands._common import add_robot_argument, emit_json, robot_from_args

NAME = "run"
HELP = "run one scenario (line-slow, line-fast, known-surface, unknown-surface) with the rigid or flexible controller"
DESCRIPTION = (
    "Run a scenario of the paper's Section 5 on the 11-DOF plant with the rigid-model or flexible-model "
    "controller (or both) and print its metrics (from ground truth). Line scenarios: Fig. 7 (rms, max, osc, "
    "NRMSE). Contact scenarios: Figs. 8/9, the tool pressing with f_d = 1 N on a wall while sliding 0.20 m at "
    "0.3 m/s (known surface: force and position NRMSE; unknown surface: force and velocity accuracy; both: "
    "contact losses, peak force). With --out, write the time series (timeseries.npz/.csv, meta.json, "
    "metrics.json; one sub-directory per controller when both run) and the figure (PNG and PDF), rigid vs "
    "flexible when both are run."
)

LINE_SCENARIOS = ("line-slow", "line-fast")
CONTACT_SCENARIOS = ("known-surface", "unknown-surface")
SCENARIOS = LINE_SCENARIOS + CONTACT_SCENARIOS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", choices=SCENARIOS, help="the scenario")
    p.add_argument("--controller", choices=("rigid", "flexible", "both"), default="flexible",
                   help="the controller's model (default: flexible; both: rigid and flexible, one figure)")
    p.add_argument("--gains", choices=("default", "lqr"), default="default",
                   help="position-controller gains (line scenarios)")
    p.add_argument("--duration", type=float, default=None, help="line scenarios: override the motion time in s")
    c = p.add_argument_group("contact scenarios")
    c.add_argument("--force-law", choices=("paper", "jung"), default="paper",
                   help="force law of the impedance part: the paper's eqs. (15)/(17) or the Jung-Hsia-Bonitz "
                        "(2004) adaptive impedance baseline (default: paper)")
    c.add_argument("--wall-stiffness", type=float, default=None, help="wall penalty stiffness in N/m (default 1e5)")
    c.add_argument("--tilt", type=float, default=None, help="wall tilt in degrees (default 0)")
    c.add_argument("--tool-stiffness", type=float, default=None, help="tool spring k in N/m (default 100)")
    c.add_argument("--speed", type=float, default=None, help="sliding speed v_d in m/s (default 0.3)")
    c.add_argument("--force", type=float, default=None, help="desired force f_d in N (default 1.0)")
    c.add_argument("--force-noise", type=float, default=None, help="force-sensor noise (std) in N (default 0)")
    p.add_argument("--step", type=float, default=None, help="plant integrator step in s (default 1e-3)")
    p.add_argument("--out", default=None, help="directory for the time series and the figure")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (both controllers: an object with 'runs', one entry each)")
    add_robot_argument(p)


def _line(args: argparse.Namespace, robot, kind: str, popts):
    from dataclasses import replace

    from studies.line import LINE_SCENARIOS as SC
    from studies.line import run_line

    scenario = SC[args.scenario]
    if args.duration is not None:
        scenario = replace(scenario, duration=args.duration)
    copts = {"gains": "lqr"} if args.gains == "lqr" else {}
    return run_line(scenario, kind, robot, copts, popts)


def _contact(args: argparse.Namespace, robot, kind: str, popts):
    from dataclasses import replace

    from studies.contact import CONTACT_SCENARIOS as SC
    from studies.contact import run_contact

    changes: dict[str, Any] = {"force_law": args.force_law}
    for arg, key in (("wall_stiffness", "wall_stiffness"), ("tilt", "tilt_deg"), ("tool_stiffness", "tool_stiffness"),
                     ("speed", "speed"), ("force", "f_d")):
        v = getattr(args, arg)
        if v is not None:
            changes[key] = float(v)
    scenario = replace(SC[args.scenario], **changes)
    if args.force_noise is not None:
        robot = robot.replace(sensors={"force_noise": float(args.force_noise)})
    return run_contact(scenario, kind, robot, None, popts)


def _summary(outcome) -> dict[str, Any]:
    out = {"scenario": outcome.scenario, "controller": outcome.controller, **outcome.metrics,
           "status": outcome.info["status"], "error": outcome.info["error"], "wall_s": outcome.info["wall_s"],
           "sim_s": outcome.info["sim_s"], "controller_s": outcome.info["controller_s"]}
    for key in ("force_law", "tilt_deg", "wall_stiffness", "tool_stiffness"):
        if key in outcome.info:
            out[key] = outcome.info[key]
    return out


def _text(out: dict[str, Any]) -> str:
    head = f"{out['scenario']} / {out['controller']}: {out['status']}; "
    tail = f"; {out['sim_s']:g} s simulated in {out['wall_s']:.2f} s"
    if out["scenario"] in LINE_SCENARIOS:
        body = (f"rms {out['rms_m'] * 1e3:.3f} mm, max {out['max_m'] * 1e3:.3f} mm, osc {out['osc_m'] * 1e3:.3f} mm, "
                f"NRMSE {out['nrmse'] * 100:.3f} %")
    elif out["scenario"] == "known-surface":
        body = (f"law {out['force_law']}: force NRMSE {out['force_nrmse'] * 100:.2f} %, position NRMSE "
                f"{out['position_nrmse'] * 100:.2f} %, contact losses {out['contact_losses']}, peak force "
                f"{out['peak_force_n']:.3f} N")
    else:
        body = (f"law {out['force_law']}: force accuracy {out['force_accuracy'] * 100:.2f} %, velocity accuracy "
                f"{out['velocity_accuracy'] * 100:.2f} %, contact losses {out['contact_losses']}, peak force "
                f"{out['peak_force_n']:.3f} N")
    return head + body + tail


def run(args: argparse.Namespace) -> int:
    from lambda_exu.plant import PlantOptions

    robot = robot_from_args(args)
    popts = PlantOptions(step_size=args.step) if args.step else None
    kinds = ("rigid", "flexible") if args.controller == "both" else (args.controller,)
    contact = args.scenario in CONTACT_SCENARIOS
    outcomes = [(_contact if contact else _line)(args, robot, kind, popts) for kind in kinds]
    summaries = [_summary(oc) for oc in outcomes]
    if args.out:
        d = Path(args.out)
        for oc, out in zip(outcomes, summaries, strict=True):
            sub = d / oc.controller if len(outcomes) > 1 else d
            oc.result.meta["robot"] = robot.to_dict()
            oc.result.save(sub)
            (sub / "metrics.json").write_text(json.dumps(out, indent=2, default=float))
            out["out"] = str(sub)
        if contact:
            from studies.contact import plot_contact as plot
        else:
            from studies.line import plot_lines as plot
        tag = "_".join(oc.controller for oc in outcomes)
        fig = plot(outcomes, title=f"{args.scenario}, {' vs '.join(kinds)} controller")
        d.mkdir(parents=True, exist_ok=True)
        fig.savefig(d / f"{args.scenario}_{tag}.png", dpi=130)
        fig.savefig(d / f"{args.scenario}_{tag}.pdf")
    if args.json:
        emit_json(summaries[0] if len(summaries) == 1 else {"scenario": args.scenario, "runs": summaries})
    else:
        for out in summaries:
            print(_text(out))
            if out["error"]:
                print(out["error"])
    return 0 if all(out["status"] == "ok" for out in summaries) else 1
