"""``lambda-exu plant-eig``: eigenfrequencies of the assembled plant at a configuration."""

from __future__ import annotations

import argparse

from lambda_exu.commands._common import (
    IMAGE_SUFFIXES,
    add_pose_arguments,
    add_robot_argument,
    check_output_file,
    emit_json,
    pose_from_args,
    robot_from_args,
)

NAME = "plant-eig"
HELP = "eigenfrequencies of the 11-DOF plant linearized at (s1, s2)"
DESCRIPTION = (
    "Linearize the Exudyn plant at the rigid configuration (s1, s2) and print its undamped "
    "eigenfrequencies. With free sliders the two mechanism modes (0 Hz) are left out and counted."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_pose_arguments(p)
    p.add_argument("--lock-sliders", action="store_true", help="fix both carriages to the rail")
    p.add_argument("--n", type=int, default=None, help="print only the first N frequencies")
    p.add_argument("--plant", choices=("ffrf", "nonlinear"), default="ffrf",
                   help="plant formulation: ffrf (reduced FFRF links, default) or nonlinear "
                        "(geometrically exact beams)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="also draw the first N modes (default 4): deformed over undeformed, amplified")
    add_robot_argument(p)


def run(args: argparse.Namespace) -> int:
    from fem_data.errors import ParameterError
    from lambda_exu.plant import LambdaPlant, PlantOptions

    if args.n is not None and not 1 <= args.n <= 200:
        raise ParameterError("--n", args.n, "an integer in [1, 200] (at most the plant's DOF are printed)")
    if args.plot:
        check_output_file("--plot", args.plot, IMAGE_SUFFIXES)
    robot = robot_from_args(args)
    s0 = pose_from_args(args, robot)
    plant = LambdaPlant(robot, s0=s0, options=PlantOptions(lock_sliders=args.lock_sliders, formulation=args.plant))
    dof = plant.degrees_of_freedom()
    eig = plant.eigenfrequencies()
    if args.n is not None and args.n > len(eig["frequencies_hz"]):
        raise ParameterError("--n", args.n, f"<= {len(eig['frequencies_hz'])} (the plant's eigenfrequencies here)")
    f = eig["frequencies_hz"][: args.n] if args.n else eig["frequencies_hz"]
    out = {"s1": s0[0], "s2": s0[1], "plant": args.plant, "lock_sliders": args.lock_sliders, "dof": dof["dof"],
           "redundant_constraints": dof["redundant_constraints"], "elastic_dof": plant.elastic_dof,
           "mechanism_modes": eig["mechanism_modes"], "frequencies_hz": f}
    if args.plot:
        from lambda_exu.drawing import plot_plant_modes, save_figure

        out["plot"] = str(save_figure(plot_plant_modes(plant, n_modes=args.n or 4), args.plot))
    if args.json:
        emit_json(out)
    else:
        print(f"plant at s = ({s0[0]:g}, {s0[1]:g}) m, sliders {'locked' if args.lock_sliders else 'free'}: "
              f"{dof['dof']} DOF, {dof['redundant_constraints']} redundant constraints, "
              f"{eig['mechanism_modes']} mechanism modes")
        for i, fi in enumerate(f, 1):
            print(f"  mode {i:2d}: {fi:12.4f} Hz")
        if args.plot:
            print(f"wrote {out['plot']}")
    return 0
