"""``lambda-exu study``: run a parameter study (a named one or a TOML file) and summarise it."""

from __future__ import annotations

import argparse
import sys

from lambda_exu.commands._common import emit_json

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "study"
HELP = "run a parameter study (serial, local processes or MPI); results to DIR/results.csv, time series to .npz"
DESCRIPTION = (
    "Run the study NAME (a TOML file under studies/, e.g. 'paper') or FILE.toml: its base scenario "
    "configuration(s) times the grid and zip variations, each run with its own derived seed. Each run's "
    "row (parameters, metrics, status, error, wall time, seed, versions, config hash) is appended to "
    "DIR/results.csv as it finishes and its time series go to DIR/runs/<run_id>.npz. Running the same "
    "study again on the same DIR resumes it: runs already recorded as ok are skipped. A failed run is "
    "recorded and the study goes on; the exit code is 1 if any run failed. Under MPI start it as "
    "`mpiexec -n N python -m mpi4py.futures -m lambda_exu study NAME --out DIR --backend mpi` "
    "(rank 0 runs the study, the other N-1 ranks the runs). A study with a report step (`report = "
    "\"module:function\"` in its TOML, e.g. the paper's figures and tables) runs it after the runs, from the "
    "saved results; a study with `skip_missing_scenarios = true` leaves out scenarios that are not "
    "registered and says so."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", metavar="NAME|FILE.toml", help="a named study under studies/ or a study TOML file")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (created; reused to resume); required unless --dry-run")
    p.add_argument("--backend", choices=("serial", "process", "mpi"), default="process",
                   help="where the runs execute (default: process)")
    p.add_argument("--workers", type=int, metavar="N", default=None,
                   help="worker processes (default: all cores; for mpi: the ranks started by mpiexec)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value, repeatable: a dotted path set in every run and no longer varied "
                        "(plant.step_size=5e-5, robot.end_effector.mass=0.3, controller=rigid), "
                        "grid.PATH=[...] to vary a path, study.seed=N / study.replicates=N; "
                        "values are TOML (strings may be bare)")
    p.add_argument("--controller", metavar="NAME|MODULE:FUNCTION|FILE.py:FUNCTION", default=None,
                   help="run every run with this controller (as --set controller=REF): a registered name (rigid, "
                        "flexible) or a factory 'module:function' / 'path/to/file.py:function'")
    p.add_argument("--sensors", choices=("ideal", "realistic"), default=None,
                   help="sensor preset of every run (as --set sensors=NAME; realistic: encoders 1 um / 10 um / "
                        "1 mm/s, gauges 2 ue, force sensor 0.02 N)")
    p.add_argument("--plant", choices=("ffrf", "nonlinear"), default=None,
                   help="plant formulation of every run: ffrf or nonlinear (as --set plant.formulation=)")
    p.add_argument("--estimator", choices=("gauge", "kalman"), default=None,
                   help="estimator of the paper's controllers in every run (as --set controller.estimator.kind=)")
    p.add_argument("--model", metavar="FILE.toml", default=None,
                   help="the robot every run's controller believes (as the study's model = \"FILE.toml\": "
                        "controller.model_robot from the file; e.g. what `lambda-exu calibrate` wrote)")
    p.add_argument("--run-function", metavar="MODULE:FUNCTION", default=None,
                   help="run function called with each configuration (default: the registered scenarios)")
    p.add_argument("--dry-run", action="store_true", help="list the runs without running them")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true", help="skip the study's report step (figures, tables)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (out dir, csv path, counts ok/failed/skipped/total) on stdout")


def _summary_columns(table, study) -> list[str]:
    varied = [p for p, _ in study.grid] + [p for group in study.zips for p, _ in group]
    front = ["run_id", "status"] + [c for c in ("scenario", "controller") if c not in varied]
    varied = [c for c in varied if c in table.columns]
    metrics = [c for c in table.columns
               if c not in set(front) | set(varied) and not c.startswith(("scenario.", "controller.", "robot.",
                                                                          "plant.", "version."))
               and c not in ("index", "seed", "replicate", "error", "failed_at_s", "series_file", "study",
                             "config_hash", "config", "wall_time_s")]
    return front + varied + metrics[:6] + ["wall_time_s"]


