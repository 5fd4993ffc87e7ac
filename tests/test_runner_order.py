"""The process pool's queue: the costliest runs first (the nonlinear plant's), else in expansion order."""

from studies.config import load_study, study_path
from studies.runner import FORMULATION_COST, expected_cost


def test_the_nonlinear_plant_runs_are_queued_first_and_the_rest_keep_their_order():
    specs = load_study(study_path("paper")).expand()
    queued = sorted(specs, key=expected_cost, reverse=True)
    nonlinear = [s for s in specs if s.config.plant and s.config.plant.get("formulation") == "nonlinear"]
    assert len(nonlinear) == 8 and FORMULATION_COST["nonlinear"] > 1.0
    assert queued[:8] == nonlinear  # first, in expansion order
    assert queued[8:] == [s for s in specs if s not in nonlinear]
    assert [expected_cost(s) for s in queued[8:]] == [1.0] * 16
