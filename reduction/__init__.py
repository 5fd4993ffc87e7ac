"""Modal and Craig-Bampton reduction of the links, the reduced-body value and its disk cache.

Knows nothing of controllers and nothing of Exudyn (the Exudyn object is built from a
:class:`ReducedBody` by :mod:`lambda_exu.ffrf`).

Entry points
------------
* :func:`modal_reduction` (:mod:`reduction.modal`) and :func:`craig_bampton`
  (:mod:`reduction.craig_bampton`): reduce a :class:`~fem_data.beam.BeamFE`;
* :func:`reduced_link`: build the FE of a link of a robot and reduce it, through the
  disk cache (:mod:`reduction.cache`);
* :func:`plant_bodies`: the plant's two reduced links as set by ``robot.reduction``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters
from reduction.body import FEInfo, ReducedBody, reduced_frequencies_hz
from reduction.bridge import PointCloud, point_cloud
from reduction.cache import CODE_VERSION, get_or_build, spec_key
from reduction.craig_bampton import craig_bampton, craig_bampton_spec, resolve_interfaces
from reduction.modal import NAMED_BOUNDARIES, constrained_eigenmodes, modal_reduction, modal_spec, resolve_constraints

__all__ = [
    "CODE_VERSION",
    "FEInfo",
    "NAMED_BOUNDARIES",
    "PointCloud",
    "ReducedBody",
    "constrained_eigenmodes",
    "craig_bampton",
    "modal_reduction",
    "plant_bodies",
    "point_cloud",
    "reduced_frequencies_hz",
    "reduced_link",
    "PLANT_INTERFACES",
]

#: the plant's joints per link: frame node and interface DOFs (a pin at C: ux, uy)
PLANT_INTERFACES: dict[str, tuple[str, dict[str, tuple[str, ...]]]] = {
    "long": ("A", {"C": ("ux", "uy")}),
    "short": ("B", {"C": ("ux", "uy")}),
}


def reduced_link(robot: RobotParameters, link: str, method: str = "craig-bampton", *,
                 n_modes: int | None = None, fixed: str | Sequence[tuple[int | str, str]] | None = None,
                 frame_node: int | str | None = None, interfaces: Mapping[int | str, Sequence[str]] | None = None,
                 n_fixed_modes: int | None = None, elements: int | None = None, payload: bool = True,
                 formulation: str = "euler-bernoulli", use_cache: bool = True,
                 ) -> tuple[ReducedBody, str]:
    """Build and reduce one link of ``robot``, through the disk cache.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    link : {"long", "short"}
        Which link.
    method : {"modal", "craig-bampton"}
        Reduction method.
    n_modes : int
        Modal: number of elastic modes.
    fixed : str or sequence of (node, dof)
        Modal: constraints (see :func:`~reduction.modal.modal_reduction`).
    frame_node, interfaces, n_fixed_modes
        Craig-Bampton: see :func:`~reduction.craig_bampton.craig_bampton`; default frame and interfaces
        are the plant's (:data:`PLANT_INTERFACES`).
    elements, payload, formulation
        FE model, see :func:`~fem_data.beam.link_fe`.
    use_cache : bool
        Read and write the disk cache.

    Returns
    -------
    body : ReducedBody
    status : str
        Cache status, see :func:`~reduction.cache.get_or_build`.
    """
    fe = link_fe(robot, link, elements=elements, payload=payload, formulation=formulation)
    if method == "modal":
        if n_modes is None or fixed is None:
            raise ParameterError("n_modes/fixed", (n_modes, fixed), "both given for the modal method")
        boundary, pairs = resolve_constraints(fe, fixed)
        key = spec_key(modal_spec(fe.description(), boundary, pairs, n_modes))
        return get_or_build(key, lambda: modal_reduction(fe, fixed, n_modes), use_cache)
    if method == "craig-bampton":
        default_frame, default_interfaces = PLANT_INTERFACES[link]
        frame_node = default_frame if frame_node is None else frame_node
        interfaces = default_interfaces if interfaces is None else interfaces
        if n_fixed_modes is None:
            raise ParameterError("n_fixed_modes", n_fixed_modes, "an integer >= 0 for craig-bampton")
        frame, _, pairs = resolve_interfaces(fe, frame_node, interfaces)
        key = spec_key(craig_bampton_spec(fe.description(), frame, pairs, n_fixed_modes))
        return get_or_build(key, lambda: craig_bampton(fe, frame_node, interfaces, n_fixed_modes), use_cache)
    raise ParameterError("method", method, "'modal' or 'craig-bampton'")


def plant_bodies(robot: RobotParameters, *, formulation: str = "euler-bernoulli", use_cache: bool = True
                 ) -> tuple[ReducedBody, ReducedBody]:
    """The plant's reduced long and short links, as set by ``robot.reduction`` (through the cache).

    ``method="craig-bampton"`` (default): long link frame at A (clamped in the modes),
    static modes of the pin C (ux, uy) and ``long_modes - 2`` fixed-interface modes,
    bracket and end-effector included; short link frame at B, pin C (ux, uy),
    ``short_modes - 2`` fixed-interface modes.

    ``method="modal"``: ``long_modes`` (``short_modes``) eigenmodes of the link pinned at
    its start (ux, uy) and supported at C across the link (uy): the floating frame sits at
    A (B) with its x axis through C, so the pins at A and C are exact for the frame and the
    modes only add bending (and the axial motion of C the bending modes carry, none).

    Returns
    -------
    long_body, short_body : ReducedBody
    """
    red = robot.reduction
    if red.method == "craig-bampton":
        long_body, _ = reduced_link(robot, "long", "craig-bampton", n_fixed_modes=red.long_modes - 2,
                                    formulation=formulation, use_cache=use_cache)
        short_body, _ = reduced_link(robot, "short", "craig-bampton", n_fixed_modes=red.short_modes - 2,
                                     formulation=formulation, use_cache=use_cache)
    else:
        long_body, _ = reduced_link(robot, "long", "modal", n_modes=red.long_modes,
                                    fixed=[("A", "ux"), ("A", "uy"), ("C", "uy")],
                                    formulation=formulation, use_cache=use_cache)
        short_body, _ = reduced_link(robot, "short", "modal", n_modes=red.short_modes,
                                     fixed=[("B", "ux"), ("B", "uy"), ("C", "uy")],
                                     formulation=formulation, use_cache=use_cache)
    return long_body, short_body
