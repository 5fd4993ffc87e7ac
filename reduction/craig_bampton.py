"""Hurty-Craig-Bampton reduction of a link on its beam DOFs.

The frame node (the joint carrying the body's floating frame) is clamped, all three
DOFs, in every mode. The basis is ``Psi = [Psi_c, Phi_f]``:

* static constraint modes ``Psi_c``: one per listed interface DOF ``b``, a unit value on
  that DOF, zero on the other interface DOFs and the frame node, and the static
  response ``-K_ii⁻¹ K_ib`` on the interior DOFs ``i``;
* fixed-interface modes ``Phi_f``: the lowest eigenmodes with frame node and interface
  DOFs held, mass-normalised.

The reduced coordinates of the static modes are the physical interface displacements
(in the frame of the clamped node), so a joint constraint on an interface DOF is the
constraint of one coordinate. ``frequencies_hz`` of the result are those of the
reduced body with the frame node clamped and the interfaces free; with all interior
modes the basis spans the full constrained space and they equal the FE frequencies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import scipy.linalg

from fem_data.beam import DOF_NAMES, BeamFE
from fem_data.errors import ParameterError
from reduction.body import ReducedBody, lowest_eigh
from reduction.bridge import make_reduced_body
from reduction.cache import spec_key
from reduction.modal import normalize_signs

__all__ = ["craig_bampton", "craig_bampton_spec", "resolve_interfaces"]


def resolve_interfaces(fe: BeamFE, frame_node: int | str, interfaces: Mapping[int | str, Sequence[str]]
                       ) -> tuple[int, dict[str, int], list[tuple[int, str]]]:
    """Frame node index, named interface nodes and sorted ``(node, dof)`` interface DOFs.

    Raises
    ------
    ParameterError
        Unknown node or dof, an interface on the frame node, or a repeated interface DOF.
    """
    frame = fe.node(frame_node)
    names = {v: k for k, v in sorted(fe.node_sets.items(), reverse=True)}
    nodes: dict[str, int] = {}
    pairs: list[tuple[int, str]] = []
    for node, dofs in interfaces.items():
        i = fe.node(node)
        if i == frame:
            raise ParameterError("interfaces", node, f"a node other than the frame node {frame_node!r}")
        if isinstance(dofs, str):
            dofs = (dofs,)
        if not dofs:
            raise ParameterError(f"interfaces[{node!r}]", dofs, f"a non-empty subset of {DOF_NAMES}")
        for d in dofs:
            fe.dof(i, d)
            if (i, d) in pairs:
                raise ParameterError(f"interfaces[{node!r}]", dofs, "DOFs listed once")
            pairs.append((i, d))
        nodes[node if isinstance(node, str) else names.get(i, str(i))] = i
    pairs.sort(key=lambda p: (p[0], DOF_NAMES.index(p[1])))
    return frame, nodes, pairs


def craig_bampton_spec(fe_description: dict, frame: int, pairs: Sequence[tuple[int, str]], n_fixed_modes: int) -> dict:
    """The cache spec of a Craig-Bampton reduction (see :mod:`reduction.cache`)."""
    return {"fe": fe_description, "method": "craig-bampton", "frame_node": int(frame),
            "interfaces": [[int(i), d] for i, d in pairs], "n_fixed_modes": int(n_fixed_modes)}


def craig_bampton(fe: BeamFE, frame_node: int | str, interfaces: Mapping[int | str, Sequence[str]],
                  n_fixed_modes: int) -> ReducedBody:
    """Craig-Bampton reduced body with the frame at ``frame_node``.

    Parameters
    ----------
    fe : BeamFE
        FE model of the link (payloads as wanted).
    frame_node : int or str
        Node clamped in every mode (e.g. ``"A"``).
    interfaces : mapping of node -> sequence of dof
        Interface DOFs with a static constraint mode each, e.g. ``{"C": ("ux", "uy")}`` for a pin.
    n_fixed_modes : int
        Number of fixed-interface eigenmodes (>= 0).

    Returns
    -------
    ReducedBody
        ``method="craig-bampton"``, ``m = n_interface_dofs + n_fixed_modes`` coordinates, labels
        ``"static C ux"``, ..., ``"fixed 1"``, ...

    Raises
    ------
    ParameterError
        Bad node/dof, or ``n_fixed_modes`` negative or more than the interior DOFs.
    """
    if isinstance(n_fixed_modes, bool) or not isinstance(n_fixed_modes, (int, np.integer)) or n_fixed_modes < 0:
        raise ParameterError("n_fixed_modes", n_fixed_modes, "an integer >= 0")
    frame, nodes, pairs = resolve_interfaces(fe, frame_node, interfaces)
    if not pairs and n_fixed_modes == 0:
        raise ParameterError("n_fixed_modes", n_fixed_modes, ">= 1 when there are no interface DOFs")
    b = np.array([fe.dof(i, d) for i, d in pairs], dtype=int)
    fixed = np.array([fe.dof(frame, d) for d in DOF_NAMES])
    interior = np.setdiff1d(np.arange(fe.n_dof), np.concatenate([fixed, b]))
    if n_fixed_modes > interior.size:
        raise ParameterError("n_fixed_modes", n_fixed_modes, f"<= {interior.size} (interior DOFs of this mesh)")
    K = fe.K.tocsc()
    Kii = K[interior][:, interior].toarray()
    Mii = fe.M[interior][:, interior].toarray()
    cols = []
    if b.size:
        Kib = K[interior][:, b].toarray()
        Psi_c = np.zeros((fe.n_dof, b.size))
        Psi_c[b, np.arange(b.size)] = 1.0
        Psi_c[interior] = -scipy.linalg.solve(Kii, Kib, assume_a="pos")
        cols.append(Psi_c)
    if n_fixed_modes:
        _, V = lowest_eigh(Kii, Mii, n_fixed_modes)
        Phi = np.zeros((fe.n_dof, n_fixed_modes))
        Phi[interior] = V
        cols.append(normalize_signs(fe, Phi))
    Psi = np.hstack(cols)
    names = {v: k for k, v in nodes.items()}
    labels = [f"static {names[i]} {d}" for i, d in pairs] + [f"fixed {k + 1}" for k in range(n_fixed_modes)]
    frame_name = {v: k for k, v in sorted(fe.node_sets.items(), reverse=True)}.get(frame, str(frame))
    by_node: dict[int, list[str]] = {}
    for i, d in pairs:
        by_node.setdefault(i, []).append(d)
    boundary = f"frame {frame_name} clamped; interfaces " + (
        ", ".join(f"{names[i]}({','.join(ds)})" for i, ds in by_node.items()) if by_node else "none")
    key = spec_key(craig_bampton_spec(fe.description(), frame, pairs, n_fixed_modes))
    return make_reduced_body(fe, Psi, labels, "craig-bampton", boundary, frame, nodes, key)
