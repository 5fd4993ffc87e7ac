"""Run a study through one Executor-style interface; write results as they come; resume.

Backends (all :class:`concurrent.futures.Executor`, see :func:`make_executor`):

``"serial"``
    :class:`SerialExecutor`, in this process, one run after the other.
``"process"``
    :class:`~concurrent.futures.ProcessPoolExecutor` whose workers are forked from a fork server
    that imported the toolkit once (``forkserver`` start method, :func:`_worker_context`; ``spawn``
    where there is none): every worker builds its own state (Exudyn objects are never shared).
    Default workers: ``os.cpu_count()``.
``"mpi"``
    :class:`mpi4py.futures.MPIPoolExecutor` (the ``mpi`` extra). Start the study under
    ``mpiexec -n N python -m mpi4py.futures -m lambda_exu study ... --backend mpi`` (or a script):
    rank 0 runs the study and writes every file, ranks 1..N-1 execute the runs. The workers
    import only the run function, never the main script (``main=False``). Started without
    ``mpiexec``, the pool spawns ``workers`` processes with ``MPI_Comm_spawn``.

The run function is given by an importable reference ``"module:function"`` (workers import it)
and is called as ``function(config: ScenarioConfig) -> Mapping[str, object]``. Scalar values of
the returned mapping (bool, int, float, str, None, numpy scalars) are **metrics**, one CSV column
each; array-like values (numpy arrays, lists, tuples) are **time series**, saved in
``out_dir/runs/<run_id>.npz``. A run that raises is recorded as failed with ``"Type: message"``;
an exception with a numeric ``time`` attribute (the toolkit's ``SimulationError``) also records
the simulated time it failed at in ``failed_at_s``; the traceback goes to
``out_dir/runs/<run_id>.traceback.txt``; the study goes on.

Results file ``out_dir/results.csv``: one row per run, written by the parent process only, one
``write`` + ``flush`` + ``fsync`` per whole row as each run finishes, so the file is valid
whenever the study is killed; when the study has run to its end the file is rewritten (atomically) with its
rows in expansion order (``index``), whatever order the workers finished them in. Columns, in order:

* ``run_id, index, status, scenario, controller, seed, replicate``
* the configuration flattened: ``scenario.<option>``, ``controller.<option>``, ``robot.<path>``,
  ``plant.<option>`` (sorted)
* the metrics, in the order they first appear (a metric whose name would clash with another
  column is stored as ``metric.<name>``)
* ``error, failed_at_s, wall_time_s, series_file, study, version.exudyn, version.numpy,
  version.scipy, version.lambda-exu, config_hash, config`` (the canonical JSON of the run's
  configuration)

When a row brings a column the file does not have yet (the first metrics, a new metric), the
file is rewritten with the wider header into a temporary file that atomically replaces it.
A study started again on the same ``out_dir`` skips every run whose ``config_hash`` is in the
file with status ``ok`` and runs the others again (earlier failed rows of those runs are
replaced).
"""

from __future__ import annotations

import csv
import errno
import importlib
import importlib.util
import io
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures._base import BrokenExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fem_data.errors import LambdaExuError, ParameterError
from studies.config import RunSpec, StudyConfig, canonical_json

if TYPE_CHECKING:  # pragma: no cover - pandas is imported where tables are read (not in the workers)
    import pandas as pd

__all__ = [
    "BACKENDS",
    "DEFAULT_RUN_FUNCTION",
    "RESULTS_FILE",
    "SerialExecutor",
    "make_executor",
    "function_reference",
    "resolve_function",
    "execute_run",
    "run_study",
    "read_results",
    "package_versions",
]

BACKENDS = ("serial", "process", "mpi")
#: the run function of the command line: dispatch to the registered scenario
DEFAULT_RUN_FUNCTION = "studies.scenarios:run_scenario"
RESULTS_FILE = "results.csv"

