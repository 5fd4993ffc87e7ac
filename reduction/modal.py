"""Modal reduction of a link: the lowest eigenmodes under given constraints.

``modal_reduction(fe, fixed, n_modes)`` solves ``K φ = ω² M φ`` on the DOFs left free
by ``fixed`` (dense, the link models have a few hundred DOFs) and keeps the lowest
``n_modes`` *elastic* modes, mass-normalised (``φᵀ M φ = 1``), signed so that the
largest transverse node displacement (the first along the link if two are equal) is
positive.

``fixed`` is either a sequence of ``(node, dof)`` pairs, node given by name (``"A"``,
``"C"``, ...) or index and dof one of ``"ux"``, ``"uy"``, ``"rz"``, e.g. the long link
pinned at A and supported at C::

    modal_reduction(fe, [("A", "ux"), ("A", "uy"), ("C", "uy")], 1)

or one of the named strip conditions

* ``"clamped-free"``: all three DOFs of the start node fixed;
* ``"pinned-pinned"``: start ``ux, uy`` and end ``uy`` fixed (simply supported);
* ``"free-free"``: nothing fixed.

Rigid-body (zero-frequency) motions left by the constraints are *not* part of the
basis: in the plant the floating frame carries them, and keeping them would make the
FFRF body singular. So a free-free basis holds only elastic free-free modes; they are
M-orthogonal to the rigid motions, i.e. the frame is a mean-axis (Tisserand) frame,
and ``frequencies_hz`` lists the elastic frequencies only. The number of rigid motions
is ``3 - rank`` of the rigid-body modes restricted to the fixed DOFs; that many lowest
eigenpairs are dropped (and checked to be numerically zero).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

from fem_data.beam import DOF_NAMES, BeamFE
from fem_data.errors import ParameterError
from reduction.body import ReducedBody, lowest_eigh
from reduction.bridge import make_reduced_body
from reduction.cache import spec_key

__all__ = ["NAMED_BOUNDARIES", "resolve_constraints", "constrained_eigenmodes", "modal_reduction", "modal_spec",
           "normalize_signs"]

#: the named strip boundary conditions
NAMED_BOUNDARIES: tuple[str, ...] = ("clamped-free", "pinned-pinned", "free-free")

Constraint = tuple[int | str, str]


def resolve_constraints(fe: BeamFE, fixed: str | Sequence[Constraint]) -> tuple[str, list[tuple[int, str]]]:
    """Boundary text and sorted ``(node index, dof)`` pairs of a named or explicit constraint set.

    Raises
    ------
    ParameterError
        Unknown boundary name, node or dof.
    """
    last = fe.n_nodes - 1
    if isinstance(fixed, str):
        if fixed == "clamped-free":
            pairs = [(0, "ux"), (0, "uy"), (0, "rz")]
        elif fixed == "pinned-pinned":
            pairs = [(0, "ux"), (0, "uy"), (last, "uy")]
        elif fixed == "free-free":
            pairs = []
        else:
            raise ParameterError("boundary", fixed, f"one of {NAMED_BOUNDARIES} or a sequence of (node, dof) pairs")
        return fixed, sorted(pairs, key=lambda p: (p[0], DOF_NAMES.index(p[1])))
    pairs = []
    for item in fixed:
        if not (isinstance(item, (tuple, list)) and len(item) == 2):
            raise ParameterError("fixed", item, "a (node, dof) pair such as ('A', 'uy')")
        node, dof = item
        fe.dof(node, dof)  # validates
        pairs.append((fe.node(node), dof))
    pairs = sorted(set(pairs), key=lambda p: (p[0], DOF_NAMES.index(p[1])))
    names = {v: k for k, v in sorted(fe.node_sets.items(), key=lambda kv: kv[0], reverse=True)}
    text = "fixed " + ", ".join(f"{names.get(i, str(i))} {d}" for i, d in pairs) if pairs else "free-free"
    return text, pairs


def normalize_signs(fe: BeamFE, Phi: np.ndarray) -> np.ndarray:
    """Flip columns so that the largest ``uy`` node entry (the first along the link on a tie) is positive."""
    Phi = np.array(Phi, dtype=float, copy=True)
    for k in range(Phi.shape[1]):
        col = Phi[:, k]
        uy = col[1::3]
        ref = uy if np.abs(uy).max() > 1e-12 * np.abs(col).max() else col
        big = np.abs(ref).max()
        j = int(np.flatnonzero(np.abs(ref) >= big * (1.0 - 1e-6))[0])
        if ref[j] < 0:
            Phi[:, k] = -col
    return Phi


def _n_rigid(fe: BeamFE, fixed_dofs: Sequence[int]) -> int:
    R = fe.rigid_body_modes()[list(fixed_dofs)]
    return 3 - (np.linalg.matrix_rank(R, tol=1e-9 * max(1.0, fe.length)) if len(fixed_dofs) else 0)


def constrained_eigenmodes(fe: BeamFE, fixed_dofs: Sequence[int], n_modes: int | None = None
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Lowest elastic eigenpairs of the FE model with ``fixed_dofs`` held at zero.

    Parameters
    ----------
    fe : BeamFE
        FE model.
    fixed_dofs : sequence of int
        Global DOF indices fixed to zero.
    n_modes : int or None
        Number of elastic modes; None: all.

    Returns
    -------
    omega2 : ndarray, shape (k,)
        Squared circular frequencies in (rad/s)^2, ascending, rigid-body motions left out.
    Phi : ndarray, shape (3n, k)
        Mass-normalised modes on all DOFs (zeros on the fixed ones).
    """
    fixed = sorted(set(int(d) for d in fixed_dofs))
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    n_rigid = _n_rigid(fe, fixed)
    available = free.size - n_rigid
    k = available if n_modes is None else int(n_modes)
    if k > available:
        raise ParameterError("n_modes", n_modes, f"<= {available} (elastic modes of this mesh and constraint set)")
    lam, V = lowest_eigh(fe.K[free][:, free].toarray(), fe.M[free][:, free].toarray(), n_rigid + k)
    if n_rigid:
        scale = max(abs(lam[-1]), 1.0)
        if np.any(np.abs(lam[:n_rigid]) > 1e-6 * scale):
            raise RuntimeError(f"expected {n_rigid} rigid-body modes, got eigenvalues {lam[:n_rigid]}")
    Phi = np.zeros((fe.n_dof, k))
    Phi[free] = V[:, n_rigid:]
    if n_rigid:
        # remove round-off traces of the rigid-body motions (M-orthogonal projection), renormalise
        R = fe.rigid_body_modes()
        R = R @ scipy.linalg.null_space(R[fixed]) if fixed else R
        MR = fe.M @ R
        Phi -= R @ np.linalg.solve(R.T @ MR, MR.T @ Phi)
        Phi /= np.sqrt(np.einsum("ik,ik->k", Phi, fe.M @ Phi))
    return lam[n_rigid:], normalize_signs(fe, Phi)


