"""``lambda-exu bench``: wall-time benchmarks, a registry of small timed functions.

A benchmark is a function ``fn(robot, repeat) -> dict[str, float | int | str]`` registered
with :func:`register`; times are in seconds (the best of ``repeat`` runs, plus the
median), other entries describe the case. Add one with::

    @register("my-case", "what it measures")
    def _my_case(robot, repeat):
        return {"build_s": best_of(repeat, lambda: ...)[0]}

``lambda-exu bench`` runs all (or ``--only NAME ...``) and prints a table or, with
``--json``, one JSON object ``{"benchmarks": {name: result}, "versions": {...}}``; when the
``plant`` benchmark ran, its headline numbers are repeated at the top level
(``plant_python_pd_s_per_s``, ``plant_cpp_pd_s_per_s``, ``hook_share``,
``realtime_factor_python_pd``, ``realtime_factor_cpp_pd``).

The ``plant`` benchmark is the speed goal of the toolkit: the 11-DOF plant with a Python
controller in the loop at 1 ms, one plant step per control period, at >= 10x real time
(<= 0.1 s wall per simulated second). It times, interleaved and ``repeat`` times each (medians
reported; this machine is shared and noisy, so the thread CPU time is given alongside the wall
time), (a) the plant with the minimal Python controller :class:`~lambda_exu.plant.PDController`
in the pre-step hook, (b) the same plant with the same PD inside Exudyn
(``PlantOptions(carriage_pd=...)``, :meth:`~lambda_exu.plant.LambdaPlant.run_compiled`, no
Python at all), both on the same motion (the long link's first fixed-interface mode deflected,
the carriages held), and (c) the hook's share ``(a - b) / a``. ``EXUDYN_MODULE=fast`` before the
run selects Exudyn's module without range checks (reported as ``exudyn_module``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from fem_data.beam import link_fe
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters
from lambda_exu.commands._common import add_robot_argument, emit_json, robot_from_args

__all__ = ["NAME", "HELP", "DESCRIPTION", "Benchmark", "BENCHMARKS", "register", "best_of", "run_benchmarks",
           "add_arguments", "run"]

NAME = "bench"
HELP = ("time FE assembly, reduction and controller models (cold, cached), the plant (Python vs C++ PD), "
        "the paper scenarios, study throughput and memory")
DESCRIPTION = ("Wall-time benchmarks of the toolkit's building blocks on this machine. Times are the best of "
               "--repeat runs in s (median alongside). The cold reduction uses a fresh temporary cache directory; "
               "the cached one reads the files the cold run wrote. The plant benchmark reports wall (and CPU) time "
               "per simulated second, medians of --repeat interleaved runs, of the plant with a Python PD in the "
               "1 ms pre-step hook and of the same plant with the PD inside Exudyn, the hook's share and the "
               "real-time factors (goal: <= 0.1 s/s with the Python controller).")


@dataclass(frozen=True)
class Benchmark:
    """A registered benchmark.

    Attributes
    ----------
    name : str
        Registry key (``--only``).
    help : str
        One line of what it measures.
    fn : callable
        ``fn(robot, repeat) -> dict``.
    """

    name: str
    help: str
    fn: Callable[[RobotParameters, int], dict[str, Any]]


#: the registry, in registration order
BENCHMARKS: dict[str, Benchmark] = {}


def register(name: str, help: str) -> Callable:
    """Decorator adding ``fn(robot, repeat) -> dict`` to :data:`BENCHMARKS` under ``name``."""

    def deco(fn: Callable[[RobotParameters, int], dict[str, Any]]) -> Callable:
        if name in BENCHMARKS:
            raise ValueError(f"benchmark {name!r} registered twice")
        BENCHMARKS[name] = Benchmark(name, help, fn)
        return fn

    return deco


def best_of(repeat: int, fn: Callable[[], Any], setup: Callable[[], Any] | None = None) -> tuple[float, float]:
    """Best and median wall time in s of ``repeat`` calls of ``fn`` (``setup()`` before each, untimed)."""
    times = []
    for _ in range(max(1, int(repeat))):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


class _TemporaryCache:
    """Point ``LAMBDA_EXU_CACHE`` at a fresh temporary directory for the ``with`` block."""

    def __enter__(self) -> str:
        from reduction.cache import ENV_VAR

        self._tmp = tempfile.TemporaryDirectory(prefix="lambda_exu_bench_")
        self._old = os.environ.get(ENV_VAR)
        os.environ[ENV_VAR] = self._tmp.name
        return self._tmp.name

    def __exit__(self, *exc) -> None:
        from reduction.cache import ENV_VAR

        if self._old is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = self._old
        self._tmp.cleanup()


@register("assemble", "beam FE assembly (sparse M, K) of the long and the short link")
def _bench_assemble(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for link in ("long", "short"):
        fe = link_fe(robot, link)
        best, med = best_of(repeat, lambda link=link: link_fe(robot, link))
        out[f"{link}_s"], out[f"{link}_median_s"], out[f"{link}_dof"] = best, med, fe.n_dof
    return out


@register("reduce", "plant_bodies(robot): assemble + reduce + point cloud, cold (fresh cache) and from cache")
def _bench_reduce(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    from reduction import plant_bodies
    from reduction.cache import cache_dir

    cold, warm = [], []
    for _ in range(max(1, int(repeat))):
        with _TemporaryCache():
            t0 = time.perf_counter()
            long_body, short_body = plant_bodies(robot)
            cold.append(time.perf_counter() - t0)
            files = len(list(cache_dir().glob("*.npz")))
            t0 = time.perf_counter()
            plant_bodies(robot)
            warm.append(time.perf_counter() - t0)
    return {"cold_s": min(cold), "cold_median_s": statistics.median(cold), "cached_s": min(warm),
            "cached_median_s": statistics.median(warm), "cache_files": files,
            "long_modes": long_body.n_modes, "short_modes": short_body.n_modes,
            "long_points": int(long_body.points.shape[0]), "short_points": int(short_body.points.shape[0])}


@register("ffrf-add", "add both plant bodies as ObjectFFRFreducedOrder to a new Exudyn system and assemble it")
def _bench_ffrf_add(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    import exudyn as exu

    from lambda_exu.ffrf import add_reduced_body, planarize
    from reduction import plant_bodies

    with _TemporaryCache():
        long_body, short_body = plant_bodies(robot)

    def build() -> None:
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        for body in (long_body, short_body):
            planarize(mbs, add_reduced_body(mbs, body))
        mbs.Assemble()

    best, med = best_of(repeat, build)
    return {"build_s": best, "build_median_s": med}


#: the plant benchmark's case: simulated time, deflection of the long link's first fixed-interface mode, PD gains
PLANT_SECONDS = 1.0
PLANT_DEFLECTION = 5e-3
PLANT_PD_GAINS = (4000.0, 300.0)
#: the speed goal: wall s per simulated s with the Python controller in the loop
PLANT_GOAL_S_PER_S = 0.1


@register("plant", "11-DOF plant at 1 ms with motion: Python PD in the hook vs the same PD inside Exudyn; hook share")
def _bench_plant(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    import sys

    import numpy as np

    from lambda_exu.plant import LambdaPlant, PDController, PlantOptions
    from reduction import plant_bodies

    with _TemporaryCache():
        bodies = plant_bodies(robot)
    py = LambdaPlant(robot, bodies=bodies)
    cpp = LambdaPlant(robot, bodies=bodies, options=PlantOptions(carriage_pd=PLANT_PD_GAINS))
    q0 = py.modal_deflection(PLANT_DEFLECTION, "fixed 1", link="long")
    kp, kd = PLANT_PD_GAINS
    T = PLANT_SECONDS

    def run_py() -> Any:
        return py.simulate(PDController(py.s0, kp=kp, kd=kd, sample_time=py.options.step), T,
                           initial_coordinates=q0)

    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    run_py()  # warm-up (first-call effects), untimed
    cpp.run_compiled(T, initial_coordinates=q0)
    a, b = [], []
    for _ in range(max(1, int(repeat))):  # interleaved: the machine's load hits both alike
        a.append(run_py())
        b.append(cpp.run_compiled(T, initial_coordinates=q0))
    if not (all(r.ok for r in a) and all(r["ok"] for r in b)):
        raise RuntimeError("plant benchmark: a run failed")
    med = statistics.median
    # meta["wall_s"] spans the solve and the derivation of the recorded series (see LambdaPlant.simulate)
    a_wall, b_wall = med(r.meta["wall_s"] for r in a) / T, med(r["wall_s"] for r in b) / T
    a_cpu, b_cpu = med(r.meta["cpu_s"] for r in a) / T, med(r["cpu_s"] for r in b) / T
    steps = a[0].meta["steps"]
    res = a[-1]
    E_ref = b[-1]["truth"]["E"]
    return {
        "plant_python_pd_s_per_s": a_wall, "plant_cpp_pd_s_per_s": b_wall,
        "hook_share": (a_wall - b_wall) / a_wall,
        "realtime_factor_python_pd": 1.0 / a_wall, "realtime_factor_cpp_pd": 1.0 / b_wall,
        "plant_python_pd_best_s_per_s": min(r.meta["wall_s"] for r in a) / T,
        "plant_cpp_pd_best_s_per_s": min(r["wall_s"] for r in b) / T,
        "plant_python_pd_cpu_s_per_s": a_cpu, "plant_cpp_pd_cpu_s_per_s": b_cpu,
        "hook_share_cpu": (a_cpu - b_cpu) / a_cpu,
        "hook_us_per_step_cpu": (a_cpu - b_cpu) * T / steps * 1e6,
        "goal_s_per_s": PLANT_GOAL_S_PER_S, "meets_goal": bool(a_wall <= PLANT_GOAL_S_PER_S),
        "newton_iterations_per_step": a[0].meta["newton_iterations"] / steps,
        "jacobians_per_step": a[0].meta["jacobians"] / steps,
        "cpp_newton_iterations_per_step": b[0]["newton_iterations"] / b[0]["steps"],
        "cpp_jacobians_per_step": b[0]["jacobians"] / b[0]["steps"],
        "steps": steps, "step_size": py.options.step, "simulated_seconds": T,
        "newton_relative_tolerance": py.options.newton_relative_tolerance,
        "end_effector_motion_m": float(np.ptp(res["E"], axis=0).max()),
        "final_E_python_vs_cpp_m": float(np.abs(res["E"][-1] - E_ref).max()),
        "exudyn_module": "exudynCPPfast" if "exudyn.exudynCPPfast" in sys.modules else "exudynCPP",
        # the machine's 1-minute load average before and after (2 cores: above ~1 the wall times
        # include waiting for a core; the CPU times much less so)
        "load_average_before": load_before,
        "load_average_after": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
    }


#: the paper's scenarios timed by the ``scenarios`` benchmark
PAPER_SCENARIOS = ("line-slow", "line-fast", "known-surface", "unknown-surface")
#: goal: every paper scenario at least this much faster than real time with the flexible controller
SCENARIO_GOAL_REALTIME = 10.0


#: the scenario's wall time may be at most this many times the same plant's run with the PD inside Exudyn
SCENARIO_GOAL_CPP_RATIO = 1.5
#: goal of the controller's median cost per sample in µs: lines, contact
CONTROLLER_GOAL_US = {"line": 30.0, "contact": 60.0}


def _scenario_plant(name: str, robot: RobotParameters, options=None):
    """The plant a paper scenario runs on (its start, its wall), with ``options``."""
    from lambda_exu.kinematics import carriages_for_tip
    from lambda_exu.plant import LambdaPlant

    if name.startswith("line"):
        from studies.line import LINE_SCENARIOS

        return LambdaPlant(robot, s0=carriages_for_tip(robot, LINE_SCENARIOS[name].endpoints(robot)[0]),
                           options=options)
    from studies.contact import CONTACT_SCENARIOS, wall_for

    return LambdaPlant(robot, wall=wall_for(CONTACT_SCENARIOS[name], robot)[0], options=options)


def _run_scenario(name: str, kind: str, robot: RobotParameters):
    """One paper scenario's outcome with the controller ``kind``."""
    if name.startswith("line"):
        from studies.line import LINE_SCENARIOS, run_line

        return run_line(LINE_SCENARIOS[name], kind, robot)
    from studies.contact import CONTACT_SCENARIOS, run_contact

    return run_contact(CONTACT_SCENARIOS[name], kind, robot)


