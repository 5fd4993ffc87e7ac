"""Issue targets under realistic sensor noise, on the 11-DOF plant (seeded runs of the registered scenarios).

Flexible controller (its default estimator: the Kalman filter on the lines, the contact estimator in contact),
the realistic sensor preset, seeded replicates (two in the default suite, five in the slow test): the worst
replicate must meet

* line-slow NRMSE ≤ 0.05 %; line-fast NRMSE ≤ 0.5 %, osc ≤ 1 mm;
* drive-force change per sample ≤ 1 N rms on the lines, ≤ 2 N in contact; drive force rms ≤ 1.5 × its
  noise-free value + 0.5 N; peak drive force ≤ 120 N (80 % of the 150 N limit), noise-free and noisy;
* the flexible controller better than the rigid one on rms, max and osc (lines) and on the paper's contact
  metrics, noise-free and noisy;
* known surface: force NRMSE ≤ 2 %, position NRMSE ≤ 1 %; no contact loss (issue 11);
* the wall's friction μ ∈ {0, 0.05, 0.1, 0.2, 0.3} and damping × 0.1 / × 10, none of them told to the controller:
  known surface position NRMSE ≤ 1 %, force NRMSE ≤ 2 %; unknown surface force accuracy ≥ 99 %, whole-slide
  velocity accuracy ≥ 95 %; no contact loss (issue 12).

A target not met is an xfail(strict) with the measured number (docs/decisions/017-contact-effort.md,
019-force-estimate-under-noise.md).
"""

from __future__ import annotations

import functools

import pytest

from studies.config import ScenarioConfig, derive_seed
from studies.scenarios import run_scenario

SEEDS_FAST = 2
SEEDS_FULL = 5


@functools.cache
def _run(scenario: str, controller: str, sensors: str | None, replicate: int = 0, wall: tuple = (),
         calibrate_wall: bool = False) -> dict:
    options = dict(wall)
    config = ScenarioConfig(scenario, controller=controller, sensors=sensors, scenario_options=options)
    # the seed of the uncalibrated run, so that the calibrated run sees the same sensor noise in its task
    config = ScenarioConfig(scenario, controller=controller, sensors=sensors, scenario_options=options,
                            seed=derive_seed(2024, config, replicate),
                            controller_options={"calibrate_wall": True} if calibrate_wall else {})
    out = run_scenario(config)
    assert out["status"] == "ok", out.get("error")
    return out


def _check_line_targets(seeds: int) -> None:
    for scenario, bound in (("line-slow", 5e-4), ("line-fast", 5e-3)):
        clean = _run(scenario, "flexible", None)
        rigid_clean = _run(scenario, "rigid", None)
        for rep in range(seeds):
            noisy = _run(scenario, "flexible", "realistic", rep)
            rigid = _run(scenario, "rigid", "realistic", rep)
            assert noisy["nrmse"] <= bound, (scenario, rep, noisy["nrmse"])
            assert noisy["osc_m"] <= 1e-3
            for run in (clean, noisy):
                assert run["drive_force_step_rms_n"] <= 1.0, (scenario, rep, run["drive_force_step_rms_n"])
                assert run["peak_drive_force_n"] <= 120.0, (scenario, rep, run["peak_drive_force_n"])
                assert run["saturated_samples"] == 0
            assert noisy["drive_force_rms_n"] <= 1.5 * clean["drive_force_rms_n"] + 0.5
            for flex, rig in ((clean, rigid_clean), (noisy, rigid)):
                for key in ("rms_m", "max_m", "osc_m"):
                    assert flex[key] < rig[key], (scenario, key)


@pytest.mark.slow
def test_line_targets_with_realistic_sensors():
    _check_line_targets(SEEDS_FAST)


@pytest.mark.slow
def test_line_targets_with_realistic_sensors_five_seeds():
    _check_line_targets(SEEDS_FULL)


@pytest.mark.slow
def test_the_noise_reaches_the_controller():
    # the realistic preset is on: the noisy run differs from the noise-free one, and seeds differ. On the slow
    # line the noise-free drive force hardly changes from sample to sample (the feed-forward's own change), so
    # what the noise adds stands out: measured 0.0018 N noise-free, 0.137 N with either seed (x75), and the
    # controller's tip estimate off by 4 um noise-free, 50-54 um noisy (x13). (On line-fast the trajectory's own
    # change per sample, 0.178 N, hides most of it: 0.22 N noisy, x1.24.)
    clean, a, b = (_run("line-slow", "flexible", None), _run("line-slow", "flexible", "realistic", 0),
                   _run("line-slow", "flexible", "realistic", 1))
    for noisy in (a, b):
        assert noisy["drive_force_step_rms_n"] > 10 * clean["drive_force_step_rms_n"]
        assert noisy["tip_estimate_rms_m"] > 3 * clean["tip_estimate_rms_m"]
    assert a["nrmse"] != b["nrmse"]


