"""Small pure run functions for the runner's tests (importable by worker processes by name)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from fem_data.errors import LambdaExuError
from studies.scenarios import register

__all__ = ["SimulationError", "polynomial", "failing", "slow", "counting", "flaky", "colliding", "not_a_mapping",
           "mass_spring", "crashing", "registered_poly", "environment"]


class SimulationError(LambdaExuError):
    """Stand-in for the toolkit's simulation error: carries the simulated time it failed at."""

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time


def polynomial(config) -> dict:
    """Metrics from the configuration only: y = a x^2 + b, a seeded random draw, and a time series."""
    x = float(config.scenario_options.get("x", 0.0))
    a = float(config.scenario_options.get("a", 1.0))
    rng = np.random.default_rng(config.seed)
    t = np.linspace(0.0, 1.0, 11)
    out = {"y": a * x * x + config.robot_parameters().long_link.length, "draw": float(rng.normal()),
           "controller_is_rigid": config.controller == "rigid", "t": t, "signal": np.sin(x * t)}
    if "extra_metric_from" in config.scenario_options and x >= config.scenario_options["extra_metric_from"]:
        out["late_metric"] = x + 0.5
    return out


def failing(config) -> dict:
    """Like :func:`polynomial`, but x == 3 raises a SimulationError at t = 0.25 s and x == 4 a ValueError."""
    x = config.scenario_options.get("x", 0.0)
    if x == 3:
        raise SimulationError("Newton did not converge", time=0.25)
    if x == 4:
        raise ValueError("x = 4 is\nnot allowed")
    return polynomial(config)


def counting(config) -> dict:
    """Like :func:`polynomial`; leaves one file per call in ``scenario_options['calls_dir']``."""
    calls = Path(config.scenario_options["calls_dir"])
    calls.mkdir(parents=True, exist_ok=True)
    (calls / f"{config.config_hash()[:16]}-{os.getpid()}-{time.monotonic_ns()}").touch()
    delay = float(config.scenario_options.get("delay", 0.0))
    if delay:
        time.sleep(delay)
    return polynomial(config)


def slow(config) -> dict:
    """:func:`polynomial` after sleeping ``scenario_options['delay']`` s."""
    time.sleep(float(config.scenario_options.get("delay", 0.1)))
    return polynomial(config)


def flaky(config) -> dict:
    """Fails on the first call for a configuration (leaves a marker in ``calls_dir``), then succeeds."""
    calls = Path(config.scenario_options["calls_dir"])
    calls.mkdir(parents=True, exist_ok=True)
    marker = calls / f"{config.config_hash()[:16]}.seen"
    if not marker.exists():
        marker.touch()
        raise RuntimeError("first attempt fails")
    return polynomial(config)


def colliding(config) -> dict:
    """Returns metrics named like reserved columns (``seed``, ``status``) besides an ordinary one."""
    return {"seed": -1, "status": "mine", "ordinary": 1.5}


def not_a_mapping(config):
    """Returns a list instead of a mapping: a broken run function."""
    return [1, 2, 3]


def mass_spring(config) -> dict:
    """A unit mass on a spring of stiffness ``scenario_options['k']`` (N/m) in Exudyn, x(0) = 0.1 m, 1 s.

    Builds its own ``SystemContainer``; returns the final position and the analytic one,
    ``0.1 cos(sqrt(k) t)``.
    """
    import exudyn as exu
    import exudyn.itemInterface as items

    k = float(config.scenario_options.get("k", 100.0))
    system = exu.SystemContainer()
    mbs = system.AddSystem()
    node = mbs.AddNode(items.NodePoint(referenceCoordinates=[0, 0, 0], initialCoordinates=[0.1, 0, 0]))
    mbs.AddObject(items.MassPoint(mass=1.0, nodeNumber=node))
    ground = mbs.AddNode(items.NodePointGround())
    markers = [mbs.AddMarker(items.MarkerNodeCoordinate(nodeNumber=n, coordinate=0)) for n in (ground, node)]
    mbs.AddObject(items.CoordinateSpringDamper(markerNumbers=markers, stiffness=k, damping=0.0))
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = 1000
    settings.timeIntegration.endTime = 1.0
    settings.timeIntegration.verboseMode = 0
    settings.solution.file.write = False
    settings.show.computationTime = False
    settings.show.statistics = False
    mbs.SolveDynamic(settings)
    x_end = float(mbs.GetNodeOutput(node, exu.OutputVariableType.Position)[0])
    return {"x_end": x_end, "x_exact": 0.1 * float(np.cos(np.sqrt(k)))}


def crashing(config) -> dict:
    """Like :func:`polynomial`, but x == 2 kills its process at once (as a segfault in native code would)."""
    if config.scenario_options.get("x") == 2:
        os._exit(3)
    time.sleep(0.02)
    return polynomial(config)


@register("test-poly")
def registered_poly(config) -> dict:
    """:func:`polynomial`, registered as the scenario ``"test-poly"``."""
    return polynomial(config)


def environment(config) -> dict:
    """The worker's view of the study process: the environment variable ``LAMBDA_EXU_TEST_MARK``, whether the
    toolkit's modules were loaded before the run (by the fork server), the worker's pid and whether its flexible
    controller model uses numba's functions."""
    import sys

    from control.models import flexible_model
    from fem_data.parameters import load_robot

    return {"mark": os.environ.get("LAMBDA_EXU_TEST_MARK", ""), "preloaded": "studies.contact" in sys.modules,
            "pid": os.getpid(), "x": float(config.scenario_options.get("x", 0.0)),
            "numba_model": flexible_model(load_robot())._fused is not None,
            "openblas_thread_timeout": getattr(sys.modules.get("studies._preload"), "OPENBLAS_THREAD_TIMEOUT", "")}
