"""Second-order (foreshortening) kinematics and forces of the flexible model's bent long link.

Provides :class:`Foreshortening` (the link's foreshortening coefficients from the controller's own FE mode,
:func:`foreshortening`), :func:`tip_correction` (what E moves by at second order in ``q_e``) and
:func:`second_order_force` (the generalized force the shortening adds to the q_e row of eq. 5).

The flexible model (:mod:`control.models`) is linear in the elastic coordinate: in the chord frame A→C the
mode moves the link's points transversally only (``u_x = 0``), so bending leaves the chord length |AC| = ``a``
and E's coordinate along the chord at ``L``. A bent link whose axis does not stretch (its axial stiffness is
``EA``; the bending strain is what the gauges read) draws its points toward A along the chord by

    Δx(x) = −½ q_e² κ(x),        κ(x) = ∫₀ˣ φ'(ξ)² dξ   (φ the mode normalized to u_y(E) = 1, slope φ' in the
                                                          chord frame, 1/m)

to second order in ``q_e``. For E this is ``−½ κ_E q_e²`` along the chord, and the chord shortens by
``½ κ_C q_e²``, which the loop closure turns into a change of the link's angle. Both coefficients are integrals
of the controller's own FE mode shape (what the lab's nominal FE model gives): κ_E = 3.14 1/m, κ_C = 0.148 1/m
for the nominal link (3.14 / 0.147 with 1.2 mm thick links: the shape, not the stiffness, sets them); at
``q_e`` = 34 mm (the nominal line-fast's peak) E moves 1.8 mm, at 64 mm (links 1.2 mm thick) 6.4 mm, more than
the tip tolerance (docs/decisions/504-line-residual-any-robot.md).

:func:`tip_correction` returns ``E₂ − E₁`` for carriage positions ``(s1, s2)`` and ``q_e``: E with the
foreshortening (chord ``a − ½κ_C q_e²``, E at ``L − ½κ_E q_e²`` along it, the same loop closure
:func:`lambda_exu.kinematics.loop_angles`) minus E of the linear model.

The shortening also does work: a virtual ``δq_e`` moves every mass point by ``−κ(x) q_e δq_e`` along the chord
``e₁`` and joint C by ``−κ_C q_e δq_e e₁``. With the rigid acceleration of the link's points,
``r̈(x) = Ä + α̈₁ x e₁⊥ − α̇₁² x e₁`` (A = (s1, 0)), and the force ``λ`` the short link exerts on the long link at
C (eq. 1a's ``Cᵀλ``, ``c = r_C,long − r_C,short``), the generalized force on ``q_e`` is, to second order,

    Q_e = q_e [ m_κ (Ä·e₁) − m_κx α̇₁² ] − κ_C q_e (λ·e₁),     m_κ = ∫ κ dm,  m_κx = ∫ κ x dm

(the link pushed along its chord bends more, the spin stiffens it, a compressed span A–C softens it:
geometric stiffness the linear model does not have). ``m_κ, m_κx`` are the FE mass matrix (payloads included)
applied to the axial fields ``κ(x)`` and ``κ(x) x``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from fem_data.parameters import RobotParameters
from lambda_exu.kinematics import loop_angles

__all__ = ["Foreshortening", "foreshortening", "tip_correction", "second_order_force", "joint_force", "GEOMETRIES"]

#: the flexible model's tip kinematics (``PositionOptions.geometry``): ``"linear"`` the model's own (first order
#: in q_e), ``"foreshortening"`` with the second-order shortening of the bent link along its chord (its
#: displacement of the tip and its generalized force)
GEOMETRIES = ("linear", "foreshortening")

#: Gauss-Legendre points per element for κ (φ' is a quadratic per Euler-Bernoulli element: φ'² a quartic,
#: exact with 3 points)
_GAUSS_POINTS = 3


@dataclass(frozen=True)
class Foreshortening:
    """Foreshortening coefficients of the long link's first mode (A pinned, C pinned transversally).

    Attributes
    ----------
    kappa_C, kappa_E : float
        ``κ = ∫₀ˣ φ'² dx`` at C and at E in 1/m (φ normalized to a unit tip deflection): the chord shortens by
        ``½ κ_C q_e²`` and E moves toward A along the chord by ``½ κ_E q_e²`` (m).
    m_kappa, m_kappa_x : float
        ``∫ κ dm`` in kg/m and ``∫ κ x dm`` in kg (x from A), payloads included.
    a, L, b : float
        A→C and A→E along the undeformed long link, and the short link B→C, in m.
    u_C, u_E : (float, float)
        The mode's own (linear) displacement of C and E in the chord frame per m of ``q_e``.
    """

    kappa_C: float
    kappa_E: float
    m_kappa: float
    m_kappa_x: float
    a: float
    L: float
    b: float
    u_C: tuple[float, float]
    u_E: tuple[float, float]


def _kappa(fe, phi: np.ndarray, x_end: float) -> float:
    """``∫₀^x_end φ'(x)² dx`` for the nodal mode ``phi`` of ``fe``: Gauss quadrature per element of the slope of
    the axis (the derivative of the interpolated ``u_y``, central differences of the element's cubic)."""
    xs = np.asarray(fe.x_nodes, dtype=float)
    g, w = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
    total = 0.0
    for x0, x1 in zip(xs[:-1], xs[1:], strict=True):
        if x0 >= x_end:
            break
        hi = min(x1, x_end)
        half, mid = 0.5 * (hi - x0), 0.5 * (hi + x0)
        h = 1e-6 * (x1 - x0)
        for gi, wi in zip(g, w, strict=True):
            x = mid + half * gi
            slope = (fe.displacement_rows(min(x + h, x1))[1] @ phi
                     - fe.displacement_rows(max(x - h, x0))[1] @ phi) / (min(x + h, x1) - max(x - h, x0))
            total += wi * half * slope * slope
    return float(total)


@functools.lru_cache(maxsize=16)
def foreshortening(robot: RobotParameters) -> Foreshortening:
    """The foreshortening coefficients of ``robot``'s long link, from the controller's FE mode
    (:func:`control.models.long_link_mode`, payloads included; cached per robot)."""
    from control.models import long_link_mode
    from fem_data.beam import link_fe

    mode = long_link_mode(robot)
    fe = link_fe(robot, "long", payload=True)
    a = float(robot.joint_c.position_on_long)
    axial = np.zeros(fe.n_dof)   # the axial field κ(x) (u_x at the nodes)
    moment = np.zeros(fe.n_dof)  # κ(x) x
    for i, x in enumerate(fe.x_nodes):
        axial[3 * i] = _kappa(fe, mode.phi, float(x))
        moment[3 * i] = axial[3 * i] * float(x)
    ones = np.zeros(fe.n_dof)
    ones[0::3] = 1.0
    return Foreshortening(
        kappa_C=_kappa(fe, mode.phi, a), kappa_E=_kappa(fe, mode.phi, float(fe.length)),
        m_kappa=float(ones @ (fe.M @ axial)), m_kappa_x=float(ones @ (fe.M @ moment)), a=a,
        L=float(robot.long_link.length), b=float(robot.short_link.length),
        u_C=(float(mode.u_C[0]), float(mode.u_C[1])), u_E=(float(mode.u_E[0]), float(mode.u_E[1])))


def _tip(f: Foreshortening, s1: float, s2: float, q_e: float, shorten: float) -> tuple[float, float]:
    """E for carriages ``(s1, s2)`` and ``q_e``; ``shorten`` 0 (linear) or 1 (with the foreshortening)."""
    ax = f.a + f.u_C[0] * q_e - shorten * 0.5 * f.kappa_C * q_e * q_e
    ay = f.u_C[1] * q_e
    g1 = loop_angles(s1, s2, math.hypot(ax, ay), f.b)[0]
    alpha1 = g1 - math.atan2(ay, ax)
    ex = f.L + f.u_E[0] * q_e - shorten * 0.5 * f.kappa_E * q_e * q_e
    ey = f.u_E[1] * q_e
    c, s = math.cos(alpha1), math.sin(alpha1)
    return s1 + c * ex - s * ey, s * ex + c * ey


def tip_correction(f: Foreshortening, s1: float, s2: float, q_e: float) -> np.ndarray:
    """``E₂ − E₁`` in m, shape (2,): E with the foreshortening minus E of the linear model, at carriages
    ``(s1, s2)`` (m) and elastic coordinate ``q_e`` (m) (module docstring)."""
    x2, y2 = _tip(f, s1, s2, q_e, 1.0)
    x1, y1 = _tip(f, s1, s2, q_e, 0.0)
    return np.array([x2 - x1, y2 - y1])




def second_order_force(f: Foreshortening, q: np.ndarray, q_dot: np.ndarray, q_i_ddot, M: np.ndarray,
                       f_model: np.ndarray, C: np.ndarray, J_c: np.ndarray, b_dd: np.ndarray) -> float:
    """``Q_e`` of the module docstring in N, at one state of the flexible model.

    Parameters
    ----------
    f : Foreshortening
    q, q_dot : ndarray, shape (5,)
        ``[s1, s2, q_e, α1, α2]`` and their rates (m, rad, m/s, rad/s).
    q_i_ddot : array_like, shape (3,)
        ``[s̈1, s̈2, q̈_e]`` in m/s².
    M, f_model, C, J_c, b_dd : ndarray
        The model's terms there (:class:`control.models.ModelTerms`: ``M``, ``f``, ``C``, ``J_c``, ``b_dd``),
        from which the joint force follows (:func:`joint_force`, ``q̈ = J_c q̈_i + b''``).
    """
    q_ddot = J_c @ np.asarray(q_i_ddot, dtype=float) + b_dd
    lam = joint_force(q_ddot, M, f_model, C)
    c1, s1 = math.cos(q[3]), math.sin(q[3])
    q_e = float(q[2])
    inertial = q_e * (f.m_kappa * q_ddot[0] * c1 - f.m_kappa_x * q_dot[3] ** 2)
    return float(inertial - f.kappa_C * q_e * (lam[0] * c1 + lam[1] * s1))


def joint_force(q_ddot: np.ndarray, M: np.ndarray, f_model: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The loop-closure force ``λ`` of eq. (1a), ``M q̈ = f + B u + Cᵀ λ``, from the rows of α1 and α2 (no input
    acts on them): ``λ = C_d⁻ᵀ (M_d q̈ − f_d)``, in N (the force of the short link on the long link at C, for
    ``c = r_C,long − r_C,short``), shape (2,). ``q_ddot``: the full ``q̈`` (5,)."""
    return np.linalg.solve(C[:, 3:5].T, M[3:5] @ np.asarray(q_ddot, dtype=float) - f_model[3:5])
