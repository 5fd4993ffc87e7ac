"""The plant's recorder: raw copies of the state at the record instants, made into a :class:`SimulationResult`.

Per record the pre-step hook stores only what it already has (time, sensor reading, inputs,
the coordinate and velocity vectors Exudyn returned, the contact evaluation); the arrays and
the recorded ground truth are derived after the run in one vectorized pass of the output map
(:meth:`lambda_exu.outputs.OutputMap.truth_arrays`). See docs/decisions/101-plant-step-fast-paths.md.
"""

from __future__ import annotations

import math
import operator
import time
from typing import Any

import numpy as np

from lambda_exu.outputs import OutputMap, tool_tip
from lambda_exu.result import SimulationError, SimulationResult

__all__ = ["Recorder"]

_CONTACT_FIELDS = operator.attrgetter("tip", "force", "normal_force", "compression", "in_contact", "stop_engaged")


class Recorder:
    """Collect raw records during a run and finalize them into a :class:`SimulationResult`.

    Parameters
    ----------
    outputs : OutputMap
        The plant's output map (ground truth of the recorded states).
    tool_length : float
        The tool's free length in m (the tool tip without a wall).
    with_wall : bool
        Whether the run has a wall (contact evaluations recorded) or not (no contact).
    period, t_end, eps : float
        Record period, end time and instant tolerance in s: records at the instants ``k period``
        up to ``t_end``. Exudyn's time drifts by round-off over many steps, so an instant counts as
        reached from ``eps`` (a small fraction of a step) before it, and is then recorded as the
        nominal ``k period``.

    Attributes
    ----------
    count : int
        Records stored.
    n_max : int
        Records of a complete run.
    next : float
        The next record instant in s.
    """

    def __init__(self, outputs: OutputMap, tool_length: float, with_wall: bool, period: float, t_end: float,
                 eps: float):
        self.outputs, self.tool_length, self.with_wall = outputs, tool_length, with_wall
        self.period, self.eps = period, eps
        self.n_max = int(math.floor(t_end / period + 1e-9)) + 1
        self.count = 0
        self.next = 0.0
        # one tuple per record appended to one list: the cheapest per record; arrays are made by data()
        self.records: list[tuple] = []

    def due(self, t: float) -> float | None:
        """The record instant to use at time ``t`` if the next one is reached, else None."""
        nxt = self.next
        if t >= nxt - self.eps and self.count < self.n_max:
            return nxt if t - nxt <= self.eps else t
        return None

    def store(self, t: float, q: np.ndarray, v: np.ndarray, reading: Any, contact: Any, u: tuple) -> None:
        """One record at ``t``: the state (fresh copies, kept as they are), the reading, the contact and
        ``u = (commanded F1, F2, applied F1, F2)``."""
        self.records.append((t, reading.s, reading.s_dot, reading.strain, reading.force, u, q, v, contact))
        self.count += 1
        self.next = self.count * self.period

    def data(self) -> dict[str, np.ndarray]:
        """The recorded series (the keys of :attr:`SimulationResult.data`)."""
        k, n, n_g = self.count, self.outputs.n_ode2, self.outputs.n_gauges
        t, s, s_dot, strain, force, u, q, v, contacts = zip(*self.records, strict=True) if k else ((),) * 9
        Q = np.array(q, dtype=float).reshape(k, n)
        V = np.array(v, dtype=float).reshape(k, n)
        U = np.array(u, dtype=float).reshape(k, 4)
        tr = self.outputs.truth_arrays(Q, V)
        contact = self._contact_series(tr, contacts)
        return {
            "t": np.array(t, dtype=float),
            # sensors (what the controller sees)
            "sensor_s": np.array(s, dtype=float).reshape(k, 2),
            "sensor_s_dot": np.array(s_dot, dtype=float).reshape(k, 2),
            "sensor_strain": np.array(strain, dtype=float).reshape(k, n_g),
            "sensor_force": np.array(force, dtype=float),
            # inputs
            "u_command": U[:, :2].copy(), "u_applied": U[:, 2:].copy(),
            # ground truth
            "s": tr["s"], "s_dot": tr["s_dot"], "E": tr["E"], "E_dot": tr["E_dot"], "tip": contact["tip"],
            "tip_angle": tr["tip_angle"], "contact_force": contact["contact_force"],
            "normal_force": contact["normal_force"], "tool_compression": contact["tool_compression"],
            "in_contact": contact["in_contact"], "stop_engaged": contact["stop_engaged"], "q_long": tr["q_long"],
            "q_short": tr["q_short"], "strain": tr["strain"], "loop_residual": tr["loop_residual"],
            "alpha": tr["alpha"],
            # all ODE2 coordinates (displacements from the reference) and velocities, for replay
            "coordinates": Q, "velocities": V,
        }

    def _contact_series(self, tr: dict[str, np.ndarray], cs: tuple) -> dict[str, np.ndarray]:
        k = self.count
        if not self.with_wall:  # no contact: the tool tip is at its free length along the tip direction
            phi = tr["tip_angle"]
            E = tr["E"]
            tip = np.column_stack(tool_tip(E[:, 0], E[:, 1], np.cos(phi), np.sin(phi), self.tool_length))
            return {"tip": tip, "contact_force": np.zeros((k, 2)), "normal_force": np.zeros(k),
                    "tool_compression": np.zeros(k), "in_contact": np.zeros(k, dtype=bool),
                    "stop_engaged": np.zeros(k, dtype=bool)}
        # the six fields of every record in one pass (zip of an attrgetter's tuples)
        tip, force, normal, compression, inside, stop = zip(*map(_CONTACT_FIELDS, cs), strict=True) if k else ((),) * 6
        return {
            "tip": np.array(tip, dtype=float).reshape(k, 2),
            "contact_force": np.array(force, dtype=float).reshape(k, 2),
            "normal_force": np.array(normal, dtype=float),
            "tool_compression": np.array(compression, dtype=float),
            "in_contact": np.array(inside, dtype=bool),
            "stop_engaged": np.array(stop, dtype=bool),
        }

    def finalize(self, error: tuple[str, float, str] | None, run_meta: dict[str, Any], wall_t0: float,
                 cpu_t0: float) -> tuple[SimulationResult, SimulationError | None]:
        """The result of the run and its failure (None if it succeeded).

        Parameters
        ----------
        error : (reason, time, detail) or None
            How the run failed.
        run_meta : dict
            The rest of :attr:`SimulationResult.meta` (after ``status``, ``error``, ``wall_s``, ``cpu_s``).
        wall_t0, cpu_t0 : float
            ``time.perf_counter()`` and ``time.thread_time()`` at the start of the solve: ``wall_s`` and
            ``cpu_s`` span the solve and the derivation of the recorded series.

        Returns
        -------
        (SimulationResult, SimulationError or None)
            The failure carries the result.
        """
        data = self.data()
        wall_s, cpu_s = time.perf_counter() - wall_t0, time.thread_time() - cpu_t0
        failure = SimulationError(*error) if error is not None else None
        meta = {"status": error[0] if error is not None else "ok", "error": str(failure) if failure else "",
                "wall_s": wall_s, "cpu_s": cpu_s, **run_meta}
        result = SimulationResult(data=data, meta=meta)
        if failure is not None:
            failure.result = result
        return result, failure