_FRONT = ("run_id", "index", "status", "scenario", "controller", "seed", "replicate")
_BACK = ("error", "failed_at_s", "wall_time_s", "series_file", "study", "version.exudyn", "version.numpy",
         "version.scipy", "version.lambda-exu", "config_hash", "config")
_PARAM_PREFIXES = ("scenario.", "controller.", "robot.", "plant.")
_STRING_COLUMNS = ("run_id", "status", "scenario", "controller", "error", "series_file", "study", "version.exudyn",
                   "version.numpy", "version.scipy", "version.lambda-exu", "config_hash", "config")
_VERSIONED = ("exudyn", "numpy", "scipy", "lambda-exu")


# ---------------------------------------------------------------------------------------------
# executors
# ---------------------------------------------------------------------------------------------
class SerialExecutor(Executor):
    """An :class:`~concurrent.futures.Executor` that runs each call at ``submit``, in this process.

    Exceptions of the call are stored in the returned future, as in a pool;
    ``KeyboardInterrupt`` and other ``BaseException`` propagate at once.
    """

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: Future = Future()
        future.set_running_or_notify_cancel()
        try:
            result = fn(*args, **kwargs)
        except Exception as err:  # noqa: BLE001 - stored like a pool would
            future.set_exception(err)
        else:
            future.set_result(result)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


def _check_backend(backend: str, workers: int | None) -> None:
    if backend not in BACKENDS:
        raise ParameterError("backend", backend, f"one of {', '.join(BACKENDS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError("workers", workers, "an integer >= 1")
    if backend == "mpi" and importlib.util.find_spec("mpi4py") is None:
        raise LambdaExuError("backend 'mpi' needs mpi4py and an MPI library; install them with "
                             "`pip install 'lambda-exu[mpi]' mpich` (or use --backend process)")


def make_executor(backend: str = "process", workers: int | None = None) -> Executor:
    """An executor of the given backend.

    Parameters
    ----------
    backend : {"serial", "process", "mpi"}
        See the module docstring.
    workers : int or None
        Number of worker processes; ``None``: ``os.cpu_count()`` for ``"process"``, and for
        ``"mpi"`` the ranks started by ``mpiexec`` (or the MPI universe size). Ignored by
        ``"serial"``.

    Raises
    ------
    ParameterError
        For an unknown backend or ``workers < 1``.
    LambdaExuError
        If ``"mpi"`` is asked for and mpi4py is not installed.
    """
    _check_backend(backend, workers)
    if backend == "serial":
        return SerialExecutor()
    if backend == "process":
        return ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, mp_context=_worker_context(),
                                   initializer=_start_worker,
                                   initargs=(os.getpid(), dict(os.environ), list(sys.path)))
    try:
        from mpi4py.futures import MPIPoolExecutor
    except ImportError as err:
        raise LambdaExuError(
            f"backend 'mpi' needs mpi4py and an MPI library ({err}); install them with "
            "`pip install 'lambda-exu[mpi]' mpich` (or use --backend process)") from None
    # the workers import run functions by name; they need not (and must not) run the main script
    return MPIPoolExecutor(max_workers=workers, main=False)


#: the module the process backend's fork server imports once (:mod:`studies._preload`)
WORKER_PRELOAD = "studies._preload"