def _scenario_outcome(name: str, kind: str, robot: RobotParameters):
    """Run one paper scenario and return (outcome, plant-only baseline wall s per simulated s, the same plant with
    the PD inside Exudyn: wall s per simulated s)."""
    from lambda_exu.plant import PlantOptions

    outcome = _run_scenario(name, kind, robot)
    t_end = float(outcome.info["sim_s"])
    plant = _scenario_plant(name, robot)
    base = plant.simulate(None, t_end)  # the same plant with the hook but no controller work
    cpp = _scenario_plant(name, robot, PlantOptions(carriage_pd=PLANT_PD_GAINS)).run_compiled(t_end)
    return outcome, base.meta["wall_s"] / t_end, cpp["wall_s"] / t_end


class _Timed:
    """A callable's wrapper that adds up its wall time (``total`` s)."""

    def __init__(self, fn: Callable) -> None:
        self.fn, self.total = fn, 0.0

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t0


class _TimedProxy(_Timed):
    """:class:`_Timed` for a callable object whose other attributes are still read (a line's set points)."""

    def __getattr__(self, name: str) -> Any:
        return getattr(self.fn, name)


def scenario_profile(name: str, kind: str, robot: RobotParameters) -> dict[str, float]:
    """Where one scenario run's wall time goes, in µs per plant step (one instrumented run).

    ``compiled``: Exudyn's solve outside the Python hook; ``hook``: the pre-step hook without the controller
    (state reads, checks, output map, contact law, sensors, records); ``estimator``: the controller's
    estimator; ``setpoints``: its set points (a line's ``setpoints(t)``, the surfaces' ``setpoints.update``: the
    next sample's set point with the force law); ``laws``: the rest of the controller (model evaluation, contact
    detection and force filter, the position law with the contact compensation, the friction estimate);
    ``recording``: the recorded series derived after the run. Each part is timed by wrapping it (the
    instrumentation adds well under 1 µs per step); ``total`` is the run's wall time per step.
    """
    from lambda_exu import step_hook
    from lambda_exu.plant import LambdaPlant
    from lambda_exu.recorder import Recorder

    parts: dict[str, _Timed] = {}
    simulate, finalize, step = LambdaPlant.simulate, Recorder.finalize, step_hook.StepHook.step
    meta: dict[str, Any] = {}

    def timed_simulate(self, controller, *args, **kwargs):
        est = getattr(controller, "estimator", None)
        if est is not None and "estimator" not in parts:
            parts["estimator"] = est.update = _Timed(est.update)
        sp = getattr(controller, "setpoints", None)
        if sp is not None and "setpoints" not in parts:
            if hasattr(sp, "update"):
                parts["setpoints"] = sp.update = _Timed(sp.update)
            elif callable(sp):
                parts["setpoints"] = controller.setpoints = _TimedProxy(sp)
        res = simulate(self, controller, *args, **kwargs)
        meta.update(res.meta)
        return res

    parts["hook"], parts["recording"] = _Timed(step), _Timed(finalize)
    try:
        LambdaPlant.simulate = timed_simulate
        Recorder.finalize = lambda self, *args, **kwargs: parts["recording"](self, *args, **kwargs)
        step_hook.StepHook.step = lambda self, mbs, t: parts["hook"](self, mbs, t)
        _run_scenario(name, kind, robot)
    finally:
        LambdaPlant.simulate, Recorder.finalize, step_hook.StepHook.step = simulate, finalize, step
    steps = max(1, int(meta.get("steps", 0)))
    us = 1e6 / steps
    wall, ctrl = float(meta["wall_s"]), float(meta.get("controller_s", 0.0))
    est = parts["estimator"].total if "estimator" in parts else 0.0
    sp = parts["setpoints"].total if "setpoints" in parts else 0.0
    hook, rec = parts["hook"].total, parts["recording"].total
    return {"compiled": (wall - hook - rec) * us, "hook": (hook - ctrl) * us, "estimator": est * us,
            "setpoints": sp * us, "laws": (ctrl - est - sp) * us, "recording": rec * us, "total": wall * us}


