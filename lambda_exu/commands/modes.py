"""``lambda-exu modes``: eigenfrequencies of one link from the beam FE and its reduction.

Examples::

    lambda-exu modes --link long --bc clamped-free --json
    lambda-exu modes --link long --bc craig-bampton --n 6 --payload
    lambda-exu modes --link short --bc free-free --elements 48 --formulation timoshenko

``--bc`` clamped-free / pinned-pinned / free-free: the lowest ``--n`` elastic modes of the
FE model (:func:`reduction.modal_reduction`; the free-free rigid-body modes are left
out). ``--bc craig-bampton``: the plant's Craig-Bampton body (frame at the link's start
clamped, pin C with static modes ux, uy, and ``--n - 2`` fixed-interface modes); its
frequencies are those of the reduced body with the frame clamped and C free. Without
``--payload`` the bare strip. For a bare strip and a named condition the classical
Euler-Bernoulli values (no rotary inertia) are printed alongside; the FE includes the
section's rotary inertia, which lowers the frequencies by about ``(β r)² / 2``.
"""

from __future__ import annotations

import argparse

import numpy as np

from fem_data.beam import FORMULATIONS, analytic_eb_frequencies_hz, link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import MAX_ELEMENTS, MAX_MODES, RobotParameters
from lambda_exu.commands._common import (
    IMAGE_SUFFIXES,
    add_robot_argument,
    check_output_file,
    emit_json,
    robot_from_args,
)
from reduction import PLANT_INTERFACES, craig_bampton, modal_reduction
from reduction.body import ReducedBody, lowest_eigh

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "compute_modes"]

NAME = "modes"
HELP = "eigenfrequencies of a link (beam FE, modal or Craig-Bampton reduction)"
DESCRIPTION = (
    "Eigenfrequencies in Hz of the long or short link: the lowest N elastic modes of the beam FE under a "
    "named end condition (rigid-body modes of free-free left out), or the plant's Craig-Bampton body "
    "(frame at the link's start clamped, pin C free; N coordinates = 2 static + N-2 fixed-interface modes). "
    "Bare strip unless --payload. For a bare strip and a named condition the classical Euler-Bernoulli "
    "frequencies and the relative differences are listed too."
)

BOUNDARIES = ("clamped-free", "pinned-pinned", "free-free", "craig-bampton")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--link", choices=("long", "short"), default="long", help="which link (default long)")
    p.add_argument("--bc", choices=BOUNDARIES, default="clamped-free", help="boundary condition (default clamped-free)")
    p.add_argument("--n", type=int, default=None,
                   help=f"number of modes, 1 .. {MAX_MODES} and at most the FE's free DOFs (default 4; craig-bampton: "
                        "reduced coordinates incl. the 2 static modes, "
                        "default robot.reduction.long_modes / short_modes)")
    p.add_argument("--elements", type=int, default=None,
                   help=f"beam elements, 2 .. {MAX_ELEMENTS} (default from the robot parameters)")
    p.add_argument("--payload", action="store_true", help="include bracket at C and end-effector at E (long link)")
    p.add_argument("--formulation", choices=FORMULATIONS, default="euler-bernoulli", help="bending theory")
    p.add_argument("--no-rotary-inertia", dest="rotary_inertia", action="store_false",
                   help="leave the section's rotary inertia out of the mass (the classical Euler-Bernoulli beam)")
    add_robot_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="also draw the reduced link's basis (static and fixed-interface modes) and its eigenmodes")


