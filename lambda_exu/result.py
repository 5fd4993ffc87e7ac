"""Time series of a plant run (sensors, inputs and ground truth, as arrays, DataFrame and files) and its failure."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fem_data.errors import LambdaExuError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

__all__ = ["SimulationResult", "SimulationError", "SENSOR_KEYS", "INPUT_KEYS", "jsonable"]

#: what the controller saw
SENSOR_KEYS = ("sensor_s", "sensor_s_dot", "sensor_strain", "sensor_force")
#: what the controller commanded and what the saturated drives applied
INPUT_KEYS = ("u_command", "u_applied")


@dataclass
class SimulationResult:
    """Recorded time series of one run.

    Attributes
    ----------
    data : dict of str to ndarray
        ``t`` (n,) in s and per-sample arrays (n, ...): sensors (``sensor_*``), inputs
        (``u_command``, ``u_applied`` in N) and ground truth (``s``, ``s_dot``, ``E``, ``E_dot``,
        ``tip``, ``tip_angle``, ``contact_force``, ``normal_force``, ``tool_compression``,
        ``in_contact``, ``q_long``, ``q_short``, ``strain``, ``loop_residual``), SI units.
        Controllers and studies may add their own keys (e.g. ``x_desired``).
    meta : dict
        ``status`` ("ok" or the failure reason), ``error``, ``wall_s``, ``sim_s``, step sizes, ...
    """

    data: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Sample times in s."""
        return self.data["t"]

    @property
    def ok(self) -> bool:
        return self.meta.get("status", "ok") == "ok"

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]

    def to_dataframe(self) -> pd.DataFrame:
        """One row per sample; vector quantities become columns ``name_0``, ``name_1``, ..."""
        cols: dict[str, np.ndarray] = {}
        for key, val in self.data.items():
            val = np.asarray(val)
            if val.ndim == 1:
                cols[key] = val
            else:
                flat = val.reshape(val.shape[0], -1)
                for j in range(flat.shape[1]):
                    cols[f"{key}_{j}"] = flat[:, j]
        import pandas as pd  # only here: study workers never need it

        return pd.DataFrame(cols)

    def save(self, directory: str | Path, csv: bool = True) -> Path:
        """Write ``timeseries.npz`` (and ``timeseries.csv``) and ``meta.json`` into ``directory``."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(d / "timeseries.npz", **{k: np.asarray(v) for k, v in self.data.items()})
        if csv:
            self.to_dataframe().to_csv(d / "timeseries.csv", index=False)
        (d / "meta.json").write_text(json.dumps(jsonable(self.meta), indent=2))
        return d

    @classmethod
    def load(cls, directory: str | Path) -> SimulationResult:
        """Read what :meth:`save` wrote."""
        d = Path(directory)
        with np.load(d / "timeseries.npz") as z:
            data = {k: z[k] for k in z.files}
        meta_file = d / "meta.json"
        meta = json.loads(meta_file.read_text()) if meta_file.exists() else {}
        return cls(data=data, meta=meta)


class SimulationError(LambdaExuError, RuntimeError):
    """A simulation failed; ``result`` keeps the time series computed up to ``time``.

    Attributes
    ----------
    reason : str
        What failed: ``"diverged"`` (Newton), ``"constraint violated"``, ``"not finite"``,
        ``"controller error"``, ``"limit hit"``.
    time : float
        Simulation time in s at which it failed.
    result : SimulationResult or None
        What was computed before the failure.
    """

    def __init__(self, reason: str, time: float, detail: str = "", result: SimulationResult | None = None):
        self.reason = reason
        self.time = time
        self.detail = detail
        self.result = result
        msg = f"simulation failed ({reason}) at t = {time:.6g} s"
        if detail:
            msg += f": {detail}"
        super().__init__(msg)


def jsonable(obj: Any) -> Any:
    """Plain JSON-able python objects from nested dicts/lists with numpy values; non-finite floats become None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
