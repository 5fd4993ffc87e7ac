"""The scenario registry: scenario names to pure functions of a :class:`~studies.config.ScenarioConfig`.

A scenario is a module-level function registered under a name::

    from studies.scenarios import register

    @register("line-fast")
    def line_fast(config: ScenarioConfig) -> dict:
        ...  # build the robot, the plant and the controller from ``config``; simulate
        return {"nrmse": 0.012, "osc": 3.1e-4,          # scalars: metrics, one CSV column each
                "t": t, "x_tip": x_tip}                 # arrays: time series, saved to runs/<run_id>.npz

It must build everything it needs (its own Exudyn ``SystemContainer``) from the configuration,
use only ``config.seed`` for randomness and keep no state between calls: it runs in worker
processes. Raising an exception records the run as failed; the study goes on.

Worker processes start empty, so :func:`get` imports the modules in :data:`SCENARIO_MODULES`
(which register their scenarios on import) before it gives up on a name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

from fem_data.errors import ParameterError

__all__ = ["SCENARIO_MODULES", "ScenarioFunction", "register", "get", "available", "run_scenario"]

#: modules that register scenarios when imported (a missing module is skipped)
SCENARIO_MODULES: tuple[str, ...] = (
    "studies.line",
    "studies.contact",
)

ScenarioFunction = Callable[[Any], Mapping[str, Any]]

_REGISTRY: dict[str, ScenarioFunction] = {}


def register(name: str) -> Callable[[ScenarioFunction], ScenarioFunction]:
    """Decorator registering a scenario function under ``name``.

    Parameters
    ----------
    name : str
        The scenario's name as used in configurations (``ScenarioConfig.scenario``).

    Raises
    ------
    ValueError
        If another function is already registered under ``name``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"scenario name must be a non-empty string, got {name!r}")

    def decorator(func: ScenarioFunction) -> ScenarioFunction:
        old = _REGISTRY.get(name)
        if old is not None and (old.__module__, old.__qualname__) != (func.__module__, func.__qualname__):
            raise ValueError(f"scenario {name!r} is already registered by {old.__module__}.{old.__qualname__}")
        _REGISTRY[name] = func
        return func

    return decorator


def _import_providers() -> None:
    for module in SCENARIO_MODULES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise


def available() -> list[str]:
    """Names of all registered scenarios (after importing :data:`SCENARIO_MODULES`), sorted."""
    _import_providers()
    return sorted(_REGISTRY)


def get(name: str) -> ScenarioFunction:
    """The function registered under ``name``.

    Raises
    ------
    ParameterError
        If no scenario of that name exists; the message lists the available ones.
    """
    if name not in _REGISTRY:
        _import_providers()
    try:
        return _REGISTRY[name]
    except KeyError:
        names = ", ".join(sorted(_REGISTRY)) or "none registered yet"
        raise ParameterError("scenario", name, f"a registered scenario ({names})") from None


def run_scenario(config: Any) -> Mapping[str, Any]:
    """Run the scenario ``config.scenario`` on ``config``: the default run function of a study."""
    return get(config.scenario)(config)
