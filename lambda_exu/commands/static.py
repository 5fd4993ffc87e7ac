"""``lambda-exu static``: linear static displacement of E under a force at E."""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import (
    add_pose_arguments,
    add_robot_argument,
    check_range,
    emit_json,
    finite_float,
    pose_from_args,
    robot_from_args,
)

NAME = "static"
#: largest force component in N (the linear static solution of links that weigh grams)
MAX_FORCE = 1e4
HELP = ("static displacement of the end-effector under a force at E (locked sliders): linear on the FFRF plant, "
        "the nonlinear equilibrium with --plant nonlinear (the linear one as dE_linear)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_pose_arguments(p)
    p.add_argument("--lock-sliders", action="store_true", help="fix both carriages (required: else a mechanism)")
    p.add_argument("--force", type=finite_float, nargs=2, metavar=("FX", "FY"), required=True,
                   help=f"force at E in N (each |F| <= {MAX_FORCE:g} N)")
    p.add_argument("--plant", choices=("ffrf", "nonlinear"), default="ffrf",
                   help="plant formulation: ffrf (reduced FFRF links, default) or nonlinear "
                        "(geometrically exact beams)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_robot_argument(p)


def run(args: argparse.Namespace) -> int:
    from lambda_exu.plant import LambdaPlant, PlantOptions

    for name, value in zip(("--force FX", "--force FY"), args.force, strict=True):
        check_range(name, value, -MAX_FORCE, MAX_FORCE, "N")
    robot = robot_from_args(args)
    s0 = pose_from_args(args, robot)
    plant = LambdaPlant(robot, s0=s0, options=PlantOptions(lock_sliders=args.lock_sliders, formulation=args.plant))
    res = plant.static_tip_displacement(tuple(args.force))
    out = {"s1": s0[0], "s2": s0[1], "plant": args.plant, "force": list(args.force), "E": res["E"], "dE": res["dE"],
           "gauge_strain": res["strain"]}
    if args.plant == "nonlinear":  # the nonlinear equilibrium; the linear one kept beside it
        nl = plant.static_response(tuple(args.force))
        out.update({"dE": nl["dE"], "gauge_strain": nl["strain"], "dE_linear": res["dE"],
                    "gauge_strain_linear": res["strain"]})
        res = {**res, "dE": nl["dE"]}
    if args.json:
        emit_json(out)
    else:
        print(f"E = [{res['E'][0]:.6f}, {res['E'][1]:.6f}] m; dE = [{res['dE'][0]:.6e}, {res['dE'][1]:.6e}] m "
              f"under F = {list(args.force)} N")
    return 0
