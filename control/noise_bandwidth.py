"""Estimator bandwidths from the sensors' data sheet: the steady-state Kalman scaling with the measurement noise.

A Kalman filter of a double integrator (a position driven by white acceleration noise of standard deviation
``σ_a``, measured with white noise ``σ_y``) has its error poles at ``ω ≈ (σ_a / σ_y)^½``: four times the
measurement noise halves the bandwidth. The fixed-pole observers of the controllers
(:class:`control.estimation.ModalRateObserver`) are tuned noise-free, where the model's error and not the sensor
sets the bandwidth; :func:`noise_scale` keeps that tuning up to a noise floor and lowers the bandwidth by the
Kalman scaling above it, so that the noise-free behaviour is unchanged and a noisier sensor (``robot.sensors``, a
data-sheet value the controller may use) is averaged longer. See
docs/decisions/019-force-estimate-under-noise.md.
"""

from __future__ import annotations

import math

from fem_data.errors import ParameterError

__all__ = ["noise_scale"]


def noise_scale(noise: float, floor: float) -> float:
    """The factor ``min(1, (floor / noise)^½)`` by which an observer tuned for noise up to ``floor`` lowers its
    bandwidth for a sensor of rms noise ``noise`` (same unit as ``floor``; 0: noise-free, factor 1).

    Raises
    ------
    ParameterError
        ``noise`` negative or not finite, ``floor`` not > 0.
    """
    noise, floor = float(noise), float(floor)
    if not (math.isfinite(noise) and noise >= 0.0):
        raise ParameterError("noise", noise, "a finite number >= 0")
    if not (math.isfinite(floor) and floor > 0.0):
        raise ParameterError("floor", floor, "a finite number > 0")
    return 1.0 if noise <= floor else math.sqrt(floor / noise)
