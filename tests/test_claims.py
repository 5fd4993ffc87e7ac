"""The headline claims on the 11-DOF plant: the paper's Section 5 (its published bounds), our stricter targets,
and flexible against rigid with margins that tell the two controllers apart.

The eight runs of ``lambda-exu study paper`` (its configurations, ``studies/paper.toml``) run once per module
through :func:`studies.scenarios.run_scenario`, the path of a study worker. Every bound is a published value
(the paper's), one of our targets (``studies.paper.BENCHMARKS``, SPEC section 7), or a ratio between the two
controllers on the same plant; none is set at a measured value. A target we do not meet is a strict xfail that
gives the measured number (it turns into a failure the day it is met, so the bound gets asserted then).

Measured on the default robot (flexible / rigid): line-slow NRMSE 0.0022 / 0.40 %; line-fast NRMSE 0.186 /
27.1 %, osc 0.28 / 97 mm; known surface position NRMSE 0.88 / 7.8 %, force NRMSE 0.55 / 15.4 %; unknown surface
force accuracy 99.28 / 92.1 %, velocity accuracy over the whole slide (scenario's window and speed profile)
88.45 / 53.6 %.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fem_data.parameters import default_robot
from studies.config import load_study, study_path
from studies.paper import PAPER_SCENARIOS
from studies.scenarios import run_scenario

pytestmark = pytest.mark.slow

CONTROLLERS = ("rigid", "flexible")


@pytest.fixture(scope="module")
def paper_runs():
    """``{(scenario, controller): row}`` of the paper study's eight noise-free runs (the paper's setting)."""
    rows = {}
    for run in load_study(study_path("paper")).expand():
        cfg = run.config
        if cfg.sensors is None and "formulation" not in cfg.plant:  # noise-free, the FFRF plant
            rows[(cfg.scenario, cfg.controller)] = run_scenario(cfg)
    return rows


def _m(runs, scenario, controller, key):
    value = float(runs[(scenario, controller)][key])
    assert math.isfinite(value), (scenario, controller, key)
    return value


def test_all_eight_runs_ran_to_the_end(paper_runs):
    assert sorted(paper_runs) == sorted((s, c) for s in PAPER_SCENARIOS for c in CONTROLLERS)
    for key, row in paper_runs.items():
        assert row["status"] == "ok", (key, row.get("error"))


# ---------------------------------------------------------------------------------------------- the paper's bounds
@pytest.mark.parametrize("scenario", ["line-slow", "line-fast"])
def test_paper_line_nrmse_below_1_percent(paper_runs, scenario):
    # paper Section 5: "less than 1% normalized root mean square error" (flexible)
    assert _m(paper_runs, scenario, "flexible", "nrmse") < 0.01


def test_paper_known_surface_position_and_force(paper_runs):
    # paper: position NRMSE <= 1 %, force NRMSE <= 5 % (flexible); measured 0.88 % and 0.55 %
    assert _m(paper_runs, "known-surface", "flexible", "position_nrmse") <= 0.01
    assert _m(paper_runs, "known-surface", "flexible", "force_nrmse") <= 0.05


def test_paper_unknown_surface_force_and_velocity_accuracy(paper_runs):
    # paper: force accuracy > 99 %, velocity accuracy >= 88 % (flexible); the velocity accuracy asserted is the
    # whole slide's against the scenario's planned speed profile (SPEC section 7); measured 99.28 % and 88.45 %
    assert _m(paper_runs, "unknown-surface", "flexible", "force_accuracy") > 0.99
    assert _m(paper_runs, "unknown-surface", "flexible", "velocity_accuracy_slide") >= 0.88


# ---------------------------------------------------------------------------------------------- our targets
def test_our_line_fast_targets(paper_runs):
    # ours: NRMSE <= 0.5 % (measured 0.189 %), residual oscillation <= 1 mm (0.30 mm), no saturated drive sample
    assert _m(paper_runs, "line-fast", "flexible", "nrmse") <= 0.005
    assert _m(paper_runs, "line-fast", "flexible", "osc_m") <= 1e-3
    assert _m(paper_runs, "line-fast", "flexible", "saturated_samples") == 0


def test_our_known_surface_force_target_and_no_contact_loss(paper_runs):
    # ours: force NRMSE <= 2 % (measured 0.75 %); no contact loss after the first contact on either surface
    assert _m(paper_runs, "known-surface", "flexible", "force_nrmse") <= 0.02
    for scenario in ("known-surface", "unknown-surface"):
        assert _m(paper_runs, scenario, "flexible", "contact_losses") == 0


def test_flexible_effort_has_margin_in_every_scenario(paper_runs):
    # SPEC section 7: no saturated sample; the peak drive force within 80 % of the drives' limit (measured peaks
    # 2.3 N line-slow, 39 N line-fast, 17 N known and 17 N unknown surface, against 120 N)
    limit = default_robot().slider1.force_limit
    assert limit == pytest.approx(150.0)
    for scenario in PAPER_SCENARIOS:
        assert _m(paper_runs, scenario, "flexible", "saturated_samples") == 0, scenario
        assert _m(paper_runs, scenario, "flexible", "peak_drive_force_n") <= 0.8 * limit, scenario


def test_our_unknown_surface_force_accuracy_target(paper_runs):
    # ours: >= 99.5 % noise-free (measured 99.514 %; 99.503 % with the plant's step at 0.25 ms, 99.512 % with 12 + 6
    # modes; 99.440 % with the rotation feed-forward's rate from the elastic set point instead of the estimate,
    # docs/decisions/019-force-estimate-under-noise.md)
    assert _m(paper_runs, "unknown-surface", "flexible", "force_accuracy") >= 0.995


def test_our_unknown_surface_velocity_accuracy_target(paper_runs):
    # ours: velocity accuracy >= 95 % over the whole slide against the planned profile (measured 95.40 %, timed
    # from the contact's estimated onset, with the force reference ramped in over 0.2 s after the contact)
    assert _m(paper_runs, "unknown-surface", "flexible", "velocity_accuracy_slide") >= 0.95


# ---------------------------------------------------------------------------------------------- flexible vs rigid
def test_line_slow_bound_that_only_the_flexible_controller_meets(paper_runs):
    # 0.1 % of the 0.20 m line (0.2 mm rms): flexible 0.0030 % passes by 30x, rigid 0.40 % fails by 4x. The
    # paper's 1 % does not tell them apart on the slow line (both pass it).
    assert _m(paper_runs, "line-slow", "flexible", "nrmse") < 1e-3
    assert _m(paper_runs, "line-slow", "rigid", "nrmse") > 1e-3
    assert _m(paper_runs, "line-slow", "rigid", "nrmse") < 0.01  # the paper's bound, which rigid also meets


def test_line_fast_flexible_rms_below_5_percent_of_rigid(paper_runs):
    # measured ratio 0.0069; the rigid controller also fails the paper's 1 % there (27 %)
    rigid = _m(paper_runs, "line-fast", "rigid", "rms_m")
    assert _m(paper_runs, "line-fast", "flexible", "rms_m") < 0.05 * rigid
    assert _m(paper_runs, "line-fast", "flexible", "osc_m") < 0.05 * _m(paper_runs, "line-fast", "rigid", "osc_m")
    assert _m(paper_runs, "line-fast", "rigid", "nrmse") > 0.01


def test_line_slow_flexible_rms_below_5_percent_of_rigid(paper_runs):
    # measured ratio 0.0075
    assert _m(paper_runs, "line-slow", "flexible", "rms_m") < 0.05 * _m(paper_runs, "line-slow", "rigid", "rms_m")


# (metric, lower is better) of every figure of the paper's Section 5
PAPER_METRICS = [("line-slow", "rms_m", True), ("line-slow", "max_m", True), ("line-slow", "osc_m", True),
                 ("line-fast", "rms_m", True), ("line-fast", "max_m", True), ("line-fast", "osc_m", True),
                 ("known-surface", "position_nrmse", True), ("known-surface", "force_nrmse", True),
                 ("unknown-surface", "force_accuracy", False), ("unknown-surface", "velocity_accuracy_slide", False)]


@pytest.mark.parametrize("scenario,metric,lower", PAPER_METRICS, ids=[f"{s}-{m}" for s, m, _ in PAPER_METRICS])
def test_flexible_beats_rigid_by_a_factor_two_in_every_paper_metric(paper_runs, scenario, metric, lower):
    # the paper: the flexible controller is better in every scenario; here by at least a factor 2 in the error
    # (for accuracies: in 1 - accuracy); measured factors 4.0 (unknown-surface velocity accuracy) ... 125
    flexible, rigid = (_m(paper_runs, scenario, c, metric) for c in ("flexible", "rigid"))
    if not lower:
        flexible, rigid = 1.0 - flexible, 1.0 - rigid
    assert flexible < 0.5 * rigid


def test_flexible_advantage_larger_at_high_speed(paper_runs):
    # the paper: "the difference of controllers performances is increased when the end-effector tracks a
    # trajectory with high speed" (rms advantage: 54 mm fast vs 0.8 mm slow)
    gap = {s: _m(paper_runs, s, "rigid", "rms_m") - _m(paper_runs, s, "flexible", "rms_m")
           for s in ("line-slow", "line-fast")}
    assert gap["line-fast"] > 10 * gap["line-slow"] > 0


# ---------------------------------------------------------------------------------------------- plant convergence
# The headline numbers must be the robot's, not the plant discretization's: a 4x finer time step (the
# controller's sample time stays 1 ms) and twice the elastic modes (Craig-Bampton long 6 -> 12, short 3 -> 6;
# the controller's model stays the nominal one) change each by < 2 % relative. Accuracies are compared by their
# error part (1 - accuracy), else a 2 % bound on a number near 1 could not fail.
REFINED = {"step-0.25ms": {"plant": {"step_size": 0.25e-3}},
           "modes-12-6": {"robot": {"reduction": {"long_modes": 12, "short_modes": 6}},
                          "controller_options": {"model_robot": {}}}}
HEADLINE = [("line-slow", "nrmse"), ("line-fast", "nrmse"), ("line-fast", "osc_m"),
            ("known-surface", "position_nrmse"), ("known-surface", "force_nrmse"),
            ("unknown-surface", "force_nrmse"), ("unknown-surface", "velocity_accuracy_slide")]
_NOT_CONVERGED = {  # measured relative changes (base -> refined)
    # the shaped slide (decision 503) halved the velocity error and cut the force error; the plant step's
    # absolute effect stayed (unshaped: force 0.606 -> 0.618 %, +2.0 %; velocity error 4.30 -> 4.34 %, +0.9 %)
    ("step-0.25ms", "unknown-surface", "force_nrmse"): "unknown surface force NRMSE 0.4859 -> 0.4970 % (+2.35 %; "
                                                       "accuracy 99.514 -> 99.503 %)",
    ("step-0.25ms", "line-slow", "nrmse"): "line-slow NRMSE 0.00216 -> 0.00210 % (-2.9 %): a 4 um rms error",
    ("modes-12-6", "line-slow", "nrmse"): "line-slow NRMSE 0.00216 -> 0.00280 % (+30 %): the 4 um rms error "
                                          "is set by the modes the plant resolves",
    ("modes-12-6", "line-fast", "osc_m"): "line-fast osc 0.279 -> 0.302 mm (+8.1 %)",
    # the 502 loop (2 w1, 33 rad/s) corrects less of the 1 ms plant's O(h) error than main's 100 rad/s did
    # (0.295 -> 0.294 mm there); 3 w1 / 4 w1 would give -2.5 / -1.5 % but saturate the long link +15 % (C at its
    # middle) on both lines: docs/decisions/502-gains-from-the-model.md
    ("step-0.25ms", "line-fast", "osc_m"): "line-fast osc 0.2793 -> 0.2676 mm (-4.2 %; first order in the plant "
                                           "step: 0.2715 mm at 0.5 ms, 0.2656 mm at 0.125 ms)",
}


@pytest.fixture(scope="module")
def refined_runs():
    """``{(variant, scenario): row}`` of the flexible controller's paper runs on the refined plants."""
    configs = {r.config.scenario: r.config for r in load_study(study_path("paper")).expand()
               if r.config.controller == "flexible" and r.config.sensors is None
               and "formulation" not in r.config.plant}
    rows = {}
    for variant, change in REFINED.items():
        for scenario, cfg in configs.items():
            rows[(variant, scenario)] = run_scenario(replace(cfg, **change))
    return rows


def _error(row, metric):
    value = float(row[metric])
    return 1.0 - value if metric.startswith(("velocity_accuracy", "force_accuracy")) else value


def _case(v, s, m):
    reason = _NOT_CONVERGED.get((v, s, m))
    marks = [pytest.mark.xfail(strict=True, reason=f"not converged to 2 %: {reason}")] if reason else []
    return pytest.param(v, s, m, id=f"{v}-{s}-{m}", marks=marks)


_CASES = [_case(v, s, m) for v in REFINED for s, m in HEADLINE]


@pytest.mark.parametrize("variant,scenario,metric", _CASES)
def test_headline_metric_converged_in_step_and_modes(paper_runs, refined_runs, variant, scenario, metric):
    refined = refined_runs[(variant, scenario)]
    assert refined["status"] == "ok", refined.get("error")
    base = _error(paper_runs[(scenario, "flexible")], metric)
    assert base > 0
    assert abs(_error(refined, metric) - base) < 0.02 * base
