"""The locked mechanism as one unreduced beam FE model: the plant's independent truth.

Both links' full beam FE (payloads included) are rotated into the global plane at
a rigid configuration and joined: the short link's node C shares the long link's
node C translations (a pin: rotations stay independent); A and B are pinned to
ground (locked carriages). The result is a plain linear structure whose
eigenfrequencies and static response the reduced Exudyn plant must reproduce.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from fem_data.beam import BeamFE

__all__ = ["LockedMechanismFE", "assemble_locked_mechanism"]


@dataclass(frozen=True, eq=False)
class LockedMechanismFE:
    """Assembled, constrained FE of the locked λ-mechanism.

    Attributes
    ----------
    M, K : ndarray, shape (n, n)
        Mass and stiffness on the free global DOFs.
    dof_long : ndarray of int, shape (3 n_long,)
        For each long-link node DOF (ux, uy, rz in GLOBAL components) its index among the free
        DOFs (-1: constrained).
    dof_short : ndarray of int, shape (3 n_short,)
        The same for the short link.
    R_long, R_short : ndarray, shape (2, 2)
        Rotations of the link frames (local x along the link) into the plane.
    """

    M: np.ndarray
    K: np.ndarray
    dof_long: np.ndarray
    dof_short: np.ndarray
    R_long: np.ndarray
    R_short: np.ndarray
    long: BeamFE
    short: BeamFE

    def frequencies_hz(self, n: int | None = None) -> np.ndarray:
        """Ascending undamped eigenfrequencies in Hz (the first ``n``)."""
        lam = sla.eigh(self.K, self.M, eigvals_only=True)
        f = np.sqrt(np.abs(lam)) / (2 * math.pi)
        return f[:n] if n else f

    def static_tip_displacement(self, force: np.ndarray) -> np.ndarray:
        """Global displacement (2,) of E under a global force (2,) at E, in m."""
        e = self.long.node_sets["E"]
        rhs = np.zeros(self.K.shape[0])
        idx = [int(self.dof_long[3 * e + c]) for c in range(2)]
        rhs[idx] = np.asarray(force, dtype=float)
        u = np.linalg.solve(self.K, rhs)
        return u[idx]


def _rotation_blocks(n_nodes: int, angle: float) -> sp.csr_matrix:
    c, s = math.cos(angle), math.sin(angle)
    block = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return sp.block_diag([block] * n_nodes, format="csr")


def assemble_locked_mechanism(long: BeamFE, short: BeamFE, alpha1: float, alpha2: float) -> LockedMechanismFE:
    """Join the long and short link FE at a rigid configuration with locked carriages.

    Parameters
    ----------
    long, short : BeamFE
        The links' FE (local x from A to E, from B to C).
    alpha1, alpha2 : float
        Angles of the long (A→E) and short (B→C) link against +x in rad.
    """
    n_l = long.x_nodes.size
    n_s = short.x_nodes.size
    A, C_l = long.node_sets["A"], long.node_sets["C"]
    B, C_s = short.node_sets["B"], short.node_sets["C"]
    # global DOF numbering: long DOFs (global frame components), then short DOFs except C's translations
    n_glob = 3 * n_l + 3 * n_s - 2
    map_long = np.arange(3 * n_l)
    map_short = np.empty(3 * n_s, dtype=int)
    k = 3 * n_l
    for node in range(n_s):
        for comp in range(3):
            if node == C_s and comp < 2:
                map_short[3 * node + comp] = 3 * C_l + comp
            else:
                map_short[3 * node + comp] = k
                k += 1
    assert k == n_glob
    Ql = _rotation_blocks(n_l, alpha1)
    Qs = _rotation_blocks(n_s, alpha2)
    # u_global = Q u_local  ->  K_global = Q K Q^T
    Kl, Ml = (Ql @ long.K @ Ql.T).toarray(), (Ql @ long.M @ Ql.T).toarray()
    Ks, Ms = (Qs @ short.K @ Qs.T).toarray(), (Qs @ short.M @ Qs.T).toarray()
    K = np.zeros((n_glob, n_glob))
    M = np.zeros((n_glob, n_glob))
    K[np.ix_(map_long, map_long)] += Kl
    M[np.ix_(map_long, map_long)] += Ml
    K[np.ix_(map_short, map_short)] += Ks
    M[np.ix_(map_short, map_short)] += Ms
    fixed = {3 * A, 3 * A + 1, int(map_short[3 * B]), int(map_short[3 * B + 1])}
    free = np.array([i for i in range(n_glob) if i not in fixed])
    index = -np.ones(n_glob, dtype=int)
    index[free] = np.arange(free.size)
    return LockedMechanismFE(
        M=M[np.ix_(free, free)], K=K[np.ix_(free, free)],
        dof_long=index[map_long], dof_short=index[map_short],
        R_long=Ql[:2, :2].toarray(), R_short=Qs[:2, :2].toarray(), long=long, short=short,
    )
