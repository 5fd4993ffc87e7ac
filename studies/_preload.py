"""What the process backend's fork server loads once, so that its workers start warm (studies.runner).

Imported by the fork server of :func:`studies.runner.make_executor` (``multiprocessing``'s ``forkserver`` start
method, ``set_forkserver_preload``): the modules a run of the registered scenarios imports (numpy, scipy, Exudyn,
the plant, the controllers, the studies) and, when numba is enabled (:func:`control.compiled.numba_enabled`),
numba with LLVM initialized, the default robot's controller models and the controllers' numba kernels (their
machine code loaded from numba's cache). Each worker is forked from that process: it inherits them instead of
loading them again (about 1 s CPU per worker on this project's machine, docs/decisions/104-speed.md). No
Exudyn system and no plant is built here: every worker builds its own. A worker whose study runs with numba
set otherwise than the server saw it forgets the inherited choices (:func:`studies.runner._start_worker`).
Failures are ignored (the fork server skips a preload module that fails, and a worker loads what it needs
itself).
"""

# ruff: noqa: E402 - OpenBLAS's setting must come before numpy's import
from __future__ import annotations

import os
import sys

# OpenBLAS (numpy's and scipy's) keeps its idle threads spinning for 2^28 cycles (about 0.1 s) after each of its
# threaded calls: 0.02-0.13 s CPU per paper run on this project's 2-core machine (10-30 % of the run), taken from
# the other worker of a 2-worker study. 2^4 cycles instead: the idle threads sleep at once and wake on the next
# threaded call. The thread count, and so every number, is unchanged. OpenBLAS reads it when it loads: here, in the
# fork server, before numpy (the workers inherit it); an explicit setting wins. docs/decisions/104-speed.md
os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")
#: the setting the workers' OpenBLAS loaded with ("" if numpy was loaded before this module: then it had no effect)
OPENBLAS_THREAD_TIMEOUT = "" if "numpy" in sys.modules else os.environ["OPENBLAS_THREAD_TIMEOUT"]

import numpy  # noqa: F401
import scipy.linalg  # noqa: F401

import control.factories  # noqa: F401
import control.feedforward  # noqa: F401
import control.impedance  # noqa: F401
import control.kalman  # noqa: F401
import lambda_exu.plant  # noqa: F401
import studies.contact  # noqa: F401
import studies.line  # noqa: F401
import studies.runner  # noqa: F401
import studies.scenarios  # noqa: F401
from control.compiled import numba_enabled

#: whether numba was enabled when the server loaded (a worker of another setting forgets the choices made here)
NUMBA = numba_enabled()

if NUMBA:
    try:
        import numba

        numba.njit(cache=False)(lambda x: x + 1.0)(1.0)  # initializes LLVM once for every forked worker
        # the default robot's controller models and the controllers' kernels, numba's machine code loaded
        from control.laws import friction_sensitivity, impedance_sample
        from control.models import controller_model
        from fem_data.parameters import load_robot

        for _kind in ("rigid", "flexible"):
            controller_model(load_robot(), _kind)
        impedance_sample()
        friction_sensitivity()
    except Exception:  # noqa: BLE001 - a warm-up only
        pass
