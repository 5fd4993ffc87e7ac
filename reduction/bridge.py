"""The exact linear bridge from beam DOFs to an Exudyn point cloud (DESIGN_NOTES, "the bridge").

Exudyn's FFRF objects describe a body by material points with three translations each.
A beam node also rotates, so every point ``p`` at offset ``r_p = (0, y, z)`` from the
beam axis at ``x`` moves as ``u_p = u(x) + θ(x) × r_p``; in the plane that is
``(u_x - y θ, u_y, 0)``. This linear map is the sparse matrix ``T`` (3p, 3n).

Points, in this order:

1. interface points, mass-less: at every node its centre and four section points
   ``(0, ±t/2, 0)``, ``(0, 0, ±h/2)`` (for markers, sensors and graphics);
2. payload points: a payload of mass ``m`` and inertia ``Jz`` at a node becomes four
   points ``m/4`` at distance ``sqrt(Jz/m)`` from the node along ``±x`` and ``±y``
   (``u_p = u + θ ẑ × r_p``);
3. quadrature points carrying the strip's mass: 4 Gauss points along each element
   times 2 x 2 Gauss points across the section, mass ``rho dV``.

Because the FE mass (:mod:`fem_data.beam`) is exactly ``rho ∫ u_pᵀ u_p dV`` of these
displacement fields and the Gauss rules integrate them exactly, ``Tᵀ diag(m) T``
equals the FE mass matrix to round-off, rotary inertia included, and Exudyn's inertia
invariants computed from the points are those of the beam.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fem_data.beam import GAUSS_W, GAUSS_XI, BeamFE, element_shape_functions
from fem_data.errors import ParameterError
from reduction.body import ReducedBody, fe_info, reduced_frequencies_hz

__all__ = ["PointCloud", "point_cloud", "surface_triangles", "make_reduced_body"]


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Material points of a link in its body frame.

    Attributes
    ----------
    points : ndarray, shape (p, 3)
        Reference positions in m (x along the link from its start node, y in plane, z out of plane).
    masses : ndarray, shape (p,)
        Point masses in kg.
    T : scipy.sparse.csr_matrix, shape (3p, 3n)
        Point displacements (x, y, z per point) per beam DOF.
    node_points : ndarray of int, shape (n, 5)
        Indices of each node's centre, +y, -y, +z, -z section points.
    triangles : ndarray of int, shape (k, 3)
        Surface triangles over the section points (graphics).
    """

    points: np.ndarray
    masses: np.ndarray
    T: sp.csr_matrix
    node_points: np.ndarray
    triangles: np.ndarray


def surface_triangles(n_nodes: int) -> np.ndarray:
    """Triangles of the strip surface over the node section points (4 per node, diamond-shaped section).

    Parameters
    ----------
    n_nodes : int
        Number of beam nodes.

    Returns
    -------
    ndarray of int, shape (8 (n - 1) + 4, 3)
    """
    ring = [1, 3, 2, 4]  # +y, +z, -y, -z around the section
    tris = []
    for i in range(n_nodes - 1):
        a, b = 5 * i, 5 * (i + 1)
        for k in range(4):
            p, q = ring[k], ring[(k + 1) % 4]
            tris.append([a + p, b + p, b + q])
            tris.append([a + p, b + q, a + q])
    for base, flip in ((0, True), (5 * (n_nodes - 1), False)):
        t1, t2 = [base + 1, base + 3, base + 2], [base + 1, base + 2, base + 4]
        tris += [t1[::-1], t2[::-1]] if flip else [t1, t2]
    return np.asarray(tris, dtype=int)