def _worker_context() -> multiprocessing.context.BaseContext:
    """The start method of the process backend's workers: ``forkserver`` where the platform has it (POSIX), its
    server preloading :data:`WORKER_PRELOAD`, else ``spawn``.

    The fork server is started once per process (at the first process pool) from a fresh interpreter, imports
    the toolkit once and forks each worker from there: a worker starts with the modules loaded instead of
    importing them (and initializing numba's LLVM) again, and builds no state it would share (no model, no
    Exudyn system is made in the server). The environment and ``sys.path`` of the study's process at the pool's
    creation are given to each worker (:func:`_start_worker`); what a module reads from the environment when it
    is imported (``EXUDYN_MODULE``) is what the fork server saw when it started.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([WORKER_PRELOAD])
        return context
    return multiprocessing.get_context("spawn")  # pragma: no cover - not POSIX


def start_worker_server() -> float:
    """Start the process backend's fork server now (otherwise the first process pool starts it); returns the
    seconds it took (0 when it runs already or the platform has none). For timing studies without it."""
    context = _worker_context()
    if context.get_start_method() != "forkserver":  # pragma: no cover - not POSIX
        return 0.0
    t0 = time.perf_counter()
    process = context.Process(target=time.sleep, args=(0.0,))  # forked once the server has loaded its modules
    process.start()
    process.join()
    return time.perf_counter() - t0


def _start_worker(parent_pid: int, environ: dict[str, str], path: list[str]) -> None:
    """Worker initializer: the study process' environment and ``sys.path`` (a forked worker would otherwise keep
    the fork server's; with numba set otherwise than the server saw it, the choices it inherited are forgotten,
    :func:`control.compiled.forget_choices`), then :func:`_end_with_parent`."""
    if dict(os.environ) != environ:
        os.environ.clear()
        os.environ.update(environ)
        preload = sys.modules.get(WORKER_PRELOAD)
        if preload is not None:
            from control.compiled import forget_choices, numba_enabled

            if getattr(preload, "NUMBA", None) != numba_enabled():  # the server chose under another setting
                forget_choices()
    sys.path[:] = path
    _end_with_parent(parent_pid)


def _alive(pid: int) -> bool:
    """Whether the process ``pid`` exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - exists, another user's
        return True
    return True


