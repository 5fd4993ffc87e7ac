"""Report helpers shared by the studies' report steps: results, time series, figures and tables.

A study's report step (``StudyConfig.report``) works from what the runner saved in the study's
output directory, never from a second simulation: ``results.csv`` (one row per run, read with
:func:`studies.runner.read_results`) and ``runs/<run_id>.npz`` (the time series a scenario
returned). So a figure or a table can be remade at any time from the files, and the numbers in
it are the numbers in the CSV.

Functions
---------
:func:`study_results`
    The rows of one study (its configurations only, the latest row of each).
:func:`metric_columns`, :func:`row_metrics`
    Which columns are metrics, and a row's metrics as ``{name: value}``.
:func:`load_series`, :func:`outcome_from_row`
    A run's time series, and a :class:`studies.line.ScenarioOutcome`-like record built from them,
    the input of the scenarios' plot functions.
:func:`save_figure`, :func:`save_panel`, :func:`write_table`, :func:`markdown_table`
    PNG + PDF files of a figure or of one of its axes; CSV + Markdown files of a table.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from studies.config import StudyConfig
from studies.runner import RESULTS_FILE, read_results

__all__ = [
    "study_results",
    "metric_columns",
    "row_metrics",
    "load_series",
    "outcome_from_row",
    "outcomes_for",
    "save_figure",
    "save_panel",
    "markdown_table",
    "write_table",
    "format_value",
    "varied_columns",
]

_FRONT = ("run_id", "index", "status", "scenario", "controller", "seed", "replicate")
_BACK = ("error", "failed_at_s", "wall_time_s", "series_file", "study", "config_hash", "config")
_PARAM_PREFIXES = ("scenario.", "controller.", "robot.", "plant.", "version.")


def study_results(out_dir: str | Path, study: StudyConfig | None = None) -> pd.DataFrame:
    """The rows of a study directory's ``results.csv``, one per configuration.

    Parameters
    ----------
    out_dir : str or Path
        The study's output directory.
    study : StudyConfig, optional
        If given, only the rows of its runs (by configuration hash), in its expansion order.

    Returns
    -------
    pandas.DataFrame
        An empty frame if there is no results file yet.
    """
    path = Path(out_dir) / RESULTS_FILE
    if not path.is_file():
        return pd.DataFrame(columns=list(_FRONT) + list(_BACK))
    table = read_results(path).drop_duplicates("config_hash", keep="last")
    if study is not None:
        order: dict[str, int] = {}
        for spec in study.expand():
            order.setdefault(spec.config_hash, spec.index)
        table = table[table["config_hash"].isin(order)]
        table = table.assign(index=table["config_hash"].map(order)).sort_values("index", kind="stable")
    return table.reset_index(drop=True)


def metric_columns(table: pd.DataFrame) -> list[str]:
    """The metric columns of a results table (neither identity, parameters nor bookkeeping)."""
    return [c for c in table.columns
            if c not in _FRONT and c not in _BACK and not c.startswith(_PARAM_PREFIXES)]


def varied_columns(table: pd.DataFrame, study: StudyConfig) -> list[str]:
    """The parameter columns the study varies (grid and zip paths), as present in ``table``."""
    paths = [p for p, _ in study.grid] + [p for group in study.zips for p, _ in group]
    return [p for p in paths if p in table.columns]


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return math.nan
    return value


def row_metrics(row: Mapping[str, Any] | pd.Series, columns: Iterable[str] | None = None) -> dict[str, Any]:
    """A row's metrics as ``{name: value}``; a clashing name stored as ``metric.<name>`` loses the prefix."""
    names = list(columns) if columns is not None else [c for c in row.keys()
                                                        if c not in _FRONT and c not in _BACK
                                                        and not str(c).startswith(_PARAM_PREFIXES)]
    out = {}
    for name in names:
        key = name[len("metric."):] if name.startswith("metric.") else name
        out[key] = _plain(row[name])
    return out


def load_series(out_dir: str | Path, row: Mapping[str, Any] | pd.Series) -> dict[str, np.ndarray]:
    """The time series of one run (``runs/<run_id>.npz``) as ``{name: array}``.

    Raises
    ------
    FileNotFoundError
        If the run saved no time series (a failed run, or a run function without arrays).
    """
    name = row.get("series_file", "") if hasattr(row, "get") else ""
    if not isinstance(name, str) or not name:
        raise FileNotFoundError(f"run {row['run_id']} has no time series (status {row['status']})")
    with np.load(Path(out_dir) / name) as z:
        return {k: z[k] for k in z.files}


