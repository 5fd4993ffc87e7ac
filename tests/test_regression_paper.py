"""Behaviour held fixed on purpose: the paper study's metrics against the stored values.

``tests/data/paper_study_metrics.csv`` holds every metric of the eight runs of ``lambda-exu study paper`` as
computed before the restructuring of controllers and plant into parts (issue 10). A refactoring must leave
every number equal to ``RTOL`` relative; a change that alters behaviour on purpose updates the file in the same
commit and says why in its message.

``RTOL`` is 1e-6, not 1e-9: the flexible rows depend on OpenBLAS's kernel, which numpy's wheel picks for the CPU
at run time (``DYNAMIC_ARCH``). Measured on one AMD EPYC machine, line-slow flexible ``rms_m`` against the stored
value: 2.2e-8 relative with the kernel chosen for it (Zen, as with ``OPENBLAS_CORETYPE=Haswell``), 2.1e-9 with
``SkylakeX``, 2.1e-8 with ``Sandybridge``; the rigid rows and numba on/off agree to 1e-9. A refactoring is
checked to 1e-9 on one machine, before and after side by side (``LAMBDA_EXU_REGRESSION_RTOL=1e-9`` after the
file was regenerated there; or ``tests/regen_paper_metrics.py``, which writes these rows on the base tree and
compares them on the changed one). This is a regression file, not a truth: the truths (beam theory, the
unreduced FE, energy, the paper's benchmarks) are asserted elsewhere.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pandas as pd
import pytest

from studies.config import load_study, study_path
from studies.scenarios import run_scenario

STORED = Path(__file__).parent / "data" / "paper_study_metrics.csv"
_ROWS = pd.read_csv(STORED).to_dict("records")
#: relative tolerance: across CPUs the BLAS kernels differ at 2e-8 (see the module's docstring)
RTOL = float(os.environ.get("LAMBDA_EXU_REGRESSION_RTOL", "1e-6"))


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
        assert float(out[key]) == pytest.approx(float(stored), rel=RTOL, abs=1e-15), key
        checked += 1
    assert checked >= 6
