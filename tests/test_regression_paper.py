"""Behaviour held fixed on purpose: the paper study's metrics against the stored values.

``tests/data/paper_study_metrics.csv`` holds every metric of the eight runs of ``lambda-exu study paper`` as
computed before the restructuring of controllers and plant into parts (issue 10). A refactoring must leave
every number equal to 1e-9 relative; a change that alters behaviour on purpose updates the file in the same
commit and says why in its message. This is a regression file, not a truth: the truths (beam theory, the
unreduced FE, energy, the paper's benchmarks) are asserted elsewhere.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from studies.config import load_study, study_path
from studies.scenarios import run_scenario

STORED = Path(__file__).parent / "data" / "paper_study_metrics.csv"
_ROWS = pd.read_csv(STORED).to_dict("records")


def _configs():
    return {(r.config.scenario, r.config.controller): r.config for r in load_study(study_path("paper")).expand()
            if r.config.sensors is None and "formulation" not in r.config.plant}  # noise-free, FFRF: the paper's


@pytest.mark.slow
@pytest.mark.parametrize("row", _ROWS, ids=[f"{r['scenario']}-{r['controller']}" for r in _ROWS])
def test_paper_metrics_equal_the_stored_values(row):
    config = _configs()[(row["scenario"], row["controller"])]
    out = run_scenario(config)
    checked = 0
    for key, stored in row.items():
        if key in ("scenario", "controller"):
            continue
        if isinstance(stored, float) and math.isnan(stored):
            assert key not in out or out[key] is None or math.isnan(float(out[key])), key
            continue
        assert key in out, f"metric {key} is no longer reported"
        assert float(out[key]) == pytest.approx(float(stored), rel=1e-9, abs=1e-15), key
        checked += 1
    assert checked >= 6
