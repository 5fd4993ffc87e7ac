"""The controllers' models of the λ-robot, paper Section 3, eqs. (1)-(9).

Provides :class:`ControllerModel` (built by :func:`rigid_model`, :func:`flexible_model` or
:func:`controller_model`), the evaluated terms :class:`ModelTerms`, the FE data :class:`LongLinkMode` /
:func:`long_link_mode` and :class:`LinkInertia` / :func:`link_inertia`, and :func:`inv_small`.

Two models, built from the same beam FE (:func:`fem_data.beam.link_fe`) and robot parameters as the
plant, with equations of motion derived symbolically (:mod:`control._derivation`, Lagrange's equations)
and evaluated numerically:

* :func:`rigid_model` — ``q = [s1, s2, α1, α2]``, ``q_i = [s1, s2]``, ``q_d = [α1, α2]``; rigid links whose
  mass, first moment and rotary inertia about the joint are the FE mass matrix projected on the rigid-body
  modes (long link with the bracket at C and the end-effector at E);
* :func:`flexible_model` — ``q = [s1, s2, q_e, α1, α2]``, ``q_i = [s1, s2, q_e]``; ``q_e`` is the amplitude of
  the long link's first elastic mode with A pinned and C pinned transversally (:func:`long_link_mode`),
  normalized so that ``q_e`` is the tip deflection at E normal to the chord, in m. The long link's floating
  frame is the chord A→C, so α1 is the same angle as in the rigid model and the loop closure stays
  rigid-like; the short link is rigid; stiffness-proportional damping ``β k_e`` on ``q_e``.

Equations (paper numbering; the vector of generalized coordinates is ordered ``q = [q_i, q_d]``)::

    (1a) M(q) q̈ = f(q, q̇) + B u + Cᵀ λ            (1b) c(q) = 0,  C = ∂c/∂q = [C_i, C_d]
    (2)  c̈ = C q̈ + c'' ,                           c'' = Ċ q̇
    (3)  q̈ = J_c q̈_i + b'' ,  J_c = [I; −C_d⁻¹ C_i],  b'' = [0; −C_d⁻¹ c'']
    (4)  J_cᵀ M (J_c q̈_i + b'') = J_cᵀ (f + B u)     (J_cᵀ Cᵀ = 0 removes λ)
    (5)  M̄ q̈_i = f̄ + B̄ u ,  M̄ = J_cᵀ M J_c,  f̄ = J_cᵀ (f − M b''),  B̄ = J_cᵀ B
    (6)  q̈_i = M̄⁻¹ (f̄ + B̄ u)
    (7)  x = s(q_i)    (8) ẋ = J q̇_i,  ẍ = J q̈_i + J̇ q̇_i    (9) ẍ = J M̄⁻¹ (f̄ + B̄ u) + J̇ q̇_i

**Sign of f̄.** The paper prints ``f̄ = J_cᵀ (M b'' + f)``. Moving ``J_cᵀ M b''`` of eq. (4) to the right-hand
side gives ``f̄ = J_cᵀ (f − M b'')``, which is what is implemented (the printed sign is a typo; the test
``test_energy_conserved_without_friction`` integrates eq. (6) and would fail with it).

``f`` contains the Coriolis/centrifugal forces ``−(Ṁ q̇ − ∂T/∂q)``, the elastic force ``−k_e q_e``, the modal
damping ``−β k_e q̇_e`` and the carriages' viscous friction ``−d_k ṡ_k``; Coulomb friction of the carriages is
not modelled (``robot.slider*.coulomb`` is 0 by default). ``B`` maps ``u = [F1, F2]`` (N) onto ``s1, s2``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from control._derivation import PARAMETER_NAMES, PROJECTED_LAYOUT, derived_functions, projected_function
from fem_data.errors import LambdaExuError, ParameterError
from fem_data.parameters import RobotParameters
from lambda_exu.kinematics import loop_angles

__all__ = [
    "LongLinkMode",
    "LinkInertia",
    "ModelTerms",
    "ControllerModel",
    "long_link_mode",
    "long_link_frequencies",
    "link_inertia",
    "rigid_model",
    "flexible_model",
    "controller_model",
    "inv_small",
    "solve_small",
    "solve_floats",
    "solve3_floats",
]


@dataclass(frozen=True, eq=False)
class LongLinkMode:
    """The long link's first elastic mode, A pinned, C pinned transversally (the flexible model's ``q_e``).

    Attributes
    ----------
    phi : ndarray, shape (n_dof,)
        Nodal mode shape (DOFs ``ux, uy, rz`` per node, link frame = chord A→C), normalized to
        ``u_y(E) = 1`` (so ``q_e`` is the tip deflection in m).
    x_nodes : ndarray, shape (n_nodes,)
        FE node positions from A in m.
    frequency_hz : float
        Natural frequency of the constrained link (A pinned, C pinned transversally), Hz.
    modal_mass : float
        ``φᵀ M φ`` in kg.
    modal_stiffness : float
        ``k_e = φᵀ K φ`` in N/m.
    u_C, u_E : ndarray, shape (2,)
        Mode displacement ``(u_x, u_y)`` at C and at E, in m per m of ``q_e``.
    tip_slope : float
        Rotation of the link section at E per unit ``q_e`` in rad/m (``r`` of eq. 12).
    gauge_positions : ndarray, shape (n_g,)
        Strain-gauge positions from A in m.
    gauge_strain : ndarray, shape (n_g,)
        Bending strain at the gauges per unit ``q_e``, ``(t/2) φ''(x_g)`` in 1/m.
    """

    phi: np.ndarray
    x_nodes: np.ndarray
    frequency_hz: float
    modal_mass: float
    modal_stiffness: float
    u_C: np.ndarray
    u_E: np.ndarray
    tip_slope: float
    gauge_positions: np.ndarray
    gauge_strain: np.ndarray


@dataclass(frozen=True, eq=False)
class LinkInertia:
    """Inertia data of the links, the Gram matrices of the FFRF bases under the FE mass matrices.

    Attributes
    ----------
    G_long : ndarray, shape (5, 5)
        Long link (with payloads), basis ``[T_x, T_y, T_r, ĨΦ, Φ]``: ``G[0,0]`` is the mass in kg,
        ``G[1,2]`` the first moment ``m x_cm`` about A in kg m, ``G[2,2]`` the rotary inertia about A in kg m².
    G_short : ndarray, shape (3, 3)
        Short link, basis ``[T_x, T_y, T_r]`` about B.
    mode : LongLinkMode
        The elastic mode (used by the flexible model only).
    """

    G_long: np.ndarray
    G_short: np.ndarray
    mode: LongLinkMode

    @property
    def long_mass(self) -> float:
        """Long-link mass incl. bracket and end-effector in kg."""
        return float(self.G_long[0, 0])

    @property
    def long_com(self) -> float:
        """Long-link centre of mass, distance from A along the link in m."""
        return float(self.G_long[1, 2] / self.G_long[0, 0])

    @property
    def long_inertia_A(self) -> float:
        """Long-link rotary inertia about A in kg m²."""
        return float(self.G_long[2, 2])


@functools.lru_cache(maxsize=8)
def long_link_mode(robot: RobotParameters) -> LongLinkMode:
    """First elastic mode of the long link with A pinned (``ux, uy``) and C pinned transversally (``uy``).

    Solved directly on the FE matrices of :func:`fem_data.beam.link_fe` (payloads included): the generalized
    eigenproblem ``K φ = ω² M φ`` restricted to the free DOFs (dense, ``scipy.linalg.eigh``). This is the
    same mode as ``reduction.modal_reduction(fe, [("A","ux"),("A","uy"),("C","uy")], 1)``.

    Parameters
    ----------
    robot : RobotParameters

    Returns
    -------
    LongLinkMode
    """
    from fem_data.beam import link_fe

    fe = link_fe(robot, "long", payload=True)
    M = fe.M.toarray()
    K = fe.K.toarray()
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    w2, V = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], subset_by_index=[0, 0])
    phi = np.zeros(fe.n_dof)
    phi[free] = V[:, 0]
    uE = fe.displacement_rows(fe.length) @ phi
    phi = phi / uE[1]
    t = fe.section.thickness
    gauges = np.asarray(robot.sensors.gauge_positions, dtype=float)
    gauge_strain = np.array([0.5 * t * (fe.curvature_row(g) @ phi) for g in gauges])
    phi.setflags(write=False)
    return LongLinkMode(
        phi=phi,
        x_nodes=np.array(fe.x_nodes),
        frequency_hz=float(math.sqrt(w2[0]) / (2 * math.pi)),
        modal_mass=float(phi @ M @ phi),
        modal_stiffness=float(phi @ K @ phi),
        u_C=fe.displacement_rows(robot.joint_c.position_on_long) @ phi,
        u_E=fe.displacement_rows(fe.length) @ phi,
        tip_slope=float(fe.slope_row(fe.length) @ phi),
        gauge_positions=gauges,
        gauge_strain=gauge_strain,
    )


@functools.lru_cache(maxsize=8)
def long_link_frequencies(robot: RobotParameters, count: int = 2) -> tuple[float, ...]:
    """The long link's first ``count`` natural frequencies in rad/s, the eigenproblem of :func:`long_link_mode`
    (A pinned, C pinned transversally, payloads included; cached per robot)."""
    from fem_data.beam import link_fe

    fe = link_fe(robot, "long", payload=True)
    M, K = fe.M.toarray(), fe.K.toarray()
    fixed = [fe.dof("A", "ux"), fe.dof("A", "uy"), fe.dof("C", "uy")]
    free = np.setdiff1d(np.arange(fe.n_dof), fixed)
    w2 = scipy.linalg.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], subset_by_index=[0, count - 1],
                           eigvals_only=True)
    return tuple(float(math.sqrt(w)) for w in w2)


def _rotate_nodal(u: np.ndarray) -> np.ndarray:
    """The nodal operator Ĩ: (ux, uy, rz) → (−uy, ux, 0) per node (ω × displacement)."""
    out = np.zeros_like(u)
    out[0::3] = -u[1::3]
    out[1::3] = u[0::3]
    return out


@functools.lru_cache(maxsize=8)
def link_inertia(robot: RobotParameters) -> LinkInertia:
    """Gram matrices of the links' FFRF bases (see :class:`LinkInertia`) from the beam FE mass matrices."""
    from fem_data.beam import link_fe

    mode = long_link_mode(robot)
    fe = link_fe(robot, "long", payload=True)
    R = fe.rigid_body_modes()
    basis = np.column_stack([R, _rotate_nodal(mode.phi), mode.phi])
    G_long = basis.T @ (fe.M @ basis)
    fes = link_fe(robot, "short", payload=True)
    Rs = fes.rigid_body_modes()
    G_short = Rs.T @ (fes.M @ Rs)
    G_long = 0.5 * (G_long + G_long.T)
    G_short = 0.5 * (G_short + G_short.T)
    return LinkInertia(G_long=G_long, G_short=G_short, mode=mode)


