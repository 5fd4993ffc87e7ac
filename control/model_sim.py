"""Closed loop of a sampled controller on a controller model's own dynamics (eq. 6), for tests and design.

The "plant" here is a :class:`~control.models.ControllerModel` (rigid or flexible): between samples its
eq. (6) is integrated with ``scipy.integrate.solve_ivp`` under a zero-order-held input; at each sample a
:class:`~lambda_exu.sensors.SensorReading` is synthesized from the model state only through the sensor
equations (encoders ``s, ṡ``; gauges ``ε = g q_e``; no tool force). This is not the Exudyn plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from control.models import ControllerModel
from fem_data.errors import LambdaExuError
from lambda_exu.sensors import Controller, SensorReading

__all__ = ["ModelSimulation", "simulate_on_model"]


@dataclass(frozen=True, eq=False)
class ModelSimulation:
    """Sampled record of a closed-loop run on a model.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Sample times in s.
    q_i, q_i_dot : ndarray, shape (k, n_i)
        Independent coordinates and rates of the simulated model.
    x : ndarray, shape (k, 2)
        End-effector position of the simulated model in m.
    u : ndarray, shape (k, 2)
        Input held from each sample in N (after saturation).
    stop : str
        Why the record ends: ``"end"`` (reached ``t_end``), ``"divergence"`` (the carriages moved more than
        ``divergence`` from the start, or the state is not finite), ``"unreachable pose"`` (the model's loop
        closure failed, :class:`~fem_data.errors.LambdaExuError`) or ``"integrator: <message>"`` (``solve_ivp``
        gave up).
    """

    t: np.ndarray
    q_i: np.ndarray
    q_i_dot: np.ndarray
    x: np.ndarray
    u: np.ndarray
    stop: str = "end"


def simulate_on_model(controller: Controller, model: ControllerModel, q_i0: np.ndarray, t_end: float,
                      q_i_dot0: np.ndarray | None = None, force_limit: float | None = None,
                      divergence: float = 1.0, rtol: float = 1e-8, atol: float = 1e-10) -> ModelSimulation:
    """Run ``controller`` on ``model`` (ZOH at ``controller.sample_time``) from ``q_i0`` until ``t_end``.

    Parameters
    ----------
    controller : Controller
        Called once per sample with a synthesized reading.
    model : ControllerModel
        The simulated dynamics (eq. 6).
    q_i0 : ndarray, shape (n_i,)
        Initial independent coordinates.
    t_end : float
        Final time in s.
    q_i_dot0 : ndarray, shape (n_i,), optional
        Initial rates (zero by default).
    force_limit : float, optional
        Symmetric saturation of the inputs in N.
    divergence : float
        Stop early (record truncated) when the carriages move more than this (m) from their start, or the
        pose becomes unreachable: an unstable loop ends quickly instead of failing. ``stop`` of the result says
        which; any other exception (of the controller, the model, the integrator) is raised, never taken for a
        stop.
    rtol, atol : float
        Tolerances of ``solve_ivp`` (RK45) over each sample.

    Returns
    -------
    ModelSimulation
    """
    n_i = model.n_i
    y = np.concatenate([np.asarray(q_i0, float), np.zeros(n_i) if q_i_dot0 is None else np.asarray(q_i_dot0, float)])
    dt = float(controller.sample_time)
    g = model.inertia.mode.gauge_strain
    steps = int(round(t_end / dt))
    rec_t, rec_q, rec_qd, rec_x, rec_u = [], [], [], [], []
    s0 = y[:2].copy()
    stop = "end"
    for k in range(steps + 1):
        t = k * dt
        qe = y[2] if model.flexible else 0.0
        reading = SensorReading(t=t, s=y[:2].copy(), s_dot=y[n_i:n_i + 2].copy(), strain=g * qe, force=0.0)
        u = np.asarray(controller(reading), dtype=float)
        if force_limit is not None:
            u = np.clip(u, -force_limit, force_limit)
        try:
            x = model.forward_kinematics(y[:n_i])
        except LambdaExuError:  # unreachable pose: the loop diverged
            stop = "unreachable pose"
            break
        rec_t.append(t)
        rec_q.append(y[:n_i].copy())
        rec_qd.append(y[n_i:].copy())
        rec_x.append(x)
        rec_u.append(u)
        if k == steps:
            break
        if np.max(np.abs(y[:2] - s0)) > divergence or not np.all(np.isfinite(y)):
            stop = "divergence"
            break

        def rhs(_t, z, u=u):
            return np.concatenate([z[n_i:], model.evaluate(z[:n_i], z[n_i:]).q_i_ddot(u)])

        try:
            sol = solve_ivp(rhs, (t, t + dt), y, method="RK45", rtol=rtol, atol=atol)
        except LambdaExuError:  # the loop closure failed inside the step: unreachable pose
            stop = "unreachable pose"
            break
        if not sol.success:
            stop = f"integrator: {sol.message}"
            break
        y = sol.y[:, -1]
    return ModelSimulation(t=np.array(rec_t), q_i=np.array(rec_q), q_i_dot=np.array(rec_qd), x=np.array(rec_x),
                           u=np.array(rec_u), stop=stop)
