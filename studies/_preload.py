"""What the process backend's fork server loads once, so that its workers start warm (studies.runner).

Imported by the fork server of :func:`studies.runner.make_executor` (``multiprocessing``'s ``forkserver`` start
method, ``set_forkserver_preload``): the modules a run of the registered scenarios imports (numpy, scipy, Exudyn,
the plant, the controllers, the studies) and, when numba is enabled (:func:`control.compiled.numba_enabled`),
numba with LLVM initialized by compiling one trivial function. Each worker is forked from that process: it
inherits the imported modules instead of importing them again (about 0.6-0.9 s CPU per worker on this
project's machine, docs/decisions/104-speed.md). Nothing is built here (no model, no Exudyn system): every
worker still builds its own state. Failures are ignored (the fork server skips a preload module that fails,
and a worker imports what it needs itself).
"""

from __future__ import annotations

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

if numba_enabled():
    try:
        import numba

        numba.njit(cache=False)(lambda x: x + 1.0)(1.0)  # initializes LLVM once for every forked worker
    except Exception:  # noqa: BLE001 - a warm-up only
        pass