def _end_with_parent(parent_pid: int, poll_s: float = 0.5) -> None:
    """The worker ends when the study's process is gone, even when that was killed (SIGKILL leaves no chance to
    shut the pool down). On Linux the kernel sends SIGKILL at the death of the worker's parent
    (``prctl(PR_SET_PDEATHSIG)``): the study's process, or the fork server, which ends with it; everywhere a
    daemon thread checks every ``poll_s`` seconds that the study's process and the worker's parent are there."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl: the thread below does it
            pass
    direct = os.getppid()
    if direct == 1 or not _alive(parent_pid):  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != direct or not _alive(parent_pid):
                os._exit(1)

    threading.Thread(target=watch, name="lambda-exu-parent-watch", daemon=True).start()


# ---------------------------------------------------------------------------------------------
# the run function, in the worker
# ---------------------------------------------------------------------------------------------
def function_reference(func: str | Callable[..., Any]) -> str:
    """The importable ``"module:function"`` reference of a run function.

    Raises
    ------
    ParameterError
        For a lambda, a nested function or any callable that cannot be imported by name.
    """
    if isinstance(func, str):
        resolve_function(func)
        return func
    module = getattr(func, "__module__", None)
    qualname = getattr(func, "__qualname__", None)
    if not module or not qualname or "<" in qualname or module == "__main__":
        raise ParameterError("run_function", func,
                             "a module-level function importable by name ('module:function'); workers import it")
    ref = f"{module}:{qualname}"
    if resolve_function(ref) is not func:
        raise ParameterError("run_function", func, f"importable as {ref!r}")
    return ref


def resolve_function(ref: str) -> Callable[..., Any]:
    """Import the function ``"package.module:function"`` (``"package.module.function"`` works too)."""
    module_name, sep, attr = ref.partition(":")
    if not sep:
        module_name, _, attr = ref.rpartition(".")
    if not module_name or not attr:
        raise ParameterError("run_function", ref, "a reference 'module:function'")
    try:
        obj: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        raise ParameterError("run_function", ref, f"importable ({err})") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ParameterError("run_function", ref, f"a function defined in {module_name}") from None
    if not callable(obj):
        raise ParameterError("run_function", ref, "callable")
    return obj


_VERSIONS: dict[str, str] | None = None


def package_versions() -> dict[str, str]:
    """Versions of exudyn, numpy, scipy and lambda-exu in this process (``""`` if not installed)."""
    global _VERSIONS
    if _VERSIONS is None:
        from importlib.metadata import PackageNotFoundError, version

        found = {}
        for name in _VERSIONED:
            try:
                found[name] = version(name)
            except PackageNotFoundError:
                found[name] = ""
        _VERSIONS = found
    return dict(_VERSIONS)


def _split_output(output: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if not isinstance(output, Mapping):
        raise TypeError(f"a run function must return a mapping of metrics and time series, got {type(output).__name__}")
    metrics: dict[str, Any] = {}
    series: dict[str, np.ndarray] = {}
    for key, value in output.items():
        if not isinstance(key, str) or not key:
            raise TypeError(f"result keys must be non-empty strings, got {key!r}")
        if isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()
        if isinstance(value, np.generic):
            value = value.item()
        if value is None or isinstance(value, (bool, int, float, str)):
            metrics[key] = value
        elif isinstance(value, (np.ndarray, list, tuple)):
            series[key] = np.asarray(value)
        else:
            raise TypeError(f"result {key!r} has unsupported type {type(value).__name__} "
                            "(metrics: numbers, bools, strings; time series: arrays)")
    return metrics, series


def execute_run(function_ref: str, spec: RunSpec) -> dict[str, Any]:
    """Run one configuration; runs in the worker, never raises for an error of the run.

    Returns
    -------
    dict
        ``status`` ("ok" or "failed"), ``metrics``, ``series``, ``error``, ``failed_at_s``,
        ``traceback``, ``wall_time_s`` (s), ``versions``.
    """
    record: dict[str, Any] = {"status": "ok", "metrics": {}, "series": {}, "error": "", "failed_at_s": None,
                              "traceback": "", "versions": package_versions()}
    start = time.perf_counter()
    try:
        func = resolve_function(function_ref)
        record["metrics"], record["series"] = _split_output(func(spec.config))
    except (Exception, SystemExit) as err:  # noqa: BLE001 - a failed run is a result; Ctrl-C still stops
        record.update(_failure(err))
    record["wall_time_s"] = time.perf_counter() - start
    return record


#: a simulation error's message: "simulation failed (<reason>) at t = <time> s[: <detail>]"
_SIMULATION_FAILED = re.compile(r"simulation failed \((?P<reason>[^)]*)\) at t = (?P<time>[-+0-9.eE]+) s(?:: |$)")


def _partial_series(err: BaseException) -> dict[str, np.ndarray]:
    """The time series a failed simulation computed before it failed (``err.result.data``), or ``{}``."""
    data = getattr(getattr(err, "result", None), "data", None)
    if not isinstance(data, Mapping):
        return {}
    return {str(k): np.asarray(v) for k, v in data.items() if isinstance(v, np.ndarray) and v.ndim >= 1}


def _failure(err: BaseException, note: str = "") -> dict[str, Any]:
    """The record of a failed run: the error's type and message (a simulation error that wraps the plant's own
    message is given once, the innermost, with its time), ``failed_at_s`` (the simulated time it failed at, from
    the innermost message or the error's ``time``) and the partial time series it carries."""
    message = " ".join(str(err).split())
    failed_at = getattr(err, "time", None)
    if isinstance(failed_at, bool) or not isinstance(failed_at, (int, float)):
        failed_at = None
    while True:  # "simulation failed (x) at t = 0.44 s: simulation failed (x) at t = 0.45 s: why" -> the inner one
        outer = _SIMULATION_FAILED.match(message)
        inner = _SIMULATION_FAILED.match(message, outer.end()) if outer else None
        if inner is None:
            break
        message = message[outer.end():]
    found = _SIMULATION_FAILED.match(message)
    if found is not None and failed_at is not None:
        failed_at = float(found["time"])
    return {"status": "failed", "metrics": {}, "series": _partial_series(err),
            "error": f"{type(err).__name__}: {message}{note}", "failed_at_s": failed_at,
            "traceback": "".join(traceback.format_exception(type(err), err, err.__traceback__))}


# ---------------------------------------------------------------------------------------------
# the results file
# ---------------------------------------------------------------------------------------------
def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, (int, str)):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value):
            return repr(value)
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return canonical_json(value)


