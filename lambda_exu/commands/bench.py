"""``lambda-exu bench``: wall-time benchmarks, a registry of small timed functions.

A benchmark is a function ``fn(robot, repeat) -> dict[str, float | int | str]`` registered
with :func:`register`; times are in seconds (the best of ``repeat`` runs, plus the
median), other entries describe the case. Add one with::

    @register("my-case", "what it measures")
    def _my_case(robot, repeat):
        return {"build_s": best_of(repeat, lambda: ...)[0]}

``lambda-exu bench`` runs all (or ``--only NAME ...``) and prints a table or, with
``--json``, one JSON object ``{"benchmarks": {name: result}, "versions": {...}}``.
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
HELP = "time FE assembly, reduction (cold and cached) and Exudyn body creation"
DESCRIPTION = ("Wall-time benchmarks of the toolkit's building blocks on this machine. Times are the best of "
               "--repeat runs in s (median alongside). The cold reduction uses a fresh temporary cache directory; "
               "the cached one reads the files the cold run wrote.")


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
        emit_json({"benchmarks": results, "repeat": args.repeat, "versions": _versions()})
        return 0
    for name, res in results.items():
        print(f"{name}: {BENCHMARKS[name].help}")
        for k, v in res.items():
            print(f"    {k:18s} {v * 1e3:10.2f} ms" if k.endswith("_s") else f"    {k:18s} {v}")
    return 0
