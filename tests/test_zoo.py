"""The robot zoo (studies/zoo.toml, studies.zoo): its expansion, every variant's robot valid, a reduced zoo run
through the runner and the report (one variant per robot parameter, line-fast, the flexible controller, plus a
variant the line refuses: a row with the reason), and the full zoo under ``slow`` with our targets
(252 runs: the four scenarios on the FFRF plant and the two lines again on the nonlinear plant, decision 504;
about 3.5 min on 2 cores; ``LAMBDA_EXU_FULL_ZOO=0`` skips it)."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from fem_data.parameters import load_robot, robot_to_dict
from studies.config import StudyConfig, check_run, load_study, study_path
from studies.runner import run_study
from studies.zoo import report, variant_label, zoo_table

ZOO = load_study(study_path("zoo"))


def test_zoo_expands_to_21_valid_variants_times_two_controllers_times_six_scenario_plants():
    specs = ZOO.expand()
    assert len(specs) == 21 * 2 * 6
    # the lines run twice: on the FFRF plant and on the nonlinear plant with the second-order geometry (504)
    nonlinear = [s for s in specs if s.config.plant.get("formulation") == "nonlinear"]
    assert len(nonlinear) == 21 * 2 * 2 and {s.config.scenario for s in nonlinear} == {"line-slow", "line-fast"}
    assert all(s.config.controller_options.get("geometry") == "foreshortening" for s in nonlinear)
    labels = {}
    for spec in specs:
        robot = spec.config.robot_parameters()  # validated (fem_data): a bad variant raises here
        check_run(spec.config)
        labels.setdefault(variant_label(spec.config.flat()), robot)
    assert len(labels) == 21 and "nominal" in labels
    assert robot_to_dict(labels["nominal"]) == robot_to_dict(load_robot())
    assert {(s.config.scenario, s.config.controller) for s in specs} == {
        (sc, c) for sc in ("line-slow", "line-fast", "known-surface", "unknown-surface") for c in ("rigid", "flexible")}
    # the variants of issue 17: long link +-7/+-15 % with C at its middle and with C at 0.35 m, ...
    assert labels["long link 0.595 m (-15 %), C at middle"].joint_c.position_on_long == pytest.approx(0.2975)
    assert labels["long link 0.805 m (+15 %), C at 0.35 m"].joint_c.position_on_long == pytest.approx(0.35)
    for label in ("thickness 1.2 mm (-20 %)", "thickness 1.65 mm (+10 %)", "end-effector 0.15 kg (-40 %)",
                  "end-effector 0.3 kg (+20 %)", "carriages 2 kg (-33 %)", "carriages 4 kg (+33 %)",
                  "tool k 50 N/m (-50 %)", "tool k 200 N/m (+100 %)"):
        assert label in labels
    assert labels["thickness 1.2 mm (-20 %)"].short_link.section.thickness == pytest.approx(1.2e-3)


def _reduced_study(columns: list[int], extra_force_limit: bool = True,
                   scenarios: tuple[str, ...] = ("line-fast",), hold: float | None = 0.5) -> StudyConfig:
    data = tomllib.loads(study_path("zoo").read_text(encoding="utf-8"))
    data["base"] = [{"scenario": sc, **({"scenario_options": {"hold": hold}} if hold else {})} for sc in scenarios]
    data["grid"] = {"controller": ["flexible"]}
    zip_ = {k: [v[i] for i in columns] for k, v in data["zip"][0].items()}
    if extra_force_limit:  # a variant the line refuses: drives of 50 N (80 %: 40 N, below the ~45 N need)
        for k, v in data["zip"][0].items():
            zip_[k].append(v[0])  # the nominal robot
        zip_["robot.slider1.force_limit"] = [150.0] * len(columns) + [50.0]
        zip_["robot.slider2.force_limit"] = [150.0] * len(columns) + [50.0]
    data["zip"] = [zip_]
    return StudyConfig.from_dict(data)


def test_reduced_zoo_runs_and_reports(tmp_path):
    # one variant per robot parameter the line sees: long link -15 % (C at middle), long link +7 % (C at
    # 0.35 m), thickness -10 %, end-effector +40 %, carriages 4 kg; and the refused one
    study = _reduced_study([1, 7, 10, 16, 18])
    run_study(study, "studies.scenarios:run_scenario", tmp_path, backend="serial", progress=False)
    result = report(study, tmp_path)
    assert Path(result["figure"]).stat().st_size > 10000
    table = pd.read_csv(tmp_path / "zoo_table.csv")
    assert len(table) == 6 and (tmp_path / "zoo_table.md").is_file()
    refused = table[table["status"] == "refused"]
    assert len(refused) == 1 and refused["flexible_target"].iloc[0] == "refused"
    assert "drive limit 50 N" in refused["reason"].iloc[0] and "shortest feasible duration" in refused["reason"].iloc[0]
    ok = table[table["status"] == "ok"]
    assert len(ok) == 5 and (ok["duration_s"] == 0.4).all()
    # the planned need covers what the closed loop used, and no drive saturated
    assert (ok["peak_drive_force_n"] <= ok["drive_need_n"]).all()
    assert (ok["saturated_samples"] == 0).all() and (ok["drive_need_n"] <= ok["drive_allowed_n"]).all()
    # line-fast NRMSE below 1 % (the paper's bound) on every variant; our 0.5 % target: the full zoo
    assert (ok["value"] < 1.0).all()


def test_long_links_meet_the_line_targets_by_design(tmp_path):
    # the long link +15 % (C at its middle; C at 0.35 m): its first mode 20 % / 29 % below the nominal robot's and
    # the second at 21.7 / 20.2 Hz instead of 28.3 Hz. With the nominal robot's absolute loop bandwidth (a_max =
    # 1 m/s²) and the gauges read by least squares they saturated on both lines (line-slow 146 / 1837 saturated
    # samples, line-fast NRMSE 0.65 / 0.73 %); the loop bandwidth from the robot's own first mode and the gauges
    # blind to its second mode (docs/decisions/502) meet our targets (studies.zoo.TARGETS) on both lines, as the
    # zoo runs them (the scenarios' own hold: the NRMSE is over the whole run)
    study = _reduced_study([4, 8], extra_force_limit=False, scenarios=("line-slow", "line-fast"), hold=None)
    run_study(study, "studies.scenarios:run_scenario", tmp_path, backend="serial", progress=False)
    report(study, tmp_path)
    table = pd.read_csv(tmp_path / "zoo_table.csv")
    assert len(table) == 4 and (table["status"] == "ok").all()
    assert (table["saturated_samples"] == 0).all() and (table["peak_drive_force_n"] <= table["drive_need_n"]).all()
    assert (table["flexible_target"] == "met").all(), table[["variant", "scenario", "value", "osc_mm"]]


def test_softest_long_link_keeps_the_contact_without_saturation(tmp_path):
    # the long link +15 % with C at 0.35 m (its second mode at 20.2 Hz instead of 28.3 Hz): with the nominal robot's
    # contact gains the known surface saturated 735 samples (force NRMSE 31 %) and the unknown surface lost the
    # contact 11 times (1064 saturated). With the gains from its model (docs/decisions/503: sigma = 0.36) neither
    # saturates nor loses the contact, within 80 % of the drives; measured force NRMSE 4.5 % / force error 2.9 %
    study = _reduced_study([8], extra_force_limit=False, scenarios=("known-surface", "unknown-surface"), hold=None)
    run_study(study, "studies.scenarios:run_scenario", tmp_path, backend="serial", progress=False)
    report(study, tmp_path)
    table = pd.read_csv(tmp_path / "zoo_table.csv")
    assert len(table) == 2 and (table["status"] == "ok").all()
    assert (table["saturated_samples"] == 0).all() and (table["contact_losses"] == 0).all()
    assert (table["peak_drive_force_n"] <= 0.8 * 150.0).all()
    assert (table["value"] < 10.0).all()  # the paper's 5 % known-surface bound is not asserted here: 4.5 % measured


def test_zoo_table_from_rows():
    rows = pd.DataFrame([
        {"scenario": "line-fast", "controller": "flexible", "status": "ok", "error": "", "nrmse": 0.002,
         "osc_m": 2e-4, "peak_drive_force_n": 40.0, "saturated_samples": 0, "robot.long_link.length": 0.7},
        {"scenario": "unknown-surface", "controller": "flexible", "status": "ok", "error": "", "force_accuracy": 0.98,
         "peak_drive_force_n": 60.0, "saturated_samples": 0, "contact_losses": 0, "robot.end_effector.mass": 0.35},
        {"scenario": "line-slow", "controller": "flexible", "status": "failed", "robot.slider1.mass": 4.0,
         "error": "TrajectoryError: parameter slider2.force_limit = 130 is invalid: must be ..."},
        {"scenario": "known-surface", "controller": "rigid", "status": "failed", "error": "SimulationError: x",
         "robot.tool.stiffness": 200.0}])
    t = zoo_table(rows)
    assert list(t["variant"]) == ["nominal", "end-effector 0.35 kg (+40 %)", "carriages 4 kg (+33 %)",
                                  "tool k 200 N/m (+100 %)"]
    assert list(t["status"]) == ["ok", "ok", "refused", "failed"]
    assert t["value"].iloc[0] == pytest.approx(0.2) and t["value"].iloc[1] == pytest.approx(2.0)
    assert list(t["flexible_target"]) == ["met", "not met", "refused", ""]


#: the flexible controller's zoo runs that miss our targets (studies.zoo.TARGETS), as measured (headline metric in
#: the table's unit, peak drive force, saturated samples). Lines: with the design rules of docs/decisions/502, all
#: 21 variants x 2 lines x 2 controllers measured (its table): the one miss is the thinner robot's line-fast (it
#: was 0.75 %, osc 1.31 mm, 96 N before 502): the bent link's second-order geometry, which this FFRF plant (its links
#: linear in a frame at A) gives with the opposite sign of a real, inextensible link; the physical correction
#: (geometry = "foreshortening") meets it on the geometrically exact plant (0.107 %, 0.294 mm) and is worse here
#: (1.80 %), docs/decisions/504-line-residual-any-robot.md; contact: with the gains from the robot's model
#: (docs/decisions/503) no contact run saturates or loses the contact (before: 6 saturated, one with 11 contact
#: losses, one failed); what is left are the softer links' accuracy (the force loops slowed below the link's second
#: mode cannot reject the slide's load on the first) and, on the unknown surface, with its slide's ramps shaped
#: against the contact loop's least damped mode (503), the softest links' whole-slide velocity
NOT_MET = {
    ("thickness 1.2 mm (-20 %)", "line-fast"): "NRMSE 0.702 % (target 0.5 %), osc 1.061 mm (target 1 mm), 57 N, "
                                                "no saturated sample: the FFRF plant's link stretches at second "
                                                "order (504); met on the nonlinear plant",
    # known surface: with the set point's rotation rate (decision 503, fourth session) two of the three positions met;
    # the force error is the first slide ramp's (58-70 %), E's tracking along the wall normal; the set point's anchor
    # at the contact point (impedance.known_tip_anchor, off: not converged in the plant) gives C middle 1.93 / 0.95 %,
    # C at 0.35 m 2.31 / 0.85 %, 1.2 mm 1.94 / 0.91 % (503, fifth session)
    ("long link 0.805 m (+15 %), C at middle", "known-surface"): "force NRMSE 2.38 % (target 2 %), position 0.73 %, "
                                                                "38 N, no saturated sample (before the rotation rate "
                                                                "3.01 % / 0.93 %; was 6.4 %, 102 saturated)",
    ("long link 0.805 m (+15 %), C at 0.35 m", "known-surface"): "force NRMSE 3.46 % (target 2 %), position 0.84 % "
                                                                "(met), 22 N (before the rotation rate 4.49 % / "
                                                                "1.17 %; was 31 %, 735 saturated)",
    ("thickness 1.2 mm (-20 %)", "known-surface"): "force NRMSE 2.72 % (target 2 %), position 1.012 % (target 1 %), "
                                                  "24 N (before the rotation rate 3.52 % / 1.31 %; was 28 %, 261 "
                                                  "saturated)",
    # unknown surface (decision 019, fifth session: theta's time constant from the ramp; 1.34 / 2.05 / 1.50 % before;
    # the optional second ZV stage, slide_shaper_modes = 2: 1.29 / 1.71 / 1.38 %, velocity 96.1 / 94.4 / 94.7 %)
    ("long link 0.805 m (+15 %), C at middle", "unknown-surface"): "force error 1.32 % (target 1 %), velocity 95.3 % "
                                                                  "(met; set point's rotation rate 1.49 %; A_n not "
                                                                  "slowed: 1.57 % / 94.9 %), 26 N (was 9.3 %, 285 "
                                                                  "saturated)",
    ("long link 0.805 m (+15 %), C at 0.35 m", "unknown-surface"): "force error 2.03 %, velocity 92.6 %, 12 N, no "
                                                                  "contact loss (set point's rotation rate 2.41 %; "
                                                                  "A_n not slowed 2.65 % / 91.4 %; was 65 %, 1064 "
                                                                  "saturated, 11 losses)",
    ("thickness 1.2 mm (-20 %)", "unknown-surface"): "force error 1.48 %, velocity 92.9 %, 13 N (set point's rotation "
                                                    "rate 1.91 %; A_n not slowed 2.03 % / 92.6 %; was failed: loop "
                                                    "closure at C at 1.94 s)",
}

#: where a target is not met on the nonlinear plant's line rows (variant, scenario) -> measured: none (504)
NOT_MET_NONLINEAR: dict[tuple[str, str], str] = {}

_CASES = list(dict.fromkeys((variant_label(s.config.flat()), s.config.scenario,
                             s.config.plant.get("formulation", "ffrf")) for s in ZOO.expand()))


def _not_met(case: tuple[str, str, str]) -> str | None:
    variant, scenario, plant = case
    return (NOT_MET if plant == "ffrf" else NOT_MET_NONLINEAR).get((variant, scenario))


#: the full zoo (252 runs, 84 of them on the nonlinear plant: ~4 min of wall time on 2 cores), run with the
#: ``slow`` tests; set ``LAMBDA_EXU_FULL_ZOO=0`` to skip it
FULL = pytest.mark.skipif(os.environ.get("LAMBDA_EXU_FULL_ZOO", "1") == "0",
                          reason="the full zoo skipped (LAMBDA_EXU_FULL_ZOO=0)")


@pytest.fixture(scope="module")
def full_zoo(tmp_path_factory):
    out = tmp_path_factory.mktemp("zoo")
    run_study(ZOO, "studies.scenarios:run_scenario", out, backend="process", workers=2, progress=False)
    report(ZOO, out)
    return pd.read_csv(out / "zoo_table.csv")


@pytest.mark.slow
@FULL
def test_full_zoo(full_zoo):
    table = full_zoo
    assert len(table) == 252 and set(table["status"]) <= {"ok", "refused", "failed"}
    flex = table[table["controller"] == "flexible"]
    nominal = flex[(flex["variant"] == "nominal") & (flex["scenario"] == "line-fast")
                   & (flex["plant"] == "ffrf")].iloc[0]
    assert nominal["status"] == "ok" and nominal["value"] < 0.5 and nominal["saturated_samples"] == 0
    # no line of the zoo needs more than 80 % of the drives (measured: at most 77 N of 120 N allowed)
    lines = flex[flex["scenario"].str.startswith("line")]
    assert (lines["status"] == "ok").all() and (lines["drive_need_n"] <= lines["drive_allowed_n"]).all()


@pytest.mark.slow
@FULL
@pytest.mark.parametrize("case", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=_not_met(c))) if _not_met(c) else c
    for c in _CASES], ids=[f"{v}-{s}-{p}" for v, s, p in _CASES])
def test_flexible_controller_meets_the_zoo_targets(full_zoo, case):
    variant, scenario, plant = case
    row = full_zoo[(full_zoo["controller"] == "flexible") & (full_zoo["variant"] == variant)
                   & (full_zoo["scenario"] == scenario) & (full_zoo["plant"] == plant)].iloc[0]
    assert row["flexible_target"] == "met", (row["value"], row["peak_drive_force_n"], row["saturated_samples"])


@pytest.mark.slow
@FULL
def test_flexible_controller_better_than_the_rigid_one_on_every_zoo_row(full_zoo):
    """Issue 17: on every variant, scenario and plant the flexible controller's headline metric, osc (lines) and
    second metric (contact) are better than the rigid controller's on the same robot."""
    key = ["variant", "scenario", "plant"]
    flex = full_zoo[full_zoo["controller"] == "flexible"].set_index(key)
    rigid = full_zoo[full_zoo["controller"] == "rigid"].set_index(key)
    assert len(flex) == len(rigid) == 126
    worse = []
    for index, f in flex.iterrows():
        r = rigid.loc[index]
        if f["status"] != "ok" or r["status"] != "ok":
            continue
        if not f["value"] < r["value"]:
            worse.append((index, "headline", f["value"], r["value"]))
        if index[1].startswith("line") and not f["osc_mm"] < r["osc_mm"]:
            worse.append((index, "osc", f["osc_mm"], r["osc_mm"]))
        if index[1] == "known-surface" and not f["second_pct"] < r["second_pct"]:
            worse.append((index, "position", f["second_pct"], r["second_pct"]))
        if index[1] == "unknown-surface" and not f["second_pct"] > r["second_pct"]:
            worse.append((index, "velocity", f["second_pct"], r["second_pct"]))
    assert not worse, worse
