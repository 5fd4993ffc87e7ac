"""The position law of eq. (10), implemented once: a set point and the model terms in, drive forces out.

``PositionLaw`` is the law part of the composed controllers (:class:`control.position.PositionController`,
:class:`control.impedance.ImpedanceController`). It is immutable once built (gains and options fixed) and
holds no per-sample state: every input arrives as an argument, and what the estimator needs next (the model's
``q̈_e`` under the input) is returned, not written anywhere.

Eq. (10) with the stable sign (derivation and the departures from the paper in :mod:`control.position`)::

    v = ẍ_d − K_P e − K_D ė − K_E [q_e − q_e,d; q̇_e − q̇_e,d],     e = x − x_d,  ė = J q̇_i − ẋ_d
    u = B̄⁺ (M̄ q̈_i* − f̄)                                           with J q̈_i* = v − J̇ q̇_i

For the default options (stable sign, ``ẍ_d`` feed-forward, dynamic left inverse) both steps run on plain
floats (the 2×2 / 3×3 algebra costs less than numpy's call overhead); the numpy reference path covers every
option, and ``tests/test_controller_fast_paths.py`` checks that the two agree (see
docs/decisions/009-float-fast-paths-and-cost.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from control.models import ControllerModel, inv_small, solve3_floats
from control.setpoints import Setpoint
from fem_data.errors import LambdaExuError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from control.position import PositionGains, PositionOptions

__all__ = ["LawOutput", "PositionLaw"]


class LawOutput(NamedTuple):
    """The law's result at one sample.

    Attributes
    ----------
    u : ndarray, shape (2,)
        Drive forces ``[F1, F2]`` in N (unsaturated; the plant saturates).
    q_i_ddot : tuple of float, length n_i
        The model's ``q̈_i`` in m/s² under ``u`` clipped to the drive limits (eq. 6, without the disturbance
        compensation): the prediction the estimator needs at the next sample.
    """

    u: np.ndarray
    q_i_ddot: tuple


def _j_adjugate_rows(J, Mb) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """The rows of ``J adj(M̄)`` (``J`` 2×3 and ``M̄`` 3×3, row-major float sequences), ``adj(M̄)`` and
    ``det(M̄)``: ``J M̄⁻¹ = J adj(M̄) / det(M̄)``, on floats (the flexible model's float paths)."""
    a, b, c, d, e_, f, g, h, i = Mb
    co0, co1, co2 = e_ * i - f * h, f * g - d * i, d * h - e_ * g
    det = a * co0 + b * co1 + c * co2
    Mi = (co0, c * h - b * i, b * f - c * e_, co1, a * i - c * g, c * d - a * f, co2, b * g - a * h,
          a * e_ - b * d)
    j0, j1, j2, j3, j4, j5 = J
    rows = (j0 * Mi[0] + j1 * Mi[3] + j2 * Mi[6], j0 * Mi[1] + j1 * Mi[4] + j2 * Mi[7],
            j0 * Mi[2] + j1 * Mi[5] + j2 * Mi[8], j3 * Mi[0] + j4 * Mi[3] + j5 * Mi[6],
            j3 * Mi[1] + j4 * Mi[4] + j5 * Mi[7], j3 * Mi[2] + j4 * Mi[5] + j5 * Mi[8])
    return rows, Mi, det


def _v_flexible(x0, x1, J, KP, KD, KE, q_e, qd0, qd1, qd2, sp):
    """``v`` of eq. (10) (stable sign, ``ẍ_d`` feed-forward) of the flexible model on floats: ``x`` the output,
    ``J`` its Jacobian (6 floats), the gains flat row-major (4 floats each), ``sp`` the set point's 8 floats
    ``(x_d, ẋ_d, ẍ_d, q_e,d, q̇_e,d)``."""
    xd0, xd1, vd0, vd1, ad0, ad1, qe_d, qed_d = sp
    e0, e1 = x0 - xd0, x1 - xd1
    p00, p01, p10, p11 = KP
    d00, d01, d10, d11 = KD
    k00, k01, k10, k11 = KE
    ed0 = J[0] * qd0 + J[1] * qd1 + J[2] * qd2 - vd0
    ed1 = J[3] * qd0 + J[4] * qd1 + J[5] * qd2 - vd1
    qe, qed = q_e - qe_d, qd2 - qed_d
    return (ad0 - p00 * e0 - p01 * e1 - d00 * ed0 - d01 * ed1 - k00 * qe - k01 * qed,
            ad1 - p10 * e0 - p11 * e1 - d10 * ed0 - d11 * ed1 - k10 * qe - k11 * qed)


def _dynamic_inverse(J, Mb, fb, r0, r1, qe_ddot_error, compensate, limits):
    """``u = (J M̄⁻¹ B̄)⁻¹ (r − J M̄⁻¹ f̄)`` (flexible model, ``r = v − J̇ q̇_i``, ``B̄ = [I₂; 0]``) on floats and
    the model's ``q̈_i`` (eq. 6) under ``u`` clipped to ``limits``: ``(u0, u1, q̈_0, q̈_1, q̈_2)``."""
    (A00, A01, A02, A10, A11, A12), Mi, det = _j_adjugate_rows(J, Mb)
    fe = fb[2]
    if compensate and qe_ddot_error:
        # the estimated q_e acceleration error as a generalized force in the q_e row: d / [M_bar^-1]_33
        fe += qe_ddot_error * det / Mi[8]
    w0 = (A00 * fb[0] + A01 * fb[1] + A02 * fe) / det
    w1 = (A10 * fb[0] + A11 * fb[1] + A12 * fe) / det
    A00, A01, A10, A11 = A00 / det, A01 / det, A10 / det, A11 / det
    detA = A00 * A11 - A01 * A10
    s0, s1 = r0 - w0, r1 - w1
    u0, u1 = (A11 * s0 - A01 * s1) / detA, (-A10 * s0 + A00 * s1) / detA
    # the model's accelerations under the saturated input: eq. (6)
    lim0, lim1 = limits
    g0, g1 = fb[0] + min(max(u0, -lim0), lim0), fb[1] + min(max(u1, -lim1), lim1)
    return (u0, u1, (Mi[0] * g0 + Mi[1] * g1 + Mi[2] * fb[2]) / det,
            (Mi[3] * g0 + Mi[4] * g1 + Mi[5] * fb[2]) / det, (Mi[6] * g0 + Mi[7] * g1 + Mi[8] * fb[2]) / det)


def _compensation_flexible(J, Mb, q0, q1, q2):
    """:meth:`PositionLaw.contact_compensation` of the flexible model on floats: the drive forces that cancel
    the generalized contact force ``(q0, q1, q2)``."""
    # the rows of J M_bar^-1 times det(M_bar): the result below is homogeneous of degree 0 in them
    (A00, A01, A02, A10, A11, A12), _, _ = _j_adjugate_rows(J, Mb)
    r0 = A00 * q0 + A01 * q1 + A02 * q2
    r1 = A10 * q0 + A11 * q1 + A12 * q2
    detA = A00 * A11 - A01 * A10
    if detA == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    return (A11 * r0 - A01 * r1) / detA, (-A10 * r0 + A00 * r1) / detA


def impedance_sample_floats(x0, x1, J, jdq, Mb, fb, jc, KP, KD, KE, limits, q_e, qd0, qd1, qd2, sp, qe_ddot_error,
                            compensate, contact, compensate_contact, w, da0, da1, dq0, dq1, Fc0, Fc1):
    """The flexible impedance controller's model arithmetic of one sample (:meth:`control.impedance.
    ImpedanceController.__call__`), on floats; compiled by numba when it is enabled (:func:`impedance_sample`).

    Eq. (10) for the set point ``sp`` (:func:`_v_flexible`, :func:`_dynamic_inverse`); with ``contact``, the
    end-effector Jacobian ``J_E = J + w (∂Δ/∂α1 ⊗ J_c[α1] + ∂Δ/∂q_e ⊗ e_qe)`` (``da``, ``dq`` the two
    derivatives of Δ), the estimated contact force's generalized forces ``Q = J_Eᵀ F_c`` and, with
    ``compensate_contact``, ``u`` minus their compensation (:func:`_compensation_flexible`); the model's ``q̈_i``
    under the clipped ``u`` and ``Q`` (eq. 6, the rate observer's prediction). ``J`` (6), ``jdq`` (``J̇ q̇_i``,
    2), ``Mb`` (9), ``fb`` (3) and ``jc`` (``J_c``'s row of α1, 3) are the model's blocks (tuples of floats).

    Returns
    -------
    tuple of float
        ``u0, u1, Q0, Q1, Q2, q̈_0, q̈_1, q̈_2`` and ``J_E`` row-major (6; zeros without ``contact``).
    """
    v0, v1 = _v_flexible(x0, x1, J, KP, KD, KE, q_e, qd0, qd1, qd2, sp)
    u0, u1, _, _, _ = _dynamic_inverse(J, Mb, fb, v0 - jdq[0], v1 - jdq[1], qe_ddot_error, compensate, limits)
    Q0 = Q1 = Q2 = 0.0
    E00 = E01 = E02 = E10 = E11 = E12 = 0.0
    if contact:
        j0, j1, j2 = jc
        E00, E01, E02 = J[0] + w * (da0 * j0), J[1] + w * (da0 * j1), J[2] + w * (da0 * j2 + dq0)
        E10, E11, E12 = J[3] + w * (da1 * j0), J[4] + w * (da1 * j1), J[5] + w * (da1 * j2 + dq1)
        Q0, Q1, Q2 = E00 * Fc0 + E10 * Fc1, E01 * Fc0 + E11 * Fc1, E02 * Fc0 + E12 * Fc1
        if compensate_contact:
            c0, c1 = _compensation_flexible(J, Mb, Q0, Q1, Q2)
            u0, u1 = u0 - c0, u1 - c1
    lim0, lim1 = limits
    a0, a1, a2 = solve3_floats(Mb, (fb[0] + min(max(u0, -lim0), lim0) + Q0, fb[1] + min(max(u1, -lim1), lim1) + Q1,
                                    fb[2] + 0.0 + Q2))
    return u0, u1, Q0, Q1, Q2, a0, a1, a2, E00, E01, E02, E10, E11, E12


def friction_sensitivity_floats(Mb, jc, r, lever, dd0, dd1, JE, F0, F1, dF0, dF1):
    """The online friction estimate's model terms (:meth:`control.impedance.ImpedanceController._adapt_friction`)
    on floats; compiled by numba when it is enabled (:func:`friction_sensitivity`).

    With the tool angle's gradient ``∂β/∂q_i = −(J_c[α1] + [0, 0, r])`` (``jc`` the row of α1, ``r`` the mode's
    tip slope) and the tool's lever ``J_lever = lever (dd0, dd1)ᵀ ∂β/∂q_i``: the ``q_e`` rows of
    ``M̄⁻¹ J_leverᵀ F_c`` (the lever's share of the estimated contact force ``(F0, F1)``) and of
    ``M̄⁻¹ (J_E + J_lever)ᵀ ∂F_c/∂μ`` (the sensitivity ``s``; ``JE`` the end-effector Jacobian row-major, 6
    floats, ``(dF0, dF1)`` the force's derivative in ``μ``), by the adjugate's last row over the determinant.
    Returns ``(lever_acc, s)``.
    """
    b0, b1, b2 = -(jc[0] + 0.0), -(jc[1] + 0.0), -(jc[2] + r)
    L00, L01, L02 = lever * (dd0 * b0), lever * (dd0 * b1), lever * (dd0 * b2)
    L10, L11, L12 = lever * (dd1 * b0), lever * (dd1 * b1), lever * (dd1 * b2)
    E00, E01, E02, E10, E11, E12 = JE
    Ma, Mb_, Mc, Md, Me, Mf, Mg, Mh, Mi = Mb
    co0, co1, co2 = Me * Mi - Mf * Mh, Mf * Mg - Md * Mi, Md * Mh - Me * Mg
    det = Ma * co0 + Mb_ * co1 + Mc * co2
    if det == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    m1, m2 = Mb_ * Mg - Ma * Mh, Ma * Me - Mb_ * Md
    lever_acc = (co2 * (L00 * F0 + L10 * F1) + m1 * (L01 * F0 + L11 * F1) + m2 * (L02 * F0 + L12 * F1)) / det
    s = (co2 * ((E00 + L00) * dF0 + (E10 + L10) * dF1) + m1 * ((E01 + L01) * dF0 + (E11 + L11) * dF1)
         + m2 * ((E02 + L02) * dF0 + (E12 + L12) * dF1)) / det
    return lever_acc, s


def tool_lever_force_floats(jc, r, lever, d0, d1, F0, F1):
    """The generalized force of the tool's lever: a force ``(F0, F1)`` (N) on the tool's tip, ``lever`` (m) along
    the tool axis ``d = (d0, d1)`` from E, acts on the link's end as the same force and the moment
    ``lever d × F``; the moment's part of ``J_tipᵀ F`` is ``J_leverᵀ F`` with ``J_lever = lever (∂d/∂β) ∂β/∂q_i``,
    ``∂d/∂β = (d1, −d0)`` and ``∂β/∂q_i = −(J_c[α1] + [0, 0, r])`` (eq. 12; ``jc`` the row of α1, 3 floats, ``r``
    the mode's tip slope, 0 for a rigid link). Returns the three floats of ``J_leverᵀ F`` (the known surface's
    ``known_tip_lever``, :class:`control.impedance.ImpedanceOptions`; the friction estimate's observer applies the
    same lever, :func:`friction_sensitivity_floats`)."""
    m = lever * (d1 * F0 - d0 * F1)
    return -m * (jc[0] + 0.0), -m * (jc[1] + 0.0), -m * (jc[2] + r)


_FRICTION_SENSITIVITY = None


def friction_sensitivity():
    """:func:`friction_sensitivity_floats` compiled by numba, or the Python function when numba is off or
    unavailable (the same numbers, tested); chosen once per process, at the first call."""
    global _FRICTION_SENSITIVITY
    if _FRICTION_SENSITIVITY is None:
        from control.compiled import compiled_kernel

        kernel = compiled_kernel(friction_sensitivity_floats)
        _FRICTION_SENSITIVITY = friction_sensitivity_floats if kernel is None else kernel
    return _FRICTION_SENSITIVITY


_IMPEDANCE_SAMPLE = None


def impedance_sample():
    """:func:`impedance_sample_floats` compiled by numba (:func:`control.compiled.compiled_kernel`, with the
    functions it calls), or the Python function itself when numba is off or unavailable (the same numbers,
    tested); chosen once per process, at the first call."""
    global _IMPEDANCE_SAMPLE
    if _IMPEDANCE_SAMPLE is None:
        from control.compiled import compiled_kernel

        kernel = compiled_kernel(impedance_sample_floats,
                                 (_j_adjugate_rows, _v_flexible, _dynamic_inverse, _compensation_flexible,
                                  solve3_floats))
        _IMPEDANCE_SAMPLE = impedance_sample_floats if kernel is None else kernel
    return _IMPEDANCE_SAMPLE


def _floats(a) -> list:
    """A 1-D array (or sequence) of numbers as a list of floats."""
    return a.tolist() if isinstance(a, np.ndarray) else [float(v) for v in a]


class PositionLaw:
    """Eq. (10) with the stable sign (or the printed one, for demonstration), for one model and gains.

    Parameters
    ----------
    model : ControllerModel
        The controller's model, with the output weight μ it controls.
    gains : PositionGains
    options : PositionOptions
        ``sign``, ``feedforward``, ``inverse`` and ``disturbance_compensation`` are used here.
    """

    def __init__(self, model: ControllerModel, gains: PositionGains, options: PositionOptions):
        from control.position import PositionGains

        if not isinstance(gains, PositionGains):
            raise ParameterError("gains", gains, "a PositionGains")
        self.model = model
        self.gains = gains
        self.options = options
        self._KP = gains.K_P.tolist()
        self._KD = gains.K_D.tolist()
        self._KE = gains.K_E.tolist()
        # flat row-major (the kernels' form)
        self._gains4 = (tuple(gains.K_P.ravel().tolist()), tuple(gains.K_D.ravel().tolist()),
                        tuple(gains.K_E.ravel().tolist()))
        self._ix = {name: a for name, (a, _, _) in model._index.items()}
        robot = model.robot
        self._force_limits = (float(robot.slider1.force_limit), float(robot.slider2.force_limit))
        self._force_limits_arr = np.array(self._force_limits)
        # B_bar = [I_2; 0] always (drives act on s1, s2 and J_c = [I; .]), which the float paths rely on
        self._fast_v = options.sign == "stable" and options.feedforward
        self._fast_u = options.inverse == "dynamic"
        self._compensate = bool(options.disturbance_compensation)

    def with_gains(self, gains: PositionGains) -> PositionLaw:
        """The same law with other gains."""
        return PositionLaw(self.model, gains, self.options)

    def __call__(self, terms, q_i: np.ndarray, q_i_dot: np.ndarray, setpoint: Setpoint,
                 qe_ddot_error: float = 0.0) -> LawOutput:
        """Drive forces for ``setpoint`` at the estimated state ``q_i, q̇_i`` (``terms`` evaluated there).

        ``qe_ddot_error`` (m/s²): the estimator's error of the model's ``q̈_e``; with
        ``options.disturbance_compensation`` it enters the q_e row of ``f̄`` as ``d / [M̄⁻¹]_ee``.
        """
        if self._fast_v and self._fast_u:
            q_e = float(q_i[2]) if self.model.n_i == 3 else 0.0
            u0, u1, q_i_ddot = self.drive_floats(terms.flat_list, q_e, _floats(q_i_dot), setpoint, qe_ddot_error)
            return LawOutput(np.array([u0, u1]), q_i_ddot)
        v = self.desired_acceleration(terms, q_i, q_i_dot, *setpoint)
        return self.solve(terms, v, qe_ddot_error)

    # ------------------------------------------------------------------ v
    def desired_acceleration(self, terms, q_i: np.ndarray, q_i_dot: np.ndarray, x_d: np.ndarray,
                             xd_dot: np.ndarray, xd_ddot: np.ndarray, qe_d: float = 0.0,
                             qed_d: float = 0.0) -> np.ndarray:
        """The workspace acceleration ``v`` (m/s²) the law imposes; ``qe_d, qed_d`` the desired elastic
        coordinate and rate (m, m/s) of the flexible model."""
        if not self._fast_v:
            return self.desired_acceleration_reference(terms, q_i, q_i_dot, x_d, xd_dot, xd_ddot, qe_d, qed_d)
        q_e = float(q_i[2]) if self.model.n_i == 3 else 0.0
        return np.array(self._v_floats(terms.flat_list, q_e, _floats(q_i_dot), x_d, xd_dot, xd_ddot, qe_d, qed_d))

    def _v_floats(self, F: list, q_e: float, qd: list, x_d, xd_dot, xd_ddot, qe_d: float = 0.0,
                  qed_d: float = 0.0) -> tuple[float, float]:
        """:meth:`desired_acceleration` on floats (stable sign with ``ẍ_d``): ``F`` the model's flat blocks
        (:attr:`control.models.ModelTerms.flat_list`), ``q_e`` and ``qd`` (list of ``q̇_i``) the estimate."""
        ix = self._ix
        x0, x1 = F[ix["x"]:ix["x"] + 2]
        J = F[ix["J"]:ix["J"] + 2 * self.model.n_i]
        xd0, xd1 = _floats(x_d)
        vd0, vd1 = _floats(xd_dot)
        ad0, ad1 = _floats(xd_ddot)
        e0, e1 = x0 - xd0, x1 - xd1
        (p00, p01), (p10, p11) = self._KP
        (d00, d01), (d10, d11) = self._KD
        if len(J) == 4:
            ed0 = J[0] * qd[0] + J[1] * qd[1] - vd0
            ed1 = J[2] * qd[0] + J[3] * qd[1] - vd1
            return (ad0 - p00 * e0 - p01 * e1 - d00 * ed0 - d01 * ed1,
                    ad1 - p10 * e0 - p11 * e1 - d10 * ed0 - d11 * ed1)
        KP, KD, KE = self._gains4
        return _v_flexible(x0, x1, J, KP, KD, KE, q_e, qd[0], qd[1], qd[2],
                           (xd0, xd1, vd0, vd1, ad0, ad1, qe_d, qed_d))

    @property
    def floats(self) -> bool:
        """Whether the law runs on floats for these options (:meth:`drive_floats` available)."""
        return self._fast_v and self._fast_u

    def drive_floats(self, F: list, q_e: float, qd: list, setpoint: Setpoint,
                     qe_ddot_error: float = 0.0) -> tuple[float, float, tuple]:
        """:meth:`__call__` on floats (only when :attr:`floats`): ``F`` the model's flat blocks, ``q_e`` the
        estimated elastic coordinate (0 for the rigid model), ``qd`` the list ``q̇_i``; returns ``(u0, u1,
        q̈_i)``, the same numbers as :meth:`__call__`."""
        v0, v1 = self._v_floats(F, q_e, qd, *setpoint)
        return self._u_floats(F, v0, v1, qe_ddot_error)

    def desired_acceleration_reference(self, terms, q_i: np.ndarray, q_i_dot: np.ndarray, x_d: np.ndarray,
                                       xd_dot: np.ndarray, xd_ddot: np.ndarray, qe_d: float = 0.0,
                                       qed_d: float = 0.0) -> np.ndarray:
        """:meth:`desired_acceleration` in numpy, for every option (the reference of the float path)."""
        g = self.gains
        e = terms.x - x_d
        e_dot = terms.J @ q_i_dot - xd_dot
        if self.options.sign == "paper":
            return g.K_P @ e + g.K_D @ e_dot
        v = -g.K_P @ e - g.K_D @ e_dot
        if self.options.feedforward:
            v = v + xd_ddot
        if self.model.flexible:
            v = v - g.K_E @ np.array([q_i[2] - qe_d, q_i_dot[2] - qed_d])
        return v

    # ------------------------------------------------------------------ u
    def input_for(self, terms, v: np.ndarray, qe_ddot_error: float = 0.0) -> np.ndarray:
        """The input ``u`` (N) that realizes the workspace acceleration ``v`` (m/s²) with the chosen left
        inverse (``qe_ddot_error`` as in :meth:`__call__`)."""
        return self.solve(terms, v, qe_ddot_error).u

    def solve(self, terms, v: np.ndarray, qe_ddot_error: float = 0.0) -> LawOutput:
        """:meth:`input_for` and the model's ``q̈_e`` under the (clipped) input."""
        if not self._fast_u:
            return self.solve_reference(terms, v, qe_ddot_error)
        v0, v1 = _floats(v)
        u0, u1, q_i_ddot = self._u_floats(terms.flat_list, v0, v1, qe_ddot_error)
        return LawOutput(np.array([u0, u1]), q_i_ddot)

    def _u_floats(self, F: list, v0: float, v1: float, qe_ddot_error: float = 0.0) -> tuple[float, float, tuple]:
        """:meth:`solve` on floats (dynamic inverse): ``(u0, u1, q̈_i)`` for ``v = (v0, v1)``."""
        ix = self._ix
        n_i = self.model.n_i
        J = F[ix["J"]:ix["J"] + 2 * n_i]
        jd0, jd1 = F[ix["J_dot_q_dot"]:ix["J_dot_q_dot"] + 2]
        Mb = F[ix["M_bar"]:ix["M_bar"] + n_i * n_i]
        fb = F[ix["f_bar"]:ix["f_bar"] + n_i]
        r0, r1 = v0 - jd0, v1 - jd1
        if n_i == 3:
            return self._dynamic_inverse_floats(J, Mb, fb, r0, r1, qe_ddot_error)
        # rigid: u = M_bar J^-1 (v - J_dot q_dot) - f_bar   (B_bar = I)
        det = J[0] * J[3] - J[1] * J[2]
        if det == 0.0:
            raise LambdaExuError("singular workspace Jacobian J")
        a0 = (J[3] * r0 - J[1] * r1) / det
        a1 = (-J[2] * r0 + J[0] * r1) / det
        u0, u1 = Mb[0] * a0 + Mb[1] * a1 - fb[0], Mb[2] * a0 + Mb[3] * a1 - fb[1]
        # the model's accelerations under the saturated input: M_bar^-1 (f_bar + u_sat)
        lim0, lim1 = self._force_limits
        g0, g1 = fb[0] + min(max(u0, -lim0), lim0), fb[1] + min(max(u1, -lim1), lim1)
        detM = Mb[0] * Mb[3] - Mb[1] * Mb[2]
        return u0, u1, ((Mb[3] * g0 - Mb[1] * g1) / detM, (-Mb[2] * g0 + Mb[0] * g1) / detM)

    def _dynamic_inverse_floats(self, J: list, Mb: list, fb: list, r0: float, r1: float,
                                qe_ddot_error: float) -> tuple[float, float, tuple]:
        """:func:`_dynamic_inverse` with this law's options: ``(u0, u1, q̈_i)``."""
        u0, u1, a0, a1, a2 = _dynamic_inverse(J, Mb, fb, r0, r1, qe_ddot_error, self._compensate,
                                              self._force_limits)
        return u0, u1, (a0, a1, a2)

    def solve_reference(self, terms, v: np.ndarray, qe_ddot_error: float = 0.0) -> LawOutput:
        """:meth:`solve` in numpy, for every option (the reference of the float path)."""
        rhs = v - terms.J_dot_q_dot
        if not self.model.flexible:
            # u = B_bar^-1 (M_bar J^-1 (v - J_dot q_dot) - f_bar), eq. (10) with the stable sign
            u = inv_small(terms.B_bar) @ (terms.M_bar @ (inv_small(terms.J) @ rhs) - terms.f_bar)
            return LawOutput(u, tuple(terms.q_i_ddot(np.clip(u, -self._force_limits_arr, self._force_limits_arr))))
        f_bar = terms.f_bar
        Mi = inv_small(terms.M_bar)
        if self._compensate and qe_ddot_error:
            # the estimated q_e acceleration error as a generalized force in the q_e row: d / [M_bar^-1]_33
            f_bar = f_bar.copy()
            f_bar[2] += qe_ddot_error / Mi[2, 2]
        if self.options.inverse == "dynamic":
            # u = (J M_bar^-1 B_bar)^-1 (v - J_dot q_dot - J M_bar^-1 f_bar)
            JMi = terms.J @ Mi
            u = inv_small(JMi @ terms.B_bar) @ (rhs - JMi @ f_bar)
        else:
            J = terms.J
            q_dd = J.T @ np.linalg.solve(J @ J.T, rhs)
            u = np.linalg.lstsq(terms.B_bar, terms.M_bar @ q_dd - f_bar, rcond=None)[0]
        return LawOutput(u, tuple(terms.q_i_ddot(np.clip(u, -self._force_limits_arr, self._force_limits_arr))))

    def contact_compensation(self, terms, Q: np.ndarray) -> np.ndarray:
        """Drive forces (N) that cancel a generalized contact force ``Q`` (N, shape (n_i,)) in eq. (6).

        With a contact force the model is ``M̄ q̈_i = f̄ + B̄ u + Q``; the dynamic inverse of eq. (10) then needs
        ``u − (J M̄⁻¹ B̄)⁻¹ J M̄⁻¹ Q``; this returns the subtracted term.
        """
        if not self._fast_u:
            return self.contact_compensation_reference(terms, Q)
        return np.array(self.contact_compensation_floats(terms.flat_list, _floats(Q)))

    def contact_compensation_floats(self, F: list, q: Sequence[float]) -> tuple[float, float]:
        """:meth:`contact_compensation` on floats (dynamic inverse): ``F`` the model's flat blocks, ``q`` the
        generalized contact force (n_i floats); returns the two drive forces (N)."""
        # B_bar = [I_2; 0]: J M_bar^-1 B_bar is the first two columns of J M_bar^-1
        ix = self._ix
        n_i = self.model.n_i
        J = F[ix["J"]:ix["J"] + 2 * n_i]
        Mb = F[ix["M_bar"]:ix["M_bar"] + n_i * n_i]
        if n_i == 3:
            return _compensation_flexible(J, Mb, q[0], q[1], q[2])
        a, b, c, d = Mb
        det = a * d - b * c
        Mi = (d / det, -b / det, -c / det, a / det)
        j0, j1, j2, j3 = J
        A00, A01 = j0 * Mi[0] + j1 * Mi[2], j0 * Mi[1] + j1 * Mi[3]
        A10, A11 = j2 * Mi[0] + j3 * Mi[2], j2 * Mi[1] + j3 * Mi[3]
        r0 = A00 * q[0] + A01 * q[1]
        r1 = A10 * q[0] + A11 * q[1]
        detA = A00 * A11 - A01 * A10
        if detA == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        return (A11 * r0 - A01 * r1) / detA, (-A10 * r0 + A00 * r1) / detA

    def contact_compensation_reference(self, terms, Q: np.ndarray) -> np.ndarray:
        """:meth:`contact_compensation` in numpy, for every option (the reference of its float path)."""
        JM = terms.J @ np.linalg.inv(terms.M_bar)
        return np.linalg.solve(JM @ terms.B_bar, JM @ Q)
