"""``lambda-exu run``: one scenario with one controller (or rigid and flexible), as a one-run study.

The flags build a :class:`studies.config.ScenarioConfig` per controller; the runs go through the study runner
(:func:`studies.runner.run_study`, serial backend, the registered scenario functions), exactly as in
``lambda-exu study``, so a run here and the same run in a study give the same row. The text/JSON printed are
built from the results row; with ``--out`` the :func:`report` step adds the figure and one directory per run
with its time series and metrics.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from fem_data.errors import LambdaExuError, ParameterError
from lambda_exu.commands._common import (
    add_model_argument,
    add_robot_argument,
    check_output_dir,
    emit_json,
    finite_float,
    model_overrides_from_args,
    robot_overrides_from_args,
)

__all__ = ["NAME", "HELP", "DESCRIPTION", "FLAG_PATHS", "add_arguments", "configs_from_args", "report", "run"]

NAME = "run"
HELP = "run one scenario (e.g. line-fast, known-surface) with one controller: a one-run study"
DESCRIPTION = (
    "Run a registered scenario (the paper's Section 5: line-slow, line-fast, known-surface, unknown-surface; "
    "--list lists them) on the 11-DOF plant with one controller, or with rigid and flexible (--controller both), "
    "and print its metrics (from ground truth). The controller is a registered name (rigid, flexible), "
    "'module:function' or 'path/to/file.py:function' naming a factory make(robot, task, sample_time, options) "
    "(see the README, 'Your own controller'). The run is a one-run study through the same runner as "
    "`lambda-exu study`. With --out DIR: DIR/results.csv (its row), DIR/runs/<run_id>.npz (time series), "
    "DIR/study.json, the figure DIR/<scenario>_<controllers>.png/.pdf, and per run timeseries.npz/.csv, meta.json "
    "(readable by `lambda-exu animate`) and metrics.json, in DIR itself for one run, in DIR/<controller>/ for "
    "several. A run always runs (an earlier `run` in DIR is replaced, not resumed). Without --out nothing is "
    "kept. Exit code 0 when every run is ok, 1 when a run failed (its error printed), 2 for a user error."
)

#: flags that set a value of the run's configuration: (argparse dest, dotted path of ScenarioConfig)
FLAG_PATHS = (
    ("duration", "scenario.duration"),
    ("time_scale", "scenario.time_scale"),
    ("force_law", "scenario.force_law"),
    ("wall_stiffness", "scenario.wall_stiffness"),
    ("tilt", "scenario.tilt_deg"),
    ("tool_stiffness", "scenario.tool_stiffness"),
    ("speed", "scenario.speed"),
    ("force", "scenario.f_d"),
    ("force_noise", "robot.sensors.force_noise"),
    ("step", "plant.step_size"),
    ("plant", "plant.formulation"),
)

#: what ``--controller both`` runs
BOTH = ("rigid", "flexible")

#: the report step of the one-run study (figure, per-run files)
REPORT = "lambda_exu.commands.run:report"

#: errors of a run that fails before it simulates which are the user's (exit code 2, as raised outside a run)
_USER_ERRORS = ("ParameterError:", "TrajectoryError:")

#: resolved scenario parameters the summary carries (where the scenario has them)
_SCENARIO_KEYS = ("force_law", "tilt_deg", "wall_stiffness", "tool_stiffness")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", default=None,
                   help="a registered scenario (--list lists them)")
    p.add_argument("--controller", metavar="NAME|MODULE:FUNCTION|FILE.py:FUNCTION", default="flexible",
                   help="the controller: rigid, flexible, both (rigid and flexible, one figure), or a factory "
                        "'module:function' / 'path/to/file.py:function' (default: flexible)")
    p.add_argument("--gains", choices=("default", "lqr"), default="default",
                   help="position-controller gains of the rigid or flexible controller (line scenarios only; sets "
                        "controller.gains; a contact scenario refuses it)")
    p.add_argument("--duration", type=finite_float, default=None,
                   help="line scenarios: override the motion time in s (a contact scenario refuses it)")
    p.add_argument("--time-scale", type=_time_scale, default=None, metavar="FACTOR|auto",
                   help="run the task in FACTOR x its time (a line's duration; a contact task's approach, press and "
                        "slide ramps, its speeds divided); 'auto': a task the drives cannot do within 80 %% of their "
                        "limit (the controller's planned need) is stretched to the shortest feasible time instead of "
                        "refused (sets scenario.time_scale)")
    c = p.add_argument_group("contact scenarios")
    c.add_argument("--force-law", choices=("paper", "jung"), default=None,
                   help="force law of the impedance part: the paper's eqs. (15)/(17) or the Jung-Hsia-Bonitz "
                        "(2004) adaptive impedance baseline (default: paper)")
    c.add_argument("--wall-stiffness", type=finite_float, default=None,
                   help="wall penalty stiffness in N/m (default 1e5)")
    c.add_argument("--tilt", type=finite_float, default=None, help="wall tilt in degrees (default 0)")
    c.add_argument("--tool-stiffness", type=finite_float, default=None, help="tool spring k in N/m (default 100)")
    c.add_argument("--speed", type=finite_float, default=None, help="sliding speed v_d in m/s (default 0.3)")
    c.add_argument("--force", type=finite_float, default=None, help="desired force f_d in N (default 1.0)")
    c.add_argument("--force-noise", type=finite_float, default=None, help="force-sensor noise (std) in N (default 0)")
    p.add_argument("--step", type=finite_float, default=None,
                   help="plant integrator step in s, (0, 0.1] (default: the plant's, 1e-3 ffrf, 5e-4 nonlinear)")
    p.add_argument("--plant", choices=("ffrf", "nonlinear"), default=None,
                   help="plant formulation: ffrf (reduced FFRF links, default) or nonlinear "
                        "(geometrically exact beams); as --set plant.formulation=")
    p.add_argument("--sensors", choices=("ideal", "realistic"), default=None,
                   help="sensor preset (realistic: encoders 1 um resolution, 10 um and 1 mm/s noise; gauges 2 ue; "
                        "force sensor 0.02 N; default: the robot's own, noise-free)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="study seed the run's noise seed is derived from (default 0)")
    p.add_argument("--estimator", choices=("gauge", "kalman"), default=None,
                   help="estimator of the paper's controllers (default: gauge least squares + rate observer)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="set any value of the run's configuration, repeatable, as in `lambda-exu study --set` "
                        "(controller.kp=400, scenario.hold=0.5, robot.end_effector.mass=0.3)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="directory for the results row, the time series, the figure and metrics.json")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (several controllers: an object with 'runs', one entry each)")
    p.add_argument("--list", action="store_true", help="list the registered scenarios and controllers, then exit")
    add_robot_argument(p)
    add_model_argument(p)
    p.add_argument("--calibrate", action="store_true",
                   help="identify the controller's model on this plant through its sensors first (the experiment "
                        "of `lambda-exu calibrate`, cached by the plant's hash), starting from the default robot "
                        "or --model: controller.calibrate = true")
    p.add_argument("--calibrate-wall", action="store_true", dest="calibrate_wall",
                   help="known surface: identify the wall's friction by a probe pass on the plant first (a slow "
                        "PD-driven slide, the drives' quasi-static balance; sensor data only) and tell it to the "
                        "controller with the tool's lever: controller.calibrate_wall = true")


# ---------------------------------------------------------------------------------------------- configuration
def _time_scale(text: str) -> float | str:
    """``--time-scale``: ``auto`` or a finite number (the scenario checks it is > 0)."""
    return "auto" if text.strip().lower() == "auto" else finite_float(text)


def configs_from_args(args: argparse.Namespace) -> list:
    """One :class:`studies.config.ScenarioConfig` per controller from the flags (validated, also against the
    scenario's options and the controller reference: a :class:`~fem_data.errors.ParameterError` otherwise)."""
    from studies.config import ScenarioConfig, check_run, parse_set
    from studies.scenarios import get

    if args.scenario is None:
        from studies.scenarios import available

        raise ParameterError("SCENARIO", None, f"given: one of {', '.join(available())}")
    get(args.scenario)
    controllers = BOTH if args.controller == "both" else (args.controller,)
    model = model_overrides_from_args(args)
    configs = []
    for ref in controllers:
        config = ScenarioConfig(args.scenario, controller=ref, robot=robot_overrides_from_args(args))
        for dest, path in FLAG_PATHS:
            value = getattr(args, dest)
            if value is not None:
                config = config.with_value(path, value)
        if model is not None:
            config = config.with_value("controller.model_robot", model)
        if getattr(args, "calibrate", False):
            config = config.with_value("controller.calibrate", True)
        if getattr(args, "calibrate_wall", False):
            config = config.with_value("controller.calibrate_wall", True)
        if args.gains == "lqr":
            config = config.with_value("controller.gains", "lqr")
        if args.sensors is not None:
            config = config.with_value("sensors", args.sensors)
        if args.estimator is not None:
            config = config.with_value("controller.estimator.kind", args.estimator)
        for key, value in parse_set(args.overrides).items():
            config = config.with_value(key, value)
        # the scenario's own validation, the plant options, the controller (a missing file or function) and the
        # paper controllers' options, before anything runs
        check_run(config)
        configs.append(config)
    return configs


def _tag(ref: str) -> str:
    """A file-name part for a controller reference: the name, or ``<file or module>-<function>``."""
    if ":" in ref:
        left, _, attr = ref.rpartition(":")
        ref = f"{Path(left).stem if left.endswith('.py') else left.rsplit('.', 1)[-1]}-{attr}"
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", ref)


# ---------------------------------------------------------------------------------------------- results
def _num(value: Any) -> Any:
    """A plain Python value from a results-table cell (numpy scalars converted)."""
    return value.item() if hasattr(value, "item") else value


def summary(out_dir: str | Path, row) -> dict[str, Any]:
    """The printed record of one run from its results row (and its time series: the simulated time)."""
    from studies.config import ScenarioConfig
    from studies.report import load_series, row_metrics
    from studies.scenarios import describe

    metrics = row_metrics(row)
    extra = {k: metrics.pop(k) for k in ("status", "controller_s", "force_law") if k in metrics}
    ok = row["status"] == "ok"
    sim_s = math.nan
    if ok:
        t = load_series(out_dir, row).get("t")
        sim_s = float(t[-1]) if t is not None and len(t) else math.nan
    elif isinstance(_num(row.get("failed_at_s")), (int, float)):
        sim_s = float(row["failed_at_s"])
    error = row.get("error", "")
    out = {"scenario": str(row["scenario"]), "controller": str(row["controller"]), "run_id": str(row["run_id"]),
           **metrics, "status": str(row["status"]), "error": error if isinstance(error, str) else "",
           "failed_at_s": None if ok else sim_s,
           "wall_s": _num(row["wall_time_s"]), "sim_s": sim_s, "controller_s": extra.get("controller_s", math.nan)}
    config = ScenarioConfig.from_dict(json.loads(row["config"]), "config")
    described = describe(config)
    for key in _SCENARIO_KEYS:
        if key in described:
            out[key] = described[key]
    return out


def _text(out: dict[str, Any]) -> str:
    head = f"{out['scenario']} / {out['controller']}: {out['status']}"
    if out["status"] != "ok":
        return f"{head} ({out['error']})"
    tail = f"; {out['sim_s']:g} s simulated in {out['wall_s']:.2f} s"
    if "drive_force_rms_n" in out:  # control effort, part of every result
        tail = (f"; drives: rms {out['drive_force_rms_n']:.2f} N, change per sample rms "
                f"{out['drive_force_step_rms_n']:.3f} N, peak {out['peak_drive_force_n']:.1f} N" + tail)
    if "wall_friction_identified" in out:  # calibrate_wall
        tail = (f"; wall friction identified {out['wall_friction_identified']:.4f} ± "
                f"{out['wall_friction_identified_std']:.4f} (used {out['wall_friction_used']:.4f})" + tail)
    if "nrmse" in out:
        body = (f"rms {out['rms_m'] * 1e3:.3f} mm, max {out['max_m'] * 1e3:.3f} mm, osc {out['osc_m'] * 1e3:.3f} mm, "
                f"NRMSE {out['nrmse'] * 100:.3f} %")
    elif out["scenario"] == "known-surface" and "position_nrmse" in out:
        body = (f"law {out['force_law']}: force NRMSE {out['force_nrmse'] * 100:.2f} %, position NRMSE "
                f"{out['position_nrmse'] * 100:.2f} %, contact losses {out['contact_losses']}, peak force "
                f"{out['peak_force_n']:.3f} N")
    elif "velocity_accuracy" in out:
        body = (f"law {out['force_law']}: force accuracy {out['force_accuracy'] * 100:.2f} %, velocity accuracy "
                f"{out['velocity_accuracy'] * 100:.2f} %, contact losses {out['contact_losses']}, peak force "
                f"{out['peak_force_n']:.3f} N")
    else:
        skip = {"scenario", "controller", "run_id", "status", "error", "wall_s", "sim_s", "controller_s",
                "failed_at_s"}
        body = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                         for k, v in out.items() if k not in skip)
    return f"{head}; {body}{tail}"


