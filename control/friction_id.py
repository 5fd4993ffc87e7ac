"""The wall's Coulomb friction identified from a probe pass: the drives' quasi-static balance along a slow slide.

The controller is not told the wall's friction (issue 12). A lab measures it: it presses the tool on the known
wall and slides it slowly along the task's path, then reads the friction from what it recorded, the drive forces it
commanded, the encoders, the gauges and the tool's force sensor. This module is that reading
(docs/decisions/020-wall-friction-probe.md); :func:`studies.contact.probe_wall` runs the pass on the plant.

Statics. In the controller's model (:class:`control.models.ControllerModel`, independent coordinates
``q_i = (s1, s2, q_e)``) the reduced equations of motion with a force ``F`` on the tool's tip are

    M̄ q̈_i = f̄ + B̄ u + J_tipᵀ F,        J_tip = ∂tip/∂q_i = J + l (∂d/∂β) ∂β/∂q_i,

with ``J`` the end-effector E's workspace Jacobian (eq. 8a), ``l`` the tool's loaded length, ``d = (sin β, cos β)``
the tool axis and ``∂β/∂q_i = −(J_c[α1] + [0, 0, r])`` (eq. 12; ``r`` the mode's tip slope; the lever of
:func:`control.laws.tool_lever_force_floats`). At constant sliding speed the carriages do not accelerate and the
drives' rows (the first two: the elastic force acts on ``q_e``'s row only, gravity is out of plane) give

    J_tip[:, :2]ᵀ F = −(f̄[:2] + B̄[:2] u),

two equations for the two components of ``F`` at every sample: ``F_n = F · n`` (the wall's outward normal) and the
friction ``F_t = −F · t̂`` against the planned motion ``t̂``. The carriages' viscous friction is in ``f̄`` (the data
sheet's value); the link's stiffness, which the one-mode model gets wrong by a factor of about two in the static
bending (decision 018), does not enter. ``μ̂ = mean(F_t) / mean(F_n)`` over the constant-speed part of the slide (a
ratio of means: both components carry the same drive-force noise, so the mean of ratios and a least-squares slope
would be biased by their covariance); its standard deviation from ten consecutive batches.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from control.estimation import modal_coordinate
from control.force_laws import tool_angle_beta, tool_length
from control.models import ControllerModel, long_link_mode
from fem_data.errors import LambdaExuError
from fem_data.parameters import RobotParameters

__all__ = ["FrictionIdentification", "FrictionIdentificationError", "FrictionProbe", "tip_jacobian", "tip_force",
           "balance_forces",
           "identify_wall_friction", "MIN_SAMPLES", "BATCHES", "MAX_STD", "MAX_RESIDUAL"]

#: the probe's PD on the encoders, N/m and N s/m (the calibration experiment's stiffness; less damping than its
#: 300 N s/m, whose encoder-velocity noise, 1 mm/s rms, would be 0.3 N per sample in the drive forces)
PROBE_KP, PROBE_KD = 4000.0, 100.0
#: fewest constant-speed samples the identification accepts
MIN_SAMPLES = 500
#: consecutive batches whose spread gives the standard deviation
BATCHES = 10
#: largest standard deviation of ``μ̂`` accepted (a larger one is refused: too little data for its noise)
MAX_STD = 0.05
#: largest relative difference of the identified force's axial share from the force sensor's reading accepted
MAX_RESIDUAL = 0.05


class FrictionIdentificationError(LambdaExuError):
    """A probe pass whose data do not support the friction's identification (the cause in the message)."""


@dataclass(frozen=True)
class FrictionIdentification:
    """The identified Coulomb coefficient of the wall and what it rests on.

    Attributes
    ----------
    mu : float
        ``μ̂ = mean(F_t) / mean(F_n)`` over the constant-speed samples (-); may be slightly negative on a
        frictionless wall (noise, model error).
    std : float
        Its standard deviation from :data:`BATCHES` consecutive batches (-).
    samples : int
        Constant-speed samples used.
    normal_force : float
        Mean identified normal force in N.
    tool_force : float
        Mean tool force sensor reading over the same samples in N.
    residual : float
        ``|mean(−F · d) − mean(f)| / mean(f)``: the identified force's axial component against the independent
        force sensor, which reads the tool spring's compression (docs/decisions/112-tool-axial-balance.md); on the
        former tool (``axial_friction`` False) ``|mean(F_n cos a) − mean(f)| / mean(f)``, ``cos a = −n · d``, the
        normal force's share alone (there the friction reached the link past the spring).
    """

    mu: float
    std: float
    samples: int
    normal_force: float
    tool_force: float
    residual: float

    def lower_bound(self, sigmas: float = 2.0) -> float:
        """``max(0, μ̂ − sigmas · std)``: the value the known surface's compensation uses (an overestimated μ̂
        costs more than an underestimated one: decision 020)."""
        return max(0.0, self.mu - sigmas * self.std)

    def to_dict(self) -> dict[str, float]:
        return {"wall_friction_identified": self.mu, "wall_friction_identified_std": self.std,
                "wall_friction_samples": self.samples, "wall_friction_residual": self.residual}


