"""The paper study: Section 5 of Ansarieshlaghi & Eberhard, its figures, its benchmarks and ours.

``lambda-exu study paper --out DIR`` runs ``studies/paper.toml`` (line-slow, line-fast,
known-surface, unknown-surface, each with the rigid-model and the flexible-model controller on
the 11-DOF FFRF plant, noise-free and with realistic sensors, and noise-free on the geometrically
nonlinear plant) and then :func:`report`, which writes from the saved runs only
(``DIR/results.csv``, ``DIR/runs/*.npz``):

``DIR/figures/fig7a_line_slow.{png,pdf}`` ... ``fig9b_unknown_surface_velocity.{png,pdf}``
    The paper's Figs. 7a, 7b, 8a, 8b, 9a, 9b, rigid vs flexible, drawn by the scenarios' own plot
    functions (the ones the ``run`` command uses) from the saved time series of the noise-free FFRF runs.
``DIR/benchmarks.{csv,md}``
    The paper's benchmark values and our targets beside our numbers, each with met / not met
    computed from the numbers (:func:`evaluate_benchmarks`): the noise-free FFRF runs, and in
    ``*_realistic`` and ``*_nonlinear`` columns the same benchmarks with realistic sensors and on the
    nonlinear plant.
``DIR/metrics.{csv,md}``
    Every run's metrics, one row per scenario, controller, sensors and plant.
``DIR/summary.md``
    One page: what ran, what is met, what is not, what could not be measured and why, and the
    nonlinear plant's metrics beside the FFRF plant's (:func:`plant_comparison`).
``DIR/report.json``
    The same in machine-readable form (files written, missing scenarios, counts of met).

A scenario whose module has not landed (not registered) is left out of the runs
(``skip_missing_scenarios = true`` in the TOML) and every output says so; its figures are not
drawn and its benchmarks are "not measured", never guessed.
"""

from __future__ import annotations

import json
import math
import operator
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from studies.config import StudyConfig
from studies.report import (
    markdown_table,
    outcome_from_row,
    outcomes_for,
    save_figure,
    save_panel,
    study_results,
    write_table,
)

__all__ = [
    "PAPER_SCENARIOS",
    "Threshold",
    "Benchmark",
    "BENCHMARKS",
    "PaperFigure",
    "PAPER_FIGURES",
    "evaluate_benchmarks",
    "scenario_status",
    "draw_figures",
    "plant_setting",
    "plant_comparison",
    "report",
]

#: the scenarios of the paper's Section 5, in the order of its figures
PAPER_SCENARIOS = ("line-slow", "line-fast", "known-surface", "unknown-surface")

_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}
_OP_TEXT = {"<": "<", "<=": "≤", ">": ">", ">=": "≥"}
_UNIT_SCALE = {"%": 100.0, "mm": 1e3, "": 1.0}


# ---------------------------------------------------------------------------------------------
# benchmarks
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Threshold:
    """A bound a value must satisfy: ``value <op> bound``.

    Attributes
    ----------
    op : {"<", "<=", ">", ">="}
    bound : float
        In the metric's SI unit (a fraction for ``%`` metrics, m for ``mm`` metrics).
    """

    op: str
    bound: float

    def __post_init__(self) -> None:
        if self.op not in _OPS:
            raise ValueError(f"op must be one of {sorted(_OPS)}, got {self.op!r}")

    def met(self, value: float) -> bool | None:
        """True/False, or None if ``value`` is missing or not finite."""
        if value is None or not isinstance(value, (int, float, np.number)) or not math.isfinite(value):
            return None
        return bool(_OPS[self.op](float(value), self.bound))

    def text(self, unit: str = "") -> str:
        """``"≤ 0.5 %"``: the bound in the display unit."""
        scaled = self.bound * _UNIT_SCALE.get(unit, 1.0)
        return f"{_OP_TEXT[self.op]} {scaled:g}{(' ' + unit) if unit else ''}"


@dataclass(frozen=True)
class Benchmark:
    """One claim of the paper or one target of ours, checked on the study's numbers.

    Attributes
    ----------
    key : str
        Identifier (``"line-fast.nrmse"``).
    claim : str
        What is claimed, in words.
    scenario : str
        The scenario whose runs give the value.
    metric : str
        The metric column (see :mod:`studies.metrics`).
    unit : {"%", "mm", ""}
        Display unit; values are stored in SI (fractions, m).
    paper, target : Threshold or None
        The paper's reported bound and our target (SPEC, issues); None where there is none.
    kind : {"value", "advantage", "gap"}
        ``"value"``: the metric of the flexible controller's run. ``"advantage"``: how much better
        the flexible controller is than the rigid one (rigid − flexible for a lower-is-better
        metric, flexible − rigid otherwise), > 0 means flexible is better. ``"gap"``: the advantage
        on ``scenario`` minus the advantage on ``other_scenario`` (> 0: the flexible controller
        gains more there).
    lower_is_better : bool
        Direction of the metric (errors: True; accuracies: False).
    other_scenario : str
        For ``kind="gap"``: the scenario compared against.
    """

    key: str
    claim: str
    scenario: str
    metric: str
    unit: str = ""
    paper: Threshold | None = None
    target: Threshold | None = None
    kind: str = "value"
    lower_is_better: bool = True
    other_scenario: str = ""

    @property
    def scenarios(self) -> tuple[str, ...]:
        """The scenarios the value needs."""
        return (self.scenario, self.other_scenario) if self.kind == "gap" else (self.scenario,)


