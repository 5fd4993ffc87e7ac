"""Exceptions shared by every package of the toolkit.

A user error (bad parameter, unreachable pose, infeasible trajectory) is a
:class:`LambdaExuError`; the command line prints its message and exits with a
non-zero code, without a traceback.
"""

from __future__ import annotations

__all__ = ["LambdaExuError", "ParameterError"]


class LambdaExuError(Exception):
    """Base class of every error the toolkit raises on purpose."""


class ParameterError(LambdaExuError, ValueError):
    """A parameter is out of its admissible range.

    Parameters
    ----------
    name : str
        Dotted name of the parameter, e.g. ``"long_link.length"``.
    value : object
        The offending value.
    limit : str
        The admissible range in words, e.g. ``"> 0 m"``.
    """

    def __init__(self, name: str, value: object, limit: str):
        self.name = name
        self.value = value
        self.limit = limit
        super().__init__(f"parameter {name} = {value!r} is invalid: must be {limit}")
