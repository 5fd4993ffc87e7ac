"""What the name registries (controllers in :mod:`control.registry`, scenarios in :mod:`studies.scenarios`) share."""

from __future__ import annotations

import importlib
from collections.abc import Callable, MutableMapping, Sequence


def add_unique(registry: MutableMapping[str, Callable], kind: str, name: str, func: Callable) -> None:
    """Register ``func`` under ``name``; the same function again is fine (a module imported twice), another one
    is a :class:`ValueError` naming the ``kind`` and the function already there."""
    old = registry.get(name)
    if old is not None and (old.__module__, old.__qualname__) != (func.__module__, func.__qualname__):
        raise ValueError(f"{kind} {name!r} is already registered by {old.__module__}.{old.__qualname__}")
    registry[name] = func


def import_providers(modules: Sequence[str]) -> None:
    """Import the modules that register names on import (worker processes start empty); a module that is not
    installed is skipped, an error inside one is raised."""
    for module in modules:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise
