"""Controllers by name: a registry of controller factories, and the task a scenario gives a controller.

A **controller factory** builds the controller of one run::

    def make(robot: RobotParameters, task: ControllerTask, sample_time: float,
             options: Mapping[str, Any]) -> Controller

``robot``
    The robot as the controller may know it: the plant's nominal parameters, or those of a model-error
    study's ``controller_options.model_robot`` overrides, with the scenario's tool stiffness. Never the plant.
``task``
    A :class:`ControllerTask`: what the scenario gives the controller (the kind of task, the start, the line's
    trajectory or the known surface's path, ``f_d``, ``v_d``, ...).
``sample_time``
    The controller's sample period in s (the plant holds the returned input for this long).
``options``
    The run's ``controller_options`` (a read-only mapping, e.g. from a study TOML's
    ``[base.controller_options]``); a factory takes what it knows and may ignore the rest.

It returns a :class:`lambda_exu.sensors.Controller`: an object with ``sample_time`` (s) and
``__call__(reading: SensorReading) -> [F1, F2]`` (drive forces in N). A factory that cannot do ``task.kind``
raises :class:`~fem_data.errors.ParameterError` naming ``task.kind`` (:meth:`ControllerTask.require`).

A controller reference (``ScenarioConfig.controller``, ``lambda-exu run --controller``) is one of

* a registered name: ``"rigid"``, ``"flexible"`` (:mod:`control.factories`), or any name registered with
  :func:`register_controller` by a module imported before the run;
* ``"package.module:function"``: an importable module's function;
* ``"path/to/file.py:function"``: a function in a Python file, relative to the current directory or absolute
  (loaded with importlib under a module name unique to the file's absolute path; no package needed).

:func:`get_controller` resolves a reference to its factory; :func:`available_controllers` lists the names.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fem_data.errors import ParameterError
from lambda_exu._registry import add_unique, import_providers

__all__ = [
    "TASK_KINDS",
    "ControllerTask",
    "ControllerFactory",
    "FACTORY_MODULES",
    "register_controller",
    "get_controller",
    "available_controllers",
    "is_reference",
    "check_controller",
]

#: the kinds of task a scenario gives a controller
TASK_KINDS = ("line", "known-surface", "unknown-surface")

#: modules that register controller factories when imported (a missing module is skipped)
FACTORY_MODULES: tuple[str, ...] = ("control.factories",)

ControllerFactory = Callable[..., Any]

_REGISTRY: dict[str, ControllerFactory] = {}


@dataclass(frozen=True, eq=False)
class ControllerTask:
    """What a scenario gives the controller: the task, never the plant or ground truth.

    Attributes
    ----------
    kind : {"line", "known-surface", "unknown-surface"}
        The task.
    start : ndarray, shape (2,)
        The end-effector E at rest at the start, m (world frame).
    trajectory : control.trajectory.LineTrajectory or None
        ``"line"``: the desired motion of E (``sample(t) -> (x_d, ẋ_d, ẍ_d)``).
    known_path : control.impedance.KnownSurfacePath or None
        ``"known-surface"``: the desired contact-point path (approach, press, slide along the known wall).
    f_d : float or None
        Contact tasks: the desired tool force in N.
    v_d, slide_length, slide_ramp : float or None
        Contact tasks: the sliding speed (m/s), the distance slid (m) and the duration of each speed ramp (s).
    slide_direction : float or None
        ``"unknown-surface"``: the initial guess of the slide direction, rad against +x (the controller then
        finds the wall's tangent itself).
    settle : float or None
        Contact tasks: the press time before the slide in s.
    force_law : str or None
        Contact tasks: the force law asked for (``"paper"`` or ``"jung"``).
    approach_speed, approach_ramp : float or None
        ``"unknown-surface"``: the approach speed toward the wall (m/s) and its ramp time (s) the task asks for (a
        task stretched in time: the controller's own divided / multiplied by the time scale); None: the
        controller's own (the paper's controllers: ``ImpedanceOptions.approach_speed`` / ``approach_ramp``).
    """

    kind: str
    start: np.ndarray
    trajectory: Any = None
    known_path: Any = None
    f_d: float | None = None
    v_d: float | None = None
    slide_length: float | None = None
    slide_ramp: float | None = None
    slide_direction: float | None = None
    settle: float | None = None
    force_law: str | None = None
    approach_speed: float | None = None
    approach_ramp: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in TASK_KINDS:
            raise ParameterError("task.kind", self.kind, f"one of {', '.join(TASK_KINDS)}")
        start = np.array(self.start, dtype=float).reshape(2)
        start.setflags(write=False)
        object.__setattr__(self, "start", start)
        needs = {"line": ("trajectory",), "known-surface": ("known_path", "f_d"),
                 "unknown-surface": ("f_d", "v_d", "slide_length", "slide_ramp", "slide_direction")}
        for name in needs[self.kind]:
            if getattr(self, name) is None:
                raise ParameterError(f"task.{name}", None, f"given for a {self.kind!r} task")

    def require(self, *kinds: str, controller: str = "this controller") -> None:
        """Raise :class:`~fem_data.errors.ParameterError` naming ``task.kind`` unless it is one of ``kinds``."""
        if self.kind not in kinds:
            raise ParameterError("task.kind", self.kind, f"one of {', '.join(kinds)} (what {controller} can do)")


def register_controller(name: str) -> Callable[[ControllerFactory], ControllerFactory]:
    """Decorator registering a controller factory under ``name`` (see the module docstring for its signature).

    Raises
    ------
    ValueError
        If ``name`` is empty, contains ``":"`` (the mark of a reference) or is registered by another function.
    """
    if not isinstance(name, str) or not name.strip() or ":" in name:
        raise ValueError(f"controller name must be a non-empty string without ':', got {name!r}")

    def decorator(func: ControllerFactory) -> ControllerFactory:
        add_unique(_REGISTRY, "controller", name, func)
        return func

    return decorator


def _import_providers() -> None:
    import_providers(FACTORY_MODULES)


def available_controllers() -> list[str]:
    """Names of all registered controller factories (after importing :data:`FACTORY_MODULES`), sorted."""
    _import_providers()
    return sorted(_REGISTRY)


def is_reference(ref: str) -> bool:
    """Whether ``ref`` is a ``module:function`` / ``file.py:function`` reference (not a name)."""
    return isinstance(ref, str) and ":" in ref


def _accepted() -> str:
    names = ", ".join(available_controllers()) or "none registered"
    return f"a registered controller ({names}), 'module:function' or 'path/to/file.py:function'"


def check_controller(ref: str) -> str:
    """Validate a controller reference without importing it: a name must be registered, a reference must have
    the form ``left:function``. Returns ``ref``.

    Raises
    ------
    ParameterError
        Naming ``controller``.
    """
    if not isinstance(ref, str) or not ref.strip():
        raise ParameterError("controller", ref, _accepted())
    if is_reference(ref):
        left, _, attr = ref.rpartition(":")
        if not left or not attr.replace(".", "").replace("_", "").isalnum():
            raise ParameterError("controller", ref, _accepted())
        return ref
    if ref not in _REGISTRY:
        _import_providers()
    if ref not in _REGISTRY:
        raise ParameterError("controller", ref, _accepted())
    return ref


def _is_file(left: str) -> bool:
    return left.endswith(".py") or "/" in left or "\\" in left


def _load_file(ref: str, left: str) -> Any:
    path = Path(left).expanduser()
    if not path.is_absolute():
        path = Path.cwd() / path
    path = path.resolve()
    if not path.is_file():
        raise ParameterError("controller", ref, f"a reference to an existing Python file ({path} not found)")
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:16]
    name = f"_lambda_exu_controller_{path.stem.replace('-', '_')}_{digest}"
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == str(path):
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ParameterError("controller", ref, f"a reference to a loadable Python file ({path})")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by name
    try:
        spec.loader.exec_module(module)
    except Exception as err:
        del sys.modules[name]
        raise ParameterError("controller", ref, f"a file that imports without error "
                                                f"({type(err).__name__}: {err})") from err
    return module


def _load_module(ref: str, left: str) -> Any:
    try:
        return importlib.import_module(left)
    except ModuleNotFoundError as err:
        raise ParameterError("controller", ref, f"a reference to an importable module ({err})") from None


def get_controller(ref: str) -> ControllerFactory:
    """The factory a controller reference names (see the module docstring).

    Raises
    ------
    ParameterError
        Naming ``controller``, the value and what is accepted: an unknown name, a file not found, a module not
        importable, a function missing or not callable, or one that cannot take ``(robot, task, sample_time,
        options)``.
    """
    check_controller(ref)
    if not is_reference(ref):
        return _REGISTRY[ref]
    left, _, attr = ref.rpartition(":")
    module = _load_file(ref, left) if _is_file(left) else _load_module(ref, left)
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ParameterError("controller", ref, f"a reference to a function defined in {left} "
                                                    f"(it has no {attr!r})") from None
    if not callable(obj):
        raise ParameterError("controller", ref, f"a reference to a callable ({attr} is a {type(obj).__name__})")
    try:
        inspect.signature(obj).bind(None, None, None, None)
    except TypeError:
        raise ParameterError("controller", ref, "a factory callable as make(robot, task, sample_time, options)") \
            from None
    except ValueError:  # no signature (a builtin): let the call tell
        pass
    return obj
