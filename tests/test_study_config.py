"""Study configuration: TOML loading, validation messages, expansion counts, stable hashes and seeds."""

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fem_data.errors import ParameterError
from studies.config import (
    FrozenDict,
    ScenarioConfig,
    StudyConfig,
    available_studies,
    derive_seed,
    load_study,
    parse_set,
    study_path,
)
from studies.scenarios import available, get, register, run_scenario

STUDY_TOML = """
name = "demo"
description = "a test study"
seed = 11
replicates = 2

[[base]]
scenario = "line-fast"
controller = "flexible"
[base.scenario_options]
duration = 1.0
[base.robot.end_effector]
mass = 0.3
[base.plant]
step_size = 1e-4

[[base]]
scenario = "known-surface"
controller = "rigid"

[grid]
controller = ["rigid", "flexible"]
robot.long_link.material.E = [1.8e11, 2.06e11, 2.2e11]

[[zip]]
"scenario.duration" = [0.3, 1.0, 2.0, 3.0]
"plant.step_size" = [1e-4, 1e-4, 5e-5, 5e-5]
"""


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_toml_load_values_and_expansion_count(tmp_path):
    study = StudyConfig.from_toml(_write(tmp_path, STUDY_TOML))
    assert study.name == "demo" and study.seed == 11 and study.replicates == 2
    assert [b.scenario for b in study.base] == ["line-fast", "known-surface"]
    assert study.base[0].robot["end_effector"]["mass"] == 0.3
    assert study.base[0].plant["step_size"] == 1e-4
    # unquoted dotted keys in [grid] are the same paths as quoted ones
    assert dict(study.grid).keys() == {"controller", "robot.long_link.material.E"}
    runs = study.expand()
    assert len(runs) == len(study) == 2 * (2 * 3) * 4 * 2
    assert [r.index for r in runs] == list(range(len(runs)))
    assert len({r.config_hash for r in runs}) == len(runs)
    # the zip group varies together, the grid as a product
    pairs = {(r.config.scenario_options["duration"], r.config.plant["step_size"]) for r in runs}
    assert pairs == {(0.3, 1e-4), (1.0, 1e-4), (2.0, 5e-5), (3.0, 5e-5)}
    combos = {(r.config.scenario, r.config.controller, r.config.robot["long_link"]["material"]["E"]) for r in runs}
    assert len(combos) == 2 * 2 * 3
    # the robot overrides reach the parameter tree
    run = runs[0]
    robot = run.config.robot_parameters()
    assert robot.end_effector.mass == 0.3 and robot.long_link.material.E == 1.8e11
    assert run.varied["controller"] == "rigid"
    # study_to_dict round-trips
    assert StudyConfig.from_dict(study.to_dict()) == study


def test_name_defaults_to_file_stem(tmp_path):
    path = _write(tmp_path, '[base]\nscenario = "line-slow"\n', name="speed.toml")
    study = StudyConfig.from_toml(path)
    assert study.name == "speed" and len(study.expand()) == 1


def test_replicates_differ_only_in_seed():
    study = StudyConfig("r", ScenarioConfig("line-slow"), seed=5, replicates=3)
    runs = study.expand()
    assert len({r.seed for r in runs}) == 3
    assert len({r.config.to_dict()["scenario"] for r in runs}) == 1
    assert all(0 <= r.seed < 2**32 for r in runs)


def test_seed_depends_on_content_not_position():
    base = ScenarioConfig("line-slow")
    small = StudyConfig("s", base, grid={"scenario.duration": [1.0, 2.0]}, seed=7)
    large = StudyConfig("s", base, grid={"scenario.duration": [0.5, 1.0, 1.5, 2.0]}, seed=7)
    small_ids = {r.run_id for r in small.expand()}
    assert small_ids <= {r.run_id for r in large.expand()}
    other_seed = StudyConfig("s", base, grid={"scenario.duration": [1.0, 2.0]}, seed=8)
    assert small_ids.isdisjoint({r.run_id for r in other_seed.expand()})
    run = small.expand()[0]
    unseeded = base.with_value("scenario.duration", 1.0)
    assert run.seed == derive_seed(7, unseeded, 0) != derive_seed(7, unseeded, 1)