_new_object = object.__new__


class ModelTerms:
    """All terms of eqs. (1)-(9) evaluated at one state (read-only views of one flat array).

    Attributes
    ----------
    q : ndarray, shape (n,)
        Generalized coordinates ``[q_i, q_d]`` (m, rad).
    q_dot : ndarray, shape (n,)
        Generalized velocities ``J_c q̇_i`` (m/s, rad/s).
    M : ndarray, shape (n, n)
        Mass matrix, eq. (1a).
    f : ndarray, shape (n,)
        Coriolis/centrifugal + elastic + friction forces, eq. (1a).
    B : ndarray, shape (n, 2)
        Input matrix, eq. (1a).
    c : ndarray, shape (2,)
        Loop-closure residual in m, eq. (1b).
    C : ndarray, shape (2, n)
        Constraint Jacobian ∂c/∂q.
    C_dot : ndarray, shape (2, n)
        ``Ċ``.
    c_dd : ndarray, shape (2,)
        Local constraint accelerations ``c'' = Ċ q̇``, eq. (2), m/s².
    J_c : ndarray, shape (n, n_i)
        Eq. (3).
    b_dd : ndarray, shape (n,)
        ``b''`` of eq. (3).
    Cd_inv : ndarray, shape (2, 2)
        ``C_d⁻¹``.
    M_bar, f_bar, B_bar : ndarray, shapes (n_i, n_i), (n_i,), (n_i, 2)
        Eq. (5); ``f̄ = J_cᵀ (f − M b'')``.
    x : ndarray, shape (2,)
        End-effector position E in m, eq. (7).
    X_q, X_q_dot : ndarray, shape (2, n)
        ``∂x/∂q`` and its time derivative.
    J : ndarray, shape (2, n_i)
        Workspace Jacobian, eq. (8a).
    J_dot_q_dot : ndarray, shape (2,)
        ``J̇ q̇_i = (d/dt ∂x/∂q) q̇ + ∂x/∂q b''`` in m/s², eq. (8b).
    J_dot : ndarray, shape (2, n_i)
        ``J̇ = (d/dt ∂x/∂q) J_c + ∂x/∂q J̇_c`` with ``J̇_c = [0; −C_d⁻¹ Ċ J_c]`` (computed on access).
    """

    __slots__ = ("_list", "_arr", "_index", "q", "q_i_dot", "B", "B_bar")

    def __init__(self, flat: np.ndarray | list, index: dict, q: np.ndarray, q_i_dot: np.ndarray, B: np.ndarray,
                 B_bar: np.ndarray):
        # the generated function returns a list: kept as is for the float paths (``_list``), converted to
        # an array only when a block is first read as an ndarray
        if isinstance(flat, list):
            self._list, self._arr = flat, None
        else:
            self._list, self._arr = None, np.asarray(flat, dtype=float)
        self._index = index
        self.q = q
        self.q_i_dot = q_i_dot
        self.B = B
        self.B_bar = B_bar

    @classmethod
    def _of_list(cls, flat: list, index: dict, q: np.ndarray, q_i_dot: np.ndarray, B: np.ndarray,
                 B_bar: np.ndarray) -> ModelTerms:
        """``ModelTerms(flat, ...)`` for a list ``flat`` without the constructor's checks (the per-sample path)."""
        self = _new_object(cls)
        self._list, self._arr, self._index = flat, None, index
        self.q, self.q_i_dot, self.B, self.B_bar = q, q_i_dot, B, B_bar
        return self

    @property
    def _flat(self) -> np.ndarray:
        """All blocks, flat (see :data:`control._derivation.PROJECTED_LAYOUT`)."""
        if self._arr is None:
            self._arr = np.array(self._list)
        return self._arr

    @property
    def flat_list(self) -> list:
        """All blocks, flat, as a list of floats (for float fast paths; do not modify)."""
        if self._list is None:
            self._list = self._arr.tolist()
        return self._list

    def _get(self, name: str) -> np.ndarray:
        a, b, shape = self._index[name]
        return self._flat[a:b].reshape(shape)

    q_dot = property(lambda self: self._get("q_dot"))
    M = property(lambda self: self._get("M"))
    f = property(lambda self: self._get("f"))
    c = property(lambda self: self._get("c"))
    C = property(lambda self: self._get("C"))
    C_dot = property(lambda self: self._get("C_dot"))
    c_dd = property(lambda self: self._get("c_dd"))
    J_c = property(lambda self: self._get("J_c"))
    b_dd = property(lambda self: self._get("b_dd"))
    Cd_inv = property(lambda self: self._get("Cd_inv"))
    M_bar = property(lambda self: self._get("M_bar"))
    f_bar = property(lambda self: self._get("f_bar"))
    x = property(lambda self: self._get("x"))
    X_q = property(lambda self: self._get("X_q"))
    X_q_dot = property(lambda self: self._get("X_q_dot"))
    J = property(lambda self: self._get("J"))
    J_dot_q_dot = property(lambda self: self._get("J_dot_q_dot"))

    @property
    def J_dot(self) -> np.ndarray:
        """``J̇`` of eq. (8b), shape (2, n_i)."""
        J_c = self.J_c
        n_i = J_c.shape[1]
        J_c_dot = np.zeros_like(J_c)
        J_c_dot[n_i:] = -self.Cd_inv @ (self.C_dot @ J_c)
        return self.X_q_dot @ J_c + self.X_q @ J_c_dot

    @property
    def x_dot(self) -> np.ndarray:
        """End-effector velocity ``J q̇_i`` in m/s, eq. (8a)."""
        return self.J @ self.q_i_dot

    def q_i_ddot(self, u: np.ndarray) -> np.ndarray:
        """Independent accelerations of eq. (6) for the input ``u`` (N), shape (n_i,)."""
        return inv_small(self.M_bar) @ (self.f_bar + self.B_bar @ np.asarray(u, dtype=float))


