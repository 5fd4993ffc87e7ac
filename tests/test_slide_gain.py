"""The unknown surface's force-loop gain rescaled to the wall found while sliding (decision 019, fourth session).

Ground truth: the tool's true spring force on the plant. On a wall tilted by +10° (steeper to the tool than the
guessed one) the default eq. (17) gain ``P`` = 6 is at its stability limit: in a long hold after the slide the
force limit-cycles (measured 0.038 N peak to peak over the last 0.1 s of a 1.5 s hold, growing) unless the gain is
rescaled by ``(n̂ · d / c)²`` (measured 0.0000 N). The bounds sit between the two.
"""

from dataclasses import replace

import numpy as np
import pytest

from studies.contact import CONTACT_SCENARIOS, run_contact

UNKNOWN = CONTACT_SCENARIOS["unknown-surface"]


def _hold_ripple(options):
    sc = replace(UNKNOWN, tilt_deg=10.0, hold=1.5)
    oc = run_contact(sc, "flexible", controller_options=options)
    assert oc.info["status"] == "ok" and oc.metrics["contact_losses"] == 0
    t, f = oc.result.t, oc.result["tool_force"]
    return [float(np.ptp(f[(t >= a) & (t < a + 0.1)])) for a in (t[-1] - 1.0, t[-1] - 0.1)]


@pytest.mark.slow
def test_rescaled_gain_holds_the_force_on_a_steeper_wall():
    early, late = _hold_ripple(None)
    assert late < 0.005 * UNKNOWN.f_d and late <= early + 1e-4  # settled, not growing
    early, late = _hold_ripple({"impedance": {"slide_gain_rescale": False}})
    assert late > 0.015 * UNKNOWN.f_d and late > early  # the constant gain: a growing limit cycle