def test_hashes_stable_across_processes(tmp_path):
    path = _write(tmp_path, STUDY_TOML)
    local = [(r.run_id, r.config_hash, r.seed) for r in StudyConfig.from_toml(path).expand()]
    code = (
        "import json, sys; from studies.config import StudyConfig; "
        "print(json.dumps([(r.run_id, r.config_hash, r.seed) for r in StudyConfig.from_toml(sys.argv[1]).expand()]))"
    )
    hashes = []
    for hash_seed in ("1", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, env=env,
                             check=True, timeout=60)
        hashes.append([tuple(x) for x in json.loads(out.stdout)])
    assert hashes[0] == hashes[1] == local


def test_int_and_float_robot_overrides_hash_alike():
    a = ScenarioConfig("line-slow", robot={"long_link": {"material": {"E": 200000000000}}})
    b = ScenarioConfig("line-slow", robot={"long_link": {"material": {"E": 2e11}}})
    assert a == b and a.config_hash() == b.config_hash() and hash(a) == hash(b)
    assert isinstance(a.robot["long_link"]["material"]["E"], float)


def test_scenario_config_is_immutable_hashable_picklable():
    c = ScenarioConfig("line-slow", scenario_options={"duration": 1.0, "wall": {"tilt": 0.1}}, seed=3)
    assert pickle.loads(pickle.dumps(c)) == c
    assert {c: 1}[ScenarioConfig.from_dict(c.to_dict())] == 1
    with pytest.raises(TypeError):
        c.scenario_options["duration"] = 2.0
    with pytest.raises(AttributeError):
        c.scenario = "x"
    assert c.with_value("scenario.wall.tilt", 0.2).get_value("scenario.wall.tilt") == 0.2
    assert c.get_value("scenario.wall.tilt") == 0.1
    assert c.flat() == {"scenario": "line-slow", "controller": "flexible", "seed": 3,
                        "scenario.duration": 1.0, "scenario.wall.tilt": 0.1}
    assert isinstance(c.scenario_options["wall"], FrozenDict)


@pytest.mark.parametrize(
    "text, name",
    [
        ('[base]\nscenario = "a"\n[grid]\n"robot.long_link.length" = [0.7, -0.1]\n', "robot.long_link.length"),
        ('[base]\nscenario = "a"\n[grid]\n"robot.long_link.colour" = [1]\n', "robot.long_link.colour"),
        ('[base]\nscenario = "a"\n[base.robot.tool]\nstiffness = 0\n', "base.robot.tool.stiffness"),
        ('[base]\nscenario = "a"\n[base.plant]\nstep_size = 0.0\n', "base.plant.step_size"),
        ('[base]\nscenario = "a"\ncolour = 1\n', "base.colour"),
        ('[base]\ncontroller = "rigid"\n', "base.scenario"),
        ('colour = 1\n[base]\nscenario = "a"\n', "colour"),
        ('seed = -1\n[base]\nscenario = "a"\n', "seed"),
        ('replicates = 0\n[base]\nscenario = "a"\n', "replicates"),
        ('[base]\nscenario = "a"\n[grid]\n"plant.step_size" = []\n', "plant.step_size"),
        ('[base]\nscenario = "a"\n[grid]\n"wheel.size" = [1]\n', "wheel.size"),
        ('[base]\nscenario = "a"\n[[zip]]\n"scenario.x" = [1, 2]\n"scenario.y" = [1, 2, 3]\n', "scenario.y"),
        ('[base]\nscenario = "a"\n[grid]\n"scenario.x" = [1]\n[[zip]]\n"scenario.x" = [2]\n', "scenario.x"),
        ('name = "x"\n', "base"),
        ('[base\nscenario = "a"\n', "study file"),
    ],
)
def test_bad_input_names_the_parameter(tmp_path, text, name):
    with pytest.raises(ParameterError) as err:
        StudyConfig.from_toml(_write(tmp_path, text))
    assert err.value.name == name
    assert name in str(err.value)


