"""Monte-Carlo over sensor-noise seeds: the spread of line-fast metrics under realistic sensor noise.

    python examples/noise_monte_carlo.py [--runs N] [--out DIR]

Sensor noise of realistic size (encoders 10 µm and 1 mm/s, 1 µm resolution; strain gauges 2 µε; force
sensor 0.02 N) is set on the robot; ``replicates = N`` gives each run its own seed (derived from the study
seed and the configuration), which the scenario hands to the plant's sensor model. Prints the mean and the
spread of NRMSE and peak drive force per controller, and draws their histograms.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from studies import ScenarioConfig, StudyConfig, run_study  # noqa: E402

NOISE = {"sensors": {"encoder_noise": 1e-5, "encoder_velocity_noise": 1e-3, "encoder_resolution": 1e-6,
                     "strain_noise": 2e-6, "force_noise": 0.02}}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20, help="noise seeds per controller")
    p.add_argument("--out", default="examples/out", help="output directory")
    p.add_argument("--backend", default="process", choices=("serial", "process"))
    args = p.parse_args(argv)
    study = StudyConfig(name="noise_mc", base=ScenarioConfig("line-fast", robot=NOISE), seed=11,
                        replicates=args.runs, grid={"controller": ["rigid", "flexible"]})
    out = Path(args.out)
    df = run_study(study, "studies.scenarios:run_scenario", out / "noise_mc", backend=args.backend, progress=False)
    ok = df[df["status"] == "ok"]
    summary = ok.groupby("controller")[["nrmse", "peak_drive_force_n"]].agg(["mean", "std", "min", "max"])
    print(f"{len(ok)} of {len(df)} runs ok")
    print(summary.to_string(float_format=lambda v: f"{v:.4g}"))
    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    for kind, rows in ok.groupby("controller"):
        axes[0].hist(100 * rows["nrmse"], bins=10, alpha=0.6, label=kind)
        axes[1].hist(rows["peak_drive_force_n"], bins=10, alpha=0.6, label=kind)
    axes[0].set(xlabel="line-fast NRMSE (%)", ylabel="runs")
    axes[1].set(xlabel="peak drive force (N)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(out / "noise_monte_carlo.png", dpi=120)
    return df


if __name__ == "__main__":
    main()
