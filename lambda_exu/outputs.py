"""The plant's output map: carriages, end-effector E, joint C, tool tip and gauges from the coordinates.

Every output of the plant is a point or an angle of the two links, each a frame motion plus a
modal displacement. With the ODE2 displacements ``q`` (from the reference) and velocities ``v``,
the parts that are linear in the coordinates are one matrix-vector product::

    y = c + W q,        y_dot = W v

with the rows (the ``I_*`` constants) s1, s2; the long link's frame x, y and angle φ1; E and C in
the long link's frame, ``r = r_ref + Φ q_long``; the tip rotation of E; the short link's frame
x, y, φ2; C in the short link's frame; then the gauge strains ``S q_long``. The rest is planar
rigid-body kinematics of a point ``r`` of a frame at ``p`` with angle φ and rate ω::

    P     = p + R(φ) r
    P_dot = p_dot + ω × R(φ) r + R(φ) r_dot       (ω × a = ω (-a_y, a_x))

The tool axis is the tip direction ``d = (cos ψ, sin ψ)``, ``ψ = φ1 + θ_E`` (θ_E the elastic
rotation at E), ``d_dot = ψ_dot (-d_y, d_x)``; the tool tip is ``E + l d`` with ``l`` the tool's
current length (its free length apart, ``l0 - c`` under compression ``c``).

The point functions (:func:`end_effector`, :func:`joint_c_gap`, :func:`tool_tip`) are written
once and evaluated on Python floats per step (the hook's checks and contact) and on numpy
arrays after the run (the recorded ground truth): the same IEEE operations in the same order
either way. See docs/decisions/101-plant-step-fast-paths.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["OutputMap", "end_effector", "joint_c_gap", "tool_tip", "tool_frame_cs"]

# rows of y = c + W q; the gauge strains follow at N_LIN
I_S1, I_XL, I_RE, I_RCL, I_RZ, I_XS, I_RCS, N_LIN = 0, 2, 5, 7, 9, 10, 13, 15


def end_effector(ca, sa, xl, yl, rEx, rEy, vxl, vyl, wl, vEx, vEy):
    """E and its velocity from the long link's frame and E in the frame (floats or arrays).

    Parameters
    ----------
    ca, sa
        cos φ1, sin φ1 of the long link's frame angle.
    xl, yl, rEx, rEy
        Frame position and E in the frame (m).
    vxl, vyl, wl, vEx, vEy
        Frame velocity (m/s), angular rate (rad/s) and the rate of E in the frame (m/s).

    Returns
    -------
    Ex, Ey, Evx, Evy
        ``E = p + R r_E`` and ``E_dot = p_dot + ω × R r_E + R r_E_dot``.
    """
    gx, gy = ca * rEx - sa * rEy, sa * rEx + ca * rEy  # R(φ1) r_E
    return xl + gx, yl + gy, vxl - wl * gy + ca * vEx - sa * vEy, vyl + wl * gx + sa * vEx + ca * vEy


def joint_c_gap(ca, sa, cb, sb, xl, yl, rCx, rCy, xs, ys, rCsx, rCsy):
    """Difference ``C_long - C_short`` (m) of joint C on the two links (floats or arrays).

    ``ca, sa`` and ``cb, sb`` are cos and sin of the long and short frame angles; ``xl, yl`` and
    ``xs, ys`` the frame positions; ``rC*`` point C in each frame.
    """
    dx = (xl + ca * rCx - sa * rCy) - (xs + cb * rCsx - sb * rCsy)
    dy = (yl + sa * rCx + ca * rCy) - (ys + sb * rCsx + cb * rCsy)
    return dx, dy


def tool_tip(Ex, Ey, dx, dy, length):
    """Tool tip ``E + length d`` (floats or arrays)."""
    return Ex + length * dx, Ey + length * dy


def tool_frame_cs(ca: float, sa: float, y: list, yd: list) -> tuple[float, float, float, float, float, float, float,
                                                                   float]:
    """:meth:`OutputMap.tool_frame` with ``ca, sa = cos φ1, sin φ1`` of the long link's frame angle ``y[I_XL + 2]``
    already computed (the step hook's loop-closure check needs them too): E, E_dot, d and d_dot (floats)."""
    xl, yl, phl, rEx, rEy = y[I_XL:I_RE + 2]
    vxl, vyl, wl, vEx, vEy = yd[I_XL:I_RE + 2]
    Ex, Ey, Evx, Evy = end_effector(ca, sa, xl, yl, rEx, rEy, vxl, vyl, wl, vEx, vEy)
    phi = phl + y[I_RZ]
    dx, dy = math.cos(phi), math.sin(phi)
    rate = wl + yd[I_RZ]
    return Ex, Ey, Evx, Evy, dx, dy, -rate * dy, rate * dx


class OutputMap:
    """The linear map ``y = c + W q`` of the plant's outputs and the kinematics on top of it.

    Parameters
    ----------
    ref : ndarray, shape (n,)
        ODE2 reference coordinates (``q`` is the displacement from them).
    slider_x : (int, int)
        ODE2 indices of the carriages' x coordinates.
    long_frame, short_frame : int
        ODE2 index of the first coordinate (x) of each link's frame node (x, y, z, rx, ry, rz).
    long_modal, short_modal : slice
        ODE2 slices of each link's modal coordinates.
    E, C_long, C_short : (ndarray (2,), ndarray (2, m))
        Reference position and mode rows of E and C in the long link's frame and of C in the
        short link's frame.
    E_rotation : ndarray, shape (m,)
        Mode row of the elastic rotation at E.
    gauges : ndarray, shape (n_gauges, m)
        Gauge strains per long-link mode.
    """

    def __init__(self, ref: np.ndarray, slider_x: tuple[int, int], long_frame: int, long_modal: slice,
                 short_frame: int, short_modal: slice, E: tuple[np.ndarray, np.ndarray],
                 C_long: tuple[np.ndarray, np.ndarray], C_short: tuple[np.ndarray, np.ndarray],
                 E_rotation: np.ndarray, gauges: np.ndarray):
        self.ref = ref
        self.n_ode2 = ref.size
        self.long_modal, self.short_modal = long_modal, short_modal
        self.n_gauges = gauges.shape[0]
        W = np.zeros((N_LIN + self.n_gauges, self.n_ode2))
        W[I_S1, slider_x[0]] = 1.0
        W[I_S1 + 1, slider_x[1]] = 1.0
        for row, frame in ((I_XL, long_frame), (I_XS, short_frame)):
            W[row, frame + 0] = 1.0
            W[row + 1, frame + 1] = 1.0
            W[row + 2, frame + 5] = 1.0
        W[I_RE:I_RE + 2, long_modal] = E[1]
        W[I_RCL:I_RCL + 2, long_modal] = C_long[1]
        W[I_RZ, long_modal] = E_rotation
        W[I_RCS:I_RCS + 2, short_modal] = C_short[1]
        W[N_LIN:, long_modal] = gauges
        c = W @ ref
        c[I_RE:I_RE + 2] += E[0]
        c[I_RCL:I_RCL + 2] += C_long[0]
        c[I_RCS:I_RCS + 2] += C_short[0]
        self.c, self.W = c, W

    def rows(self, q: np.ndarray) -> np.ndarray:
        """``y = c + W q``, shape (N_LIN + n_gauges,)."""
        return self.c + self.W.dot(q)

    def rows_dot(self, v: np.ndarray) -> np.ndarray:
        """``y_dot = W v``."""
        return self.W.dot(v)

    @staticmethod
    def loop_residual(y: list) -> float:
        """Distance of the two C points (m) from the rows ``y`` (a list)."""
        _, _, xl, yl, phl, _, _, rCx, rCy, _, xs, ys, phs, rCsx, rCsy = y[:N_LIN]
        dx, dy = joint_c_gap(math.cos(phl), math.sin(phl), math.cos(phs), math.sin(phs), xl, yl, rCx, rCy, xs, ys,
                             rCsx, rCsy)
        return math.sqrt(dx * dx + dy * dy)

    @staticmethod
    def tool_frame(y: list, yd: list) -> tuple[float, float, float, float, float, float, float, float]:
        """E, E_dot, the tool axis d and d_dot from the rows ``y``, ``yd`` (lists): the contact law's inputs."""
        phl = y[I_XL + 2]
        return tool_frame_cs(math.cos(phl), math.sin(phl), y, yd)

    def truth(self, q: np.ndarray, v: np.ndarray) -> dict[str, Any]:
        """Ground truth of one state (see :meth:`lambda_exu.plant.LambdaPlant.truth_from_coordinates`)."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        y = self.c + self.W.dot(q)
        yd = self.W.dot(v)
        s1, s2, xl, yl, phl, rEx, rEy, rCx, rCy, rz, xs, ys, phs, rCsx, rCsy = y[:N_LIN].tolist()
        s1d, s2d, vxl, vyl, wl, vEx, vEy, _, _, rzd = yd[:I_XS].tolist()
        ca, sa = math.cos(phl), math.sin(phl)
        Ex, Ey, Evx, Evy = end_effector(ca, sa, xl, yl, rEx, rEy, vxl, vyl, wl, vEx, vEy)
        dx, dy = joint_c_gap(ca, sa, math.cos(phs), math.sin(phs), xl, yl, rCx, rCy, xs, ys, rCsx, rCsy)
        x = self.ref + q
        return {
            "s": np.array([s1, s2]), "s_dot": np.array([s1d, s2d]), "E": np.array([Ex, Ey]),
            "E_dot": np.array([Evx, Evy]), "tip_angle": phl + rz, "tip_rate": wl + rzd,
            "q_long": x[self.long_modal], "q_short": x[self.short_modal], "strain": y[N_LIN:],
            "loop_residual": math.sqrt(dx * dx + dy * dy), "alpha1": phl, "alpha2": phs,
            "q_long_dot": v[self.long_modal].copy(),
        }

    def truth_arrays(self, Q: np.ndarray, V: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`truth` for many states at once (rows of ``Q``, ``V``), vectorized.

        Returns the recorded ground-truth series: ``s``, ``s_dot``, ``E``, ``E_dot``, ``tip_angle``,
        ``tip_rate``, ``q_long``, ``q_short``, ``strain``, ``loop_residual``, ``alpha``.
        """
        Q = np.asarray(Q, dtype=float).reshape(-1, self.n_ode2)
        V = np.asarray(V, dtype=float).reshape(-1, self.n_ode2)
        Y = self.c + Q @ self.W.T
        Yd = V @ self.W.T
        phl, phs = Y[:, I_XL + 2], Y[:, I_XS + 2]
        ca, sa = np.cos(phl), np.sin(phl)
        Ex, Ey, Evx, Evy = end_effector(ca, sa, Y[:, I_XL], Y[:, I_XL + 1], Y[:, I_RE], Y[:, I_RE + 1], Yd[:, I_XL],
                                        Yd[:, I_XL + 1], Yd[:, I_XL + 2], Yd[:, I_RE], Yd[:, I_RE + 1])
        dx, dy = joint_c_gap(ca, sa, np.cos(phs), np.sin(phs), Y[:, I_XL], Y[:, I_XL + 1], Y[:, I_RCL],
                             Y[:, I_RCL + 1], Y[:, I_XS], Y[:, I_XS + 1], Y[:, I_RCS], Y[:, I_RCS + 1])
        X = self.ref + Q
        return {
            "s": Y[:, I_S1:I_S1 + 2].copy(), "s_dot": Yd[:, I_S1:I_S1 + 2].copy(),
            "E": np.column_stack([Ex, Ey]), "E_dot": np.column_stack([Evx, Evy]),
            "tip_angle": phl + Y[:, I_RZ], "tip_rate": Yd[:, I_XL + 2] + Yd[:, I_RZ],
            "q_long": X[:, self.long_modal], "q_short": X[:, self.short_modal],
            "strain": Y[:, N_LIN:].copy(), "loop_residual": np.sqrt(dx * dx + dy * dy),
            "alpha": np.column_stack([phl, phs]),
        }
