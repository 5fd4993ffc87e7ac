"""The one implementation of the benchmark metrics (SPEC section 5).

Every function works on plain numpy arrays sampled at **equally spaced times** (the plant's output
step); averages are sample means. Positions in m, velocities in m/s, forces in N, times in s.

Definitions
-----------
tracking error
    ``e(t) = ‖x(t) − x_d(t)‖`` in m, the Euclidean distance of the end-effector E from its desired point.
rms, max
    ``sqrt(mean(e²))`` and ``max(e)`` over the samples given (the caller chooses the window).
osc
    Peak residual oscillation amplitude of E in the hold phase ``t ≥ t_hold``: **half the diameter of the
    set of positions** ``{x(t) : t ≥ t_hold}``, i.e. ``½ max_{i,j} ‖x_i − x_j‖``. Equivalently, half the
    largest peak-to-peak value of the projection of x onto any direction. A harmonic oscillation
    ``x_f + A n sin(ωt)`` (any unit vector n) gives ``A``; a constant static offset gives 0 (it shows up in
    rms/max instead); a step of height h inside the hold phase gives h/2.
position NRMSE
    ``rms / path_length`` (-), path_length the length of the desired path in m.
force NRMSE
    ``rms(f − f_d) / rms(f_d)`` over the contact phase (-); for a constant ``f_d`` this is
    ``rms(f − f_d)/f_d``.
force accuracy
    ``1 − force NRMSE``.
velocity accuracy
    ``1 − rms(v − v_d) / rms(v_d)`` over the sliding phase, with ``v`` the speed ‖ẋ‖ (or a given scalar
    speed along the surface) in m/s.
control effort
    Over the controller samples of the run, both drives: ``drive_force_rms_n`` = ``sqrt(mean(u²))``,
    ``drive_force_step_rms_n`` = rms of ``u(k) − u(k−1)`` (the change per sample), ``peak_drive_force_n`` =
    ``max |u|``, with ``u`` the force the drives applied (after saturation) in N (:func:`control_effort`).
tip estimate error
    ``tip_estimate_rms_m``: rms over the controller samples of ``‖Ê(t_k) − E(t_k)‖``, the controller's own
    estimate of the end-effector against the truth, in m (:func:`estimate_error`).
contact events
    After the first sample in contact: the number of losses (contact → apart transitions) and the total time
    apart (:func:`contact_events`).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "control_effort",
    "estimate_error",
    "tracking_error",
    "rms_error",
    "max_error",
    "residual_oscillation",
    "position_nrmse",
    "force_nrmse",
    "force_accuracy",
    "velocity_accuracy",
    "position_metrics",
    "contact_events",
]


def _as_points(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got {x.shape}")
    return x


def _mask(n: int, mask: np.ndarray | None) -> np.ndarray:
    if mask is None:
        return np.ones(n, dtype=bool)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (n,):
        raise ValueError(f"mask must have shape ({n},), got {mask.shape}")
    if not mask.any():
        raise ValueError("mask selects no samples")
    return mask


def tracking_error(x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
    """Euclidean tracking error per sample.

    Parameters
    ----------
    x, x_d : ndarray, shape (n, 2)
        Actual and desired end-effector positions in m.

    Returns
    -------
    ndarray, shape (n,)
        ``‖x − x_d‖`` in m.
    """
    x = _as_points(x, "x")
    x_d = _as_points(x_d, "x_d")
    if x.shape != x_d.shape:
        raise ValueError(f"x {x.shape} and x_d {x_d.shape} differ in shape")
    return np.hypot(x[:, 0] - x_d[:, 0], x[:, 1] - x_d[:, 1])


def rms_error(x: np.ndarray, x_d: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root mean square of ‖x − x_d‖ over the samples selected by ``mask`` (all by default), in m."""
    e = tracking_error(x, x_d)
    return float(np.sqrt(np.mean(e[_mask(len(e), mask)] ** 2)))


