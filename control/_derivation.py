"""Symbolic derivation (sympy) of the controller models' equations of motion, eqs. (1a)-(1b).

Nothing here is typed in by hand except the kinematic description of the bodies; the equations of
motion follow from Lagrange's equations of the second kind applied to

* carriage k (k = 1, 2): a point mass ``m_k`` at ``(s_k, 0)``, viscous friction ``d_k``;
* the long link: a floating-frame body with origin A = (s1, 0), frame angle α1 (the chord A→C), nodal
  displacement field ``u = Φ q_e`` (flexible model only). Its kinetic energy is the FE quadratic form
  ``T = ½ vᵀ M_FE v`` of the body-frame nodal velocity

      v = ṡ1 cos α1 · T_x − ṡ1 sin α1 · T_y + α̇1 · (T_r + Ĩ Φ q_e) + Φ q̇_e

  with ``T_x, T_y, T_r`` the rigid-body modes (translations, rotation about A) and ``Ĩ`` the nodal
  operator ``(ux, uy, rz) → (−uy, ux, 0)`` (ω × displacement). With the basis
  ``[T_x, T_y, T_r, ĨΦ, Φ]`` and its Gram matrix ``G = basisᵀ M_FE basis`` (5×5, numbers from the
  FE), ``T = ½ cᵀ G c`` with ``c = [ṡ1 cos α1, −ṡ1 sin α1, α̇1, q_e α̇1, q̇_e]``. The rigid model uses
  the 3×3 block (mass, first moment, rotary inertia about A). Strain energy ``½ k_e q_e²``, Rayleigh
  dissipation ``½ β k_e q̇_e²``;
* the short link: a rigid body with origin B = (s2, 0) and angle α2, Gram matrix ``G_s`` of its rigid
  modes.

Loop closure (1b): ``c(q) = r_C,long − r_C,short = 0`` with
``r_C,long = A + R(α1) [a + u_xC q_e, u_yC q_e]`` and ``r_C,short = B + b [cos α2, sin α2]``.
End-effector (7): ``x = A + R(α1) [L + u_xE q_e, u_yE q_e]``.

The generated function returns, flattened in this order: M (n×n), f (n), c (2), C = ∂c/∂q (2×n),
Ċ (2×n), x (2), ∂x/∂q (2×n), d/dt ∂x/∂q (2×n), T, V.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import sympy as sp

__all__ = ["PARAMETER_NAMES", "PROJECTED_LAYOUT", "derived_functions", "projected_function"]

#: order of the numeric parameter vector ``p`` of the generated functions
PARAMETER_NAMES: tuple[str, ...] = (
    tuple(f"G{i}{j}" for i in range(5) for j in range(i, 5))
    + tuple(f"Gs{i}{j}" for i in range(3) for j in range(i, 3))
    + ("m1", "m2", "d1", "d2", "k_e", "d_e", "a", "b", "L", "uxC", "uyC", "uxE", "uyE")
)


def _sym_matrix(prefix: str, n: int, params: dict[str, sp.Symbol]) -> sp.Matrix:
    return sp.Matrix(n, n, lambda i, j: params[f"{prefix}{min(i, j)}{max(i, j)}"])


_SYMBOLIC: dict[bool, tuple] = {}


def _symbolic_blocks(flexible: bool) -> tuple:
    derived_functions(flexible)
    return _SYMBOLIC[flexible]


@functools.lru_cache(maxsize=2)
def derived_functions(flexible: bool) -> tuple[Callable, Callable, tuple[int, ...], int]:
    """Derive the model once per process and compile it to a plain-python function.

    Parameters
    ----------
    flexible : bool
        True: q = [s1, s2, q_e, α1, α2]; False: q = [s1, s2, α1, α2].

    Returns
    -------
    func : callable
        ``func(q, q_dot, p) -> list of float`` (see the module docstring for the layout).
    closure : callable
        ``closure(q, p) -> list of float``: the loop-closure residual c (2) and C = ∂c/∂q (2×n), flattened
        (cheap; for the Newton solve and ``J_c``).
    sizes : tuple of int
        Lengths of the blocks of the flat output.
    n : int
        Number of generalized coordinates.
    """
    P = {name: sp.Symbol(name, real=True) for name in PARAMETER_NAMES}
    s1, s2, qe, a1, a2 = sp.symbols("s1 s2 q_e alpha1 alpha2", real=True)
    sd1, sd2, qed, ad1, ad2 = sp.symbols("s1_d s2_d q_e_d alpha1_d alpha2_d", real=True)
    if flexible:
        q, qd = [s1, s2, qe, a1, a2], [sd1, sd2, qed, ad1, ad2]
    else:
        qe_ = qed_ = sp.Integer(0)
        qe, qed = qe_, qed_
        q, qd = [s1, s2, a1, a2], [sd1, sd2, ad1, ad2]
    n = len(q)

    G = _sym_matrix("G", 5, P)
    Gs = _sym_matrix("Gs", 3, P)
    c_long = sp.Matrix([sd1 * sp.cos(a1), -sd1 * sp.sin(a1), ad1, qe * ad1, qed])
    if not flexible:
        c_long = c_long[:3, :]
        G = G[:3, :3]
    c_short = sp.Matrix([sd2 * sp.cos(a2), -sd2 * sp.sin(a2), ad2])
    T = (sp.Rational(1, 2) * (c_long.T * G * c_long)[0, 0] + sp.Rational(1, 2) * (c_short.T * Gs * c_short)[0, 0]
         + sp.Rational(1, 2) * P["m1"] * sd1**2 + sp.Rational(1, 2) * P["m2"] * sd2**2)
    V = sp.Rational(1, 2) * P["k_e"] * qe**2
    R = sp.Rational(1, 2) * (P["d1"] * sd1**2 + P["d2"] * sd2**2 + P["d_e"] * qed**2)

    qv, qdv = sp.Matrix(q), sp.Matrix(qd)
    M = sp.hessian(T, qd)
    p_mom = sp.Matrix([sp.diff(T, v) for v in qd])
    # Lagrange: d/dt dT/dq_dot - dT/dq + dV/dq + dR/dq_dot = Q  ->  M q_dd = f + B u + C^T lambda
    h = p_mom.jacobian(qv) * qdv - sp.Matrix([sp.diff(T, v) for v in q])
    f = -h - sp.Matrix([sp.diff(V, v) for v in q]) - sp.Matrix([sp.diff(R, v) for v in qd])

    def rot(angle: sp.Expr, vec: sp.Matrix) -> sp.Matrix:
        return sp.Matrix([sp.cos(angle) * vec[0] - sp.sin(angle) * vec[1],
                          sp.sin(angle) * vec[0] + sp.cos(angle) * vec[1]])

    A = sp.Matrix([s1, 0])
    B = sp.Matrix([s2, 0])
    rC_long = A + rot(a1, sp.Matrix([P["a"] + P["uxC"] * qe, P["uyC"] * qe]))
    rC_short = B + P["b"] * sp.Matrix([sp.cos(a2), sp.sin(a2)])
    cvec = rC_long - rC_short
    Cq = cvec.jacobian(qv)
    Cdot = sp.zeros(2, n)
    for k in range(n):
        Cdot += sp.diff(Cq, q[k]) * qd[k]
    x = A + rot(a1, sp.Matrix([P["L"] + P["uxE"] * qe, P["uyE"] * qe]))
    Xq = x.jacobian(qv)
    Xqdot = sp.zeros(2, n)
    for k in range(n):
        Xqdot += sp.diff(Xq, q[k]) * qd[k]

    _SYMBOLIC[flexible] = (M, f, cvec, Cq, Cdot, x, Xq, Xqdot)
    blocks = [M, f, cvec, Cq, Cdot, x, Xq, Xqdot, sp.Matrix([T]), sp.Matrix([V])]
    flat: list[sp.Expr] = []
    sizes = []
    for blk in blocks:
        items = list(blk)
        sizes.append(len(items))
        flat.extend(items)
    pv = [P[name] for name in PARAMETER_NAMES]
    func = sp.lambdify([q, qd, pv], flat, modules="math", cse=True)
    closure = sp.lambdify([q, pv], list(cvec) + list(Cq), modules="math", cse=True)
    return func, closure, tuple(sizes), n


#: blocks returned by the projected function, in order, with their shapes (n: coordinates, i: independent)
PROJECTED_LAYOUT: tuple[tuple[str, str], ...] = (
    ("q_dot", "n"), ("M", "nn"), ("f", "n"), ("c", "2"), ("C", "2n"), ("C_dot", "2n"), ("c_dd", "2"),
    ("J_c", "ni"), ("b_dd", "n"), ("Cd_inv", "22"), ("M_bar", "ii"), ("f_bar", "i"), ("x", "2"),
    ("X_q", "2n"), ("X_q_dot", "2n"), ("J", "2i"), ("J_dot_q_dot", "2"),
)


def _constants_folded(placeholders: sp.Matrix, values: list) -> sp.Matrix:
    """Placeholders whose stage value is a plain number replaced by that number."""
    flat = [v if getattr(v, "is_Number", False) else p for p, v in zip(list(placeholders), values, strict=True)]
    return sp.Matrix(placeholders.rows, placeholders.cols, flat)


def _code_lines(printer, pairs) -> list[str]:
    return [f"    {sym} = {printer.doprint(expr)}" for sym, expr in pairs]


@functools.lru_cache(maxsize=2)
def projected_function(flexible: bool) -> tuple[Callable, tuple[tuple[str, tuple[int, ...]], ...]]:
    """Generate one plain-python function for everything a control step needs, eqs. (1)-(9).

    ``proj(q, q_i_dot, p) -> list of float`` computes, in three stages with common subexpressions
    eliminated, (A) ``C(q)`` and ``J_c``, ``q̇ = J_c q̇_i``; (B) ``M, f, c, Ċ, x, ∂x/∂q, d/dt ∂x/∂q`` at
    ``(q, q̇)``; (C) ``c'' = Ċ q̇``, ``b''``, ``M̄ = J_cᵀ M J_c``, ``f̄ = J_cᵀ (f − M b'')``, ``J = ∂x/∂q J_c``,
    ``J̇ q̇_i = (d/dt ∂x/∂q) q̇ + ∂x/∂q b''`` — stage C written on placeholder symbols, so the symbolic work
    stays small. Returns the function and the layout ``((name, shape), ...)`` of its flat output
    (:data:`PROJECTED_LAYOUT`).
    """
    import math

    from sympy.printing.pycode import PythonCodePrinter

    _, _, _, n = derived_functions(flexible)
    n_i = n - 2
    names_q = ["s1", "s2", "q_e", "alpha1", "alpha2"] if flexible else ["s1", "s2", "alpha1", "alpha2"]
    names_qd = [f"{v}_d" for v in names_q]
    qd = [sp.Symbol(v, real=True) for v in names_qd]
    qid = [sp.Symbol(f"qid{k}", real=True) for k in range(n_i)]
    exprs = _symbolic_blocks(flexible)
    M, f, cvec, Cq, Cdot, x, Xq, Xqdot = exprs
    printer = PythonCodePrinter({"fully_qualified_modules": False})

    def ph(prefix: str, rows: int, cols: int) -> sp.Matrix:
        return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{prefix}_{i}_{j}", real=True))

    lines = ["def _projected(q, qid, p):",
             f"    {', '.join(names_q)}, = q",
             f"    {', '.join(str(s) for s in qid)}, = qid",
             f"    {', '.join(PARAMETER_NAMES)}, = p"]
    # stage A: C(q), C_d^-1, J_c, q_dot
    C_ph = ph("Cq", 2, n)
    repA, redA = sp.cse(list(Cq), symbols=sp.numbered_symbols("xa"))
    lines += _code_lines(printer, repA)
    lines += _code_lines(printer, zip(list(C_ph), redA, strict=True))
    # entries that are constants (e.g. dc/ds = [1, 0], [-1, 0]) enter the later stages as numbers
    C_ph = _constants_folded(C_ph, redA)
    Cd, Ci = C_ph[:, n_i:], C_ph[:, :n_i]
    det = sp.Symbol("Cd_det", real=True)
    lines.append(f"    Cd_det = {printer.doprint(Cd[0, 0] * Cd[1, 1] - Cd[0, 1] * Cd[1, 0])}")
    Cdinv_ph = ph("Cdinv", 2, 2)
    Cdinv = sp.Matrix([[Cd[1, 1], -Cd[0, 1]], [-Cd[1, 0], Cd[0, 0]]]) / det
    lines += _code_lines(printer, zip(list(Cdinv_ph), list(Cdinv), strict=True))
    Jc_ph = ph("Jc", n, n_i)
    Jc = sp.Matrix.vstack(sp.eye(n_i), -Cdinv_ph * Ci)
    lines += _code_lines(printer, zip(list(Jc_ph), list(Jc), strict=True))
    qdot = Jc_ph * sp.Matrix(qid)
    lines += _code_lines(printer, zip(qd, list(qdot), strict=True))
    # stage B: the model terms at (q, q_dot)
    blocks_B = [M, f, cvec, Cdot, x, Xq, Xqdot]
    M_sym = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"Mm_{min(i, j)}_{max(i, j)}", real=True))  # M symmetric
    phs_B = [M_sym, ph("ff", n, 1), ph("cc", 2, 1), ph("Cdt", 2, n), ph("xx", 2, 1), ph("Xq", 2, n),
             ph("Xqd", 2, n)]
    flatB = [e for blk in blocks_B for e in blk]
    repB, redB = sp.cse(flatB, symbols=sp.numbered_symbols("xb"))
    lines += _code_lines(printer, repB)
    lines += _code_lines(printer, zip([s for m in phs_B for s in m], redB, strict=True))
    # stage C: projections on placeholders (constant entries folded in)
    offset = 0
    folded = []
    for m in phs_B:
        size = len(m)
        folded.append(_constants_folded(m, redB[offset:offset + size]))
        offset += size
    Mm, ff, cc, Cdt, xx, Xqm, Xqdm = folded
    qd_vec = sp.Matrix(qd)
    c_dd = Cdt * qd_vec
    b_dd = sp.Matrix.vstack(sp.zeros(n_i, 1), -Cdinv_ph * c_dd)
    M_bar = Jc_ph.T * Mm * Jc_ph
    f_bar = Jc_ph.T * (ff - Mm * b_dd)
    J = Xqm * Jc_ph
    Jdqd = Xqdm * qd_vec + Xqm * b_dd
    outputs = {"q_dot": qd_vec, "M": Mm, "f": ff, "c": cc, "C": C_ph, "C_dot": Cdt, "c_dd": c_dd, "J_c": Jc_ph,
               "b_dd": b_dd, "Cd_inv": Cdinv_ph, "M_bar": M_bar, "f_bar": f_bar, "x": xx, "X_q": Xqm,
               "X_q_dot": Xqdm, "J": J, "J_dot_q_dot": Jdqd}
    flatC = [e for name, _ in PROJECTED_LAYOUT for e in outputs[name]]
    repC, redC = sp.cse(flatC, symbols=sp.numbered_symbols("xc"))
    lines += _code_lines(printer, repC)
    lines.append("    return [" + ", ".join(printer.doprint(e) for e in redC) + "]")
    namespace = {"math": math, "sin": math.sin, "cos": math.cos, "sqrt": math.sqrt}
    exec("\n".join(lines), namespace)  # noqa: S102 - code generated above from sympy expressions
    dims = {"n": n, "i": n_i, "2": 2}
    layout = tuple((name, tuple(dims[c] for c in shape) if len(shape) > 1 else (dims[shape],))
                   for name, shape in PROJECTED_LAYOUT)
    return namespace["_projected"], layout
