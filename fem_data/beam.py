"""Planar beam finite elements of the λ-robot's links.

Two-node elements with three DOFs per node, ordered ``(ux, uy, rz)`` per node and
nodes in order along the link, so node ``i`` owns DOFs ``3 i .. 3 i + 2``:

* axial: linear shape functions, stiffness ``EA``;
* bending, Euler-Bernoulli (default): cubic Hermite shape functions, ``rz = v'``;
* bending, Timoshenko (``formulation="timoshenko"``): the interdependent interpolation
  element (Friedman & Kosmatka 1993), exact for static end loads, with the shear
  parameter ``Phi = 12 EI / (kappa G A Le^2)`` per element; ``rz`` is the section
  rotation and ``Phi = 0`` recovers Euler-Bernoulli.

The mass matrix is consistent and includes the rotary inertia of the section,
``M = rho A ∫ (N_u^T N_u + N_v^T N_v) dx + rho I ∫ N_θ^T N_θ dx`` (``N_θ = N_v'`` for
Euler-Bernoulli), integrated exactly by 4-point Gauss quadrature. It is therefore the
mass of the material points ``u_p = u + θ × r_p`` of the strip, which is what the
point cloud of :mod:`reduction.bridge` reproduces exactly. Payloads (bracket,
end-effector) are rigid bodies at a node: mass on ``ux``, ``uy``, ``Jz`` on ``rz``.

Coordinates are those of the link frame: ``x`` along the undeformed link from its
start node (joint A for the long link, joint B for the short link), ``y`` in the
robot's plane, ``z`` out of plane. SI units throughout. This module knows nothing of
Exudyn.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from fem_data.errors import ParameterError
from fem_data.parameters import MAX_ELEMENTS, Material, RobotParameters, Section

__all__ = [
    "DOF_NAMES",
    "GAUSS_XI",
    "GAUSS_W",
    "FORMULATIONS",
    "FrozenMap",
    "Payload",
    "BeamFE",
    "link_fe",
    "link_description",
    "mesh_nodes",
    "assemble_beam",
    "element_shape_functions",
    "beam_rows",
    "shear_parameters",
    "analytic_eb_beta_l",
    "analytic_eb_frequencies_hz",
]

#: DOF names of a node, in storage order
DOF_NAMES: tuple[str, str, str] = ("ux", "uy", "rz")
#: accepted bending formulations
FORMULATIONS: tuple[str, str] = ("euler-bernoulli", "timoshenko")

# 4-point Gauss-Legendre rule on [0, 1]: exact for polynomials up to degree 7 (the mass integrands are degree 6)
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(4)
#: Gauss points on [0, 1], shape (4,)
GAUSS_XI: np.ndarray = 0.5 * (_GAUSS_X + 1.0)
#: Gauss weights on [0, 1], shape (4,), sum 1
GAUSS_W: np.ndarray = 0.5 * _GAUSS_W


class FrozenMap(Mapping):
    """A small read-only, picklable mapping (``dict`` underneath, no setters)."""

    __slots__ = ("_data",)

    def __init__(self, data: Mapping | Iterator | Sequence = ()):
        object.__setattr__(self, "_data", dict(data))

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"

    def __setattr__(self, name, value):
        raise AttributeError("FrozenMap is read-only")

    def __reduce__(self):
        return (FrozenMap, (self._data,))


@dataclass(frozen=True, eq=False)
class Payload:
    """A rigid body attached to a beam node.

    Attributes
    ----------
    name : str
        What it is, e.g. ``"bracket C"``.
    node : int
        Index of the node it sits on.
    mass : float
        Mass in kg (on ``ux`` and ``uy``).
    Jz : float
        Rotary inertia about z through the node in kg m^2 (on ``rz``).
    """

    name: str
    node: int
    mass: float
    Jz: float


def element_shape_functions(xi: np.ndarray | float, length: float | np.ndarray, phi: float | np.ndarray = 0.0
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shape functions of one element at local coordinates ``xi`` in [0, 1].

    Parameters
    ----------
    xi : float or ndarray, shape (q,)
        Local coordinate ``x / Le``.
    length : float or ndarray, shape (ne,)
        Element length ``Le`` in m; an array evaluates ``ne`` elements at once (outputs get a leading axis).
    phi : float or ndarray, shape (ne,)
        Timoshenko shear parameter ``12 EI / (kappa G A Le^2)``; 0 for Euler-Bernoulli.

    Returns
    -------
    N_u : ndarray, shape (q, 2) or (ne, q, 2)
        Axial displacement per ``(ux1, ux2)``.
    N_v : ndarray, shape (q, 4)
        Transverse displacement per ``(uy1, rz1, uy2, rz2)``.
    N_theta : ndarray, shape (q, 4)
        Section rotation (= ``v'`` for Euler-Bernoulli) per ``(uy1, rz1, uy2, rz2)``, in 1/m for the
        translational and - for the rotational entries.
    N_kappa : ndarray, shape (q, 4)
        Bending curvature ``θ'`` (= ``v''`` for Euler-Bernoulli) per ``(uy1, rz1, uy2, rz2)``.
    """
    x = np.atleast_1d(np.asarray(xi, dtype=float))
    L = np.asarray(length, dtype=float)[..., None]  # (1,) or (ne, 1): broadcasts against x (q,)
    phi = np.asarray(phi, dtype=float)[..., None] * np.ones_like(L)
    c = 1.0 / (1.0 + phi)
    one = np.ones_like(L * x)
    x = x * one
    x2, x3 = x * x, x * x * x
    N_u = np.stack([1.0 - x, x], axis=-1)
    N_v = np.stack([
        c * (2 * x3 - 3 * x2 - phi * x + 1 + phi),
        c * L * (x3 - (2 + phi / 2) * x2 + (1 + phi / 2) * x),
        c * (-2 * x3 + 3 * x2 + phi * x),
        c * L * (x3 - (1 - phi / 2) * x2 - (phi / 2) * x),
    ], axis=-1)
    N_theta = np.stack([
        c * 6.0 / L * (x2 - x),
        c * (3 * x2 - (4 + phi) * x + 1 + phi),
        -c * 6.0 / L * (x2 - x),
        c * (3 * x2 - (2 - phi) * x),
    ], axis=-1)
    N_kappa = np.stack([
        c * 6.0 / L**2 * (2 * x - 1),
        c / L * (6 * x - (4 + phi)),
        -c * 6.0 / L**2 * (2 * x - 1),
        c / L * (6 * x - (2 - phi)),
    ], axis=-1)
    return N_u, N_v, N_theta, N_kappa