class FrictionProbe:
    """The probe pass's controller: a PD of the carriages on a planned carriage path (encoders only).

    The path is the known-surface task's, its carriages at the quasi-static deflection
    (:func:`control.trajectory.contact_drive_forces` with ``poses``), so the tool presses on the wall by the planned
    depth and slides along it; no force feedback, no gauges, no friction assumed: the drive forces carry only the
    encoders' noise through the PD (``kp`` × 10 µm, ``kd`` × 1 mm/s with the realistic sensors), which the
    flexible impedance controller multiplies by feeding back the gauges (decision 020).

    Parameters
    ----------
    t : ndarray, shape (k,)
        The path's equally spaced times, s.
    s_ref : ndarray, shape (k, 2)
        Carriage positions along it, m.
    sample_time : float
        s.
    kp, kd : float
        PD gains per carriage, N/m and N s/m.
    """

    def __init__(self, t, s_ref, sample_time: float, kp: float = PROBE_KP, kd: float = PROBE_KD):
        self.t = np.asarray(t, dtype=float)
        self.s_ref = np.asarray(s_ref, dtype=float)
        self.s_dot_ref = np.gradient(self.s_ref, self.t, axis=0)
        self.sample_time = float(sample_time)
        self.kp, self.kd = float(kp), float(kd)

    def __call__(self, reading) -> np.ndarray:
        t = float(reading.t)
        ref = np.array([np.interp(t, self.t, self.s_ref[:, j]) for j in range(2)])
        rate = np.array([np.interp(t, self.t, self.s_dot_ref[:, j]) for j in range(2)])
        return self.kp * (ref - np.asarray(reading.s)) + self.kd * (rate - np.asarray(reading.s_dot))


def tip_jacobian(model: ControllerModel, terms, lever: float, r: float) -> np.ndarray:
    """``J_tip = ∂tip/∂q_i`` (2 × n_i) of the tool's tip ``E + l d(β)``, from the model's terms at one state.

    Parameters
    ----------
    model : ControllerModel
        The flexible model (output E: weight 1).
    terms : ModelTerms
        ``model.evaluate(q_i, q̇_i)``.
    lever : float
        The tool's loaded length ``l`` in m.
    r : float
        The mode's tip slope in rad/m.
    """
    beta = tool_angle_beta(terms.q[model.n_i], terms.q[2], r)
    d_beta = np.array([math.cos(beta), -math.sin(beta)])  # ∂d/∂β
    grad = -(np.asarray(terms.J_c)[model.n_i].copy())
    grad[2] -= r
    return np.asarray(terms.J) + lever * np.outer(d_beta, grad)


def tip_force(model: ControllerModel, terms, u, lever: float, r: float) -> np.ndarray:
    """The tip force ``F`` (N, shape (2,)) that balances the drive forces ``u`` in the drives' rows at rest:
    ``J_tip[:, :2]ᵀ F = −(f̄[:2] + B̄[:2] u)``."""
    J = tip_jacobian(model, terms, lever, r)
    rhs = -(np.asarray(terms.f_bar)[:2] + np.asarray(terms.B_bar)[:2] @ np.asarray(u, dtype=float))
    return np.linalg.solve(J[:, :2].T, rhs)