def outcome_from_row(out_dir: str | Path, row: Mapping[str, Any] | pd.Series):
    """A :class:`studies.line.ScenarioOutcome` rebuilt from a run's CSV row and its ``.npz`` file.

    ``metrics`` are the row's metric columns, ``result`` a
    :class:`lambda_exu.result.SimulationResult` with the saved arrays as its data, ``info`` the
    row's metrics, the run's scenario options (from its configuration) and its identity
    (``run_id``, ``seed``, ``wall_time_s``); a scenario option ``speed`` is also given as ``v_d``
    (the contact scenarios' desired sliding speed, as their outcomes carry it). This is what the
    scenarios' plot functions (:func:`studies.line.plot_lines`, :func:`studies.contact.plot_known`,
    ...) take, so the ``run`` command and the studies draw the same figures from the same record.
    """
    from lambda_exu.result import SimulationResult
    from studies.line import ScenarioOutcome

    data = load_series(out_dir, row)
    result = SimulationResult(data=data, meta={"status": row["status"], "run_id": row["run_id"]})
    metrics = row_metrics(row)
    options: dict[str, Any] = {}
    config_text = row.get("config", "")
    if isinstance(config_text, str) and config_text:
        options = dict(json.loads(config_text).get("scenario_options", {}))
    if "speed" in options:
        options.setdefault("v_d", options["speed"])
    info = {**metrics, **options, "run_id": row["run_id"], "seed": _plain(row["seed"]),
            "wall_time_s": _plain(row.get("wall_time_s"))}
    return ScenarioOutcome(str(row["scenario"]), str(row["controller"]), metrics, result, info)


def outcomes_for(out_dir: str | Path, table: pd.DataFrame, scenario: str,
                 controllers: Sequence[str] = ("rigid", "flexible")) -> list:
    """Outcomes (see :func:`outcome_from_row`) of the ok runs of ``scenario``, one per controller, in order.

    Where several ok runs match a controller (a study with variations), the first is taken.
    """
    out = []
    for controller in controllers:
        rows = table[(table["scenario"] == scenario) & (table["controller"] == controller)
                     & (table["status"] == "ok")]
        if len(rows):
            out.append(outcome_from_row(out_dir, rows.iloc[0]))
    return out


def save_figure(fig, stem: str | Path, dpi: int = 150, close: bool = True) -> list[Path]:
    """Save a matplotlib figure as ``stem.png`` and ``stem.pdf`` (and close it); returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=dpi)
    fig.savefig(paths[1])
    if close:
        plt.close(fig)
    return paths


def save_panel(fig, ax, stem: str | Path, dpi: int = 150, pad: float = 0.08) -> list[Path]:
    """Save one axes of a figure, with its title, labels and legend, as ``stem.png`` and ``stem.pdf``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
        An axes of ``fig``.
    stem : str or Path
        File name without suffix.
    pad : float
        Margin around the axes' tight bounding box in inches.
    """
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.canvas.draw()
    bbox = ax.get_tightbbox(fig.canvas.get_renderer()).transformed(fig.dpi_scale_trans.inverted())
    bbox = bbox.padded(pad)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], dpi=dpi, bbox_inches=bbox)
    fig.savefig(paths[1], bbox_inches=bbox)
    return paths


def format_value(value: Any, digits: int = 4) -> str:
    """A table cell: floats with ``digits`` significant digits, NaN/None as ``—``."""
    if value is None:
        return "—"
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            return "—"
        return f"{value:.{digits}g}"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    return str(value)


def markdown_table(table: pd.DataFrame, digits: int = 4) -> str:
    """A GitHub-flavoured Markdown table of ``table`` (no index); ``|`` in cells is escaped."""
    cols = [str(c) for c in table.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join(["---"] * len(cols)) + "|"]
    for _, row in table.iterrows():
        cells = [format_value(row[c], digits).replace("|", "\\|").replace("\n", " ") for c in table.columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table(table: pd.DataFrame, stem: str | Path, title: str = "", note: str = "") -> list[Path]:
    """Write ``stem.csv`` (full precision) and ``stem.md`` (rounded, with a title and a note)."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = stem.with_suffix(".csv"), stem.with_suffix(".md")
    table.to_csv(csv_path, index=False)
    parts = [f"# {title}\n" if title else "", markdown_table(table), f"\n{note}\n" if note else ""]
    md_path.write_text("\n".join(p for p in parts if p), encoding="utf-8")
    return [csv_path, md_path]
