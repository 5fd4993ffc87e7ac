"""Controllers by name or reference (control.registry): resolution, errors, the task, and scenarios using it."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest

from control import factories
from control.position import PositionController
from control.registry import ControllerTask, available_controllers, get_controller, register_controller
from control.trajectory import line_trajectory
from fem_data.errors import ParameterError
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose
from studies.config import ScenarioConfig, StudyConfig
from studies.contact import CONTACT_SCENARIOS, run_contact
from studies.runner import run_study

FACTORY = """
from control.registry import ControllerTask
import numpy as np

class Zero:
    sample_time = 1e-3
    def __call__(self, reading):
        return np.zeros(2)

def make(robot, task, sample_time, options):
    return Zero()

def too_few(robot):
    return Zero()

not_callable = 3
"""


@pytest.fixture
def factory_file(tmp_path):
    path = tmp_path / "my_ctrl.py"
    path.write_text(FACTORY)
    return path


def _line_task(robot=None):
    robot = robot or default_robot()
    E0 = rigid_pose(robot, *robot.s_nominal).E
    return ControllerTask("line", start=E0, trajectory=line_trajectory(robot, E0, E0 + [0.1, -0.1], 0.5))


def test_registered_names_are_the_paper_controllers():
    assert {"rigid", "flexible"} <= set(available_controllers())
    assert get_controller("rigid") is factories.rigid and get_controller("flexible") is factories.flexible
    robot = default_robot()
    ctrl = get_controller("flexible")(robot, _line_task(robot), robot.sample_time, {})
    assert isinstance(ctrl, PositionController) and ctrl.model.flexible and ctrl.sample_time == robot.sample_time
    # PositionOptions fields pass through; gains = "lqr" replaces the rigid model's default (pole placement) gains
    assert ctrl.model.output_weight == 0.7
    assert get_controller("flexible")(robot, _line_task(robot), 1e-3, {"output_weight": 1.0}).model.output_weight == 1
    default = get_controller("rigid")(robot, _line_task(robot), robot.sample_time, {})
    lqr = get_controller("rigid")(robot, _line_task(robot), robot.sample_time, {"gains": "lqr"})
    assert not np.allclose(lqr.gains.K_P, default.gains.K_P)
    with pytest.raises(ParameterError, match="controller.impedance.nope"):
        factories.impedance_options(0.3, {"impedance": {"nope": 1}})


def test_file_and_module_references(factory_file, tmp_path, monkeypatch):
    make = get_controller(f"{factory_file}:make")
    assert callable(make) and make(None, None, 1e-3, {})(None).tolist() == [0.0, 0.0]
    assert get_controller(f"{factory_file}:make") is make  # the file is loaded once per process
    monkeypatch.chdir(tmp_path)
    assert get_controller("my_ctrl.py:make") is make  # relative to the current directory
    assert get_controller("control.factories:rigid") is factories.rigid  # module:function
    assert make.__module__ in sys.modules


@pytest.mark.parametrize("ref, words", [
    ("nothing", "registered controller (flexible, flexible-no-"),  # the names, presets among them
    ("missing_file.py:make", "existing Python file"),
    ("{file}:absent", "has no 'absent'"),
    ("{file}:not_callable", "callable"),
    ("{file}:too_few", "make(robot, task, sample_time, options)"),
    ("no_such_module_xyz:make", "importable module"),
    ("", "registered controller"),
])
def test_bad_references_name_controller_value_and_what_is_accepted(factory_file, ref, words):
    ref = ref.format(file=factory_file)
    with pytest.raises(ParameterError, match="controller") as err:
        get_controller(ref)
    assert err.value.name == "controller" and err.value.value == ref and words in err.value.limit


def test_a_file_that_fails_to_import_is_a_parameter_error(tmp_path):
    bad = tmp_path / "broken.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ParameterError, match="RuntimeError: boom"):
        get_controller(f"{bad}:make")


def test_register_controller_refuses_a_second_owner_and_references():
    @register_controller("test-zero")
    def zero(robot, task, sample_time, options):
        return None

    assert "test-zero" in available_controllers()
    with pytest.raises(ValueError, match="already registered"):
        register_controller("test-zero")(lambda *a: None)
    with pytest.raises(ValueError):
        register_controller("a:b")


def test_task_is_validated_and_factories_refuse_what_they_cannot_do():
    E0 = np.array([0.5, 0.3])
    with pytest.raises(ParameterError, match="task.kind"):
        ControllerTask("circle", start=E0)
    with pytest.raises(ParameterError, match="task.trajectory"):
        ControllerTask("line", start=E0)
    with pytest.raises(ParameterError, match="task.v_d"):
        ControllerTask("unknown-surface", start=E0, f_d=1.0)
    task = _line_task()
    with pytest.raises(ParameterError, match="task.kind") as err:
        task.require("known-surface", controller="a press")
    assert err.value.value == "line"
    assert not task.start.flags.writeable


def test_scenario_config_accepts_registered_names_and_references_only():
    assert ScenarioConfig("line-fast", controller="examples/x.py:make").controller == "examples/x.py:make"
    assert ScenarioConfig("line-fast", controller="pkg.mod:make").controller == "pkg.mod:make"
    with pytest.raises(ParameterError, match="controller") as err:
        ScenarioConfig("line-fast", controller="stiff")
    assert "rigid" in err.value.limit
    with pytest.raises(ParameterError, match="base.controller"):
        StudyConfig.from_dict({"base": {"scenario": "line-fast", "controller": "stiff"}})


def test_results_row_keeps_the_reference_as_given(tmp_path):
    ref = "some/dir/ctrl.py:make"  # the toy run function never loads it
    study = StudyConfig("ref", ScenarioConfig("poly", controller=ref, scenario_options={"x": 1.0}))
    table = run_study(study, "study_functions:polynomial", tmp_path, backend="serial", progress=False)
    assert table["controller"].tolist() == [ref] and table["status"].tolist() == ["ok"]


class _Bare:
    """Our controller seen through the bare Controller protocol: sample_time and __call__ only."""

    def __init__(self, inner):
        self.sample_time = inner.sample_time
        self._inner = inner

    def __call__(self, reading):
        return self._inner(reading)


@register_controller("test-bare-flexible")
def bare_flexible(robot, task, sample_time, options):
    return _Bare(factories.flexible(robot, task, sample_time, options))


@pytest.mark.slow
def test_contact_metrics_of_a_controller_without_windows_fall_back_to_the_scenario():
    sc = replace(CONTACT_SCENARIOS["known-surface"], slide_length=0.15, hold=0.05)
    ours = run_contact(sc, "flexible")
    bare = run_contact(sc, "test-bare-flexible")
    assert bare.controller == "test-bare-flexible"
    assert ours.info["status"] == bare.info["status"] == "ok"
    # the same controller, so the same motion; the known path's windows are the controller's
    for key in ("force_nrmse", "force_accuracy", "contact_losses", "peak_force_n", "first_contact_s"):
        assert bare.metrics[key] == pytest.approx(ours.metrics[key], rel=1e-12), key
    # the desired contact point: the known path at t instead of the controller's log (which holds the set point
    # it commands for the next sample, t + 1 ms): they differ by about one sample of the slide, 0.3 mm / 0.15 m
    assert bare.metrics["position_nrmse"] == pytest.approx(ours.metrics["position_nrmse"], abs=2.5e-3)
    assert "phase" in ours.result.data and "phase" not in bare.result.data
    # unknown surface: the slide starts at the true first contact + settle instead of the detected one (the
    # controller detects it about 30 ms later), so the windows open a little early
    sc = replace(CONTACT_SCENARIOS["unknown-surface"], hold=0.05)
    ours = run_contact(sc, "flexible")
    bare = run_contact(sc, "test-bare-flexible")
    assert math.isfinite(bare.metrics["velocity_accuracy"])
    assert bare.metrics["force_accuracy"] == pytest.approx(ours.metrics["force_accuracy"], abs=2e-3)
    assert bare.metrics["velocity_accuracy"] == pytest.approx(ours.metrics["velocity_accuracy"], abs=5e-3)
