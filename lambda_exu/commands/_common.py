"""Helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from fem_data.parameters import RobotParameters, load_robot


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    """``--robot FILE.toml``: override the default robot parameters."""
    parser.add_argument("--robot", metavar="FILE.toml", default=None,
                        help="TOML file overriding the default robot parameters (see fem_data/default_robot.toml)")


def robot_from_args(args: argparse.Namespace) -> RobotParameters:
    return load_robot(getattr(args, "robot", None))


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating,)):
        obj = float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def emit_json(obj: dict[str, Any]) -> None:
    """Print one JSON object on stdout (numpy values converted, non-finite floats as null)."""
    print(json.dumps(_plain(obj)))