def compute_modes(robot: RobotParameters, link: str, bc: str, n: int | None = None, elements: int | None = None,
                  payload: bool = False, formulation: str = "euler-bernoulli", rotary_inertia: bool = True,
                  return_body: bool = False) -> dict | tuple[dict, ReducedBody]:
    """The result of ``lambda-exu modes`` as a dictionary (see the module docstring).

    Returns
    -------
    dict
        ``link, bc, elements, payload, formulation, rotary_inertia, n, method, boundary, mode_labels,
        frequencies_hz`` (ascending, Hz), ``mode_kinds`` (``"bending"``/``"axial"`` per frequency),
        ``mass_kg``, ``key``; for a bare strip and a named condition also ``analytic_eb_hz`` and
        ``rel_error_vs_eb`` (per bending mode, classical Euler-Bernoulli without rotary inertia).
        With ``return_body`` the pair ``(dict, ReducedBody)``.
    """
    fe = link_fe(robot, link, elements=elements, payload=payload, formulation=formulation,
                 rotary_inertia=rotary_inertia)
    if bc == "craig-bampton":
        n = (robot.reduction.long_modes if link == "long" else robot.reduction.short_modes) if n is None else n
        frame, interfaces = PLANT_INTERFACES[link]
        n_static = sum(len(d) for d in interfaces.values())
        if n < n_static:
            raise ParameterError("n", n, f">= {n_static} for craig-bampton (the static modes of the pin at C)")
        body = craig_bampton(fe, frame, interfaces, n - n_static)
    elif bc in BOUNDARIES:
        n = 4 if n is None else n
        body = modal_reduction(fe, bc, n)
    else:
        raise ParameterError("bc", bc, f"one of {BOUNDARIES}")
    _, X = lowest_eigh(np.asarray(body.K_reduced), np.asarray(body.M_reduced))  # ascending, as frequencies_hz
    shapes = np.asarray(body.Psi) @ X  # eigenmodes of the reduced body on the beam DOFs
    axial = np.abs(shapes[0::3]).max(axis=0) > 1e-6 * np.abs(shapes[1::3]).max(axis=0)
    out = {
        "link": link, "bc": bc, "elements": fe.n_elements, "payload": bool(payload), "formulation": formulation,
        "rotary_inertia": bool(rotary_inertia), "n": int(n), "method": body.method, "boundary": body.boundary,
        "mode_labels": list(body.mode_labels),
        "frequencies_hz": [float(v) for v in body.frequencies_hz],
        "mode_kinds": ["axial" if a else "bending" for a in axial],
        "mass_kg": float(body.fe.total_mass), "key": body.key,
    }
    if not payload and bc != "craig-bampton":
        fb = np.asarray(out["frequencies_hz"])[~axial]
        fa = analytic_eb_frequencies_hz(bc, fb.size, fe.length, fe.EI, fe.rhoA)
        out["analytic_eb_hz"] = [float(v) for v in fa]
        out["rel_error_vs_eb"] = [float(a / b - 1.0) for a, b in zip(fb, fa, strict=True)]
    return (out, body) if return_body else out


def run(args: argparse.Namespace) -> int:
    if args.n is not None and args.n > MAX_MODES:  # n < 1 or more than the FE has: named by the reduction
        raise ParameterError("--n", args.n, f"an integer <= {MAX_MODES} (fem_data.parameters.MAX_MODES)")
    if args.elements is not None and not 2 <= args.elements <= MAX_ELEMENTS:
        raise ParameterError("--elements", args.elements, f"an integer in [2, {MAX_ELEMENTS}]")
    if args.plot:
        check_output_file("--plot", args.plot, IMAGE_SUFFIXES)
    robot = robot_from_args(args)
    res, body = compute_modes(robot, args.link, args.bc, args.n, args.elements, args.payload, args.formulation,
                              args.rotary_inertia, return_body=True)
    if args.plot:
        from lambda_exu.drawing import plot_link_modes, save_figure

        res["plot"] = str(save_figure(plot_link_modes(body), args.plot))
    if args.json:
        emit_json(res)
        return 0
    print(f"{res['link']} link, {res['boundary']}, {res['elements']} {res['formulation']} elements, "
          f"{'with' if res['payload'] else 'no'} payload, {'with' if res['rotary_inertia'] else 'no'} rotary inertia, "
          f"mass {res['mass_kg']:.4f} kg")
    has_eb = "analytic_eb_hz" in res
    head = f"{'#':>3}  {'f / Hz':>14}  {'kind':>7}"
    print(head + (f"  {'EB analytic / Hz':>17}  {'rel. diff':>10}" if has_eb else ""))
    eb = iter(zip(res.get("analytic_eb_hz", []), res.get("rel_error_vs_eb", []), strict=True))
    for i, (f, kind) in enumerate(zip(res["frequencies_hz"], res["mode_kinds"], strict=True), start=1):
        line = f"{i:>3}  {f:>14.6f}  {kind:>7}"
        if has_eb and kind == "bending":
            a, e = next(eb)
            line += f"  {a:>17.6f}  {e:>10.2e}"
        print(line)
    if args.plot:
        print(f"wrote {res['plot']}")
    return 0
