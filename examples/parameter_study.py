"""A parameter study from Python: tool stiffness x controller on the known surface, as a DataFrame and a figure.

    python examples/parameter_study.py [--quick] [--out DIR]

Builds a :class:`studies.StudyConfig` (a base run plus a grid), runs it with :func:`studies.run_study` (results
go to ``DIR/study``, resumable like any study), prints force NRMSE and peak drive force per run and plots the
force NRMSE against the tool stiffness k for both controllers.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from studies import ScenarioConfig, StudyConfig, run_study  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="two stiffness values (a test-sized run)")
    p.add_argument("--out", default="examples/out", help="output directory")
    p.add_argument("--backend", default="process", choices=("serial", "process"))
    args = p.parse_args(argv)
    stiffness = [50.0, 200.0] if args.quick else [50.0, 100.0, 200.0, 400.0]
    study = StudyConfig(name="tool_stiffness", base=ScenarioConfig("known-surface"), seed=1,
                        grid={"controller": ["rigid", "flexible"], "scenario_options.tool_stiffness": stiffness})
    out = Path(args.out)
    df = run_study(study, "studies.scenarios:run_scenario", out / "study", backend=args.backend, progress=False)
    df["k"] = [json.loads(c)["scenario_options"]["tool_stiffness"] for c in df["config"]]
    table = df.pivot_table(index="k", columns="controller", values=["force_nrmse", "peak_drive_force_n"])
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for kind, rows in df.sort_values("k").groupby("controller"):
        ax.plot(rows["k"], 100 * rows["force_nrmse"], "o-", label=kind)
    ax.set(xscale="log", xlabel="tool stiffness k (N/m)", ylabel="force NRMSE (%)", title="known surface")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "parameter_study.png", dpi=120)
    return df


if __name__ == "__main__":
    main()