def test_parse_set_values():
    got = parse_set(["plant.step_size=5e-5", "controller=rigid", "grid.scenario.duration=[0.5, 1]",
                     "scenario.noise=true", 'scenario.label="a=b"', "study.seed = 4"])
    assert got == {"plant.step_size": 5e-5, "controller": "rigid", "grid.scenario.duration": [0.5, 1],
                   "scenario.noise": True, "scenario.label": "a=b", "study.seed": 4}
    with pytest.raises(ParameterError) as err:
        parse_set(["plant.step_size"])
    assert err.value.name == "--set"


def test_overrides_fix_add_and_reseed(tmp_path):
    study = load_study(_write(tmp_path, STUDY_TOML))
    fixed = study.with_overrides({"controller": "rigid", "scenario.duration": 0.5})
    runs = fixed.expand()
    assert {r.config.controller for r in runs} == {"rigid"}
    assert {r.config.scenario_options["duration"] for r in runs} == {0.5}
    # the zip group keeps its other path
    assert {r.config.plant["step_size"] for r in runs} == {1e-4, 5e-5}
    assert len(runs) == 2 * 3 * 4 * 2
    assert len({r.config_hash for r in runs}) == 2 * 3 * 2 * 2  # (1e-4, 1e-4, 5e-5, 5e-5): two distinct
    wider = load_study(_write(tmp_path, STUDY_TOML), parse_set(["grid.robot.end_effector.mass=[0.2, 0.3]"]))
    assert len(wider.expand()) == 2 * len(study.expand())
    reseeded = study.with_overrides({"study.seed": 12, "study.replicates": 1})
    assert len(reseeded.expand()) == len(study.expand()) // 2
    assert {r.seed for r in reseeded.expand()}.isdisjoint({r.seed for r in study.expand()})
    with pytest.raises(ParameterError) as err:
        study.with_overrides({"robot.long_link.length": -1.0})
    assert err.value.name == "robot.long_link.length"
    with pytest.raises(ParameterError) as err:
        study.with_overrides({"study.colour": 1})
    assert err.value.name == "study.colour"


def test_named_studies_lookup(tmp_path):
    named = available_studies()
    for name, path in named.items():
        assert study_path(name) == path
    with pytest.raises(ParameterError) as err:
        study_path("no-such-study")
    assert err.value.name == "study" and "named study" in str(err.value)
    path = _write(tmp_path, '[base]\nscenario = "a"\n')
    assert study_path(str(path)) == path
    with pytest.raises(ParameterError):
        study_path(str(tmp_path / "missing.toml"))


def test_scenario_registry():
    import study_functions

    assert get("test-poly") is study_functions.registered_poly and "test-poly" in available()
    config = ScenarioConfig("test-poly", scenario_options={"x": 2.0})
    assert run_scenario(config)["y"] == 4.0 + 0.7
    with pytest.raises(ValueError):
        register("test-poly")(study_functions.polynomial)  # a second function under the same name
    with pytest.raises(ParameterError) as err:
        get("no-such-scenario")
    assert err.value.name == "scenario" and "test-poly" in str(err.value)


def test_sensor_preset_applies_under_the_robot_overrides():
    from fem_data.parameters import SENSOR_PRESETS, sensor_preset

    plain = ScenarioConfig("line-fast")
    assert "sensors" not in plain.to_dict()  # the default leaves the hash of existing runs as it was
    real = ScenarioConfig("line-fast", sensors="realistic")
    s = real.robot_parameters().sensors
    assert (s.encoder_noise, s.encoder_velocity_noise, s.encoder_resolution, s.strain_noise, s.force_noise) == (
        1e-5, 1e-3, 1e-6, 2e-6, 0.02)
    assert real.config_hash() != plain.config_hash()
    assert ScenarioConfig.from_dict(real.to_dict()) == real
    # an explicit robot override wins over the preset
    mixed = ScenarioConfig("line-fast", sensors="realistic", robot={"sensors": {"strain_noise": 1e-6}})
    assert mixed.robot_parameters().sensors.strain_noise == 1e-6
    assert mixed.robot_parameters().sensors.force_noise == 0.02
    assert plain.with_value("sensors", "realistic") == real
    assert set(SENSOR_PRESETS["ideal"].values()) == {0.0}
    with pytest.raises(ParameterError, match="sensors"):
        ScenarioConfig("line-fast", sensors="noisy")
    with pytest.raises(ParameterError, match="sensor preset"):
        sensor_preset("lab")
