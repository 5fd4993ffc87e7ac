"""Studies beyond the paper, each a TOML under ``studies/`` with a report step here.

=================  ===========================================================================
``speed``          line duration 0.3 s .. 3 s: NRMSE and osc vs speed, rigid vs flexible
                   (:func:`speed_report`)
``robustness``     plant vs controller-model mismatch in E, end-effector mass and link
                   thickness (±10 %, ±20 %), measurement noise off and on
                   (:func:`robustness_report`)
``convergence``    the metrics as the plant's mode count grows: 11 DOF (default) vs more
                   (:func:`convergence_report`)
``environment``    wall stiffness, wall tilt and tool stiffness for the contact scenarios
                   (:func:`environment_report`)
``noise``          the realistic sensor noise x0 .. x4, both controllers, both estimators, on
                   line-fast and the unknown surface (:func:`noise_report`)
``fidelity``       the FFRF plant against the geometrically nonlinear one: line speeds and the
                   contact scenarios, both controllers (:func:`fidelity_report`)
=================  ===========================================================================

Every report works from the study directory only (``results.csv`` and, where drawn, the time
series), writes ``figures/<study>.{png,pdf}``, a table ``<study>_table.{csv,md}`` and
``report.json``, and returns what it wrote. Failed runs are shown as failed (a cross on the
figure's lower edge, a row with the error in the table), never dropped silently.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from studies.config import StudyConfig
from studies.report import save_figure, study_results, write_table

__all__ = [
    "Parameter",
    "ROBUSTNESS_PARAMETERS",
    "ENVIRONMENT_PARAMETERS",
    "nominal_value",
    "classify_one_at_a_time",
    "plant_dof",
    "speed_report",
    "robustness_report",
    "convergence_report",
    "refinement_levels",
    "refinement_table",
    "CONVERGENCE_CRITERION",
    "environment_report",
    "noise_table",
    "noise_report",
    "fidelity_table",
    "fidelity_report",
]

_CONTROLLER_COLORS = {"rigid": "tab:red", "flexible": "tab:blue"}
_LINESTYLES = ("-", "--", ":", "-.")
_METRIC_LABELS = {  # column: (axis label, scale)
    "nrmse": ("position NRMSE in %", 100.0),
    "nrmse_line-slow": ("line-slow NRMSE in %", 100.0),
    "nrmse_line-fast": ("line-fast NRMSE in %", 100.0),
    "osc_m_line-fast": ("line-fast osc (hold) in mm", 1e3),
    "osc_m": ("osc (hold) in mm", 1e3),
    "rms_m": ("rms error in mm", 1e3),
    "max_m": ("max error in mm", 1e3),
    "force_nrmse": ("force NRMSE in %", 100.0),
    "force_accuracy": ("force accuracy in %", 100.0),
    "velocity_accuracy": ("velocity accuracy in %", 100.0),
    "position_nrmse": ("position NRMSE in %", 100.0),
    "contact_losses": ("contact losses (count)", 1.0),
    "peak_force_n": ("peak tool force in N", 1.0),
}


@dataclass(frozen=True)
class Parameter:
    """A parameter varied one at a time in a study.

    Attributes
    ----------
    label : str
        Name on the figure (``"E"``).
    path : str
        Dotted path of the configuration (``"robot.long_link.material.E"``); paths varied with it
        (the short link's E) follow it and need not be listed.
    unit : str
        Unit of the value on the figure's x axis when ``relative`` is False.
    scale : float
        Display factor of the value (``1e-3`` for N/m shown as kN/m, ...).
    relative : bool
        Show ``value / nominal − 1`` in % instead of the value.
    log : bool
        Logarithmic x axis.
    """

    label: str
    path: str
    unit: str = ""
    scale: float = 1.0
    relative: bool = False
    log: bool = False


#: what the robustness study varies in the plant (the controller's model stays nominal)
ROBUSTNESS_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("Young's modulus E (both links)", "robot.long_link.material.E", relative=True),
    Parameter("end-effector mass", "robot.end_effector.mass", relative=True),
    Parameter("link thickness (both links)", "robot.long_link.section.thickness", relative=True),
)

#: what the environment study varies (scenario options of the contact scenarios and the tool)
ENVIRONMENT_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("wall stiffness", "scenario.wall_stiffness", "N/m", log=True),
    Parameter("wall tilt", "scenario.tilt_deg", "°"),
    Parameter("tool stiffness k", "scenario.tool_stiffness", "N/m", log=True),
    Parameter("wall friction μ", "scenario.wall_friction", "-"),
    Parameter("wall damping", "scenario.wall_damping", "N s/m", log=True),
)


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def _num(table: pd.DataFrame, column: str) -> pd.Series:
    name = column if column in table.columns else f"metric.{column}"
    if name not in table.columns:
        return pd.Series(np.nan, index=table.index, dtype=float)
    return pd.to_numeric(table[name], errors="coerce")


def nominal_value(study: StudyConfig, path: str, base_index: int = 0) -> Any:
    """The nominal value of ``path`` in a one-at-a-time study.

    The value in the study's base configuration if it sets it (and the study does not vary it);
    else, for a varied path, the value most of the study's runs have (in a one-at-a-time design
    every other parameter's points keep it nominal); else the default robot's value for a
    ``robot.`` path; else None.
    """
    base = study.base[base_index]
    varied = {p for p, _ in study.grid} | {p for group in study.zips for p, _ in group}
    if path not in varied:
        try:
            return base.get_value(path)
        except KeyError:
            pass
    else:
        values = []
        for spec in study.expand():
            try:
                values.append(spec.config.get_value(path))
            except KeyError:
                continue
        if values:
            counts: dict[str, tuple[int, Any]] = {}
            for v in values:
                n, _ = counts.get(repr(v), (0, v))
                counts[repr(v)] = (n + 1, v)
            return max(counts.values(), key=lambda item: item[0])[1]
    if path.startswith("robot."):
        from fem_data.parameters import robot_to_dict

        node: Any = robot_to_dict(base.robot_parameters())
        for key in path.split(".")[1:]:
            if not isinstance(node, Mapping) or key not in node:
                return None
            node = node[key]
        return node
    return None


def _differs(value: Any, nominal: Any) -> bool:
    try:
        v, n = float(value), float(nominal)
    except (TypeError, ValueError):
        return value != nominal
    if math.isnan(v):
        return False
    return abs(v - n) > 1e-9 * max(abs(n), 1e-300)


def classify_one_at_a_time(table: pd.DataFrame, study: StudyConfig,
                           parameters: Sequence[Parameter]) -> pd.DataFrame:
    """Which parameter each run varies from its nominal value, and by how much.

    Parameters
    ----------
    table : pandas.DataFrame
        Results rows (parameter columns by dotted path).
    study : StudyConfig
        Gives the nominal values (:func:`nominal_value`).
    parameters : sequence of Parameter

    Returns
    -------
    pandas.DataFrame
        ``table`` with ``parameter`` (the label, ``"nominal"`` if none differs, ``"several"`` if
        more than one does), ``value`` (of that parameter) and ``deviation`` (``value/nominal − 1``).
    """
    nominal = {p.label: nominal_value(study, p.path) for p in parameters}
    labels, values, deviations = [], [], []
    for _, row in table.iterrows():
        off = [p for p in parameters if p.path in row.index and _differs(row[p.path], nominal[p.label])]
        if not off:
            labels.append("nominal")
            values.append(math.nan)
            deviations.append(0.0)
        elif len(off) > 1:
            labels.append("several")
            values.append(math.nan)
            deviations.append(math.nan)
        else:
            p = off[0]
            v, n = float(row[p.path]), nominal[p.label]
            labels.append(p.label)
            values.append(v)
            deviations.append(v / float(n) - 1.0 if n not in (None, 0) else math.nan)
    return table.assign(parameter=labels, value=values, deviation=deviations)


def plant_dof(table: pd.DataFrame, study: StudyConfig) -> pd.Series:
    """The plant's degrees of freedom per run: 2 (mechanism) + long-link + short-link elastic coordinates."""
    long_default = nominal_value(study, "robot.reduction.long_modes")
    short_default = nominal_value(study, "robot.reduction.short_modes")
    long_ = _num(table, "robot.reduction.long_modes").fillna(long_default)
    short = _num(table, "robot.reduction.short_modes").fillna(short_default)
    return (2 + long_ + short).astype(int)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _mark_failed(ax, x: Sequence[float], color: str, label: str | None) -> None:
    """Failed runs: crosses on the lower edge of the axes at their x."""
    if len(x):
        ax.plot(x, np.zeros(len(x)), "x", color=color, ms=8, mew=2, clip_on=False, label=label,
                transform=ax.get_xaxis_transform())


def _finish(study: StudyConfig, out_dir: Path, fig, table: pd.DataFrame, title: str,
            extra: Mapping[str, Any] | None = None, more_files: Sequence[str] = ()) -> dict[str, Any]:
    files = [str(p) for p in save_figure(fig, out_dir / "figures" / study.name)]
    files += [str(p) for p in write_table(table, out_dir / f"{study.name}_table", title=title)]
    files += list(more_files)
    counts = {"ok": int((table["status"] == "ok").sum()) if "status" in table else 0, "total": len(table)}
    result = {"files": files, "figure": files[0], "counts": counts, **dict(extra or {})}
    (out_dir / "report.json").write_text(json.dumps(result, indent=2, default=str) + "\n", encoding="utf-8")
    result["files"].append(str(out_dir / "report.json"))
    return result


def _empty_result(out_dir: Path, why: str) -> dict[str, Any]:
    result = {"files": [], "figure": None, "counts": {"ok": 0, "total": 0}, "reason": why}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result


# ---------------------------------------------------------------------------------------------
# speed
# ---------------------------------------------------------------------------------------------
def _line_length(table: pd.DataFrame) -> pd.Series:
    from studies.line import LINE_SCENARIOS

    default = table["scenario"].map(lambda s: LINE_SCENARIOS[s].length if s in LINE_SCENARIOS else math.nan)
    return _num(table, "scenario.length").fillna(default)


def _line_duration(table: pd.DataFrame) -> pd.Series:
    from studies.line import LINE_SCENARIOS

    default = table["scenario"].map(lambda s: LINE_SCENARIOS[s].duration if s in LINE_SCENARIOS else math.nan)
    return _num(table, "scenario.duration").fillna(default)


def speed_report(study: StudyConfig, out_dir: str | Path, run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Speed sweep: position NRMSE and osc vs the line's mean speed, rigid vs flexible.

    Writes ``figures/<study>.{png,pdf}`` (two panels, log scales, the paper's 1 % NRMSE and our
    1 mm osc bounds as dashed lines) and ``<study>_table.{csv,md}`` (duration, mean speed,
    controller, status, rms, max, osc, NRMSE, peak drive force, error).
    """
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    duration = _line_duration(table)
    speed = _line_length(table) / duration
    data = pd.DataFrame({"scenario": table["scenario"], "controller": table["controller"],
                         "duration_s": duration, "mean_speed_m_s": speed, "status": table["status"],
                         "rms_mm": _num(table, "rms_m") * 1e3, "max_mm": _num(table, "max_m") * 1e3,
                         "osc_mm": _num(table, "osc_m") * 1e3, "nrmse_pct": _num(table, "nrmse") * 100,
                         "peak_drive_force_n": _num(table, "peak_drive_force_n"),
                         "error": table.get("error", "")}).sort_values(["controller", "duration_s"])
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, column, label, bound, bound_label in (
            (axes[0], "nrmse_pct", "position NRMSE in %", 1.0, "paper: flexible < 1 %"),
            (axes[1], "osc_mm", "residual oscillation osc in mm", 1.0, "ours: flexible osc ≤ 1 mm")):
        for controller, group in data.groupby("controller", sort=False):
            color = _CONTROLLER_COLORS.get(controller, "k")
            ok = group[(group["status"] == "ok") & np.isfinite(group[column])]
            ax.plot(ok["mean_speed_m_s"], ok[column], "o-", color=color, label=controller)
            _mark_failed(ax, list(group.loc[group["status"] != "ok", "mean_speed_m_s"]), color,
                         f"{controller}: failed" if (group["status"] != "ok").any() else None)
        ax.axhline(bound, color="0.4", ls="--", lw=1, label=bound_label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("mean speed L/T of the line in m/s")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("tracking error vs speed")
    axes[1].set_title("oscillation in the 1 s hold vs speed")
    fig.suptitle(f"{study.name}: line of {data['mean_speed_m_s'].mul(data['duration_s']).median():.2f} m, "
                 f"durations {data['duration_s'].min():g}–{data['duration_s'].max():g} s")
    fig.tight_layout()
    return _finish(study, out_dir, fig, data.reset_index(drop=True), "Speed sweep: metrics vs line duration")


# ---------------------------------------------------------------------------------------------
# robustness
# ---------------------------------------------------------------------------------------------
def _noise_on(table: pd.DataFrame) -> pd.Series:
    cols = [c for c in ("robot.sensors.encoder_noise", "robot.sensors.encoder_velocity_noise",
                        "robot.sensors.strain_noise", "robot.sensors.force_noise") if c in table.columns]
    if not cols:
        return pd.Series(False, index=table.index)
    return (table[cols].apply(pd.to_numeric, errors="coerce").fillna(0.0) > 0).any(axis=1)


def _expand_nominal(data: pd.DataFrame, parameters: Sequence[Parameter], study: StudyConfig) -> pd.DataFrame:
    """The rows of each parameter's panel: its own runs plus the nominal runs at the nominal value."""
    frames = []
    for p in parameters:
        own = data[data["parameter"] == p.label]
        nominal = data[data["parameter"] == "nominal"].assign(parameter=p.label, deviation=0.0,
                                                              value=nominal_value(study, p.path))
        frames.append(pd.concat([own, nominal]))
    return pd.concat(frames, ignore_index=True) if frames else data.iloc[0:0]


def _one_at_a_time_figure(data: pd.DataFrame, parameters: Sequence[Parameter], metrics_: Sequence[str],
                          series: Sequence[str], title: str, log_y: bool = False):
    """Rows: metrics; columns: parameters; one line per combination of the ``series`` columns.

    ``data`` as :func:`_expand_nominal` gives it (``parameter``, ``value``, ``deviation``, ``status``,
    the metric columns in SI and the ``series`` columns).
    """
    plt = _plt()
    fig, axes = plt.subplots(len(metrics_), len(parameters), figsize=(4.2 * len(parameters), 3.3 * len(metrics_)),
                             squeeze=False)
    levels = {k: sorted(set(data[k]), key=str) for k in series}
    for j, p in enumerate(parameters):
        sub = data[data["parameter"] == p.label]
        if p.relative:
            sub = sub.assign(x=pd.to_numeric(sub["deviation"], errors="coerce") * 100.0)
            x_label = f"{p.label}: plant / model − 1 in %"
        else:
            sub = sub.assign(x=pd.to_numeric(sub["value"], errors="coerce") * p.scale)
            x_label = f"{p.label} in {p.unit}" if p.unit else p.label
        for i, metric in enumerate(metrics_):
            ax = axes[i][j]
            label, scale = _METRIC_LABELS.get(metric, (metric, 1.0))
            for key, group in sub.groupby(list(series), sort=False):
                key = key if isinstance(key, tuple) else (key,)
                attrs = dict(zip(series, key, strict=True))
                color = _CONTROLLER_COLORS.get(attrs.get("controller"), None)
                # the other series (noise, scenario, model): one line style per combination of their values
                # (mixed radix; solid for the first), open markers for all but the first
                rank = 0
                for k, v in attrs.items():
                    if k != "controller":
                        rank = rank * len(levels[k]) + levels[k].index(v)
                style = _LINESTYLES[rank % len(_LINESTYLES)]
                name = ", ".join(f"{k} {v}" if k in ("noise", "model") else f"{v}" for k, v in attrs.items())
                group = group.sort_values("x")
                ok = group[(group["status"] == "ok")]
                y = pd.to_numeric(ok[metric], errors="coerce") * scale
                marker = {"mfc": "none", "ms": 7} if rank else {"ms": 4}
                ax.plot(ok["x"], y, marker="o", ls=style, color=color, label=name, **marker)
                failed = group[group["status"] != "ok"]
                _mark_failed(ax, list(failed["x"]), color or "k", f"{name}: failed" if len(failed) else None)
            if p.log:
                ax.set_xscale("log")
            if log_y:
                ax.set_yscale("log")
            ax.set_xlabel(x_label)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


#: issue 12's targets for the flexible controller with a calibrated model (parameter groups and their range)
CALIBRATED_TARGETS = {"nrmse_line-slow": 5e-4, "nrmse_line-fast": 5e-3, "osc_m_line-fast": 1e-3}
CALIBRATED_RANGE = {"Young's modulus E (both links)": 0.2, "end-effector mass": 0.2,
                    "link thickness (both links)": 0.1}


def robustness_report(study: StudyConfig, out_dir: str | Path,
                      run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Model mismatch: NRMSE and osc vs the plant's deviation from the controller's model, uncalibrated and
    calibrated side by side.

    Each run changes one plant parameter (:data:`ROBUSTNESS_PARAMETERS`); the controller's model is either the
    nominal robot (``model`` "nominal") or identified on that plant by the calibration experiment
    (``controller.calibrate = true``: ``model`` "calibrated"); noise off and on, rigid and flexible controller,
    line-slow and line-fast. Writes ``figures/<study>.{png,pdf}`` (rows: line-slow NRMSE, line-fast NRMSE and osc)
    and ``<study>_table.{csv,md}`` (one row per run, with the calibrated values where calibrated). Verdicts:
    issue 4's (the nominal model's flexible NRMSE < 1 % within ±10 %) and issue 12's
    (:data:`CALIBRATED_TARGETS` for the calibrated flexible controller within :data:`CALIBRATED_RANGE`, noise off
    and on).
    """
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    classified = classify_one_at_a_time(table, study, ROBUSTNESS_PARAMETERS)
    calibrated = (table["controller.calibrate"].astype(str).str.lower() == "true"
                  if "controller.calibrate" in table.columns else pd.Series(False, index=table.index))
    data = pd.DataFrame({"parameter": classified["parameter"], "deviation": classified["deviation"],
                         "value": classified["value"], "scenario": table["scenario"],
                         "controller": table["controller"], "model": np.where(calibrated, "calibrated", "nominal"),
                         "noise": np.where(_noise_on(table), "on", "off"), "status": table["status"],
                         "nrmse": _num(table, "nrmse"), "osc_m": _num(table, "osc_m"), "rms_m": _num(table, "rms_m"),
                         "max_m": _num(table, "max_m"), "calibrated_EI": _num(table, "calibrated_EI"),
                         "calibrated_end_effector_mass": _num(table, "calibrated_end_effector_mass"),
                         "calibrated_damping_beta": _num(table, "calibrated_damping_beta"),
                         "error": table.get("error", "")})
    keys = ["parameter", "deviation", "value", "controller", "model", "noise"]
    wide = None
    for scenario, columns in (("line-slow", ("nrmse",)), ("line-fast", ("nrmse", "osc_m"))):
        part = data[data["scenario"] == scenario]
        if part.empty:
            continue
        part = part[keys + ["status", *columns]].rename(columns={c: f"{c}_{scenario}" for c in columns})
        part = part.rename(columns={"status": f"status_{scenario}"})
        wide = part if wide is None else wide.merge(part, on=keys, how="outer")
    metric_cols = [c for c in CALIBRATED_TARGETS if wide is not None and c in wide.columns]
    if wide is not None and metric_cols:
        status_cols = [c for c in wide.columns if c.startswith("status_")]
        wide["status"] = np.where((wide[status_cols] == "ok").all(axis=1), "ok", "failed")
        fig = _one_at_a_time_figure(_expand_nominal(wide, ROBUSTNESS_PARAMETERS, study), ROBUSTNESS_PARAMETERS,
                                    metric_cols, ("controller", "model", "noise"),
                                    f"{study.name}: plant vs controller-model mismatch, nominal model / calibrated "
                                    "model, noise off / on; shaded: ±10 %", log_y=True)
        for ax in fig.axes:
            ax.axvspan(-10, 10, color="0.9", zorder=0)
    else:
        fig = _plt().figure()
    shown = data.assign(deviation_pct=data["deviation"] * 100, nrmse_pct=data["nrmse"] * 100,
                        osc_mm=data["osc_m"] * 1e3, rms_mm=data["rms_m"] * 1e3)[
        ["parameter", "deviation_pct", "scenario", "controller", "model", "noise", "status", "nrmse_pct", "rms_mm",
         "osc_mm", "calibrated_EI", "calibrated_end_effector_mass", "calibrated_damping_beta", "error"]]
    verdicts: dict[str, Any] = {}
    fast = data[data["scenario"] == "line-fast"]
    for controller in ("rigid", "flexible"):
        sel = fast[(fast["controller"] == controller) & (fast["model"] == "nominal") & (fast["status"] == "ok")
                   & (fast["deviation"].abs() <= 0.1 + 1e-12)]
        value = float(sel["nrmse"].max()) if len(sel) else None
        verdicts[f"{controller}_worst_nrmse_within_10pct"] = value
        if controller == "flexible":
            verdicts["target_flexible_nrmse_below_1pct_within_10pct"] = (
                "not measured" if value is None else ("met" if value < 0.01 else "not met"))
    # issue 12: the calibrated flexible controller, each parameter group within its range, noise off and on
    worst: dict[str, float] = {}
    failed = 0
    if wide is not None:
        sel = wide[(wide["controller"] == "flexible") & (wide["model"] == "calibrated")]
        inside = sel["parameter"].map(lambda p: CALIBRATED_RANGE.get(p, 1.0 if p == "nominal" else -1.0))
        sel = sel[sel["deviation"].fillna(0.0).abs() <= inside + 1e-12]
        failed = int((sel["status"] != "ok").sum())
        for col in metric_cols:
            if len(sel):
                worst[col] = float(pd.to_numeric(sel[col], errors="coerce").max())
    missing = [c for c in CALIBRATED_TARGETS if not math.isfinite(worst.get(c, math.nan))]
    met = failed == 0 and all(worst[c] <= CALIBRATED_TARGETS[c] for c in worst)
    verdicts["calibrated_flexible_worst"] = worst
    verdicts["calibrated_flexible_failed_runs"] = failed
    verdicts["target_calibrated"] = (f"not measured ({', '.join(missing)} missing)" if missing
                                     else ("met" if met else "not met"))
    worst_text = ", ".join(f"{c} {v * (1e3 if c.startswith('osc') else 100):.3g}"
                           f"{' mm' if c.startswith('osc') else ' %'}" for c, v in worst.items())
    title = ("Robustness: plant vs controller-model mismatch, uncalibrated and calibrated\n\n"
             "Target (issue 4): the flexible controller's line-fast NRMSE < 1 % with each parameter off by up to "
             f"±10 % and the nominal model: {verdicts['target_flexible_nrmse_below_1pct_within_10pct']}"
             + (f" (worst {100 * verdicts['flexible_worst_nrmse_within_10pct']:.3g} %)"
                if verdicts["flexible_worst_nrmse_within_10pct"] is not None else "")
             + "\n\nTarget (issue 12): calibrated flexible controller, thickness ±10 %, E ±20 %, end-effector mass "
               "±20 %, noise off and on: line-slow NRMSE ≤ 0.05 %, line-fast ≤ 0.5 %, osc ≤ 1 mm: "
             + verdicts["target_calibrated"] + (f" (worst {worst_text}; failed runs {failed})" if worst else ""))
    return _finish(study, out_dir, fig, shown, title, verdicts)


# ---------------------------------------------------------------------------------------------
# convergence
# ---------------------------------------------------------------------------------------------
#: per scenario kind: the metrics whose change under one refinement the convergence report gives; the first
#: group is held to :data:`CONVERGENCE_CRITERION` (issue 13: line-fast and known-surface), the rest is shown
_CONVERGENCE_METRICS = {"line": ("nrmse", "rms_m", "max_m", "osc_m", "peak_drive_force_n"),
                        "known-surface": ("force_nrmse", "position_nrmse"),
                        "unknown-surface": ("force_accuracy", "velocity_accuracy_slide")}
#: the largest relative change of a criterion metric under one refinement of a converged default
CONVERGENCE_CRITERION = 0.01


def _cell_list(value: Any) -> tuple[int, ...] | None:
    """``(112, 48)`` from a results cell holding a list (``[112, 48]``, ``"[112, 48]"``, ``"(112, 48)"``) or None."""
    if isinstance(value, (list, tuple)):
        return tuple(int(v) for v in value)
    if isinstance(value, str) and value.strip():
        text = value.strip().replace("(", "[").replace(")", "]")
        try:
            return tuple(int(v) for v in json.loads(text))
        except (ValueError, TypeError):
            return None
    return None


def refinement_levels(table: pd.DataFrame, study: StudyConfig | None) -> pd.DataFrame:
    """Each run's discretization level: the FFRF plant's DOF, or the nonlinear plant's beam mesh and step.

    ``study`` gives the FFRF plant's nominal mode counts (:func:`plant_dof`); not used for nonlinear-plant rows.

    Returns
    -------
    pandas.DataFrame
        ``level`` (a number that grows with the refinement: the DOF; for the nonlinear plant the long link's
        elements over the step in ms), ``level_label`` (``"11 DOF"``, ``"112/48 el., 0.5 ms"``) and
        ``is_default`` (the plant's defaults: 11 DOF; :data:`lambda_exu.nonlinear.DEFAULT_ELEMENT_LENGTH` and
        :data:`lambda_exu.plant.DEFAULT_STEP_SIZES`), indexed like ``table``.
    """
    formulation = table["plant.formulation"].fillna("ffrf") if "plant.formulation" in table else None
    if formulation is None or not (formulation == "nonlinear").any():
        dof = plant_dof(table, study)
        default = _default_dof()
        return pd.DataFrame({"level": dof.astype(float), "level_label": dof.map(lambda d: f"{d} DOF"),
                             "is_default": dof == default}, index=table.index)
    if (formulation != "nonlinear").any():
        raise ValueError("a convergence study is of one plant formulation; this one mixes ffrf and nonlinear runs")
    from fem_data.parameters import load_robot
    from lambda_exu.nonlinear import DEFAULT_ELEMENT_LENGTH
    from lambda_exu.plant import DEFAULT_STEP_SIZES

    robot = load_robot()
    default_mesh = tuple(max(n, int(math.ceil(link.length / DEFAULT_ELEMENT_LENGTH - 1e-9)))
                         for n, link in ((4, robot.long_link), (2, robot.short_link)))
    default_step = DEFAULT_STEP_SIZES["nonlinear"]
    cells = table["plant.beam_elements"] if "plant.beam_elements" in table else pd.Series(None, index=table.index)
    mesh = cells.map(lambda v: _cell_list(v) or default_mesh)
    step = _num(table, "plant.step_size").fillna(default_step)
    return pd.DataFrame({"level": [m[0] / (h * 1e3) for m, h in zip(mesh, step, strict=True)],
                         "level_label": [f"{m[0]}/{m[1]} el., {h * 1e3:g} ms" for m, h in zip(mesh, step, strict=True)],
                         "is_default": [m == default_mesh and abs(h - default_step) < 1e-12 * default_step
                                        for m, h in zip(mesh, step, strict=True)]}, index=table.index)


def _default_dof() -> int:
    from fem_data.parameters import load_robot

    return 2 + load_robot().reduction.elastic_dof


def refinement_table(data: pd.DataFrame, criterion: float = CONVERGENCE_CRITERION) -> pd.DataFrame:
    """Per scenario, controller, metric and level: the metric there and at the next finer level, and the change.

    Parameters
    ----------
    data : pandas.DataFrame
        One row per run with ``scenario``, ``controller``, ``status``, ``level``, ``level_label``,
        ``is_default`` and the metric columns (SI).
    criterion : float
        The largest relative change under one refinement that counts as converged.

    Returns
    -------
    pandas.DataFrame
        ``scenario, controller, metric, level, level_label, is_default, value, refined_label, refined_value,
        change`` (``(refined − value)/|value|``, for an accuracy of its error part ``1 − accuracy``),
        ``criterion`` (True for the line and known-surface metrics, which are held to it) and ``converged``
        (``|change| < criterion``; None without a finer level or a number). Levels whose runs failed have no row.
    """
    rows = []
    for (scenario, controller), group in data.groupby(["scenario", "controller"], sort=False):
        kind = "line" if str(scenario).startswith("line") else str(scenario)
        ok = group[group["status"] == "ok"].sort_values("level")
        levels = list(ok.itertuples(index=False))
        for metric in _CONVERGENCE_METRICS.get(kind, ()):
            accuracy = "accuracy" in metric
            for k, run in enumerate(levels):
                value = float(getattr(run, metric, math.nan))
                finer = levels[k + 1] if k + 1 < len(levels) else None
                refined = float(getattr(finer, metric, math.nan)) if finer is not None else math.nan
                a, b = (1.0 - value, 1.0 - refined) if accuracy else (value, refined)
                change = (b - a) / abs(a) if finer is not None and math.isfinite(a) and a != 0 else math.nan
                rows.append({"scenario": scenario, "controller": controller, "metric": metric, "level": run.level,
                             "level_label": run.level_label, "is_default": bool(run.is_default), "value": value,
                             "refined_label": finer.level_label if finer is not None else "",
                             "refined_value": refined, "change": change,
                             "criterion": kind in ("line", "known-surface"),
                             "converged": bool(abs(change) < criterion) if math.isfinite(change) else None})
    return pd.DataFrame(rows)


def convergence_report(study: StudyConfig, out_dir: str | Path,
                       run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Plant convergence: the metrics against the plant's discretization, and their change under one refinement.

    The discretization is the FFRF plant's DOF count (``convergence``) or the nonlinear plant's beam mesh and
    step (``convergence-nonlinear``; :func:`refinement_levels`). Writes ``figures/<study>.{png,pdf}`` (the line
    metrics, or the contact ones, against the level, the default marked, and the largest change of a criterion
    metric under one refinement with the 1 % criterion), ``<study>_table.{csv,md}`` (one row per run, with
    ``rel_change_*`` = ``|m − m_finest| / |m_finest|``) and ``<study>_refinement.{csv,md}`` (:func:`refinement_table`).
    ``report.json`` gives, per scenario and controller, the largest change of the default's criterion metrics
    under one refinement (``default_refinement_change``) and whether every one is below 1 %.
    """
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    levels = refinement_levels(table, study)
    metrics_ = sorted({m for group in _CONVERGENCE_METRICS.values() for m in group})
    data = pd.DataFrame({"scenario": table["scenario"], "controller": table["controller"], **levels,
                         "dof": plant_dof(table, study), "status": table["status"],
                         **{m: _num(table, m) for m in metrics_}, "wall_time_s": _num(table, "wall_time_s"),
                         "error": table.get("error", "")}).sort_values(["scenario", "controller", "level"])
    for metric in ("rms_m", "osc_m", "nrmse"):
        rel = pd.Series(np.nan, index=data.index)
        for _, group in data.groupby(["scenario", "controller"]):
            ok = group[(group["status"] == "ok") & np.isfinite(group[metric])]
            if len(ok):
                finest = ok.loc[ok["level"].idxmax(), metric]
                rel.loc[ok.index] = (ok[metric] - finest).abs() / abs(finest) if finest else np.nan
        data[f"rel_change_{metric}"] = rel
    refinement = refinement_table(data)
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    nonlinear = "el." in str(data["level_label"].iloc[0])
    styles = {name: ls for name, ls in zip(sorted(set(data["scenario"])), ("-", "--", ":", "-."), strict=False)}
    panels = ((axes[0], "rms_m", "force_nrmse", "line: rms error in mm / contact: force NRMSE in %"),
              (axes[1], "osc_m", "position_nrmse", "line: osc (hold) in mm / contact: position NRMSE in %"))
    for (scenario, controller), group in data.groupby(["scenario", "controller"], sort=False):
        color = _CONTROLLER_COLORS.get(controller, "k")
        ok = group[group["status"] == "ok"]
        line = str(scenario).startswith("line")
        for ax, line_metric, contact_metric, _ in panels:
            metric, scale = (line_metric, 1e3) if line else (contact_metric, 100.0)
            ax.plot(ok["level"], ok[metric] * scale, marker="o", ls=styles.get(scenario, "-"), color=color,
                    label=f"{scenario}, {controller}")
            failed = group[group["status"] != "ok"]
            _mark_failed(ax, list(failed["level"]), color, f"{scenario}, {controller}: failed" if len(failed) else None)
        sel = refinement[(refinement["scenario"] == scenario) & (refinement["controller"] == controller)
                         & refinement["change"].notna() & refinement["criterion"]]
        if len(sel):
            worst = sel.assign(abs_change=sel["change"].abs()).groupby("level")["abs_change"].max()
            axes[2].plot(worst.index, worst.to_numpy() * 100, marker="o", ls=styles.get(scenario, "-"), color=color,
                         label=f"{scenario}, {controller}")
    x_label = "beam elements (long/short link), step" if nonlinear else "plant degrees of freedom (2 rigid + elastic)"
    ticks = data.drop_duplicates("level").sort_values("level")
    default_x = data.loc[data["is_default"], "level"]
    for ax, label in zip(axes, (panels[0][3], panels[1][3], "largest change under one refinement in %"),
                         strict=True):
        for x in sorted(set(default_x)):
            ax.axvline(x, color="0.5", lw=1, ls=":")
        ax.set_xlabel(x_label)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        if nonlinear:
            ax.set_xscale("log")
            ax.set_xticks(list(ticks["level"]), [str(v).replace(" el.,", ",") for v in ticks["level_label"]],
                          fontsize=7)
            ax.minorticks_off()
    axes[2].axhline(100 * CONVERGENCE_CRITERION, color="0.4", ls="--", lw=1, label="1 % criterion")
    for ax in axes:
        ax.set_yscale("log")
    axes[0].legend(fontsize=7)
    axes[2].legend(fontsize=7)
    axes[0].set_title("headline error")
    axes[1].set_title("residual oscillation / position error")
    axes[2].set_title("change under one refinement (worst line-fast / known-surface metric)", fontsize=9)
    fig.suptitle(f"{study.name}: metrics vs the plant's discretization (dotted: the default)")
    fig.tight_layout()
    shown = data.assign(rms_mm=data["rms_m"] * 1e3, osc_mm=data["osc_m"] * 1e3, nrmse_pct=data["nrmse"] * 100)[
        ["scenario", "controller", "level_label", "is_default", "dof", "status", "rms_mm", "osc_mm", "nrmse_pct",
         "peak_drive_force_n", "force_nrmse", "position_nrmse", "force_accuracy", "velocity_accuracy_slide",
         "rel_change_rms_m", "rel_change_osc_m", "rel_change_nrmse", "wall_time_s", "error"]]
    at_default = data[data["is_default"] & (data["status"] == "ok")]
    extra: dict[str, Any] = {"rel_change_rms_at_default": {f"{r.scenario}/{r.controller}": r.rel_change_rms_m
                                                           for r in at_default.itertuples()}}
    held = refinement[refinement["is_default"] & refinement["criterion"] & refinement["change"].notna()]
    worst_change = {f"{scen}/{ctrl}": float(g["change"].abs().max())
                    for (scen, ctrl), g in held.groupby(["scenario", "controller"])}
    extra["default_refinement_change"] = worst_change
    extra["default_converged"] = (bool(all(v < CONVERGENCE_CRITERION for v in worst_change.values()))
                                  if worst_change else None)
    shown_ref = refinement[refinement["refined_label"] != ""]  # the finest level has nothing to compare with
    shown_ref = shown_ref.assign(change_pct=shown_ref["change"] * 100).drop(columns=["level", "change"])
    verdict = {True: "met", False: "not met", None: "not measured"}[extra["default_converged"]]
    files = [str(p) for p in write_table(
        shown_ref, out_dir / f"{study.name}_refinement",
        title=f"{study.name}: change of each metric under one refinement",
        note=("change_pct: (refined - value) / |value| in % (accuracies: of 1 - accuracy). Criterion (issue 13): "
              f"the default's line-fast and known-surface metrics change < 1 % under one refinement: {verdict}."))]
    return _finish(study, out_dir, fig, shown.reset_index(drop=True), "Plant convergence: metrics vs discretization",
                   extra, files)


# ---------------------------------------------------------------------------------------------
# environment
# ---------------------------------------------------------------------------------------------
def environment_report(study: StudyConfig, out_dir: str | Path,
                       run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Environment: force and velocity/position metrics of the contact scenarios vs wall and tool parameters.

    Each run changes one of :data:`ENVIRONMENT_PARAMETERS` from the base; one line per scenario
    and controller. Writes ``figures/<study>.{png,pdf}`` and ``<study>_table.{csv,md}``.
    """
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    params = [p for p in ENVIRONMENT_PARAMETERS if p.path in table.columns or p.path in _varied(study)]
    classified = classify_one_at_a_time(table, study, params)
    # the known surface with its wall's friction identified first (controller.calibrate_wall): a line of its own
    data = pd.DataFrame({"scenario": _calibrated_label(table),
                         "controller": table["controller"],
                         "parameter": classified["parameter"], "value": classified["value"],
                         "deviation": classified["deviation"],
                         "status": table["status"], "force_accuracy": _num(table, "force_accuracy"),
                         "force_nrmse": _num(table, "force_nrmse"),
                         "velocity_accuracy": _num(table, "velocity_accuracy"),
                         "velocity_accuracy_slide": _num(table, "velocity_accuracy_slide"),
                         "position_nrmse": _num(table, "position_nrmse"),
                         "contact_losses": _num(table, "contact_losses"), "error": table.get("error", "")})
    fig = _one_at_a_time_figure(_expand_nominal(data, params, study), params,
                                ("force_accuracy", "velocity_accuracy", "force_nrmse"), ("scenario", "controller"),
                                f"{study.name}: wall stiffness, tilt, friction, damping, tool stiffness "
                                "(solid: known-surface, dashed: unknown-surface)")
    # issue 5's target: unknown surface, flexible controller, force accuracy >= 98 % for wall stiffness
    # 1e3..1e6 N/m and tilt up to 10 deg (the nominal point included)
    sel = data[(data["scenario"] == "unknown-surface") & (data["controller"] == "flexible")
               & data["parameter"].isin(["nominal", "wall stiffness", "wall tilt"])]
    ok = sel[sel["status"] == "ok"]
    worst = float(ok["force_accuracy"].min()) if len(ok) and ok["force_accuracy"].notna().any() else None
    verdict = ("not measured" if worst is None or len(ok) < len(sel) else ("met" if worst >= 0.98 else "not met"))
    extra = {"flexible_unknown_worst_force_accuracy": worst, "target_force_accuracy_98pct": verdict}
    walls = _wall_verdicts(data)
    extra.update(walls)
    title = ("Environment: contact metrics\n\nTarget (issue 5): unknown surface, flexible controller, force accuracy "
             f"≥ 98 % over the wall stiffness and tilt points: {verdict}"
             + (f" (worst {100 * worst:.3g} %)" if worst is not None else "")
             + "\n\nTargets (issue 12), flexible controller over the wall friction and damping points (the nominal "
               "one included), none of them told to the controller: known surface position NRMSE ≤ 1 %, force "
               "NRMSE ≤ 2 %; unknown surface force accuracy ≥ 99 %, whole-slide velocity ≥ 95 %; no contact loss:\n"
             + "\n".join(f"- {k}: {v}" for k, v in walls.items() if k.startswith("target_walls")))
    return _finish(study, out_dir, fig, data, title, extra)


#: issue 12's wall targets per scenario label: (metric, bound, larger is better)
_WALL_TARGETS = {"known-surface": (("position_nrmse", 0.01, False), ("force_nrmse", 0.02, False)),
                 "known-surface (wall calibrated)": (("position_nrmse", 0.01, False), ("force_nrmse", 0.02, False)),
                 "unknown-surface": (("force_accuracy", 0.99, True), ("velocity_accuracy_slide", 0.95, True))}


def _wall_verdicts(data: pd.DataFrame, prefix: str = "target_walls") -> dict[str, Any]:
    """Issue 12's wall targets (:data:`_WALL_TARGETS`) for the flexible controller over the friction and damping
    points (and the nominal one) of ``data`` (a one-at-a-time table with ``parameter``, or any table whose rows are
    all wall points): per scenario label ``<prefix>_<label>`` "met" / "not met (<metric> <worst>)" /
    "not met (<n> failed runs)"; a label without rows is left out."""
    out: dict[str, Any] = {}
    sel = data[data["controller"] == "flexible"]
    if "parameter" in sel.columns:
        sel = sel[sel["parameter"].isin(["nominal", "wall friction μ", "wall damping"])]
    for label, targets in _WALL_TARGETS.items():
        rows = sel[sel["scenario"] == label]
        key = f"{prefix}_{label}"
        if rows.empty:
            continue
        if (rows["status"] != "ok").any():
            out[key] = f"not met ({int((rows['status'] != 'ok').sum())} failed runs)"
            continue
        missed = []
        for metric, bound, larger in targets:
            values = pd.to_numeric(rows.get(metric), errors="coerce")
            worst = float(values.min() if larger else values.max())
            if not (worst >= bound if larger else worst <= bound):
                missed.append(f"{metric} {100 * worst:.3g} %")
        if (pd.to_numeric(rows["contact_losses"], errors="coerce") > 0).any():
            missed.append("contact lost")
        out[key] = "met" if not missed else "not met (" + ", ".join(missed) + ")"
    return out


def _flag(table: pd.DataFrame, column: str, default: bool) -> pd.Series:
    """A true/false column of a results table as booleans (as read back from the CSV: bools or their text);
    ``default`` where the column is missing or empty (the run did not set it)."""
    if column not in table.columns:
        return pd.Series(default, index=table.index, dtype=bool)
    return table[column].map(lambda v: default if pd.isna(v) else str(v).lower() == "true").astype(bool)


def _calibrated_label(table: pd.DataFrame) -> pd.Series:
    """The scenario, with " (wall calibrated)" where ``controller.calibrate_wall`` is on."""
    calibrated = _flag(table, "controller.calibrate_wall", False)
    return pd.Series(np.where(calibrated, table["scenario"] + " (wall calibrated)", table["scenario"]),
                     index=table.index)


# ---------------------------------------------------------------------------------------------
# the tool's axial balance (decision 112)
# ---------------------------------------------------------------------------------------------
_TOOLS = {False: "former tool", True: "tool with axial friction"}


def tool_balance_report(study: StudyConfig, out_dir: str | Path,
                        run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The contact scenarios over the wall's friction on the plant's tool, whose spring carries the friction's
    axial share (``plant.tool_axial_friction``, the default, docs/decisions/112-tool-axial-balance.md), and on the
    former tool (``false``: only the normal force's share), the known surface with and without its wall
    calibrated (decision 020).

    Writes ``figures/<study>.{png,pdf}`` (known-surface position and force NRMSE, unknown-surface force and
    whole-slide velocity accuracy against μ; a line per scenario label, controller and tool) and
    ``<study>_table.{csv,md}``; ``report.json`` holds issue 12's wall targets per tool,
    ``target_walls_<tool>_<label>`` (``axial`` or ``former``; the flexible controller over every μ of the study).
    """
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    from lambda_exu.plant import PlantOptions

    axial = _flag(table, "plant.tool_axial_friction", PlantOptions().tool_axial_friction)
    mu = (_num(table, "scenario.wall_friction") if "scenario.wall_friction" in table.columns
          else pd.Series(np.nan, index=table.index))
    data = pd.DataFrame({"scenario": _calibrated_label(table), "controller": table["controller"],
                         "tool": [_TOOLS[bool(a)] for a in axial], "wall_friction": mu.fillna(0.1),
                         "status": table["status"], "position_nrmse": _num(table, "position_nrmse"),
                         "force_nrmse": _num(table, "force_nrmse"), "force_accuracy": _num(table, "force_accuracy"),
                         "velocity_accuracy_slide": _num(table, "velocity_accuracy_slide"),
                         "wall_friction_identified": _num(table, "wall_friction_identified"),
                         "wall_friction_used": _num(table, "wall_friction_used"),
                         "drive_force_step_rms_n": _num(table, "drive_force_step_rms_n"),
                         "peak_drive_force_n": _num(table, "peak_drive_force_n"),
                         "contact_losses": _num(table, "contact_losses"), "error": table.get("error", "")})
    data = data.sort_values(["scenario", "controller", "tool", "wall_friction"], kind="stable").reset_index(drop=True)
    extra: dict[str, Any] = {}
    for flag, tool in _TOOLS.items():
        prefix = f"target_walls_{'axial' if flag else 'former'}"
        extra.update(_wall_verdicts(data[data["tool"] == tool], prefix=prefix))
    panels = (("known", "position_nrmse", "known surface: position NRMSE (%)"),
              ("known", "force_nrmse", "known surface: force NRMSE (%)"),
              ("unknown", "force_accuracy", "unknown surface: force accuracy (%)"),
              ("unknown", "velocity_accuracy_slide", "unknown surface: whole-slide velocity accuracy (%)"))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    for ax, (kind, metric, label) in zip(axes.flat, panels, strict=True):
        rows = data[data["scenario"].str.startswith(kind) & (data["status"] == "ok")]
        for (scen, ctrl, tool), grp in rows.groupby(["scenario", "controller", "tool"], sort=True):
            style = "--" if tool == _TOOLS[False] else "-"
            ax.plot(grp["wall_friction"], 100 * grp[metric], style, marker="o" if ctrl == "flexible" else "s",
                    label=f"{scen}, {ctrl}, {tool}")
        ax.set_xlabel("wall friction μ (-)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if len(rows):
            ax.legend(fontsize=6)
    title = ("The tool's axial balance (decision 112): contact metrics vs the wall's friction\n\nTargets (issue 12), "
             "flexible controller over every μ: known surface position NRMSE ≤ 1 %, force NRMSE ≤ 2 %; unknown "
             "surface force accuracy ≥ 99 %, whole-slide velocity ≥ 95 %; no contact loss:\n"
             + "\n".join(f"- {k}: {v}" for k, v in extra.items()))
    return _finish(study, out_dir, fig, data, title, extra)


def _varied(study: StudyConfig) -> set[str]:
    return {p for p, _ in study.grid} | {p for group in study.zips for p, _ in group}


# ---------------------------------------------------------------------------------------------
# sensor noise
# ---------------------------------------------------------------------------------------------
#: the realistic preset's strain noise: the noise level of a run is its strain noise over this
_PRESET_STRAIN_NOISE = 2e-6


def noise_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per scenario, controller, estimator and noise level (× the realistic preset): mean and worst over the
    seeds of the scenario's headline metric, the drive force's change per sample and its peak."""
    level = _num(table, "robot.sensors.strain_noise").fillna(0.0) / _PRESET_STRAIN_NOISE
    kind = table["controller.estimator.kind"] if "controller.estimator.kind" in table else "default"
    data = pd.DataFrame({"scenario": table["scenario"], "controller": table["controller"], "estimator": kind,
                         "noise_level": level.round(6), "status": table["status"],
                         "nrmse": _num(table, "nrmse"), "force_accuracy": _num(table, "force_accuracy"),
                         "velocity_accuracy_slide": _num(table, "velocity_accuracy_slide"),
                         "drive_force_step_rms_n": _num(table, "drive_force_step_rms_n"),
                         "drive_force_rms_n": _num(table, "drive_force_rms_n"),
                         "peak_drive_force_n": _num(table, "peak_drive_force_n")})
    rows = []
    for key, group in data.groupby(["scenario", "controller", "estimator", "noise_level"], sort=True):
        ok = group[group["status"] == "ok"]
        row = dict(zip(("scenario", "controller", "estimator", "noise_level"), key, strict=True))
        row.update(runs=len(group), ok=len(ok))
        for column, worst in (("nrmse", "max"), ("force_accuracy", "min"), ("velocity_accuracy_slide", "min"),
                              ("drive_force_step_rms_n", "max"), ("drive_force_rms_n", "max"),
                              ("peak_drive_force_n", "max")):
            values = ok[column].dropna()
            row[f"{column}_mean"] = float(values.mean()) if len(values) else math.nan
            row[f"{column}_worst"] = float(getattr(values, worst)()) if len(values) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def noise_report(study: StudyConfig, out_dir: str | Path, run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Sensor-noise sweep: line-fast NRMSE, unknown-surface force accuracy and the drive force's change per
    sample against the noise level (× the realistic preset), per controller (colour) and estimator (line
    style), mean over the seeds with the worst as error bar; ``<study>_table`` from :func:`noise_table`."""
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    summary = noise_table(table)
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    panels = ((axes[0], "line-fast", "nrmse", 100.0, "line-fast NRMSE in %"),
              (axes[1], "unknown-surface", "force_accuracy", 100.0, "unknown surface: force accuracy in %"),
              (axes[2], None, "drive_force_step_rms_n", 1.0, "drive force change per sample, rms, in N"))
    styles = {"gauge": "-", "kalman": "--", "default": ":"}
    for ax, scenario, column, scale, label in panels:
        sel = summary if scenario is None else summary[summary["scenario"] == scenario]
        for (scen, controller, estimator), group in sel.groupby(["scenario", "controller", "estimator"]):
            x = group["noise_level"].to_numpy()
            mean, worst = group[f"{column}_mean"].to_numpy() * scale, group[f"{column}_worst"].to_numpy() * scale
            marker = "o" if scen.startswith("line") else "s"
            ax.errorbar(x, mean, yerr=np.abs(worst - mean), color=_CONTROLLER_COLORS.get(controller, "k"),
                        ls=styles.get(estimator, "-"), marker=marker, ms=4, capsize=2,
                        label=f"{controller}, {estimator}" + ("" if scenario else f", {scen}"))
        ax.set_xlabel("sensor noise (x the realistic preset)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if sel.empty:
            ax.text(0.5, 0.5, f"no {scenario} runs", ha="center", transform=ax.transAxes)
        else:
            ax.legend(fontsize=7)
    axes[0].axhline(0.5, color="0.4", ls="--", lw=1)
    axes[0].set_yscale("log")
    axes[1].axhline(99.0, color="0.4", ls="--", lw=1)
    axes[2].axhline(1.0, color="0.4", ls="--", lw=1)
    axes[2].set_yscale("log")
    fig.suptitle(f"{study.name}: noise level x0 .. x{summary['noise_level'].max():g}, "
                 f"{study.replicates} seeds each (error bar: the worst seed)")
    fig.tight_layout()
    return _finish(study, out_dir, fig, summary, "Sensor noise: mean and worst over the seeds")


# ---------------------------------------------------------------------------------------------
# plant fidelity
# ---------------------------------------------------------------------------------------------
#: per scenario: the metrics compared between the plants (the paper's headline ones)
_FIDELITY_METRICS = {"line": ("nrmse", "osc_m", "max_m"), "known-surface": ("force_nrmse", "position_nrmse"),
                     "unknown-surface": ("force_accuracy", "velocity_accuracy_slide")}


def _peak_deflection(out_dir: Path, row: pd.Series) -> float:
    """Largest elastic displacement of E in m: the true E against the rigid links' E at the measured carriages."""
    from fem_data.parameters import load_robot
    from lambda_exu.kinematics import rigid_pose
    from studies.report import load_series

    try:
        series = load_series(out_dir, row)
    except FileNotFoundError:
        return math.nan
    if "s" not in series or "E" not in series:
        return math.nan
    robot = load_robot()
    rigid = np.array([rigid_pose(robot, s1, s2).E for s1, s2 in series["s"]])
    return float(np.max(np.linalg.norm(series["E"] - rigid, axis=1)))


def fidelity_table(table: pd.DataFrame, out_dir: Path | None = None, tolerance: float = 0.05) -> pd.DataFrame:
    """Per scenario (lines by duration), controller and metric: the value on the FFRF and on the nonlinear plant,
    their relative difference (of the error part for accuracies) and whether the FFRF plant is within
    ``tolerance``; with ``out_dir``, the peak elastic deflection of E on the nonlinear plant."""
    formulation = table["plant.formulation"] if "plant.formulation" in table else pd.Series("ffrf", index=table.index)
    duration = _num(table, "scenario.duration")
    rows = []
    for (scenario, controller), group in table.groupby(["scenario", "controller"], sort=False):
        kind = "line" if scenario.startswith("line") else scenario
        for dur in sorted(set(duration[group.index].fillna(-1.0))):
            sel = group[duration[group.index].fillna(-1.0) == dur]
            ffrf = sel[formulation[sel.index] == "ffrf"]
            nonlin = sel[formulation[sel.index] == "nonlinear"]
            if ffrf.empty or nonlin.empty:
                continue
            a, b = ffrf.iloc[0], nonlin.iloc[0]
            peak = _peak_deflection(out_dir, b) if out_dir is not None and kind == "line" else math.nan
            for metric in _FIDELITY_METRICS[kind]:
                ok = a["status"] == "ok" and b["status"] == "ok"
                va = float(pd.to_numeric(a.get(metric), errors="coerce")) if ok else math.nan
                vb = float(pd.to_numeric(b.get(metric), errors="coerce")) if ok else math.nan
                accuracy = metric.endswith("accuracy") or metric.startswith("velocity_accuracy")
                ea, eb = (1 - va, 1 - vb) if accuracy else (va, vb)
                rel = (eb - ea) / ea if ok and ea else math.nan
                rows.append({"scenario": scenario, "duration_s": None if dur < 0 else dur, "controller": controller,
                             "metric": metric, "ffrf": va, "nonlinear": vb, "relative_difference": rel,
                             "peak_deflection_mm": peak * 1e3,
                             "ffrf_good_enough": (abs(rel) <= tolerance) if math.isfinite(rel) else None,
                             "status": f"{a['status']}/{b['status']}"})
    return pd.DataFrame(rows)


def fidelity_report(study: StudyConfig, out_dir: str | Path,
                    run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """FFRF vs nonlinear plant: the relative difference of each headline metric against the line's mean speed
    (and the peak elastic deflection), per controller, the 5 % band drawn; the contact scenarios as points;
    ``<study>_table`` from :func:`fidelity_table`."""
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    data = fidelity_table(table, out_dir)
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    lines = data[data["scenario"].str.startswith("line")].copy()
    lines["speed"] = 0.20 / lines["duration_s"].astype(float)
    for (controller, metric), group in lines.groupby(["controller", "metric"]):
        style = {"nrmse": "o-", "osc_m": "s--", "max_m": "^:"}[metric]
        color = _CONTROLLER_COLORS.get(controller, "k")
        g = group.sort_values("speed")
        axes[0].plot(g["speed"], 100 * g["relative_difference"], style, color=color, label=f"{controller} {metric}")
        axes[1].plot(g["peak_deflection_mm"], 100 * g["relative_difference"], style, color=color,
                     label=f"{controller} {metric}")
    contact = data[~data["scenario"].str.startswith("line")]
    labels = [f"{r.scenario}\n{r.metric}" for r in contact.itertuples()]
    for i, r in enumerate(contact.itertuples()):
        axes[2].bar(i, 100 * r.relative_difference, color=_CONTROLLER_COLORS.get(r.controller, "k"))
    axes[2].set_xticks(range(len(labels)), labels, rotation=60, fontsize=6)
    for ax in axes:
        ax.axhspan(-5, 5, color="0.9", zorder=0)
        ax.axhline(0, color="0.4", lw=0.8)
        ax.set_ylabel("nonlinear vs FFRF plant: error difference in %")
        ax.grid(True, alpha=0.3)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("mean speed of the 0.20 m line in m/s")
    axes[1].set_xlabel("peak elastic deflection of E on the nonlinear plant in mm")
    axes[0].legend(fontsize=7)
    axes[2].set_title("contact scenarios (red rigid, blue flexible)", fontsize=9)
    fig.suptitle(f"{study.name}: where the linear FFRF plant is good enough (grey band: within 5 %)")
    fig.tight_layout()
    return _finish(study, out_dir, fig, data, "Plant fidelity: FFRF vs geometrically nonlinear plant")
