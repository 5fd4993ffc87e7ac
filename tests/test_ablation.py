"""The ablation presets and study (issue 16): the paper's controller as printed, our departures one at a time."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from control.factories import DEPARTURES, PRESETS, preset_options
from control.registry import get_controller
from studies.config import ScenarioConfig, StudyConfig
from studies.runner import execute_run

STUDY = Path(__file__).resolve().parents[1] / "studies" / "ablation.toml"


def _run(scenario: str, controller: str, options: dict | None = None, **scenario_options):
    """One run through the study runner (noise-free, the study's seed): its record (status, metrics, series,
    error, failed_at_s)."""
    config = ScenarioConfig(scenario=scenario, controller=controller, controller_options=options or {},
                            scenario_options=scenario_options)
    spec = StudyConfig(name="t", base=(config,), seed=2024).expand()[0]
    return execute_run("studies.scenarios:run_scenario", spec)


def _same(a, b, ok: bool = True) -> None:
    """Bit-identical runs: the same status (``ok``: "ok"), metrics and every time series (the applied drive
    forces too)."""
    assert a["status"] == b["status"]
    if ok:
        assert a["status"] == "ok"
    assert a["error"] == b["error"]
    timing = {"controller_s"}  # wall time of the controller, not a result
    assert {k: v for k, v in a["metrics"].items() if k not in timing} == \
        {k: v for k, v in b["metrics"].items() if k not in timing}
    assert set(a["series"]) == set(b["series"]) and "u_applied" in a["series"]
    for key in a["series"]:
        assert np.array_equal(a["series"][key], b["series"][key], equal_nan=True), key


def test_presets_are_the_options_they_name():
    # as printed: every departure off; each one on its own for the -no- presets; the chain cumulative
    every = tuple(d.key for d in DEPARTURES)
    assert PRESETS["flexible-paper"] == ("flexible", every, False)
    assert PRESETS["flexible-printed"] == ("flexible", every, True)
    assert PRESETS["flexible-paper+3-dynamic-inverse"][1] == every[3:]
    assert preset_options("line", every) == {
        "output_weight": 1.0, "gains": "pd", "inverse": "moore-penrose", "feedforward": False,
        "estimator": {"kind": "gauge", "rate": "differentiator"}, "disturbance_compensation": False,
        "elastic_feedforward": False}
    assert preset_options("known-surface", every) == {
        "position": {"output_weight": 1.0, "inverse": "moore-penrose", "feedforward": False},
        "position_gains": "pd",
        "estimator": {"rate": "differentiator", "observer_hz": 20.0, "filter_qe": False, "velocity_filter_hz": 0.0},
        "impedance": {"compensate_contact_force": False, "contact_onset": False, "contact_ramp": 0.0,
                      "press_ramp": 0.0, "force_estimator": "lowpass", "tangent_integral": 0.0,
                      "slide_shaper": "none", "slide_gain_rescale": False}}
    # without q_e feedback there is no LQR cost to choose: the earlier departure's paper value holds
    assert preset_options("line", ("lqr", "tip-cost"))["gains"] == "pd"
    assert preset_options("line", ("tip-cost",))["gains"] == "lqr-output"
    # the rigid model gets only the departures that apply to it
    assert preset_options("line", every, "rigid") == {"feedforward": False}


def test_the_study_expands_to_the_stated_variants():
    from studies.ablation import VARIANTS

    study = StudyConfig.from_toml(STUDY)
    specs = study.expand()
    controllers = list(dict.fromkeys(s.config.controller for s in specs))
    assert controllers == [v.controller for v in VARIANTS]
    assert len(VARIANTS) == 2 + len(DEPARTURES) * 2 + 8  # 2 as printed, chain, removals, 8 rigid
    assert len(specs) == 4 * len(VARIANTS) == 152
    assert VARIANTS[0].name == "paper-as-printed" and VARIANTS[0].controller == "flexible-paper"
    assert {s.config.scenario for s in specs} == {"line-slow", "line-fast", "known-surface", "unknown-surface"}
    chain = [v for v in VARIANTS if v.group == "added"]
    assert [len(v.off) for v in chain] == list(range(len(DEPARTURES) - 1, -1, -1))
    assert chain[-1].controller == "flexible"


def test_user_options_on_top_of_a_preset():
    # a user's option is merged over the preset's (theirs wins); an unknown key is still refused
    from control.registry import ControllerTask
    from control.trajectory import line_trajectory
    from fem_data.errors import ParameterError
    from fem_data.parameters import load_robot
    from lambda_exu.kinematics import rigid_pose

    robot = load_robot()
    E0 = rigid_pose(robot, *robot.s_nominal).E
    task = ControllerTask("line", E0, trajectory=line_trajectory(robot, E0, E0 + [0.1, -0.1], 0.4, t_start=0.1))
    make = get_controller("flexible-paper")
    ctrl = make(robot, task, 1e-3, {"output_weight": 0.7, "estimator": {"rate": "observer"}})
    assert ctrl.model.output_weight == 0.7 and ctrl.options.inverse == "moore-penrose"
    assert ctrl.estimator.options.rate == "observer" and ctrl.estimator.options.kind == "gauge"
    assert not ctrl.gains.K_E.any()  # the preset's PD: no q_e feedback
    with pytest.raises(ParameterError, match="controller.bogus"):
        make(robot, task, 1e-3, {"bogus": 1})


def test_as_printed_fails_on_line_fast_and_the_printed_sign_earlier():
    # measured: the as-printed flexible controller (tip output, PD, Moore-Penrose, differentiated q_e) drives
    # carriage 1 off the rail at 0.6855 s; with the printed sign of eq. (10) too the carriages close in until
    # joint C is unreachable at 0.276 s
    paper = _run("line-fast", "flexible-paper")
    assert paper["status"] == "failed"
    assert "carriage 1" in paper["error"] and "left the rail" in paper["error"]
    assert paper["failed_at_s"] == pytest.approx(0.6855, abs=2e-3)
    assert len(paper["series"]["t"]) > 0 and paper["series"]["t"][-1] <= paper["failed_at_s"]  # partial series kept
    printed = _run("line-fast", "flexible-printed")
    assert printed["status"] == "failed" and printed["failed_at_s"] == pytest.approx(0.276, abs=2e-3)


@pytest.mark.slow
def test_switches_change_only_what_they_name():
    # a departure switched on explicitly is the default; a preset is the options it names
    _same(_run("line-fast", "flexible", {"elastic_feedforward": True}), _run("line-fast", "flexible"))
    _same(_run("line-fast", "flexible-no-kalman"), _run("line-fast", "flexible", {"estimator": {"kind": "gauge"}}))
    # the rigid model: "pd" is its default gains, and line tasks have no contact departure
    _same(_run("line-fast", "rigid", {"gains": "pd"}), _run("line-fast", "rigid"))
    _same(_run("line-fast", "rigid-no-contact-comp"), _run("line-fast", "rigid"))


@pytest.mark.slow
def test_line_only_departures_leave_contact_runs_identical():
    _same(_run("known-surface", "flexible-no-kalman"), _run("known-surface", "flexible"))
    # the paper's controller assumes no wall friction, as the default now does: the option is a no-op on it.
    # This run (the as-printed controller at the drive limits) is chaotic: a change of the contact moment by
    # 1e-15 relative decides whether it ends or fails near 1 s (docs/decisions/104-speed.md), so only its
    # identity with the option is asserted, not its status
    _same(_run("unknown-surface", "flexible-paper", {"impedance": {"friction_estimate": 0.0}}),
          _run("unknown-surface", "flexible-paper"), ok=False)


@pytest.mark.slow
def test_reduced_study_end_to_end(tmp_path):
    from lambda_exu.cli import main

    out = tmp_path / "abl"
    code = main(["study", str(STUDY), "--out", str(out), "--no-progress", "--backend", "serial",
                 "--set", 'grid.controller=["flexible-paper","flexible","rigid-paper","rigid"]'])
    assert code == 1  # as printed fails
    table = pd.read_csv(out / "ablation_table.csv")
    for column in ("variant", "scenario", "controller", "status", "failed_at_s", "error", "nrmse", "force_nrmse",
                   "force_accuracy", "drive_force_rms_n", "saturated_samples"):
        assert column in table.columns
    assert table["variant"].iloc[0] == "paper-as-printed"
    assert len(table) == 16
    fast = table[(table["variant"] == "paper-as-printed") & (table["scenario"] == "line-fast")].iloc[0]
    assert fast["status"] == "failed" and fast["failed_at_s"] == pytest.approx(0.6855, abs=2e-3)
    assert "left the rail" in fast["error"]
    default = table[(table["variant"] == "default") & (table["scenario"] == "line-fast")].iloc[0]
    assert default["status"] == "ok" and default["nrmse"] < 0.005
    needs = pd.read_csv(out / "ablation_needs.csv", keep_default_na=False)
    assert len(needs) == 18
    assert needs.set_index("key").loc["line-fast.nrmse", "as_printed"] == "not met (run failed)"
    assert needs.set_index("key").loc["line-fast.nrmse", "default"] == "met"
    assert (out / "figures" / "ablation.png").is_file()
    assert json.loads((out / "report.json").read_text())["counts"]["total"] == 16


def test_run_json_of_a_failed_preset(capsys):
    from lambda_exu.cli import main

    assert main(["run", "line-fast", "--controller", "flexible-printed", "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "failed" and "joint C is unreachable" in data["error"]
    assert data["failed_at_s"] == pytest.approx(0.276, abs=2e-3) and not math.isnan(data["failed_at_s"])
