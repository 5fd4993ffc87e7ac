"""Calibration of the controller's model from sensor data (``control.calibration``, ``lambda-exu calibrate``) and
the controller's model from a file (``--model``, a study's ``model = "FILE.toml"``).

Truth is computed from the plant's own parameters: ``EI = E h t³/12`` of its long link, its end-effector mass,
its ``β``. Measured (noise-free sensors, the default experiment: 60 N multisine 0.5-20 Hz for 2 s, 1.5 s decay;
docs/decisions/401-calibration.md): each identified within 0.02 % of the truth (realistic sensors: within
1.2 %); line-fast NRMSE with the nominal model / the calibrated one: thickness −10 % 2.60 / 0.34 %,
E +20 % 1.23 / 0.13 %, end-effector mass +20 % 1.29 / 0.25 %.
"""

from __future__ import annotations

import inspect
import json

import numpy as np
import pytest

from control.calibration import (
    CalibrationError,
    ExperimentOptions,
    Recording,
    calibrate_cached,
    derived_values,
    identify,
    model_overrides,
    run_experiment,
    write_model_toml,
)
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot, load_robot
from lambda_exu.cli import main

NOMINAL = default_robot()

#: the plants of the tests: one parameter group off at a time (both links' strips, as in the robustness study)
VARIANTS = {
    "thickness-10%": {"long_link": {"section": {"thickness": 1.35e-3}},
                      "short_link": {"section": {"thickness": 1.35e-3}}},
    "E+20%": {"long_link": {"material": {"E": 2.472e11}}, "short_link": {"material": {"E": 2.472e11}}},
    "mass+20%": {"end_effector": {"mass": 0.30}},
}


def _truth(robot):
    ll = robot.long_link
    return {"EI": ll.material.E * ll.section.height * ll.section.thickness**3 / 12.0,
            "end_effector_mass": robot.end_effector.mass, "damping_beta": ll.damping_beta}


# ---------------------------------------------------------------------------------------------- structure
def test_identification_takes_only_the_recording_and_the_nominal_robot():
    params = list(inspect.signature(identify).parameters)
    assert params[:2] == ["recording", "nominal"]
    assert set(params) <= {"recording", "nominal", "options", "max_evaluations", "check"}
    # a recording holds the sensors' readings and the commanded forces, nothing of the plant
    assert set(inspect.signature(Recording).parameters) == {"t", "s", "s_dot", "strain", "u", "sample_time"}


def test_the_models_the_identification_simulates_are_built_from_the_nominal_robot(monkeypatch):
    """Every robot the fit builds a model of is the nominal one with only the four identified values changed
    (noise-free sensors): the plant that made the recording is never used."""
    plant = load_robot(None, {**VARIANTS["mass+20%"], "joint_c": {"bracket_mass": 0.12}})
    rec = run_experiment(plant, ExperimentOptions(excitation_s=1.0, decay_s=0.3, f_min=1.0))
    import lambda_exu.plant as plant_module

    built = []
    original = plant_module.LambdaPlant.__init__

    def spy(self, robot, *args, **kwargs):
        built.append(robot)
        original(self, robot, *args, **kwargs)

    monkeypatch.setattr(plant_module.LambdaPlant, "__init__", spy)
    cal = identify(rec, NOMINAL, max_evaluations=3, check=False)
    assert built
    for robot in built:
        assert robot.joint_c == NOMINAL.joint_c  # the plant's bracket (0.12 kg) is not known to the controller
        assert robot.slider1 == NOMINAL.slider1 and robot.tool == NOMINAL.tool
        assert robot.sensors.strain_noise == 0.0
    assert cal.robot.joint_c == NOMINAL.joint_c


# ---------------------------------------------------------------------------------------------- refusals
def test_zero_excitation_is_refused():
    rec = run_experiment(NOMINAL, ExperimentOptions(amplitude=0.0, excitation_s=1.0, decay_s=0.2, f_min=1.0))
    with pytest.raises(CalibrationError, match="too little excitation"):
        identify(rec, NOMINAL)


