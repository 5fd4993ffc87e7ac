"""Beam finite elements of the lambda-robot's links and the robot's parameter set.

Knows nothing of Exudyn. The robot description (:mod:`fem_data.parameters`) lives
here because it is the most upstream data: every other package reads it.
"""

from fem_data.errors import LambdaExuError, ParameterError
from fem_data.parameters import RobotParameters, default_robot, load_robot

__all__ = ["LambdaExuError", "ParameterError", "RobotParameters", "default_robot", "load_robot"]
