"""Studies beyond the paper: their TOMLs, the one-at-a-time bookkeeping, and the speed study end to end."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fem_data.parameters import Wall, default_robot, load_robot
from studies.beyond import (
    ENVIRONMENT_PARAMETERS,
    ROBUSTNESS_PARAMETERS,
    classify_one_at_a_time,
    nominal_value,
    plant_dof,
)
from studies.config import available_studies, load_study, study_path
from studies.line import _model_robot
from studies.scenarios import available


def _expected_runs(name: str) -> int:
    """Run count from the raw TOML (independent of StudyConfig): bases x grid lists x zip lengths."""
    data = tomllib.loads(study_path(name).read_text())
    bases = data["base"] if isinstance(data["base"], list) else [data["base"]]
    n = len(bases) * data.get("replicates", 1)
    for values in data.get("grid", {}).values():
        n *= len(values)
    for group in data.get("zip", []):
        lengths = {len(v) for v in group.values()}
        assert len(lengths) == 1, f"{name}: a zip group with unequal lengths"
        n *= lengths.pop()
    return n


@pytest.mark.parametrize("name, runs", [("speed", 14), ("robustness", 208), ("convergence", 20), ("environment", 84),
                                        ("convergence-nonlinear", 18), ("tool-balance", 60)])
def test_beyond_tomls_load_and_expand(name, runs):
    assert name in available_studies()
    study = load_study(study_path(name))
    assert len(study.expand()) == runs == _expected_runs(name)
    assert len({r.config_hash for r in study.expand()}) == runs  # no two runs alike
    assert study.report.startswith("studies.beyond:")
    assert {r.config.controller for r in study.expand()} == {"rigid", "flexible"}


def test_speed_study_spans_0p3_to_3_s():
    durations = {r.config.scenario_options["duration"] for r in load_study(study_path("speed")).expand()}
    assert min(durations) == pytest.approx(0.3) and max(durations) == pytest.approx(3.0)


def test_robustness_varies_one_plant_parameter_at_a_time_with_a_nominal_or_calibrated_model():
    study = load_study(study_path("robustness"))
    robot0 = default_robot()
    rows = []
    for run in study.expand():
        config = run.config
        plant = config.robot_parameters()
        options = dict(config.controller_options)
        assert options["model_robot"] == {}  # the data sheet: the default robot, whatever the plant is
        if options["calibrate"]:
            # calibrated from the nominal robot (not run here: a calibration is a minute of simulation)
            rows.append({"controller": config.controller, "status": "ok", **config.flat()})
            continue
        model = _model_robot(plant, options)
        # the controller's model is the default robot whatever the plant is; it knows the sensors' data sheet
        known, nominal = model.to_dict(), robot0.to_dict()
        assert known.pop("sensors") == plant.to_dict()["sensors"]
        nominal.pop("sensors")
        assert known == nominal
        rows.append({"controller": config.controller, "status": "ok", **config.flat()})
        # the short link follows the long link
        assert plant.short_link.material.E == plant.long_link.material.E
        assert plant.short_link.section.thickness == plant.long_link.section.thickness
    table = classify_one_at_a_time(pd.DataFrame(rows), study, ROBUSTNESS_PARAMETERS)
    assert "several" not in set(table["parameter"])
    for p in ROBUSTNESS_PARAMETERS:
        dev = sorted(set(np.round(table.loc[table["parameter"] == p.label, "deviation"], 12)))
        assert dev == [-0.2, -0.1, 0.1, 0.2], p.label
    # nominal points: 2 scenarios x 2 controllers x nominal/calibrated model x noise off/on
    assert (table["parameter"] == "nominal").sum() == 16
    noise = {(r["robot.sensors.encoder_noise"] > 0) for r in rows}
    assert noise == {False, True}
    assert {r["controller.calibrate"] for r in rows} == {False, True}
    assert {r["scenario"] for r in rows} == {"line-slow", "line-fast"}
    assert nominal_value(study, "robot.end_effector.mass") == pytest.approx(robot0.end_effector.mass)


def test_classify_one_at_a_time_on_synthetic_rows():
    study = load_study(study_path("robustness"))
    E0, m0 = 2.06e11, 0.25
    table = pd.DataFrame({"robot.long_link.material.E": [E0, 0.8 * E0, E0, 1.1 * E0],
                          "robot.end_effector.mass": [m0, m0, 1.2 * m0, 1.2 * m0],
                          "robot.long_link.section.thickness": [1.5e-3] * 4})
    out = classify_one_at_a_time(table, study, ROBUSTNESS_PARAMETERS)
    assert list(out["parameter"]) == ["nominal", ROBUSTNESS_PARAMETERS[0].label, ROBUSTNESS_PARAMETERS[1].label,
                                      "several"]
    assert out["deviation"].iloc[1] == pytest.approx(-0.2) and out["deviation"].iloc[2] == pytest.approx(0.2)
    assert math.isnan(out["deviation"].iloc[3])


def test_convergence_spans_fewer_and_more_modes_than_the_default():
    study = load_study(study_path("convergence"))
    rows = [{**r.config.flat()} for r in study.expand()]
    dof = plant_dof(pd.DataFrame(rows), study)
    # independent count: 2 rigid + the reduction's elastic coordinates of each configuration
    expected = [2 + r.config.robot_parameters().reduction.elastic_dof for r in study.expand()]
    assert list(dof) == expected
    assert sorted(set(dof)) == [8, 11, 14, 17, 20]
    assert 2 + default_robot().reduction.elastic_dof == 11
    # the controller's model stays the default robot while the plant's reduction changes
    for run in study.expand():
        assert _model_robot(run.config.robot_parameters(), dict(run.config.controller_options)).reduction == \
            load_robot().reduction


def test_environment_varies_wall_and_tool_one_at_a_time_around_the_spec_defaults():
    study = load_study(study_path("environment"))
    rows = [{"status": "ok", **r.config.flat()} for r in study.expand()]
    table = classify_one_at_a_time(pd.DataFrame(rows), study, ENVIRONMENT_PARAMETERS)
    assert "several" not in set(table["parameter"])
    # nominal: SPEC section 2 (wall 1e5 N/m, untilted, mu 0.1, 50 N s/m; tool k = the default robot's 100 N/m)
    nominal = [nominal_value(study, p.path) for p in ENVIRONMENT_PARAMETERS]
    assert nominal == [1e5, 0.0, default_robot().tool.stiffness, 0.1, 50.0] and nominal[2] == 100.0
    assert nominal[3:] == [Wall().friction, Wall().damping]
    values = {p.label: sorted(table.loc[table["parameter"] == p.label, "value"].unique())
              for p in ENVIRONMENT_PARAMETERS}
    assert values == {"wall stiffness": [1e3, 1e4, 1e6], "wall tilt": [5.0, 10.0], "tool stiffness k": [50.0, 200.0],
                      "wall friction μ": [0.0, 0.05, 0.2, 0.3], "wall damping": [5.0, 500.0]}
    assert set(study.scenarios()) == {"known-surface", "unknown-surface"}


@pytest.mark.slow
def test_environment_study_end_to_end_when_the_contact_scenarios_exist(tmp_path, capsys):
    study = load_study(study_path("environment"))
    missing = [s for s in study.scenarios() if s not in available()]
    if missing:
        pytest.skip(f"studies/contact.py has not landed: {', '.join(missing)} not registered")
    from lambda_exu.cli import main
    from studies.contact import CONTACT_SCENARIOS

    # test-sized: the unknown surface, flexible controller, nominal and a softer wall, a short slide
    # (long enough for the speed ramps up and down and a cruise in between)
    default = CONTACT_SCENARIOS["unknown-surface"]
    slide = round(max(0.09, 1.5 * default.speed * default.ramp), 3)
    toml = tmp_path / "environment_test.toml"
    toml.write_text(f"""name = "environment-test"
