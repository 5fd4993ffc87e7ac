"""``lambda-exu simulate``: a free or PD-held run of the plant, written to disk."""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import (
    add_pose_arguments,
    add_robot_argument,
    check_output_dir,
    check_range,
    emit_json,
    finite_float,
    pose_from_args,
    robot_from_args,
)

NAME = "simulate"
HELP = "simulate the plant (free, or carriages PD-held) and write its time series"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_pose_arguments(p)
    p.add_argument("--t-end", type=finite_float, required=True, help="simulated time in s, (0, 3600]")
    p.add_argument("--hold", choices=("free", "pd"), default="pd",
                   help="free: zero drive forces; pd: carriages held at the start by a joint PD (default)")
    p.add_argument("--push", type=finite_float, nargs=2, default=None, metavar=("F1", "F2"),
                   help="extra constant drive forces in N during the first 0.1 s (excites the links)")
    p.add_argument("--step", type=finite_float, default=None,
                   help="integrator step in s, (0, 0.1] (default: the plant's, 1e-3 ffrf, 5e-4 nonlinear)")
    p.add_argument("--out", default=None, help="directory for timeseries.npz/.csv and meta.json")
    p.add_argument("--plant", choices=("ffrf", "nonlinear"), default="ffrf",
                   help="plant formulation: ffrf (reduced FFRF links, default) or nonlinear "
                        "(geometrically exact beams)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_robot_argument(p)


class _PushThenHold:
    def __init__(self, base, push, until=0.1):
        import numpy as np

        self.base, self.push, self.until = base, np.asarray(push, dtype=float), until
        self.sample_time = base.sample_time if base is not None else 1e-3

    def __call__(self, reading):
        import numpy as np

        u = self.base(reading) if self.base is not None else np.zeros(2)
        return u + (self.push if reading.t < self.until else 0.0)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from lambda_exu.plant import LambdaPlant, PDController, PlantOptions

    check_range("--t-end", args.t_end, 0.0, 3600.0, "s", lo_open=True)
    if args.step is not None:
        check_range("--step", args.step, 0.0, 0.1, "s", lo_open=True)
    for value in args.push or ():
        check_range("--push", value, -1e3, 1e3, "N")
    if args.out:
        check_output_dir("--out", args.out)
    robot = robot_from_args(args)
    s0 = pose_from_args(args, robot)
    plant = LambdaPlant(robot, s0=s0, options=PlantOptions(step_size=args.step, formulation=args.plant))
    ctrl = PDController(s0, sample_time=robot.sample_time) if args.hold == "pd" else None
    if args.push is not None:
        ctrl = _PushThenHold(ctrl, args.push)
    res = plant.simulate(ctrl, args.t_end, raise_on_failure=False)
    if args.out:
        res.save(args.out)
    E = res["E"]
    out = {"status": res.meta["status"], "error": res.meta["error"], "wall_s": res.meta["wall_s"],
           "sim_s": res.meta["sim_s"], "samples": int(res.t.size), "E_final": E[-1].tolist() if len(E) else None,
           "max_loop_residual_m": float(np.nanmax(res["loop_residual"])) if len(E) else None, "out": args.out}
    if args.json:
        emit_json(out)
    else:
        print(f"{out['status']}: {out['sim_s']:g} s simulated in {out['wall_s']:.3f} s wall"
              + (f", written to {args.out}" if args.out else ""))
        if out["error"]:
            print(out["error"])
    return 0 if res.ok else 1
