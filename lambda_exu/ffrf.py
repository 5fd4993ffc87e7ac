"""Exudyn building block: a :class:`~reduction.body.ReducedBody` as an ``ObjectFFRFreducedOrder``.

Follows the bridge of DESIGN_NOTES: a tiny adapter hands Exudyn's
``ObjectFFRFreducedOrderInterface`` the body's point cloud (``modeBasis = T Psi``, the
point masses as a diagonal mass matrix and a zero stiffness), Exudyn computes the
inertia invariants from the points, the reduced stiffness is then replaced by
``Psi^T K Psi`` and the object is added with Exudyn's compiled FFRF terms (no Python
user functions). The floating frame is a ``NodeType.RotationRxyz`` node at the link's
start node (A or B), its x axis along the undeformed link.

For the planar robot call :func:`planarize` (constraints on frame coordinates 2, 3, 4:
z, rotation about x, rotation about y); :func:`constrain_frame` with all six
coordinates fixes the frame to ground.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np
import scipy.sparse as sp
from exudyn.FEM import ObjectFFRFreducedOrderInterface

from reduction.body import ReducedBody

__all__ = ["FFRFHandles", "add_reduced_body", "constrain_frame", "planarize", "ground_coordinate_marker"]


class _PointCloudFEM:
    """The part of ``exudyn.FEM.FEMinterface`` that ``ObjectFFRFreducedOrderInterface`` reads."""

    def __init__(self, body: ReducedBody):
        self.modeBasis = {"matrix": np.asarray(body.point_mode_basis, dtype=float), "type": "BeamPointCloud"}
        self.postProcessingModes: dict = {}
        self._points = np.asarray(body.points, dtype=float)
        self._triangles = [list(map(int, t)) for t in body.triangles]
        n = 3 * self._points.shape[0]
        self._mass = sp.diags(np.repeat(np.asarray(body.point_masses, dtype=float), 3)).tocsr()
        self._stiffness = sp.csr_matrix((n, n))

    def GetNodePositionsAsArray(self) -> np.ndarray:  # noqa: N802 (Exudyn's name)
        return self._points

    def GetSurfaceTriangles6(self) -> list:  # noqa: N802
        return []

    def GetSurfaceTriangles(self) -> list:  # noqa: N802
        return self._triangles

    def GetMassMatrix(self, sparse: bool = True) -> sp.csr_matrix:  # noqa: N802
        return self._mass

    def GetStiffnessMatrix(self, sparse: bool = True) -> sp.csr_matrix:  # noqa: N802
        return self._stiffness


@dataclass(frozen=True)
class FFRFHandles:
    """Item numbers of one reduced body in an Exudyn ``MainSystem``.

    Attributes
    ----------
    rigid_node : int
        The floating frame node (``NodeRigidBodyRxyz``; coordinates x, y, z, rot_x, rot_y, rot_z).
    modal_node : int
        The ``NodeGenericODE2`` of the m modal coordinates.
    object : int
        The ``ObjectFFRFreducedOrder``.
    body : ReducedBody
        The body it was built from (point indices, node names).
    n_modes : int
        Number of modal coordinates.
    """

    rigid_node: int
    modal_node: int
    object: int
    body: ReducedBody
    n_modes: int

    def node_point(self, node: int | str) -> int:
        """Mesh point index of the centre of a beam node (name such as ``"C"`` or index)."""
        return int(self.body.node_points[self.body.node(node), 0])

    def position_marker(self, mbs: exu.MainSystem, node: int | str, name: str = "") -> int:
        """Add a ``MarkerSuperElementPosition`` on the centre point of a beam node; returns the marker number."""
        return int(mbs.AddMarker(eii.MarkerSuperElementPosition(
            name=name, bodyNumber=self.object, meshNodeNumbers=[self.node_point(node)], weightingFactors=[1.0])))

    def rigid_marker(self, mbs: exu.MainSystem, node: int | str, name: str = "") -> int:
        """Add a ``MarkerSuperElementRigid`` on a node's centre and four section points; returns the marker number."""
        pts = [int(i) for i in self.body.node_points[self.body.node(node)]]
        return int(mbs.AddMarker(eii.MarkerSuperElementRigid(
            name=name, bodyNumber=self.object, offset=[0.0, 0.0, 0.0], meshNodeNumbers=pts,
            weightingFactors=[1.0 / len(pts)] * len(pts))))