def report(study, out_dir: str | Path, run_info: dict[str, Any] | None = None) -> dict[str, Any]:
    """The one-run study's report step: the scenario's figure of its ok runs (``<scenario>_<controllers>.png`` and
    ``.pdf``) and, per run, ``timeseries.npz``/``.csv``, ``meta.json`` and ``metrics.json`` (in ``out_dir`` for one
    run, in ``out_dir/<controller>/`` for several), from ``results.csv`` and ``runs/<run_id>.npz``."""
    from lambda_exu.animation import attach_robot
    from studies.report import outcome_from_row, study_results
    from studies.scenarios import plot_function

    out = Path(out_dir)
    table = study_results(out, study)
    files: list[str] = []
    outcomes = []
    several = len(table) > 1
    for _, row in table.iterrows():
        sub = out / _tag(str(row["controller"])) if several else out
        sub.mkdir(parents=True, exist_ok=True)
        record = summary(out, row)
        (sub / "metrics.json").write_text(json.dumps(_jsonable(record), indent=2) + "\n")
        files.append(str(sub / "metrics.json"))
        if row["status"] != "ok":
            continue
        outcome = outcome_from_row(out, row)
        outcomes.append(outcome)
        from studies.config import ScenarioConfig

        config = ScenarioConfig.from_dict(json.loads(row["config"]), "config")
        result = attach_robot(outcome.result, config.robot_parameters())
        result.meta.update(scenario=record["scenario"], controller=record["controller"], run_id=record["run_id"],
                           status=record["status"], config=json.loads(row["config"]))
        result.save(sub)
        files += [str(sub / name) for name in ("timeseries.npz", "timeseries.csv", "meta.json")]
    plot = plot_function(study.base[0].scenario)
    if plot is not None and outcomes:
        import matplotlib.pyplot as plt

        scenario = study.base[0].scenario
        labels = [oc.controller for oc in outcomes]
        fig = plot(outcomes, title=f"{scenario}, {' vs '.join(labels)} controller")
        stem = out / f"{scenario}_{'_'.join(_tag(c) for c in labels)}"
        fig.savefig(stem.with_suffix(".png"), dpi=130)
        fig.savefig(stem.with_suffix(".pdf"))
        plt.close(fig)
        files += [str(stem.with_suffix(".png")), str(stem.with_suffix(".pdf"))]
    return {"files": files}


