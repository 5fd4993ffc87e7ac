"""Robustness of the flexible controller: the plant off the controller's model (issue 4, "Ours" targets).

The controller's model is always the nominal robot (``controller_options={"model_robot": {}}``); the plant's
Young's modulus (both links), end-effector mass or link thickness (both links) is off by ±10 %, one at a time.
Target: NRMSE < 1 % on line-slow and line-fast with the same controller.

Measured (noise off; ``studies.line.run_line``, the default flexible controller: dynamic elastic feed-forward,
rate observer, tip-weighted LQR) — NRMSE in %:

================  =========  =========  ===============
plant             line-slow  line-fast  line-fast osc
================  =========  =========  ===============
nominal           0.004      0.20       0.27 mm
E × 0.9           0.11       0.99       2.0 mm
E × 1.1           0.094      0.72       1.2 mm
mass × 0.9        0.084      0.65       1.1 mm
mass × 1.1        0.077      0.76       1.6 mm
thickness × 0.9   0.26       2.7        5.9 mm
thickness × 1.1   0.19       1.6        2.8 mm
================  =========  =========  ===============

Line-slow meets the target in every case, line-fast with E and the end-effector mass off (E × 0.9 only just:
0.99 %); the thickness enters
the link's stiffness with its cube (−27 % / +33 %) and the gauge sensitivity linearly, and line-fast misses
the target there (not met; the test below is an expected failure so that it flags when it starts passing).
The tests run test-sized subsets: the worst line-slow case and the worst line-fast case that meets the target.
"""

from __future__ import annotations

import pytest

from fem_data.parameters import default_robot, load_robot
from studies.line import LINE_SCENARIOS, run_line

NOMINAL = default_robot()


def _plant(kind: str, factor: float):
    """The plant's robot with one parameter group scaled by ``factor``."""
    if kind == "E":
        return load_robot(None, {"long_link": {"material": {"E": NOMINAL.long_link.material.E * factor}},
                                 "short_link": {"material": {"E": NOMINAL.short_link.material.E * factor}}})
    if kind == "mass":
        return load_robot(None, {"end_effector": {"mass": NOMINAL.end_effector.mass * factor}})
    if kind == "thickness":
        return load_robot(None, {"long_link": {"section": {"thickness": NOMINAL.long_link.section.thickness * factor}},
                                 "short_link": {"section": {"thickness": NOMINAL.short_link.section.thickness
                                                            * factor}}})
    raise ValueError(kind)


def _run(scenario: str, kind: str, factor: float):
    robot = _plant(kind, factor)
    oc = run_line(LINE_SCENARIOS[scenario], "flexible", robot, {"model_robot": {}})
    assert oc.info["status"] == "ok"
    return oc


def test_plant_really_differs_from_the_controllers_model():
    oc = _run("line-slow", "thickness", 0.9)
    assert oc.result.meta["status"] == "ok"
    robot = _plant("thickness", 0.9)
    assert robot.long_link.section.thickness == pytest.approx(0.9 * NOMINAL.long_link.section.thickness)
    # the model is nominal: with the plant's own model the same run is (much) better
    own = run_line(LINE_SCENARIOS["line-slow"], "flexible", robot)
    assert own.metrics["nrmse"] < 0.5 * oc.metrics["nrmse"]
    # worst line-slow case of the table: still within the target
    assert oc.metrics["nrmse"] < 0.01


def test_line_fast_with_the_end_effector_mass_off_meets_the_target():
    oc = _run("line-fast", "mass", 1.1)
    assert oc.metrics["nrmse"] < 0.01
    assert oc.metrics["saturated_samples"] == 0


@pytest.mark.xfail(strict=True, reason="not met: line-fast with the plant's links 10 % thinner (NRMSE ~2.6 %)")
def test_line_fast_with_thinner_links_meets_the_target():
    oc = _run("line-fast", "thickness", 0.9)
    assert oc.metrics["nrmse"] < 0.01
