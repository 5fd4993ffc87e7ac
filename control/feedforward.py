"""Elastic feed-forward for the flexible-model position controller: ``q_e,d(t)`` and the shifted target.

Provides :class:`ElasticFeedforward` (a table of the target over a trajectory, built once and sampled by the
controller) and :func:`tip_inverse` (the stable inversion of the tip output on the flexible model).

Why: the flexible controller controls ``x_μ = x_rigid + μ Δ(q_e)`` (``Δ = R(α1) u_E q_e`` the mode's tip
deflection; see :mod:`control.position`), and the link deflects under the inertial loads of the motion. If the
desired elastic coordinate ``q_e,d(t)`` along the desired tip path is known, the controller can follow

    x_μ,d = x_d − (1 − μ) Δ(α1, q_e,d),     and feed back  q_e − q_e,d,

so that ``x = x_μ + (1 − μ) Δ(q_e) = x_d`` when ``q_e = q_e,d``, instead of pulling ``q_e`` to zero.

Two ways to get ``q_e,d`` (``method``):

``"dynamic"`` (default): stable inversion of the tip output on the flexible model.
    The tip path fixes two of the three independent coordinates; the third, ``q_e``, must satisfy the q_e row of eq.
    (5), ``M̄_es s̈ + M̄_ee q̈_e = f̄_e(q_i, q̇_i)``, with ``s(t)`` from the tip's inverse kinematics *with the
    deflection*: ``x_tip(s, q_e) = x_d`` (and ``ṡ, s̈`` from eq. 8 with ``q̇_e, q̈_e``). This second-order ODE in
    ``q_e`` is the zero dynamics of the tip output: non-minimum phase, a real pair ``≈ ±87 rad/s`` at the nominal
    pose, so integrating it forward diverges. Its bounded solution is found as a boundary-value problem on ``[t_start,
    t_end + t_post]`` with ``q_e = 0`` at both ends (rest before the motion, the decaying tail after it; ``t_post`` =
    0.15 s is 13 time constants of the stable branch): central differences on the controller's sample grid, Newton's
    method on the nodal values (the residual at node k depends on nodes k−1, k, k+1, so the Jacobian is tridiagonal,
    ``scipy.linalg.solve_banded``), started from q_e = 0 on the rigid carriage path (its first step is the linear
    inverse). The Jacobian's three partial derivatives (``∂/∂q_e, ∂/∂q̇_e, ∂/∂q̈_e`` of the node residual, finite
    differences) are computed on every ``jacobian_stride``-th node and interpolated: they vary slowly along the path,
    and the modified Newton iteration still converges to the exact discrete solution (the residual is always the full
    nonlinear one). The two-sided stable inverse acts before ``t_start`` (pre-actuation, ``∝ e^{87 (t − t_start)}``):
    the link is bent while the tip stays at rest, so that it can follow the start of the motion. The grid therefore
    starts ``pre_actuation`` (0.1 s, ≈ 9 time constants of the zero dynamics) before ``t_start``, but not before
    t = 0 (the controller's first sample), with ``q_e = 0`` there. Where less than that is available (a motion that
    starts at t = 0) the one-sided solution starts with a kink in ``q̇_e,d`` (``q_e(t_start) ≈ c/p²`` for the
    blend's acceleration growing like ``t²``), which the table smooths by fading in with the 7th-order blend over
    ``start_window`` (30 ms, ≈ 3 time constants) from the grid's start; with the full pre-actuation the fade acts on
    a ``q_e,d`` that is still ``e^{−9}`` small. The table costs model evaluations when
    the controller is built, nothing per sample; the node residuals run on plain floats
    (:meth:`ControllerModel.evaluate_list`, the numbers of ``evaluate``). See
    docs/decisions/002-dynamic-elastic-feedforward.md for the measurements (and
    docs/decisions/009-float-fast-paths-and-cost.md for the build time).
``"quasi-static"``: neglects ``q̈_e`` and ``q̇_e`` against the modal stiffness and keeps the rigid carriage path:
    1. the carriage motion ``s, ṡ, s̈`` of the desired tip path from the rigid model (inverse kinematics and
       eq. 8, exact derivatives);
    2. the q_e row of eq. (5) with ``q̈_e = q̇_e = 0``: ``M̄_es s̈ = f̄_e(s, q_e, ṡ)`` is solved for ``q_e`` by
       Newton steps with the slope ``−k_e``.
    Good when the motion is slow against the first mode (2.6 Hz); on a fast line it lags and leaves the link
    deflected at the end of the motion (docs/decisions/002-dynamic-elastic-feedforward.md).

Tip kinematics (``geometry``). ``"linear"`` (default): the model as it is, first order in ``q_e``.
``"foreshortening"``: the bent link's second-order shortening along its chord (:mod:`control.geometry`, from the
controller's FE mode) in the two places the linear model misses it. (1) The real tip is the model's plus
``δ(s, q_e)`` (:func:`control.geometry.tip_correction`), so the model's tip has to follow ``x_d − δ``. (2) The
q_e row of eq. (5) carries the generalized force of the shortening, ``Q_e`` of
:func:`control.geometry.second_order_force` (the rigid acceleration along the chord on the shortening masses, the
centrifugal stiffening, the joint force at C on the chord's shortening). The table solves the inverse once as
above, then ``geometry_passes`` times again from the last solution with the target ``x_d − δ`` (``ẋ, ẍ`` of ``δ``
by central differences) and ``Q_e``, both evaluated along that last solution and held during the Newton iteration
(a fixed-point iteration over the passes); ``x_μ,d`` is shifted by the ``δ`` of the last solve. The quasi-static
table only shifts its target by the ``δ`` of its rigid path. What it changes on which plant:
docs/decisions/504-line-residual-any-robot.md.

``ẋ_μ,d, ẍ_μ,d, q̇_e,d`` come from central differences on the grid; values between grid points are
interpolated linearly; outside the grid the robot is at rest (``q_e,d = 0``, ``x_μ,d = x_d``).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from control.geometry import GEOMETRIES, Foreshortening, foreshortening, second_order_force, tip_correction
from control.models import ControllerModel, flexible_model, rigid_model
from control.trajectory import blend7
from fem_data.errors import LambdaExuError, ParameterError
from lambda_exu.kinematics import carriages_for_tip

__all__ = ["ElasticFeedforward", "tip_inverse"]


def _quasi_static(model: ControllerModel, x_d, xd_dot, xd_ddot, newton_steps: int):
    """Quasi-static ``q_e`` and the rigid carriage path ``s`` on the grid (see the module docstring)."""
    robot = model.robot
    k_e = model.inertia.mode.modal_stiffness
    rigid = rigid_model(robot)
    n = len(x_d)
    qe = np.zeros(n)
    alpha1 = np.zeros(n)
    S = np.zeros((n, 2))
    for k in range(n):
        s = np.array(carriages_for_tip(robot, x_d[k]))
        J = rigid.evaluate(s, np.zeros(2)).J
        s_dot = np.linalg.solve(J, xd_dot[k])
        tr = rigid.evaluate(s, s_dot)
        s_ddot = np.linalg.solve(tr.J, xd_ddot[k] - tr.J_dot_q_dot)
        for _newton in range(newton_steps):
            terms = model.evaluate(np.array([s[0], s[1], qe[k]]), np.array([s_dot[0], s_dot[1], 0.0]))
            qe[k] += (terms.f_bar[2] - terms.M_bar[2, :2] @ s_ddot) / k_e
        alpha1[k] = terms.q[3]
        S[k] = s
    return qe, alpha1, S


class _TipInverse:
    """Node residuals of the tip output's zero dynamics (the q_e row of eq. 5 along ``x_tip = x_d``)."""

    def __init__(self, tip: ControllerModel, x_d, xd_dot, xd_ddot, dt: float):
        self.tip = tip
        self.x_d, self.v_d, self.a_d = x_d.tolist(), xd_dot.tolist(), xd_ddot.tolist()
        self.dt = dt
        index = tip._index  # offsets of the blocks in the flat model output
        self._ix, self._iJ, self._iJd = index["x"][0], index["J"][0], index["J_dot_q_dot"][0]
        self._iM, self._if = index["M_bar"][0], index["f_bar"][0]
        self._index = index
        #: per node, a generalized force added to the q_e row (N; None: none), see :func:`tip_inverse`
        self.extra_force: np.ndarray | None = None

    def node(self, k: int, qe: float, qed: float, qedd: float, s: list) -> tuple[float, list, float]:
        """Residual ``M̄_e· q̈_i − f̄_e − Q_k`` (N) at node k (``Q_k`` of :attr:`extra_force`, if any), the carriages
        ``s`` of the tip IK and α1."""
        res, s_new, q, _, _ = self._node_terms(k, qe, qed, qedd, s)
        if self.extra_force is not None:
            res -= float(self.extra_force[k])
        return res, s_new, float(q[3])

    def second_order_forces(self, fs: Foreshortening, q: np.ndarray, S: np.ndarray) -> np.ndarray:
        """:func:`control.geometry.second_order_force` at every node for the nodal values ``q`` (m; rates by the
        central differences of :meth:`residual`, zero at the ends) and carriages ``S`` (warm start), N."""
        n = len(q)
        qd, qdd = _nodal_rates(q, self.dt)
        index = self._index
        out = np.zeros(n)
        for k in range(n):
            _, _, q_full, F, qdd_i = self._node_terms(k, float(q[k]), float(qd[k]), float(qdd[k]),
                                                      [float(S[k][0]), float(S[k][1])])

            def block(name: str, F=F) -> np.ndarray:
                a, b, shape = index[name]
                return np.array(F[a:b]).reshape(shape)

            out[k] = second_order_force(fs, np.array(q_full), block("q_dot"), qdd_i, block("M"), block("f"),
                                        block("C"), block("J_c"), block("b_dd"))
        return out

    def _node_terms(self, k: int, qe: float, qed: float, qedd: float, s: list) -> tuple[float, list, list, list,
                                                                                          tuple[float, float, float]]:
        """Residual ``M̄_e· q̈_i − f̄_e`` (N) at node k, the carriages ``s`` of the tip IK, the coordinates ``q``
        and the flat model terms there, and ``q̈_i``."""
        # plain floats throughout (ControllerModel.evaluate_list: the numbers of evaluate, without arrays)
        evaluate = self.tip.evaluate_list
        iJ, ix, iJd, iM, if_ = self._iJ, self._ix, self._iJd, self._iM, self._if
        xd0, xd1 = self.x_d[k]
        s0, s1 = s
        zero = [0.0, 0.0, 0.0]
        for _ in range(8):  # inverse kinematics of the deflected tip (Newton, warm-started)
            F = evaluate([s0, s1, qe], zero)[1]
            x0, x1 = F[ix], F[ix + 1]
            a, b, j02, c, d, j12 = F[iJ:iJ + 6]
            det = a * d - b * c
            r0, r1 = x0 - xd0, x1 - xd1
            ds0, ds1 = (d * r0 - b * r1) / det, (-c * r0 + a * r1) / det
            s0, s1 = s0 - ds0, s1 - ds1
            if abs(ds0) + abs(ds1) < 1e-9:  # quadratic convergence: the error left is ~1e-17 m
                break
        else:
            raise LambdaExuError(f"tip inverse kinematics did not converge at node {k}")
        v0, v1 = self.v_d[k]
        w0, w1 = v0 - j02 * qed, v1 - j12 * qed
        sd0, sd1 = (d * w0 - b * w1) / det, (-c * w0 + a * w1) / det
        q, F = evaluate([s0, s1, qe], [sd0, sd1, qed])
        a, b, j02, c, d, j12 = F[iJ:iJ + 6]
        det = a * d - b * c
        jd0, jd1 = F[iJd], F[iJd + 1]
        a0, a1 = self.a_d[k]
        w0, w1 = a0 - j02 * qedd - jd0, a1 - j12 * qedd - jd1
        sdd0, sdd1 = (d * w0 - b * w1) / det, (-c * w0 + a * w1) / det
        res = F[iM + 6] * sdd0 + F[iM + 7] * sdd1 + F[iM + 8] * qedd - F[if_ + 2]
        return float(res), [s0, s1], q, F, (sdd0, sdd1, qedd)

    def residual(self, q: np.ndarray, S: list) -> tuple[np.ndarray, list, np.ndarray]:
        """Residuals at the interior nodes for nodal values ``q`` (ends fixed), updated carriages, α1."""
        n = len(q)
        qd, qdd = _nodal_rates(q, self.dt)
        R = np.zeros(n)
        alpha1 = np.zeros(n)
        S = list(S)
        ql, qdl, qddl = q.tolist(), qd.tolist(), qdd.tolist()
        for k in range(n):
            R[k], S[k], alpha1[k] = self.node(k, ql[k], qdl[k], qddl[k], S[k])
        return R, S, alpha1