def test_a_drive_limit_hit_is_refused():
    rec = run_experiment(NOMINAL, ExperimentOptions(amplitude=400.0, excitation_s=0.3, decay_s=0.0, f_min=4.0))
    assert np.max(np.abs(rec.u)) > NOMINAL.slider1.force_limit
    with pytest.raises(CalibrationError, match="drive limit hit"):
        identify(rec, NOMINAL)


def test_bad_experiment_options_are_parameter_errors():
    with pytest.raises(ParameterError, match="amplitude"):
        ExperimentOptions(amplitude=-1.0)
    with pytest.raises(ParameterError, match="f_max"):
        ExperimentOptions(f_min=5.0, f_max=2.0)


def test_calibrate_command_refuses_zero_excitation_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "model.toml"
    code = main(["calibrate", "--amplitude", "0", "--excitation", "1", "--decay", "0.2", "--out", str(out),
                 "--json"])
    assert code == 1
    record = json.loads(capsys.readouterr().out)
    assert record["status"] == "refused" and "too little excitation" in record["error"]
    assert not out.exists()


def test_calibrate_command_user_errors_exit_2(tmp_path):
    assert main(["calibrate", "--amplitude", "-3", "--out", str(tmp_path / "m.toml")]) == 2
    assert main(["calibrate", "--out", str(tmp_path / "m.txt")]) == 2


# ---------------------------------------------------------------------------------------------- --model
def _model_file(tmp_path, table):
    path = tmp_path / "model.toml"
    write_model_toml(path, table, "a test model")
    return path


def test_model_toml_round_trips_and_is_the_defaults_where_silent(tmp_path):
    robot = load_robot(None, VARIANTS["thickness-10%"]).replace(end_effector={"mass": 0.27})
    path = _model_file(tmp_path, model_overrides(robot))
    back = load_robot(path)
    assert back == robot.replace(sensors=robot_sensors(NOMINAL))
    assert load_robot(path).long_link.length == NOMINAL.long_link.length


def robot_sensors(robot):
    from fem_data.parameters import robot_to_dict

    return robot_to_dict(robot)["sensors"]


def test_run_model_flag_sets_the_controllers_robot_and_not_the_plants(tmp_path):
    from lambda_exu.commands.run import configs_from_args
    from studies.line import _model_robot

    model = _model_file(tmp_path, {"end_effector": {"mass": 0.3}})
    plant = tmp_path / "plant.toml"
    plant.write_text("[long_link.material]\nE = 2.472e11\n")
    from lambda_exu.cli import build_parser

    def args(*extra):  # the run command's real parser, so every flag it has gets its default
        argv = ["run", "line-fast", "--controller", "flexible", "--robot", str(plant), *extra]
        return build_parser().parse_args(argv)

    (config,) = configs_from_args(args("--model", str(model)))
    assert dict(config.controller_options)["model_robot"] == {"end_effector": {"mass": 0.3}}
    plant_robot = config.robot_parameters()
    assert plant_robot.long_link.material.E == 2.472e11 and plant_robot.end_effector.mass == 0.25
    believed = _model_robot(plant_robot, dict(config.controller_options))
    assert believed.end_effector.mass == 0.3 and believed.long_link.material.E == NOMINAL.long_link.material.E
    # without --model: no key, so the configuration (and its hash) is what it was before
    (plain,) = configs_from_args(args())
    assert "model_robot" not in plain.controller_options
    assert "model" not in plain.to_dict()
    with pytest.raises(ParameterError, match="--model"):
        configs_from_args(args("--model", str(tmp_path / "missing.toml")))