_BETTER = Threshold(">", 0.0)


def _advantages(scenario: str, metrics_: Sequence[tuple[str, str, str, bool]]) -> list[Benchmark]:
    """"Flexible better than rigid" on ``scenario`` for each (metric, label, unit, lower_is_better)."""
    return [Benchmark(f"{scenario}.{metric}.flexible_better", f"{scenario}: flexible better than rigid in {label}",
                      scenario, metric, unit, paper=_BETTER, kind="advantage", lower_is_better=lower)
            for metric, label, unit, lower in metrics_]


#: the paper's claims (Section 5) and our targets (SPEC section 5, issues 4 and 5)
BENCHMARKS: tuple[Benchmark, ...] = (
    Benchmark("line-slow.nrmse", "line-slow: flexible position NRMSE", "line-slow", "nrmse", "%",
              paper=Threshold("<", 0.01)),
    Benchmark("line-fast.nrmse", "line-fast: flexible position NRMSE", "line-fast", "nrmse", "%",
              paper=Threshold("<", 0.01), target=Threshold("<=", 0.005)),
    Benchmark("line-fast.osc", "line-fast: flexible residual oscillation in the hold", "line-fast", "osc_m", "mm",
              target=Threshold("<=", 1e-3)),
    *_advantages("line-slow", [("rms_m", "rms error", "mm", True), ("max_m", "max error", "mm", True),
                               ("osc_m", "osc", "mm", True)]),
    *_advantages("line-fast", [("rms_m", "rms error", "mm", True), ("max_m", "max error", "mm", True),
                               ("osc_m", "osc", "mm", True)]),
    Benchmark("line.rms_m.gap", "lines: flexible's rms advantage larger at high speed (fast − slow)", "line-fast",
              "rms_m", "mm", paper=_BETTER, kind="gap", other_scenario="line-slow"),
    Benchmark("line.osc_m.gap", "lines: flexible's osc advantage larger at high speed (fast − slow)", "line-fast",
              "osc_m", "mm", paper=_BETTER, kind="gap", other_scenario="line-slow"),
    Benchmark("known-surface.position_nrmse", "known surface: flexible position NRMSE", "known-surface",
              "position_nrmse", "%", paper=Threshold("<=", 0.01)),
    Benchmark("known-surface.force_nrmse", "known surface: flexible force NRMSE", "known-surface", "force_nrmse", "%",
              paper=Threshold("<=", 0.05), target=Threshold("<=", 0.02)),
    Benchmark("known-surface.contact_losses", "known surface: no contact loss after first contact (flexible)",
              "known-surface", "contact_losses", "", target=Threshold("<=", 0.0)),
    *_advantages("known-surface", [("position_nrmse", "position NRMSE", "%", True),
                                   ("force_nrmse", "force NRMSE", "%", True)]),
    Benchmark("unknown-surface.force_accuracy", "unknown surface: flexible force accuracy", "unknown-surface",
              "force_accuracy", "%", paper=Threshold(">", 0.99), target=Threshold(">=", 0.995),
              lower_is_better=False),
    Benchmark("unknown-surface.velocity_accuracy", "unknown surface: flexible velocity accuracy (whole slide)",
              "unknown-surface", "velocity_accuracy_slide", "%", paper=Threshold(">=", 0.88),
              target=Threshold(">=", 0.95), lower_is_better=False),
    Benchmark("unknown-surface.contact_losses", "unknown surface: no contact loss after first contact (flexible)",
              "unknown-surface", "contact_losses", "", target=Threshold("<=", 0.0)),
    *_advantages("unknown-surface", [("force_accuracy", "force accuracy", "%", False),
                                     ("velocity_accuracy_slide", "velocity accuracy (whole slide)", "%",
                                      False)]),
)


def _lookup(table: pd.DataFrame, scenario: str, controller: str, metric: str,
            missing: Mapping[str, str]) -> tuple[float | None, str]:
    """(value, why-not) of one metric of one scenario/controller run."""
    if scenario in missing:
        return None, missing[scenario]
    if table.empty or "scenario" not in table.columns:
        return None, f"no run of {scenario}"
    rows = table[(table["scenario"] == scenario) & (table["controller"] == controller)]
    if rows.empty:
        return None, f"no {controller} run of {scenario} in this study"
    ok = rows[rows["status"] == "ok"]
    if ok.empty:
        error = str(rows.iloc[-1].get("error", "")) or "failed"
        return None, f"the {controller} run of {scenario} failed ({_short(error)})"
    column = metric if metric in ok.columns else f"metric.{metric}"
    if column not in ok.columns:
        return None, f"{scenario} gives no metric {metric!r}"
    value = ok.iloc[0][column]
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None, f"{scenario}/{controller} {metric} is not a number ({value!r})"
    if not math.isfinite(value):
        return None, f"{scenario}/{controller} {metric} is {value}"
    return value, ""


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "—"
    scaled = value * _UNIT_SCALE.get(unit, 1.0)
    if unit == "":
        return f"{scaled:g}"
    if unit == "%" and 90.0 <= abs(scaled) < 100.0:
        return f"{scaled:.2f} {unit}"  # accuracies near a 99 % bound: 98.95 %, not a rounded 99 %
    return f"{scaled:.3g} {unit}"


