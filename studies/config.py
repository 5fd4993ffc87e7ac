"""Scenario and study configuration: one tree of frozen dataclasses, read from TOML.

A **scenario configuration** (:class:`ScenarioConfig`) fully defines one run: the scenario's
name and options, the controller's name and options, the robot as overrides of the default
parameter tree (:mod:`fem_data.parameters`), the plant's options (e.g. the step size) and a
seed. A run is a pure function of it; its :meth:`~ScenarioConfig.config_hash` (sha256 of the
canonical JSON) identifies the run in result files and on resume.

A **study** (:class:`StudyConfig`) is one or more base scenario configurations, parameter
variations over dotted paths and a seed. :meth:`StudyConfig.expand` gives the runs, the
cartesian product ``bases x grid x zip groups x replicates``, each with its own derived seed.

Dotted paths address a scenario configuration:

=================================  ==========================================================
``scenario``                       the scenario's name (``"line-fast"``)
``scenario.<key>[.<key>...]``      a scenario option (alias of ``scenario_options.<key>``)
``controller``                     the controller (``"rigid"``, ``"flexible"``, ``"mod:func"``, ``"file.py:func"``)
``controller.<key>[...]``          a controller option (alias of ``controller_options.<key>``)
``robot.<path>``                   a robot parameter, e.g. ``robot.long_link.section.material.E``
``plant.<key>``                    a plant option, e.g. ``plant.step_size`` (s)
``seed``                           the configuration's seed (a study replaces it by a derived one)
=================================  ==========================================================

A study file (TOML)::

    name = "speed"                # default: the file's stem
    description = "NRMSE and oscillation vs line duration"
    seed = 2024                   # the study seed; each run gets a seed derived from it
    replicates = 1                # independent repetitions (different seeds) of every point
    report = "studies.beyond:speed_report"   # optional: called after the runs (see StudyConfig.report)
    skip_missing_scenarios = false           # true: leave out bases whose scenario is not registered
    model = "MODEL.toml"          # optional: every run's controller model (controller.model_robot) from the file
    calibrate = true              # optional: every run's controller model identified on its plant first

    [base]                        # or several [[base]] tables
    scenario = "line-fast"
    controller = "flexible"
    [base.scenario_options]
    duration = 1.0
    [base.robot.end_effector]
    mass = 0.25
    [base.plant]
    step_size = 1e-4

    [grid]                        # cartesian product of these lists
    controller = ["rigid", "flexible"]
    "scenario.duration" = [0.3, 1.0, 3.0]

    [[zip]]                       # lists varied together (equal lengths); several groups allowed
    "robot.long_link.section.thickness" = [1.2e-3, 1.5e-3, 1.8e-3]
    "robot.short_link.section.thickness" = [1.2e-3, 1.5e-3, 1.8e-3]

Every value is validated on construction (robot overrides through
:func:`fem_data.parameters.load_robot`, so a bad ``E`` in a grid fails at load time, not
half-way through the study); errors are :class:`~fem_data.errors.ParameterError` naming the
dotted parameter.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from control.registry import check_controller
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot, load_robot, robot_to_dict, sensor_preset

__all__ = [
    "FrozenDict",
    "freeze",
    "thaw",
    "canonical_json",
    "ScenarioConfig",
    "StudyConfig",
    "RunSpec",
    "derive_seed",
    "parse_set",
    "parse_value",
    "load_study",
    "STUDY_DIR",
    "available_studies",
    "study_path",
    "MAX_SIMULATED_S",
    "check_run",
    "check_plant_options",
    "read_model",
]

#: where the named studies (``paper.toml``, ``speed.toml``, ...) live
STUDY_DIR = Path(__file__).resolve().parent

#: top-level fields of a scenario configuration a dotted path may start with
_LEAF_FIELDS = ("scenario", "controller", "seed", "sensors")
_TABLE_FIELDS = ("scenario_options", "controller_options", "robot", "plant")
_ALIASES = {"scenario": "scenario_options", "controller": "controller_options"}


# ---------------------------------------------------------------------------------------------
# hashable, picklable values
# ---------------------------------------------------------------------------------------------
class FrozenDict(Mapping):
    """An immutable, hashable, picklable mapping with string keys.

    Nested dictionaries and lists are frozen too (see :func:`freeze`). Equality is by content;
    the hash is that of the canonical JSON of the content.
    """

    __slots__ = ("_data", "_hash")

    def __init__(self, data: Mapping[str, Any] | Iterable[tuple[str, Any]] = ()):
        items = dict(data)
        for key in items:
            if not isinstance(key, str):
                raise ParameterError("key", key, "a string")
        object.__setattr__(self, "_data", {k: freeze(v) for k, v in sorted(items.items())})
        object.__setattr__(self, "_hash", None)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        if self._hash is None:
            object.__setattr__(self, "_hash", hash(canonical_json(self)))
        return self._hash

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return thaw(self) == thaw(other)
        return NotImplemented

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("FrozenDict is immutable")

    def __repr__(self) -> str:
        return f"FrozenDict({thaw(self)!r})"

    def __reduce__(self):
        return (FrozenDict, (thaw(self),))


def freeze(value: Any) -> Any:
    """Nested dicts become :class:`FrozenDict`, lists become tuples; scalars are kept."""
    if isinstance(value, FrozenDict):
        return value
    if isinstance(value, Mapping):
        return FrozenDict(value)
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """Inverse of :func:`freeze`: plain nested dicts and lists (JSON/TOML-able)."""
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [thaw(v) for v in value]
    return value


def canonical_json(value: Any) -> str:
    """The canonical JSON text of a value: sorted keys, no whitespace, shortest float repr.

    Equal configurations give equal text in every process and on every platform, so its
    sha256 can key results.
    """
    return json.dumps(thaw(value), sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=True)


def _check_plain(name: str, value: Any) -> None:
    """Only TOML/JSON types (and None) may appear in a configuration."""
    if value is None or isinstance(value, (bool, int, str)):
        return
    if isinstance(value, float):
        if math.isnan(value):
            raise ParameterError(name, value, "a number (not NaN)")
        return
    if isinstance(value, Mapping):
        for k, v in value.items():
            if not isinstance(k, str) or not k:
                raise ParameterError(name, k, "a table with non-empty string keys")
            _check_plain(f"{name}.{k}", v)
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(f"{name}[{i}]", v)
        return
    raise ParameterError(name, value, "a bool, number, string, list or table (TOML types)")


# ---------------------------------------------------------------------------------------------
# robot overrides: validated and normalised against the default tree
# ---------------------------------------------------------------------------------------------
def _normalise_like(value: Any, like: Any) -> Any:
    """Make ``1`` and ``1.0`` the same override where the default is a float (stable hashes)."""
    if isinstance(value, Mapping) and isinstance(like, Mapping):
        return {k: _normalise_like(v, like.get(k)) for k, v in value.items()}
    if isinstance(like, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(like, list) and isinstance(value, (list, tuple)):
        return [_normalise_like(v, like[0] if like else None) for v in value]
    return value


_DEFAULT_ROBOT_DICT: dict[str, Any] | None = None


def _validate_robot(overrides: Mapping[str, Any]) -> dict[str, Any]:
    return json.loads(_validated_robot_json(canonical_json(overrides)))


@functools.lru_cache(maxsize=4096)
def _validated_robot_json(text: str) -> str:
    """Validation of robot overrides, cached by their canonical JSON (a study repeats them a lot)."""
    global _DEFAULT_ROBOT_DICT
    if _DEFAULT_ROBOT_DICT is None:
        _DEFAULT_ROBOT_DICT = robot_to_dict(default_robot())
    plain = json.loads(text)
    try:
        load_robot(None, plain)
    except ParameterError as err:
        raise ParameterError(f"robot.{err.name}", err.value, err.limit) from None
    return canonical_json(_normalise_like(plain, _DEFAULT_ROBOT_DICT))


def _set_nested(table: Mapping[str, Any], keys: Sequence[str], value: Any) -> dict[str, Any]:
    out = thaw(table)
    node = out
    for key in keys[:-1]:
        child = node.get(key)
        if not isinstance(child, dict):
            child = {}
            node[key] = child
        node = child
    node[keys[-1]] = thaw(value)
    return out


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping) and value:
        for k, v in value.items():
            _flatten(f"{prefix}.{k}", v, out)
    else:
        out[prefix] = thaw(value)


# ---------------------------------------------------------------------------------------------
# one run
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioConfig:
    """Everything that defines one run; immutable, hashable, picklable.

    Attributes
    ----------
    scenario : str
        Name of a registered scenario (see :mod:`studies.scenarios`), e.g. ``"line-fast"``.
    controller : str
        The controller: a registered name (``"rigid"``, ``"flexible"``;
        :func:`control.registry.available_controllers`) or a reference to a factory, ``"module:function"`` or
        ``"path/to/file.py:function"`` (a path relative to the directory the study runs in, or absolute); see
        :mod:`control.registry`. Validated on construction (a name must be registered, a reference must contain
        ``:``); kept as given (results rows, hash).
    scenario_options : FrozenDict
        Options of the scenario (e.g. ``duration`` in s); nested tables allowed.
    controller_options : FrozenDict
        Options of the controller (e.g. gains).
    robot : FrozenDict
        Overrides of the default robot parameter tree, nested like
        :class:`fem_data.parameters.RobotParameters` (``{"long_link": {"length": 0.8}}``);
        validated on construction.
    plant : FrozenDict
        Plant options, e.g. ``step_size`` in s.
    seed : int
        Seed of every random number used by the run (>= 0).
    sensors : str or None
        A sensor preset (:data:`fem_data.parameters.SENSOR_PRESETS`: ``"ideal"``, ``"realistic"``) applied to
        the robot's ``[sensors]`` before :attr:`robot`'s overrides; None: the robot's own (noise-free by default).
        Left out of :meth:`to_dict` (and so of the hash) when None.
    """

    scenario: str
    controller: str = "flexible"
    scenario_options: FrozenDict = field(default_factory=FrozenDict)
    controller_options: FrozenDict = field(default_factory=FrozenDict)
    robot: FrozenDict = field(default_factory=FrozenDict)
    plant: FrozenDict = field(default_factory=FrozenDict)
    seed: int = 0
    sensors: str | None = None

    def __post_init__(self) -> None:
        if self.sensors is not None:
            sensor_preset(self.sensors)
        for name in ("scenario", "controller"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ParameterError(name, value, "a non-empty name (string)")
        check_controller(self.controller)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")
        for name in _TABLE_FIELDS:
            value = getattr(self, name)
            if value is None:
                value = {}
            if not isinstance(value, Mapping):
                raise ParameterError(name, value, "a table (mapping)")
            _check_plain(name, value)
            if name == "robot":
                value = _validate_robot(value)
            object.__setattr__(self, name, freeze(value))
        step = self.plant.get("step_size")
        if step is not None and (isinstance(step, bool) or not isinstance(step, (int, float))
                                 or not math.isfinite(step) or step <= 0 or step > 0.1):
            raise ParameterError("plant.step_size", step, "a finite number > 0 s and <= 0.1 s")

    # -- conversions --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dictionary (TOML/JSON-able); :meth:`from_dict` inverts it."""
        out = {f.name: thaw(getattr(self, f.name)) for f in dataclasses.fields(self)}
        if out["sensors"] is None:
            del out["sensors"]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str = "base") -> ScenarioConfig:
        """Build from a table as in a study file's ``[base]``; unknown keys are errors.

        Parameters
        ----------
        data : mapping
            Keys: ``scenario`` (required), ``controller``, ``scenario_options``,
            ``controller_options``, ``robot``, ``plant``, ``seed``.
        name : str
            Name of the table, used in error messages.
        """
        if not isinstance(data, Mapping):
            raise ParameterError(name, data, "a table")
        known = {f.name for f in dataclasses.fields(cls)}
        for key in data:
            if key not in known:
                raise ParameterError(f"{name}.{key}", data[key], f"a known key (one of {sorted(known)})")
        if "scenario" not in data:
            raise ParameterError(f"{name}.scenario", None, "given (the scenario's name)")
        try:
            return cls(**dict(data))
        except ParameterError as err:
            raise ParameterError(f"{name}.{err.name}", err.value, err.limit) from None

    def canonical_json(self) -> str:
        """Canonical JSON of :meth:`to_dict` (see :func:`canonical_json`)."""
        return canonical_json(self.to_dict())

    def config_hash(self) -> str:
        """sha256 (64 hex digits) of the canonical JSON: the identity of the run."""
        return hashlib.sha256(self.canonical_json().encode("ascii")).hexdigest()

    def robot_parameters(self):
        """The robot: :class:`fem_data.parameters.RobotParameters` with :attr:`sensors` and :attr:`robot`
        applied."""
        overrides = thaw(self.robot)
        if self.sensors is not None:
            overrides = {**overrides, "sensors": {**sensor_preset(self.sensors), **overrides.get("sensors", {})}}
        return load_robot(None, overrides)

    def flat(self) -> dict[str, Any]:
        """The configuration as ``{dotted path: value}`` (options as ``scenario.<key>``, ...)."""
        out: dict[str, Any] = {"scenario": self.scenario, "controller": self.controller, "seed": self.seed}
        if self.sensors is not None:
            out["sensors"] = self.sensors
        for name, prefix in (("scenario_options", "scenario"), ("controller_options", "controller"),
                             ("robot", "robot"), ("plant", "plant")):
            table = getattr(self, name)
            for k, v in table.items():
                _flatten(f"{prefix}.{k}", v, out)
        return out

    # -- dotted paths -------------------------------------------------------------------------
    def get_value(self, path: str) -> Any:
        """The value at a dotted path (see the module docstring); ``KeyError`` if unset."""
        field_name, keys = _split_path(path)
        value: Any = getattr(self, field_name)
        for key in keys:
            if not isinstance(value, Mapping) or key not in value:
                raise KeyError(path)
            value = value[key]
        return thaw(value)

    def with_value(self, path: str, value: Any) -> ScenarioConfig:
        """A copy with the value at a dotted path replaced (validated).

        Raises
        ------
        ParameterError
            For an unknown path or an invalid value; the message names ``path``.
        """
        field_name, keys = _split_path(path)
        if not keys:
            new = value
        else:
            new = _set_nested(getattr(self, field_name), keys, value)
        try:
            return dataclasses.replace(self, **{field_name: new})
        except ParameterError as err:
            if err.name.startswith("robot.") or err.name == path:
                raise
            raise ParameterError(path, value, err.limit) from None


