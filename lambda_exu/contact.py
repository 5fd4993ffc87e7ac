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

The friction's axial share. The massless tip's balance along the tool axis says the spring carries
the friction's axial share ``F_t (t . d)`` as well as the normal force's::

    f = F_n c_eff,   c_eff = cos_a - s (t . d),   s = F_t / F_n = -mu tanh(v_t / v_reg),

so that the wall seen along the axis is ``k_w cos_a c_eff`` (its damping likewise) and
``F_n = f / c_eff``. ``s`` comes from the tip's tangential speed at the loaded length of a first pass
without friction, then once more at the loaded length of that pass; ``c_eff`` is bounded below by
``cos_a / 5`` (a tool that jams, ``mu |t . d| >= cos_a``, is outside this model). ``axial_friction=False``
(``PlantOptions.tool_axial_friction = False``) is the plant's tool before decision 112: the spring
carries only ``F_n cos_a`` and the friction's axial share reaches E past it. With ``mu = 0`` both are
the same. See docs/decisions/112-tool-axial-balance.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fem_data.parameters import Tool, Wall
from lambda_exu.outputs import tool_tip

__all__ = ["ContactState", "ContactFloats", "ContactLaw", "MIN_COS", "contact_force", "tool_force_from_compression"]

#: smallest ``-(d . n)`` (cosine between the tool axis and the inward normal) for which contact is evaluated
MIN_COS = 0.2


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


class ContactFloats:
    """One evaluation of :class:`ContactLaw` on Python floats (the fields the plant records and applies).

    Attributes
    ----------
    in_contact, compression, sensor_force, normal_force, moment, stop_engaged
        As in :class:`ContactState`.
    overlap : float
        ``delta`` in m; ``-inf`` when the tool is parallel to or turned away from the wall.
    friction_force : float
        Tangential force on the tip in N, along the wall tangent ``(-n_y, n_x)``.
    force, tip : (float, float)
        Force on the tip (= on E) in N and tool tip position in m.
    """

    __slots__ = ("in_contact", "overlap", "compression", "sensor_force", "normal_force", "friction_force", "force",
                 "moment", "tip", "stop_engaged")

    def __init__(self, in_contact, overlap, compression, sensor_force, normal_force, friction_force, force, moment,
                 tip, stop_engaged):
        self.in_contact = in_contact
        self.overlap = overlap
        self.compression = compression
        self.sensor_force = sensor_force
        self.normal_force = normal_force
        self.friction_force = friction_force
        self.force = force
        self.moment = moment
        self.tip = tip
        self.stop_engaged = stop_engaged


