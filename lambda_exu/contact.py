"""The contact tool and the wall: a massless spring tool in series with a penalty wall.

The tool sits at the end-effector E along the long link's tip direction ``d``
(unit vector). Unloaded, its tip is at ``E + l0 d``. The tip is massless, so the
tool spring (stiffness ``k``, stroke limit, then a stiff safety stop) and the
wall's penalty spring act in series and add no degree of freedom.

Geometry. With the wall's outward unit normal ``n`` and a point ``w`` on it, the
*overlap* is how far the unloaded tip would lie inside the wall, measured along
the tool axis::

    g(E)   = (E - w) . n                 (E's distance from the wall, > 0 outside)
    cos_a  = -(d . n)                    (> 0 when the tool points at the wall)
    delta  = l0 - g / cos_a              (overlap along the tool axis, > 0 in contact)

For ``delta <= 0`` or ``cos_a`` below ``min_cos`` (tool parallel to or turned away
from the wall) there is no contact and no force.

Series springs. The overlap splits into tool compression ``c`` and wall
penetration ``p`` (along the axis) with equal forces::

    F = k_tool(c) = k_w cos_a^2 p,   c + p = delta,   F_n = F / cos_a,
    k_tool(c) = k c                      for c <= stroke
              = k c + k_stop (c - stroke) beyond (safety stop)

(the wall's normal penalty ``k_w`` seen along the tool axis is ``k_w cos_a^2``). The
piecewise-linear equation is solved in closed form. Wall damping ``d_w`` acts on
the penetration rate; through the series connection it is seen as
``d_eff = d_w (k_t / (k_t + k_w'))^2`` on the overlap rate (exact for the
low-frequency limit of a massless tip, see module tests), and it is only allowed
to reduce the force to zero, never to pull.

Friction. Regularized Coulomb friction ``mu F_n tanh(v_t / v_reg)`` opposes the
tip's tangential velocity along the wall.

Forces on the robot. The force on the tool tip ``F_tip = F_n n + F_t t`` is
transferred to E (the tool is rigid sideways) together with the moment
``(tip - E) x F_tip``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fem_data.parameters import Tool, Wall

__all__ = ["ContactState", "contact_force", "tool_force_from_compression"]


@dataclass(frozen=True)
class ContactState:
    """Result of one contact evaluation (SI units).

    Attributes
    ----------
    in_contact : bool
        Whether the tip touches the wall.
    overlap : float
        ``delta`` in m (<= 0: apart).
    compression : float
        Tool spring compression ``c`` in m (what the force sensor measures through ``k``).
    sensor_force : float
        Tool force sensor reading in N: the spring force ``k min(c, stroke)`` (the safety stop
        bypasses the sensor, as on the real tool).
    normal_force : float
        Wall normal force ``F_n`` on the tip in N (>= 0).
    friction_force : float
        Tangential force on the tip in N, along ``tangent``.
    force : ndarray, shape (2,)
        Total force on the tip (= on E) in N.
    moment : float
        Moment about z of the tip force about E in N m.
    tip : ndarray, shape (2,)
        Tool tip position in m.
    tangent : ndarray, shape (2,)
        Wall tangent used for friction (``n`` rotated by +90 degrees).
    stop_engaged : bool
        Whether the compression exceeds the stroke (safety stop carrying load).
    """

    in_contact: bool
    overlap: float
    compression: float
    sensor_force: float
    normal_force: float
    friction_force: float
    force: np.ndarray
    moment: float
    tip: np.ndarray
    tangent: np.ndarray
    stop_engaged: bool


def tool_force_from_compression(tool: Tool, c: float) -> float:
    """Force of the tool (spring plus safety stop beyond the stroke) at compression ``c`` in N."""
    if c <= 0.0:
        return 0.0
    f = tool.stiffness * c
    if c > tool.stroke:
        f += tool.stop_stiffness * (c - tool.stroke)
    return f


def _split_overlap(tool: Tool, k_wall_axis: float, delta: float) -> tuple[float, float]:
    """Solve ``k_tool(c) = k_wall_axis (delta - c)`` for the compression ``c``; return (c, F)."""
    k = tool.stiffness
    c = k_wall_axis * delta / (k + k_wall_axis)
    if c > tool.stroke:
        ks = tool.stop_stiffness
        c = (k_wall_axis * delta + ks * tool.stroke) / (k + ks + k_wall_axis)
    return c, k_wall_axis * (delta - c)


def contact_force(
    tool: Tool,
    wall: Wall | None,
    E: np.ndarray,
    E_dot: np.ndarray,
    d: np.ndarray,
    d_dot: np.ndarray | None = None,
    min_cos: float = 0.2,
) -> ContactState:
    """Evaluate tool and wall at the end-effector state.

    Parameters
    ----------
    tool : Tool
        Tool parameters (k, l0, stroke, safety stop).
    wall : Wall or None
        The wall; ``None``: no environment.
    E, E_dot : ndarray, shape (2,)
        End-effector position (m) and velocity (m/s).
    d : ndarray, shape (2,)
        Unit vector of the tool axis (the long link's tip direction).
    d_dot : ndarray, shape (2,), optional
        Its time derivative (1/s), for the tip velocity; zero if omitted.
    min_cos : float
        Smallest ``-(d . n)`` for which contact is evaluated.

    Returns
    -------
    ContactState
    """
    E = np.asarray(E, dtype=float)
    d = np.asarray(d, dtype=float)
    l0 = tool.free_length
    zero2 = np.zeros(2)
    if wall is None:
        tip = E + l0 * d
        return ContactState(False, -math.inf, 0.0, 0.0, 0.0, 0.0, zero2, 0.0, tip, zero2, False)
    n = np.asarray(wall.unit_normal)
    t = np.array([-n[1], n[0]])
    g = float((E - np.asarray(wall.point)) @ n)
    cos_a = -float(d @ n)
    if cos_a < min_cos:
        tip = E + l0 * d
        return ContactState(False, -math.inf, 0.0, 0.0, 0.0, 0.0, zero2, 0.0, tip, t, False)
    delta = l0 - g / cos_a
    if delta <= 0.0:
        tip = E + l0 * d
        return ContactState(False, delta, 0.0, 0.0, 0.0, 0.0, zero2, 0.0, tip, t, False)
    k_w = wall.stiffness * cos_a * cos_a
    c, f_axis = _split_overlap(tool, k_w, delta)
    tip = E + (l0 - c) * d
    # damping through the series connection, on the overlap rate
    E_dot = np.asarray(E_dot, dtype=float)
    d_dot = zero2 if d_dot is None else np.asarray(d_dot, dtype=float)
    g_dot = float(E_dot @ n)
    cos_dot = -float(d_dot @ n)
    delta_dot = -(g_dot * cos_a - g * cos_dot) / (cos_a * cos_a)
    k_t = tool.stiffness if c <= tool.stroke else tool.stiffness + tool.stop_stiffness
    ratio = k_t / (k_t + k_w)
    f_axis = max(0.0, f_axis + wall.damping * cos_a * cos_a * ratio * ratio * delta_dot)
    # the force along the tool axis is the axial part of the wall's normal force: f_axis = F_n cos_a
    F_n = f_axis / cos_a
    v_tip = E_dot + (l0 - c) * d_dot
    v_t = float(v_tip @ t)
    F_t = -wall.friction * F_n * math.tanh(v_t / wall.friction_velocity)
    force = F_n * n + F_t * t
    r = tip - E
    moment = float(r[0] * force[1] - r[1] * force[0])
    sensor = tool.stiffness * min(c, tool.stroke)
    return ContactState(True, delta, c, sensor, F_n, F_t, force, moment, tip, t, c > tool.stroke)
