"""The robot's parameter set (SPEC section 2) as one tree of frozen dataclasses.

Every value is SI (m, kg, s, N, Pa, rad). Construction validates every value and
raises :class:`~fem_data.errors.ParameterError` naming the parameter, the value
and the limit. The tree is immutable, hashable and picklable, so it can key a
cache and travel to worker processes.

The default set is :func:`default_robot`; :func:`load_robot` reads a TOML file
(``tomllib``) whose tables mirror the tree and override the defaults, e.g.::

    [long_link]
    length = 0.72

    [end_effector]
    mass = 0.3

Plane: x along the rail, y perpendicular to it; gravity is out of plane and
produces no in-plane load.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, get_type_hints

from fem_data.errors import ParameterError

#: most beam elements per link (the FE of one link stays a few thousand DOFs: seconds, not minutes)
MAX_ELEMENTS = 400
#: most elastic coordinates of one reduced link (the plant's ODE2 size and the controller model stay small)
MAX_MODES = 40

__all__ = [
    "SENSOR_PRESETS",
    "sensor_preset",
    "Material",
    "Section",
    "Link",
    "Slider",
    "JointC",
    "EndEffector",
    "Tool",
    "Wall",
    "Sensors",
    "ReductionSettings",
    "RobotParameters",
    "default_robot",
    "load_robot",
    "robot_to_dict",
    "robot_from_dict",
]


def _number(value: Any) -> bool:
    """A real number of TOML/Python (a bool is not one: ``mass = true`` is no 1 kg)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _positive(name: str, value: float, unit: str = "") -> None:
    if not _number(value) or not math.isfinite(value) or value <= 0:
        raise ParameterError(name, value, f"a finite number > 0{(' ' + unit) if unit else ''}")


def _nonnegative(name: str, value: float, unit: str = "") -> None:
    if not _number(value) or not math.isfinite(value) or value < 0:
        raise ParameterError(name, value, f"a finite number >= 0{(' ' + unit) if unit else ''}")