def _split_path(path: str) -> tuple[str, list[str]]:
    if not isinstance(path, str) or not path or any(not part for part in path.split(".")):
        raise ParameterError("path", path, "a dotted parameter path such as 'robot.long_link.length'")
    head, *keys = path.split(".")
    if head in _LEAF_FIELDS and not keys:
        return head, []
    if head in _ALIASES and keys:
        return _ALIASES[head], keys
    if head in _TABLE_FIELDS:
        return head, keys
    raise ParameterError(path, None, "a path starting with one of scenario, controller, robot, plant, seed, "
                                     "scenario_options, controller_options")


# ---------------------------------------------------------------------------------------------
# a study
# ---------------------------------------------------------------------------------------------
def derive_seed(study_seed: int, config: ScenarioConfig, replicate: int = 0) -> int:
    """The seed of one run: 32 bits of sha256(study seed, replicate, configuration).

    Depends on the content of the configuration, not on its position in the study, so adding
    a variation does not change the seeds (and hashes) of the runs already done.
    """
    text = f"{int(study_seed)}|{int(replicate)}|{config.canonical_json()}"
    return int(hashlib.sha256(text.encode("ascii")).hexdigest()[:8], 16)


@dataclass(frozen=True)
class RunSpec:
    """One run of a study.

    Attributes
    ----------
    index : int
        Position in the study's expansion (0-based).
    config : ScenarioConfig
        The run's configuration, with its derived seed.
    config_hash : str
        sha256 of ``config``'s canonical JSON (64 hex digits).
    run_id : str
        First 16 hex digits of ``config_hash``; names the run's files.
    replicate : int
        Replicate number (0-based).
    varied : FrozenDict
        The values the study's variations set for this run, ``{dotted path: value}``.
    """

    index: int
    config: ScenarioConfig
    config_hash: str
    run_id: str
    replicate: int = 0
    varied: FrozenDict = field(default_factory=FrozenDict)

    @property
    def seed(self) -> int:
        """The run's seed (that of :attr:`config`)."""
        return self.config.seed


