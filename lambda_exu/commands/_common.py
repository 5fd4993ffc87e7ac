"""Helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path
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
    load_robot(path)  # the file's errors (missing, not UTF-8, not TOML, bad values), named as for every command
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    """``--model FILE.toml``: the robot the controller believes (kept apart from the plant's ``--robot``)."""
    parser.add_argument("--model", metavar="FILE.toml", default=None,
                        help="TOML file of the robot the controller's model is built from (a subset of "
                             "fem_data/default_robot.toml's keys, the default robot where it is silent; e.g. what "
                             "`lambda-exu calibrate --out FILE.toml` identified); default: the plant's robot")


def model_overrides_from_args(args: argparse.Namespace) -> dict[str, Any] | None:
    """The ``--model FILE.toml`` overrides (None without ``--model``), validated (:func:`studies.config.read_model`):
    what ``controller_options.model_robot`` takes."""
    path = getattr(args, "model", None)
    if path is None:
        return None
    from studies.config import read_model

    return read_model(path, "--model")


def emit_json(obj: dict[str, Any]) -> None:
    """Print one JSON object on stdout (numpy values converted, non-finite floats as null)."""
    print(json.dumps(jsonable(obj)))


def add_pose_arguments(parser: argparse.ArgumentParser) -> None:
    """``--s1``, ``--s2``: carriage positions in m (default: the robot's nominal pose)."""
    parser.add_argument("--s1", type=finite_float, default=None, help="carriage 1 position in m (default: nominal)")
    parser.add_argument("--s2", type=finite_float, default=None, help="carriage 2 position in m (default: nominal)")


def pose_from_args(args: argparse.Namespace, robot: RobotParameters) -> tuple[float, float]:
    """(s1, s2) from ``--s1``/``--s2``, defaulting to ``robot.s_nominal``."""
    s1 = robot.s_nominal[0] if args.s1 is None else args.s1
    s2 = robot.s_nominal[1] if args.s2 is None else args.s2
    return (float(s1), float(s2))


# ---------------------------------------------------------------------------------------------- inputs
def finite_float(text: str) -> float:
    """argparse ``type``: a finite float (``nan``, ``inf`` refused as the flag's error)."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: must be a finite number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: must be a finite number")
    return value


def check_range(name: str, value: float | int | None, lo: float | None = None, hi: float | None = None,
                unit: str = "", lo_open: bool = False) -> None:
    """A :class:`~fem_data.errors.ParameterError` naming ``name`` unless ``value`` (if given) lies in the range
    ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
    import math

    from fem_data.errors import ParameterError

    if value is None:
        return
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (lo is None or (value > lo if lo_open else value >= lo)) and (hi is None or value <= hi)
    if not ok:
        u = f" {unit}" if unit else ""
        if lo is not None and hi is not None:
            limit = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"
        elif lo is not None:
            limit = f"{'>' if lo_open else '>='} {lo:g}{u}"
        else:
            limit = f"<= {hi:g}{u}"
        raise ParameterError(name, value, f"a finite number {limit}")


def _probe_writable(name: str, directory: Path, what: str) -> None:
    import tempfile

    from fem_data.errors import ParameterError

    try:
        fd, probe = tempfile.mkstemp(prefix=".lambda-exu-probe.", dir=directory)
    except OSError as err:
        raise ParameterError(name, str(what), f"in a writable directory ({directory}: {err.strerror})") from None
    import os

    os.close(fd)
    os.unlink(probe)


def check_output_dir(name: str, path: str | Path) -> Path:
    """The output directory ``path`` of the flag ``name``, created and checked writable before any work: a
    :class:`~fem_data.errors.ParameterError` for a file, a directory that cannot be created or written."""
    from fem_data.errors import ParameterError

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(name, str(path), "a directory (it is an existing file)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ParameterError(name, str(path), f"a directory that can be created ({err.strerror})") from None
    _probe_writable(name, out, str(path))
    return out


def check_output_file(name: str, path: str | Path, suffixes: tuple[str, ...]) -> Path:
    """The output file ``path`` of the flag ``name`` checked before any work: a file name (not a directory,
    no trailing slash) ending in one of ``suffixes``, in a directory that exists or can be created and is
    writable (created here)."""
    import os

    from fem_data.errors import ParameterError

    text = str(path)
    kinds = "/".join(suffixes)
    out = Path(text)
    if text.endswith(("/", os.sep)) or out.is_dir() or not out.name:
        raise ParameterError(name, text, f"a file name ending in {kinds}, not a directory")
    if out.suffix.lower() not in suffixes:
        raise ParameterError(name, text, f"a file name ending in {kinds}")
    parent = out.parent
    if parent.exists() and not parent.is_dir():
        raise ParameterError(name, text, f"in a directory ({parent} is a file)")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ParameterError(name, text, f"in a directory that can be created ({err.strerror})") from None
    _probe_writable(name, parent, text)
    return out


#: image files the figure commands write (matplotlib, Agg)
IMAGE_SUFFIXES = (".png", ".pdf", ".svg")