# ---------------------------------------------------------------------------------------------- contact
CONTACT = ("known-surface", "unknown-surface")
#: the paper's contact metrics and whether larger is better
PAPER_CONTACT_METRICS = {"known-surface": {"force_nrmse": False, "position_nrmse": False},
                         "unknown-surface": {"force_accuracy": True, "velocity_accuracy_slide": True}}


def _check_contact_targets(seeds: int) -> None:
    for scenario in CONTACT:
        clean = _run(scenario, "flexible", None)
        rigid_clean = _run(scenario, "rigid", None)
        for rep in range(seeds):
            noisy = _run(scenario, "flexible", "realistic", rep)
            rigid = _run(scenario, "rigid", "realistic", rep)
            for run in (clean, noisy):
                assert run["drive_force_step_rms_n"] <= 2.0, (scenario, rep, run["drive_force_step_rms_n"])
                assert run["peak_drive_force_n"] <= 120.0, (scenario, rep, run["peak_drive_force_n"])
                assert run["saturated_samples"] == 0
                assert run["contact_losses"] == 0
                if scenario == "known-surface":
                    assert run["force_nrmse"] <= 0.02 and run["position_nrmse"] <= 0.01, (rep, run["force_nrmse"])
            assert noisy["drive_force_rms_n"] <= 1.5 * clean["drive_force_rms_n"] + 0.5, (scenario, rep)
            for flex, rig in ((clean, rigid_clean), (noisy, rigid)):
                for key, larger in PAPER_CONTACT_METRICS[scenario].items():
                    assert (flex[key] > rig[key]) if larger else (flex[key] < rig[key]), (scenario, rep, key)


def test_contact_effort_and_known_surface_targets_with_realistic_sensors():
    _check_contact_targets(SEEDS_FAST)


@pytest.mark.slow
def test_contact_effort_and_known_surface_targets_with_realistic_sensors_five_seeds():
    _check_contact_targets(SEEDS_FULL)


def _check_unknown_surface_accuracy(seeds: int) -> None:
    for rep in range(seeds):
        noisy = _run("unknown-surface", "flexible", "realistic", rep)
        assert noisy["force_accuracy"] >= 0.99 and noisy["velocity_accuracy_slide"] >= 0.95, rep


_SPEC_UNKNOWN_NOT_MET = pytest.mark.xfail(
    strict=True, reason="not met: force accuracy 98.92 % (rep 1; reps 0-4: 99.08 / 98.92 / 99.05 / 99.04 / 99.13 %, "
                        "whole-slide velocity 96.45-96.77 %, met) with the friction's axial share in the tool "
                        "(decision 112); 99.11 % worst of 5 before it")


@_SPEC_UNKNOWN_NOT_MET
def test_unknown_surface_force_and_velocity_targets_with_realistic_sensors():
    _check_unknown_surface_accuracy(SEEDS_FAST)


@pytest.mark.slow
@_SPEC_UNKNOWN_NOT_MET
def test_unknown_surface_force_and_velocity_targets_with_realistic_sensors_five_seeds():
    _check_unknown_surface_accuracy(SEEDS_FULL)


# ---------------------------------------------------------------------------------------------- walls (issue 12)
#: the wall variants: the SPEC wall has mu = 0.1 and damping 50 N s/m; the controller is told neither
WALLS = {"mu-0": {"wall_friction": 0.0}, "mu-0.05": {"wall_friction": 0.05}, "mu-0.1": {"wall_friction": 0.1},
         "mu-0.2": {"wall_friction": 0.2}, "mu-0.3": {"wall_friction": 0.3}, "damping-x0.1": {"wall_damping": 5.0},
         "damping-x10": {"wall_damping": 500.0}}
