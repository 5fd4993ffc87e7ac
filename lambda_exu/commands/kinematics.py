"""``lambda-exu kinematics``: rigid-link forward (or inverse) kinematics of one pose."""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import add_robot_argument, emit_json, finite_float, robot_from_args

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "kinematics"
HELP = "rigid-link kinematics: joints A, B, C, tip E and link angles for carriage positions s1, s2"
DESCRIPTION = (
    "Forward kinematics of the rigid lambda-mechanism on the assembly branch (s1 < s2, joint C above the "
    "rail): prints A, B, C, E in m and the link angles alpha1 (long link A->E) and alpha2 (short link B->C) "
    "in rad against +x. With --tip X Y it solves the inverse kinematics (working mode alpha1 in (0, pi/2), "
    "s2 > C_x) first. An unreachable pose exits with code 2 and names the limit."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--s1", type=finite_float, metavar="S1", help="carriage 1 position in m (with --s2)")
    g.add_argument("--tip", type=finite_float, nargs=2, metavar=("X", "Y"),
                   help="tip position E in m (inverse kinematics)")
    p.add_argument("--s2", type=finite_float, metavar="S2", help="carriage 2 position in m (with --s1, not --tip)")
    add_robot_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace) -> int:
    from fem_data.errors import ParameterError
    from lambda_exu.kinematics import carriages_for_tip, rigid_pose

    if args.tip is not None and args.s2 is not None:
        raise ParameterError("--s2", args.s2, "absent when --tip is given (the inverse kinematics solves s1 and s2)")
    robot = robot_from_args(args)
    if args.tip is not None:
        s1, s2 = carriages_for_tip(robot, args.tip)
    else:
        if args.s2 is None:
            raise ParameterError("--s2", None, "given together with --s1 (carriage 2 position in m)")
        s1, s2 = args.s1, args.s2
    pose = rigid_pose(robot, s1, s2)
    out = pose.to_dict()
    if args.json:
        emit_json(out)
    else:
        for key in ("s1", "s2"):
            print(f"{key:7s} = {out[key]: .6f} m")
        for key in ("A", "B", "C", "E"):
            x, y = out[key]
            print(f"{key:7s} = [{x: .6f}, {y: .6f}] m")
        for key in ("alpha1", "alpha2"):
            print(f"{key:7s} = {out[key]: .6f} rad")
    return 0
