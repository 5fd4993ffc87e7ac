"""The examples/ scripts, each run in a reduced size, with their numbers checked against independent values."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
STORED = pd.read_csv(Path(__file__).parent / "data" / "paper_study_metrics.csv").set_index(["scenario", "controller"])


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_parameter_study_example(tmp_path, capsys):
    df = _load("parameter_study").main(["--quick", "--out", str(tmp_path), "--backend", "serial"])
    assert len(df) == 4 and (df["status"] == "ok").all()
    assert (tmp_path / "parameter_study.png").stat().st_size > 5000
    assert "force_nrmse" in capsys.readouterr().out
    by = df.set_index(["k", "controller"])["force_nrmse"]
    for k in (50.0, 200.0):
        # the paper's claims on the known surface: flexible within 5 %, and better than rigid
        assert by[(k, "flexible")] < 0.05
        assert by[(k, "flexible")] < 0.5 * by[(k, "rigid")]


@pytest.mark.slow
def test_custom_estimator_example(tmp_path):
    rows = _load("custom_estimator").main(["--out", str(tmp_path)])
    default, custom = rows["default (Kalman filter)"], rows["low-passed difference"]
    # the example builds line-fast by hand: with the default estimator it is the registered scenario's run
    assert default["nrmse"] == pytest.approx(STORED.loc[("line-fast", "flexible"), "nrmse"], rel=1e-9)
    # the model-free rate lags: worse than the model-based observer, still far better than the rigid model
    assert custom["nrmse"] > 1.5 * default["nrmse"]
    assert custom["nrmse"] < 0.1 * STORED.loc[("line-fast", "rigid"), "nrmse"]
    assert (tmp_path / "custom_estimator.png").exists()


@pytest.mark.slow
def test_noise_monte_carlo_example(tmp_path):
    df = _load("noise_monte_carlo").main(["--runs", "2", "--out", str(tmp_path), "--backend", "serial"])
    assert len(df) == 4 and (df["status"] == "ok").all()
    assert df["seed"].nunique() == 4  # every run its own noise seed
    for kind, rows in df.groupby("controller"):
        noise_free = STORED.loc[("line-fast", kind), "nrmse"]
        assert rows["nrmse"].nunique() == 2  # different seeds, different noise, different runs
        if kind == "rigid":
            # 10 µm of encoder noise is nothing against the rigid controller's 56 mm rms error
            assert rows["nrmse"].to_numpy() == pytest.approx(noise_free, rel=0.01)
        else:
            assert (rows["nrmse"] != noise_free).all()
    assert (tmp_path / "noise_monte_carlo.png").exists()