def run(args: argparse.Namespace) -> int:
    from studies.config import load_study, parse_set, study_path
    from studies.runner import DEFAULT_RUN_FUNCTION, run_study

    overrides = parse_set(args.overrides)
    if args.controller is not None:
        overrides["controller"] = args.controller
    if args.sensors is not None:
        overrides["sensors"] = args.sensors
    if args.estimator is not None:
        overrides["controller.estimator.kind"] = args.estimator
    if args.plant is not None:
        overrides["plant.formulation"] = args.plant
    study = load_study(study_path(args.study), overrides)
    if args.model is not None:
        from studies.config import read_model

        study = study.with_overrides({"controller.model_robot": read_model(args.model, "--model")})
    run_function = args.run_function or DEFAULT_RUN_FUNCTION
    missing: list[str] = []
    if run_function == DEFAULT_RUN_FUNCTION and study.skip_missing_scenarios:
        from studies.scenarios import available

        missing = [name for name in study.scenarios() if name not in available()]
        if missing:
            study = study.without_scenarios(missing)
            print(f"study {study.name}: left out {', '.join(missing)} (not registered)", file=sys.stderr)
    if not args.out and not args.dry_run:
        from fem_data.errors import ParameterError

        raise ParameterError("--out", None, "given: the output directory of the study")
    if args.workers is not None and not 1 <= args.workers <= 4096:
        from fem_data.errors import ParameterError

        raise ParameterError("--workers", args.workers, "an integer in [1, 4096]")
    if run_function == DEFAULT_RUN_FUNCTION:  # every run's configuration, before any run (and for --dry-run)
        from studies.config import check_run

        seen: set[str] = set()
        for spec in study.expand():
            if spec.config_hash not in seen:
                seen.add(spec.config_hash)
                check_run(spec.config)
    if args.dry_run:
        runs = study.expand()
        if args.json:
            emit_json({"study": study.name, "runs": [{"run_id": r.run_id, "seed": r.seed, **dict(r.varied)}
                                                     for r in runs]})
        else:
            print(f"study {study.name}: {len(runs)} runs")
            for r in runs:
                varied = ", ".join(f"{k}={v!r}" for k, v in r.varied.items())
                print(f"  {r.run_id}  {r.config.scenario:16s} {r.config.controller:10s} seed={r.seed:<10d} {varied}")
        return 0
    from lambda_exu.commands._common import check_output_dir

    check_output_dir("--out", args.out)
    table = run_study(study, run_function, args.out, backend=args.backend, workers=args.workers,
                      progress=not args.no_progress)
    counts = table.attrs["counts"]
    report, report_error = None, ""
    if study.report and not args.no_report:
        from studies.runner import resolve_function

        try:
            report = dict(resolve_function(study.report)(study, args.out, {
                "wall_time_s": table.attrs["wall_time_s"], "backend": args.backend, "workers": args.workers,
                "counts": counts}))
        except Exception as err:  # noqa: BLE001 - the runs are saved; the report can be made again
            report_error = f"{type(err).__name__}: {err}"
    if args.json:
        emit_json({"study": study.name, "out_dir": table.attrs["out_dir"], "csv": table.attrs["csv"],
                   "counts": counts, "backend": args.backend, "wall_time_s": table.attrs["wall_time_s"],
                   "missing_scenarios": missing, "report": report, "report_error": report_error})
    else:
        import pandas as pd

        with pd.option_context("display.width", 160, "display.max_columns", 20, "display.max_colwidth", 40):
            print(table[_summary_columns(table, study)].to_string(index=False))
        print(f"\nstudy {study.name}: {counts['total']} runs, {counts['ok']} ok "
              f"({counts['skipped']} already done), {counts['failed']} failed, "
              f"{table.attrs['wall_time_s']:.1f} s ({args.backend})")
        print(f"results: {table.attrs['csv']}")
        for _, row in table[table["status"] != "ok"].iterrows():
            print(f"  failed {row['run_id']}: {row['error']}", file=sys.stderr)
        if report is not None:
            print(f"report ({study.report}): {len(report.get('files', []))} files in {args.out}"
                  + (f", summary {report['summary']}" if report.get("summary") else ""))
    if report_error:
        print(f"report step {study.report} failed: {report_error}", file=sys.stderr)
    return 1 if counts["failed"] or report_error else 0
