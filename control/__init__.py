"""control: the controllers' side of the λ-robot (paper Section 4), fed by sensor values only.

Modules
-------
models
    The rigid and flexible controller models, eqs. (1)-(9), from the beam FE and the robot parameters.
estimation
    ``q_i, q̇_i`` from the encoders and strain gauges.
trajectory
    Rest-to-rest C³ straight lines of the end-effector and their feasibility check.
feedforward
    Quasi-static elastic feed-forward for the flexible-model controller.
position
    The workspace position controller, eq. (10) (stable sign), with hand-tuned or LQR gains.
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