def add_reduced_body(mbs: exu.MainSystem, body: ReducedBody, position: Sequence[float] = (0.0, 0.0),
                     angle: float = 0.0, velocity: Sequence[float] = (0.0, 0.0), angular_velocity: float = 0.0,
                     damping_beta: float = 0.0, name: str = "", color: Sequence[float] = (0.1, 0.5, 0.9, 1.0),
                     ) -> FFRFHandles:
    """Add a reduced link as an Exudyn ``ObjectFFRFreducedOrder`` (compiled FFRF terms).

    Parameters
    ----------
    mbs : exudyn.MainSystem
        The system.
    body : ReducedBody
        The reduced link.
    position : (float, float)
        World position of the link's start node (frame origin) in m.
    angle : float
        Angle of the link's x axis against the world x axis in rad (about +z).
    velocity : (float, float)
        Initial velocity of the frame origin in m/s.
    angular_velocity : float
        Initial angular velocity about z in rad/s.
    damping_beta : float
        Stiffness-proportional damping coefficient beta in s (``D = beta Psi^T K Psi``).
    name : str
        Object name (nodes get ``"NodeRigidBody:" + name``, ``"NodeGeneric:" + name``).
    color : (float, float, float, float)
        RGBA of the graphics.

    Returns
    -------
    FFRFHandles
        Node and object numbers; the body is not yet planar (see :func:`planarize`).
    """
    cms = ObjectFFRFreducedOrderInterface(_PointCloudFEM(body), rigidBodyNodeType=exu.NodeType.RotationRxyz)
    cms.stiffnessMatrixReduced = np.array(body.K_reduced, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    res = cms.AddObjectFFRFreducedOrder(
        mbs, positionRef=[float(position[0]), float(position[1]), 0.0],
        initialVelocity=[float(velocity[0]), float(velocity[1]), 0.0], rotationMatrixRef=rot,
        initialAngularVelocity=[0.0, 0.0, float(angular_velocity)],
        stiffnessProportionalDamping=float(damping_beta), color=list(color), name=name)
    return FFRFHandles(rigid_node=int(res["nRigidBody"]), modal_node=int(res["nGenericODE2"]),
                       object=int(res["oFFRFreducedOrder"]), body=body, n_modes=body.n_modes)


def ground_coordinate_marker(mbs: exu.MainSystem) -> int:
    """A ``MarkerNodeCoordinate`` on a new ground node (partner of coordinate constraints)."""
    n_ground = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    return int(mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=n_ground, coordinate=0)))


def constrain_frame(mbs: exu.MainSystem, handles: FFRFHandles, coordinates: Sequence[int] = (2, 3, 4),
                    ground_marker: int | None = None) -> list[int]:
    """Hold frame-node coordinates at their reference values with ``CoordinateConstraint``s.

    Parameters
    ----------
    mbs : exudyn.MainSystem
        The system.
    handles : FFRFHandles
        The body.
    coordinates : sequence of int
        Frame node coordinates (0..2 position, 3..5 Tait-Bryan rotations); all six fix the frame.
    ground_marker : int or None
        Marker from :func:`ground_coordinate_marker` to reuse; None adds one.

    Returns
    -------
    list of int
        The constraint object numbers.
    """
    m_ground = ground_coordinate_marker(mbs) if ground_marker is None else ground_marker
    out = []
    for k in coordinates:
        m = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=handles.rigid_node, coordinate=int(k)))
        out.append(int(mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[m_ground, m]))))
    return out


def planarize(mbs: exu.MainSystem, handles: FFRFHandles, ground_marker: int | None = None) -> list[int]:
    """Keep the body in the x-y plane: constrain frame coordinates 2, 3, 4 (z, rot_x, rot_y)."""
    return constrain_frame(mbs, handles, (2, 3, 4), ground_marker)
