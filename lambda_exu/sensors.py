"""What a controller is given: the robot's sensors, and nothing else.

The plant's pre-step hook builds one :class:`SensorReading` per controller sample
(and per recorded sample) with its :class:`SensorModel` and passes it to the
controller; ground truth (end-effector position, elastic coordinates, contact
point) is recorded separately for evaluation and never reaches a controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["SensorReading", "Controller", "SensorModel"]


@dataclass(frozen=True)
class SensorReading:
    """One sample of the robot's sensors.

    Attributes
    ----------
    t : float
        Sample time in s.
    s : ndarray, shape (2,)
        Carriage positions [s1, s2] from the encoders in m.
    s_dot : ndarray, shape (2,)
        Carriage velocities in m/s.
    strain : ndarray, shape (n_gauges,)
        Bending strain (-) of the long link's strain-gauge bridges, ordered as
        ``robot.sensors.gauge_positions``; ``strain = (t/2) * v''(x_g)`` with ``t`` the
        strip thickness and ``v`` the in-plane deflection (positive curvature toward +y
        of the link frame).
    force : float
        Tool force sensor in N: the tool spring's compression force (>= 0; 0 when apart).
    """

    t: float
    s: np.ndarray
    s_dot: np.ndarray
    strain: np.ndarray
    force: float


@runtime_checkable
class Controller(Protocol):
    """A sampled controller the plant calls from its pre-step hook.

    Attributes
    ----------
    sample_time : float
        Sample period in s; the plant holds the returned input for this long (zero-order hold).
    """

    sample_time: float

    def __call__(self, reading: SensorReading) -> np.ndarray:
        """Return the drive forces ``u = [F1, F2]`` in N (the plant saturates them)."""
        ...


def frozen_factory(cls):
    """A fast positional constructor of the frozen dataclass ``cls``: ``make(*values)`` in field order (trailing
    fields with a default may be left out).

    Fills the instance dictionary directly instead of going through the generated ``__init__`` (which sets
    each field with ``object.__setattr__``): the same object (same type, fields and equality). Falls back to
    the regular constructor if the class has slots or a ``__post_init__``. Used for the per-sample
    :class:`SensorReading` and :class:`control.estimation.EstimatedState`; see
    docs/decisions/101-plant-step-fast-paths.md.
    """
    from dataclasses import MISSING, fields

    if hasattr(cls, "__slots__") or hasattr(cls, "__post_init__"):
        return cls
    # generated like the dataclass' own __init__, with one dictionary store per field instead of a
    # object.__setattr__ call (a per-sample hot path: ~0.26 us per call against ~0.6 us for a generic loop)
    params, body, namespace = [], [], {"_new": object.__new__, "_cls": cls}
    for i, f in enumerate(fields(cls)):
        if f.default is MISSING:
            params.append(f.name)
        else:
            namespace[f"_default{i}"] = f.default
            params.append(f"{f.name}=_default{i}")
        body.append(f"    d[{f.name!r}] = {f.name}")
    source = (f"def make({', '.join(params)}):\n    obj = _new(_cls)\n    d = obj.__dict__\n" + "\n".join(body)
              + "\n    return obj\n")
    exec(source, namespace)  # the source holds the dataclass' field names only
    return namespace["make"]


class SensorModel:
    """The robot's sensors: the true state of one plant step as a :class:`SensorReading`.

    Encoders (carriage positions and velocities, Gaussian noise, then quantization of the
    positions to the encoder resolution), strain gauges (Gaussian noise) and the tool force sensor
    (Gaussian noise). The noise comes from one generator seeded with ``sensors.seed`` when the model
    is made (one model per run: a run's noise does not depend on earlier runs), drawn in the order
    position, velocity, strain, force for every reading.

    Parameters
    ----------
    sensors : fem_data.parameters.Sensors
        Noise levels, encoder resolution and seed.
    s_dot_index : slice or ndarray
        Where the carriage velocities sit in the ODE2 velocity vector.
    strain_start : int
        First gauge row of the plant's output rows (:class:`lambda_exu.outputs.OutputMap`); rows 0, 1
        are the carriage positions.
    """

    def __init__(self, sensors: Any, s_dot_index: slice | np.ndarray, strain_start: int):
        self.rng = np.random.default_rng(sensors.seed)
        self.encoder_noise, self.encoder_velocity_noise = sensors.encoder_noise, sensors.encoder_velocity_noise
        self.encoder_resolution = sensors.encoder_resolution
        self.strain_noise, self.force_noise = sensors.strain_noise, sensors.force_noise
        self.noisy = (self.encoder_noise > 0 or self.encoder_velocity_noise > 0 or self.encoder_resolution > 0
                      or self.strain_noise > 0 or self.force_noise > 0)
        self.s_dot_index, self.strain_start = s_dot_index, strain_start
        self._make = frozen_factory(SensorReading)

    def read(self, t: float, y: np.ndarray, v: np.ndarray, force: float) -> SensorReading:
        """The reading at time ``t`` (s) of the output rows ``y``, the ODE2 velocities ``v`` and the tool force (N).

        The arrays of the reading are slices of this step's fresh ``y`` and ``v`` (nothing else refers
        to them) or new arrays with the noise added.
        """
        s = y[0:2]
        s_dot = v[self.s_dot_index]
        strain = y[self.strain_start:]
        if not self.noisy:
            return self._make(t, s, s_dot, strain, float(force))
        rng = self.rng
        if self.encoder_noise > 0:
            s = s + rng.normal(0.0, self.encoder_noise, 2)
        if self.encoder_velocity_noise > 0:
            s_dot = s_dot + rng.normal(0.0, self.encoder_velocity_noise, 2)
        if self.encoder_resolution > 0:
            s = np.round(s / self.encoder_resolution) * self.encoder_resolution
        if self.strain_noise > 0:
            strain = strain + rng.normal(0.0, self.strain_noise, strain.size)
        if self.force_noise > 0:
            force = force + float(rng.normal(0.0, self.force_noise))
        return self._make(t, s, s_dot, strain, float(force))
