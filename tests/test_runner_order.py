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


def test_results_file_is_in_expansion_order_after_a_pool_run(tmp_path):
    import pandas as pd

    from studies.config import ScenarioConfig, StudyConfig
    from studies.runner import run_study

    # the nonlinear-plant runs (expansion indices 1 and 3) are queued first, the file is in expansion order
    study = StudyConfig("order", ScenarioConfig("poly"), seed=3,
                        grid={"scenario.x": [0, 1], "plant.formulation": ["ffrf", "nonlinear"]})
    specs = study.expand()
    assert [expected_cost(s) > 1.0 for s in specs] == [False, True, False, True]
    run_study(study, "study_functions:failing", tmp_path, backend="process", workers=2, progress=False)
    raw = pd.read_csv(tmp_path / "results.csv")
    assert list(raw["index"]) == [0, 1, 2, 3]
