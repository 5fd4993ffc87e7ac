"""The reduced body: an immutable, picklable value holding a reduced link and its Exudyn point cloud.

A :class:`ReducedBody` is everything the plant needs to build an Exudyn
``ObjectFFRFreducedOrder`` (see :mod:`lambda_exu.ffrf`) and everything a model or
sensor needs to read the link's deformation: the beam-DOF basis ``Psi``, reduced
matrices, frequencies, the point cloud of :mod:`reduction.bridge` and the strain-gauge
matrix. It is stored in the disk cache (:mod:`reduction.cache`) as plain arrays plus a
JSON header.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from fem_data.beam import BeamFE, FrozenMap, Payload, beam_rows
from fem_data.errors import ParameterError

__all__ = ["FEInfo", "ReducedBody", "fe_info", "lowest_eigh", "reduced_frequencies_hz"]


@dataclass(frozen=True, eq=False)
class FEInfo:
    """The FE data a reduced body carries downstream (not the matrices).

    Attributes
    ----------
    link : str
        ``"long"`` or ``"short"``.
    length : float
        Link length in m.
    thickness : float
        Strip thickness in the plane (bending direction) in m; surface strain is ``(thickness/2) κ``.
    height : float
        Strip height along z in m.
    E, nu, rho : float
        Young's modulus (Pa), Poisson's ratio (-), density (kg/m^3).
    shear_factor : float
        Timoshenko shear correction factor (-).
    formulation : str
        ``"euler-bernoulli"`` or ``"timoshenko"``.
    n_elements : int
        Number of beam elements.
    rotary_inertia : bool
        Whether the FE mass contains the section's rotary inertia.
    payloads : tuple of Payload
        Rigid bodies included in the mass.
    gauge_positions : tuple of float
        Strain-gauge positions on this link from its start, in m (empty for the short link).
    shear_phi : tuple of float
        Timoshenko shear parameter per element (zeros for Euler-Bernoulli).
    """

    link: str
    length: float
    thickness: float
    height: float
    E: float
    nu: float
    rho: float
    shear_factor: float
    formulation: str
    n_elements: int
    rotary_inertia: bool
    payloads: tuple[Payload, ...]
    gauge_positions: tuple[float, ...]
    shear_phi: tuple[float, ...]

    @property
    def EI(self) -> float:
        """Bending stiffness in N m^2."""
        return self.E * self.height * self.thickness**3 / 12.0

    @property
    def strip_mass(self) -> float:
        """Mass of the bare strip in kg."""
        return self.rho * self.thickness * self.height * self.length

    @property
    def total_mass(self) -> float:
        """Strip plus payloads in kg."""
        return self.strip_mass + sum(p.mass for p in self.payloads)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dictionary."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["payloads"] = [[p.name, p.node, p.mass, p.Jz] for p in self.payloads]
        d["gauge_positions"] = list(self.gauge_positions)
        d["shear_phi"] = list(self.shear_phi)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FEInfo:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["payloads"] = tuple(Payload(str(a), int(b), float(c), float(e)) for a, b, c, e in d["payloads"])
        d["gauge_positions"] = tuple(float(v) for v in d["gauge_positions"])
        d["shear_phi"] = tuple(float(v) for v in d["shear_phi"])
        return cls(**d)


def fe_info(fe: BeamFE) -> FEInfo:
    """The :class:`FEInfo` of a :class:`~fem_data.beam.BeamFE`."""
    return FEInfo(link=fe.name, length=float(fe.length), thickness=float(fe.section.thickness),
                  height=float(fe.section.height), E=float(fe.material.E), nu=float(fe.material.nu),
                  rho=float(fe.material.rho), shear_factor=float(fe.section.shear_factor),
                  formulation=fe.formulation, n_elements=int(fe.n_elements), rotary_inertia=bool(fe.rotary_inertia),
                  payloads=tuple(fe.payloads), gauge_positions=tuple(float(g) for g in fe.gauge_positions),
                  shear_phi=tuple(float(v) for v in fe.shear_phi))


def lowest_eigh(K: np.ndarray, M: np.ndarray, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``n`` eigenpairs of ``K x = λ M x`` (dense, symmetric, M positive definite).

    The beam spectrum spans ~10 decades (bending to axial), so a direct solve loses the lowest
    eigenvalues to ``eps λ_max``. This solves the reciprocal problem ``M x = μ (K + σ M) x`` instead,
    whose largest ``μ = 1 / (λ + σ)`` are the wanted ones and are accurate to ``eps``; the small positive
    shift ``σ`` admits a singular ``K`` (rigid-body modes, ``λ ≈ 0``).

    Returns
    -------
    lam : ndarray, shape (n,)
        Eigenvalues, ascending.
    V : ndarray, shape (N, n)
        Eigenvectors, mass-normalised.
    """
    N = K.shape[0]
    n = N if n is None else int(n)
    # Always shift: a Cholesky test cannot tell a singular K (rigid-body modes) from a definite one, as
    # round-off leaves tiny positive pivots. sigma ~ 1e-6 of the typical diagonal ratio is of the order of
    # the lowest elastic eigenvalue of a beam mesh, so the accuracy lost, ~eps sigma / lambda, is nil.
    sigma = 1e-6 * float(np.median(np.diag(K) / np.diag(M)))
    mu, V = scipy.linalg.eigh(M, K + sigma * M, subset_by_index=[N - n, N - 1])
    lam = 1.0 / mu[::-1] - sigma
    V = V[:, ::-1]
    V = V / np.sqrt(np.einsum("ik,ik->k", V, M @ V))
    return lam, V