def max_error(x: np.ndarray, x_d: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Largest ‖x − x_d‖ over the samples selected by ``mask`` (all by default), in m."""
    e = tracking_error(x, x_d)
    return float(np.max(e[_mask(len(e), mask)]))


def _diameter(points: np.ndarray) -> float:
    """Largest distance between two points of a planar point set, in the points' unit."""
    if len(points) < 2:
        return 0.0
    centered = points - points.mean(axis=0)
    if np.max(np.abs(centered)) == 0.0:
        return 0.0
    try:
        from scipy.spatial import ConvexHull, QhullError

        try:
            hull = points[ConvexHull(points).vertices]
        except QhullError:  # collinear: the diameter is the range along the principal direction
            _, _, vt = np.linalg.svd(centered, full_matrices=False)
            proj = centered @ vt[0]
            return float(proj.max() - proj.min())
    except ImportError:  # pragma: no cover - scipy is a dependency
        hull = points
    diff = hull[:, None, :] - hull[None, :, :]
    return float(np.sqrt(np.max(np.sum(diff * diff, axis=-1))))


def residual_oscillation(t: np.ndarray, x: np.ndarray, t_hold: float) -> float:
    """Peak residual oscillation amplitude ``osc`` of E in the hold phase, in m.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times in s.
    x : ndarray, shape (n, 2)
        End-effector positions in m.
    t_hold : float
        Start of the hold phase in s (the end of the desired motion).

    Returns
    -------
    float
        Half the diameter of ``{x(t) : t ≥ t_hold}`` (see the module docstring), in m.
    """
    t = np.asarray(t, dtype=float)
    x = _as_points(x, "x")
    if t.shape != (len(x),):
        raise ValueError(f"t must have shape ({len(x)},), got {t.shape}")
    sel = t >= t_hold
    if not sel.any():
        raise ValueError(f"no samples in the hold phase t >= {t_hold} s")
    return 0.5 * _diameter(x[sel])


def position_nrmse(x: np.ndarray, x_d: np.ndarray, path_length: float, mask: np.ndarray | None = None) -> float:
    """Normalized rms position error ``rms(‖x − x_d‖) / path_length`` (-).

    Parameters
    ----------
    x, x_d : ndarray, shape (n, 2)
        Actual and desired positions in m.
    path_length : float
        Length of the desired path in m (> 0).
    mask : ndarray of bool, shape (n,), optional
        Samples to include.
    """
    if not path_length > 0:
        raise ValueError(f"path_length must be > 0 m, got {path_length}")
    return rms_error(x, x_d, mask) / float(path_length)


def force_nrmse(f: np.ndarray, f_d: float | np.ndarray, contact: np.ndarray | None = None) -> float:
    """Normalized rms force error ``rms(f − f_d) / rms(f_d)`` over the contact phase (-).

    Parameters
    ----------
    f : ndarray, shape (n,)
        Measured (or true) contact force in N.
    f_d : float or ndarray, shape (n,)
        Desired force in N (non-zero).
    contact : ndarray of bool, shape (n,), optional
        The contact phase (all samples by default).
    """
    f = np.asarray(f, dtype=float).reshape(-1)
    f_d = np.broadcast_to(np.asarray(f_d, dtype=float), f.shape)
    m = _mask(len(f), contact)
    ref = float(np.sqrt(np.mean(f_d[m] ** 2)))
    if ref == 0.0:
        raise ValueError("desired force f_d is zero over the contact phase; NRMSE undefined")
    return float(np.sqrt(np.mean((f[m] - f_d[m]) ** 2))) / ref


def force_accuracy(f: np.ndarray, f_d: float | np.ndarray, contact: np.ndarray | None = None) -> float:
    """Force accuracy ``1 − force_nrmse`` (-), see :func:`force_nrmse`."""
    return 1.0 - force_nrmse(f, f_d, contact)


def velocity_accuracy(v: np.ndarray, v_d: float | np.ndarray, sliding: np.ndarray | None = None) -> float:
    """Velocity accuracy ``1 − rms(v − v_d) / rms(v_d)`` while sliding (-).

    Parameters
    ----------
    v : ndarray, shape (n,) or (n, 2)
        Speed along the surface in m/s, or velocity vectors (then the speed ‖v‖ is used).
    v_d : float or ndarray, shape (n,)
        Desired speed in m/s (non-zero).
    sliding : ndarray of bool, shape (n,), optional
        The sliding phase (all samples by default).
    """
    v = np.asarray(v, dtype=float)
    if v.ndim == 2:
        v = np.hypot(v[:, 0], v[:, 1]) if v.shape[1] == 2 else v.reshape(-1)
    v_d = np.broadcast_to(np.asarray(v_d, dtype=float), v.shape)
    m = _mask(len(v), sliding)
    ref = float(np.sqrt(np.mean(v_d[m] ** 2)))
    if ref == 0.0:
        raise ValueError("desired speed v_d is zero over the sliding phase; accuracy undefined")
    return 1.0 - float(np.sqrt(np.mean((v[m] - v_d[m]) ** 2))) / ref


def position_metrics(t: np.ndarray, x: np.ndarray, x_d: np.ndarray, t_hold: float,
                     path_length: float) -> dict[str, float]:
    """The position-scenario metrics in one dictionary.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times in s.
    x, x_d : ndarray, shape (n, 2)
        Actual and desired end-effector positions in m.
    t_hold : float
        End of the desired motion (start of the hold phase) in s.
    path_length : float
        Length of the desired path in m.

    Returns
    -------
    dict
        ``rms`` (m), ``max`` (m), ``osc`` (m), ``nrmse`` (-), all over the whole record except ``osc``.
    """
    rms = rms_error(x, x_d)
    return {
        "rms": rms,
        "max": max_error(x, x_d),
        "osc": residual_oscillation(t, x, t_hold),
        "nrmse": rms / float(path_length) if path_length > 0 else float("nan"),
    }


def contact_events(t: np.ndarray, in_contact: np.ndarray) -> dict[str, float]:
    """First contact and the contact losses after it.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times in s (equally spaced).
    in_contact : ndarray of bool, shape (n,)
        Whether the tool touches the surface at each sample (ground truth).

    Returns
    -------
    dict
        ``first_contact`` (s; nan if never), ``losses`` (number of contact → apart transitions after the first
        contact) and ``time_apart`` (s, total time apart after the first contact: samples apart times the
        sample spacing; 0 if never in contact).
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    c = np.asarray(in_contact, dtype=bool).reshape(-1)
    if c.shape != t.shape:
        raise ValueError(f"in_contact must have shape {t.shape}, got {c.shape}")
    if not c.any():
        return {"first_contact": float("nan"), "losses": 0, "time_apart": 0.0}
    i0 = int(np.argmax(c))
    after = c[i0:]
    losses = int(np.sum(after[:-1] & ~after[1:]))
    dt = float(np.mean(np.diff(t))) if t.size > 1 else 0.0
    return {"first_contact": float(t[i0]), "losses": losses, "time_apart": float(np.sum(~after)) * dt}


def control_effort(u: np.ndarray) -> dict[str, float]:
    """Control effort of a run from the applied drive forces ``u`` (N, shape (k, 2), one row per controller
    sample): ``drive_force_rms_n``, ``drive_force_step_rms_n``, ``peak_drive_force_n`` (module docstring); NaN
    for an empty record (and the step rms for a single sample)."""
    u = np.asarray(u, dtype=float).reshape(-1, 2)
    if u.shape[0] == 0:
        return {"drive_force_rms_n": np.nan, "drive_force_step_rms_n": np.nan, "peak_drive_force_n": np.nan}
    du = np.diff(u, axis=0)
    return {"drive_force_rms_n": float(np.sqrt(np.mean(u**2))),
            "drive_force_step_rms_n": float(np.sqrt(np.mean(du**2))) if du.size else np.nan,
            "peak_drive_force_n": float(np.max(np.abs(u)))}


def estimate_error(t: np.ndarray, x: np.ndarray, t_est: np.ndarray, x_est: np.ndarray) -> float:
    """rms of ``‖x̂ − x‖`` (m) at the estimate's times ``t_est`` (s), with the truth ``x`` (m, shape (n, 2)) at
    ``t`` taken at the same instants (the nearest recorded sample at or after each); NaN if either is empty."""
    t, t_est = np.asarray(t, dtype=float), np.asarray(t_est, dtype=float)
    x, x_est = _as_points(x, "x"), _as_points(x_est, "x_est")
    if t.size == 0 or t_est.size == 0:
        return float("nan")
    idx = np.clip(np.searchsorted(t, t_est - 1e-9), 0, t.size - 1)
    return float(np.sqrt(np.mean(np.sum((x_est - x[idx]) ** 2, axis=1))))