#: the parts of :func:`scenario_profile`, in the order of the table
PROFILE_PARTS = ("compiled", "hook", "estimator", "setpoints", "laws", "recording", "total")


@register("scenarios", "the paper's four scenarios with each controller: real-time factor, controller share and cost "
                       "per sample, plant-only and C++ PD baselines, and a profile of each run")
def _bench_scenarios(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    worst = float("inf")
    worst_ratio = 0.0
    ctrl_ok = True
    for name in PAPER_SCENARIOS:
        for kind in ("rigid", "flexible"):
            walls, cpus, ctrl, per_sample, base, cpp = [], [], [], [], [], []
            for _ in range(max(1, int(repeat))):
                oc, b, c = _scenario_outcome(name, kind, robot)
                walls.append(oc.info["wall_s"])
                cpus.append(oc.result.meta.get("cpu_s", float("nan")))
                ctrl.append(oc.info["controller_s"])
                per_sample.append(oc.info.get("controller_us_per_sample", float("nan")))
                base.append(b)
                cpp.append(c)
            sim = float(oc.info["sim_s"])
            w = statistics.median(walls)
            key = f"{name}/{kind}"
            out[f"{key}/status"] = oc.info["status"]
            out[f"{key}/sim_s"] = sim
            out[f"{key}/wall_s"] = w
            out[f"{key}/realtime_factor"] = sim / w
            # this thread's CPU time of the run: what the run costs when the machine's other jobs take cores away
            out[f"{key}/cpu_realtime_factor"] = sim / statistics.median(cpus)
            out[f"{key}/controller_share"] = statistics.median(ctrl) / w
            out[f"{key}/controller_us_per_sample"] = statistics.median(per_sample)
            out[f"{key}/plant_only_s_per_s"] = statistics.median(base)
            out[f"{key}/cpp_pd_s_per_s"] = statistics.median(cpp)
            out[f"{key}/wall_over_cpp_pd"] = (w / sim) / statistics.median(cpp)
            # the floor of that ratio for any Python controller: the hook with no controller against the C++ PD
            out[f"{key}/plant_only_over_cpp_pd"] = statistics.median(base) / statistics.median(cpp)
            for part, value in scenario_profile(name, kind, robot).items():
                out[f"{key}/profile_us_per_step/{part}"] = value
            if kind == "flexible":
                worst = min(worst, sim / w)
                worst_ratio = max(worst_ratio, out[f"{key}/wall_over_cpp_pd"])
                goal = CONTROLLER_GOAL_US["line" if name.startswith("line") else "contact"]
                ctrl_ok = ctrl_ok and out[f"{key}/controller_us_per_sample"] <= goal
    out["worst_flexible_realtime_factor"] = worst
    out["goal_realtime_factor"] = SCENARIO_GOAL_REALTIME
    out["meets_goal"] = bool(worst >= SCENARIO_GOAL_REALTIME)
    out["worst_flexible_wall_over_cpp_pd"] = worst_ratio
    out["goal_wall_over_cpp_pd"] = SCENARIO_GOAL_CPP_RATIO
    out["meets_cpp_goal"] = bool(worst_ratio <= SCENARIO_GOAL_CPP_RATIO)
    out["goal_controller_us_per_sample_line"] = CONTROLLER_GOAL_US["line"]
    out["goal_controller_us_per_sample_contact"] = CONTROLLER_GOAL_US["contact"]
    out["meets_controller_goal"] = bool(ctrl_ok)
    out["load_average"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return out


@register("formulations", "line-fast with the flexible controller on the FFRF and on the geometrically nonlinear "
                          "plant, interleaved: real-time factors and their ratio")
def _bench_formulations(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    from lambda_exu.plant import PlantOptions
    from studies.line import LINE_SCENARIOS, run_line

    sc = LINE_SCENARIOS["line-fast"]
    walls: dict[str, list[float]] = {"ffrf": [], "nonlinear": []}
    for _ in range(max(1, int(repeat))):
        for formulation in walls:  # interleaved, so a drift of the machine's speed hits both alike
            oc = run_line(sc, "flexible", robot, plant_options=PlantOptions(formulation=formulation))
            walls[formulation].append(oc.info["wall_s"])
    out: dict[str, Any] = {}
    for formulation, w in walls.items():
        out[f"{formulation}/wall_s"] = statistics.median(w)
        out[f"{formulation}/realtime_factor"] = sc.t_end / statistics.median(w)
    out["nonlinear_over_ffrf_wall"] = statistics.median(
        [n / f for n, f in zip(walls["nonlinear"], walls["ffrf"], strict=True)])
    return out


#: the study the throughput benchmark runs (``studies/<name>.toml``)
THROUGHPUT_STUDY = "paper"
#: goal: 2 process workers at least this many times the throughput of 1
THROUGHPUT_GOAL_SPEEDUP = 1.8


def timed_run(config) -> dict[str, Any]:
    """The study runner's default run function (:data:`studies.runner.DEFAULT_RUN_FUNCTION`) with the worker's
    CPU time of the run (``bench_cpu_s``, s) and its pid (``bench_pid``) added, for the throughput benchmark."""
    from studies.runner import DEFAULT_RUN_FUNCTION, resolve_function

    c0 = time.process_time()
    out = dict(resolve_function(DEFAULT_RUN_FUNCTION)(config))
    out["bench_cpu_s"] = time.process_time() - c0
    out["bench_pid"] = os.getpid()
    return out


@register("throughput", "study throughput (runs per second) of the paper study with 1 and 2 process workers, "
                        "interleaved, and the speed-up (the workers' fork server started before the timings)")
def _bench_throughput(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    from studies.config import load_study, study_path
    from studies.runner import run_study, start_worker_server

    study = load_study(study_path(THROUGHPUT_STUDY))  # the study's own robot (``--robot`` is not used here)
    # the workers' fork server (once per process, whatever the number of workers) is started before the timings
    out: dict[str, Any] = {"study": THROUGHPUT_STUDY, "runs": len(study),
                           "worker_server_start_s": start_worker_server()}
    times: dict[int, list[float]] = {1: [], 2: []}
    # the runs' CPU time: all of them (1 worker), the busiest worker's (2 workers)
    cpu: dict[int, list[float]] = {1: [], 2: []}
    loads = []
    for _ in range(max(1, int(repeat))):
        for workers in (1, 2):  # interleaved: a drift of the machine's load hits both alike
            loads.append(os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"))
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                df = run_study(study, f"{__name__}:timed_run", d, backend="process", workers=workers,
                               progress=False)
                times[workers].append(time.perf_counter() - t0)
                if df.attrs["counts"]["failed"]:
                    raise RuntimeError("throughput benchmark: a run failed")
                cpu[workers].append(float(df.groupby("bench_pid")["bench_cpu_s"].sum().max())
                                    if {"bench_pid", "bench_cpu_s"} <= set(df.columns) else float("nan"))
    for workers, ts in times.items():
        t = statistics.median(ts)
        out[f"workers_{workers}/wall_s"] = t
        out[f"workers_{workers}/throughput_runs_per_s"] = len(study) / t
    out["throughput_speedup_2_workers"] = statistics.median(
        [a / b for a, b in zip(times[1], times[2], strict=True)])
    # what 2 free cores would give: the runs' CPU time with 1 worker over the busiest worker's with 2 (the study's
    # wall time on a loaded machine is set by the other jobs as much as by the study)
    out["workers_1/runs_cpu_s"] = statistics.median(cpu[1])
    out["workers_2/busiest_worker_runs_cpu_s"] = statistics.median(cpu[2])
    out["cpu_speedup_2_workers"] = statistics.median([a / b for a, b in zip(cpu[1], cpu[2], strict=True)])
    out["goal_speedup_2_workers"] = THROUGHPUT_GOAL_SPEEDUP
    out["meets_goal"] = bool(out["throughput_speedup_2_workers"] >= THROUGHPUT_GOAL_SPEEDUP)
    out["cpu_count"] = os.cpu_count() or 0
    out["load_average_before"] = statistics.median(loads)
    return out


@register("controller-models", "build the rigid and flexible controller models (sympy derivation + code "
                               "generation) in a fresh process, and again in the same process (cached)")
def _bench_controller_models(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    import json
    import subprocess
    import sys

    code = ("import time, json\n"
            "from fem_data.parameters import default_robot\n"
            "from control.models import controller_model\n"
            "r = default_robot(); out = {}\n"
            "for kind in ('rigid', 'flexible'):\n"
            "    for tag in ('_cold_s', '_cached_s'):\n"
            "        t0 = time.perf_counter(); controller_model(r, kind)\n"
            "        out[kind + tag] = time.perf_counter() - t0\n"
            "print(json.dumps(out))\n")
    runs = []
    for _ in range(max(1, int(repeat))):
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return {k: min(r[k] for r in runs) for k in runs[0]}


@register("memory", "peak resident memory of one process running line-fast with the flexible controller")
def _bench_memory(robot: RobotParameters, repeat: int) -> dict[str, Any]:
    import json
    import subprocess
    import sys

    code = ("import resource, json\n"
            "from studies.line import LINE_SCENARIOS, run_line\n"
            "import lambda_exu.plant\n"
            "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "run_line(LINE_SCENARIOS['line-fast'], 'flexible')\n"
            "print(json.dumps([before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    before, after = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"peak_rss_mb": after / 1024.0, "rss_after_imports_mb": before / 1024.0,
            "run_increment_mb": (after - before) / 1024.0}


def run_benchmarks(robot: RobotParameters, names: list[str] | None = None, repeat: int = 3) -> dict[str, dict]:
    """Run the named benchmarks (all if None) and return ``{name: result}``."""
    names = list(BENCHMARKS) if not names else names
    for n in names:
        if n not in BENCHMARKS:
            raise ParameterError("bench --only", n, f"one of {list(BENCHMARKS)}")
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ParameterError("repeat", repeat, "an integer >= 1")
    return {n: BENCHMARKS[n].fn(robot, repeat) for n in names}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--only", nargs="+", metavar="NAME", default=None,
                   help=f"run only these benchmarks (of: {', '.join(BENCHMARKS)})")
    p.add_argument("--repeat", type=int, default=3, help="runs per timing, best and median reported (default 3)")
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    add_robot_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _versions() -> dict[str, str]:
    import numpy
    import scipy

    out = {"python": platform.python_version(), "numpy": numpy.__version__, "scipy": scipy.__version__}
    try:
        import exudyn

        out["exudyn"] = str(exudyn.__version__)
    except Exception:  # pragma: no cover - exudyn is a hard dependency, but keep the report robust
        pass
    return out


def run(args: argparse.Namespace) -> int:
    if args.list:
        for b in BENCHMARKS.values():
            print(f"{b.name:12s} {b.help}")
        return 0
    robot = robot_from_args(args)
    results = run_benchmarks(robot, args.only, args.repeat)
    if args.json:
        out: dict[str, Any] = {"benchmarks": results, "repeat": args.repeat, "versions": _versions()}
        if "plant" in results:
            out.update({k: results["plant"][k] for k in PLANT_HEADLINE})
        if "scenarios" in results:
            sc = results["scenarios"]
            out["realtime_factor"] = {k[: -len("/realtime_factor")]: v for k, v in sc.items()
                                      if k.endswith("/realtime_factor")}
            out["controller_share"] = {k[: -len("/controller_share")]: v for k, v in sc.items()
                                       if k.endswith("/controller_share")}
            out["controller_us_per_sample"] = {k[: -len("/controller_us_per_sample")]: v for k, v in sc.items()
                                               if k.endswith("/controller_us_per_sample")}
            out["profile_us_per_step"] = {
                f"{name}/{kind}": {part: sc[f"{name}/{kind}/profile_us_per_step/{part}"] for part in PROFILE_PARTS}
                for name in PAPER_SCENARIOS for kind in ("rigid", "flexible")
                if f"{name}/{kind}/profile_us_per_step/total" in sc}
        if "reduce" in results:
            red = results["reduce"]
            out["build_s_cold"] = red.get("cold_s", red.get("build_s_cold"))
            out["build_s_cached"] = red.get("cached_s", red.get("build_s_cached"))
        if "throughput" in results:
            out["throughput_runs_per_s"] = {w: results["throughput"][f"workers_{w}/throughput_runs_per_s"]
                                            for w in (1, 2)}
            out["throughput_speedup_2_workers"] = results["throughput"]["throughput_speedup_2_workers"]
            out["cpu_speedup_2_workers"] = results["throughput"]["cpu_speedup_2_workers"]
        if "memory" in results:
            out["peak_rss_mb"] = results["memory"]["peak_rss_mb"]
        emit_json(out)
        return 0
    for name, res in results.items():
        print(f"{name}: {BENCHMARKS[name].help}")
        for k, v in res.items():
            print(f"    {k:30s} {_format(k, v)}")
    return 0


#: keys of the plant benchmark repeated at the top level of ``--json``
PLANT_HEADLINE = ("plant_python_pd_s_per_s", "plant_cpp_pd_s_per_s", "hook_share", "realtime_factor_python_pd",
                  "realtime_factor_cpp_pd")


def _format(key: str, value: Any) -> str:
    """A table cell: times per simulated second in s/s, other times in ms, floats to 4 digits."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return str(value)
    if key.endswith("_s_per_s"):
        return f"{value:10.4f} s/s"
    if key.endswith("_s"):
        return f"{value * 1e3:10.2f} ms"
    if isinstance(value, float):
        return f"{value:10.4g}"
    return str(value)
