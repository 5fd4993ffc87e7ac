"""The paper study: its TOML, the benchmark logic on synthetic rows, and a test-sized study end to end."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fem_data.errors import ParameterError
from studies.config import ScenarioConfig, StudyConfig, load_study, study_path
from studies.paper import BENCHMARKS, PAPER_FIGURES, PAPER_SCENARIOS, Threshold, evaluate_benchmarks
from studies.scenarios import available

REPO = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------------------------
# the study file
# ---------------------------------------------------------------------------------------------
def test_paper_toml_runs_the_four_scenarios_with_both_controllers():
    study = load_study(study_path("paper"))
    runs = [(r.config.scenario, r.config.controller, r.config.sensors, r.config.plant.get("formulation", "ffrf"))
            for r in study.expand()]
    expected = [(s, c, sensors, "ffrf") for s in PAPER_SCENARIOS for c in ("rigid", "flexible")
                for sensors in (None, "realistic")]
    expected += [(s, c, None, "nonlinear") for s in PAPER_SCENARIOS for c in ("rigid", "flexible")]
    assert sorted(runs, key=str) == sorted(expected, key=str)
    assert study.report == "studies.paper:report"
    assert study.skip_missing_scenarios is True
    # the figures cover the paper's Figs. 7a..9b, each from one of the study's scenarios
    assert [f.figure for f in PAPER_FIGURES] == ["7a", "7b", "8a", "8b", "9a", "9b"]
    assert {f.scenario for f in PAPER_FIGURES} == set(PAPER_SCENARIOS)


def test_without_scenarios_drops_bases_and_grid_values():
    study = StudyConfig(name="s", base=(ScenarioConfig("line-slow"), ScenarioConfig("known-surface")),
                        grid={"controller": ["rigid", "flexible"]})
    kept = study.without_scenarios(["known-surface"])
    assert kept.scenarios() == ["line-slow"] and len(kept) == 2
    # a grid over scenario names loses the dropped ones
    gridded = StudyConfig(name="g", base=ScenarioConfig("line-slow"),
                          grid={"scenario": ["line-slow", "unknown-surface", "line-fast"]})
    assert gridded.without_scenarios(["unknown-surface"]).scenarios() == ["line-slow", "line-fast"]
    with pytest.raises(ParameterError, match="runs left"):
        study.without_scenarios(["line-slow", "known-surface"])


def test_report_keys_round_trip_and_are_validated():
    study = StudyConfig.from_dict({"base": {"scenario": "line-fast"}, "report": "studies.paper:report",
                                   "skip_missing_scenarios": True})
    assert StudyConfig.from_dict(study.to_dict()) == study
    with pytest.raises(ParameterError, match="report"):
        StudyConfig.from_dict({"base": {"scenario": "line-fast"}, "report": "no_colon"})
    with pytest.raises(ParameterError, match="skip_missing_scenarios"):
        StudyConfig.from_dict({"base": {"scenario": "line-fast"}, "skip_missing_scenarios": "yes"})


# ---------------------------------------------------------------------------------------------
# met / not met on synthetic rows
# ---------------------------------------------------------------------------------------------
def _rows(**values) -> pd.DataFrame:
    """Rows ``{(scenario, controller): {metric: value}}`` given as keyword ``scenario__controller``."""
    rows = []
    for key, metrics in values.items():
        scenario, controller = key.split("__")
        scenario = scenario.replace("_", "-")
        status = metrics.pop("status", "ok")
        rows.append({"scenario": scenario, "controller": controller, "status": status,
                     "error": "" if status == "ok" else "SimulationError: diverged at t = 0.2 s", **metrics})
    return pd.DataFrame(rows)


def _verdict(bench: pd.DataFrame, key: str) -> tuple[str, str]:
    row = bench.set_index("key").loc[key]
    return row["paper_met"], row["target_met"]


def test_threshold_operators_and_missing_values():
    assert Threshold("<", 0.01).met(0.00999) is True and Threshold("<", 0.01).met(0.01) is False
    assert Threshold("<=", 0.005).met(0.005) is True and Threshold("<=", 0.005).met(0.0050001) is False
    assert Threshold(">", 0.99).met(0.99) is False and Threshold(">=", 0.88).met(0.88) is True
    assert Threshold("<", 1.0).met(math.nan) is None and Threshold("<", 1.0).met(None) is None
    assert Threshold("<=", 0.005).text("%") == "≤ 0.5 %" and Threshold("<=", 1e-3).text("mm") == "≤ 1 mm"
    with pytest.raises(ValueError):
        Threshold("==", 1.0)


def test_line_benchmarks_on_synthetic_rows():
    table = _rows(line_slow__rigid={"nrmse": 0.02, "rms_m": 4e-3, "max_m": 8e-3, "osc_m": 1e-3},
                  line_slow__flexible={"nrmse": 0.004, "rms_m": 0.8e-3, "max_m": 9e-3, "osc_m": 0.2e-3},
                  line_fast__rigid={"nrmse": 0.05, "rms_m": 10e-3, "max_m": 20e-3, "osc_m": 5e-3},
                  line_fast__flexible={"nrmse": 0.006, "rms_m": 1.2e-3, "max_m": 3e-3, "osc_m": 1e-3})
    bench = evaluate_benchmarks(table)
    assert len(bench) == len(BENCHMARKS)
    # 0.4 % < 1 % (paper); line-slow has no target of ours
    assert _verdict(bench, "line-slow.nrmse") == ("met", "")
    # 0.6 %: below the paper's 1 %, above our 0.5 %
    assert _verdict(bench, "line-fast.nrmse") == ("met", "not met")
    # osc exactly 1 mm meets "≤ 1 mm"
    assert _verdict(bench, "line-fast.osc") == ("", "met")
    # flexible max 9 mm > rigid 8 mm on line-slow: not better
    assert _verdict(bench, "line-slow.max_m.flexible_better") == ("not met", "")
    assert _verdict(bench, "line-slow.rms_m.flexible_better") == ("met", "")
    row = bench.set_index("key").loc["line-slow.rms_m.flexible_better"]
    assert row["value"] == pytest.approx(4e-3 - 0.8e-3)
    # the gap: advantage on fast (10 − 1.2 mm) minus on slow (4 − 0.8 mm) = 5.6 mm > 0
    gap = bench.set_index("key").loc["line.rms_m.gap"]
    assert gap["value"] == pytest.approx((10e-3 - 1.2e-3) - (4e-3 - 0.8e-3))
    assert gap["paper_met"] == "met"
    # osc gap: (5 − 1) − (1 − 0.2) mm > 0
    assert bench.set_index("key").loc["line.osc_m.gap", "value"] == pytest.approx(4e-3 - 0.8e-3)


def test_plant_comparison_pairs_the_noise_free_runs_of_both_plants():
    from studies.paper import plant_comparison

    rows = [{"scenario": "line-fast", "controller": "flexible", "status": "ok", "nrmse": 0.002},
            {"scenario": "line-fast", "controller": "flexible", "status": "ok", "sensors": "realistic", "nrmse": 0.5},
            {"scenario": "line-fast", "controller": "flexible", "status": "ok", "plant.formulation": "nonlinear",
             "nrmse": 0.003},
            {"scenario": "unknown-surface", "controller": "rigid", "status": "ok", "force_accuracy": 0.99},
            {"scenario": "unknown-surface", "controller": "rigid", "status": "ok", "plant.formulation": "nonlinear",
             "force_accuracy": 0.985},
            {"scenario": "known-surface", "controller": "flexible", "status": "ok", "force_nrmse": 0.01}]
    t = plant_comparison(pd.DataFrame(rows)).set_index(["scenario", "controller", "metric"])
    nrmse = t.loc[("line-fast", "flexible", "NRMSE (%)")]
    assert nrmse["ffrf"] == pytest.approx(0.2) and nrmse["nonlinear"] == pytest.approx(0.3)  # not the noisy run
    assert nrmse["difference_pct"] == pytest.approx(50.0)
    # an accuracy: the difference of its error part (1.5 % against 1 %)
    assert t.loc[("unknown-surface", "rigid", "force accuracy (%)"), "difference_pct"] == pytest.approx(50.0)
    assert "known-surface" not in t.index.get_level_values(0)  # no nonlinear run of it: no row
    assert plant_comparison(pd.DataFrame(rows[:2])).empty


def test_contact_benchmarks_directions_failures_and_missing():
    table = _rows(known_surface__rigid={"position_nrmse": 0.02, "force_nrmse": 0.10, "contact_losses": 3},
                  known_surface__flexible={"position_nrmse": 0.01, "force_nrmse": 0.03, "contact_losses": 0},
                  unknown_surface__rigid={"force_accuracy": 0.995, "velocity_accuracy_slide": 0.80,
                                          "contact_losses": 1},
                  unknown_surface__flexible={"force_accuracy": 0.99, "velocity_accuracy_slide": 0.95,
                                             "contact_losses": 0},
                  line_fast__flexible={"status": "failed"})
    bench = evaluate_benchmarks(table, missing={"line-slow": "scenario 'line-slow' is not registered"})
    assert _verdict(bench, "known-surface.position_nrmse") == ("met", "")          # 1 % ≤ 1 %
    assert _verdict(bench, "known-surface.force_nrmse") == ("met", "not met")      # 3 %: ≤ 5 %, > 2 %
    assert _verdict(bench, "known-surface.contact_losses") == ("", "met")
    assert _verdict(bench, "unknown-surface.force_accuracy") == ("not met", "not met")   # 99 % is not > 99 %
    assert _verdict(bench, "unknown-surface.velocity_accuracy") == ("met", "met")        # 95 % ≥ 88 %, ≥ 95 %
    # higher is better for accuracies: flexible 99.0 % vs rigid 99.5 % is worse, 95 % vs 80 % better
    assert _verdict(bench, "unknown-surface.force_accuracy.flexible_better") == ("not met", "")
    assert _verdict(bench, "unknown-surface.velocity_accuracy_slide.flexible_better") == ("met", "")
    assert bench.set_index("key").loc["unknown-surface.velocity_accuracy_slide.flexible_better", "value"] == \
        pytest.approx(0.15)
    # a failed run gives no number and says why; a missing scenario too
    failed = bench.set_index("key").loc["line-fast.nrmse"]
    assert failed["paper_met"] == "not measured" and failed["target_met"] == "not measured"
    assert "failed" in failed["note"] and "diverged" in failed["note"]
    missing = bench.set_index("key").loc["line-slow.nrmse"]
    assert missing["paper_met"] == "not measured" and "not registered" in missing["note"]
    assert bench.set_index("key").loc["line.rms_m.gap", "paper_met"] == "not measured"


# ---------------------------------------------------------------------------------------------
# a test-sized paper study, end to end through the command (process backend, 2 workers)
# ---------------------------------------------------------------------------------------------
def _short_options() -> dict[str, dict]:
    """Scenario options that make each scenario test-sized."""
    options = {"line-slow": {"duration": 0.5, "hold": 0.15}, "line-fast": {"duration": 0.3, "hold": 0.15}}
    if "known-surface" in available():
        from studies.contact import CONTACT_SCENARIOS

        for name in ("known-surface", "unknown-surface"):
            default = CONTACT_SCENARIOS[name]
            # a slide long enough for the speed ramps up and down and a short cruise
            options[name] = {"slide_length": round(max(0.09, 1.5 * default.speed * default.ramp), 3),
                             "settle": 0.1, "hold": 0.05}
        options["known-surface"]["approach_time"] = 0.2
    return options


def _toml_value(value) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _tiny_paper_toml(path: Path) -> list[str]:
    """The paper study's file with short scenarios (noise-free; the FFRF and the nonlinear-plant bases); returns the
    scenarios it has."""
    paper = tomllib.loads(study_path("paper").read_text())
    lines = ['name = "paper-test"', f"seed = {paper['seed']}", f'report = "{paper["report"]}"',
             "skip_missing_scenarios = true", ""]
    scenarios = []
    short = _short_options()
    for base in paper["base"]:
        name = base["scenario"]
        scenarios.append(name)
        lines += ["[[base]]", f'scenario = "{name}"']
        if base.get("plant"):  # the nonlinear-plant runs
            lines.append("plant = { " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in base["plant"].items()) + " }")
        options = short.get(name)
        if options:
            lines.append("[base.scenario_options]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in options.items()]
        lines.append("")
    lines += ["[grid]", 'controller = ["rigid", "flexible"]', ""]
    path.write_text("\n".join(lines))
    return scenarios


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("paper")
    toml = tmp / "paper_test.toml"
    scenarios = _tiny_paper_toml(toml)
    out = tmp / "out"
    proc = subprocess.run([sys.executable, "-m", "lambda_exu", "study", str(toml), "--out", str(out),
                           "--workers", "2", "--json", "--no-progress"],
                          capture_output=True, text=True, cwd=REPO, timeout=240)
    # every run must succeed: exit code 1 (a failed run) is a failure here, not an accepted outcome
    assert proc.returncode == 0, proc.stderr
    return {"out": out, "json": json.loads(proc.stdout), "stderr": proc.stderr, "scenarios": scenarios,
            "returncode": proc.returncode}


@pytest.mark.slow
def test_paper_study_writes_every_figure_its_scenarios_allow(paper_run):
    out, data = paper_run["out"], paper_run["json"]
    registered = set(available())
    report = data["report"]
    assert report is not None and data["report_error"] == ""
    assert set(data["missing_scenarios"]) == {s for s in paper_run["scenarios"] if s not in registered}
    by_figure = {f["figure"]: f for f in report["figures"]}
    assert set(by_figure) == {"7a", "7b", "8a", "8b", "9a", "9b"}
    results = pd.read_csv(out / "results.csv")
    ok = set(results.loc[results["status"] == "ok", "scenario"])
    for spec in PAPER_FIGURES:
        rec = by_figure[spec.figure]
        png, pdf = out / "figures" / f"{spec.stem}.png", out / "figures" / f"{spec.stem}.pdf"
        if spec.scenario in ok:
            assert png.is_file() and png.stat().st_size > 10_000, spec.figure
            assert pdf.read_bytes()[:5] == b"%PDF-", spec.figure
        else:  # never a figure for a scenario without runs, and the reason is given
            assert not png.exists() and not pdf.exists()
            assert rec["reason"]
            if spec.scenario not in registered:
                assert "not registered" in rec["reason"]
    # all sixteen runs (four scenarios, both controllers, both plants) ran to the end
    assert len(results) == 16 and (results["status"] == "ok").all(), results[["scenario", "controller", "error"]]
    assert sorted(results["plant.formulation"].fillna("ffrf")) == ["ffrf"] * 8 + ["nonlinear"] * 8
    assert ok == set(PAPER_SCENARIOS) and data["missing_scenarios"] == []
    assert (out / "figures" / "fig7a_line_slow.png").is_file()


@pytest.mark.slow
def test_paper_study_table_holds_the_runs_numbers(paper_run):
    out = paper_run["out"]
    bench = pd.read_csv(out / "benchmarks.csv", keep_default_na=False)
    assert list(bench["key"]) == [b.key for b in BENCHMARKS]
    assert (out / "benchmarks.md").read_text().count("\n|") >= len(BENCHMARKS)
    # independent truth: the NRMSE recomputed from the saved time series of the flexible line-fast run
    results = pd.read_csv(out / "results.csv", dtype={"series_file": str}, keep_default_na=False)
    row = results[(results["scenario"] == "line-fast") & (results["controller"] == "flexible")].iloc[0]
    with np.load(out / row["series_file"]) as z:
        err = np.linalg.norm(z["E"] - z["x_desired"], axis=1)
    nrmse = float(np.sqrt(np.mean(err**2))) / 0.20
    value = float(bench.set_index("key").loc["line-fast.nrmse", "value"])
    assert value == pytest.approx(nrmse, rel=1e-9)
    verdict = bench.set_index("key").loc["line-fast.nrmse"]
    assert verdict["paper_met"] == ("met" if nrmse < 0.01 else "not met")
    assert verdict["target_met"] == ("met" if nrmse <= 0.005 else "not met")
    # the metrics table has one row per run
    metrics = pd.read_csv(out / "metrics.csv")
    assert len(metrics) == len(results)


@pytest.mark.slow
def test_paper_study_summary_is_honest_about_missing_scenarios(paper_run):
    out = paper_run["out"]
    summary = (out / "summary.md").read_text()
    assert "## Verdict" in summary and "## Figures" in summary
    bench = pd.read_csv(out / "benchmarks.csv", keep_default_na=False)
    n_met = int((bench["paper_met"] == "met").sum())
    assert f"The paper's claims: {n_met} met" in summary
    for name in paper_run["json"]["missing_scenarios"]:
        assert name in summary
        assert f"{name}: scenario" in summary  # in the "Missing" line
    report = json.loads((out / "report.json").read_text())
    assert report["benchmarks"]["paper"]["met"] == n_met


@pytest.mark.slow
def test_paper_study_animates_each_scenario_of_the_flexible_controller(paper_run):
    """One GIF per scenario (issue: pictures), from the saved runs: its frames show the recorded motion."""
    from PIL import Image

    out, report = paper_run["out"], paper_run["json"]["report"]
    results = pd.read_csv(out / "results.csv")
    ok = set(results.loc[(results["status"] == "ok") & (results["controller"] == "flexible"), "scenario"])
    by_scenario = {a["scenario"]: a for a in report["animations"]}
    for scenario in ok:
        rec = by_scenario[scenario]
        assert rec["reason"] == "" and rec["file"], rec
        with Image.open(rec["file"]) as gif:
            assert gif.n_frames == rec["frames"] >= 10


@pytest.mark.slow
def test_paper_study_summary_states_the_nonlinear_plant_beside_the_ffrf_plant(paper_run):
    """Issue 13: the summary's nonlinear column holds the nonlinear runs' numbers: the line-fast flexible NRMSE
    equals a direct ``lambda-exu run line-fast --plant nonlinear --json`` of the same (test-sized) scenario."""
    out = paper_run["out"]
    summary = (out / "summary.md").read_text()
    assert "## The nonlinear plant beside the FFRF plant" in summary
    section = summary.split("## The nonlinear plant beside the FFRF plant")[1].split("\n## ")[0]
    assert "| scenario | controller | metric | FFRF | nonlinear | difference (%) |" in section
    options = _short_options()["line-fast"]
    proc = subprocess.run([sys.executable, "-m", "lambda_exu", "run", "line-fast", "--controller", "flexible",
                           "--plant", "nonlinear", "--duration", str(options["duration"]),
                           "--set", f"scenario.hold={options['hold']}", "--json"],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    direct = json.loads(proc.stdout)
    bench = pd.read_csv(out / "benchmarks.csv", keep_default_na=False).set_index("key")
    assert float(bench.loc["line-fast.nrmse", "value_nonlinear"]) == pytest.approx(direct["nrmse"], rel=1e-9)
    assert float(bench.loc["line-fast.nrmse", "value"]) != pytest.approx(direct["nrmse"], rel=1e-3)  # FFRF differs
    row = next(line for line in section.splitlines() if line.startswith("| line-fast | flexible | NRMSE (%)"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert float(cells[4]) == pytest.approx(100 * direct["nrmse"], rel=1e-3)  # the table's 4 significant digits
    ffrf = float(bench.loc["line-fast.nrmse", "value"])
    assert float(cells[3]) == pytest.approx(100 * ffrf, rel=1e-3)
    assert float(cells[5]) == pytest.approx(100 * (direct["nrmse"] / ffrf - 1), rel=1e-2, abs=1e-2)
    metrics = pd.read_csv(out / "metrics.csv")
    assert sorted(set(metrics["plant"])) == ["ffrf", "nonlinear"]