class ControllerModel:
    """A controller model (rigid or flexible), eqs. (1)-(9); build with :func:`rigid_model` /
    :func:`flexible_model`.

    Attributes
    ----------
    name : str
        ``"rigid"`` or ``"flexible"``.
    robot : RobotParameters
        The robot it was built from.
    inertia : LinkInertia
        Link inertia data from the FE.
    n : int
        Number of generalized coordinates (4 rigid, 5 flexible).
    n_i : int
        Number of independent coordinates (2 rigid, 3 flexible).
    coordinate_names : tuple of str
        Names of ``q``.
    """

    def __init__(self, robot: RobotParameters, flexible: bool):
        self.robot = robot
        self.flexible = bool(flexible)
        self.name = "flexible" if flexible else "rigid"
        self.inertia = link_inertia(robot)
        self._func, self._closure, sizes, self.n = derived_functions(self.flexible)
        self._projected, layout = projected_function(self.flexible)
        self._index = {}
        start = 0
        for name, shape in layout:
            size = int(np.prod(shape))
            self._index[name] = (start, start + size, shape)
            start += size
        self.n_i = self.n - 2
        self.coordinate_names = (("s1", "s2", "q_e", "alpha1", "alpha2") if flexible
                                 else ("s1", "s2", "alpha1", "alpha2"))
        self._offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        mode = self.inertia.mode
        self._u_E = (float(mode.u_E[0]), float(mode.u_E[1]))  # the mode's own tip displacement (unweighted)
        values = {f"G{i}{j}": self.inertia.G_long[i, j] for i in range(5) for j in range(i, 5)}
        values.update({f"Gs{i}{j}": self.inertia.G_short[i, j] for i in range(3) for j in range(i, 3)})
        values.update(
            m1=robot.slider1.mass, m2=robot.slider2.mass, d1=robot.slider1.viscous, d2=robot.slider2.viscous,
            k_e=mode.modal_stiffness, d_e=robot.long_link.damping_beta * mode.modal_stiffness,
            a=robot.joint_c.position_on_long, b=robot.short_link.length, L=robot.long_link.length,
            uxC=mode.u_C[0], uyC=mode.u_C[1], uxE=mode.u_E[0], uyE=mode.u_E[1],
        )
        self.parameters = tuple(float(values[name]) for name in PARAMETER_NAMES)
        self._values = values
        self.B = np.zeros((self.n, 2))
        self.B[0, 0] = self.B[1, 1] = 1.0
        self._B_bar = np.eye(self.n_i)[:, :2]  # eq. (5): J_c^T B, with J_c = [I; .] and B = [I_2; 0]
        self.output_weight = 1.0
        # the closure's start (lambda_exu.kinematics.loop_angles) and Newton iteration and eqs. (1)-(9) in one
        # numba call writing into one float array (None: numba off, the Python path)
        self._fused = _fused_evaluate(self.flexible)
        self._start_constants = (values["a"], values["uxC"], values["uyC"], values["b"])
        self._parameter_array = np.array(self.parameters)
        self._out = np.empty(start)

    # ------------------------------------------------------------------ raw terms
    def _raw(self, q: np.ndarray, q_dot: np.ndarray) -> list[np.ndarray]:
        out = np.array(self._func(q.tolist(), q_dot.tolist(), self.parameters))
        o = self._offsets
        n = self.n
        return [out[o[0]:o[1]].reshape(n, n), out[o[1]:o[2]], out[o[2]:o[3]], out[o[3]:o[4]].reshape(2, n),
                out[o[4]:o[5]].reshape(2, n), out[o[5]:o[6]], out[o[6]:o[7]].reshape(2, n),
                out[o[7]:o[8]].reshape(2, n), out[o[8]], out[o[9]]]

    def _closure_terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._closure(q.tolist(), self.parameters)
        return np.array(out[:2]), np.array(out[2:]).reshape(2, self.n)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` of eq. (1a), shape (n, n)."""
        return self._raw(np.asarray(q, float), np.zeros(self.n))[0]

    def forces(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """``f(q, q̇)`` of eq. (1a), shape (n,), N (N m on angles)."""
        return self._raw(np.asarray(q, float), np.asarray(q_dot, float))[1]

    def constraint(self, q: np.ndarray) -> np.ndarray:
        """Loop-closure residual ``c(q)`` of eq. (1b) in m, shape (2,)."""
        return self._closure_terms(np.asarray(q, float))[0]

    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``C = ∂c/∂q``, shape (2, n)."""
        return self._closure_terms(np.asarray(q, float))[1]

    def energy(self, q: np.ndarray, q_dot: np.ndarray) -> tuple[float, float]:
        """Kinetic and potential energy ``(T, V)`` in J."""
        raw = self._raw(np.asarray(q, float), np.asarray(q_dot, float))
        return float(raw[8]), float(raw[9])

    # ------------------------------------------------------------------ loop closure
    def q_dependent(self, q_i: np.ndarray, tol: float = 1e-12, max_iter: int = 20) -> np.ndarray:
        """Solve the loop closure ``c([q_i, q_d]) = 0`` for ``q_d = [α1, α2]`` on the assembly branch.

        A closed-form start (circle intersection with the deformed chord A→C) is refined by Newton's method
        until ``‖c‖∞ ≤ tol`` (m).

        Parameters
        ----------
        q_i : ndarray, shape (n_i,)
            Independent coordinates.
        tol : float
            Residual tolerance in m.

        Returns
        -------
        ndarray, shape (2,)
            ``[α1, α2]`` in rad.

        Raises
        ------
        ParameterError
            If the pose is unreachable (from :func:`lambda_exu.kinematics.loop_angles`).
        LambdaExuError
            If Newton's method does not converge.
        """
        q, _ = self._solve_closure(np.asarray(q_i, dtype=float), tol, max_iter)
        return q[self.n_i:]

    def full_state(self, q_i: np.ndarray, q_i_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Complete ``(q, q̇)`` from the independent ones (loop closure, ``q̇ = J_c q̇_i``)."""
        q_i = np.asarray(q_i, dtype=float)
        q = np.concatenate([q_i, self.q_dependent(q_i)])
        return q, self.evaluate(q_i, q_i_dot, q[self.n_i:]).q_dot

    # ------------------------------------------------------------------ everything at once
    def evaluate(self, q_i: np.ndarray, q_i_dot: np.ndarray, q_d: np.ndarray | None = None) -> ModelTerms:
        """Evaluate eqs. (1)-(9) at the independent state.

        Parameters
        ----------
        q_i, q_i_dot : ndarray, shape (n_i,)
            Independent coordinates and velocities.
        q_d : ndarray, shape (2,), optional
            Dependent coordinates if already known (must satisfy the loop closure); solved otherwise.

        Returns
        -------
        ModelTerms
        """
        q_i = np.asarray(q_i, dtype=float)
        q_i_dot = np.asarray(q_i_dot, dtype=float)
        if q_d is None:
            if self._fused is not None:
                # numba: the closure's start and Newton iteration and eqs. (1)-(9) in one call (the same numbers)
                qi = q_i.tolist()
                fused = self._fused_call(qi, q_i_dot.tolist())
                if fused is not None:
                    return ModelTerms._of_list(fused[1], self._index, np.array(fused[0]), q_i_dot, self.B,
                                               self._B_bar)
            q_list = self._closure_list(q_i.tolist())[0]  # (raises what the iteration found)
        else:
            q_list = [*q_i.tolist(), *np.asarray(q_d, dtype=float).tolist()]
        flat = self._projected(q_list, q_i_dot.tolist(), self.parameters)
        return ModelTerms(flat, self._index, np.array(q_list), q_i_dot, self.B, self._B_bar)

    def evaluate_arrays_lists(self, q_i: np.ndarray, q_i_dot: np.ndarray, qi: list,
                              qid: list) -> tuple[ModelTerms, list]:
        """:meth:`evaluate` of the float arrays ``q_i``, ``q_i_dot`` given with their lists ``qi``, ``qid``
        (``q_i.tolist()``, ``q_i_dot.tolist()``; not changed) for the per-sample path: ``(terms, q)``, ``q`` the
        list of ``terms.q`` (the same numbers as :meth:`evaluate`)."""
        if self._fused is not None:
            fused = self._fused_call(list(qi), qid)
            if fused is not None:
                q = fused[0]
                return ModelTerms._of_list(fused[1], self._index, np.array(q), q_i_dot, self.B, self._B_bar), q
        terms = self.evaluate(q_i, q_i_dot)
        return terms, terms.q.tolist()

    def evaluate_list(self, q_i: list, q_i_dot: list) -> tuple[list, list]:
        """Float fast path of :meth:`evaluate` (same numbers): plain lists in, ``(q, flat)`` out.

        Parameters
        ----------
        q_i, q_i_dot : list of float
            Independent coordinates and velocities (length n_i).

        Returns
        -------
        q : list of float
            ``[q_i, q_d]`` (loop closure solved).
        flat : list of float
            All blocks of :class:`ModelTerms`, flat; block ``name`` is ``flat[a:b]`` with
            ``a, b, shape = model._index[name]``.
        """
        if self._fused is not None:
            fused = self._fused_call([float(v) for v in q_i], [float(v) for v in q_i_dot])
            if fused is not None:
                q_list = [*q_i, fused[0][-2], fused[0][-1]]
                return q_list, fused[1]
        q_list = self._closure_list(q_i)[0]
        return q_list, self._projected(q_list, q_i_dot, self.parameters)

    def _fused_call(self, qi: list, qid: list) -> tuple[list, list] | None:
        """``(q, flat)`` from the numba function (:func:`control.compiled.compiled_evaluate`: the closed-form
        start of :meth:`_closure_start`, the iteration of :meth:`_closure_list`, the projected function; the same
        numbers) for ``q_i``, ``q̇_i`` as lists of floats; None when it did not converge or the start is unreachable
        (the Python path then raises its error)."""
        a, uxC, uyC, b = self._start_constants
        if self.flexible:
            qe = qi[2]
            ax, ay = a + uxC * qe, uyC * qe
        else:
            ax, ay = a, 0.0
        out = self._out
        status, alpha1, alpha2 = self._fused(tuple(qi), ax, ay, math.hypot(ax, ay), b, tuple(qid),
                                             self._parameter_array, out)
        if status != 0:
            return None
        qi.append(alpha1)
        qi.append(alpha2)
        return qi, out.tolist()

    def _solve_closure(self, q_i: np.ndarray, tol: float = 1e-12, max_iter: int = 20) -> tuple[np.ndarray, list]:
        """``q = [q_i, q_d]`` on the assembly branch and the flat closure output ``C`` there."""
        q_list, C = self._closure_list(np.asarray(q_i, dtype=float).tolist(), tol, max_iter)
        return np.array(q_list), C

    def _closure_list(self, q_i: list, tol: float = 1e-12, max_iter: int = 20) -> tuple[list, list]:
        """:meth:`_solve_closure` on plain floats: ``(q, C)`` as lists."""
        q_list = self._closure_start(q_i)
        n, n_i = self.n, self.n_i
        closure, p = self._closure, self.parameters
        for _ in range(max_iter):
            out = closure(q_list, p)
            c0, c1 = out[0], out[1]
            if max(abs(c0), abs(c1)) <= tol:
                return q_list, out[2:]
            C = out[2:]
            # 2x2 inverse of C_d as in _inv2_list (same operations, no array)
            ca, cb, cc, cd = C[n_i], C[n_i + 1], C[n + n_i], C[n + n_i + 1]
            det = ca * cd - cb * cc
            if det == 0.0:
                raise LambdaExuError("singular loop-closure Jacobian C_d (links aligned: alpha1 == alpha2)")
            q_list[n_i] -= cd / det * c0 + -cb / det * c1
            q_list[n_i + 1] -= -cc / det * c0 + ca / det * c1
        raise LambdaExuError(f"loop closure did not converge for q_i = {list(q_i)} "
                             f"(|c| = {max(abs(c0), abs(c1)):.3e} m)")

    def _closure_start(self, q_i: list) -> list:
        """The closed-form start of the loop closure's Newton iteration: ``[q_i, α1, α2]`` from the circle
        intersection with the deformed chord A→C (:func:`lambda_exu.kinematics.loop_angles`)."""
        s1, s2 = float(q_i[0]), float(q_i[1])
        values = self._values
        a = values["a"]
        if self.flexible:
            qe = float(q_i[2])
            ax, ay = a + values["uxC"] * qe, values["uyC"] * qe
        else:
            ax, ay = a, 0.0
        g1, g2 = loop_angles(s1, s2, math.hypot(ax, ay), values["b"])
        return [*q_i, g1 - math.atan2(ay, ax), g2]

    def tip_deflection(self, alpha1: float, q_e: float, weight: float = 1.0) -> np.ndarray:
        """``weight · Δ`` in m, shape (2,), with ``Δ = R(α1) u_E q_e`` the elastic displacement of E by the
        long link's mode (``u_E`` the mode's own tip displacement in the link frame, not scaled by the output
        weight μ).

        The controlled output and E differ by ``E − x_μ = (1 − μ) Δ``: pass ``weight = 1 − μ`` to get that
        difference (:meth:`with_output_weight`). Zero for the rigid model.
        """
        if not self.flexible:
            return np.zeros(2)
        ux, uy = self._u_E
        c, s = math.cos(alpha1), math.sin(alpha1)
        w = weight * q_e
        return np.array([w * (c * ux - s * uy), w * (s * ux + c * uy)])

    def tip_deflection_jacobian(self, alpha1: float, q_e: float) -> tuple[np.ndarray, np.ndarray]:
        """``(∂Δ/∂α1, ∂Δ/∂q_e)`` of :meth:`tip_deflection` (``weight = 1``), each shape (2,), in m/rad and m/m."""
        if not self.flexible:
            return np.zeros(2), np.zeros(2)
        ux, uy = self._u_E
        c, s = math.cos(alpha1), math.sin(alpha1)
        return (np.array([q_e * (-s * ux - c * uy), q_e * (c * ux - s * uy)]),
                np.array([c * ux - s * uy, s * ux + c * uy]))

    def forward_kinematics(self, q_i: np.ndarray) -> np.ndarray:
        """End-effector position ``x = s(q_i)`` of eq. (7) in m, shape (2,)."""
        q, _ = self._solve_closure(np.asarray(q_i, dtype=float))
        return self._raw(q, np.zeros(self.n))[5]

    def q_i_ddot(self, q_i: np.ndarray, q_i_dot: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Independent accelerations, eq. (6), shape (n_i,)."""
        return self.evaluate(q_i, q_i_dot).q_i_ddot(u)

    def inverse_dynamics(self, q_i: np.ndarray, q_i_dot: np.ndarray, q_i_ddot: np.ndarray) -> np.ndarray:
        """Drive forces ``u`` (N) realizing ``q̈_i`` (least squares ``B̄ u = M̄ q̈_i − f̄``; exact for the
        rigid model, where ``B̄`` is 2×2), shape (2,)."""
        t = self.evaluate(q_i, q_i_dot)
        rhs = t.M_bar @ np.asarray(q_i_ddot, dtype=float) - t.f_bar
        return np.linalg.lstsq(t.B_bar, rhs, rcond=None)[0]

    def initial_state(self, s: tuple[float, float] | np.ndarray, q_e: float = 0.0) -> np.ndarray:
        """Independent coordinates at rest for carriage positions ``s`` (and ``q_e`` for the flexible model)."""
        s = np.asarray(s, dtype=float).reshape(2)
        return np.concatenate([s, [q_e]]) if self.flexible else s.copy()

    def with_output_weight(self, mu: float) -> ControllerModel:
        """A copy whose output (eq. 7) weights the elastic tip deflection by ``mu``.

        ``x_μ = A + R(α1) [L + μ u_xE q_e, μ u_yE q_e]``: ``μ = 1`` is the end-effector E (the default),
        ``μ = 0`` the rigid-body part of E (the chord's extension), ``0 < μ < 1`` a point in between (output
        redefinition, see :mod:`control.position`). Dynamics (M, f, c) are unchanged.
        """
        if not self.flexible or mu == self.output_weight:
            return self
        other = object.__new__(ControllerModel)
        other.__dict__.update(self.__dict__)
        values = dict(self._values)
        # relative to the tip (mu = 1), whatever weight this model already has
        values["uxE"] *= mu / self.output_weight
        values["uyE"] *= mu / self.output_weight
        other._values = values
        other.parameters = tuple(float(values[name]) for name in PARAMETER_NAMES)
        other._parameter_array = np.array(other.parameters)
        other.output_weight = float(mu)
        return other

    def __repr__(self) -> str:
        return f"ControllerModel({self.name}, n={self.n}, n_i={self.n_i})"


@functools.lru_cache(maxsize=2)
def _fused_evaluate(flexible: bool):
    """The model's closure iteration and projected function in one numba function
    (:func:`control.compiled.compiled_evaluate`), or None (numba off or unavailable: the Python path)."""
    from control._derivation import generated_code
    from control.compiled import compiled_evaluate

    code = generated_code(flexible)
    n = int(code["n"])
    dims = {"n": n, "i": n - 2, "2": 2}
    size = sum(math.prod(dims[c] for c in shape) if len(shape) > 1 else dims[shape] for _, shape in PROJECTED_LAYOUT)
    return compiled_evaluate(flexible, code["sources"]["closure"], code["sources"]["projected"], n, size)


def _inv2_list(a: float, b: float, c: float, d: float) -> np.ndarray:
    """Inverse of the 2x2 matrix [[a, b], [c, d]] (plain floats in, ndarray out)."""
    det = a * d - b * c
    if det == 0.0:
        raise LambdaExuError("singular loop-closure Jacobian C_d (links aligned: alpha1 == alpha2)")
    return np.array([[d / det, -b / det], [-c / det, a / det]])


def inv_small(A: np.ndarray) -> np.ndarray:
    """Inverse of a 2×2 or 3×3 matrix by the adjugate formula (cheaper than LAPACK for these sizes).

    Raises
    ------
    LambdaExuError
        If the matrix is singular.
    """
    if A.shape == (2, 2):
        (a, b), (c, d) = A.tolist()
        return _inv2_list(a, b, c, d)
    (a, b, c), (d, e, f), (g, h, i) = A.tolist()
    co = [e * i - f * h, f * g - d * i, d * h - e * g]
    det = a * co[0] + b * co[1] + c * co[2]
    if det == 0.0:
        raise LambdaExuError("singular 3x3 matrix")
    return np.array([[co[0], c * h - b * i, b * f - c * e],
                     [co[1], a * i - c * g, c * d - a * f],
                     [co[2], b * g - a * h, a * e - b * d]]) / det


def solve_small(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A⁻¹ b`` for a 2×2 or 3×3 ``A`` by the adjugate formula on plain floats (numpy's LAPACK call costs more
    than the arithmetic at these sizes; the same numbers to round-off, tested against ``np.linalg.solve``).

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``A`` is singular (as ``np.linalg.solve`` does).
    """
    return np.array(solve_floats(A.reshape(-1).tolist(), b.tolist()))


def solve_floats(A: Sequence[float], b: Sequence[float]) -> tuple[float, ...]:
    """:func:`solve_small` on plain floats: ``A`` a 2×2 or 3×3 matrix flat in row-major order (4 or 9 floats),
    ``b`` its right-hand side; returns ``A⁻¹ b`` as a tuple (the same operations, the same numbers).

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``A`` is singular.
    """
    if len(A) == 4:
        a, b_, c, d = A
        x0, x1 = b
        det = a * d - b_ * c
        if det == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        return (d * x0 - b_ * x1) / det, (a * x1 - c * x0) / det
    return solve3_floats(A, b)


def solve3_floats(A, b):
    """:func:`solve_floats` of a 3×3 ``A`` (9 floats, row-major) and ``b`` (3 floats): a tuple of 3 floats (plain
    float code: also compiled by numba inside :func:`control.laws.impedance_sample_floats`)."""
    a, b_, c, d, e, f, g, h, i = A
    x0, x1, x2 = b
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b_ * co1 + c * co2
    if det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    return ((co0 * x0 + (c * h - b_ * i) * x1 + (b_ * f - c * e) * x2) / det,
            (co1 * x0 + (a * i - c * g) * x1 + (c * d - a * f) * x2) / det,
            (co2 * x0 + (b_ * g - a * h) * x1 + (a * e - b_ * d) * x2) / det)


@functools.lru_cache(maxsize=8)
def rigid_model(robot: RobotParameters) -> ControllerModel:
    """The rigid controller model, ``q = [s1, s2, α1, α2]`` (cached per robot)."""
    return ControllerModel(robot, flexible=False)


@functools.lru_cache(maxsize=8)
def flexible_model(robot: RobotParameters) -> ControllerModel:
    """The flexible controller model, ``q = [s1, s2, q_e, α1, α2]`` (cached per robot)."""
    return ControllerModel(robot, flexible=True)


def controller_model(robot: RobotParameters, kind: str) -> ControllerModel:
    """``rigid_model(robot)`` or ``flexible_model(robot)`` by name (``"rigid"`` / ``"flexible"``)."""
    if kind == "rigid":
        return rigid_model(robot)
    if kind == "flexible":
        return flexible_model(robot)
    raise ParameterError("model", kind, "'rigid' or 'flexible'")