def reduced_frequencies_hz(M_reduced: np.ndarray, K_reduced: np.ndarray) -> np.ndarray:
    """Eigenfrequencies in Hz of ``K x = ω² M x`` (dense, ascending; tiny negative round-off clipped to 0)."""
    lam, _ = lowest_eigh(np.asarray(K_reduced, dtype=float), np.asarray(M_reduced, dtype=float))
    return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * np.pi)


_ARRAYS = ("Psi", "M_reduced", "K_reduced", "frequencies_hz", "x_nodes", "points", "point_masses",
           "point_mode_basis", "node_points", "gauge_strain_matrix", "triangles")


@dataclass(frozen=True, eq=False)
class ReducedBody:
    """A reduced flexible link (immutable, picklable).

    Attributes
    ----------
    name : str
        Link name, ``"long"`` or ``"short"``.
    method : str
        ``"modal"`` or ``"craig-bampton"``.
    boundary : str
        The boundary conditions of the basis in words, e.g. ``"clamped-free"`` or
        ``"frame A clamped; interfaces C(ux,uy)"``.
    Psi : ndarray, shape (3n, m)
        Basis on the beam DOFs ``(ux, uy, rz)`` per node; beam DOFs ``u = Psi q``.
    M_reduced, K_reduced : ndarray, shape (m, m)
        ``Psi^T M Psi`` (kg) and ``Psi^T K Psi`` (N/m).
    frequencies_hz : ndarray, shape (m,)
        Eigenfrequencies of the reduced body under its boundary conditions (Craig-Bampton: frame node
        clamped, interfaces free), ascending, in Hz.
    mode_labels : tuple of str
        One per column of ``Psi``, e.g. ``"static C ux"``, ``"fixed 1"``, ``"mode 1"``.
    frame_node : int or None
        Node whose three DOFs are zero in every mode (the floating frame's origin and orientation),
        None if there is none.
    interface_nodes : Mapping[str, int]
        Joint nodes of the basis (Craig-Bampton interfaces, constrained nodes of a modal basis).
    node_sets : Mapping[str, int]
        Named nodes of the FE model (long ``A, C, E, G1..G3``; short ``B, C``).
    x_nodes : ndarray, shape (n,)
        Node positions from the link's start in m.
    key : str
        sha256 hex digest of everything that defines the body (the cache key).
    fe : FEInfo
        Geometry, material and mesh data.
    points : ndarray, shape (p, 3)
        Body-frame reference positions of the point cloud in m (link along +x from its start node).
    point_masses : ndarray, shape (p,)
        Point masses in kg (0 for the interface points).
    point_mode_basis : ndarray, shape (3p, m)
        ``T Psi``: point displacements ``(x, y, z)`` per point per unit modal coordinate.
    node_points : ndarray of int, shape (n, 5)
        Point indices of each node's centre, ``+y``, ``-y``, ``+z``, ``-z`` section points.
    gauge_strain_matrix : ndarray, shape (n_gauges, m)
        Surface bending strain ``(t/2) κ(x_g)`` per unit modal coordinate at ``fe.gauge_positions``.
    triangles : ndarray of int, shape (k, 3)
        Surface triangles over the node section points, for graphics.
    """

    name: str
    method: str
    boundary: str
    Psi: np.ndarray
    M_reduced: np.ndarray
    K_reduced: np.ndarray
    frequencies_hz: np.ndarray
    mode_labels: tuple[str, ...]
    frame_node: int | None
    interface_nodes: Mapping[str, int]
    node_sets: Mapping[str, int]
    x_nodes: np.ndarray
    key: str
    fe: FEInfo
    points: np.ndarray
    point_masses: np.ndarray
    point_mode_basis: np.ndarray
    node_points: np.ndarray
    gauge_strain_matrix: np.ndarray
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            a = np.array(getattr(self, name), copy=True)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "interface_nodes", FrozenMap(self.interface_nodes))
        object.__setattr__(self, "node_sets", FrozenMap(self.node_sets))
        object.__setattr__(self, "mode_labels", tuple(self.mode_labels))

    @property
    def n_modes(self) -> int:
        """Number of reduced coordinates m."""
        return int(self.Psi.shape[1])

    @property
    def length(self) -> float:
        """Link length in m."""
        return self.fe.length

    def node(self, node: int | str) -> int:
        """Node index of a node name or index."""
        if isinstance(node, str):
            if node not in self.node_sets:
                raise ParameterError("node", node, f"one of {sorted(self.node_sets)} of the {self.name} link")
            return int(self.node_sets[node])
        i = int(node)
        if not 0 <= i < self.x_nodes.size:
            raise ParameterError("node", node, f"an index in [0, {self.x_nodes.size - 1}]")
        return i

    def _rows(self, x: float) -> np.ndarray:
        return beam_rows(self.x_nodes, np.asarray(self.fe.shear_phi), x) @ self.Psi

    def displacement_matrix(self, x: float) -> np.ndarray:
        """Axis displacement ``(u_x, u_y)`` at ``x`` (m from the start) per unit modal coordinate, shape (2, m)."""
        return self._rows(x)[:2]

    def slope_vector(self, x: float) -> np.ndarray:
        """Section rotation at ``x`` in rad per unit modal coordinate, shape (m,)."""
        return self._rows(x)[2]

    def curvature_vector(self, x: float) -> np.ndarray:
        """Bending curvature at ``x`` in 1/m per unit modal coordinate, shape (m,)."""
        return self._rows(x)[3]

    # ---- plain-data round trip (cache) ---------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The body as named numpy arrays plus a JSON header ``"__meta__"`` (no pickles)."""
        meta = {
            "name": self.name, "method": self.method, "boundary": self.boundary,
            "mode_labels": list(self.mode_labels), "frame_node": self.frame_node,
            "interface_nodes": dict(self.interface_nodes), "node_sets": dict(self.node_sets),
            "key": self.key, "fe": self.fe.to_dict(),
        }
        out = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        out["__meta__"] = np.array(json.dumps(meta, sort_keys=True))
        return out

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray]) -> ReducedBody:
        """Inverse of :meth:`to_arrays`."""
        meta = json.loads(str(arrays["__meta__"][()]))
        kw = {name: np.asarray(arrays[name]) for name in _ARRAYS}
        return cls(name=meta["name"], method=meta["method"], boundary=meta["boundary"],
                   mode_labels=tuple(meta["mode_labels"]), frame_node=meta["frame_node"],
                   interface_nodes={k: int(v) for k, v in meta["interface_nodes"].items()},
                   node_sets={k: int(v) for k, v in meta["node_sets"].items()}, key=meta["key"],
                   fe=FEInfo.from_dict(meta["fe"]), **kw)