def _in_open(name: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    if not _number(value) or not math.isfinite(value) or not (lo < value < hi):
        raise ParameterError(name, value, f"in the open interval ({lo:g}, {hi:g}){(' ' + unit) if unit else ''}")


@dataclass(frozen=True)
class Material:
    """Linear elastic isotropic material.

    Attributes
    ----------
    E : float
        Young's modulus in Pa.
    nu : float
        Poisson's ratio (-), in (-1, 0.5).
    rho : float
        Density in kg/m^3.
    """

    E: float = 2.06e11
    nu: float = 0.3
    rho: float = 7850.0

    def __post_init__(self) -> None:
        _positive("material.E", self.E, "Pa")
        _in_open("material.nu", self.nu, -1.0, 0.5)
        _positive("material.rho", self.rho, "kg/m^3")

    @property
    def G(self) -> float:
        """Shear modulus in Pa."""
        return self.E / (2.0 * (1.0 + self.nu))


@dataclass(frozen=True)
class Section:
    """Rectangular strip cross-section.

    Attributes
    ----------
    thickness : float
        Size in the robot's plane, the bending direction, in m.
    height : float
        Size along z (out of plane) in m.
    """

    thickness: float = 1.5e-3
    height: float = 0.040

    def __post_init__(self) -> None:
        _positive("section.thickness", self.thickness, "m")
        _positive("section.height", self.height, "m")

    @property
    def area(self) -> float:
        """Cross-section area in m^2."""
        return self.thickness * self.height

    @property
    def I_bending(self) -> float:
        """Second moment of area for in-plane bending, ``h t^3 / 12`` in m^4."""
        return self.height * self.thickness**3 / 12.0

    @property
    def shear_factor(self) -> float:
        """Timoshenko shear correction factor of a rectangle, ``10 (1 + nu) / (12 + 11 nu)`` at nu=0.3."""
        return 5.0 / 6.0


@dataclass(frozen=True)
class Link:
    """A flexible link, meshed with planar beam elements.

    Attributes
    ----------
    length : float
        Length in m.
    section : Section
        Cross-section.
    material : Material
        Material.
    damping_beta : float
        Stiffness-proportional structural damping coefficient in s (D = beta K).
    elements : int
        Number of beam elements of the default mesh (>= 2).
    """

    length: float
    section: Section = field(default_factory=Section)
    material: Material = field(default_factory=Material)
    damping_beta: float = 5e-4
    elements: int = 28

    def __post_init__(self) -> None:
        _positive("link.length", self.length, "m")
        _nonnegative("link.damping_beta", self.damping_beta, "s")
        if (isinstance(self.elements, bool) or not isinstance(self.elements, int)
                or not 2 <= self.elements <= MAX_ELEMENTS):
            raise ParameterError("link.elements", self.elements, f"an integer >= 2 and <= {MAX_ELEMENTS}")

    @property
    def mass(self) -> float:
        """Mass of the bare strip in kg."""
        return self.material.rho * self.section.area * self.length


@dataclass(frozen=True)
class Slider:
    """A carriage on the rail (along x), driven by a force.

    Attributes
    ----------
    mass : float
        Moving mass in kg (carriage incl. joint bracket).
    x_min, x_max : float
        Rail limits in m.
    force_limit : float
        Drive force saturation in N (symmetric).
    speed_limit : float
        Largest admissible carriage speed of a planned trajectory in m/s.
    viscous : float
        Viscous friction coefficient in N s/m.
    coulomb : float
        Coulomb friction force in N (0: off), regularized.
    coulomb_velocity : float
        Regularization velocity of the Coulomb friction in m/s.
    """

    mass: float = 3.0
    x_min: float = 0.0
    x_max: float = 1.2
    force_limit: float = 150.0
    speed_limit: float = 2.0
    viscous: float = 10.0
    coulomb: float = 0.0
    coulomb_velocity: float = 1e-3

    def __post_init__(self) -> None:
        _positive("slider.mass", self.mass, "kg")
        if not (isinstance(self.x_min, (int, float)) and isinstance(self.x_max, (int, float))):
            raise ParameterError("slider.x_min/x_max", (self.x_min, self.x_max), "numbers")
        if not self.x_max > self.x_min:
            raise ParameterError("slider.x_max", self.x_max, f"> slider.x_min = {self.x_min:g} m")
        _positive("slider.force_limit", self.force_limit, "N")
        _positive("slider.speed_limit", self.speed_limit, "m/s")
        _nonnegative("slider.viscous", self.viscous, "N s/m")
        _nonnegative("slider.coulomb", self.coulomb, "N")
        _positive("slider.coulomb_velocity", self.coulomb_velocity, "m/s")


@dataclass(frozen=True)
class JointC:
    """Joint C: the short link's end pinned to the long link, with a rigid bracket.

    Attributes
    ----------
    position_on_long : float
        Distance of C from joint A along the long link in m.
    bracket_mass : float
        Bracket mass in kg (attached to the long link at C).
    bracket_Jz : float
        Bracket rotary inertia about z at C in kg m^2.
    """

    position_on_long: float = 0.35
    bracket_mass: float = 0.10
    bracket_Jz: float = 2e-5

    def __post_init__(self) -> None:
        _positive("joint_c.position_on_long", self.position_on_long, "m")
        _nonnegative("joint_c.bracket_mass", self.bracket_mass, "kg")
        _nonnegative("joint_c.bracket_Jz", self.bracket_Jz, "kg m^2")


@dataclass(frozen=True)
class EndEffector:
    """Rigid end-effector at the long link's tip E.

    Attributes
    ----------
    mass : float
        Mass in kg.
    Jz : float
        Rotary inertia about z at E in kg m^2.
    """

    mass: float = 0.25
    Jz: float = 1e-4

    def __post_init__(self) -> None:
        _nonnegative("end_effector.mass", self.mass, "kg")
        _nonnegative("end_effector.Jz", self.Jz, "kg m^2")


@dataclass(frozen=True)
class Tool:
    """Contact tool on the end-effector, along the long link's tip direction.

    Attributes
    ----------
    stiffness : float
        Tool spring stiffness k in N/m.
    free_length : float
        Free length l0 of the tool (E to the contact tip, unloaded) in m.
    stroke : float
        Largest spring compression in m; beyond it the safety stop engages.
    stop_stiffness : float
        Stiffness of the safety stop in N/m (acts in parallel beyond the stroke).
    """

    stiffness: float = 100.0
    free_length: float = 0.05
    stroke: float = 0.03
    stop_stiffness: float = 1e5

    def __post_init__(self) -> None:
        _positive("tool.stiffness", self.stiffness, "N/m")
        _positive("tool.free_length", self.free_length, "m")
        _positive("tool.stroke", self.stroke, "m")
        if self.stroke >= self.free_length:
            raise ParameterError("tool.stroke", self.stroke, f"< tool.free_length = {self.free_length:g} m")
        _positive("tool.stop_stiffness", self.stop_stiffness, "N/m")


@dataclass(frozen=True)
class Wall:
    """A flat wall, a line in the plane given by a point and its outward normal.

    The half-plane ``(p - point) . normal < 0`` is inside the wall.

    Attributes
    ----------
    point : tuple[float, float]
        A point on the wall surface in m.
    normal : tuple[float, float]
        Outward normal (pointing to the robot side); normalised on use.
    stiffness : float
        Penalty stiffness in N/m.
    damping : float
        Penalty damping in N s/m.
    friction : float
        Coulomb friction coefficient mu (-).
    friction_velocity : float
        Regularization velocity of the friction law in m/s.
    """

    point: tuple[float, float] = (0.0, 0.9)
    normal: tuple[float, float] = (0.0, -1.0)
    stiffness: float = 1e5
    damping: float = 50.0
    friction: float = 0.1
    friction_velocity: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", tuple(float(v) for v in self.point))
        object.__setattr__(self, "normal", tuple(float(v) for v in self.normal))
        if len(self.point) != 2:
            raise ParameterError("wall.point", self.point, "two coordinates [x, y] in m")
        if len(self.normal) != 2 or math.hypot(*self.normal) < 1e-12:
            raise ParameterError("wall.normal", self.normal, "a non-zero 2-vector")
        _positive("wall.stiffness", self.stiffness, "N/m")
        _nonnegative("wall.damping", self.damping, "N s/m")
        _nonnegative("wall.friction", self.friction)
        _positive("wall.friction_velocity", self.friction_velocity, "m/s")

    @property
    def unit_normal(self) -> tuple[float, float]:
        """The normal scaled to length 1."""
        n = math.hypot(*self.normal)
        return (self.normal[0] / n, self.normal[1] / n)


@dataclass(frozen=True)
class Sensors:
    """The robot's sensors and their noise.

    Attributes
    ----------
    gauge_positions : tuple[float, ...]
        Strain-gauge positions on the long link, distance from A in m.
    encoder_noise : float
        Standard deviation of the carriage position noise in m.
    encoder_velocity_noise : float
        Standard deviation of the carriage velocity noise in m/s.
    strain_noise : float
        Standard deviation of the strain-gauge noise (strain, -).
    force_noise : float
        Standard deviation of the tool force sensor noise in N.
    encoder_resolution : float
        Encoder quantization step in m (0: none).
    seed : int
        Seed of the noise generator.
    """

    gauge_positions: tuple[float, ...] = (0.10, 0.25, 0.45)
    encoder_noise: float = 0.0
    encoder_velocity_noise: float = 0.0
    strain_noise: float = 0.0
    force_noise: float = 0.0
    encoder_resolution: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gauge_positions", tuple(float(v) for v in self.gauge_positions))
        if len(self.gauge_positions) < 1:
            raise ParameterError("sensors.gauge_positions", self.gauge_positions, "at least one position")
        for name in ("encoder_noise", "encoder_velocity_noise", "strain_noise", "force_noise",
                     "encoder_resolution"):
            _nonnegative(f"sensors.{name}", getattr(self, name))


@dataclass(frozen=True)
class ReductionSettings:
    """How the links are reduced for the plant.

    Attributes
    ----------
    method : str
        ``"craig-bampton"`` (default) or ``"modal"``.
    long_modes : int
        Elastic coordinates of the long link (incl. the 2 static modes at C for Craig-Bampton).
    short_modes : int
        Elastic coordinates of the short link (incl. the 2 static modes at C for Craig-Bampton).
    """

    method: str = "craig-bampton"
    long_modes: int = 6
    short_modes: int = 3

    def __post_init__(self) -> None:
        if self.method not in ("craig-bampton", "modal"):
            raise ParameterError("reduction.method", self.method, "one of 'craig-bampton', 'modal'")
        minimum = 2 if self.method == "craig-bampton" else 1
        for name in ("long_modes", "short_modes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not minimum <= v <= MAX_MODES:
                raise ParameterError(f"reduction.{name}", v,
                                     f"an integer >= {minimum} and <= {MAX_MODES} for {self.method}")

    @property
    def elastic_dof(self) -> int:
        """Number of elastic degrees of freedom of the plant."""
        return self.long_modes + self.short_modes


@dataclass(frozen=True)
class RobotParameters:
    """The whole λ-robot.

    Attributes
    ----------
    slider1, slider2 : Slider
        The carriages carrying joint A (long link) and joint B (short link).
    long_link : Link
        Long link, from joint A to the tip E.
    short_link : Link
        Short link, from joint B to joint C.
    joint_c : JointC
        Where the short link meets the long link, and the bracket there.
    end_effector : EndEffector
        Rigid body at E.
    tool : Tool
        Contact tool at E.
    sensors : Sensors
        Encoders, strain gauges, force sensor.
    reduction : ReductionSettings
        Plant reduction.
    sample_time : float
        Controller sample time in s (zero-order hold).
    s_nominal : tuple[float, float]
        Nominal carriage positions (s1, s2) in m, the default start pose.
    """

    slider1: Slider = field(default_factory=Slider)
    slider2: Slider = field(default_factory=Slider)
    long_link: Link = field(default_factory=lambda: Link(length=0.70))
    short_link: Link = field(default_factory=lambda: Link(length=0.30, elements=24))
    joint_c: JointC = field(default_factory=JointC)
    end_effector: EndEffector = field(default_factory=EndEffector)
    tool: Tool = field(default_factory=Tool)
    sensors: Sensors = field(default_factory=Sensors)
    reduction: ReductionSettings = field(default_factory=ReductionSettings)
    sample_time: float = 1e-3
    s_nominal: tuple[float, float] = (0.30, 0.70)

    def __post_init__(self) -> None:
        object.__setattr__(self, "s_nominal", tuple(float(v) for v in self.s_nominal))
        L = self.long_link.length
        a = self.joint_c.position_on_long
        if not a < L:
            raise ParameterError("joint_c.position_on_long", a, f"< long_link.length = {L:g} m")
        for g in self.sensors.gauge_positions:
            if not 0.0 < g < L:
                raise ParameterError("sensors.gauge_positions", g, f"in (0, long_link.length = {L:g}) m")
        _positive("sample_time", self.sample_time, "s")
        # C reachable: the triangle A-B-C must close for some carriage distance on the rail.
        b = self.short_link.length
        d_min = abs(a - b)
        rail = min(self.slider1.x_max, self.slider2.x_max) - max(self.slider1.x_min, self.slider2.x_min)
        if rail <= d_min:
            raise ParameterError("short_link.length", b,
                                 f"such that |joint_c.position_on_long - short_link.length| = {d_min:g} m "
                                 f"< usable rail length {rail:g} m (else joint C is never reachable)")
        if len(self.s_nominal) != 2:
            raise ParameterError("s_nominal", self.s_nominal, "two carriage positions [s1, s2] in m")
        d = self.s_nominal[1] - self.s_nominal[0]
        if not d_min < d < a + b:
            raise ParameterError("s_nominal", self.s_nominal,
                                 f"with s2 - s1 in ({d_min:g}, {a + b:g}) m so that joint C is reachable")

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-python dictionary (TOML/JSON-able)."""
        return robot_to_dict(self)

    def replace(self, **overrides: Any) -> RobotParameters:
        """A copy with nested overrides, e.g. ``robot.replace(long_link={"length": 0.8})``."""
        return _merge(self, overrides, "")

    def with_noise_free_sensors(self) -> RobotParameters:
        """This robot with its sensors' noise levels, quantization and seed at zero (the gauges' positions kept):
        the key of what is computed from the mechanics alone and kept per process (a shared plant, a line's
        feed-forward, a contact task's plan), so that runs differing only in their sensors' noise share it."""
        return self.replace(sensors=_NOISE_FREE_SENSORS)


#: the sensors' fields :meth:`RobotParameters.with_noise_free_sensors` sets to zero
_NOISE_FREE_SENSORS = {"encoder_noise": 0.0, "encoder_velocity_noise": 0.0, "strain_noise": 0.0, "force_noise": 0.0,
                       "encoder_resolution": 0.0, "seed": 0}


def default_robot() -> RobotParameters:
    """The project's nominal robot (SPEC section 2)."""
    return RobotParameters()


def robot_to_dict(obj: Any) -> Any:
    """Plain nested dictionary of a parameter dataclass tree (tuples become lists)."""
    if is_dataclass(obj):
        return {f.name: robot_to_dict(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, tuple):
        return [robot_to_dict(v) for v in obj]
    return obj


def _merge(obj: Any, overrides: Mapping[str, Any], prefix: str) -> Any:
    if not isinstance(overrides, Mapping):
        raise ParameterError(prefix.rstrip(".") or "robot", overrides, "a table of parameters")
    hints = get_type_hints(type(obj))
    names = {f.name for f in fields(obj)}
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in names:
            raise ParameterError(prefix + key, value, f"a known parameter (one of {sorted(names)})")
        current = getattr(obj, key)
        if is_dataclass(current):
            changes[key] = _merge(current, value, prefix + key + ".")
        elif current is None and isinstance(value, Mapping):
            hint = hints[key]
            cls = next(a for a in getattr(hint, "__args__", (hint,)) if is_dataclass(a))
            changes[key] = _merge(cls(), value, prefix + key + ".")
        else:
            if isinstance(value, bool) and current is not None and not isinstance(current, bool):
                raise ParameterError(prefix + key, value, f"a {type(current).__name__}, not a boolean")
            if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            if isinstance(current, tuple) and isinstance(value, list):
                value = tuple(value)
            changes[key] = value
    try:
        return dataclasses.replace(obj, **changes)
    except ParameterError as err:
        # re-raise with the full dotted path
        raise ParameterError(prefix + err.name.split(".", 1)[-1] if "." in err.name and prefix else err.name,
                             err.value, err.limit) from None


def robot_from_dict(data: Mapping[str, Any]) -> RobotParameters:
    """Build a :class:`RobotParameters` from a nested dictionary of overrides of the defaults."""
    return _merge(default_robot(), data, "")


#: Named sets of sensor noise (``[sensors]`` values; gauge positions and seed are not part of a preset).
#:
#: ``ideal``: noise-free sensors (the paper's setting, the default robot).
#:
#: ``realistic``: what a lab's λ-robot delivers at the 1 kHz control rate. Encoders: 1 µm resolution
#: (``encoder_resolution``, quantization) plus a pessimistic 10 µm white position noise (``encoder_noise``:
#: interpolation error and rail vibration); the carriage velocity signal, derived from the encoder in the drive
#: electronics, 1 mm/s rms (``encoder_velocity_noise``). Strain-gauge bridges: 2 µε rms per sample
#: (``strain_noise``), the noise of a full bridge with its instrumentation amplifier at 1 kHz bandwidth; the
#: line-slow signals are only about 10 µε, so the gauges are noise-dominated there. Tool force sensor 0.02 N rms
#: (``force_noise``).
SENSOR_PRESETS: dict[str, dict[str, float]] = {
    "ideal": {"encoder_noise": 0.0, "encoder_velocity_noise": 0.0, "encoder_resolution": 0.0,
              "strain_noise": 0.0, "force_noise": 0.0},
    "realistic": {"encoder_noise": 1e-5, "encoder_velocity_noise": 1e-3, "encoder_resolution": 1e-6,
                  "strain_noise": 2e-6, "force_noise": 0.02},
}


def sensor_preset(name: str) -> dict[str, float]:
    """The ``[sensors]`` noise values of the preset ``name`` (:data:`SENSOR_PRESETS`), a new dict."""
    if not isinstance(name, str) or name not in SENSOR_PRESETS:
        raise ParameterError("sensors", name, f"a sensor preset ({', '.join(sorted(SENSOR_PRESETS))})")
    return dict(SENSOR_PRESETS[name])


def load_robot(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> RobotParameters:
    """Read the robot from a TOML file (overriding the defaults), then apply ``overrides``.

    Parameters
    ----------
    path : str or Path or None
        TOML file; ``None`` starts from :func:`default_robot`.
    overrides : mapping or None
        Nested dictionary applied last.

    Raises
    ------
    ParameterError
        For an unknown key or a value out of range; the message names the parameter.
    """
    robot = default_robot()
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise ParameterError("robot file", str(p), "an existing TOML file")
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except UnicodeDecodeError as err:
            raise ParameterError("robot file", str(p),
                                 f"a UTF-8 text file ({err.reason} at byte {err.start})") from None
        except tomllib.TOMLDecodeError as err:
            raise ParameterError("robot file", str(p), f"valid TOML ({err})") from None
        except OSError as err:
            raise ParameterError("robot file", str(p), f"a readable TOML file ({err.strerror})") from None
        robot = _merge(robot, data, "")
    if overrides:
        robot = _merge(robot, overrides, "")
    return robot
