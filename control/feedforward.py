"""Quasi-static elastic feed-forward for the flexible-model position controller.

Why: the flexible controller controls ``x_μ = x_rigid + μ Δ(q_e)`` (``Δ = R(α1) u_E q_e`` the mode's tip
deflection; see :mod:`control.position`), and the link deflects under the inertial loads of the motion. If the
desired elastic coordinate ``q_e,d(t)`` along the desired tip path is known, the controller can follow

    x_μ,d = x_d − (1 − μ) Δ(α1, q_e,d),     and feed back  q_e − q_e,d,

so that ``x = x_μ + (1 − μ) Δ(q_e) = x_d`` when ``q_e = q_e,d``, instead of pulling ``q_e`` to zero.

How (quasi-static, i.e. neglecting ``q̈_e`` against the modal stiffness), on a time grid:

1. the carriage motion ``s, ṡ, s̈`` of the desired tip path from the rigid model (inverse kinematics and
   eq. 8, exact derivatives);
2. the q_e row of eq. (5) with ``q̈_e = q̇_e = 0``: ``M̄_es s̈ = f̄_e(s, q_e, ṡ)`` (f̄_e holds ``−k_e q_e`` and the
   centrifugal terms) is solved for ``q_e`` by Newton steps with the slope ``−k_e``.

The carriage motion is not corrected for the deflection itself (a fixed-point iteration on the grid would
differentiate q_e twice more and diverges: it is the non-causal part of the exact inverse); the shift of
the rigid path is instead what the controller produces by following ``x_μ,d``.

``ẋ_μ,d, ẍ_μ,d, q̇_e,d`` come from central differences on the grid; values between grid points are
interpolated linearly. The approximation is good when the motion is slow against the first mode (2.6 Hz)
and still reduces the lag of faster motions.
"""

from __future__ import annotations

import numpy as np

from control.models import ControllerModel, rigid_model
from lambda_exu.kinematics import carriages_for_tip

__all__ = ["ElasticFeedforward"]


class ElasticFeedforward:
    """Table of ``(x_μ,d, ẋ_μ,d, ẍ_μ,d, q_e,d, q̇_e,d)`` over a trajectory, for the flexible model.

    Parameters
    ----------
    model : ControllerModel
        The flexible model (any output weight; the table uses ``output_weight`` below).
    trajectory : object
        ``sample(t) -> (x_d, ẋ_d, ẍ_d)`` with ``t_start`` and ``t_end`` attributes (s).
    output_weight : float
        μ of the controlled output.
    dt : float
        Grid step in s (the controller's sample time).
    newton_steps : int
        Newton steps for ``q_e`` per grid point.
    """

    def __init__(self, model: ControllerModel, trajectory, output_weight: float, dt: float, newton_steps: int = 2):
        if not model.flexible:
            raise ValueError("ElasticFeedforward needs the flexible model")
        self.output_weight = float(output_weight)
        self.t0 = float(trajectory.t_start) - 2 * dt
        t1 = float(trajectory.t_end) + 2 * dt
        n = int(np.ceil((t1 - self.t0) / dt)) + 1
        self.dt = float(dt)
        self.t = self.t0 + dt * np.arange(n)
        x_d, xd_dot, xd_ddot = (np.asarray(v, dtype=float) for v in trajectory.sample(self.t))
        robot = model.robot
        uE = model.inertia.mode.u_E
        k_e = model.inertia.mode.modal_stiffness
        base = model.with_output_weight(1.0)
        rigid = rigid_model(robot)
        qe = np.zeros(n)
        alpha1 = np.zeros(n)
        for k in range(n):
            # carriage motion of the rigid path (eq. 8 with the rigid model, exact derivatives)
            s = np.array(carriages_for_tip(robot, x_d[k]))
            J = rigid.evaluate(s, np.zeros(2)).J
            s_dot = np.linalg.solve(J, xd_dot[k])
            tr = rigid.evaluate(s, s_dot)
            s_ddot = np.linalg.solve(tr.J, xd_ddot[k] - tr.J_dot_q_dot)
            for _newton in range(newton_steps):
                terms = base.evaluate(np.array([s[0], s[1], qe[k]]), np.array([s_dot[0], s_dot[1], 0.0]))
                qe[k] += (terms.f_bar[2] - terms.M_bar[2, :2] @ s_ddot) / k_e
            alpha1[k] = terms.q[3]

        def deflection(a1: np.ndarray, q: np.ndarray) -> np.ndarray:
            c, sn = np.cos(a1), np.sin(a1)
            return np.column_stack([c * uE[0] - sn * uE[1], sn * uE[0] + c * uE[1]]) * q[:, None]

        self.q_e = qe
        self.q_e_dot = np.gradient(qe, dt)
        w = 1.0 - self.output_weight
        defl = deflection(alpha1, qe)
        defl_dot = np.gradient(defl, dt, axis=0)
        defl_ddot = np.gradient(defl_dot, dt, axis=0)
        for arr in (self.q_e_dot, defl_dot, defl_ddot):  # at rest outside the motion (one-sided ends)
            arr[[0, 1, -2, -1]] = 0.0
        self.x = x_d - w * defl
        self.x_dot = xd_dot - w * defl_dot
        self.x_ddot = xd_ddot - w * defl_ddot

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        """``(x_μ,d, ẋ_μ,d, ẍ_μ,d, q_e,d, q̇_e,d)`` at time ``t`` (s); m, m/s, m/s², m, m/s."""
        u = (float(t) - self.t0) / self.dt
        n = len(self.t)
        if u <= 0.0:
            k, w = 0, 0.0
        elif u >= n - 1:
            k, w = n - 2, 1.0
        else:
            k = int(u)
            w = u - k
        a = 1.0 - w
        return (a * self.x[k] + w * self.x[k + 1], a * self.x_dot[k] + w * self.x_dot[k + 1],
                a * self.x_ddot[k] + w * self.x_ddot[k + 1], a * self.q_e[k] + w * self.q_e[k + 1],
                a * self.q_e_dot[k] + w * self.q_e_dot[k + 1])