def _element_matrices(Le: np.ndarray, phi: np.ndarray, EA: float, EI: float, rhoA: float, rhoI: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Element mass and stiffness, shape (ne, 6, 6), DOF order (ux1, uy1, rz1, ux2, uy2, rz2)."""
    Le = np.asarray(Le, dtype=float)
    phi = np.asarray(phi, dtype=float)
    N_u, N_v, N_t, _ = element_shape_functions(GAUSS_XI, Le, phi)  # (ne, q, k)
    w = GAUSS_W[None, :] * Le[:, None]
    Mu = rhoA * np.einsum("eq,eqi,eqj->eij", w, N_u, N_u)
    Mb = rhoA * np.einsum("eq,eqi,eqj->eij", w, N_v, N_v) + rhoI * np.einsum("eq,eqi,eqj->eij", w, N_t, N_t)
    L = Le[:, None, None]
    p = phi[:, None, None]
    one = np.ones_like(L)
    Kb = EI / ((1.0 + p) * L**3) * np.concatenate([
        np.concatenate([12 * one, 6 * L, -12 * one, 6 * L], axis=2),
        np.concatenate([6 * L, (4 + p) * L**2, -6 * L, (2 - p) * L**2], axis=2),
        np.concatenate([-12 * one, -6 * L, 12 * one, -6 * L], axis=2),
        np.concatenate([6 * L, (2 - p) * L**2, -6 * L, (4 + p) * L**2], axis=2),
    ], axis=1)
    Ku = (EA / L) * np.array([[1.0, -1.0], [-1.0, 1.0]])
    iu, ib = [0, 3], [1, 2, 4, 5]
    ne = Le.size
    Me = np.zeros((ne, 6, 6))
    Ke = np.zeros((ne, 6, 6))
    Me[:, [[i] for i in iu], iu] = Mu
    Me[:, [[i] for i in ib], ib] = Mb
    Ke[:, [[i] for i in iu], iu] = Ku
    Ke[:, [[i] for i in ib], ib] = Kb
    return Me, Ke


def shear_parameters(element_lengths: np.ndarray, section: Section, material: Material, formulation: str) -> np.ndarray:
    """Timoshenko shear parameter ``Phi = 12 EI / (kappa G A Le^2)`` per element (zeros for Euler-Bernoulli)."""
    Le = np.asarray(element_lengths, dtype=float)
    if formulation == "euler-bernoulli":
        return np.zeros_like(Le)
    kGA = section.shear_factor * material.G * section.area
    return 12.0 * material.E * section.I_bending / (kGA * Le**2)


def assemble_beam(x_nodes: np.ndarray, section: Section, material: Material, formulation: str = "euler-bernoulli",
                  payloads: Sequence[Payload] = (), rotary_inertia: bool = True) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Assemble the sparse mass and stiffness matrices of a straight planar beam.

    Parameters
    ----------
    x_nodes : ndarray, shape (n,)
        Node positions along the beam in m, strictly increasing.
    section, material : Section, Material
        Cross-section and material.
    formulation : str
        ``"euler-bernoulli"`` or ``"timoshenko"``.
    payloads : sequence of Payload
        Rigid bodies lumped at nodes.
    rotary_inertia : bool
        Include the section's rotary inertia ``rho I`` (default True; False gives the classical
        Euler-Bernoulli mass, used to check against textbook frequencies).

    Returns
    -------
    M, K : scipy.sparse.csr_matrix, shape (3n, 3n)
        Mass in kg (kg m^2 on rotations) and stiffness in N/m (N m/rad on rotations).
    """
    x = np.asarray(x_nodes, dtype=float)
    n = x.size
    Le = np.diff(x)
    phis = shear_parameters(Le, section, material, formulation)
    EA = material.E * section.area
    EI = material.E * section.I_bending
    rhoA = material.rho * section.area
    rhoI = material.rho * section.I_bending if rotary_inertia else 0.0
    Me, Ke = _element_matrices(Le, phis, EA, EI, rhoA, rhoI)
    idx = 3 * np.arange(n - 1)[:, None] + np.arange(6)[None, :]  # (ne, 6)
    rows = [np.repeat(idx, 6, axis=1).ravel()]
    cols = [np.tile(idx, (1, 6)).ravel()]
    mv, kv = [Me.ravel()], [Ke.ravel()]
    for p in payloads:
        rows.append(np.array([3 * p.node, 3 * p.node + 1, 3 * p.node + 2]))
        cols.append(rows[-1])
        mv.append(np.array([p.mass, p.mass, p.Jz]))
        kv.append(np.zeros(3))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    M = sp.coo_matrix((np.concatenate(mv), (r, c)), shape=(3 * n, 3 * n)).tocsr()
    K = sp.coo_matrix((np.concatenate(kv), (r, c)), shape=(3 * n, 3 * n)).tocsr()
    M.sum_duplicates()
    K.sum_duplicates()
    return M, K


def mesh_nodes(key_points: Sequence[float], elements: int, name: str = "elements") -> np.ndarray:
    """Node positions with a node at every key point and element sizes as uniform as possible.

    Elements are distributed over the segments between key points by repeatedly giving one
    more element to the segment with the largest current element size, which minimises the
    largest element (an exactly uniform mesh whenever one exists for ``elements``).

    Parameters
    ----------
    key_points : sequence of float
        Positions in m that must be nodes; the first is 0, the last the length.
    elements : int
        Number of elements.
    name : str
        Parameter name used in the error message.

    Returns
    -------
    ndarray, shape (elements + 1,)
        Node positions in m.

    Raises
    ------
    ParameterError
        If ``elements`` is smaller than the number of segments (or 2).
    """
    pts = np.unique(np.round(np.asarray(key_points, dtype=float), 12))
    seg = np.diff(pts)
    minimum = max(2, seg.size)
    if (isinstance(elements, bool) or not isinstance(elements, (int, np.integer)) or elements < minimum
            or elements > MAX_ELEMENTS):
        raise ParameterError(name, elements, f"an integer >= {minimum} and <= {MAX_ELEMENTS} (one element per "
                                             f"segment between the key "
                                             f"points {[float(p) for p in pts]} m, and at least 2)")
    counts = np.ones(seg.size, dtype=int)
    for _ in range(int(elements) - seg.size):
        sizes = seg / counts
        counts[int(np.argmax(sizes - 1e-12 * np.arange(seg.size)))] += 1
    nodes = [pts[:1]]
    for s, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
        nodes.append(np.linspace(a, b, counts[s] + 1)[1:])
    return np.concatenate(nodes)


def beam_rows(x_nodes: np.ndarray, shear_phi: np.ndarray, x: float) -> np.ndarray:
    """Axis quantities at ``x`` as linear functionals of the beam DOF vector.

    Parameters
    ----------
    x_nodes : ndarray, shape (n,)
        Node positions in m.
    shear_phi : ndarray, shape (n - 1,)
        Timoshenko shear parameter per element (zeros for Euler-Bernoulli).
    x : float
        Position along the beam in m, in ``[0, x_nodes[-1]]``.

    Returns
    -------
    ndarray, shape (4, 3n)
        Rows: axial displacement ``u_x`` (m), transverse displacement ``u_y`` (m), section rotation
        ``θ`` (rad) and bending curvature ``θ'`` (1/m, = ``v''`` for Euler-Bernoulli), per unit DOF.
        At an interior node the mean of the two adjacent elements is taken (only the curvature
        differs between them).
    """
    xn = np.asarray(x_nodes, dtype=float)
    n = xn.size
    length = xn[-1] - xn[0]
    x = float(x)
    tol = 1e-9 * length
    if not xn[0] - tol <= x <= xn[-1] + tol:
        raise ParameterError("x", x, f"in [{xn[0]:g}, {xn[-1]:g}] m")
    ne = n - 1
    j = int(np.argmin(np.abs(xn - x)))
    if abs(xn[j] - x) <= tol:
        hits = ([(j - 1, 1.0)] if j > 0 else []) + ([(j, 0.0)] if j < ne else [])
    else:
        e = int(np.clip(np.searchsorted(xn, x) - 1, 0, ne - 1))
        hits = [(e, (x - xn[e]) / (xn[e + 1] - xn[e]))]
    rows = np.zeros((4, 3 * n))
    for e, xi in hits:
        N_u, N_v, N_t, N_k = element_shape_functions(xi, xn[e + 1] - xn[e], float(shear_phi[e]))
        a = 3 * e + np.array([0, 3])
        b = 3 * e + np.array([1, 2, 4, 5])
        w = 1.0 / len(hits)
        rows[0, a] += w * N_u[0]
        rows[1, b] += w * N_v[0]
        rows[2, b] += w * N_t[0]
        rows[3, b] += w * N_k[0]
    return rows


@dataclass(frozen=True, eq=False)
class BeamFE:
    """Finite-element model of one link (immutable).

    Attributes
    ----------
    name : str
        ``"long"`` or ``"short"``.
    length : float
        Link length in m.
    x_nodes : ndarray, shape (n,)
        Node positions from the link's start (A for the long link, B for the short one) in m.
    M, K : scipy.sparse.csr_matrix, shape (3n, 3n)
        Mass (payloads included) and stiffness matrices; DOFs ``(ux, uy, rz)`` per node.
    node_sets : Mapping[str, int]
        Named nodes: long ``A, C, E, G1, G2, G3`` (gauges), short ``B, C``.
    payloads : tuple of Payload
        Rigid bodies included in ``M``.
    section : Section
    material : Material
    formulation : str
        ``"euler-bernoulli"`` or ``"timoshenko"``.
    n_elements : int
        Number of elements.
    gauge_positions : tuple of float
        Strain-gauge positions on this link in m (empty for the short link).
    rotary_inertia : bool
        Whether ``M`` contains the section's rotary inertia.
    """

    name: str
    length: float
    x_nodes: np.ndarray
    M: sp.csr_matrix
    K: sp.csr_matrix
    node_sets: Mapping[str, int]
    payloads: tuple[Payload, ...]
    section: Section
    material: Material
    formulation: str
    n_elements: int
    gauge_positions: tuple[float, ...] = ()
    rotary_inertia: bool = True

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(self.x_nodes.size)

    @property
    def n_dof(self) -> int:
        """Number of DOFs, ``3 n_nodes``."""
        return 3 * self.n_nodes

    @property
    def element_lengths(self) -> np.ndarray:
        """Element lengths in m, shape (n_elements,)."""
        return np.diff(self.x_nodes)

    @property
    def shear_phi(self) -> np.ndarray:
        """Timoshenko shear parameter per element, shape (n_elements,) (zeros for Euler-Bernoulli)."""
        return shear_parameters(self.element_lengths, self.section, self.material, self.formulation)

    @property
    def EI(self) -> float:
        """Bending stiffness in N m^2."""
        return self.material.E * self.section.I_bending

    @property
    def EA(self) -> float:
        """Axial stiffness in N."""
        return self.material.E * self.section.area

    @property
    def rhoA(self) -> float:
        """Mass per length of the bare strip in kg/m."""
        return self.material.rho * self.section.area

    def node(self, node_or_name: int | str) -> int:
        """Node index of a node name (``"A"``, ``"C"``, ...) or an index (checked)."""
        if isinstance(node_or_name, str):
            if node_or_name not in self.node_sets:
                raise ParameterError("node", node_or_name, f"one of {sorted(self.node_sets)} of the {self.name} link")
            return int(self.node_sets[node_or_name])
        i = int(node_or_name)
        if not 0 <= i < self.n_nodes:
            raise ParameterError("node", node_or_name, f"an index in [0, {self.n_nodes - 1}]")
        return i

    def dof(self, node_or_name: int | str, dof: str) -> int:
        """Global DOF index of ``dof`` (``"ux"``, ``"uy"`` or ``"rz"``) at a node."""
        if dof not in DOF_NAMES:
            raise ParameterError("dof", dof, f"one of {DOF_NAMES}")
        return 3 * self.node(node_or_name) + DOF_NAMES.index(dof)

    def curvature_row(self, x: float) -> np.ndarray:
        """Bending curvature at ``x`` as a linear functional of the DOF vector.

        ``v''(x)`` for Euler-Bernoulli, ``θ'(x)`` (moment / EI) for Timoshenko, in 1/m per unit DOF;
        at a node the mean of the two adjacent elements. Shape (3n,).
        """
        return beam_rows(self.x_nodes, self.shear_phi, x)[3]

    def slope_row(self, x: float) -> np.ndarray:
        """Section rotation ``θ(x)`` (= ``v'`` for Euler-Bernoulli) as a linear functional, shape (3n,)."""
        return beam_rows(self.x_nodes, self.shear_phi, x)[2]

    def displacement_rows(self, x: float) -> np.ndarray:
        """Axis displacement ``(u_x, u_y)`` at ``x`` as linear functionals, shape (2, 3n), in m per unit DOF."""
        return beam_rows(self.x_nodes, self.shear_phi, x)[:2]

    def rigid_body_modes(self) -> np.ndarray:
        """Rigid-body motions: translation x, translation y, rotation about the start node; shape (3n, 3)."""
        R = np.zeros((self.n_dof, 3))
        R[0::3, 0] = 1.0
        R[1::3, 1] = 1.0
        R[1::3, 2] = self.x_nodes
        R[2::3, 2] = 1.0
        return R

    def description(self) -> dict[str, Any]:
        """Everything that defines this FE model as plain data (for hashing)."""
        return _describe(self.name, self.length, self.x_nodes, self.node_sets, self.payloads, self.section,
                         self.material, self.formulation, self.gauge_positions, self.rotary_inertia)


def _describe(name, length, x_nodes, node_sets, payloads, section, material, formulation, gauges, rotary):
    return {
        "link": name,
        "length": float(length),
        "x_nodes": [float(v) for v in x_nodes],
        "node_sets": {k: int(v) for k, v in sorted(node_sets.items())},
        "payloads": [[p.name, int(p.node), float(p.mass), float(p.Jz)] for p in payloads],
        "section": [float(section.thickness), float(section.height), float(section.shear_factor)],
        "material": [float(material.E), float(material.nu), float(material.rho)],
        "formulation": formulation,
        "gauge_positions": [float(g) for g in gauges],
        "rotary_inertia": bool(rotary),
    }


def _link_layout(robot: RobotParameters, link: str, elements: int | None, payload: bool, formulation: str):
    if link not in ("long", "short"):
        raise ParameterError("link", link, "'long' or 'short'")
    if formulation not in FORMULATIONS:
        raise ParameterError("formulation", formulation, f"one of {FORMULATIONS}")
    if link == "long":
        par = robot.long_link
        L = par.length
        gauges = tuple(robot.sensors.gauge_positions)
        named = {"A": 0.0, "C": robot.joint_c.position_on_long, "E": L}
        named.update({f"G{i + 1}": g for i, g in enumerate(gauges)})
    else:
        par = robot.short_link
        L = par.length
        gauges = ()
        named = {"B": 0.0, "C": L}
    n_el = par.elements if elements is None else elements
    x = mesh_nodes(list(named.values()), n_el, f"{link}_link.elements")
    node_sets = {k: int(np.argmin(np.abs(x - v))) for k, v in named.items()}
    pay: list[Payload] = []
    if payload and link == "long":
        jc, ee = robot.joint_c, robot.end_effector
        if jc.bracket_mass > 0 or jc.bracket_Jz > 0:
            pay.append(Payload("bracket C", node_sets["C"], float(jc.bracket_mass), float(jc.bracket_Jz)))
        if ee.mass > 0 or ee.Jz > 0:
            pay.append(Payload("end-effector E", node_sets["E"], float(ee.mass), float(ee.Jz)))
    return par, L, x, node_sets, tuple(pay), gauges


def link_description(robot: RobotParameters, link: str = "long", elements: int | None = None, payload: bool = True,
                     formulation: str = "euler-bernoulli", rotary_inertia: bool = True) -> dict[str, Any]:
    """Plain-data description of what :func:`link_fe` would build (mesh, payloads, ...), without assembling.

    Same arguments as :func:`link_fe`; used as the FE part of a cache key.
    """
    par, L, x, node_sets, pay, gauges = _link_layout(robot, link, elements, payload, formulation)
    return _describe(link, L, x, node_sets, pay, par.section, par.material, formulation, gauges, rotary_inertia)


def link_fe(robot: RobotParameters, link: str = "long", elements: int | None = None, payload: bool = True,
            formulation: str = "euler-bernoulli", *, rotary_inertia: bool = True) -> BeamFE:
    """Finite-element model of the long or short link.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    link : {"long", "short"}
        Which link.
    elements : int or None
        Number of elements; default ``robot.long_link.elements`` / ``robot.short_link.elements``.
        Nodes sit at every key point (long: A, gauges, C, E; short: B, C).
    payload : bool
        Add the rigid bodies: long link bracket at C and end-effector at E; the short link has none.
        ``False`` gives the bare strip.
    formulation : {"euler-bernoulli", "timoshenko"}
        Bending theory.
    rotary_inertia : bool, keyword-only
        Include the section's rotary inertia in ``M`` (default True).

    Returns
    -------
    BeamFE

    Raises
    ------
    ParameterError
        Unknown link or formulation, or too few elements (names ``<link>_link.elements`` and the limit).
    """
    par, L, x, node_sets, pay, gauges = _link_layout(robot, link, elements, payload, formulation)
    M, K = assemble_beam(x, par.section, par.material, formulation, pay, rotary_inertia)
    for a in (x, M.data, K.data):
        a.setflags(write=False)
    return BeamFE(name=link, length=float(L), x_nodes=x, M=M, K=K, node_sets=FrozenMap(node_sets), payloads=pay,
                  section=par.section, material=par.material, formulation=formulation, n_elements=int(x.size - 1),
                  gauge_positions=tuple(gauges), rotary_inertia=rotary_inertia)


#: boundary conditions with closed-form Euler-Bernoulli frequency equations
_EB_EQUATIONS = ("clamped-free", "pinned-pinned", "free-free", "clamped-clamped")


def analytic_eb_beta_l(bc: str, n_modes: int) -> np.ndarray:
    """Roots ``beta L`` of the classical Euler-Bernoulli frequency equation (no rotary inertia).

    Parameters
    ----------
    bc : {"clamped-free", "pinned-pinned", "free-free", "clamped-clamped"}
        End conditions (free-free: the elastic modes, rigid-body modes left out).
    n_modes : int
        Number of roots.

    Returns
    -------
    ndarray, shape (n_modes,)
    """
    if bc not in _EB_EQUATIONS:
        raise ParameterError("bc", bc, f"one of {_EB_EQUATIONS}")
    k = np.arange(1, n_modes + 1)
    if bc == "pinned-pinned":
        return k * math.pi

    def f(z: float) -> float:
        sech = 1.0 / math.cosh(z) if z < 700 else 0.0
        return math.cos(z) + sech if bc == "clamped-free" else math.cos(z) - sech

    offset = 0 if bc == "clamped-free" else 1
    return np.array([scipy.optimize.brentq(f, (j - 1 + offset) * math.pi + 1e-9, (j + offset) * math.pi - 1e-9,
                                           xtol=1e-15) for j in k])


def analytic_eb_frequencies_hz(bc: str, n_modes: int, length: float, EI: float, rhoA: float) -> np.ndarray:
    """Classical Euler-Bernoulli bending frequencies ``(beta L)^2 sqrt(EI / (rho A L^4)) / (2 pi)`` in Hz.

    Parameters
    ----------
    bc : str
        See :func:`analytic_eb_beta_l`.
    n_modes : int
        Number of frequencies.
    length : float
        Beam length in m.
    EI : float
        Bending stiffness in N m^2.
    rhoA : float
        Mass per length in kg/m.

    Returns
    -------
    ndarray, shape (n_modes,)
    """
    bl = analytic_eb_beta_l(bc, n_modes)
    return bl**2 * math.sqrt(EI / (rhoA * length**4)) / (2.0 * math.pi)
