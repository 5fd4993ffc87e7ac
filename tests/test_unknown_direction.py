"""The unknown surface's direction estimate θ (eq. 13) low-passed with a time constant from the slide's ramp
(decision 019, fifth session): ``τ = theta_ramp_fraction · T_ramp`` (0.2: five time constants in a ramp).

Ground truth: the tool's true spring force and the contact point's true speed along the wall on the plant. On a
wall rising by 10° (the controller's hint is the untilted wall's direction) θ must turn by 10° during the first
ramp; turned at the former fixed 0.05 s the turn's transient costs force and speed (measured noise-free 98.55 % /
92.2 %), at 0.1 s (the rule with the scenario's 0.5 s ramps) 99.00 % / 95.05 %. The bounds sit between the two.
"""

import math
from dataclasses import replace

import pytest

from studies.contact import CONTACT_SCENARIOS, run_contact

UNKNOWN = CONTACT_SCENARIOS["unknown-surface"]


def test_theta_time_constant_is_a_fifth_of_the_slide_ramp_on_the_unknown_surface_only():
    from control.impedance import ImpedanceController, ImpedanceOptions, KnownSurfacePath, SpeedProfile
    from control.models import controller_model
    from fem_data.errors import ParameterError
    from fem_data.parameters import default_robot

    robot = default_robot()
    model = controller_model(robot, "flexible")
    dt = 1e-3
    for ramp in (0.15, 0.5):
        sp = ImpedanceController(model, 1.0, v_d=0.3, slide_ramp=ramp, sample_time=dt).setpoints
        assert sp._a_theta == pytest.approx(1.0 - math.exp(-dt / (0.2 * ramp)), rel=1e-12)
    off = ImpedanceController(model, 1.0, v_d=0.3, slide_ramp=0.5, sample_time=dt,
                              options=ImpedanceOptions(theta_ramp_fraction=0.0)).setpoints
    assert off._a_theta == pytest.approx(1.0 - math.exp(-dt / 0.05), rel=1e-12)  # theta_time_constant
    path = KnownSurfacePath([0.8, 0.54], [0.81, 0.555], [1.0, 0.0], SpeedProfile(0.3, 0.2, 0.5))
    known = ImpedanceController(model, 1.0, known_path=path, sample_time=dt).setpoints
    assert known._a_theta == pytest.approx(1.0 - math.exp(-dt / 0.05), rel=1e-12)  # the known surface: as it was
    with pytest.raises(ParameterError, match="theta_ramp_fraction"):
        ImpedanceOptions(theta_ramp_fraction=-0.1)


@pytest.mark.slow
def test_direction_found_within_the_ramp_costs_less_on_a_rising_wall():
    sc = replace(UNKNOWN, tilt_deg=10.0)
    now = run_contact(sc, "flexible").metrics
    fixed = run_contact(sc, "flexible", controller_options={"impedance": {"theta_ramp_fraction": 0.0}}).metrics
    for m in (now, fixed):
        assert m["contact_losses"] == 0 and m["saturated_samples"] == 0
    assert now["force_accuracy"] > 0.988 > fixed["force_accuracy"]  # measured 99.00 % against 98.55 %
    assert now["velocity_accuracy_slide"] > 0.94 > fixed["velocity_accuracy_slide"]  # 95.05 % against 92.2 %