class ContactLaw:
    """The contact law (module docstring) of one tool against one wall, evaluated on Python floats.

    The one implementation of the law: the plant calls it every step, :func:`contact_force` wraps it
    for numpy 2-vectors. The wall's unit normal and point are taken once, when the law is made. See
    docs/decisions/102-contact-law-on-floats.md.

    Parameters
    ----------
    tool : Tool
        Tool parameters (k, l0, stroke, safety stop).
    wall : Wall
        The wall.
    min_cos : float
        Smallest ``-(d . n)`` for which contact is evaluated.
    axial_friction : bool
        The spring carries the friction's axial share too (the massless tip's balance; module docstring; the
        default); False: only the normal force's (the plant's tool before decision 112).
    """

    def __init__(self, tool: Tool, wall: Wall, min_cos: float = MIN_COS, axial_friction: bool = True):
        self.tool, self.wall, self.min_cos = tool, wall, min_cos
        self.axial_friction = bool(axial_friction)
        self.normal = wall.unit_normal
        self.point = wall.point
        # what a call reads, taken once (one tuple unpacked per call instead of ~15 attribute reads)
        n0, n1 = self.normal
        w0, w1 = self.point
        self._constants = (n0, n1, w0, w1, tool.free_length, tool.stiffness, tool.stroke, tool.stop_stiffness,
                           wall.stiffness, wall.damping, wall.friction, wall.friction_velocity, min_cos)

    def __call__(self, Ex: float, Ey: float, Evx: float, Evy: float, dx: float, dy: float, ddx: float,
                 ddy: float) -> ContactFloats:
        """Evaluate at the end-effector position ``Ex, Ey`` (m) and velocity ``Evx, Evy`` (m/s), the unit
        vector of the tool axis ``dx, dy`` and its time derivative ``ddx, ddy`` (1/s)."""
        n0, n1, w0, w1, l0, k, stroke, ks, k_wall, damping, mu, v_f, min_cos = self._constants
        g = (Ex - w0) * n0 + (Ey - w1) * n1
        cos_a = -(dx * n0 + dy * n1)
        if not cos_a >= min_cos:
            return ContactFloats(False, -math.inf, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), 0.0,
                                 tool_tip(Ex, Ey, dx, dy, l0), False)
        delta = l0 - g / cos_a
        if delta <= 0.0:
            return ContactFloats(False, delta, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), 0.0, tool_tip(Ex, Ey, dx, dy, l0),
                                 False)
        if self.axial_friction:
            s, c_eff, k_w, c = self._friction_share(Evx, Evy, dx, dy, ddx, ddy, cos_a, delta)
        else:  # the normal force's axial share only: f_axis = F_n cos_a
            s, c_eff = None, cos_a
            k_w = k_wall * cos_a * c_eff
            c = _compression(k_w, delta, k, ks, stroke)
        f_axis = k_w * (delta - c)
        lc = l0 - c
        tip_x, tip_y = tool_tip(Ex, Ey, dx, dy, lc)
        # damping through the series connection, on the overlap rate
        g_dot = Evx * n0 + Evy * n1
        cos_dot = -(ddx * n0 + ddy * n1)
        delta_dot = -(g_dot * cos_a - g * cos_dot) / (cos_a * cos_a)
        k_t = k if c <= stroke else k + ks
        ratio = k_t / (k_t + k_w)
        f_axis = max(0.0, f_axis + damping * cos_a * c_eff * ratio * ratio * delta_dot)
        # the force along the tool axis: f_axis = F_n c_eff
        F_n = f_axis / c_eff
        if s is None:
            # friction against the tip's velocity along the tangent t = (-n1, n0)
            v_t = (Evx + lc * ddx) * -n1 + (Evy + lc * ddy) * n0
            F_t = -mu * F_n * math.tanh(v_t / v_f)
        else:
            F_t = s * F_n
        fx, fy = F_n * n0 + F_t * -n1, F_n * n1 + F_t * n0
        rx, ry = tip_x - Ex, tip_y - Ey
        sensor = k * min(c, stroke)
        return ContactFloats(True, delta, c, sensor, F_n, F_t, (fx, fy), rx * fy - ry * fx, (tip_x, tip_y),
                             c > stroke)

    def _friction_share(self, Evx, Evy, dx, dy, ddx, ddy, cos_a, delta) -> tuple[float, float, float, float]:
        """With ``axial_friction``: the friction's ratio ``s = F_t / F_n``, ``c_eff = cos_a − s (t · d)`` (module
        docstring), the wall's stiffness along the axis ``k_w`` and the compression ``c`` that go with them; ``s``
        from the tip's tangential speed at the loaded length of a first pass without friction, then once more at
        the loaded length of that pass."""
        n0, n1, w0, w1, l0, k, stroke, ks, k_wall, damping, mu, v_f, min_cos = self._constants
        td = -n1 * dx + n0 * dy  # t . d, t = (-n1, n0)
        k_w = k_wall * cos_a * cos_a
        c = k_w * delta / (k + k_w)  # the first pass, without friction
        for _ in range(2):
            lc = l0 - c
            s = -mu * math.tanh(((Evx + lc * ddx) * -n1 + (Evy + lc * ddy) * n0) / v_f)
            c_eff = max(cos_a - s * td, 0.2 * cos_a)
            k_w = k_wall * cos_a * c_eff
            c = _compression(k_w, delta, k, ks, stroke)
        return s, c_eff, k_w, c


def _compression(k_w: float, delta: float, k: float, ks: float, stroke: float) -> float:
    """Series springs: the tool's compression ``c`` with ``k_tool(c) = k_w (delta − c)`` (closed form per branch:
    the spring alone, or beyond ``stroke`` with the safety stop ``ks`` in parallel)."""
    c = k_w * delta / (k + k_w)
    if c > stroke:
        c = (k_w * delta + ks * stroke) / (k + ks + k_w)
    return c


def contact_force(
    tool: Tool,
    wall: Wall | None,
    E: np.ndarray,
    E_dot: np.ndarray,
    d: np.ndarray,
    d_dot: np.ndarray | None = None,
    min_cos: float = MIN_COS,
    axial_friction: bool = True,
) -> ContactState:
    """Evaluate tool and wall at the end-effector state (:class:`ContactLaw` on 2-vectors).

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
    axial_friction : bool
        As in :class:`ContactLaw`.

    Returns
    -------
    ContactState
    """
    Ex, Ey = np.asarray(E, dtype=float).reshape(2).tolist()
    dx, dy = np.asarray(d, dtype=float).reshape(2).tolist()
    if wall is None:
        zero2 = np.zeros(2)
        tip = np.array(tool_tip(Ex, Ey, dx, dy, tool.free_length))
        return ContactState(False, -math.inf, 0.0, 0.0, 0.0, 0.0, zero2, 0.0, tip, zero2, False)
    Evx, Evy = np.asarray(E_dot, dtype=float).reshape(2).tolist()
    ddx, ddy = (0.0, 0.0) if d_dot is None else np.asarray(d_dot, dtype=float).reshape(2).tolist()
    law = ContactLaw(tool, wall, min_cos, axial_friction)
    c = law(Ex, Ey, Evx, Evy, dx, dy, ddx, ddy)
    n0, n1 = law.normal
    return ContactState(c.in_contact, c.overlap, c.compression, c.sensor_force, c.normal_force, c.friction_force,
                        np.array(c.force), c.moment, np.array(c.tip), np.array([-n1, n0]), c.stop_engaged)