def _as_values(path: str, values: Any) -> tuple[Any, ...]:
    if not isinstance(values, (list, tuple)) or len(values) == 0:
        raise ParameterError(path, values, "a non-empty list of values")
    _check_plain(path, list(values))
    return tuple(freeze(v) for v in values)


def _flatten_variations(prefix: str, table: Mapping[str, Any], out: dict[str, Any]) -> None:
    """``{"robot": {"long_link": {"length": [..]}}}`` and ``{"robot.long_link.length": [..]}`` alike."""
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            _flatten_variations(path, value, out)
        else:
            if path in out:
                raise ParameterError(path, value, "given once")
            out[path] = value


@dataclass(frozen=True)
class StudyConfig:
    """A study: base scenario configuration(s), parameter variations and a seed.

    Attributes
    ----------
    name : str
        Name of the study (names the output, e.g. ``"speed"``).
    base : tuple of ScenarioConfig
        One or more base configurations; every variation applies to each of them.
    grid : tuple of (path, values)
        Cartesian product over these dotted paths.
    zips : tuple of tuple of (path, values)
        Groups of paths varied together (equal list lengths); the groups combine with each
        other and with the grid as a cartesian product.
    seed : int
        The study seed; each run's seed is :func:`derive_seed` of it.
    replicates : int
        Independent repetitions of every point (they differ only in their seed).
    description : str
        Free text.
    report : str
        ``"module:function"`` of the study's report step (figures, tables), ``""`` for none. The
        ``study`` command calls it after the runs as ``function(study, out_dir, run_info) -> Mapping``
        (what it wrote; ``run_info``: ``wall_time_s``, ``backend``, ``workers``, ``counts``); it reads the results
        from ``out_dir`` (``results.csv``, ``runs/*.npz``).
    skip_missing_scenarios : bool
        If true, bases whose scenario is not registered are left out of the run (see
        :meth:`without_scenarios`) instead of being an error; the report says which are missing.
    """

    name: str
    base: tuple[ScenarioConfig, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    zips: tuple[tuple[tuple[str, tuple[Any, ...]], ...], ...] = ()
    seed: int = 0
    replicates: int = 1
    description: str = ""
    report: str = ""
    skip_missing_scenarios: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ParameterError("name", self.name, "a non-empty string")
        base = (self.base,) if isinstance(self.base, ScenarioConfig) else tuple(self.base)
        if not base or not all(isinstance(b, ScenarioConfig) for b in base):
            raise ParameterError("base", self.base, "one or more ScenarioConfig")
        object.__setattr__(self, "base", base)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")
        if isinstance(self.replicates, bool) or not isinstance(self.replicates, int) or self.replicates < 1:
            raise ParameterError("replicates", self.replicates, "an integer >= 1")
        if not isinstance(self.report, str) or (self.report and ":" not in self.report):
            raise ParameterError("report", self.report, "a reference 'module:function' (or empty)")
        if not isinstance(self.skip_missing_scenarios, bool):
            raise ParameterError("skip_missing_scenarios", self.skip_missing_scenarios, "true or false")
        grid = self.grid.items() if isinstance(self.grid, Mapping) else self.grid
        grid = tuple((str(p), _as_values(str(p), v)) for p, v in grid)
        zips = []
        for group in self.zips:
            items = group.items() if isinstance(group, Mapping) else group
            items = tuple((str(p), _as_values(str(p), v)) for p, v in items)
            if not items:
                continue
            n = len(items[0][1])
            for path, values in items:
                if len(values) != n:
                    raise ParameterError(path, thaw(values),
                                         f"a list of {n} values, as long as {items[0][0]} in its zip group")
            zips.append(items)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "zips", tuple(zips))
        seen: set[str] = set()
        for path, _ in (*grid, *(item for group in zips for item in group)):
            _split_path(path)
            if path in seen:
                raise ParameterError(path, None, "varied once only (in the grid or one zip group)")
            seen.add(path)
        object.__setattr__(self, "_runs", None)
        self.expand()  # validates every value of every run now, not half-way through the study

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], default_name: str = "study") -> StudyConfig:
        """Build from the tables of a study file (see the module docstring)."""
        known = {"name", "description", "seed", "replicates", "base", "grid", "zip", "report",
                 "skip_missing_scenarios", "model", "calibrate"}
        for key in data:
            if key not in known:
                raise ParameterError(key, data[key], f"a known study key (one of {sorted(known)})")
        raw_base = data.get("base")
        if raw_base is None:
            raise ParameterError("base", None, "a [base] table (or [[base]] tables) with at least 'scenario'")
        if isinstance(raw_base, Mapping):
            bases = (ScenarioConfig.from_dict(raw_base, "base"),)
        elif isinstance(raw_base, list):
            bases = tuple(ScenarioConfig.from_dict(b, f"base[{i}]") for i, b in enumerate(raw_base))
        else:
            raise ParameterError("base", raw_base, "a table or an array of tables")
        if data.get("model") is not None:
            bases = _with_model(bases, data["model"])
        if data.get("calibrate") is not None:
            bases = _with_calibrate(bases, data["calibrate"])
        grid: dict[str, Any] = {}
        raw_grid = data.get("grid", {})
        if not isinstance(raw_grid, Mapping):
            raise ParameterError("grid", raw_grid, "a table of {path = [values]}")
        _flatten_variations("", raw_grid, grid)
        raw_zip = data.get("zip", [])
        if isinstance(raw_zip, Mapping):
            raw_zip = [raw_zip]
        if not isinstance(raw_zip, list):
            raise ParameterError("zip", raw_zip, "a table or an array of tables of {path = [values]}")
        zips = []
        for i, group in enumerate(raw_zip):
            if not isinstance(group, Mapping):
                raise ParameterError(f"zip[{i}]", group, "a table of {path = [values]}")
            flat: dict[str, Any] = {}
            _flatten_variations("", group, flat)
            zips.append(tuple(flat.items()))
        return cls(name=data.get("name", default_name), base=bases, grid=tuple(grid.items()), zips=tuple(zips),
                   seed=data.get("seed", 0), replicates=data.get("replicates", 1),
                   description=data.get("description", ""), report=data.get("report", ""),
                   skip_missing_scenarios=data.get("skip_missing_scenarios", False))

    @classmethod
    def from_toml(cls, path: str | Path) -> StudyConfig:
        """Read a study file (``tomllib``); the name defaults to the file's stem."""
        p = Path(path)
        if not p.is_file():
            raise ParameterError("study file", str(p), "an existing TOML file")
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except UnicodeDecodeError as err:
            raise ParameterError("study file", str(p),
                                 f"a UTF-8 text file ({err.reason} at byte {err.start})") from None
        except tomllib.TOMLDecodeError as err:
            raise ParameterError("study file", str(p), f"valid TOML ({err})") from None
        model = data.get("model")
        if isinstance(model, str) and not Path(model).is_absolute():  # relative to the study file
            data = {**data, "model": str(p.parent / model)}
        return cls.from_dict(data, default_name=p.stem)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary in the layout of a study file (``from_dict(to_dict())`` round-trips)."""
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "replicates": self.replicates,
            "base": [b.to_dict() for b in self.base],
            "grid": {p: thaw(v) for p, v in self.grid},
            "zip": [{p: thaw(v) for p, v in group} for group in self.zips],
            "report": self.report,
            "skip_missing_scenarios": self.skip_missing_scenarios,
        }

    def scenarios(self) -> list[str]:
        """Names of the scenarios the study runs, in order of first appearance."""
        return list(dict.fromkeys(spec.config.scenario for spec in self.expand()))

    def without_scenarios(self, names: Iterable[str]) -> StudyConfig:
        """A copy without the runs of the scenarios ``names``: bases, grid values and zip points.

        Raises
        ------
        ParameterError
            If no run would be left.
        """
        drop = set(names)
        bases = tuple(b for b in self.base if b.scenario not in drop)
        grid = tuple((p, tuple(v for v in values if not (p == "scenario" and v in drop))) for p, values in self.grid)
        zips = []
        for group in self.zips:
            keep = [i for i in range(len(group[0][1]))
                    if not any(p == "scenario" and values[i] in drop for p, values in group)]
            zips.append(tuple((p, tuple(values[i] for i in keep)) for p, values in group))
        if not bases or any(not v for _, v in grid) or any(not g[0][1] for g in zips):
            raise ParameterError("study", self.name, f"runs left after leaving out the scenarios {sorted(drop)}")
        return dataclasses.replace(self, base=bases, grid=grid, zips=tuple(zips))

    def with_overrides(self, overrides: Mapping[str, Any]) -> StudyConfig:
        """A copy with ``--set``-style overrides applied (see :func:`parse_set`).

        ``study.seed``, ``study.replicates``, ``study.name``, ``study.description``, ``study.report``,
        ``study.skip_missing_scenarios`` set the study's fields; ``grid.<path>`` (a list) adds or
        replaces a grid axis; any other dotted path sets the value in every base configuration and
        removes any variation of that path.
        """
        fields_: dict[str, Any] = {}
        bases = list(self.base)
        grid = dict(self.grid)
        zips = [dict(group) for group in self.zips]
        for key, value in overrides.items():
            if key.startswith("study."):
                attr = key[len("study."):]
                if attr not in ("seed", "replicates", "name", "description", "report", "skip_missing_scenarios"):
                    raise ParameterError(key, value, "one of study.seed, study.replicates, study.name, "
                                                     "study.description, study.report, study.skip_missing_scenarios")
                fields_[attr] = value
            elif key.startswith("grid."):
                path = key[len("grid."):]
                for group in zips:
                    group.pop(path, None)
                grid[path] = value
            else:
                grid.pop(key, None)
                for group in zips:
                    group.pop(key, None)
                bases = [b.with_value(key, value) for b in bases]
        return dataclasses.replace(self, base=tuple(bases), grid=tuple(grid.items()),
                                   zips=tuple(tuple(g.items()) for g in zips if g), **fields_)

    # -- expansion ----------------------------------------------------------------------------
    def _points(self) -> Iterator[tuple[tuple[str, Any], ...]]:
        axes = [[((path, v),) for v in values] for path, values in self.grid]
        for group in self.zips:
            n = len(group[0][1])
            axes.append([tuple((path, values[i]) for path, values in group) for i in range(n)])
        for combo in itertools.product(*axes):
            yield tuple(item for part in combo for item in part)

    def expand(self) -> list[RunSpec]:
        """The study's runs in a stable order: bases x grid x zip groups x replicates.

        Returns
        -------
        list of RunSpec
            Each with its configuration (seed replaced by :func:`derive_seed`), hash and id. Two
            points that give the same configuration (e.g. a zip group after one of its paths was
            fixed by ``--set``) are both listed, with the same hash; a study runs them once.

        Raises
        ------
        ParameterError
            If a variation gives an invalid configuration; names the path.
        """
        if self.__dict__.get("_runs") is not None:
            return list(self._runs)
        runs: list[RunSpec] = []
        for base in self.base:
            for point in self._points():
                config = base
                for path, value in point:
                    config = config.with_value(path, value)
                for replicate in range(self.replicates):
                    seeded = dataclasses.replace(config, seed=derive_seed(self.seed, config, replicate))
                    digest = seeded.config_hash()
                    runs.append(RunSpec(index=len(runs), config=seeded, config_hash=digest, run_id=digest[:16],
                                        replicate=replicate, varied=FrozenDict(dict(point))))
        object.__setattr__(self, "_runs", tuple(runs))
        return runs

    def __len__(self) -> int:
        return len(self.base) * self.replicates * math.prod(
            [len(v) for _, v in self.grid] + [len(g[0][1]) for g in self.zips])


# ---------------------------------------------------------------------------------------------
# command line helpers
# ---------------------------------------------------------------------------------------------
def parse_value(text: str) -> Any:
    """A command-line value as TOML (``1e-4``, ``true``, ``[1, 2]``, ``"x"``), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_set(items: Iterable[str] | None) -> dict[str, Any]:
    """Parse ``--set key=value`` items into ``{dotted key: value}`` (values by :func:`parse_value`).

    Examples
    --------
    >>> parse_set(["plant.step_size=1e-4", "controller=rigid", "grid.scenario.duration=[0.5, 1]"])
    {'plant.step_size': 0.0001, 'controller': 'rigid', 'grid.scenario.duration': [0.5, 1]}
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError("--set", item, "of the form key=value, e.g. plant.step_size=1e-4")
        out[key] = parse_value(text.strip())
    return out


#: longest simulated time of one run in s (a run's arrays grow with it: longer is a mistake, not a study)
MAX_SIMULATED_S = 600.0


def check_plant_options(plant: Mapping[str, Any]) -> None:
    """Refuse a ``plant.<key>`` that is no field of :class:`lambda_exu.plant.PlantOptions` or a value it
    refuses, as a :class:`~fem_data.errors.ParameterError` naming ``plant.<key>``."""
    if not plant:
        return
    from lambda_exu.plant import PlantOptions

    names = sorted(f.name for f in dataclasses.fields(PlantOptions))
    for key in sorted(plant):
        if key not in names:
            raise ParameterError(f"plant.{key}", plant[key], f"a plant option (one of {', '.join(names)})")
    try:
        PlantOptions(**thaw(plant))
    except ParameterError as err:
        name = err.name if err.name.startswith("plant.") else f"plant.{err.name}"
        raise ParameterError(name, err.value, err.limit) from None


def _task_kind(described: Mapping[str, Any]) -> str | None:
    """The controller task of a scenario from its :func:`studies.scenarios.describe` (None: not known)."""
    if "known" in described:
        return "known-surface" if described["known"] else "unknown-surface"
    if "duration" in described and "length" in described:
        return "line"
    return None


def check_run(config: ScenarioConfig) -> dict[str, Any]:
    """Validate one run's configuration without running it: the scenario's options
    (:func:`studies.scenarios.describe`), the simulated time (<= :data:`MAX_SIMULATED_S`), the plant options,
    the controller reference (imported: a missing file or function) and, for the paper's controllers, their
    options. Returns the scenario's resolved parameters.

    Raises
    ------
    ParameterError
        Naming the offending parameter.
    """
    from control.registry import get_controller
    from studies.scenarios import describe

    described = describe(config)
    t_end = described.get("t_end")
    if isinstance(t_end, (int, float)) and not (math.isfinite(t_end) and t_end <= MAX_SIMULATED_S):
        raise ParameterError(f"{config.scenario} end time t_end", t_end,
                             f"<= {MAX_SIMULATED_S:g} s of simulated time (shorten the task: scenario.duration, "
                             "time_scale, settle or hold)")
    check_plant_options(config.plant)
    get_controller(config.controller)
    if config.controller in ("rigid", "flexible"):
        from control.factories import check_options

        check_options(config.controller_options, _task_kind(described), config.controller)
    return described


def _with_model(bases: Sequence[ScenarioConfig], model: Any) -> tuple[ScenarioConfig, ...]:
    """The bases with ``controller_options.model_robot`` read from the study's ``model = "FILE.toml"``; a base
    that sets ``model_robot`` itself keeps its own keys on top of the file's."""
    if not isinstance(model, str) or not model:
        raise ParameterError("model", model, "the path of a controller-model TOML file (a string)")
    table = read_model(model, "model")
    out = []
    for base in bases:
        own = thaw(base.controller_options.get("model_robot", {}))
        merged = _merge_tables(table, own) if isinstance(own, Mapping) else own
        out.append(base.with_value("controller.model_robot", merged))
    return tuple(out)