def test_study_model_key_sets_every_runs_controller_robot(tmp_path):
    from studies.config import load_study

    _model_file(tmp_path, {"end_effector": {"mass": 0.3}})
    study = tmp_path / "s.toml"
    study.write_text('model = "model.toml"\n[base]\nscenario = "line-fast"\n[grid]\ncontroller = ["rigid", '
                     '"flexible"]\n')
    runs = load_study(study).expand()
    assert len(runs) == 2
    for r in runs:
        assert dict(r.config.controller_options)["model_robot"] == {"end_effector": {"mass": 0.3}}
    bad = tmp_path / "bad.toml"
    bad.write_text("[end_effector]\nmass = -1.0\n")
    study.write_text('model = "bad.toml"\n[base]\nscenario = "line-fast"\n')
    with pytest.raises(ParameterError, match="end_effector.mass"):
        load_study(study)


# ---------------------------------------------------------------------------------------------- identification
@pytest.fixture(scope="module")
def calibrations():
    """The default experiment and fit on each variant, through the disk cache (the session's: the calibrated
    runs of tests/test_line_robustness.py and ``controller.calibrate`` find these entries)."""
    out = {}
    for name, overrides in VARIANTS.items():
        plant = load_robot(None, overrides)
        cal = calibrate_cached(plant, NOMINAL, ExperimentOptions())
        assert cal.status == "ok", cal.error
        out[name] = (plant, cal)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_calibration_identifies_the_plants_parameters(calibrations, variant):
    plant, cal = calibrations[variant]
    truth = _truth(plant)
    assert cal.values["EI"] == pytest.approx(truth["EI"], rel=0.02)
    assert cal.values["end_effector_mass"] == pytest.approx(truth["end_effector_mass"], rel=0.02)
    assert cal.values["damping_beta"] == pytest.approx(truth["damping_beta"], rel=0.10)
    true_mode = derived_values(plant)
    assert cal.values["first_mode_damping"] == pytest.approx(true_mode["first_mode_damping"], rel=0.10)
    assert cal.values["gauge_sensitivity"] == pytest.approx(true_mode["gauge_sensitivity"], rel=0.02)
    for key in ("EI", "end_effector_mass", "damping_beta"):
        assert 0 < cal.std[key] < 0.01 * abs(cal.values[key])
    assert cal.residual["gauges"] < 0.01
    # the model the cache holds is the nominal robot with the identified values
    model = load_robot(None, cal.model)
    assert model.long_link.material.E * model.long_link.section.I_bending == pytest.approx(cal.values["EI"])
    assert model.end_effector.mass == pytest.approx(cal.values["end_effector_mass"])


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_calibrated_controller_meets_the_line_fast_target_where_the_nominal_one_does_not(calibrations, variant):
    from studies.line import LINE_SCENARIOS, run_line

    plant, cal = calibrations[variant]
    nominal = run_line(LINE_SCENARIOS["line-fast"], "flexible", plant, {"model_robot": {}})
    calibrated = run_line(LINE_SCENARIOS["line-fast"], "flexible", plant, {"model_robot": cal.model})
    assert nominal.info["status"] == "ok" and calibrated.info["status"] == "ok"
    assert nominal.metrics["nrmse"] > 0.005  # measured 1.2 ... 2.6 %
    assert calibrated.metrics["nrmse"] <= 0.005  # measured 0.13 ... 0.34 %
    assert calibrated.metrics["osc_m"] <= 1e-3  # measured 0.21 ... 0.52 mm
    assert calibrated.metrics["saturated_samples"] == 0


# ---------------------------------------------------------------------------------------------- controller.calibrate
#: an experiment the fit refuses at once (no excitation), cheap enough for the default suite
_REFUSED = {"amplitude": 0.0, "excitation_s": 1.0, "decay_s": 0.2, "f_min": 1.0}


