"""Report of the robot zoo (``studies/zoo.toml``, issue 17): both controllers on robot variants, plant and
controller built from the same changed robot, the four scenarios of the paper.

:data:`ZOO_PARAMETERS` names what a variant changes; :func:`variant_label` gives each run's variant in words
(from its robot columns); :func:`zoo_table` is one row per run: the variant, the scenario, the plant (``ffrf``,
the default 11-DOF plant, or ``nonlinear``: the lines run again on the geometrically nonlinear plant with the
flexible model's second-order geometry, decision 504), the controller, the status (``ok``, ``refused``: the
line's drive need exceeds 80 % of a drive's limit and the scenario refused it before the run, ``failed``), the
scenario's headline metric (:data:`HEADLINE`), the residual oscillation (lines), the contact scenarios' second
metric (``second_pct``: known surface position NRMSE, unknown surface whole-slide velocity accuracy, in %), the
peak drive force, the saturated samples, the line's duration as run and its planned drive need, our targets for
the flexible controller (:data:`TARGETS`, :data:`SECOND_TARGETS`) with met / not met, and the reason of a
refusal or a failure.
:func:`report` writes ``zoo_table.{md,csv}``, ``figures/zoo.{png,pdf}`` and ``report.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from studies.beyond import _CONTROLLER_COLORS, _empty_result, _finish, _num, _plt
from studies.config import StudyConfig
from studies.paper import plant_setting
from studies.report import study_results

__all__ = ["ZOO_PARAMETERS", "HEADLINE", "TARGETS", "SECOND_TARGETS", "NOMINAL", "variant_label", "zoo_table",
           "report"]

#: the robot parameters a variant changes: (column, label, unit, display scale)
ZOO_PARAMETERS = (
    ("robot.long_link.length", "long link", "m", 1.0),
    ("robot.long_link.section.thickness", "thickness", "mm", 1e3),
    ("robot.end_effector.mass", "end-effector", "kg", 1.0),
    ("robot.slider1.mass", "carriages", "kg", 1.0),
    ("robot.tool.stiffness", "tool k", "N/m", 1.0),
)

#: the default robot's values of :data:`ZOO_PARAMETERS` and of joint C (m from A)
NOMINAL = {"robot.long_link.length": 0.7, "robot.long_link.section.thickness": 1.5e-3,
           "robot.end_effector.mass": 0.25, "robot.slider1.mass": 3.0, "robot.tool.stiffness": 100.0,
           "robot.joint_c.position_on_long": 0.35}

#: headline metric per scenario: (column, name in the table, display scale)
HEADLINE = {
    "line-slow": ("nrmse", "NRMSE %", 100.0),
    "line-fast": ("nrmse", "NRMSE %", 100.0),
    "known-surface": ("force_nrmse", "force NRMSE %", 100.0),
    "unknown-surface": ("force_error", "force error % (1 - accuracy)", 100.0),
}

#: our targets for the flexible controller per scenario (issue 17, SI; the headline metric, and for the lines
#: osc, in contact the second metric of :data:`SECOND_TARGETS`), all with no saturated sample and, in contact, no
#: contact loss: line-slow NRMSE <= 0.05 %, line-fast <= 0.5 %, osc <= 1 mm; known surface force NRMSE <= 2 % and
#: position NRMSE <= 1 %; unknown surface force accuracy >= 99 % (force error <= 1 %) and whole-slide velocity
#: accuracy >= 95 %
TARGETS = {"line-slow": 5e-4, "line-fast": 5e-3, "known-surface": 0.02, "unknown-surface": 0.01}
OSC_TARGET = 1e-3
#: the contact scenarios' second target: (column, bound, "max" | "min"): known surface position NRMSE <= 1 %,
#: unknown surface whole-slide velocity accuracy >= 95 %
SECOND_TARGETS = {"known-surface": ("position_nrmse", 0.01, "max"),
                  "unknown-surface": ("velocity_accuracy_slide", 0.95, "min")}


def _differs(a: float, b: float) -> bool:
    return not (math.isnan(a) or abs(a - b) <= 1e-9 * max(abs(b), 1e-300))


def variant_label(row: Mapping[str, Any]) -> str:
    """The variant of a run in words (``"nominal"``, ``"long link 0.595 m (-15 %), C at 0.35 m"``, ...)."""
    parts = []
    for column, label, unit, scale in ZOO_PARAMETERS:
        value = float(row.get(column, NOMINAL[column]))
        nominal = NOMINAL[column]
        if _differs(value, nominal):
            text = f"{label} {value * scale:.4g} {unit} ({100 * (value / nominal - 1):+.0f} %)"
            if column == "robot.long_link.length":
                c = float(row.get("robot.joint_c.position_on_long", NOMINAL["robot.joint_c.position_on_long"]))
                text += ", C at middle" if abs(c - value / 2) < 1e-9 else f", C at {c:.3g} m"
            parts.append(text)
    c = float(row.get("robot.joint_c.position_on_long", NOMINAL["robot.joint_c.position_on_long"]))
    if not parts and _differs(c, NOMINAL["robot.joint_c.position_on_long"]):
        parts.append(f"C at {c:.3g} m")
    return "; ".join(parts) or "nominal"


def _status(table: pd.DataFrame) -> pd.Series:
    error = table.get("error", pd.Series("", index=table.index)).fillna("").astype(str)
    refused = (table["status"] != "ok") & error.str.startswith("TrajectoryError")
    return pd.Series(np.where(table["status"] == "ok", "ok", np.where(refused, "refused", "failed")),
                     index=table.index)


def zoo_table(table: pd.DataFrame) -> pd.DataFrame:
    """One row per run of a zoo study's results (module docstring); metrics in display units."""
    status = _status(table)
    headline = pd.Series(np.nan, index=table.index)
    name = pd.Series("", index=table.index)
    target = pd.Series(np.nan, index=table.index)
    force_error = 1.0 - _num(table, "force_accuracy")
    for scenario, (column, label, scale) in HEADLINE.items():
        sel = table["scenario"] == scenario
        values = force_error if column == "force_error" else _num(table, column)
        headline[sel] = values[sel] * scale
        name[sel] = label
        target[sel] = TARGETS[scenario] * scale
    osc = _num(table, "osc_m")
    saturated = _num(table, "saturated_samples")
    losses = _num(table, "contact_losses")
    line = table["scenario"].str.startswith("line")
    met = (status == "ok") & (headline <= target) & (saturated.fillna(0) == 0)
    met &= ~line | (osc <= OSC_TARGET)
    met &= line | (losses.fillna(0) == 0)
    second = pd.Series(np.nan, index=table.index)
    for scenario, (column, bound, kind) in SECOND_TARGETS.items():
        sel = table["scenario"] == scenario
        values = _num(table, column)
        second[sel] = values[sel] * 100.0
        ok = (values <= bound) if kind == "max" else (values >= bound)
        met &= ~sel | ok
    verdict = np.where(status == "refused", "refused", np.where(status != "ok", "failed",
                                                                  np.where(met, "met", "not met")))
    verdict = np.where(table["controller"] == "flexible", verdict, "")
    error = table.get("error", pd.Series("", index=table.index)).fillna("").astype(str)
    return pd.DataFrame({
        "variant": [variant_label(r) for _, r in table.iterrows()], "scenario": table["scenario"],
        "plant": plant_setting(table), "controller": table["controller"], "status": status, "metric": name,
        "value": headline,
        "osc_mm": osc * 1e3, "second_pct": second, "peak_drive_force_n": _num(table, "peak_drive_force_n"),
        "saturated_samples": saturated, "contact_losses": losses, "duration_s": _num(table, "duration_s"),
        "drive_need_n": _num(table, "drive_need_n"), "drive_allowed_n": _num(table, "drive_allowed_n"),
        "target": target, "flexible_target": verdict,
        "reason": error.str.replace(r"\s+", " ", regex=True)}).reset_index(drop=True)


