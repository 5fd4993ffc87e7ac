"""Calibration of the controller's model from sensor data: an identification experiment and its fit.

Two sides, kept apart:

* **the experiment** (:func:`run_experiment`, the lab's side): the plant is held at its nominal pose by a
  joint-space PD on the encoders while a multisine force (random phases, flat spectrum over
  ``[f_min, f_max]``) is added to each carriage's drive for ``excitation_s``, then the PD alone holds it for
  ``decay_s`` (the links ring out). :class:`IdentificationExperiment` is a plain
  :class:`lambda_exu.sensors.Controller`: it sees only :class:`~lambda_exu.sensors.SensorReading` values and
  records them with the forces it commanded. What leaves the experiment is a :class:`Recording` (time, encoders,
  gauges, commanded forces) and nothing else.
* **the identification** (:func:`identify`, the controller's side): given only a :class:`Recording` and the
  nominal robot (the data sheet), an output-error least-squares fit of the robot's uncertain parameters
  ``θ = (E, t, m_E, β)``: the strips' Young's modulus and thickness (both links, scaled by the same factors:
  one strip stock), the end-effector mass and the long link's stiffness-proportional damping. For a
  candidate ``θ`` the robot's model (the nominal robot with ``θ``; the same FFRF model the toolkit builds
  for any robot) is driven by the recorded commanded forces, and its noise-free encoders and gauges are
  compared with the recorded ones (each channel group scaled by its signal's rms).
  ``scipy.optimize.least_squares`` on the logarithms of the factors; standard deviations from the residual
  and the Jacobian (``σ² (JᵀJ)⁻¹``, white residual assumed, so they are lower bounds for coloured noise).

Why these four: the link's bending stiffness ``EI = E h t³/12`` sets the elastic mode's frequency together
with the masses; the thickness also sets the gauge sensitivity (strain per unit deflection ``(t/2) φ''``)
and the strips' mass; the end-effector mass sets the mode's frequency and its inertial load; ``β`` its decay.
What is not identified is taken as the data sheet says (carriage masses and friction, lengths, bracket,
density, the gauges' positions): docs/decisions/401-calibration.md.

The fit is refused (:class:`CalibrationError`) when the data cannot support it: too little excitation (gauge
signal within the noise, or a relative standard deviation of ``EI`` or ``m_E`` above ``max_relative_std``),
a commanded force beyond the drive limit (the plant saturated: the commanded forces are not what acted), a
parameter at its bound, or a fit residual above ``max_residual``. A simulation that fails is a
:class:`CalibrationError` too (the experiment diverged).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_data.errors import LambdaExuError, ParameterError
from fem_data.parameters import RobotParameters, robot_to_dict
from lambda_exu.sensors import SensorReading

__all__ = ["CalibrationError", "ExperimentOptions", "IdentificationExperiment", "Recording", "Calibration",
           "PARAMETERS", "model_robot", "run_experiment", "identify", "calibrate", "model_overrides",
           "write_model_toml", "CachedCalibration", "calibrate_cached", "calibration_key"]


class CalibrationError(LambdaExuError):
    """The calibration is refused: the data do not support a fit (the message names the cause)."""


#: the identified parameters: name, where it sits in the robot tree, unit
PARAMETERS = (
    ("E", "long_link.material.E (and short_link)", "Pa"),
    ("thickness", "long_link.section.thickness (and short_link)", "m"),
    ("end_effector_mass", "end_effector.mass", "kg"),
    ("damping_beta", "long_link.damping_beta", "s"),
)
#: bounds of the factors on the nominal values (log-space fit); a result at a bound is refused
_BOUNDS = ((0.5, 2.0), (0.7, 1.4), (0.25, 4.0), (0.05, 20.0))


@dataclass(frozen=True)
class ExperimentOptions:
    """The identification experiment and the fit's acceptance limits.

    Attributes
    ----------
    amplitude : float
        Peak of each carriage's multisine excitation force in N (>= 0; 0 excites nothing and is refused).
    f_min, f_max : float
        Band of the multisine in Hz (its lines are the multiples of ``1/excitation_s`` in the band, at least one
        period).
    excitation_s, decay_s : float
        Duration of the excitation and of the free decay after it (PD hold only), s.
    kp, kd : float
        Gains of the PD hold per carriage, N/m and N s/m.
    seed : int
        Seed of the multisine's phases.
    max_relative_std : float
        Largest accepted relative standard deviation of ``EI`` and ``m_E``.
    max_residual : float
        Largest accepted rms of the fit residual relative to the gauge signal's rms.
    """

    amplitude: float = 60.0
    f_min: float = 0.5
    f_max: float = 20.0
    excitation_s: float = 2.0
    decay_s: float = 1.5
    kp: float = 4000.0
    kd: float = 300.0
    seed: int = 0
    max_relative_std: float = 0.01
    max_residual: float = 0.05

    def __post_init__(self) -> None:
        def check(name: str, ok: bool, limit: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok:
                raise ParameterError(name, value, limit)

        check("amplitude", self.amplitude >= 0, "a finite number >= 0 N")
        check("f_min", self.f_min > 0, "a finite number > 0 Hz")
        check("f_max", self.f_max > self.f_min and self.f_max <= 200, "a finite number in (f_min, 200] Hz")
        check("excitation_s", 0 < self.excitation_s <= 60, "a finite number in (0, 60] s")
        check("decay_s", 0 <= self.decay_s <= 60, "a finite number in [0, 60] s")
        check("kp", self.kp > 0, "a finite number > 0 N/m")
        check("kd", self.kd >= 0, "a finite number >= 0 N s/m")
        check("max_relative_std", self.max_relative_std > 0, "a finite number > 0")
        check("max_residual", self.max_residual > 0, "a finite number > 0")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")

    @property
    def t_end(self) -> float:
        return self.excitation_s + self.decay_s


def multisine(options: ExperimentOptions, sample_time: float) -> np.ndarray:
    """The excitation forces at the samples ``k T``, shape (n, 2), N: one multisine per carriage (independent
    random phases, Schroeder-like flat amplitude), scaled to the peak ``amplitude``, zero after
    ``excitation_s``."""
    n = int(round(options.t_end / sample_time)) + 1
    t = np.arange(n) * sample_time
    T = options.excitation_s
    k = np.arange(max(1, math.ceil(options.f_min * T - 1e-9)), math.floor(options.f_max * T + 1e-9) + 1)
    rng = np.random.default_rng(options.seed)
    out = np.zeros((n, 2))
    on = t < T - 1e-12
    for j in range(2):
        phases = rng.uniform(0.0, 2 * math.pi, k.size)
        sig = np.sin(2 * math.pi * np.outer(t[on], k / T) + phases).sum(axis=1)
        peak = np.max(np.abs(sig)) if sig.size else 0.0
        out[on, j] = options.amplitude * sig / peak if peak > 0 else 0.0
    return out


class IdentificationExperiment:
    """The experiment's controller: a PD hold of the carriages at ``s_ref`` plus the multisine; records what it
    read and what it commanded (sensor readings only).

    Parameters
    ----------
    s_ref : (float, float)
        Carriage positions held, m.
    options : ExperimentOptions
    sample_time : float
        s.
    """

    def __init__(self, s_ref, options: ExperimentOptions, sample_time: float):
        self.s_ref = np.asarray(s_ref, dtype=float).reshape(2)
        self.options = options
        self.sample_time = float(sample_time)
        self.excitation = multisine(options, sample_time)
        self.t: list[float] = []
        self.s: list[np.ndarray] = []
        self.s_dot: list[np.ndarray] = []
        self.strain: list[np.ndarray] = []
        self.u: list[np.ndarray] = []

    def __call__(self, reading: SensorReading) -> np.ndarray:
        k = int(round(reading.t / self.sample_time))
        u = self.options.kp * (self.s_ref - reading.s) - self.options.kd * reading.s_dot
        if k < len(self.excitation):
            u = u + self.excitation[k]
        self.t.append(float(reading.t))
        self.s.append(np.array(reading.s, dtype=float))
        self.s_dot.append(np.array(reading.s_dot, dtype=float))
        self.strain.append(np.array(reading.strain, dtype=float))
        self.u.append(np.array(u, dtype=float))
        return u

    def recording(self) -> Recording:
        """What was read and commanded, as a :class:`Recording`."""
        return Recording(t=np.array(self.t), s=np.array(self.s), s_dot=np.array(self.s_dot),
                         strain=np.array(self.strain), u=np.array(self.u), sample_time=self.sample_time)


@dataclass(frozen=True, eq=False)
class Recording:
    """An identification experiment as the controller side sees it.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    s, s_dot : ndarray, shape (n, 2)
        Encoder readings, m and m/s.
    strain : ndarray, shape (n, n_g)
        Gauge readings (-).
    u : ndarray, shape (n, 2)
        Commanded drive forces, N (held from each sample to the next).
    sample_time : float
        s.
    """

    t: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    strain: np.ndarray
    u: np.ndarray
    sample_time: float

    def __post_init__(self) -> None:
        n = np.asarray(self.t).shape[0]
        for name, cols in (("s", 2), ("s_dot", 2), ("u", 2)):
            if np.shape(getattr(self, name)) != (n, cols):
                raise ParameterError(f"recording.{name}", np.shape(getattr(self, name)), f"shape ({n}, {cols})")
        if np.ndim(self.strain) != 2 or np.shape(self.strain)[0] != n:
            raise ParameterError("recording.strain", np.shape(self.strain), f"shape ({n}, n_gauges)")
        if n < 10:
            raise ParameterError("recording.t", n, "at least 10 samples")

    def save(self, path) -> None:
        """The recording as ``.npz``."""
        np.savez(path, t=self.t, s=self.s, s_dot=self.s_dot, strain=self.strain, u=self.u,
                 sample_time=self.sample_time)


def run_experiment(plant_robot: RobotParameters, options: ExperimentOptions | None = None,
                   plant=None) -> Recording:
    """Run the identification experiment on the plant of ``plant_robot`` (the lab's side).

    Parameters
    ----------
    plant_robot : RobotParameters
        The plant (the real robot in this toolkit: its sensors' noise included).
    options : ExperimentOptions, optional
    plant : LambdaPlant, optional
        An already built plant of ``plant_robot`` (default: built here, at its nominal pose).

    Returns
    -------
    Recording
        The readings and the commanded forces, nothing else.

    Raises
    ------
    CalibrationError
        If the plant's simulation fails (the experiment diverged).
    """
    from lambda_exu.plant import LambdaPlant, SimulationError

    options = options or ExperimentOptions()
    plant = plant or LambdaPlant(plant_robot)
    ctrl = IdentificationExperiment(plant_robot.s_nominal, options, plant_robot.sample_time)
    try:
        plant.simulate(ctrl, options.t_end, raise_on_failure=True)
    except SimulationError as err:
        raise CalibrationError(f"the identification experiment failed: {err}") from None
    return ctrl.recording()


class _Replay:
    """Drives a model with recorded forces (by sample index) and records its noise-free readings."""

    def __init__(self, u: np.ndarray, sample_time: float):
        self.u = u
        self.sample_time = sample_time
        self.s: list = []
        self.strain: list = []

    def __call__(self, reading: SensorReading) -> np.ndarray:
        k = int(round(reading.t / self.sample_time))
        if k < len(self.u):
            self.s.append(np.array(reading.s, dtype=float))
            self.strain.append(np.array(reading.strain, dtype=float))
            return self.u[k]
        return np.zeros(2)


def model_robot(nominal: RobotParameters, factors) -> RobotParameters:
    """The nominal robot with the factors ``(E, t, m_E, β)`` applied (E and t on both links, β on the long
    link)."""
    fE, ft, fm, fb = (float(v) for v in factors)
    ll, sl = nominal.long_link, nominal.short_link
    return nominal.replace(
        long_link={"material": {"E": ll.material.E * fE}, "section": {"thickness": ll.section.thickness * ft},
                   "damping_beta": ll.damping_beta * fb},
        short_link={"material": {"E": sl.material.E * fE}, "section": {"thickness": sl.section.thickness * ft}},
        end_effector={"mass": nominal.end_effector.mass * fm},
    )


def _quiet(robot: RobotParameters) -> RobotParameters:
    return robot.replace(sensors={"encoder_noise": 0.0, "encoder_velocity_noise": 0.0, "encoder_resolution": 0.0,
                                  "strain_noise": 0.0, "force_noise": 0.0})


def _simulate_model(robot: RobotParameters, rec: Recording, s0) -> tuple[np.ndarray, np.ndarray]:
    from lambda_exu.plant import LambdaPlant, PlantOptions, SimulationError

    plant = LambdaPlant(_quiet(robot), s0=tuple(s0), options=PlantOptions(newton_relative_tolerance=1e-8))
    replay = _Replay(rec.u, rec.sample_time)
    try:
        plant.simulate(replay, float(rec.t[-1]) + rec.sample_time, raise_on_failure=True)
    except SimulationError as err:
        raise CalibrationError(f"the model's simulation failed at these parameters: {err}") from None
    n = len(rec.t)
    s, strain = np.array(replay.s), np.array(replay.strain)
    if s.shape[0] < n:
        raise CalibrationError(f"the model's simulation gave {s.shape[0]} of {n} samples")
    return s[:n], strain[:n]


@dataclass
class Calibration:
    """What :func:`identify` found.

    Attributes
    ----------
    robot : RobotParameters
        The nominal robot with the identified values: the controller's model.
    values, std : dict
        Identified values and their standard deviations (SI): ``E``, ``thickness``, ``end_effector_mass``,
        ``damping_beta`` and the derived ``EI`` (long link, N m²), ``gauge_sensitivity`` (strain per m of the
        flexible model's q_e, mean over the gauges), ``first_mode_hz`` and ``first_mode_damping`` (the flexible
        model's mode, ζ = β ω / 2).
    nominal : dict
        The same quantities of the nominal robot.
    residual : dict
        Fit residual rms over signal rms: ``gauges``, ``encoders`` (relative to the encoders' excursion),
        ``total`` (weighted residual rms).
    correlation : ndarray, shape (4, 4)
        Correlation of the four fitted parameters (logarithms).
    evaluations : int
        Model simulations of the fit.
    """

    robot: RobotParameters
    values: dict[str, float]
    std: dict[str, float]
    nominal: dict[str, float]
    residual: dict[str, float]
    correlation: np.ndarray
    evaluations: int
    factors: np.ndarray = field(default_factory=lambda: np.ones(4))

    def overrides(self, nominal: RobotParameters | None = None) -> dict[str, Any]:
        """The model as overrides of the default robot (:func:`model_overrides`)."""
        return model_overrides(self.robot)

    def to_dict(self) -> dict[str, Any]:
        return {"values": self.values, "std": self.std, "nominal": self.nominal, "residual": self.residual,
                "correlation": self.correlation.tolist(), "evaluations": self.evaluations,
                "factors": self.factors.tolist(), "model": model_overrides(self.robot)}


def derived_values(robot: RobotParameters) -> dict[str, float]:
    """``E``, ``thickness``, ``end_effector_mass``, ``damping_beta``, ``EI``, ``gauge_sensitivity``,
    ``first_mode_hz``, ``first_mode_damping`` of a robot (its flexible controller model's mode)."""
    from control.models import long_link_mode

    ll = robot.long_link
    mode = long_link_mode(robot)
    w = 2 * math.pi * mode.frequency_hz
    return {"E": ll.material.E, "thickness": ll.section.thickness, "end_effector_mass": robot.end_effector.mass,
            "damping_beta": ll.damping_beta, "EI": ll.material.E * ll.section.I_bending,
            "gauge_sensitivity": float(np.mean(np.abs(mode.gauge_strain))), "first_mode_hz": mode.frequency_hz,
            "first_mode_damping": 0.5 * ll.damping_beta * w}


def identify(recording: Recording, nominal: RobotParameters, options: ExperimentOptions | None = None,
             max_evaluations: int = 80, check: bool = True) -> Calibration:
    """Identify ``E``, ``t``, ``m_E`` and ``β`` from a recording, starting from the nominal robot.

    Only the recording (readings and commanded forces) and the nominal robot are used: the model simulated for
    each candidate is built from the nominal robot's data, never from the plant that produced the recording.

    Raises
    ------
    CalibrationError
        For a poor fit (see the module docstring), naming the cause.
    """
    from scipy.optimize import least_squares

    options = options or ExperimentOptions()
    rec = recording
    limit = min(nominal.slider1.force_limit, nominal.slider2.force_limit)
    peak = float(np.max(np.abs(rec.u)))
    if peak >= limit:
        raise CalibrationError(f"drive limit hit: a commanded force of {peak:.1f} N reaches the drives' "
                               f"{limit:g} N (the plant saturated; lower the excitation amplitude)")
    noise = nominal.sensors.strain_noise
    strain_rms = float(np.sqrt(np.mean(rec.strain**2)))
    if not strain_rms > 5.0 * max(noise, 1e-9):
        raise CalibrationError(f"too little excitation: the gauges' rms {strain_rms:.3g} is within the noise "
                               f"({noise:.3g}); raise the excitation amplitude")
    s0 = rec.s[0]
    ds = rec.s - s0
    s_scale = max(float(np.sqrt(np.mean(ds**2))), 1e-6)
    e_scale = strain_rms
    n_s, n_e = ds.size, rec.strain.size
    # the gauges carry the elastic information; the encoders weighted by their share of samples
    w_s = math.sqrt(n_e / n_s) * 0.3

    evaluations = 0
    cache: dict[bytes, np.ndarray] = {}

    def residual(x: np.ndarray) -> np.ndarray:
        nonlocal evaluations
        key = np.round(x, 12).tobytes()
        if key in cache:
            return cache[key]
        evaluations += 1
        s_m, e_m = _simulate_model(model_robot(nominal, np.exp(x)), rec, s0)
        r = np.concatenate([((e_m - rec.strain) / e_scale).ravel(), w_s * ((s_m - rec.s) / s_scale).ravel()])
        if not np.all(np.isfinite(r)):
            raise CalibrationError("the model's simulation diverged at these parameters")
        cache[key] = r
        return r

    lo = np.log([b[0] for b in _BOUNDS])
    hi = np.log([b[1] for b in _BOUNDS])
    fit = least_squares(residual, np.zeros(4), bounds=(lo, hi), method="trf", diff_step=3e-3, x_scale=1.0,
                        xtol=1e-4, ftol=1e-6, gtol=1e-8, max_nfev=max_evaluations)
    x = fit.x
    r = fit.fun
    J = fit.jac
    dof = max(r.size - x.size, 1)
    sigma2 = float(r @ r) / dof
    JtJ = J.T @ J
    try:
        cov = sigma2 * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        raise CalibrationError("too little excitation: the parameters are not identifiable (singular "
                               "Jacobian)") from None
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    corr = cov / np.outer(sd, sd) if np.all(sd > 0) else np.full((4, 4), math.nan)
    robot = model_robot(nominal, np.exp(x))
    values = derived_values(robot)
    std_log = {"E": sd[0], "thickness": sd[1], "end_effector_mass": sd[2], "damping_beta": sd[3]}
    # derived: ln EI = ln E + 3 ln t; the mode's frequency and damping by the delta method on the fit's params
    g_EI = np.array([1.0, 3.0, 0.0, 0.0])
    std_log["EI"] = math.sqrt(max(float(g_EI @ cov @ g_EI), 0.0))
    std_log["gauge_sensitivity"] = sd[1]
    freq_grad = np.zeros(4)
    for i in range(3):
        step = np.zeros(4)
        step[i] = 1e-3
        f_plus = derived_values(model_robot(nominal, np.exp(x + step)))["first_mode_hz"]
        freq_grad[i] = (math.log(f_plus) - math.log(values["first_mode_hz"])) / 1e-3
    std_log["first_mode_hz"] = math.sqrt(max(float(freq_grad @ cov @ freq_grad), 0.0))
    g_z = freq_grad + np.array([0.0, 0.0, 0.0, 1.0])
    std_log["first_mode_damping"] = math.sqrt(max(float(g_z @ cov @ g_z), 0.0))
    std = {k: float(values[k] * std_log[k]) for k in values}
    n_gauge = rec.strain.size
    res_e = float(np.sqrt(np.mean(r[:n_gauge] ** 2)))
    res_s = float(np.sqrt(np.mean((r[n_gauge:] / w_s) ** 2)))
    out = Calibration(robot=robot, values=values, std=std, nominal=derived_values(nominal),
                      residual={"gauges": res_e, "encoders": res_s, "total": float(np.sqrt(np.mean(r**2)))},
                      correlation=corr, evaluations=evaluations, factors=np.exp(x))
    # acceptance
    noise_share = noise / e_scale
    excess = math.sqrt(max(res_e**2 - noise_share**2, 0.0))
    out.residual["gauges_beyond_noise"] = excess
    if not check:
        return out
    if not fit.success:
        raise CalibrationError(f"the fit did not converge ({fit.message})")
    for i, (name, _, _) in enumerate(PARAMETERS):
        if x[i] <= lo[i] + 1e-3 or x[i] >= hi[i] - 1e-3:
            raise CalibrationError(f"the fit ran into a bound: {name} factor {math.exp(x[i]):.3g} of the nominal "
                                   f"(allowed {_BOUNDS[i][0]:g} ... {_BOUNDS[i][1]:g}); the model does not fit")
    for name in ("EI", "end_effector_mass"):
        rel = std_log[name]
        if not rel <= options.max_relative_std:
            raise CalibrationError(f"too little excitation: {name} has a relative standard deviation of "
                                   f"{rel * 100:.2g} % (accepted: {options.max_relative_std * 100:g} %)")
    if not excess <= options.max_residual:
        raise CalibrationError(f"poor fit: the gauges' residual is {res_e * 100:.2g} % of their signal, "
                               f"{excess * 100:.2g} % beyond the gauges' noise (accepted: "
                               f"{options.max_residual * 100:g} %)")
    return out


def calibrate(plant_robot: RobotParameters, nominal: RobotParameters,
              options: ExperimentOptions | None = None) -> tuple[Calibration, Recording]:
    """The experiment on the plant (:func:`run_experiment`), then :func:`identify` on its recording alone."""
    rec = run_experiment(plant_robot, options)
    return identify(rec, nominal, options), rec


@dataclass(frozen=True)
class CachedCalibration:
    """What a calibration leaves for a study (:func:`calibrate_cached`).

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"refused"`` (a :class:`CalibrationError`: then ``error`` says why and ``model`` is empty).
    model : dict
        The identified controller model as overrides of the default robot (:func:`model_overrides`).
    values, std : dict
        As :attr:`Calibration.values` / :attr:`Calibration.std`.
    residual : dict
        As :attr:`Calibration.residual`.
    error : str
        The refusal's message ("" for ``"ok"``).
    hit : bool
        Whether it was read from the cache.
    """

    status: str
    model: dict[str, Any]
    values: dict[str, float]
    std: dict[str, float]
    residual: dict[str, float]
    error: str = ""
    hit: bool = False


def calibration_key(plant_robot: RobotParameters, nominal: RobotParameters, options: ExperimentOptions) -> str:
    """sha256 of everything that decides a calibration's outcome: the plant's robot (sensors and noise seed
    included), the nominal robot, the experiment's options and the source of this module and of the plant."""
    import hashlib
    import json
    from dataclasses import asdict
    from pathlib import Path

    import lambda_exu.plant as plant_module

    code = hashlib.sha256(Path(__file__).read_bytes() + Path(plant_module.__file__).read_bytes()).hexdigest()
    text = json.dumps({"plant": robot_to_dict(plant_robot), "nominal": robot_to_dict(nominal),
                       "options": asdict(options), "code": code}, sort_keys=True, separators=(",", ":"),
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def calibrate_cached(plant_robot: RobotParameters, nominal: RobotParameters,
                     options: ExperimentOptions | None = None) -> CachedCalibration:
    """:func:`calibrate` the plant, or read the outcome of the same calibration from the disk cache.

    The entry's key is :func:`calibration_key`; files are ``calibration-<key>.json`` in the toolkit's cache
    directory (``$LAMBDA_EXU_CACHE``, :mod:`control.model_cache`), written atomically, so that parallel study
    workers calibrating the same plant never read a partial file. A refused calibration is stored too (it is
    as deterministic as an accepted one) and returned with ``status = "refused"``; nothing is raised for it.
    """
    from control.model_cache import cache_dir, load_json, store_json

    options = options or ExperimentOptions()
    key = calibration_key(plant_robot, nominal, options)
    path = cache_dir() / f"calibration-{key}.json"
    required = ("status", "model", "values", "std", "residual", "error")
    entry = load_json(path, key, required)
    if entry is not None:
        return CachedCalibration(**{k: entry[k] for k in required}, hit=True)
    try:
        cal, _ = calibrate(plant_robot, nominal, options)
        entry = {"status": "ok", "model": cal.overrides(), "values": cal.values, "std": cal.std,
                 "residual": cal.residual, "error": ""}
    except CalibrationError as err:
        entry = {"status": "refused", "model": {}, "values": {}, "std": {}, "residual": {}, "error": str(err)}
    store_json(path, key, entry)
    return CachedCalibration(**entry)


def model_overrides(robot: RobotParameters) -> dict[str, Any]:
    """The parameters of ``robot`` that differ from the default robot, as a nested table (TOML-able), without
    ``[sensors]`` (a lab knows its sensors: the plant's data sheet is used)."""
    from fem_data.parameters import default_robot

    def diff(a: Mapping, b: Mapping) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in a.items():
            if isinstance(value, Mapping):
                sub = diff(value, b[key])
                if sub:
                    out[key] = sub
            elif value != b[key]:
                out[key] = value
        return out

    table = diff(robot_to_dict(robot), robot_to_dict(default_robot()))
    table.pop("sensors", None)
    return table


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ParameterError("model value", value, "a TOML scalar or list")


def write_model_toml(path, table: Mapping[str, Any], header: str = "") -> None:
    """Write a nested table of robot parameters as TOML (scalars first, then sub-tables)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def emit(prefix: str, node: Mapping[str, Any]) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, Mapping)}
        tables = {k: v for k, v in node.items() if isinstance(v, Mapping)}
        if prefix and scalars:
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in tables.items():
            emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", table)
    from pathlib import Path

    Path(path).write_text("\n".join(lines).lstrip("\n") + "\n", encoding="utf-8")