def identify_wall_friction(recording: Mapping[str, np.ndarray], robot: RobotParameters, normal, tangent,
                           window: tuple[float, float], force_limit: float | None = None,
                           axial_friction: bool = True) -> FrictionIdentification:
    """The wall's Coulomb coefficient from a probe pass's recording (sensor readings and commanded forces only).

    Parameters
    ----------
    recording : mapping
        Per-sample arrays ``t`` (s), ``sensor_s``, ``sensor_s_dot`` (m, m/s; (n, 2)), ``sensor_strain`` ((n, n_g)),
        ``sensor_force`` (N) and ``u_command`` (N, (n, 2)): what the lab recorded.
    robot : RobotParameters
        The robot the controller believes (its flexible model and gauges' data sheet).
    normal, tangent : array_like, shape (2,)
        The known wall's outward unit normal and the planned sliding direction along it.
    window : (float, float)
        The constant-speed part of the planned slide in s (the plan's, not a measurement).
    force_limit : float, optional
        The drives' force limit in N: a sample at it is refused (the balance needs the force the drive gave).
    axial_friction : bool
        What the tool's force sensor reads, for the residual: the identified force's whole axial component
        ``−F · d`` (True, as ``PlantOptions.tool_axial_friction``'s default: the tool spring carries the friction's
        axial share, as the massless tip's balance says) or the normal force's share ``F_n cos a`` alone (False: the
        former tool, :class:`lambda_exu.contact.ContactLaw`). A property of the tool's construction, which the lab
        knows; it does not enter ``μ̂``.

    Raises
    ------
    FrictionIdentificationError
        Too few samples in the window (< :data:`MIN_SAMPLES`), the tool out of contact or a drive at its limit in
        it, a standard deviation over :data:`MAX_STD`, or a residual over :data:`MAX_RESIDUAL` (the balance does
        not explain what the force sensor reads: the wall is not where it was given, or the pass is not
        quasi-static).
    """
    t = np.asarray(recording["t"], dtype=float)
    sel = np.nonzero((t >= window[0]) & (t <= window[1]))[0]
    if sel.size < MIN_SAMPLES:
        raise FrictionIdentificationError(
            f"friction probe: {sel.size} samples at constant speed in {window[0]:.3f}-{window[1]:.3f} s, fewer "
            f"than {MIN_SAMPLES} (a longer or slower slide)")
    f = np.asarray(recording["sensor_force"], dtype=float)[sel]
    if np.any(f <= 0.0):
        k = int(sel[np.argmax(f <= 0.0)])
        raise FrictionIdentificationError(f"friction probe: the tool lost the wall at t = {t[k]:.3f} s (force "
                                          "sensor 0 N) during the slide")
    u = np.asarray(recording["u_command"], dtype=float)[sel]
    if force_limit is not None and np.any(np.abs(u) >= force_limit):
        k = int(sel[np.argmax(np.any(np.abs(u) >= force_limit, axis=1))])
        raise FrictionIdentificationError(f"friction probe: a drive at its limit {force_limit:g} N at t = "
                                          f"{t[k]:.3f} s (the balance needs the force the drive gave)")
    Fn, Ft, cos_a, axial = balance_forces(recording, robot, normal, tangent, sel)
    mean_n = float(Fn.mean())
    if not mean_n > 0.0:
        raise FrictionIdentificationError(f"friction probe: the identified normal force {mean_n:.3g} N is not "
                                          "positive (the wall is not where the probe was told)")
    mu = float(Ft.mean()) / mean_n
    size = sel.size // BATCHES
    batches = [Ft[b * size:(b + 1) * size].mean() / Fn[b * size:(b + 1) * size].mean() for b in range(BATCHES)]
    std = float(np.std(batches, ddof=1) / math.sqrt(BATCHES))
    read = axial if axial_friction else Fn * cos_a  # what the force sensor should read
    residual = abs(float(read.mean()) - float(f.mean())) / float(f.mean())
    if not std <= MAX_STD:
        raise FrictionIdentificationError(f"friction probe: mu = {mu:.3f} +- {std:.3f}, the standard deviation "
                                          f"over {MAX_STD:g} (too little data for the drives' noise: a longer "
                                          "slide)")
    if not residual <= MAX_RESIDUAL:
        raise FrictionIdentificationError(f"friction probe: the identified force's axial share differs from "
                                          f"the force sensor's reading by {residual * 100:.1f} % (limit "
                                          f"{MAX_RESIDUAL * 100:g} %: the wall is not where it was given, or the "
                                          "pass is not quasi-static)")
    return FrictionIdentification(mu, std, int(sel.size), mean_n, float(f.mean()), residual)


def balance_forces(recording: Mapping[str, np.ndarray], robot: RobotParameters, normal, tangent,
                   sel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per sample of ``sel`` (indices into the recording): the balancing tip force's normal component ``F_n`` and its
    friction ``F_t`` against ``tangent`` (N), ``cos a = −n · d`` of the tool axis and the force's axial component
    ``−F · d`` (N); see the module docstring."""
    from control.models import flexible_model

    model = flexible_model(robot)
    mode = long_link_mode(robot)
    k_tool, l0 = robot.tool.stiffness, robot.tool.free_length
    n = np.asarray(normal, dtype=float)
    tt = np.asarray(tangent, dtype=float)
    f = np.asarray(recording["sensor_force"], dtype=float)[sel]
    u = np.asarray(recording["u_command"], dtype=float)[sel]
    s = np.asarray(recording["sensor_s"], dtype=float)[sel]
    sd = np.asarray(recording["sensor_s_dot"], dtype=float)[sel]
    eps = np.asarray(recording["sensor_strain"], dtype=float)[sel]
    Fn, Ft, cos_a, axial = np.empty(sel.size), np.empty(sel.size), np.empty(sel.size), np.empty(sel.size)
    for j in range(sel.size):
        q_e = modal_coordinate(eps[j], mode.gauge_strain)
        terms = model.evaluate(np.array([s[j, 0], s[j, 1], q_e]), np.array([sd[j, 0], sd[j, 1], 0.0]))
        lever = tool_length(f[j], k_tool, l0)
        F = tip_force(model, terms, u[j], lever, mode.tip_slope)
        beta = tool_angle_beta(terms.q[model.n_i], q_e, mode.tip_slope)
        Fn[j], Ft[j] = F @ n, -(F @ tt)
        d0, d1 = math.sin(beta), math.cos(beta)
        cos_a[j] = -(n[0] * d0 + n[1] * d1)
        axial[j] = -(F[0] * d0 + F[1] * d1)
    return Fn, Ft, cos_a, axial
