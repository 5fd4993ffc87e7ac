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

Optionally a scenario also registers ``describe(config) -> Mapping`` (its parameters resolved from the
configuration; validates the configuration without running it, raising
:class:`~fem_data.errors.ParameterError`) and ``plot(outcomes, title=None) -> Figure`` (its figure from
:func:`studies.report.outcome_from_row` records), which ``lambda-exu run`` uses (:func:`describe`,
:func:`plot_function`)::

    @register("line-fast", describe=describe_line, plot=plot_lines)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from fem_data.errors import ParameterError
from lambda_exu._registry import add_unique, import_providers

__all__ = ["SCENARIO_MODULES", "ScenarioFunction", "register", "get", "available", "run_scenario", "describe",
           "plot_function"]

#: modules that register scenarios when imported (a missing module is skipped)
SCENARIO_MODULES: tuple[str, ...] = (
    "studies.line",
    "studies.contact",
)

ScenarioFunction = Callable[[Any], Mapping[str, Any]]

_REGISTRY: dict[str, ScenarioFunction] = {}
_EXTRAS: dict[str, dict[str, Callable[..., Any] | None]] = {}


def register(name: str, *, describe: Callable[[Any], Mapping[str, Any]] | None = None,
             plot: Callable[..., Any] | None = None) -> Callable[[ScenarioFunction], ScenarioFunction]:
    """Decorator registering a scenario function under ``name``.

    Parameters
    ----------
    name : str
        The scenario's name as used in configurations (``ScenarioConfig.scenario``).
    describe : callable, optional
        ``describe(config) -> Mapping``: the scenario's parameters resolved from ``config``, validating it
        without a run (raises :class:`~fem_data.errors.ParameterError` for a bad option).
    plot : callable, optional
        ``plot(outcomes, title=None) -> matplotlib Figure``: the scenario's figure of one or more runs.

    Raises
    ------
    ValueError
        If another function is already registered under ``name``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"scenario name must be a non-empty string, got {name!r}")

    def decorator(func: ScenarioFunction) -> ScenarioFunction:
        add_unique(_REGISTRY, "scenario", name, func)
        _EXTRAS[name] = {"describe": describe, "plot": plot}
        return func

    return decorator


def _import_providers() -> None:
    import_providers(SCENARIO_MODULES)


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


def describe(config: Any) -> dict[str, Any]:
    """The scenario's parameters resolved from ``config`` (``{}`` if it registered no ``describe``).

    Raises
    ------
    ParameterError
        For an unknown scenario or an invalid option of it.
    """
    get(config.scenario)
    func = _EXTRAS.get(config.scenario, {}).get("describe")
    return dict(func(config)) if func is not None else {}


def plot_function(name: str) -> Callable[..., Any] | None:
    """The figure function the scenario ``name`` registered, or None."""
    get(name)
    return _EXTRAS.get(name, {}).get("plot")