#: measured where a target is not met: (wall, scenario, sensors) -> the measured numbers (worst of 2 seeds;
#: docs/decisions/019-force-estimate-under-noise.md, 503's last section)
_WALL_NOT_MET = {
    # the known surface uncalibrated: the breakaway lag of a friction the controller is not told (decision 018);
    # with the friction's axial share in the tool (decision 112) from mu = 0.2 on; every wall met with the wall
    # calibrated first (calibrate_wall, decision 020, the test below)
    ("mu-0.2", "known-surface", None): "position NRMSE 1.16 % (target 1 %; force 1.22 %, met); calibrated 0.41 %",
    ("mu-0.2", "known-surface", "realistic"): "position NRMSE 1.15 % (force 1.89 %, met); met with calibrate_wall",
    ("mu-0.3", "known-surface", None): "position NRMSE 1.71 % (force 1.56 %, met); calibrated 0.48 %",
    ("mu-0.3", "known-surface", "realistic"): "force NRMSE 2.55 %, position NRMSE 1.71 %; met with calibrate_wall",
    # unknown surface: the force sensor's noise in the slide's ramps (decision 019); worse with the friction's
    # axial share in the tool (decision 112: the force law regulates a reading that moves with the friction)
    ("mu-0.05", "unknown-surface", "realistic"): "force accuracy 98.95 % (rep 0; whole-slide velocity 97.28 %, met)",
    ("mu-0.1", "unknown-surface", "realistic"): "force accuracy 98.78 % (rep 0; whole-slide velocity 96.32 %, met)",
    ("mu-0.2", "unknown-surface", "realistic"): "force accuracy 98.38 % (rep 1; whole-slide velocity 95.04 %, met)",
    ("mu-0.3", "unknown-surface", "realistic"): "force accuracy 97.86 %, whole-slide velocity 93.46 % (rep 0)",
    ("damping-x10", "unknown-surface", "realistic"): "force accuracy 98.97 % (rep 1; whole-slide velocity 96.43 %, "
                                                     "met)",
}


def _wall_case(wall: str, scenario: str, sensors: str | None):
    reason = _WALL_NOT_MET.get((wall, scenario, sensors))
    marks = [pytest.mark.xfail(strict=True, reason=f"not met: {reason}")] if reason else []
    if sensors:
        marks.append(pytest.mark.slow)
    return pytest.param(wall, scenario, sensors, id=f"{wall}-{scenario}-{sensors or 'noise-free'}", marks=marks)


@pytest.mark.parametrize("wall,scenario,sensors", [_wall_case(w, sc, se) for w in WALLS for sc in CONTACT
                                                    for se in (None, "realistic")])
def test_wall_friction_and_damping_not_told_to_the_controller(wall, scenario, sensors):
    for rep in range(SEEDS_FAST if sensors else 1):
        run = _run(scenario, "flexible", sensors, rep, tuple(sorted(WALLS[wall].items())))
        assert run["status"] == "ok" and run["contact_losses"] == 0
        if scenario == "known-surface":
            assert run["position_nrmse"] <= 0.01 and run["force_nrmse"] <= 0.02, (rep, run["position_nrmse"],
                                                                                   run["force_nrmse"])
        else:
            assert run["force_accuracy"] >= 0.99 and run["velocity_accuracy_slide"] >= 0.95, (
                rep, run["force_accuracy"], run["velocity_accuracy_slide"])


def _calibrated_case(wall: str, sensors: str | None):
    return pytest.param(wall, sensors, id=f"{wall}-{sensors or 'noise-free'}",
                        marks=[pytest.mark.slow] if sensors else [])


@pytest.mark.parametrize("wall,sensors", [_calibrated_case(w, se) for w in WALLS for se in (None, "realistic")])
def test_known_surface_with_the_wall_calibrated_meets_the_targets_on_every_wall(wall, sensors):
    """Issue 12 item 3: the wall's friction identified by a probe pass (``controller.calibrate_wall``,
    docs/decisions/020-wall-friction-probe.md) and told to the known surface's compensation with the tool's lever.
    Measured noise-free (force / position NRMSE; the friction's axial share in the tool, decision 112): μ 0
    0.46 / 0.29 %, 0.05 0.54 / 0.32 %, 0.1 0.59 / 0.35 %, 0.2 0.77 / 0.41 %, 0.3 0.85 / 0.48 % (uncalibrated μ 0.3:
    1.56 / 1.71 %, the xfails above); the identified μ within 0.004 of the wall's (asserted: 0.02)."""
    for rep in range(SEEDS_FAST if sensors else 1):
        run = _run("known-surface", "flexible", sensors, rep, tuple(sorted(WALLS[wall].items())), True)
        assert run["status"] == "ok" and run["contact_losses"] == 0 and run["saturated_samples"] == 0
        assert run["position_nrmse"] <= 0.01 and run["force_nrmse"] <= 0.02, (rep, run["position_nrmse"],
                                                                               run["force_nrmse"])
        assert run["drive_force_step_rms_n"] <= 2.0
        assert abs(run["wall_friction_identified"] - WALLS[wall].get("wall_friction", 0.1)) < 0.02
