"""The paper study's eight noise-free FFRF runs (the rows of ``tests/data/paper_study_metrics.csv``), written to a
CSV and optionally compared with another such file, metric by metric.

Usage (from the checkout, ``PYTHONPATH`` set to it)::

    python tests/regen_paper_metrics.py BASE.csv                 # on the base tree
    python tests/regen_paper_metrics.py NEW.csv BASE.csv         # on the changed tree: prints every metric that
                                                                 # differs by more than 1e-12 and the worst
    python tests/regen_paper_metrics.py tests/data/paper_study_metrics.csv   # regenerate the stored file

A refactoring that must not change behaviour prints ``worst rel 0.0`` (also with ``LAMBDA_EXU_NUMBA=0``); the
stored file is regenerated only by a commit that changes behaviour on purpose (tests/test_regression_paper.py).
Timing columns (wall and CPU seconds, µs per sample) are not compared.
"""

from __future__ import annotations

import math
import sys

import pandas as pd

from studies.config import load_study, study_path
from studies.scenarios import run_scenario

_TIMING = ("wall_s", "controller_s", "controller_us_per_sample")


def _timing(key: str) -> bool:
    return key.endswith(_TIMING) or "wall" in key or "_s_cpu" in key


def rows() -> pd.DataFrame:
    """The metrics of the paper study's noise-free FFRF runs (numbers only, no timing), one row per (scenario,
    controller)."""
    out = []
    for run in load_study(study_path("paper")).expand():
        c = run.config
        if c.sensors is not None or "formulation" in c.plant:
            continue
        metrics = run_scenario(c)
        row = {"scenario": c.scenario, "controller": c.controller}
        row.update({k: float(v) for k, v in metrics.items()
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and not _timing(k)})
        out.append(row)
    return pd.DataFrame(out)


def compare(new: pd.DataFrame, ref: pd.DataFrame) -> float:
    """Print every metric of ``ref`` that ``new`` differs from by more than 1e-12 relative; return the worst."""
    worst = 0.0
    for (_, a), (_, b) in zip(new.iterrows(), ref.iterrows(), strict=True):
        for key in ref.columns:
            if key in ("scenario", "controller") or _timing(key):
                continue
            y = b[key]
            if isinstance(y, float) and math.isnan(y):
                continue
            x = a.get(key, math.nan)
            rel = abs(float(x) - float(y)) / max(abs(float(y)), 1e-300)
            if not rel <= 1e-12:
                print(a["scenario"], a["controller"], key, x, y, rel)
            worst = max(worst, rel) if not math.isnan(rel) else math.inf
    print("worst rel", worst)
    return worst


if __name__ == "__main__":
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    table = rows()
    table.to_csv(sys.argv[1], index=False)
    if len(sys.argv) == 3:
        compare(table, pd.read_csv(sys.argv[2]))