def _column_kind(name: str) -> int:
    if name in _FRONT:
        return 0
    if name.startswith(_PARAM_PREFIXES):
        return 1
    if name in _BACK:
        return 3
    return 2


def _metric_column(name: str) -> str:
    return name if _column_kind(name) == 2 else f"metric.{name}"


def _header(columns: Sequence[str]) -> list[str]:
    """Canonical column order: front, parameters (sorted), metrics (in order), back."""
    metrics = list(dict.fromkeys(c for c in columns if _column_kind(c) == 2))
    params = sorted({c for c in columns if _column_kind(c) == 1})
    return [*_FRONT, *params, *metrics, *_BACK]


class _ResultsFile:
    """``results.csv`` written from the parent only: whole rows, flushed; atomic rewrites."""

    def __init__(self, path: Path, rows: list[dict[str, str]], columns: Sequence[str]):
        self.path = path
        self.rows = rows
        self.header = _header([*columns, *(c for row in rows for c in row)])
        self._fh: io.TextIOWrapper | None = None
        self._rewrite()

    def _rewrite(self) -> None:
        if self._fh is not None:
            self._fh.close()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.header, lineterminator="\n")
            writer.writeheader()
            for row in self.rows:
                writer.writerow({c: row.get(c, "") for c in self.header})
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        self._fh = self.path.open("a", newline="", encoding="utf-8")

    def append(self, row: dict[str, str]) -> None:
        self.rows.append(row)
        if any(c not in self.header for c in row):
            self.header = _header([*self.header, *row])
            self._rewrite()
            return
        buf = io.StringIO()
        csv.DictWriter(buf, fieldnames=self.header, lineterminator="\n").writerow(
            {c: row.get(c, "") for c in self.header})
        assert self._fh is not None
        self._fh.write(buf.getvalue())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def sort_by_index(self) -> None:
        """Rewrite the file with its rows in expansion order (stable: a run's rows keep their order)."""

        def index(row: dict[str, str]) -> int:
            try:
                return int(row.get("index", ""))
            except ValueError:
                return sys.maxsize

        self.rows.sort(key=index)
        self._rewrite()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _read_rows(path: Path) -> list[dict[str, str]]:
    """Complete rows of a results file (a torn last line, e.g. after a power cut, is dropped)."""
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        return []
    rows = []
    for values in reader:
        if len(values) == len(header):
            rows.append(dict(zip(header, values, strict=True)))
    return rows


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a results file (or the ``results.csv`` of a study directory) as a DataFrame.

    Floats are read back exactly (they are written as their shortest repr); identifiers, status,
    error text, versions and the configuration JSON are strings.
    """
    p = Path(path)
    if p.is_dir():
        p = p / RESULTS_FILE
    if not p.is_file():
        raise ParameterError("results file", str(p), "an existing results.csv")
    import pandas as pd

    header = pd.read_csv(p, nrows=0).columns
    dtypes = {c: str for c in _STRING_COLUMNS if c in header}
    # pandas >= 3 parses floats exactly by default (and deprecates the option)
    exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
    return pd.read_csv(p, dtype=dtypes, keep_default_na=False,
                       na_values={c: ["", "nan", "NaN"] for c in header if c not in dtypes}, **exact)


def _row(spec: RunSpec, record: Mapping[str, Any], study: str, series_file: str) -> dict[str, str]:
    versions = record.get("versions") or {}
    row: dict[str, Any] = {"run_id": spec.run_id, "index": spec.index, "status": record["status"],
                           "replicate": spec.replicate}
    row.update(spec.config.flat())
    for key, value in record["metrics"].items():
        row[_metric_column(key)] = value
    row.update({"error": record["error"], "failed_at_s": record["failed_at_s"],
                "wall_time_s": record.get("wall_time_s"), "series_file": series_file, "study": study,
                "config_hash": spec.config_hash, "config": spec.config.canonical_json()})
    for name in _VERSIONED:
        row[f"version.{name}"] = versions.get(name, "")
    return {k: _cell(v) for k, v in row.items()}


def _write_atomic(path: Path, write: Callable[[io.BufferedWriter], None]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        write(fh)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------------------------
class _Progress:
    """tqdm if installed, else a one-line bar on stderr; silent unless enabled and stderr is a TTY."""

    def __init__(self, total: int, done: int, enabled: bool, desc: str):
        self.enabled = bool(enabled) and sys.stderr.isatty()
        self.total, self.done, self.failed, self.desc = total, done, 0, desc
        self._bar = None
        self._start = time.monotonic()
        self._last = 0.0
        if not self.enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            self._draw(force=True)
        else:
            self._bar = tqdm(total=total, initial=done, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(1)
            if self.failed:
                self._bar.set_postfix(failed=self.failed)
        else:
            self._draw(force=self.done == self.total)

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < 0.2:
            return
        self._last = now
        frac = self.done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(frac * width) + "." * (width - int(frac * width))
        elapsed = now - self._start
        failed = f", {self.failed} failed" if self.failed else ""
        sys.stderr.write(f"\r{self.desc} [{bar}] {self.done}/{self.total}{failed} {elapsed:6.1f} s")
        sys.stderr.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            self._draw(force=True)
            sys.stderr.write("\n")
            sys.stderr.flush()


# ---------------------------------------------------------------------------------------------
# the study
# ---------------------------------------------------------------------------------------------
#: a run's expected cost relative to one on the 11-DOF FFRF plant, by ``plant.formulation``: the geometrically
#: nonlinear plant is built afresh for each run and steps more slowly (2-3x the wall time of the same run on the
#: FFRF plant in the paper study, docs/decisions/104-speed.md)
FORMULATION_COST = {"nonlinear": 3.0}


def expected_cost(spec: RunSpec) -> float:
    """A first guess of a run's cost (relative, from its configuration alone): :data:`FORMULATION_COST` of its
    ``plant.formulation``, else 1.

    A pool of workers takes the pending runs costliest first (longest processing time first, stable among equal
    guesses), so that the end of the queue does not leave a worker idle while another finishes a long run."""
    plant = spec.config.plant
    return FORMULATION_COST.get(plant.get("formulation"), 1.0) if plant else 1.0


def _unique(specs: Sequence[RunSpec]) -> Iterator[RunSpec]:
    seen: set[str] = set()
    for spec in specs:
        if spec.config_hash not in seen:
            seen.add(spec.config_hash)
            yield spec


def run_study(
    study: StudyConfig,
    run_function: str | Callable[..., Any],
    out_dir: str | Path,
    backend: str = "process",
    workers: int | None = None,
    progress: bool = True,
    retry_failed: bool = True,
) -> pd.DataFrame:
    """Run every run of a study, writing results as they come; resume an interrupted study.

    Parameters
    ----------
    study : StudyConfig
        The study; its runs are :meth:`StudyConfig.expand`.
    run_function : str or callable
        ``"module:function"`` (or a module-level function) called as ``function(config)`` in the
        workers; see the module docstring for what it returns.
        :data:`DEFAULT_RUN_FUNCTION` dispatches to the registered scenarios.
    out_dir : str or Path
        Output directory (created): ``results.csv``, ``runs/<run_id>.npz``, ``study.json``.
    backend : {"serial", "process", "mpi"}
        See :func:`make_executor`.
    workers : int or None
        Worker processes (default: all cores, or the MPI ranks).
    progress : bool
        Show a progress bar on stderr (only if it is a terminal).
    retry_failed : bool
        Run again the runs recorded as failed in an existing ``results.csv``.

    Returns
    -------
    pandas.DataFrame
        One row per run of the study in expansion order, as read back from ``results.csv``
        (see :func:`read_results`). ``df.attrs`` holds ``counts`` (``total``, ``ok``, ``failed``,
        ``skipped``: the ok runs found done and not run again), ``csv``, ``out_dir`` and
        ``wall_time_s`` (of this call, s).
    """
    if not isinstance(study, StudyConfig):
        raise ParameterError("study", study, "a StudyConfig")
    ref = function_reference(run_function)
    _check_backend(backend, workers)  # before anything is written
    out = Path(out_dir)
    csv_path = out / RESULTS_FILE
    _check_same_study(out, study, _existing_rows(csv_path))  # before anything is written (again under the lock)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    lock = _lock_directory(out)
    start = time.perf_counter()
    try:
        table = _run_locked(study, ref, out, csv_path, backend, workers, progress, retry_failed)
    finally:
        lock.close()
    table.attrs["wall_time_s"] = time.perf_counter() - start
    return table


def _lock_directory(out: Path) -> io.TextIOWrapper:
    """An exclusive lock on ``out/.lock`` (released when the process ends, even when killed)."""
    fh = (out / ".lock").open("a")
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        return fh
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        if err.errno not in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
            return fh  # a file system without flock (some cluster mounts): run unlocked
        fh.close()
        raise LambdaExuError(f"another study is running in {out} (it holds {out / '.lock'})") from None
    return fh


def _run_locked(study: StudyConfig, ref: str, out: Path, csv_path: Path, backend: str, workers: int | None,
                progress: bool, retry_failed: bool) -> pd.DataFrame:
    specs = list(_unique(study.expand()))
    wanted = {spec.config_hash for spec in specs}

    existing = _existing_rows(csv_path)
    _check_same_study(out, study, existing)
    # an ok run whose time series file is gone is run again (its report would fail without it)
    done = {row["config_hash"] for row in existing if row.get("status") == "ok"
            and (not row.get("series_file") or (out / row["series_file"]).is_file())}
    redo = wanted - done if retry_failed else wanted - {row.get("config_hash") for row in existing}
    kept = [row for row in existing if row.get("config_hash") not in redo]
    pending = [spec for spec in specs if spec.config_hash in redo]
    skipped = len(specs) - len(pending)

    _write_atomic(out / "study.json",
                  lambda fh: fh.write((json.dumps(study.to_dict(), indent=2, sort_keys=True) + "\n").encode()))
    param_columns = sorted({k for spec in specs for k in spec.config.flat()})
    results = _ResultsFile(csv_path, kept, param_columns)
    bar = _Progress(len(specs), skipped, progress, study.name)

    pool = _Pool(backend, workers)
    window = 1 if backend == "serial" else 2 * pool.size
    if backend != "serial" and pool.size > 1:
        pending.sort(key=expected_cost, reverse=True)  # the costliest first (stable: else in expansion order)
    queue = iter(pending)
    in_flight: dict[Future, tuple[RunSpec, int]] = {}
    try:
        while True:
            while len(in_flight) < window:
                spec = next(queue, None)
                if spec is None:
                    break
                in_flight[pool.submit(execute_run, ref, spec)] = (spec, pool.generation)
            if not in_flight:
                break
            finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            for future in [f for f in in_flight if f in finished]:  # in submission order
                spec, generation = in_flight.pop(future)
                try:
                    record = future.result()
                except BrokenExecutor as err:
                    # every run in flight on a pool whose worker died ends here; the culprit is unknown
                    record = _failure(err, " (a worker process died, e.g. a crash in native code, while this "
                                           "run was queued or running; run the study again to retry it)")
                    pool.renew(generation)
                except Exception as err:  # noqa: BLE001 - e.g. an unpicklable result
                    record = _failure(err)
                _store(results, out, spec, record, study.name)
                bar.update(record["status"] == "ok")
    except BaseException:
        pool.executor.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.executor.shutdown(wait=True)
        results.sort_by_index()  # the pool took the costliest first: the file in expansion order again
    finally:
        results.close()
        bar.close()

    table = read_results(csv_path)
    order = {spec.config_hash: spec.index for spec in specs}
    table = table[table["config_hash"].isin(wanted)].drop_duplicates("config_hash", keep="last")
    table = table.assign(index=table["config_hash"].map(order)).sort_values("index", kind="stable")
    table = table.reset_index(drop=True)
    status = table["status"]
    table.attrs["counts"] = {"total": len(specs), "ok": int((status == "ok").sum()),
                             "failed": int((status != "ok").sum()), "skipped": skipped}
    table.attrs["csv"] = str(csv_path)
    table.attrs["out_dir"] = str(out)
    return table


def _existing_rows(csv_path: Path) -> list[dict[str, str]]:
    """The rows of an existing results file; a file the study runner did not write (not UTF-8 text, no
    ``run_id``/``status``/``config_hash`` columns) is refused, never replaced."""
    if not csv_path.exists():
        return []
    what = "a results.csv written by the study runner (move it away or choose another output directory)"
    if not csv_path.is_file():
        raise ParameterError("out_dir", str(csv_path), what)
    try:
        with csv_path.open(encoding="utf-8", newline="") as fh:
            header = next(csv.reader(fh), None)
        rows = _read_rows(csv_path)
    except (UnicodeDecodeError, csv.Error) as err:
        raise ParameterError("out_dir", str(csv_path), f"{what}; it is not CSV text ({err})") from None
    if header is None:  # an empty file (killed before the header was written)
        return []
    if not {"run_id", "status", "config_hash"} <= set(header):
        raise ParameterError("out_dir", str(csv_path),
                             f"{what}; its header has no run_id/status/config_hash columns")
    return rows


def _check_same_study(out: Path, study: StudyConfig, rows: Sequence[Mapping[str, str]]) -> None:
    """Refuse to add the runs of one study to the results of another (resuming the same study is fine)."""
    names = {row.get("study", "") for row in rows} - {""}
    study_file = out / "study.json"
    if study_file.is_file():
        try:
            found = json.loads(study_file.read_text(encoding="utf-8")).get("name", "")
        except (OSError, ValueError, AttributeError):
            found = ""
        if found and rows:
            names.add(str(found))
    others = sorted(names - {study.name})
    if others:
        raise ParameterError("out_dir", str(out), f"the directory of the study {study.name!r} or a new one (it holds "
                                                f"the results of the study {others[0]!r}; choose another directory)")


class _Pool:
    """The study's executor, replaced by a fresh one when a worker died (a broken pool)."""

    def __init__(self, backend: str, workers: int | None):
        self.backend, self.workers = backend, workers
        self.executor = make_executor(backend, workers)
        self.generation = 0
        #: number of workers: as asked, else all cores, or the MPI pool's size (waits for its workers)
        self.size = int(getattr(self.executor, "num_workers", 0) or 0) or workers or os.cpu_count() or 1

    def renew(self, generation: int) -> None:
        """Replace the executor if it is still the one of ``generation`` (the one that broke)."""
        if generation == self.generation:
            self.executor.shutdown(wait=False, cancel_futures=True)
            self.executor = make_executor(self.backend, self.workers)
            self.generation += 1

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        try:
            return self.executor.submit(fn, *args)
        except BrokenExecutor:
            self.renew(self.generation)
            return self.executor.submit(fn, *args)


def _store(results: _ResultsFile, out: Path, spec: RunSpec, record: Mapping[str, Any], study: str) -> None:
    """Series and traceback files first, then the CSV row (so an ok row always has its files)."""
    series_file = ""
    if record["series"]:
        series_file = f"runs/{spec.run_id}.npz"
        _write_atomic(out / series_file, lambda fh: np.savez(fh, **record["series"]))
    traceback_file = out / "runs" / f"{spec.run_id}.traceback.txt"
    if record.get("traceback"):
        _write_atomic(traceback_file, lambda fh: fh.write(record["traceback"].encode()))
    elif traceback_file.exists():  # from an earlier failed attempt
        traceback_file.unlink()
    results.append(_row(spec, record, study, series_file))