def _jsonable(obj: Any) -> Any:
    from lambda_exu.result import jsonable

    return jsonable(obj)


def _prepare_out(out: Path) -> None:
    """Refuse a study's directory; forget an earlier ``run``'s results there (a run always runs)."""
    csv_path = out / "results.csv"
    if not csv_path.exists():
        return
    study_file = out / "study.json"
    name = json.loads(study_file.read_text()).get("name", "") if study_file.is_file() else ""
    if not str(name).startswith("run-"):
        raise ParameterError("--out", str(out), "a directory without a study's results.csv (it holds the study "
                                                f"{name or 'of unknown name'}; choose another directory)")
    csv_path.unlink()


# ---------------------------------------------------------------------------------------------- the command
def run(args: argparse.Namespace) -> int:
    if args.list:
        from control.registry import available_controllers
        from studies.scenarios import available

        listing = {"scenarios": available(), "controllers": available_controllers()}
        if args.json:
            emit_json(listing)
        else:
            print("scenarios:   " + ", ".join(listing["scenarios"]))
            print("controllers: " + ", ".join(listing["controllers"]) + " (or module:function, file.py:function)")
        return 0
    from studies.config import StudyConfig
    from studies.report import study_results
    from studies.runner import DEFAULT_RUN_FUNCTION, run_study

    configs = configs_from_args(args)
    if args.out:  # before any work: a file, or a directory that cannot be written, would lose the run's result
        check_output_dir("--out", args.out)
    if args.seed is not None and (isinstance(args.seed, bool) or args.seed < 0):
        raise ParameterError("--seed", args.seed, "an integer >= 0")
    study = StudyConfig(name=f"run-{args.scenario}", base=tuple(configs), seed=args.seed or 0,
                        description=f"lambda-exu run {args.scenario} --controller {args.controller}",
                        report=REPORT if args.out else "")
    tmp = None
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        _prepare_out(out)
    else:
        tmp = tempfile.mkdtemp(prefix="lambda-exu-run-")
        out = Path(tmp)
    try:
        run_study(study, DEFAULT_RUN_FUNCTION, out, backend="serial", progress=False)
        table = study_results(out, study)
        summaries = [summary(out, row) for _, row in table.iterrows()]
        for record in summaries:  # a bad parameter found as the run built its controller: a user error
            if record["status"] != "ok" and record["error"].startswith(_USER_ERRORS) and math.isnan(record["sim_s"]):
                raise LambdaExuError(record["error"].split(": ", 1)[1])
        report_error = ""
        if args.out:
            try:
                report(study, out)
            except Exception as err:  # noqa: BLE001 - the runs are saved; say why the figure is missing
                report_error = f"{type(err).__name__}: {err}"
            several = len(summaries) > 1
            for record in summaries:
                record["out"] = str(out / _tag(record["controller"]) if several else out)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    if args.json:
        emit_json(summaries[0] if len(summaries) == 1 else {"scenario": args.scenario, "runs": summaries})
    else:
        for record in summaries:
            print(_text(record))
        if args.out:
            print(f"results: {out / 'results.csv'}")
    if report_error:
        print(f"figure and run files not written: {report_error}", file=sys.stderr)
    return 0 if all(r["status"] == "ok" for r in summaries) and not report_error else 1
