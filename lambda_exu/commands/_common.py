"""Helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import tomllib
from typing import Any

from fem_data.parameters import RobotParameters, load_robot
from lambda_exu.result import jsonable


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    """``--robot FILE.toml``: override the default robot parameters."""
    parser.add_argument("--robot", metavar="FILE.toml", default=None,
                        help="TOML file overriding the default robot parameters (see fem_data/default_robot.toml)")


def robot_from_args(args: argparse.Namespace) -> RobotParameters:
    return load_robot(getattr(args, "robot", None))


def robot_overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--robot FILE.toml`` overrides as a nested dict (``{}`` without ``--robot``), validated like
    :func:`robot_from_args`: what a :class:`studies.config.ScenarioConfig` takes as ``robot``."""
    path = getattr(args, "robot", None)
    if path is None:
        return {}
    load_robot(path)  # the file's errors, named as for every other command
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def emit_json(obj: dict[str, Any]) -> None:
    """Print one JSON object on stdout (numpy values converted, non-finite floats as null)."""
    print(json.dumps(jsonable(obj)))


def add_pose_arguments(parser: argparse.ArgumentParser) -> None:
    """``--s1``, ``--s2``: carriage positions in m (default: the robot's nominal pose)."""
    parser.add_argument("--s1", type=float, default=None, help="carriage 1 position in m (default: nominal)")
    parser.add_argument("--s2", type=float, default=None, help="carriage 2 position in m (default: nominal)")


def pose_from_args(args: argparse.Namespace, robot: RobotParameters) -> tuple[float, float]:
    """(s1, s2) from ``--s1``/``--s2``, defaulting to ``robot.s_nominal``."""
    s1 = robot.s_nominal[0] if args.s1 is None else args.s1
    s2 = robot.s_nominal[1] if args.s2 is None else args.s2
    return (float(s1), float(s2))
