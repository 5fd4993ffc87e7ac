"""``lambda-exu draw``: the robot in a configuration, to scale, labelled like the paper's Figs. 2 and 6.

Examples::

    lambda-exu draw --out robot.png
    lambda-exu draw --s1 0.35 --s2 0.62 --wall-point 0.9 0.5 --wall-normal -1 -0.3 --out contact.png

Draws the rail, both carriages, the long link A→E and the short link B→C (rigid, from the loop
closure), the joints A, B, C, the end-effector at E with the contact tool along the tip direction,
the wall if given, and labels s1, s2 (from the rail origin), α1, α2 (against +x), β = π/2 − α1 (eq. 12,
between the global y direction and the tool axis) and the tool axis.
"""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import (
    IMAGE_SUFFIXES,
    add_pose_arguments,
    add_robot_argument,
    check_output_file,
    emit_json,
    finite_float,
    pose_from_args,
    robot_from_args,
)

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "add_wall_arguments", "wall_from_args"]

NAME = "draw"
HELP = "draw the robot at (s1, s2) to scale with the paper's quantities labelled (PNG/PDF/SVG)"
DESCRIPTION = (
    "Draw the lambda-robot at carriage positions (s1, s2) to scale: rail, carriages, long and short link, "
    "joints A, B, C, end-effector and tool, and the wall if given; labelled with s1, s2, alpha1, alpha2, "
    "beta = pi/2 - alpha1 (eq. 12) and the tool axis, like the paper's Figs. 2 and 6. Headless (Agg); the "
    "image has --width x --height inches at --dpi."
)


def add_wall_arguments(p: argparse.ArgumentParser) -> None:
    """``--wall-point X Y`` and ``--wall-normal NX NY`` (m, outward normal toward the robot)."""
    p.add_argument("--wall-point", type=finite_float, nargs=2, default=None, metavar=("X", "Y"),
                   help="a point on the wall surface in m (draws the wall)")
    p.add_argument("--wall-normal", type=finite_float, nargs=2, default=None, metavar=("NX", "NY"),
                   help="the wall's outward normal (toward the robot; default 0 -1 with --wall-point)")


def wall_from_args(args: argparse.Namespace):
    """The :class:`~fem_data.parameters.Wall` of ``--wall-point``/``--wall-normal``, or None."""
    from fem_data.errors import ParameterError
    from fem_data.parameters import Wall

    if args.wall_point is None:
        if args.wall_normal is not None:
            raise ParameterError("--wall-normal", args.wall_normal, "given together with --wall-point X Y")
        return None
    normal = (0.0, -1.0) if args.wall_normal is None else tuple(args.wall_normal)
    return Wall(point=tuple(args.wall_point), normal=normal)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_pose_arguments(p)
    p.add_argument("--out", required=True, metavar="FILE.png", help="output image (.png, .pdf or .svg)")
    add_wall_arguments(p)
    p.add_argument("--width", type=finite_float, default=10.0, help="figure width in inches (default 10)")
    p.add_argument("--height", type=finite_float, default=6.5, help="figure height in inches (default 6.5)")
    p.add_argument("--dpi", type=int, default=120, help="dots per inch (default 120)")
    add_robot_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (file, pixel size, pose)")


def run(args: argparse.Namespace) -> int:
    import math

    from fem_data.errors import ParameterError
    from lambda_exu.drawing import draw_configuration, save_figure
    from lambda_exu.kinematics import rigid_pose

    check_output_file("--out", args.out, IMAGE_SUFFIXES)
    robot = robot_from_args(args)
    s1, s2 = pose_from_args(args, robot)
    for name, v in (("--width", args.width), ("--height", args.height)):
        if not (math.isfinite(v) and 0.5 <= v <= 50):
            raise ParameterError(name, v, "in [0.5, 50] inches")
    if not 10 <= args.dpi <= 1200:
        raise ParameterError("--dpi", args.dpi, "in [10, 1200]")
    wall = wall_from_args(args)
    pose = rigid_pose(robot, s1, s2)
    fig = draw_configuration(robot, s1, s2, wall=wall, figsize=(args.width, args.height), dpi=args.dpi)
    out = save_figure(fig, args.out)
    w, h = (int(round(v * args.dpi)) for v in (args.width, args.height))
    res = {"out": str(out), "width_px": w, "height_px": h, "s1": s1, "s2": s2,
           "alpha1": pose.alpha1, "alpha2": pose.alpha2, "beta": 0.5 * math.pi - pose.alpha1,
           "E": pose.E.tolist(), "wall": None if wall is None else {"point": wall.point, "normal": wall.normal}}
    if args.json:
        emit_json(res)
    else:
        print(f"wrote {out} ({w} x {h} px): s = ({s1:g}, {s2:g}) m, alpha1 = {math.degrees(pose.alpha1):.2f} deg, "
              f"alpha2 = {math.degrees(pose.alpha2):.2f} deg, beta = {math.degrees(res['beta']):.2f} deg")
    return 0