def modal_spec(fe_description: dict, boundary: str, pairs: Sequence[tuple[int, str]], n_modes: int) -> dict:
    """The cache spec of a modal reduction (see :mod:`reduction.cache`)."""
    return {"fe": fe_description, "method": "modal", "boundary": boundary,
            "fixed": [[int(i), d] for i, d in pairs], "n_modes": int(n_modes)}


def modal_reduction(fe: BeamFE, fixed: str | Sequence[Constraint], n_modes: int) -> ReducedBody:
    """Reduce a link to its lowest ``n_modes`` elastic eigenmodes under the constraints ``fixed``.

    Parameters
    ----------
    fe : BeamFE
        FE model of the link (payloads as wanted).
    fixed : str or sequence of (node, dof)
        ``"clamped-free"``, ``"pinned-pinned"``, ``"free-free"`` or explicit pairs such as
        ``[("A", "ux"), ("A", "uy"), ("C", "uy")]``.
    n_modes : int
        Number of elastic modes kept (>= 1).

    Returns
    -------
    ReducedBody
        ``method="modal"``, labels ``"mode 1"``, ...; ``frame_node`` the node whose three DOFs are all
        fixed (None if none); ``interface_nodes`` the constrained nodes.

    Raises
    ------
    ParameterError
        Bad constraint, or ``n_modes`` < 1 or more than the mesh has.
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ParameterError("n_modes", n_modes, "an integer >= 1")
    boundary, pairs = resolve_constraints(fe, fixed)
    dofs = [fe.dof(i, d) for i, d in pairs]
    _, Phi = constrained_eigenmodes(fe, dofs, int(n_modes))
    nodes = sorted({i for i, _ in pairs})
    clamped = [i for i in nodes if all((i, d) in pairs for d in DOF_NAMES)]
    names = {v: k for k, v in sorted(fe.node_sets.items(), reverse=True)}
    interfaces = {names.get(i, str(i)): i for i in nodes}
    key = spec_key(modal_spec(fe.description(), boundary, pairs, n_modes))
    return make_reduced_body(fe, Phi, [f"mode {k + 1}" for k in range(Phi.shape[1])], "modal", boundary,
                             clamped[0] if clamped else None, interfaces, key)