def _figure(data: pd.DataFrame, title: str):
    plt = _plt()
    variants = list(dict.fromkeys(data["variant"]))
    x = {v: i for i, v in enumerate(variants)}
    scenarios = list(HEADLINE)
    fig, axes = plt.subplots(len(scenarios) + 1, 1, figsize=(13, 3.0 * (len(scenarios) + 1)), sharex=True)
    for ax, scenario in zip(axes, scenarios, strict=False):
        sub = data[data["scenario"] == scenario]
        groups = list(sub.groupby(["plant", "controller"], sort=False))
        for k, ((plant, controller), group) in enumerate(groups):
            color = _CONTROLLER_COLORS.get(controller, "k")
            xs = np.array([x[v] for v in group["variant"]]) + (k - 0.5 * (len(groups) - 1)) * 0.2
            ok = (group["status"] == "ok").to_numpy()
            name = controller if plant == "ffrf" else f"{controller}, {plant} plant"
            ax.semilogy(xs[ok], group["value"].to_numpy()[ok], "o" if plant == "ffrf" else "^", color=color,
                        mfc=None if plant == "ffrf" else "none", label=name)
            sat = ok & (group["saturated_samples"].fillna(0).to_numpy() > 0)
            ax.semilogy(xs[sat], group["value"].to_numpy()[sat], "s", mfc="none", ms=10, color=color,
                        label=f"{name}: saturated" if sat.any() else None)
            for xi, st in zip(xs[~ok], group["status"].to_numpy()[~ok], strict=True):
                ax.text(xi, 0.02, "R" if st == "refused" else "×", color=color, ha="center",
                        transform=ax.get_xaxis_transform(), fontsize=10, fontweight="bold")
        ax.axhline(TARGETS[scenario] * HEADLINE[scenario][2], color="0.4", ls="--", lw=1, label="target")
        ax.set_ylabel(f"{scenario}\n{HEADLINE[scenario][1]}", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    ax = axes[-1]
    for k, scenario in enumerate(scenarios):
        sub = data[(data["scenario"] == scenario) & (data["controller"] == "flexible") & (data["status"] == "ok")
                   & (data["plant"] == "ffrf")]
        ax.plot(np.array([x[v] for v in sub["variant"]]) + (k - 1.5) * 0.15, sub["peak_drive_force_n"], "o",
                label=f"flexible, {scenario}")
    ax.axhline(120.0, color="0.4", ls="--", lw=1, label="80 % of the 150 N limit")
    ax.set_ylabel("peak drive force in N", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", ncol=3)
    ax.set_xticks(range(len(variants)))
    ax.set_xticklabels(variants, rotation=60, ha="right", fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def report(study: StudyConfig, out_dir: str | Path, run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Write ``zoo_table.{md,csv}``, ``figures/zoo.{png,pdf}`` and ``report.json`` from the study's results."""
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    if table.empty:
        return _empty_result(out_dir, "no runs in results.csv")
    data = zoo_table(table)
    flex = data[data["controller"] == "flexible"]
    counts = {k: int((flex["flexible_target"] == k).sum()) for k in ("met", "not met", "refused", "failed")}
    by_plant = {plant: {k: int((group["flexible_target"] == k).sum()) for k in ("met", "not met", "refused", "failed")}
                for plant, group in flex.groupby("plant", sort=False)}
    fig = _figure(data, f"{study.name}: robot variants (plant = controller model), headline metric per scenario "
                        "(R: refused before the run, ×: failed, open square: saturated drives)")
    title = ("Robot zoo: the controllers on robot variants, plant and model from the same robot\n\n"
             f"Flexible controller against our targets, {len(flex)} runs: " +
             ", ".join(f"{v} {k}" for k, v in counts.items()) +
             " (" + "; ".join(f"{plant} plant: " + ", ".join(f"{v} {k}" for k, v in c.items())
                              for plant, c in by_plant.items()) + ")"
             ". The nonlinear plant's rows: the lines again on the geometrically exact plant, the flexible model "
             "with the bent link's second-order geometry (decision 504). Targets: line-slow NRMSE <= 0.05 %, "
             "line-fast <= 0.5 %, osc <= 1 mm; known surface force NRMSE "
             "<= 2 %, position NRMSE <= 1 % (second_pct); unknown surface force accuracy >= 99 %, whole-slide "
             "velocity accuracy >= 95 % (second_pct); no saturated sample, no contact loss. A refused line "
             "needs more than 80 % of a drive's limit (drive_need_n > drive_allowed_n).")
    return _finish(study, out_dir, fig, data, title,
                   {"flexible_targets": counts, "flexible_targets_by_plant": by_plant})