report = "{study.report}"
[base]
scenario = "unknown-surface"
controller = "flexible"
[base.scenario_options]
slide_length = {slide}
settle = 0.1
hold = 0.05
[[zip]]
"scenario.wall_stiffness" = [1e5, 1e4]
""")
    out = tmp_path / "out"
    code = main(["study", str(toml), "--out", str(out), "--backend", "serial", "--no-progress"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert (out / "figures" / "environment-test.png").stat().st_size > 10_000
    table = pd.read_csv(out / "environment-test_table.csv")
    assert sorted(table["parameter"]) == ["nominal", "wall stiffness"]
    assert table.loc[table["parameter"] == "wall stiffness", "value"].item() == 1e4


# ---------------------------------------------------------------------------------------------
# the speed study, test-sized, end to end through the command (serial, in this process)
# ---------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_speed_study_end_to_end_with_its_figure(tmp_path, capsys):
    from lambda_exu.cli import main

    out = tmp_path / "speed"
    code = main(["study", "speed", "--out", str(out), "--backend", "serial", "--no-progress",
                 "--set", "grid.scenario.duration=[0.4, 1.0]", "--set", "scenario.hold=0.15"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "report (studies.beyond:speed_report)" in printed
    png, pdf = out / "figures" / "speed.png", out / "figures" / "speed.pdf"
    assert png.is_file() and png.stat().st_size > 10_000
    assert pdf.read_bytes()[:5] == b"%PDF-"
    table = pd.read_csv(out / "speed_table.csv")
    assert len(table) == 4 and set(table["controller"]) == {"rigid", "flexible"}
    # independent truth: mean speed = 0.20 m / duration; the table's metrics are the CSV's
    assert np.allclose(table["mean_speed_m_s"], 0.20 / table["duration_s"])
    results = pd.read_csv(out / "results.csv")
    merged = table.merge(results, left_on=["controller", "duration_s"], right_on=["controller", "scenario.duration"])
    assert np.allclose(merged["nrmse_pct"], merged["nrmse"] * 100, rtol=1e-12)
    assert (out / "speed_table.md").read_text().startswith("# Speed sweep")


def _fake_results(out, study, metric_of) -> None:
    """A results.csv for ``study`` with metrics ``metric_of(config) -> dict`` (no simulation)."""
    rows = []
    for spec in study.expand():
        rows.append({"run_id": spec.run_id, "index": spec.index, "status": "ok", "scenario": spec.config.scenario,
                     "controller": spec.config.controller, "seed": spec.seed, "replicate": 0, **spec.config.flat(),
                     **metric_of(spec.config), "error": "", "config_hash": spec.config_hash,
                     "config": spec.config.canonical_json()})
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out / "results.csv", index=False)


@pytest.mark.slow
@pytest.mark.parametrize("tilted_accuracy, tool_accuracy, verdict", [(0.97, 0.99, "not met"), (0.981, 0.5, "met")])
def test_environment_target_verdict_on_synthetic_results(tmp_path, tilted_accuracy, tool_accuracy, verdict):
    from studies.beyond import environment_report

    study = load_study(study_path("environment"))

    def metric_of(config):
        acc = 0.99
        if config.scenario == "unknown-surface" and config.controller == "flexible":
            if config.scenario_options["tilt_deg"] == 10.0:
                acc = tilted_accuracy
            if config.scenario_options["tool_stiffness"] != 100.0:
                acc = tool_accuracy  # not part of the target (wall stiffness and tilt only)
        return {"force_accuracy": acc, "force_nrmse": 1 - acc, "velocity_accuracy": 0.96}

    _fake_results(tmp_path, study, metric_of)
    result = environment_report(study, tmp_path)
    assert result["target_force_accuracy_98pct"] == verdict
    assert result["flexible_unknown_worst_force_accuracy"] == pytest.approx(min(tilted_accuracy, 0.99))
    assert (tmp_path / "figures" / "environment.png").is_file()


@pytest.mark.slow
def test_environment_wall_verdicts_per_scenario_on_synthetic_results(tmp_path):
    """Issue 12's wall targets: each scenario label judged on its own friction and damping points; a miss names the
    metric and its worst value; the wall stiffness and tilt points are not part of these targets."""
    from studies.beyond import environment_report

    study = load_study(study_path("environment"))

    def metric_of(config):
        calibrated = bool(config.controller_options.get("calibrate_wall"))
        rough = config.scenario_options.get("wall_friction") == 0.3
        soft = config.scenario_options.get("wall_stiffness") == 1e3
        position = 0.0116 if (rough and not calibrated) else 0.005
        slide = 0.94 if (rough and config.scenario == "unknown-surface") else 0.96
        return {"force_accuracy": 0.97 if soft else 0.995, "force_nrmse": 0.008, "velocity_accuracy": 0.99,
                "velocity_accuracy_slide": slide, "position_nrmse": position, "contact_losses": 0}

    _fake_results(tmp_path, study, metric_of)
    result = environment_report(study, tmp_path)
    assert result["target_walls_known-surface"] == "not met (position_nrmse 1.16 %)"
    assert result["target_walls_known-surface (wall calibrated)"] == "met"
    assert result["target_walls_unknown-surface"] == "not met (velocity_accuracy_slide 94 %)"


@pytest.mark.slow
def test_tool_balance_verdicts_per_tool_on_synthetic_results(tmp_path):
    """The tool-balance report judges issue 12's wall targets per tool and scenario label over every μ."""
    from studies.beyond import tool_balance_report

    study = load_study(study_path("tool-balance"))
    assert {r.config.plant.get("tool_axial_friction") for r in study.expand()} == {False, True}

    def metric_of(config):
        axial = config.plant.get("tool_axial_friction")
        calibrated = bool(config.controller_options.get("calibrate_wall"))
        mu = config.scenario_options["wall_friction"]
        position = 0.017 if (axial and not calibrated and mu >= 0.2) else 0.005
        return {"force_accuracy": 0.978 if (axial and mu == 0.3) else 0.995, "force_nrmse": 0.008,
                "velocity_accuracy_slide": 0.96, "position_nrmse": position, "contact_losses": 0}

    _fake_results(tmp_path, study, metric_of)
    result = tool_balance_report(study, tmp_path)
    assert result["target_walls_former_known-surface"] == "met"
    assert result["target_walls_axial_known-surface"] == "not met (position_nrmse 1.7 %)"
    assert result["target_walls_axial_known-surface (wall calibrated)"] == "met"
    assert result["target_walls_former_unknown-surface"] == "met"
    assert result["target_walls_axial_unknown-surface"] == "not met (force_accuracy 97.8 %)"
    table = pd.read_csv(tmp_path / "tool-balance_table.csv")
    assert len(table) == 60 and set(table["tool"]) == {"former tool", "tool with axial friction"}
    assert (tmp_path / "figures" / "tool-balance.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("thick_fast, verdict", [(0.004, "met"), (0.006, "not met")])
def test_robustness_target_verdict_on_synthetic_results(tmp_path, thick_fast, verdict):
    from studies.beyond import robustness_report

    study = load_study(study_path("robustness"))
    E0, t0 = 2.06e11, 1.5e-3

    def metric_of(config):
        # nominal model, flexible: 0.5 % nominal, 0.9 % at ±10 % E, 3 % at ±20 % (outside the target's range)
        robot = config.robot
        dev = abs(robot["long_link"]["material"]["E"] / E0 - 1) if "long_link" in robot else 0.0
        dev_t = abs(robot["long_link"]["section"]["thickness"] / t0 - 1) if "long_link" in robot else 0.0
        nrmse = 0.005 if dev < 0.05 else (0.009 if dev < 0.15 else 0.03)
        if config.controller_options["calibrate"]:
            # calibrated: within the targets except (with thick_fast) line-fast at ±10 % thickness; ±20 %
            # thickness is outside the calibrated target's range and fails badly
            nrmse = 0.0003 if config.scenario == "line-slow" else 0.003
            if config.scenario == "line-fast" and 0.05 < dev_t < 0.15:
                nrmse = thick_fast
            if dev_t > 0.15:
                nrmse = 0.05
        if config.controller == "rigid":
            nrmse *= 10
        return {"nrmse": nrmse, "osc_m": nrmse / 10, "rms_m": nrmse * 0.2, "max_m": nrmse * 0.4}

    _fake_results(tmp_path, study, metric_of)
    result = robustness_report(study, tmp_path)
    assert result["flexible_worst_nrmse_within_10pct"] == pytest.approx(0.009)
    assert result["target_flexible_nrmse_below_1pct_within_10pct"] == "met"
    assert result["rigid_worst_nrmse_within_10pct"] == pytest.approx(0.09)
    worst = result["calibrated_flexible_worst"]
    assert worst["nrmse_line-slow"] == pytest.approx(0.0003)
    assert worst["nrmse_line-fast"] == pytest.approx(max(0.003, thick_fast))
    assert result["target_calibrated"] == verdict
    assert (tmp_path / "figures" / "robustness.png").is_file()
    text = (tmp_path / "robustness_table.md").read_text()
    assert "calibrated" in text and "issue 12" in text


def test_noise_study_runs_the_preset_scaled_with_both_estimators():
    study = load_study(study_path("noise"))
    runs = study.expand()
    assert len(runs) == 5 * 2 * 2 * 3 * 2
    levels = sorted({r.config.robot_parameters().sensors.strain_noise / 2e-6 for r in runs})
    assert levels == pytest.approx([0.0, 0.5, 1.0, 2.0, 4.0])
    # at level 1 the robot's sensors are the realistic preset
    from fem_data.parameters import sensor_preset

    one = next(r for r in runs if r.config.robot_parameters().sensors.strain_noise == 2e-6)
    sensors = one.config.robot_parameters().sensors
    assert {k: getattr(sensors, k) for k in sensor_preset("realistic")} == sensor_preset("realistic")


@pytest.mark.slow
def test_noise_study_end_to_end_reduced(tmp_path):
    import tomllib

    from studies.beyond import noise_report
    from studies.config import StudyConfig
    from studies.runner import run_study

    data = tomllib.loads(study_path("noise").read_text(encoding="utf-8"))
    data["base"] = [{"scenario": "line-fast"}]
    data["replicates"] = 1
    data["grid"]["controller"] = ["flexible"]
    data["zip"] = [{k: [v[0], v[2]] for k, v in data["zip"][0].items()}]  # noise x0 and x1
    study = StudyConfig.from_dict(data)
    run_study(study, "studies.scenarios:run_scenario", tmp_path, backend="serial", progress=False)
    result = noise_report(study, tmp_path)
    assert Path(result["figure"]).stat().st_size > 10000
    table = pd.read_csv(tmp_path / "noise_table.csv").set_index(["estimator", "noise_level"])
    # noise-free the two estimators track alike; with the realistic noise the Kalman filter's drive forces
    # change far less per sample than the gauge estimator's (measured 0.44 against 6.8 N)
    nrmse = table["nrmse_mean"]
    assert nrmse[("kalman", 0.0)] == pytest.approx(nrmse[("gauge", 0.0)], rel=0.05)
    step = table["drive_force_step_rms_n_mean"]
    assert step[("kalman", 1.0)] < 1.0 < step[("gauge", 1.0)]
    assert step[("kalman", 1.0)] < 0.2 * step[("gauge", 1.0)]


def test_fidelity_study_pairs_every_run_on_both_plants():
    study = load_study(study_path("fidelity"))
    runs = study.expand()
    assert len(runs) == (7 + 2) * 2 * 2
    pairs = {}
    for r in runs:
        key = (r.config.scenario, r.config.scenario_options.get("duration"), r.config.controller)
        pairs.setdefault(key, set()).add(r.config.plant.get("formulation"))
    assert all(v == {"ffrf", "nonlinear"} for v in pairs.values())


def test_fidelity_table_on_synthetic_rows():
    from studies.beyond import fidelity_table

    rows = []
    for plant, nrmse, acc in (("ffrf", 0.002, 0.99), ("nonlinear", 0.003, 0.985)):
        rows.append({"scenario": "line-fast", "controller": "flexible", "status": "ok", "plant.formulation": plant,
                     "scenario.duration": 0.4, "nrmse": nrmse, "osc_m": 3e-4, "max_m": 1.2e-3})
        rows.append({"scenario": "unknown-surface", "controller": "flexible", "status": "ok",
                     "plant.formulation": plant, "force_accuracy": acc, "velocity_accuracy_slide": 0.95})
    t = fidelity_table(pd.DataFrame(rows)).set_index(["scenario", "metric"])
    assert t.loc[("line-fast", "nrmse"), "relative_difference"] == pytest.approx(0.5)
    assert t.loc[("line-fast", "osc_m"), "ffrf_good_enough"]
    # accuracies compare their error part: 1.5 % against 1 % is 50 % more error
    assert t.loc[("unknown-surface", "force_accuracy"), "relative_difference"] == pytest.approx(0.5)
    assert not t.loc[("unknown-surface", "force_accuracy"), "ffrf_good_enough"]


def test_nonlinear_convergence_study_refines_mesh_and_step_together_around_the_default():
    from lambda_exu.nonlinear import NonlinearPlant
    from lambda_exu.plant import DEFAULT_STEP_SIZES, PlantOptions

    study = load_study(study_path("convergence-nonlinear"))
    levels = sorted({(tuple(r.config.plant["beam_elements"]), r.config.plant["step_size"]) for r in study.expand()})
    assert {r.config.plant["formulation"] for r in study.expand()} == {"nonlinear"}
    default = (NonlinearPlant(default_robot(), options=PlantOptions(formulation="nonlinear")).beam_elements,
               DEFAULT_STEP_SIZES["nonlinear"])
    assert default in levels
    by_mesh = sorted(levels)
    for (m0, h0), (m1, h1) in zip(by_mesh, by_mesh[1:], strict=False):  # one refinement: elements x 2, step / 2
        assert m1 == (2 * m0[0], 2 * m0[1]) and h1 == pytest.approx(h0 / 2)
    assert by_mesh.index(default) == len(by_mesh) - 2  # one refinement above the default is in the study


def test_refinement_table_on_synthetic_rows():
    from studies.beyond import refinement_levels, refinement_table

    study = load_study(study_path("convergence-nonlinear"))
    rows = []
    for mesh, step, osc, force_acc in (([56, 24], 1e-3, 3.0e-4, 0.980), ([112, 48], 5e-4, 2.0e-4, 0.990),
                                       ([224, 96], 2.5e-4, 2.01e-4, 0.991)):
        rows.append({"scenario": "line-fast", "controller": "flexible", "status": "ok",
                     "plant.formulation": "nonlinear", "plant.beam_elements": str(mesh).replace(" ", ""),
                     "plant.step_size": step, "osc_m": osc})
        rows.append({"scenario": "unknown-surface", "controller": "flexible", "status": "ok",
                     "plant.formulation": "nonlinear", "plant.beam_elements": mesh, "plant.step_size": step,
                     "force_accuracy": force_acc})
    table = pd.DataFrame(rows)
    levels = refinement_levels(table, study)
    assert list(levels["level_label"][:2]) == ["56/24 el., 1 ms", "56/24 el., 1 ms"]
    assert list(levels["is_default"]) == [False, False, True, True, False, False]
    data = pd.concat([table, levels], axis=1)
    t = refinement_table(data).set_index(["scenario", "metric", "level_label"])
    osc = t.loc[("line-fast", "osc_m", "112/48 el., 0.5 ms")]
    assert osc["change"] == pytest.approx(0.005) and osc["converged"] and osc["criterion"]
    assert t.loc[("line-fast", "osc_m", "56/24 el., 1 ms"), "change"] == pytest.approx(-1 / 3)
    assert not t.loc[("line-fast", "osc_m", "56/24 el., 1 ms"), "converged"]
    assert t.loc[("line-fast", "osc_m", "224/96 el., 0.25 ms"), "converged"] is None
    # accuracies: the change of the error part, 1 % -> 0.9 % is -10 %; not a criterion metric
    acc = t.loc[("unknown-surface", "force_accuracy", "112/48 el., 0.5 ms")]
    assert acc["change"] == pytest.approx(-0.1) and not acc["criterion"]


def test_refinement_levels_of_the_ffrf_convergence_study_are_its_dof():
    from studies.beyond import refinement_levels

    study = load_study(study_path("convergence"))
    table = pd.DataFrame([{"status": "ok", **r.config.flat()} for r in study.expand()])
    levels = refinement_levels(table, study)
    assert list(levels["level"]) == list(plant_dof(table, study).astype(float))
    assert set(levels.loc[levels["is_default"], "level_label"]) == {"11 DOF"}