def tip_inverse(model: ControllerModel, x_d: np.ndarray, xd_dot: np.ndarray, xd_ddot: np.ndarray, dt: float,
                q_start: np.ndarray, S_start: np.ndarray, tol: float = 1e-10, max_iter: int = 12,
                jacobian_stride: int = 5, second_order: Foreshortening | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Stable inversion of the tip output on the flexible model (``method="dynamic"`` of the module docstring).

    Parameters
    ----------
    model : ControllerModel
        The flexible model (its dynamics; the tip output is used whatever its output weight).
    x_d, xd_dot, xd_ddot : ndarray, shape (n, 2)
        Desired tip path on an equally spaced grid (m, m/s, m/s²); at rest at both ends.
    dt : float
        Grid step in s.
    q_start : ndarray, shape (n,)
        Initial guess of ``q_e`` (e.g. quasi-static) in m; the end values are replaced by 0.
    S_start : ndarray, shape (n, 2)
        Initial guess of the carriage positions in m (warm start of the tip inverse kinematics).
    tol : float
        Newton stops when the largest update is below ``tol`` (m).
    max_iter : int
        Largest number of Newton iterations.
    jacobian_stride : int
        The node-residual derivatives are computed every ``jacobian_stride`` nodes and interpolated.
    second_order : Foreshortening, optional
        The q_e row also carries the foreshortening's generalized force (:func:`control.geometry.second_order_force`),
        evaluated along the start guess (``q_start``, ``S_start``) and held fixed during the iteration; call again
        from the result to iterate (module docstring).

    Returns
    -------
    q_e : ndarray, shape (n,)
        ``q_e,d`` in m.
    alpha1 : ndarray, shape (n,)
        α1 along the solution in rad.
    S : ndarray, shape (n, 2)
        Carriage positions in m.
    info : dict
        ``iterations``, ``residual`` (largest node residual in N), ``update`` (last update in m).

    Raises
    ------
    LambdaExuError
        If Newton's method does not converge.
    """
    if not model.flexible:
        raise ParameterError("model", model.name, "the flexible model")
    tip = flexible_model(model.robot) if model.output_weight != 1.0 else model
    prob = _TipInverse(tip, np.asarray(x_d, float), np.asarray(xd_dot, float), np.asarray(xd_ddot, float), dt)
    n = len(q_start)
    q = np.array(q_start, dtype=float)
    q[0] = q[-1] = 0.0
    S = [list(map(float, s)) for s in S_start]
    if second_order is not None:
        prob.extra_force = prob.second_order_forces(second_order, q, S)
    R, S, alpha1 = prob.residual(q, S)
    # partial derivatives of the node residual on a sub-grid, by finite differences
    qd = np.gradient(q, dt)
    qdd = np.gradient(qd, dt)
    nodes = sorted(set(range(1, n - 1, max(1, int(jacobian_stride)))) | {n - 2})
    parts = np.zeros((len(nodes), 3))
    h = (1e-6, 1e-4, 1e-2)  # m, m/s, m/s²
    for i, k in enumerate(nodes):
        base = (q[k], qd[k], qdd[k])
        r0 = prob.node(k, *base, S[k])[0]
        for j in range(3):
            arg = list(base)
            arg[j] += h[j]
            parts[i, j] = (prob.node(k, *arg, S[k])[0] - r0) / h[j]
    idx = np.arange(n)
    Fq, Fv, Fa = (np.interp(idx, nodes, parts[:, j]) for j in range(3))
    # tridiagonal Jacobian of the interior residuals in the interior unknowns (banded storage)
    lower = -Fv / (2 * dt) + Fa / dt**2   # d r_k / d q_{k-1}
    diag = Fq - 2 * Fa / dt**2            # d r_k / d q_k
    upper = Fv / (2 * dt) + Fa / dt**2    # d r_k / d q_{k+1}
    m = n - 2
    ab = np.zeros((3, m))
    ab[0, 1:] = upper[1:m]
    ab[1, :] = diag[1:n - 1]
    ab[2, :-1] = lower[2:n - 1]
    lu = scipy.linalg.solve_banded
    update = math.inf
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        dq = lu((1, 1), ab, -R[1:-1])
        q[1:-1] += dq
        R, S, alpha1 = prob.residual(q, S)
        update = float(np.abs(dq).max())
        if update < tol:
            break
    if update >= tol:
        raise LambdaExuError(f"tip inverse did not converge (last update {update:.3g} m)")
    info = {"iterations": iterations, "residual": float(np.abs(R[1:-1]).max()), "update": update}
    return q, alpha1, np.array(S), info


def _geometry_shift(fs: Foreshortening, S: np.ndarray, qe: np.ndarray,
                    dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The foreshortening's displacement of the tip (:func:`control.geometry.tip_correction`) along a planned path
    (carriages ``S``, shape (n, 2), and ``q_e``, shape (n,), on a grid of step ``dt``) and its first two time
    derivatives (central differences; at rest at both ends), each shape (n, 2), m, m/s, m/s²."""
    shift = np.array([tip_correction(fs, float(s[0]), float(s[1]), float(q)) for s, q in zip(S, qe, strict=True)])
    rate = np.gradient(shift, dt, axis=0)
    acc = np.gradient(rate, dt, axis=0)
    for arr in (rate, acc):
        arr[[0, -1]] = 0.0
    return shift, rate, acc


class ElasticFeedforward:
    """Table of ``(x_μ,d, ẋ_μ,d, ẍ_μ,d, q_e,d, q̇_e,d)`` over a trajectory, for the flexible model.

    Parameters
    ----------
    model : ControllerModel
        The flexible model (any output weight; the table uses ``output_weight`` below).
    trajectory : object
        ``sample(t) -> (x_d, ẋ_d, ẍ_d)`` with ``t_start`` and ``t_end`` attributes (s).
    output_weight : float
        μ of the controlled output.
    dt : float
        Grid step in s (the controller's sample time).
    newton_steps : int
        Newton steps for the quasi-static ``q_e`` per grid point.
    method : {"dynamic", "quasi-static"}
        See the module docstring.
    t_post : float
        ``"dynamic"``: length of the grid after ``t_end`` in s (the decaying tail of the stable inverse).
    start_window : float
        ``"dynamic"``: the table is faded in over this time from the start of its grid (s; module docstring).
    pre_actuation : float
        ``"dynamic"``: time before ``t_start`` in s over which the stable inverse may act (limited to t ≥ 0).
    geometry : {"linear", "foreshortening"}
        The model the table is made with (:data:`control.geometry.GEOMETRIES`, module docstring).
    geometry_passes : int
        ``"dynamic"`` with ``"foreshortening"``: how often the stable inverse is solved again with the
        foreshortening evaluated along the last solution.

    Attributes
    ----------
    q_e, q_e_dot : ndarray
        ``q_e,d`` (m) and ``q̇_e,d`` (m/s) on the grid ``t``.
    x, x_dot, x_ddot : ndarray, shape (n, 2)
        ``x_μ,d`` and its derivatives on the grid.
    info : dict
        ``method`` and, for ``"dynamic"``, the Newton statistics of :func:`tip_inverse`.
    """

    def __init__(self, model: ControllerModel, trajectory, output_weight: float, dt: float, newton_steps: int = 2,
                 method: str = "dynamic", t_post: float = 0.15, start_window: float = 0.03,
                 pre_actuation: float = 0.1, geometry: str = "linear", geometry_passes: int = 2):
        if not model.flexible:
            raise ValueError("ElasticFeedforward needs the flexible model")
        if method not in ("dynamic", "quasi-static"):
            raise ParameterError("feedforward.method", method, "'dynamic' or 'quasi-static'")
        if geometry not in GEOMETRIES:
            raise ParameterError("feedforward.geometry", geometry, " or ".join(repr(g) for g in GEOMETRIES))
        if isinstance(geometry_passes, bool) or not isinstance(geometry_passes, int) or geometry_passes < 1:
            raise ParameterError("feedforward.geometry_passes", geometry_passes, "an integer >= 1")
        self.output_weight = float(output_weight)
        self.method = method
        self.geometry = geometry
        if not (math.isfinite(pre_actuation) and pre_actuation >= 0):
            raise ParameterError("feedforward.pre_actuation", pre_actuation, "a finite number >= 0 s")
        t_start = float(trajectory.t_start)
        t_grid = max(t_start - float(pre_actuation), 0.0) if method == "dynamic" and t_start > 0 else t_start
        self.t0 = t_grid - 2 * dt
        t1 = float(trajectory.t_end) + (max(float(t_post), 4 * dt) if method == "dynamic" else 2 * dt)
        n = int(np.ceil((t1 - self.t0) / dt)) + 1
        self.dt = float(dt)
        self.t = self.t0 + dt * np.arange(n)
        x_d, xd_dot, xd_ddot = (np.asarray(v, dtype=float) for v in trajectory.sample(self.t))
        uE = model.inertia.mode.u_E
        self.info = {"method": method}
        if method == "dynamic":
            # started from q_e = 0 on the rigid carriage path (the first Newton step is the linear inverse)
            sl = slice(2, n)  # from the node at the grid's start (t_start - pre-actuation): at rest before it
            S = np.array([carriages_for_tip(model.robot, x) for x in x_d[sl]])
            qe = np.zeros(n)
            alpha1 = np.zeros(n)
            qe[sl], alpha1[sl], S, info = tip_inverse(model, x_d[sl], xd_dot[sl], xd_ddot[sl], dt, qe[sl], S)
            shift = None
            if geometry == "foreshortening":
                fs = foreshortening(model.robot)
                for _pass in range(geometry_passes):
                    shift = _geometry_shift(fs, S, qe[sl], dt)
                    qe[sl], alpha1[sl], S, info = tip_inverse(model, x_d[sl] - shift[0], xd_dot[sl] - shift[1],
                                                              xd_ddot[sl] - shift[2], dt, qe[sl], S,
                                                              second_order=fs)
                self.info["geometry_passes"] = geometry_passes
            alpha1[:2] = alpha1[2]
            if start_window > 0:
                qe = qe * blend7((self.t - t_grid) / start_window)[0]
            self.info.update(info)
        else:
            qe, alpha1, S = _quasi_static(model, x_d, xd_dot, xd_ddot, newton_steps)
            sl = slice(0, n)
            shift = _geometry_shift(foreshortening(model.robot), S, qe, dt) if geometry == "foreshortening" else None
        # the tip target of the linear model: x_d minus the foreshortening's share of the real tip (module
        # docstring), the shift the last inverse was solved with
        x_tip, v_tip, a_tip = x_d.copy(), xd_dot.copy(), xd_ddot.copy()
        if shift is not None:
            x_tip[sl] -= shift[0]
            v_tip[sl] -= shift[1]
            a_tip[sl] -= shift[2]

        def deflection(a1: np.ndarray, q: np.ndarray) -> np.ndarray:
            c, sn = np.cos(a1), np.sin(a1)
            return np.column_stack([c * uE[0] - sn * uE[1], sn * uE[0] + c * uE[1]]) * q[:, None]

        self.q_e = qe
        self.q_e_dot = np.gradient(qe, dt)
        w = 1.0 - self.output_weight
        defl = deflection(alpha1, qe)
        defl_dot = np.gradient(defl, dt, axis=0)
        defl_ddot = np.gradient(defl_dot, dt, axis=0)
        for arr in (self.q_e_dot, defl_dot, defl_ddot):  # at rest outside the motion (one-sided ends)
            arr[[0, 1, -2, -1]] = 0.0
        self.x = x_tip - w * defl
        self.x_dot = v_tip - w * defl_dot
        self.x_ddot = a_tip - w * defl_ddot
        # rows [x, x_dot, x_ddot, q_e, q_e_dot] as floats for sample()
        self._rows = np.column_stack([self.x, self.x_dot, self.x_ddot, self.q_e, self.q_e_dot]).tolist()

    def _sample_reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        """:meth:`sample` in numpy (the reference of its float path)."""
        k, w = self._interval(t)
        a = 1.0 - w
        return (a * self.x[k] + w * self.x[k + 1], a * self.x_dot[k] + w * self.x_dot[k + 1],
                a * self.x_ddot[k] + w * self.x_ddot[k + 1], a * self.q_e[k] + w * self.q_e[k + 1],
                a * self.q_e_dot[k] + w * self.q_e_dot[k + 1])

    def _interval(self, t: float) -> tuple[int, float]:
        u = (float(t) - self.t0) / self.dt
        n = len(self._rows)
        if u <= 0.0:
            return 0, 0.0
        if u >= n - 1:
            return n - 2, 1.0
        k = int(u)
        return k, u - k

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
        """``(x_μ,d, ẋ_μ,d, ẍ_μ,d, q_e,d, q̇_e,d)`` at time ``t`` (s); m, m/s, m/s², m, m/s.

        Linear interpolation on plain floats (the same operations as :meth:`_sample_reference`)."""
        k, w = self._interval(t)
        a = 1.0 - w
        r0, r1 = self._rows[k], self._rows[k + 1]
        v = [a * p + w * q for p, q in zip(r0, r1, strict=True)]
        return (np.array(v[0:2]), np.array(v[2:4]), np.array(v[4:6]), v[6], v[7])


def _nodal_rates(q: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second central differences of the nodal values ``q`` on the grid ``dt`` (zero at the ends)."""
    n = len(q)
    qd = np.zeros(n)
    qdd = np.zeros(n)
    qd[1:-1] = (q[2:] - q[:-2]) / (2 * dt)
    qdd[1:-1] = (q[2:] - 2 * q[1:-1] + q[:-2]) / (dt * dt)
    return qd, qdd
