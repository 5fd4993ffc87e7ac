"""lambda_exu: the flexible λ-robot as an Exudyn FFRF plant.

The plant is built from the reduced links of :mod:`reduction` (which are built from the beam FE of
:mod:`fem_data`); controllers (:mod:`control`, or your own) are called from its pre-step hook with a
:class:`SensorReading` and return the drive forces; :mod:`studies` runs scenarios and parameter studies.

Public names
------------
LambdaPlant, PlantOptions
    The 11-DOF plant and its options (step size, modes, noise, ...).
SimulationResult, SimulationError
    What ``LambdaPlant.simulate`` returns, and what it raises on a failed run (with the partial result).
SensorReading, Controller
    The contract between plant and controller.
RobotParameters, Wall, load_robot
    The robot's parameters (frozen, TOML-overridable) and the environment.
"""

import os as _os
import sys as _sys

from lambda_exu._lazy import lazy_exports

if _os.environ.get("EXUDYN_MODULE", "").strip().lower() == "fast" and "exudyn" not in _sys.modules:
    # Exudyn's module without range checks (about 13 % faster per plant step) prints its import notice to
    # stdout; send it to stderr so that ``--json`` output stays clean (docs/decisions/104-speed.md)
    import contextlib as _contextlib

    with _contextlib.redirect_stdout(_sys.stderr):
        import exudyn as _exudyn  # noqa: F401

__version__ = "0.1.0"

_EXPORTS = {
    "LambdaPlant": "lambda_exu.plant",
    "PlantOptions": "lambda_exu.plant",
    "SimulationError": "lambda_exu.plant",
    "SimulationResult": "lambda_exu.result",
    "SensorReading": "lambda_exu.sensors",
    "Controller": "lambda_exu.sensors",
    "RobotParameters": "fem_data.parameters",
    "Wall": "fem_data.parameters",
    "load_robot": "fem_data.parameters",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
