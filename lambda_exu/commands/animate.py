"""``lambda-exu animate``: the recorded motion of a run as a GIF (or MP4 where ffmpeg exists).

Examples::

    lambda-exu simulate --t-end 1.0 --push 40 -40 --out runs/push
    lambda-exu animate runs/push --out runs/push/motion.gif
    lambda-exu animate runs/push --out still.png --frame -1 --amplify 20
    lambda-exu animate runs/push --viewer        # Exudyn's renderer, on a machine with a display

RESULT_DIR is a directory written by ``SimulationResult.save`` (``timeseries.npz`` + ``meta.json``).
The links are drawn with their elastic deformation from the recorded ODE2 coordinates, the desired
path (``x_desired``) if recorded, the contact force as an arrow while in contact, a time stamp per
frame. The robot is ``meta.json``'s ``"robot"`` if the run stored it, else ``--robot``, else the
default robot (``--robot`` wins over the stored one); the wall is ``meta.json``'s ``"wall"`` or
``--wall-point``/``--wall-normal``. At most ``--max-frames`` frames (evenly subsampled).

``--viewer`` instead opens the run in Exudyn's own renderer (``exudyn.interactive.SolutionViewer`` on
the rebuilt plant; needs a display).
"""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import (
    IMAGE_SUFFIXES,
    add_robot_argument,
    check_output_file,
    check_range,
    emit_json,
    finite_float,
)
from lambda_exu.commands.draw import add_wall_arguments, wall_from_args

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "animate"
HELP = "animate a saved run (links deformed, desired path, contact force) as .gif/.mp4, or one frame as .png"
DESCRIPTION = (
    "Replay a run saved with SimulationResult.save (RESULT_DIR with timeseries.npz and meta.json): the "
    "robot with its links drawn deformed from the recorded coordinates, the path of E, the desired path "
    "if recorded (x_desired), the wall and the contact force arrow while in contact, and a time stamp. "
    "--out FILE.gif (Pillow), FILE.mp4 (needs ffmpeg) or FILE.png (one still frame, see --frame). "
    "Headless (Agg)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("result_dir", metavar="RESULT_DIR", help="directory of a saved run (timeseries.npz, meta.json)")
    p.add_argument("--out", default=None, metavar="FILE.gif",
                   help="output: .gif, .mp4 (where ffmpeg is installed) or .png/.pdf/.svg (one frame)")
    p.add_argument("--viewer", action="store_true",
                   help="replay the run in Exudyn's renderer (SolutionViewer; needs a display) instead of --out")
    p.add_argument("--max-frames", type=int, default=150, help="largest number of frames (default 150)")
    p.add_argument("--fps", type=finite_float, default=None,
                   help="frames per second (default: real time, clipped to [2, 30])")
    p.add_argument("--frame", type=int, default=None,
                   help="the frame of a still image (.png/.pdf/.svg only), 0 .. frames-1 or negative from the end "
                        "(default -1: the last)")
    p.add_argument("--amplify", type=finite_float, default=1.0,
                   help="factor on the drawn elastic deformation (default 1: true scale)")
    p.add_argument("--force-scale", type=finite_float, default=None,
                   help="contact force arrow length in m per N (default: the largest force is 0.1 m long)")
    p.add_argument("--dpi", type=int, default=80, help="dots per inch of the 8-inch-wide frames (default 80)")
    p.add_argument("--title", default=None,
                   help="figure title (default: scenario and controller from meta.json, else the directory name)")
    add_wall_arguments(p)
    add_robot_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from fem_data.errors import ParameterError
    from fem_data.parameters import load_robot
    from lambda_exu.animation import animate_result, load_result, render_frame

    if not 10 <= args.dpi <= 600:
        raise ParameterError("--dpi", args.dpi, "in [10, 600]")
    if args.max_frames < 1:
        raise ParameterError("--max-frames", args.max_frames, "an integer >= 1")
    if (args.out is None) == (not args.viewer):
        raise ParameterError("--out", args.out, "given (FILE.gif/.mp4/.png), or --viewer instead, not both")
    check_range("--fps", args.fps, 0.0, 120.0, "frames per second", lo_open=True)
    check_range("--amplify", args.amplify, 0.0, 1e4)
    check_range("--force-scale", args.force_scale, 0.0, 100.0, "m/N", lo_open=True)
    still = args.out is not None and Path(args.out).suffix.lower() in IMAGE_SUFFIXES
    if args.out is not None:
        check_output_file("--out", args.out, (".gif", ".mp4", *IMAGE_SUFFIXES))
    if args.frame is not None and not still:
        raise ParameterError("--frame", args.frame, "given only with a still image --out FILE.png/.pdf/.svg")
    result = load_result(args.result_dir)
    if still:
        from lambda_exu.animation import frame_indices

        n = len(frame_indices(result.t.size, args.max_frames))
        frame = -1 if args.frame is None else args.frame
        if not -n <= frame < n:
            raise ParameterError("--frame", frame, f"in [-{n}, {n - 1}] (the run's {n} frames at --max-frames "
                                                   f"{args.max_frames})")
    robot = load_robot(args.robot) if args.robot else None
    if args.viewer:  # pragma: no cover (needs a display)
        from lambda_exu.animation import replay_in_exudyn

        replay_in_exudyn(result, robot=robot)
        return 0
    wall = wall_from_args(args)
    out = Path(args.out)
    if out.suffix.lower() in (".png", ".pdf", ".svg"):
        path = render_frame(result, out, frame=frame, robot=robot, wall=wall, dpi=args.dpi,
                            amplify=args.amplify, max_frames=args.max_frames, force_scale=args.force_scale,
                            title=args.title)
        res = {"out": str(path), "frames": 1, "frame": frame}
    else:
        res = animate_result(result, out, robot=robot, wall=wall, max_frames=args.max_frames, fps=args.fps,
                             dpi=args.dpi, amplify=args.amplify, force_scale=args.force_scale, title=args.title)
    if args.json:
        emit_json(res)
    elif res["frames"] == 1:
        print(f"wrote {res['out']} (one frame)")
    else:
        print(f"wrote {res['out']}: {res['frames']} frames at {res['fps']:.3g} fps, "
              f"{res['width']} x {res['height']} px, t = {res['t_start']:g} .. {res['t_end']:g} s")
    return 0
