"""Robustness of the flexible controller: the plant off the controller's model (issue 4, "Ours" targets).

The controller's model is always the nominal robot (``controller_options={"model_robot": {}}``); the plant's
Young's modulus (both links), end-effector mass or link thickness (both links) is off by ±10 %, one at a time.
Target: NRMSE < 1 % on line-slow and line-fast with the same controller.

Measured (noise off; ``studies.line.run_line``): NRMSE in %, the default flexible controller (dynamic elastic
feed-forward, rate observer with disturbance state and its compensation, tip-weighted LQR) against the former
one (quasi-static feed-forward, filtered differentiator, output-weighted LQR;
``PositionOptions(feedforward_method="quasi-static", disturbance_compensation=False)``,
``EstimatorOptions(rate="differentiator")``, ``lqr_gains(..., cost="output")``):

================  ===============  ===============  ======================
plant             line-slow        line-fast        line-fast osc in mm
                  now / former     now / former     now / former
================  ===============  ===============  ======================
nominal           0.003 / 0.003    0.20 / 0.72      0.26 / 2.4
E × 0.9           0.091 / 0.058    0.89 / 0.75      1.9 / 1.3
E × 1.1           0.078 / 0.051    0.62 / 1.37      1.1 / 4.6
mass × 0.9        0.072 / 0.046    0.57 / 1.33      0.97 / 4.5
mass × 1.1        0.068 / 0.042    0.70 / 0.59      1.5 / 0.97
thickness × 0.9   0.23 / 0.17      2.6 / 3.0        6.0 / 10.3
thickness × 1.1   0.16 / 0.12      1.5 / 2.4        2.4 / 5.7
================  ===============  ===============  ======================

Line-slow meets the target in every case, line-fast with E and the end-effector mass off (E × 0.9 with 11 %
margin: 0.89 %); the thickness enters the link's stiffness with its cube (−27 % / +33 %) and the gauge
sensitivity linearly, and line-fast misses the target there with the nominal model; with the model calibrated
on the plant (``controller.calibrate``; docs/decisions/401) it meets issue 12's 0.5 % (test below). The former
controller was better at E × 0.9 and mass × 1.1 (it relied less on the model: no model acceleration in the rate
estimate, a feed-forward that was wrong anyway) and worse everywhere else. The tests run test-sized subsets:
the worst line-slow case and the worst line-fast case that meets the target.
"""

from __future__ import annotations

import pytest

from fem_data.parameters import default_robot, load_robot
from studies.line import LINE_SCENARIOS, run_line

pytestmark = pytest.mark.slow  # simulations of the scenarios on the plant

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


def test_line_fast_with_a_softer_material_meets_the_target():
    oc = _run("line-fast", "E", 0.9)
    assert oc.metrics["nrmse"] < 0.01
    assert oc.metrics["saturated_samples"] == 0


def test_line_fast_with_thinner_links_meets_the_target_once_calibrated():
    """With the nominal model line-fast misses the 1 % (and issue 12's 0.5 %) target on a plant with 10 % thinner
    links (measured 2.6 %); with the model calibrated on that plant through its sensors
    (``controller.calibrate``, the experiment of ``lambda-exu calibrate``) it meets issue 12's 0.5 %
    (measured 0.34 %, osc 0.52 mm)."""
    robot = _plant("thickness", 0.9)
    nominal = _run("line-fast", "thickness", 0.9)
    calibrated = run_line(LINE_SCENARIOS["line-fast"], "flexible", robot, {"model_robot": {}, "calibrate": True})
    assert calibrated.info["status"] == "ok"
    assert nominal.metrics["nrmse"] > 0.01
    assert calibrated.metrics["nrmse"] <= 0.005
    assert calibrated.metrics["osc_m"] <= 1e-3
    assert calibrated.metrics["saturated_samples"] == 0
    # the model was identified, not taken from the plant: EI within 2 % of the plant's, and not the nominal's
    ll = robot.long_link
    true_EI = ll.material.E * ll.section.I_bending
    assert calibrated.metrics["calibrated_EI"] == pytest.approx(true_EI, rel=0.02)
    assert abs(calibrated.metrics["calibrated_EI"] / (true_EI / 0.9**3) - 1) > 0.2
