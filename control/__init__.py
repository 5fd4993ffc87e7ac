"""control: the controllers' side of the λ-robot (paper Section 4), fed by sensor values only.

Public names
------------
controller_model
    The rigid or flexible controller model (eqs. 1-9) of a robot.
PositionController, ImpedanceController
    The paper's controllers: eq. (10) on a line; the hybrid force/position controller (eqs. 11-19).
Estimator, SensorEstimator, EstimatedState
    The estimator socket, its default (gauge least squares + rate observer) and what it returns.
PositionLaw, Setpoint
    Eq. (10) as a part, and what it tracks at one sample.
line_trajectory
    A feasibility-checked rest-to-rest line of the end-effector.
register_controller, get_controller, ControllerTask
    The controller registry (names, ``module:function``, ``file.py:function``) and what a scenario gives a
    controller factory.

Modules
-------
models
    The rigid and flexible controller models, eqs. (1)-(9), from the beam FE and the robot parameters.
estimation
    ``q_i, q̇_i`` from the encoders and strain gauges.
trajectory
    Rest-to-rest C³ straight lines of the end-effector and their feasibility check.
feedforward
    The elastic feed-forward (stable inversion) of the flexible-model controller.
laws
    The position law of eq. (10), once (float fast path and numpy reference).
setpoints
    Set-point sources: line, known surface (eqs. 14-16), unknown surface (eqs. 17-19).
state
    The per-sample state of the composed controllers.
position
    The workspace position controller (estimator + line set points + law), gains by hand or LQR.
force_laws
    The impedance part's force laws (the paper's eqs. 15/17 with P_j, A_n; Jung et al. 2004).
impedance
    The hybrid force/position controller (estimator + contact detector + surface set points + law).
registry
    Controller factories by name (``"rigid"``, ``"flexible"``), ``module:function`` or ``file.py:function``, and
    the ``ControllerTask`` a scenario gives a controller.
factories
    The registered ``"rigid"`` and ``"flexible"`` factories (position controller, impedance part) and their options.
model_sim
    Closed loop of a controller on a controller model's own dynamics (tests, design).
timing
    ``python -m control.timing``: µs per controller sample.

Note: this top-level package is named ``control`` and shadows the PyPI package ``python-control``
(also imported as ``control``); nothing here depends on it (LQR comes from scipy).
"""

from lambda_exu._lazy import lazy_exports

_EXPORTS = {
    "controller_model": "control.models",
    "PositionController": "control.position",
    "ImpedanceController": "control.impedance",
    "Estimator": "control.estimation",
    "SensorEstimator": "control.estimation",
    "EstimatedState": "control.estimation",
    "PositionLaw": "control.laws",
    "Setpoint": "control.setpoints",
    "line_trajectory": "control.trajectory",
    "register_controller": "control.registry",
    "get_controller": "control.registry",
    "ControllerTask": "control.registry",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