def _bound_text(b: Benchmark, bound: Threshold | None) -> str:
    if bound is None:
        return ""
    if b.kind == "advantage" and bound == _BETTER:
        return "flexible better"
    if b.kind == "gap" and bound == _BETTER:
        return f"gap larger on {b.scenario}"
    return bound.text(b.unit)


def _short(text: str, limit: int = 140) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 1].rstrip() + "…"


def _verdict(met: bool | None) -> str:
    return {True: "met", False: "not met", None: "not measured"}[met]


def evaluate_benchmarks(table: pd.DataFrame, benchmarks: Sequence[Benchmark] = BENCHMARKS,
                        missing: Mapping[str, str] | None = None) -> pd.DataFrame:
    """Our values of the benchmarks and whether the paper's bounds and our targets are met.

    Parameters
    ----------
    table : pandas.DataFrame
        Results rows with at least ``scenario``, ``controller``, ``status`` and the metric columns
        (as :func:`studies.report.study_results` gives them).
    benchmarks : sequence of Benchmark
        What to check (default :data:`BENCHMARKS`).
    missing : mapping of str to str, optional
        Scenarios known to be unavailable, with the reason (e.g. not registered).

    Returns
    -------
    pandas.DataFrame
        One row per benchmark: ``key, claim, scenario, metric, unit, flexible, rigid, value``
        (SI, the checked number), ``ours`` (display text), ``paper``, ``paper_met``, ``target``,
        ``target_met`` (``"met"``, ``"not met"``, ``"not measured"``; ``""`` where there is no
        bound), ``note`` (why a value is missing).
    """
    missing = dict(missing or {})
    rows = []
    for b in benchmarks:
        flex, why_f = _lookup(table, b.scenario, "flexible", b.metric, missing)
        rigid, why_r = (None, "")
        note = why_f
        if b.kind == "value":
            value = flex
            ours = _fmt(flex, b.unit)
        elif b.kind in ("advantage", "gap"):
            rigid, why_r = _lookup(table, b.scenario, "rigid", b.metric, missing)
            sign = 1.0 if b.lower_is_better else -1.0
            value = sign * (rigid - flex) if flex is not None and rigid is not None else None
            note = why_f or why_r
            ours = (f"flexible {_fmt(flex, b.unit)} vs rigid {_fmt(rigid, b.unit)}"
                    if value is not None else "—")
            if b.kind == "gap" and value is not None:
                of, why_of = _lookup(table, b.other_scenario, "flexible", b.metric, missing)
                orr, why_or = _lookup(table, b.other_scenario, "rigid", b.metric, missing)
                if of is None or orr is None:
                    value, note, ours = None, why_of or why_or, "—"
                else:
                    other = sign * (orr - of)
                    ours = (f"advantage {_fmt(value, b.unit)} on {b.scenario} vs {_fmt(other, b.unit)} "
                            f"on {b.other_scenario}")
                    value = value - other
        else:
            raise ValueError(f"unknown benchmark kind {b.kind!r}")
        paper_met = b.paper.met(value) if b.paper else None
        target_met = b.target.met(value) if b.target else None
        rows.append({
            "key": b.key, "claim": b.claim, "scenario": b.scenario, "metric": b.metric, "unit": b.unit,
            "flexible": flex, "rigid": rigid, "value": value, "ours": ours,
            "paper": _bound_text(b, b.paper),
            "paper_met": _verdict(paper_met) if b.paper else "",
            "target": _bound_text(b, b.target),
            "target_met": _verdict(target_met) if b.target else "",
            "note": note if value is None else "",
        })
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PaperFigure:
    """One of the paper's figures and how it is drawn from the runs.

    Attributes
    ----------
    figure : str
        The paper's label, ``"7a"``.
    scenario : str
        The scenario whose rigid and flexible runs it shows.
    plot : str
        ``"module:function"`` of the scenario's plot function (the one the ``run`` command uses),
        called as ``function(outcomes, title=...)`` with the outcomes rebuilt from the saved runs
        (:func:`studies.report.outcomes_for`); it returns a matplotlib Figure.
    stem : str
        File name without suffix, under ``figures/``.
    caption : str
        What it shows.
    panel : int or None
        None: the whole figure; an index: only that axes of the figure (the paper's sub-figure),
        cut out with its labels. The whole figure is then saved too, as ``combined``.
    combined : str
        File stem of the whole figure when ``panel`` is given.
    """

    figure: str
    scenario: str
    plot: str
    stem: str
    caption: str
    panel: int | None = None
    combined: str = ""