def test_a_refused_calibration_is_cached_and_fails_the_run_naming_the_cause(tmp_path, monkeypatch):
    from studies.line import LINE_SCENARIOS, controller_model, run_line

    monkeypatch.setenv("LAMBDA_EXU_CACHE", str(tmp_path / "cache"))
    first = calibrate_cached(NOMINAL, NOMINAL, ExperimentOptions(**_REFUSED))
    assert first.status == "refused" and "too little excitation" in first.error and not first.hit
    again = calibrate_cached(NOMINAL, NOMINAL, ExperimentOptions(**_REFUSED))
    assert again.hit and again.error == first.error
    # a corrupt entry is not trusted: computed again (and the same)
    (entry,) = (tmp_path / "cache").glob("calibration-*.json")
    entry.write_text(entry.read_text()[:-20], encoding="utf-8")
    third = calibrate_cached(NOMINAL, NOMINAL, ExperimentOptions(**_REFUSED))
    assert not third.hit and third.error == first.error
    with pytest.raises(CalibrationError, match="controller.calibrate.*too little excitation"):
        controller_model(NOMINAL, {"calibrate": _REFUSED})
    with pytest.raises(CalibrationError, match="too little excitation"):
        run_line(LINE_SCENARIOS["line-slow"], "flexible", NOMINAL, {"calibrate": _REFUSED})


def test_controller_calibrate_bad_values_name_the_option():
    from studies.line import controller_model

    with pytest.raises(ParameterError, match="controller.calibrate"):
        controller_model(NOMINAL, {"calibrate": "yes"})
    with pytest.raises(ParameterError, match="controller.calibrate.amplitude"):
        controller_model(NOMINAL, {"calibrate": {"amplitude": -1.0}})
    with pytest.raises(ParameterError, match="controller.calibrate"):
        controller_model(NOMINAL, {"calibrate": {"amplitud": 10.0}})


def test_calibration_key_depends_on_the_plant_and_not_on_the_runs_noise_seed():
    from control.calibration import calibration_key
    from studies.line import calibration_inputs

    # two runs on one noisy plant with their own noise seeds share one calibration (the experiment's seed)
    noisy = load_robot(None, {"sensors": {"strain_noise": 2e-6, "seed": 11}})
    keys = {calibration_key(*calibration_inputs(noisy.replace(sensors={"seed": seed}), {}, True))
            for seed in (11, 12)}
    assert len(keys) == 1
    plant, nominal, _ = calibration_inputs(noisy, {}, {"seed": 4})
    assert plant.sensors.seed == nominal.sensors.seed == 4 and plant.sensors.strain_noise == 2e-6
    assert nominal.sensors.strain_noise == 2e-6  # the lab knows its sensors' data sheet

    options = ExperimentOptions()
    thin = load_robot(None, VARIANTS["thickness-10%"])
    assert calibration_key(NOMINAL, NOMINAL, options) != calibration_key(thin, NOMINAL, options)
    assert calibration_key(NOMINAL, NOMINAL, options) != calibration_key(NOMINAL, NOMINAL,
                                                                         ExperimentOptions(seed=1))
    assert calibration_key(NOMINAL, NOMINAL, options) == calibration_key(default_robot(), default_robot(), options)


def test_study_and_run_calibrate_set_every_runs_option(tmp_path):
    from lambda_exu.cli import build_parser
    from lambda_exu.commands.run import configs_from_args
    from studies.config import load_study

    study = tmp_path / "s.toml"
    study.write_text('calibrate = true\n[base]\nscenario = "line-fast"\n[grid]\ncontroller = ["rigid", '
                     '"flexible"]\n')
    runs = load_study(study).expand()
    assert [dict(r.config.controller_options)["calibrate"] for r in runs] == [True, True]
    study.write_text('calibrate = "yes"\n[base]\nscenario = "line-fast"\n')
    with pytest.raises(ParameterError, match="calibrate"):
        load_study(study)
    (config,) = configs_from_args(build_parser().parse_args(["run", "line-fast", "--controller", "flexible",
                                                             "--calibrate"]))
    assert dict(config.controller_options)["calibrate"] is True
    (plain,) = configs_from_args(build_parser().parse_args(["run", "line-fast", "--controller", "flexible"]))
    assert "calibrate" not in plain.controller_options
