"""The ablation study (``studies/ablation.toml``, issue 16): what the paper's numbers depend on.

Starting from the paper's flexible-model controller as printed (preset ``flexible-paper``: only the changes
without which it cannot run at all), our departures (:data:`control.factories.DEPARTURES`) are added one at a
time in their stated order up to today's default (``flexible``), and, separately, each is removed from the
default on its own (``flexible-no-<key>``); the rigid-model controller likewise where a departure applies to it.
Every variant runs on the paper study's four scenarios, noise-free.

The report (:func:`report`) works from the study directory only and writes

* ``ablation_table.{csv,md}``: one row per variant and scenario: the variant, the departure it adds or
  removes, the controller preset, the status and, for a failed run, the time it failed at and the error,
  the scenario's metrics and the control effort; ``same_as``: an earlier variant with exactly the same
  metrics on that scenario (a departure that does not apply to the task gives the identical run);
* ``ablation_claims.{csv,md}``: the paper's 18 claims of Section 5 (:data:`studies.paper.BENCHMARKS`) per
  flexible variant, each variant compared with the rigid-model controller that has the same departures;
* ``ablation_needs.{csv,md}``: per claim, whether the as-printed controller meets it, the step of the
  chain from which on it is met, and the departures whose removal from the default breaks it;
* ``figures/ablation.{png,pdf}``: the headline metric per variant on each scenario, the paper's bound
  drawn, failed variants marked with their failure time.

:func:`paper_summary_lines` gives the paper study's summary its paragraph on this (from an
``ablation_needs.csv`` if one is found, else from :data:`MEASURED`).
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

from control.factories import DEPARTURES, PRESETS
from studies.config import StudyConfig
from studies.report import save_figure, study_results, write_table

__all__ = ["Variant", "VARIANTS", "variant_of", "rigid_counterpart", "HEADLINE", "MEASURED",
           "ablation_table", "claims_table", "needs_table", "report", "paper_summary_lines"]

SCENARIOS = ("line-slow", "line-fast", "known-surface", "unknown-surface")


@dataclass(frozen=True)
class Variant:
    """One variant of the ablation: a named controller preset.

    Attributes
    ----------
    name : str
        The variant (``"paper-as-printed"``, ``"paper+3-dynamic-inverse"``, ``"default-no-kalman"``, ...).
    controller : str
        The registered preset it runs (``"flexible-paper"``, ...).
    group : {"as printed", "added", "removed", "rigid"}
    change : str
        The departure it adds (``+``) or removes (``−``) relative to the variant before it, in words.
    """

    name: str
    controller: str
    group: str
    change: str

    @property
    def model(self) -> str:
        """``"flexible"`` or ``"rigid"``."""
        return PRESETS[self.controller][0] if self.controller in PRESETS else self.controller

    @property
    def off(self) -> tuple[str, ...]:
        """The departures switched off (the paper's choice) in this variant."""
        return tuple(PRESETS[self.controller][1]) if self.controller in PRESETS else ()


def _variants() -> tuple[Variant, ...]:
    out = [Variant("paper-as-printed", "flexible-paper", "as printed",
                   "the paper's flexible controller; only the fixes it cannot run without"),
           Variant("paper-printed-sign", "flexible-printed", "as printed",
                   "as printed, also the printed sign of eq. (10)")]
    n = len(DEPARTURES)
    for k, dep in enumerate(DEPARTURES, start=1):
        name, ctrl = (f"paper+{k}-{dep.key}", f"flexible-paper+{k}-{dep.key}") if k < n else ("default", "flexible")
        out.append(Variant(name, ctrl, "added", f"+ {dep.title}"))
    for dep in DEPARTURES:
        out.append(Variant(f"default-no-{dep.key}", f"flexible-no-{dep.key}", "removed", f"− {dep.title}"))
    rigid = [d for d in DEPARTURES if d.rigid]
    out.append(Variant("rigid-paper-as-printed", "rigid-paper", "rigid", "the paper's rigid controller"))
    out.append(Variant(f"rigid-paper+1-{rigid[0].key}", f"rigid-paper+1-{rigid[0].key}", "rigid",
                       f"+ {rigid[0].title}"))
    out.append(Variant("rigid-default", "rigid", "rigid", "today's rigid controller"))
    out += [Variant(f"rigid-default-no-{d.key}", f"rigid-no-{d.key}", "rigid", f"− {d.title}") for d in rigid]
    return tuple(out)


#: the variants, in the order of the table (the study TOML runs their controllers)
VARIANTS: tuple[Variant, ...] = _variants()
_BY_CONTROLLER = {v.controller: v for v in VARIANTS}

#: scenario: (metric column, label, display scale, the paper's bound in display units, lower is better)
HEADLINE: dict[str, tuple[str, str, float, float, bool]] = {
    "line-slow": ("nrmse", "line-slow: position NRMSE in %", 100.0, 1.0, True),
    "line-fast": ("nrmse", "line-fast: position NRMSE in %", 100.0, 1.0, True),
    "known-surface": ("force_nrmse", "known surface: force NRMSE in %", 100.0, 5.0, True),
    "unknown-surface": ("force_accuracy", "unknown surface: 100 % − force accuracy, in %", 100.0, 1.0, False),
}

_METRICS = ("nrmse", "rms_m", "max_m", "osc_m", "position_nrmse", "force_nrmse", "force_accuracy",
            "velocity_accuracy_slide", "contact_losses", "drive_force_rms_n", "drive_force_step_rms_n",
            "peak_drive_force_n", "saturated_samples")


def variant_of(controller: str) -> Variant | None:
    """The variant that runs ``controller`` (None: not one of :data:`VARIANTS`)."""
    return _BY_CONTROLLER.get(controller)


def rigid_counterpart(variant: Variant) -> str:
    """The rigid-model preset with the same departures (of those that apply to the rigid model) as ``variant``."""
    off = {k for k in variant.off if any(d.key == k and d.rigid for d in DEPARTURES)}
    for name, (kind, keys, sign) in PRESETS.items():
        if kind == "rigid" and not sign and set(keys) == off and name in _BY_CONTROLLER:
            return name
    return "rigid"


def _num(table: pd.DataFrame, column: str) -> pd.Series:
    name = column if column in table.columns else f"metric.{column}"
    if name not in table.columns:
        return pd.Series(np.nan, index=table.index, dtype=float)
    return pd.to_numeric(table[name], errors="coerce")


def failure_cause(error: Any) -> str:
    """A failed run's cause in a few words, from its error message."""
    if not isinstance(error, str) or not error:
        return ""
    if "left the rail" in error:
        return "a carriage left the rail"
    if "joint C is unreachable" in error:
        return "joint C unreachable (s2 − s1 out of its range)"
    text = error.replace("SimulationError: simulation failed ", "").replace("\n", " ")
    return text if len(text) <= 80 else text[:79] + "…"


def ablation_table(table: pd.DataFrame) -> pd.DataFrame:
    """One row per variant and scenario of a study's results (:func:`studies.report.study_results`), in the
    order of :data:`VARIANTS` and :data:`SCENARIOS`; rows of controllers that are no variant are left out.

    Columns: ``variant, group, change, scenario, controller, model, status, failed_at_s, cause``
    (:func:`failure_cause`), ``error`` (the runner's message), ``headline``
    (the scenario's headline metric, :data:`HEADLINE`), ``headline_value`` (SI), every metric of
    ``_METRICS`` (SI; NaN where the scenario has none or the run failed) and ``same_as`` (the first earlier
    variant whose metrics on this scenario are all exactly equal).
    """
    rows = []
    data = table.copy()
    for column in _METRICS:
        data[column] = _num(data, column)
    for variant in VARIANTS:
        for scenario in SCENARIOS:
            sel = data[(data["controller"] == variant.controller) & (data["scenario"] == scenario)]
            if sel.empty:
                continue
            r = sel.iloc[-1]
            ok = r["status"] == "ok"
            metric = HEADLINE[scenario][0]
            failed_at = pd.to_numeric(pd.Series([r.get("failed_at_s")]), errors="coerce").iloc[0]
            row = {"variant": variant.name, "group": variant.group, "change": variant.change, "scenario": scenario,
                   "controller": variant.controller, "model": variant.model, "status": r["status"],
                   "failed_at_s": float(failed_at) if not ok else math.nan,
                   "cause": "" if ok else failure_cause(r.get("error", "")),
                   "error": "" if ok else str(r.get("error", "")),
                   "headline": metric, "headline_value": float(r[metric]) if ok else math.nan}
            row.update({m: (float(r[m]) if ok or m.startswith(("drive_", "peak_", "saturated")) else math.nan)
                        for m in _METRICS})
            rows.append(row)
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    same = []
    for i, row in out.iterrows():
        earlier = out.iloc[:i]
        earlier = earlier[(earlier["scenario"] == row["scenario"]) & (earlier["status"] == "ok")
                          & (earlier["model"] == row["model"])]
        match = ""
        if row["status"] == "ok":
            values = row[list(_METRICS)].to_numpy(dtype=float)
            for _, e in earlier.iterrows():
                other = e[list(_METRICS)].to_numpy(dtype=float)
                if np.array_equal(values, other, equal_nan=True):
                    match = e["variant"]
                    break
        same.append(match)
    out["same_as"] = same
    return out


def claims_table(table: pd.DataFrame) -> pd.DataFrame:
    """The paper's claims (:data:`studies.paper.BENCHMARKS`, their ``paper`` bound) per flexible variant:
    ``key, claim`` and one column per variant (``met``, ``not met``, ``not met (run failed)``: the variant's
    run of the claim's scenario failed, ``not measured``), the variant's runs as the flexible controller and
    :func:`rigid_counterpart`'s as the rigid one."""
    from studies.paper import BENCHMARKS, evaluate_benchmarks

    claims = [b for b in BENCHMARKS if b.paper is not None]
    out = pd.DataFrame({"key": [b.key for b in claims], "claim": [b.claim for b in claims]})
    for variant in VARIANTS:
        if variant.model != "flexible":
            continue
        flex = table[table["controller"] == variant.controller]
        if flex.empty:
            continue
        rigid = table[table["controller"] == rigid_counterpart(variant)]
        both = pd.concat([flex.assign(controller="flexible"), rigid.assign(controller="rigid")])
        bench = evaluate_benchmarks(both, claims).set_index("key")
        failed = set(flex.loc[flex["status"] != "ok", "scenario"])
        out[variant.name] = ["not met (run failed)" if bench.loc[b.key, "paper_met"] == "not measured"
                             and failed & set(b.scenarios) else bench.loc[b.key, "paper_met"] for b in claims]
    return out


def needs_table(claims: pd.DataFrame) -> pd.DataFrame:
    """Per claim: ``as_printed`` (its verdict for paper-as-printed), ``default``, ``met_from`` (the first
    variant of the add chain from which on every later one meets it; "" if the default does not),
    ``broken_by_removing`` (the departures whose removal from the default leaves it not met)."""
    chain = [v.name for v in VARIANTS if v.group in ("as printed", "added") and v.name != "paper-printed-sign"
             and v.name in claims]
    removed = [v for v in VARIANTS if v.group == "removed" and v.name in claims]
    rows = []
    for _, c in claims.iterrows():
        met_from = ""
        for i in range(len(chain)):
            if all(c[name] == "met" for name in chain[i:]):
                met_from = chain[i]
                break
        broken = [v.name.removeprefix("default-no-") for v in removed if c[v.name] != "met"]
        rows.append({"key": c["key"], "claim": c["claim"],
                     "as_printed": c.get("paper-as-printed", ""), "default": c.get("default", ""),
                     "met_from": met_from, "broken_by_removing": ", ".join(broken)})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# figure and report
# ---------------------------------------------------------------------------------------------
def _figure(rows: pd.DataFrame, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [v.name for v in VARIANTS if v.name in set(rows["variant"])]
    groups = {v.name: v.group for v in VARIANTS}
    colors = {"as printed": "tab:purple", "added": "tab:blue", "removed": "tab:orange", "rigid": "tab:red"}
    fig, axes = plt.subplots(1, 4, figsize=(18, 0.28 * len(names) + 2.0), sharey=True)
    y = {name: i for i, name in enumerate(names)}
    for ax, scenario in zip(axes, SCENARIOS, strict=True):
        metric, label, scale, bound, lower = HEADLINE[scenario]
        sel = rows[rows["scenario"] == scenario]
        ok = sel[sel["status"] == "ok"]
        vals = ok["headline_value"] * scale if lower else (1.0 - ok["headline_value"]) * scale
        vals = vals.clip(lower=1e-4)
        ax.barh([y[v] for v in ok["variant"]], vals, color=[colors[groups[v]] for v in ok["variant"]], height=0.7)
        ax.set_xscale("log")
        ax.axvline(bound, color="0.3", ls="--", lw=1, label=f"paper's bound {bound:g} %")
        right = max(float(vals.max()) if len(vals) else bound, bound) * 3
        for _, r in sel[sel["status"] != "ok"].iterrows():
            ax.plot([right / 1.5], [y[r["variant"]]], "x", color="k", ms=7, mew=2)
            ax.text(right / 1.7, y[r["variant"]], f"failed at {r['failed_at_s']:.4g} s ", ha="right",
                    va="center", fontsize=7)
        ax.set_xlim(right=right)
        ax.set_xlabel(label)
        ax.set_title(scenario)
        ax.grid(True, axis="x", which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_yticks(range(len(names)))
    axes[0].set_yticklabels(names, fontsize=8)
    axes[0].invert_yaxis()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def report(study: StudyConfig | None, out_dir: str | Path, run_info: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ablation study's report step (module docstring); returns ``files``, ``figure``, ``counts``."""
    out_dir = Path(out_dir)
    table = study_results(out_dir, study)
    rows = ablation_table(table) if not table.empty else pd.DataFrame()
    files: list[str] = []
    if rows.empty:
        result = {"files": [], "figure": None, "counts": {"ok": 0, "total": 0}, "reason": "no variant runs"}
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "report.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
        return result
    fig = _figure(rows, "From the paper's controller as printed to ours: headline metric per variant "
                        "(purple: as printed, blue: departures added one at a time, orange: one removed from "
                        "the default, red: rigid model)")
    files += [str(p) for p in save_figure(fig, out_dir / "figures" / "ablation")]
    shown = rows.drop(columns=["change", "error"])
    files += [str(p) for p in write_table(shown, out_dir / "ablation_table",
                                          title="Ablation: every variant on every scenario (SI units)",
                                          note="Variants: studies/ablation.py VARIANTS; departures: "
                                               "control/factories.py DEPARTURES. same_as: an earlier variant "
                                               "with exactly the same metrics on that scenario.")]
    rows.to_csv(out_dir / "ablation_table.csv", index=False)  # the CSV with the full error messages
    claims = claims_table(table)
    files += [str(p) for p in write_table(claims, out_dir / "ablation_claims",
                                          title="The paper's claims (Section 5) per flexible variant")]
    needs = needs_table(claims)
    files += [str(p) for p in write_table(needs, out_dir / "ablation_needs",
                                          title="What each of the paper's claims needs")]
    counts = {"ok": int((rows["status"] == "ok").sum()), "total": len(rows)}
    result = {"files": files, "figure": files[0], "counts": counts,
              "as_printed_meets": [k for k, v in zip(needs["key"], needs["as_printed"], strict=True) if v == "met"]}
    (out_dir / "report.json").write_text(json.dumps(result, indent=2, default=str) + "\n", encoding="utf-8")
    result["files"].append(str(out_dir / "report.json"))
    return result


# ---------------------------------------------------------------------------------------------
# the paper study's summary
# ---------------------------------------------------------------------------------------------
#: what the ablation study measured (`lambda-exu study ablation`, noise-free, default robot, on commit 8f59f42 of
#: 2026-12-25: ablation_needs.csv): claim key -> (met as printed, the step of the add chain from which on it is
#: met, the departures whose removal breaks it). The as-printed controller fails on every scenario: line-slow at
#: 0.9995 s and the known surface at 0.776 s (joint C unreachable), line-fast at 0.6855 s (a carriage left the
#: rail), the unknown surface at 1.585 s (loop closure at C violated; that run at the drive limits is chaotic:
#: docs/decisions/104-speed.md). A change of the defaults can move these; the paper study's summary names this
#: source when no ablation_needs.csv is found.
MEASURED: dict[str, tuple[bool, str, str]] = {
    "line-slow.nrmse": (False, "paper+2-lqr", ""),
    "line-fast.nrmse": (False, "paper+9-elastic-ff", "dynamic-inverse, accel-ff, elastic-ff"),
    "line-slow.rms_m.flexible_better": (False, "paper+9-elastic-ff", "elastic-ff"),
    "line-slow.max_m.flexible_better": (False, "paper+9-elastic-ff", "elastic-ff"),
    "line-slow.osc_m.flexible_better": (False, "paper+9-elastic-ff", "accel-ff, elastic-ff"),
    "line-fast.rms_m.flexible_better": (False, "paper+2-lqr", ""),
    "line-fast.max_m.flexible_better": (False, "paper+2-lqr", ""),
    "line-fast.osc_m.flexible_better": (False, "paper+2-lqr", ""),
    "line.rms_m.gap": (False, "paper+2-lqr", ""),
    "line.osc_m.gap": (False, "paper+2-lqr", ""),
    "known-surface.position_nrmse": (False, "paper+5-observer", "mu, lqr, dynamic-inverse"),
    "known-surface.force_nrmse": (False, "paper+3-dynamic-inverse", "mu, lqr, dynamic-inverse"),
    "known-surface.position_nrmse.flexible_better": (False, "paper+3-dynamic-inverse", "mu, lqr"),
    "known-surface.force_nrmse.flexible_better": (False, "paper+3-dynamic-inverse", "mu, lqr, dynamic-inverse"),
    "unknown-surface.force_accuracy": (False, "paper+5-observer", "mu, lqr, dynamic-inverse, observer"),
    "unknown-surface.velocity_accuracy": (False, "paper+11-contact-onset", "mu, lqr, dynamic-inverse, observer"),
    "unknown-surface.force_accuracy.flexible_better": (False, "paper+3-dynamic-inverse", "mu"),
    "unknown-surface.velocity_accuracy_slide.flexible_better": (False, "paper+3-dynamic-inverse", "mu"),
}


def paper_summary_lines(search: Sequence[str | Path] = ()) -> list[str]:
    """The paper study's summary paragraph on the ablation: which claims the as-printed controller meets and
    what each other claim needs, from the first ``ablation_needs.csv`` found in ``search`` (files or
    directories), else from :data:`MEASURED`."""
    source = "the documented ablation measurement (studies/ablation.py MEASURED, commit 8f59f42, 2026-12-25)"
    needs: dict[str, tuple[bool, str, str]] = dict(MEASURED)
    for place in search:
        path = Path(place)
        path = path / "ablation_needs.csv" if path.is_dir() else path
        if path.is_file():
            t = pd.read_csv(path, keep_default_na=False)
            needs = {r["key"]: (r["as_printed"] == "met", str(r["met_from"]), str(r["broken_by_removing"]))
                     for _, r in t.iterrows()}
            source = f"`{path.name}` of the ablation study"
            break
    if not needs:
        return []
    met = [k for k, (m, _, _) in needs.items() if m]
    lines = ["## What the claims depend on (ablation)", "",
             f"From {source}: the flexible controller as printed (`--controller flexible-paper`: the stable sign "
             f"of eq. 10 and the other fixes without which it cannot run) meets {len(met)} of the "
             f"{len(needs)} claims" + (f" ({', '.join(met)})" if met else "") + ". The others need:", ""]
    for key, (m, start, broken) in needs.items():
        if m and not broken:
            continue
        lines.append(f"- {key}: met from `{start or 'never (not by the default either)'}` on in the chain"
                     + (f"; lost when the default drops {broken}" if broken else ""))
    lines += ["", "Run `lambda-exu study ablation --out DIR` for the table (`ablation_table.md`).", ""]
    return lines