PAPER_FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure("7a", "line-slow", "studies.line:plot_lines", "fig7a_line_slow",
                "Fig. 7a: tracking the line with low speed (0.20 m in 2.0 s), rigid (r) vs flexible (f)"),
    PaperFigure("7b", "line-fast", "studies.line:plot_lines", "fig7b_line_fast",
                "Fig. 7b: tracking the line with high speed (0.20 m in 0.4 s), rigid (r) vs flexible (f)"),
    PaperFigure("8a", "known-surface", "studies.contact:plot_known", "fig8a_known_surface_force",
                "Fig. 8: interaction with a known surface, rigid (r) vs flexible (f)", 0, "fig8_known_surface"),
    PaperFigure("8b", "known-surface", "studies.contact:plot_known", "fig8b_known_surface_position",
                "Fig. 8: interaction with a known surface, rigid (r) vs flexible (f)", 1, "fig8_known_surface"),
    PaperFigure("9a", "unknown-surface", "studies.contact:plot_unknown", "fig9a_unknown_surface_force",
                "Fig. 9: interaction with an unknown surface, rigid (r) vs flexible (f)", 0, "fig9_unknown_surface"),
    PaperFigure("9b", "unknown-surface", "studies.contact:plot_unknown", "fig9b_unknown_surface_velocity",
                "Fig. 9: interaction with an unknown surface, rigid (r) vs flexible (f)", 1, "fig9_unknown_surface"),
)


def scenario_status(study: StudyConfig | None, table: pd.DataFrame,
                    scenarios: Sequence[str] = PAPER_SCENARIOS) -> dict[str, str]:
    """Why each of ``scenarios`` has no usable runs (``{name: reason}``; absent names are fine).

    Reasons: not registered (its module has not landed), not in this study, no ok run.
    """
    from studies.scenarios import available

    registered = set(available())
    in_study = set(study.scenarios()) if study is not None else set()
    ok = set()
    if not table.empty and "status" in table.columns:
        ok = set(table.loc[table["status"] == "ok", "scenario"])
    out = {}
    for name in scenarios:
        if name not in registered:
            out[name] = f"scenario {name!r} is not registered (its module, e.g. studies/contact.py, has not landed)"
        elif study is not None and name not in in_study and name not in ok:
            out[name] = f"scenario {name!r} is not part of this study"
        elif name not in ok:
            out[name] = f"no successful run of {name!r}"
    return out


def _resolve_plot(ref: str):
    from studies.runner import resolve_function

    return resolve_function(ref)


