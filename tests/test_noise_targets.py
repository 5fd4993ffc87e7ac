"""Issue targets under realistic sensor noise, on the 11-DOF plant (seeded runs of the registered scenarios).

Flexible controller (its default estimator, the Kalman filter on the lines), the realistic sensor preset,
seeded replicates (two in the default suite, five in the slow test): the worst replicate must meet

* line-slow NRMSE ≤ 0.05 %; line-fast NRMSE ≤ 0.5 %, osc ≤ 1 mm;
* drive-force change per sample ≤ 1 N rms on the lines; drive force rms ≤ 1.5 × its noise-free value + 0.5 N;
  peak drive force ≤ 120 N (80 % of the 150 N limit), noise-free and noisy;
* the flexible controller better than the rigid one on rms, max and osc, noise-free and noisy.

The contact targets are not met; each is an xfail(strict) with the measured number.
"""

from __future__ import annotations

import functools

import pytest

from studies.config import ScenarioConfig, derive_seed
from studies.scenarios import run_scenario

SEEDS_FAST = 2
SEEDS_FULL = 5


@functools.cache
def _run(scenario: str, controller: str, sensors: str | None, replicate: int = 0) -> dict:
    config = ScenarioConfig(scenario, controller=controller, sensors=sensors)
    config = ScenarioConfig(scenario, controller=controller, sensors=sensors,
                            seed=derive_seed(2024, config, replicate))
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


@pytest.mark.xfail(strict=True, reason="not met: in contact the drive force changes by 2.6 (unknown) / 2.9 N "
                                       "(known) rms per sample noise-free and 7.4 / 11.9 N with realistic sensors "
                                       "(target 2 N); the Kalman filter is not tuned for contact")
@pytest.mark.slow
def test_contact_drive_force_change_per_sample():
    for scenario in ("known-surface", "unknown-surface"):
        for sensors in (None, "realistic"):
            assert _run(scenario, "flexible", sensors)["drive_force_step_rms_n"] <= 2.0


@pytest.mark.xfail(strict=True, reason="not met: unknown surface with realistic sensors, force accuracy 98.9 % "
                                       "(target 99 %), whole-slide velocity accuracy 87.7 % (target 95 %; "
                                       "88.4 % noise-free); noise-free force accuracy 99.28 % (target 99.5 %)")
@pytest.mark.slow
def test_unknown_surface_force_and_velocity_targets():
    noisy = _run("unknown-surface", "flexible", "realistic")
    clean = _run("unknown-surface", "flexible", None)
    assert noisy["force_accuracy"] >= 0.99 and noisy["velocity_accuracy_slide"] >= 0.95
    assert clean["force_accuracy"] >= 0.995