def point_cloud(fe: BeamFE) -> PointCloud:
    """The point cloud and its map ``T`` of a beam FE model.

    Parameters
    ----------
    fe : BeamFE
        The link's FE model (its payloads become payload points).

    Returns
    -------
    PointCloud

    Raises
    ------
    ParameterError
        A payload with rotary inertia but no mass (cannot be represented by points).
    """
    t, h = fe.section.thickness, fe.section.height
    rho, A = fe.material.rho, fe.section.area
    xn = fe.x_nodes
    n = xn.size
    pos_blocks: list[np.ndarray] = []
    mass_blocks: list[np.ndarray] = []
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    count = 0

    def add(positions: np.ndarray, masses: np.ndarray, entries: list[tuple[int, np.ndarray, np.ndarray]]) -> None:
        """positions (k, 3), masses (k,), entries: (component, dof (k,), coefficient (k,)) per point."""
        nonlocal count
        k = positions.shape[0]
        idx = count + np.arange(k)
        for comp, dof, coef in entries:
            dof = np.full(k, dof) if np.ndim(dof) == 0 else np.asarray(dof)
            nz = coef != 0.0
            rows.append(3 * idx[nz] + comp)
            cols.append(dof[nz])
            vals.append(coef[nz])
        pos_blocks.append(positions)
        mass_blocks.append(masses)
        count += k

    # 1. interface points at every node: centre, +y, -y, +z, -z (u_p = (ux - y rz, uy, 0))
    off = np.array([(0.0, 0.0), (t / 2, 0.0), (-t / 2, 0.0), (0.0, h / 2), (0.0, -h / 2)])
    node = np.repeat(np.arange(n), 5)
    y = np.tile(off[:, 0], n)
    add(np.column_stack([xn[node], y, np.tile(off[:, 1], n)]), np.zeros(5 * n),
        [(0, 3 * node, np.ones(5 * n)), (0, 3 * node + 2, -y), (1, 3 * node + 1, np.ones(5 * n))])
    node_points = np.arange(5 * n).reshape(n, 5)

    # 2. payloads: four points around the node, u_p = u + θ ẑ × r_p = (ux - θ r_y, uy + θ r_x)
    for p in fe.payloads:
        if p.mass <= 0.0:
            if p.Jz > 0.0:
                raise ParameterError(f"payload {p.name!r} mass", p.mass, "> 0 kg when Jz > 0 (point-cloud bridge)")
            continue
        r = math.sqrt(p.Jz / p.mass)
        rxy = np.array([(r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r)])
        i = p.node
        add(np.column_stack([xn[i] + rxy[:, 0], rxy[:, 1], np.zeros(4)]), np.full(4, p.mass / 4.0),
            [(0, 3 * i, np.ones(4)), (0, 3 * i + 2, -rxy[:, 1]), (1, 3 * i + 1, np.ones(4)),
             (1, 3 * i + 2, rxy[:, 0])])

    # 3. quadrature points: 4 Gauss points along x times 2 x 2 across the section, mass rho dV;
    #    ordered (element, gauss point, section point)
    g = 1.0 / math.sqrt(3.0)
    cross = np.array([(sy * g * t / 2, sz * g * h / 2) for sy in (-1, 1) for sz in (-1, 1)])
    nq, nc, ne = GAUSS_XI.size, cross.shape[0], n - 1
    Le = np.diff(xn)
    N_u, N_v, N_t, _ = element_shape_functions(GAUSS_XI, Le, fe.shear_phi)  # (ne, nq, k)
    e = np.repeat(np.arange(ne), nq * nc)
    q = np.tile(np.repeat(np.arange(nq), nc), ne)
    yq = np.tile(cross[:, 0], ne * nq)
    zq = np.tile(cross[:, 1], ne * nq)
    entries = [(0, 3 * e + a, N_u[e, q, j]) for j, a in enumerate((0, 3))]
    for j, b in enumerate((1, 2, 4, 5)):
        entries.append((0, 3 * e + b, -yq * N_t[e, q, j]))
        entries.append((1, 3 * e + b, N_v[e, q, j]))
    add(np.column_stack([xn[e] + GAUSS_XI[q] * Le[e], yq, zq]), rho * A * Le[e] * GAUSS_W[q] / nc, entries)

    T = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(3 * count, 3 * n)).tocsr()
    T.sum_duplicates()
    return PointCloud(points=np.vstack(pos_blocks), masses=np.concatenate(mass_blocks), T=T,
                      node_points=node_points, triangles=surface_triangles(n))


def make_reduced_body(fe: BeamFE, Psi: np.ndarray, mode_labels: Sequence[str], method: str, boundary: str,
                      frame_node: int | None, interface_nodes: Mapping[str, int], key: str) -> ReducedBody:
    """Complete a basis into a :class:`~reduction.body.ReducedBody`.

    Computes the reduced matrices, the frequencies of the reduced body, the point cloud and
    ``point_mode_basis = T Psi``, and the strain-gauge matrix ``(t/2) κ(x_g) Psi``.

    Parameters
    ----------
    fe : BeamFE
        The FE model the basis belongs to.
    Psi : ndarray, shape (3n, m)
        Basis on the beam DOFs.
    mode_labels : sequence of str, length m
        One label per column.
    method, boundary : str
        See :class:`~reduction.body.ReducedBody`.
    frame_node : int or None
        Node clamped in every mode, if any.
    interface_nodes : mapping of str to int
        Joint nodes of the basis.
    key : str
        The spec hash (:func:`reduction.cache.spec_key`).

    Returns
    -------
    ReducedBody
    """
    Psi = np.asarray(Psi, dtype=float)
    M_r = Psi.T @ (fe.M @ Psi)
    K_r = Psi.T @ (fe.K @ Psi)
    M_r = 0.5 * (M_r + M_r.T)
    K_r = 0.5 * (K_r + K_r.T)
    cloud = point_cloud(fe)
    t = fe.section.thickness
    if fe.gauge_positions:
        G = np.array([0.5 * t * (fe.curvature_row(x) @ Psi) for x in fe.gauge_positions])
    else:
        G = np.zeros((0, Psi.shape[1]))
    return ReducedBody(name=fe.name, method=method, boundary=boundary, Psi=Psi, M_reduced=M_r, K_reduced=K_r,
                       frequencies_hz=reduced_frequencies_hz(M_r, K_r), mode_labels=tuple(mode_labels),
                       frame_node=frame_node, interface_nodes=dict(interface_nodes), node_sets=dict(fe.node_sets),
                       x_nodes=fe.x_nodes, key=key, fe=fe_info(fe), points=cloud.points, point_masses=cloud.masses,
                       point_mode_basis=np.asarray(cloud.T @ Psi), node_points=cloud.node_points,
                       gauge_strain_matrix=G, triangles=cloud.triangles)