def _with_calibrate(bases: Sequence[ScenarioConfig], calibrate: Any) -> tuple[ScenarioConfig, ...]:
    """The bases with ``controller_options.calibrate`` from the study's ``calibrate = true`` (each plant variant's
    controller model identified on that plant first: :func:`studies.line.controller_model`); a base that sets
    ``calibrate`` itself keeps its own value."""
    if not isinstance(calibrate, bool):
        raise ParameterError("calibrate", calibrate, "true or false")
    return tuple(base if "calibrate" in base.controller_options
                 else base.with_value("controller.calibrate", calibrate) for base in bases)


def _merge_tables(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for key, value in b.items():
        out[key] = _merge_tables(out[key], value) if isinstance(value, Mapping) and isinstance(
            out.get(key), Mapping) else value
    return out


def read_model(path: str | Path, name: str = "model") -> dict[str, Any]:
    """The robot overrides of a controller-model TOML file (``--model FILE.toml``, a study's ``model = "FILE.toml"``),
    validated as a robot file (:func:`fem_data.parameters.load_robot`): what ``controller_options.model_robot``
    takes (applied to the default robot; the plant's sensors unless the file has ``[sensors]``).

    Raises
    ------
    ParameterError
        Naming ``name`` and the file for a missing, unreadable or invalid file.
    """
    p = Path(path)
    try:
        load_robot(p)
    except ParameterError as err:
        if err.name == "robot file":
            raise ParameterError(name, str(p), err.limit) from None
        raise ParameterError(f"{name} ({p}): {err.name}", err.value, err.limit) from None
    with p.open("rb") as fh:
        return tomllib.load(fh)


def load_study(path: str | Path, overrides: Mapping[str, Any] | None = None) -> StudyConfig:
    """Read a study file and apply ``--set`` overrides (see :meth:`StudyConfig.with_overrides`)."""
    study = StudyConfig.from_toml(path)
    return study.with_overrides(overrides) if overrides else study


def available_studies() -> dict[str, Path]:
    """The named studies: ``{name: path}`` of the TOML files in :data:`STUDY_DIR`, sorted."""
    return {p.stem: p for p in sorted(STUDY_DIR.glob("*.toml"))}


def study_path(name_or_path: str | Path) -> Path:
    """The file of a named study (``"paper"``) or the given path of a ``.toml`` file.

    Raises
    ------
    ParameterError
        If neither exists; the message lists the named studies.
    """
    text = str(name_or_path)
    p = Path(text)
    if p.suffix == ".toml" or p.is_file() or "/" in text:
        if not p.is_file():
            raise ParameterError("study file", text, "an existing TOML file")
        return p
    named = available_studies()
    if text in named:
        return named[text]
    listing = ", ".join(named) if named else "none installed yet"
    raise ParameterError("study", text, f"a named study ({listing}) or a path to a .toml file")