def draw_figures(out_dir: str | Path, table: pd.DataFrame, figures: Sequence[PaperFigure] = PAPER_FIGURES,
                 missing: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """Draw each figure from the saved runs; returns one record per figure.

    The plot function of a scenario is called once; sub-figures (``panel``) are cut out of that
    one figure, so every file shows the same numbers.

    Returns
    -------
    list of dict
        ``figure``, ``caption``, ``scenario``, ``files`` (paths written, empty if not drawn),
        ``combined`` (the whole figure's files, for a panel), ``controllers`` (those drawn),
        ``reason`` (why not drawn, or which controller's run is missing).
    """
    from fem_data.errors import ParameterError

    out_dir = Path(out_dir)
    missing = dict(missing or {})
    drawn: dict[tuple[str, str], Any] = {}  # (scenario, plot) -> (Figure, controllers) or the reason
    records = []
    for spec in figures:
        record: dict[str, Any] = {"figure": spec.figure, "caption": spec.caption, "scenario": spec.scenario,
                                  "files": [], "combined": [], "controllers": [], "reason": ""}
        records.append(record)
        key = (spec.scenario, spec.plot)
        if key not in drawn:
            if spec.scenario in missing:
                drawn[key] = missing[spec.scenario]
            else:
                outcomes = outcomes_for(out_dir, table, spec.scenario)
                if not outcomes:
                    drawn[key] = f"no successful run of {spec.scenario!r} with a time series"
                else:
                    try:
                        plot = _resolve_plot(spec.plot)
                    except ParameterError as err:
                        drawn[key] = f"plot function {spec.plot} not available ({err})"
                    else:
                        drawn[key] = (plot(outcomes, title=spec.caption), [oc.controller for oc in outcomes], {})
        entry = drawn[key]
        if isinstance(entry, str):
            record["reason"] = entry
            continue
        fig, controllers, saved = entry
        if spec.panel is None:
            record["files"] = [str(p) for p in save_figure(fig, out_dir / "figures" / spec.stem, close=False)]
        else:
            ax = fig.axes[spec.panel]
            title = ax.get_title()
            ax.set_title(f"Fig. {spec.figure}: {title}" if title else f"Fig. {spec.figure}")
            record["files"] = [str(p) for p in save_panel(fig, ax, out_dir / "figures" / spec.stem)]
            ax.set_title(title)
            if spec.combined and spec.combined not in saved:
                saved[spec.combined] = [str(p) for p in save_figure(fig, out_dir / "figures" / spec.combined,
                                                                    close=False)]
            record["combined"] = saved.get(spec.combined, [])
        record["controllers"] = controllers
        absent = [c for c in ("rigid", "flexible") if c not in controllers]
        if absent:
            record["reason"] = f"drawn without the {', '.join(absent)} run (failed or not in the study)"
    import matplotlib.pyplot as plt

    for entry in drawn.values():
        if not isinstance(entry, str):
            plt.close(entry[0])
    return records


def write_animations(out_dir: str | Path, table: pd.DataFrame, controller: str = "flexible",
                     max_frames: int = 60) -> list[dict[str, Any]]:
    """One GIF per scenario of the ``controller``'s run, from its saved time series (issue: pictures).

    The robot is rebuilt from the run's configuration, the wall of a contact scenario from its options.

    Returns
    -------
    list of dict
        ``scenario``, ``file`` (path or ""), ``frames``, ``reason`` (why not written).
    """
    from fem_data.parameters import load_robot
    from lambda_exu.animation import animate_result

    out_dir = Path(out_dir)
    records = []
    scenarios = list(dict.fromkeys(table["scenario"])) if len(table) else []
    for scenario in scenarios:
        record: dict[str, Any] = {"scenario": scenario, "file": "", "frames": 0, "reason": ""}
        records.append(record)
        rows = table[(table["scenario"] == scenario) & (table["controller"] == controller) & (table["status"] == "ok")]
        if not len(rows):
            record["reason"] = f"no successful {controller} run"
            continue
        row = rows.iloc[0]
        try:
            outcome = outcome_from_row(out_dir, row)
            if "coordinates" not in outcome.result.data:
                record["reason"] = "the run's time series has no coordinates"
                continue
            config = json.loads(row["config"]) if isinstance(row.get("config", ""), str) and row["config"] else {}
            robot = load_robot(None, config.get("robot") or None)
            wall = None
            if scenario in ("known-surface", "unknown-surface"):
                from studies.contact import _scenario_from_config, wall_for

                wall = wall_for(_scenario_from_config(scenario, config.get("scenario_options", {})), robot)[0]
            target = out_dir / "animations" / f"{scenario}_{controller}.gif"
            target.parent.mkdir(parents=True, exist_ok=True)
            info = animate_result(outcome.result, target, robot=robot, wall=wall, max_frames=max_frames,
                                  title=f"{scenario}, {controller} controller")
            record["file"], record["frames"] = str(target), int(info["frames"])
        except Exception as err:  # an animation must not cost the study its report
            record["reason"] = f"{type(err).__name__}: {err}"
    return records


# ---------------------------------------------------------------------------------------------
# tables and the summary
# ---------------------------------------------------------------------------------------------
_METRIC_DISPLAY = (  # column, header, scale
    ("rms_m", "rms (mm)", 1e3), ("max_m", "max (mm)", 1e3), ("osc_m", "osc (mm)", 1e3), ("nrmse", "NRMSE (%)", 100.0),
    ("position_nrmse", "position NRMSE (%)", 100.0), ("force_nrmse", "force NRMSE (%)", 100.0),
    ("force_accuracy", "force accuracy (%)", 100.0), ("velocity_accuracy", "velocity accuracy (%)", 100.0),
    ("velocity_accuracy_slide", "velocity accuracy, whole slide (%)", 100.0),
    ("contact_losses", "contact losses", 1.0), ("peak_force_n", "peak tool force (N)", 1.0),
    ("drive_force_rms_n", "drive force rms (N)", 1.0), ("drive_force_step_rms_n", "drive force step rms (N)", 1.0),
    ("peak_drive_force_n", "peak drive force (N)", 1.0), ("saturated_samples", "saturated samples", 1.0),
    ("tip_estimate_rms_m", "tip estimate rms (mm)", 1e3), ("wall_time_s", "wall (s)", 1.0),
)


def sensor_setting(table: pd.DataFrame) -> pd.Series:
    """Each row's sensor preset (``"ideal"`` where none was set: the robot's own, noise-free sensors)."""
    if "sensors" not in table.columns:
        return pd.Series("ideal", index=table.index, dtype=object)
    return table["sensors"].where(table["sensors"].notna() & (table["sensors"] != ""), "ideal").astype(str)


def plant_setting(table: pd.DataFrame) -> pd.Series:
    """Each row's plant formulation (``"ffrf"`` where none was set: the default plant)."""
    if "plant.formulation" not in table.columns:
        return pd.Series("ffrf", index=table.index, dtype=object)
    column = table["plant.formulation"]
    return column.where(column.notna() & (column != ""), "ffrf").astype(str)


def metrics_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per run: scenario, controller, sensors, plant, status and the paper's metrics in display units (mm, %, N, s)."""
    if table.empty:
        return pd.DataFrame(columns=["scenario", "controller", "sensors", "plant", "status"])
    out = table[["scenario", "controller"]].copy()
    out["sensors"] = sensor_setting(table)
    out["plant"] = plant_setting(table)
    out["status"] = table["status"]
    for column, header, scale in _METRIC_DISPLAY:
        name = column if column in table.columns else f"metric.{column}"
        if name in table.columns:
            out[header] = pd.to_numeric(table[name], errors="coerce") * scale
    out["error"] = table["error"] if "error" in table.columns else ""
    return out.reset_index(drop=True)


#: per scenario: the metrics the summary shows on both plants (column, header, scale)
_PLANT_METRICS = {
    "line-slow": (("nrmse", "NRMSE (%)", 100.0), ("rms_m", "rms (mm)", 1e3), ("max_m", "max (mm)", 1e3),
                  ("osc_m", "osc (mm)", 1e3), ("peak_drive_force_n", "peak drive force (N)", 1.0)),
    "line-fast": (("nrmse", "NRMSE (%)", 100.0), ("rms_m", "rms (mm)", 1e3), ("max_m", "max (mm)", 1e3),
                  ("osc_m", "osc (mm)", 1e3), ("peak_drive_force_n", "peak drive force (N)", 1.0)),
    "known-surface": (("force_nrmse", "force NRMSE (%)", 100.0), ("position_nrmse", "position NRMSE (%)", 100.0),
                      ("peak_drive_force_n", "peak drive force (N)", 1.0)),
    "unknown-surface": (("force_accuracy", "force accuracy (%)", 100.0),
                        ("velocity_accuracy_slide", "velocity accuracy, whole slide (%)", 100.0),
                        ("peak_drive_force_n", "peak drive force (N)", 1.0)),
}


def plant_comparison(table: pd.DataFrame) -> pd.DataFrame:
    """The noise-free runs' metrics on the FFRF and on the nonlinear plant, side by side.

    Parameters
    ----------
    table : pandas.DataFrame
        Results rows (``scenario``, ``controller``, ``status``, ``sensors``, ``plant.formulation``, metrics).

    Returns
    -------
    pandas.DataFrame
        One row per scenario, controller and metric (:data:`_PLANT_METRICS`) with both plants' runs:
        ``scenario, controller, metric`` (header with unit), ``ffrf``, ``nonlinear`` (display units; NaN for a
        failed run) and ``difference_pct`` (nonlinear over FFRF − 1, in %; for an accuracy of its error part
        1 − accuracy). Empty when no nonlinear run is in ``table``.
    """
    columns = ["scenario", "controller", "metric", "ffrf", "nonlinear", "difference_pct"]
    if table.empty:
        return pd.DataFrame(columns=columns)
    ideal = table[sensor_setting(table) == "ideal"]
    plant = plant_setting(ideal)
    rows = []
    for scenario, metrics_ in _PLANT_METRICS.items():
        for controller in ("flexible", "rigid"):
            runs = {}
            for name in ("ffrf", "nonlinear"):
                sel = ideal[(ideal["scenario"] == scenario) & (ideal["controller"] == controller) & (plant == name)]
                runs[name] = sel.iloc[0] if len(sel) else None
            if runs["nonlinear"] is None or runs["ffrf"] is None:
                continue
            for column, header, scale in metrics_:
                values = {}
                for name, run in runs.items():
                    cell = run.get(column, run.get(f"metric.{column}")) if run["status"] == "ok" else math.nan
                    values[name] = float(pd.to_numeric(cell, errors="coerce"))
                a, b = values["ffrf"], values["nonlinear"]
                if "accuracy" in column:
                    a, b = 1.0 - a, 1.0 - b
                diff = 100.0 * (b / a - 1.0) if math.isfinite(a) and math.isfinite(b) and a != 0 else math.nan
                rows.append({"scenario": scenario, "controller": controller, "metric": header,
                             "ffrf": values["ffrf"] * scale, "nonlinear": values["nonlinear"] * scale,
                             "difference_pct": diff})
    return pd.DataFrame(rows, columns=columns)


def _plant_lines(table: pd.DataFrame, bench: pd.DataFrame) -> list[str]:
    """The summary's section on the nonlinear plant (nothing when the study has no nonlinear run)."""
    comparison = plant_comparison(table)
    if comparison.empty:
        return []
    from studies.beyond import refinement_levels

    nonlinear = table[plant_setting(table) == "nonlinear"]
    mesh = ", ".join(sorted(set(refinement_levels(nonlinear, None)["level_label"].str.replace("el.", "elements"))))
    lines = ["## The nonlinear plant beside the FFRF plant", "",
             "The same noise-free runs on the geometrically nonlinear plant (`plant.formulation = \"nonlinear\"`: both "
             f"links as geometrically exact beams, {mesh}; docs/decisions/110 and 111) beside the 11-DOF FFRF plant. "
             "difference: nonlinear over FFRF − 1 (accuracies: of their error part 1 − accuracy).", ""]
    if "paper_met_nonlinear" in bench:
        vals = bench.loc[bench["paper_met_nonlinear"] != "", "paper_met_nonlinear"]
        tvals = bench.loc[bench["target_met_nonlinear"] != "", "target_met_nonlinear"]
        lines += [f"On the nonlinear plant the paper's claims: {int((vals == 'met').sum())} met, "
                  f"{int((vals == 'not met').sum())} not met, {int((vals == 'not measured').sum())} not measured "
                  f"(of {len(vals)}); our targets: {int((tvals == 'met').sum())} met, "
                  f"{int((tvals == 'not met').sum())} not met, {int((tvals == 'not measured').sum())} not measured "
                  f"(of {len(tvals)}).", ""]
        changed = bench[(bench["paper_met_nonlinear"] != bench["paper_met"])
                        | (bench["target_met_nonlinear"] != bench["target_met"])]
        def verdicts(paper: str, ours: str) -> str:
            return "; ".join(f"{who}: {v}" for who, v in (("paper's claim", paper), ("our target", ours)) if v)

        for _, b in changed.iterrows():
            lines.append(f"- verdict differs: {b['claim']}: FFRF {b['ours']} "
                         f"({verdicts(b['paper_met'], b['target_met'])}), nonlinear {b['ours_nonlinear']} "
                         f"({verdicts(b['paper_met_nonlinear'], b['target_met_nonlinear'])})")
        if len(changed):
            lines.append("")
    shown = comparison.rename(columns={"ffrf": "FFRF", "difference_pct": "difference (%)"})
    lines += [markdown_table(shown, digits=4), ""]
    return lines


def _summary(study: StudyConfig | None, table: pd.DataFrame, bench: pd.DataFrame, figures: list[dict[str, Any]],
             missing: Mapping[str, str], run_info: Mapping[str, Any], ablation: Sequence[Path] = ()) -> str:
    from studies.runner import package_versions

    versions = package_versions()
    n_ok = int((table["status"] == "ok").sum()) if not table.empty else 0
    n_all = len(table)
    lines = ["# The paper study: Section 5 of Ansarieshlaghi & Eberhard, reproduced with lambda_exu", ""]
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    wall = run_info.get("wall_time_s")
    backend = run_info.get("backend")
    how = ""
    counts = run_info.get("counts") or {}
    if counts and counts.get("skipped") == counts.get("total"):
        how = "; all runs were already done, this report was remade from the saved files"
    elif wall is not None:
        how = f"; study wall time {float(wall):.1f} s"
        if backend:
            how += f" ({backend}{', ' + str(run_info.get('workers')) + ' workers' if run_info.get('workers') else ''})"
        if counts.get("skipped"):
            how += f", {counts['skipped']} runs already done before"
    run_wall = pd.to_numeric(table.get("wall_time_s", pd.Series(dtype=float)), errors="coerce").sum()
    lines.append(f"Made {when} with exudyn {versions.get('exudyn', '?')}, "
                 f"lambda-exu {versions.get('lambda-exu', '?')}: {n_ok} of {n_all} runs ok, "
                 f"{run_wall:.1f} s of run time in the workers{how}.")
    ran = sorted(set(table["scenario"])) if not table.empty else []
    lines.append(f"Scenarios run: {', '.join(ran) if ran else 'none'}.")
    if missing:
        lines.append("")
        lines.append("**Missing:** " + "; ".join(f"{k}: {v}" for k, v in missing.items())
                     + ". Their figures and benchmarks are not produced; nothing is filled in for them.")
    lines.append("")

    def count(col: str) -> str:
        vals = bench.loc[bench[col] != "", col]
        return (f"{int((vals == 'met').sum())} met, {int((vals == 'not met').sum())} not met, "
                f"{int((vals == 'not measured').sum())} not measured (of {len(vals)})")

    lines += ["## Verdict", "", f"- The paper's claims: {count('paper_met')}.",
              f"- Our targets: {count('target_met')}."]
    if "paper_met_realistic" in bench:
        lines += [f"- With realistic sensors (the same runs, the realistic preset): the paper's claims "
                  f"{count('paper_met_realistic')}; our targets {count('target_met_realistic')}."]
    lines.append("")
    for title, verdict in (("Met", "met"), ("Not met", "not met")):
        sel = bench[(bench["paper_met"] == verdict) | (bench["target_met"] == verdict)]
        if sel.empty:
            continue
        lines.append(f"**{title}:**")
        for _, b in sel.iterrows():
            bounds = []
            if b["paper_met"] == verdict:
                bounds.append(f"paper: {b['paper']}")
            if b["target_met"] == verdict:
                bounds.append(f"ours: {b['target']}")
            lines.append(f"- {b['claim']}: {b['ours']} ({'; '.join(bounds)})")
        lines.append("")
    if "paper_met_realistic" in bench:
        sel = bench[(bench["paper_met_realistic"] == "not met") | (bench["target_met_realistic"] == "not met")]
        if not sel.empty:
            lines.append("**Not met with realistic sensors:**")
            lines += [f"- {b['claim']}: {b['ours_realistic']}" for _, b in sel.iterrows()]
            lines.append("")
    unmeasured = bench[(bench["paper_met"] == "not measured") | (bench["target_met"] == "not measured")]
    if not unmeasured.empty:
        lines.append("**Not measured** (no number, so no verdict):")
        for note, group in unmeasured.groupby("note", sort=False):
            lines.append(f"- {'; '.join(group['claim'])} — because {note}")
        lines.append("")
    from studies.ablation import paper_summary_lines  # what the claims depend on (the ablation study)

    lines += paper_summary_lines(ablation)
    lines += _plant_lines(table, bench)
    lines += ["## Metrics per run", "", markdown_table(metrics_table(table).drop(columns=["error"], errors="ignore"),
                                                       digits=3), ""]
    lines += ["## Figures", ""]
    for rec in figures:
        if rec["files"]:
            names = ", ".join(Path(f).name for f in rec["files"])
            extra = f" — {rec['reason']}" if rec["reason"] else ""
            lines.append(f"- {rec['figure']}: `figures/` {names}{extra}")
        else:
            lines.append(f"- {rec['figure']}: not produced — {rec['reason']}")
    lines += ["", "Full tables: `benchmarks.md` / `benchmarks.csv` (paper and targets beside ours), "
                  "`metrics.md` / `metrics.csv`; raw results: `results.csv`, time series: `runs/*.npz`.", ""]
    return "\n".join(lines)


def report(study: StudyConfig | None, out_dir: str | Path, run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The paper study's report step: figures, tables and the summary, from the saved runs.

    Parameters
    ----------
    study : StudyConfig or None
        The study that was run (its rows are selected by configuration hash); None: every row of
        ``out_dir/results.csv``.
    out_dir : str or Path
        The study's output directory.
    run_info : mapping, optional
        ``wall_time_s``, ``backend``, ``workers``, ``counts`` (``total``, ``ok``, ``failed``,
        ``skipped``) of the study command, quoted in the summary.

    Returns
    -------
    dict
        ``files`` (every path written), ``figures`` (see :func:`draw_figures`), ``missing``
        (scenario: reason), ``benchmarks`` (counts of met / not met / not measured for
        ``paper`` and ``target``, and ``paper_nonlinear``, ``target_nonlinear`` when the study has
        nonlinear-plant runs), ``summary`` (path of summary.md).
    """
    import matplotlib

    matplotlib.use("Agg")
    out_dir = Path(out_dir)
    run_info = dict(run_info or {})
    table = study_results(out_dir, study)
    setting, plant = sensor_setting(table), plant_setting(table)
    # the paper's setting (noise-free, the FFRF plant): the figures, the animations and the verdict
    ideal = table[(setting == "ideal") & (plant == "ffrf")]
    missing = scenario_status(study, ideal)
    figures = draw_figures(out_dir, ideal, missing=missing)
    animations = write_animations(out_dir, ideal)
    bench = evaluate_benchmarks(ideal, missing=missing)
    for suffix, rows in (("realistic", table[(setting == "realistic") & (plant == "ffrf")]),
                         ("nonlinear", table[(setting == "ideal") & (plant == "nonlinear")])):
        if not rows.empty:
            other = evaluate_benchmarks(rows, missing=scenario_status(study, rows))
            for column in ("ours", "value", "paper_met", "target_met"):
                bench[f"{column}_{suffix}"] = other[column].to_numpy()
    files = list(dict.fromkeys(f for rec in figures for f in (*rec["files"], *rec["combined"])))
    files += [rec["file"] for rec in animations if rec["file"]]
    note = ("paper / target: bounds on the flexible-model controller's value (advantage rows: > 0 means flexible "
            "better than rigid; gap rows: advantage on line-fast minus advantage on line-slow). "
            "Values from ground truth of the 11-DOF FFRF plant.")
    bench.to_csv(out_dir / "benchmarks.csv", index=False)
    columns = ["claim", "ours", "paper", "paper_met", "target", "target_met"]
    if "ours_realistic" in bench:
        columns += ["ours_realistic", "paper_met_realistic", "target_met_realistic"]
        note += (" *_realistic: the same runs with the realistic sensor preset (fem_data.parameters.SENSOR_PRESETS; "
                 "seeded noise), the noise-free columns are the paper's setting.")
    if "ours_nonlinear" in bench:
        columns += ["ours_nonlinear", "paper_met_nonlinear", "target_met_nonlinear"]
        note += (" *_nonlinear: the noise-free runs on the geometrically nonlinear plant (plant.formulation = "
                 "\"nonlinear\", lambda_exu.nonlinear).")
    shown = bench[columns + ["note"]]
    (out_dir / "benchmarks.md").write_text("# Benchmarks: the paper and our targets beside our numbers\n\n"
                                           + markdown_table(shown) + f"\n{note}\n", encoding="utf-8")
    files += [str(out_dir / "benchmarks.csv"), str(out_dir / "benchmarks.md")]
    files += [str(p) for p in write_table(metrics_table(table), out_dir / "metrics",
                                          title="Metrics per run (display units)")]
    summary = out_dir / "summary.md"
    ablation = (out_dir / "ablation_needs.csv", out_dir.parent / "ablation")  # an ablation study's table, if any
    summary.write_text(_summary(study, table, bench, figures, missing, run_info, ablation), encoding="utf-8")
    files.append(str(summary))

    def counts(col: str) -> dict[str, int]:
        vals = bench.loc[bench[col] != "", col]
        return {v: int((vals == v).sum()) for v in ("met", "not met", "not measured")}

    result = {"files": files, "figures": figures, "animations": animations, "missing": missing,
              "summary": str(summary),
              "benchmarks": {"paper": counts("paper_met"), "target": counts("target_met")}}
    if "paper_met_nonlinear" in bench:
        result["benchmarks"].update(paper_nonlinear=counts("paper_met_nonlinear"),
                                    target_nonlinear=counts("target_met_nonlinear"))
    (out_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    result["files"].append(str(out_dir / "report.json"))
    return result
