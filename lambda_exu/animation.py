"""Animations of recorded runs: the robot's motion from a saved time series, links drawn deformed.

A run saved by :meth:`~lambda_exu.result.SimulationResult.save` holds every ODE2 coordinate at every
sample (``"coordinates"``, displacements from the plant's reference configuration). To draw it, the
plant's layout (where each link's frame node and modal coordinates sit, the reference configuration) is
rebuilt from the robot parameters: from ``meta["robot"]`` if the run stored them (see
:func:`attach_robot`), else from the ``robot`` argument (``--robot FILE.toml``), else the default robot.
The start configuration is ``meta["s0"]`` or, failing that, recovered from the first sample
(``s - coordinates[:, i_slider_x]``). A layout that does not reproduce the recorded frame angles
``"alpha"`` is refused (wrong robot file).

Per frame: the rail and carriages, both links deformed (:func:`lambda_exu.drawing.link_shape`), joints,
the end-effector and the tool, the path of E so far, the desired path ``"x_desired"`` or ``"E_desired"``
(n, 2) and the desired contact point ``"x_contact_desired"`` (n, 2) if the data has them, the wall
(``meta["wall"]`` or the ``wall`` argument) and, while in contact, the contact force on the tool tip as
an arrow; a time stamp. At most ``max_frames`` frames (the samples are subsampled
evenly, first and last kept), written with a matplotlib movie writer (GIF: Pillow, each frame blitted and
quantized at once; MP4: ``FFMpegWriter`` where ffmpeg is installed).

On a machine with a display, :func:`replay_in_exudyn` shows the same run in Exudyn's own renderer
(``exudyn.interactive.SolutionViewer`` on the rebuilt plant, rows from :func:`exudyn_solution`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch

from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters, Wall, default_robot, robot_from_dict, robot_to_dict
from lambda_exu.drawing import (
    COLORS,
    PlantLayout,
    RobotArtist,
    Snapshot,
    _scale,
    draw_wall,
    new_figure,
    robot_extent,
    save_figure,
    snapshot_from_state,
)
from lambda_exu.result import SimulationResult

__all__ = ["attach_robot", "robot_for_result", "wall_for_result", "plant_for_result", "layout_for_result",
           "exudyn_solution", "replay_in_exudyn", "frame_indices",
           "result_snapshots", "RunAnimation", "animate_result", "render_frame", "writer_available", "load_result",
           "quantizing_gif_writer", "auto_figsize"]


def attach_robot(result: SimulationResult, robot: RobotParameters, s0: Sequence[float] | None = None,
                 wall: Wall | None = None) -> SimulationResult:
    """Store what a replay needs in ``result.meta``: ``"robot"`` (nested dict), ``"s0"`` (m), ``"wall"``.

    Call before :meth:`~lambda_exu.result.SimulationResult.save`; returns the same result.
    """
    result.meta["robot"] = robot_to_dict(robot)
    if s0 is not None:
        result.meta["s0"] = [float(v) for v in s0]
    if wall is not None:
        result.meta["wall"] = robot_to_dict(wall)
    return result


def robot_for_result(result: SimulationResult, robot: RobotParameters | None = None) -> RobotParameters:
    """The robot of a run: ``robot`` if given, else ``meta["robot"]``, else the default robot."""
    if robot is not None:
        return robot
    stored = result.meta.get("robot")
    if isinstance(stored, Mapping):
        return robot_from_dict(stored)
    return default_robot()


def wall_for_result(result: SimulationResult, wall: Wall | None = None) -> Wall | None:
    """The wall of a run: ``wall`` if given, else ``meta["wall"]`` (a dict of :class:`Wall` fields), else None."""
    if wall is not None:
        return wall
    stored = result.meta.get("wall")
    if isinstance(stored, Mapping):
        return Wall(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in stored.items()})
    return None


def plant_for_result(result: SimulationResult, robot: RobotParameters | None = None, tol: float = 1e-9) -> Any:
    """A :class:`~lambda_exu.plant.LambdaPlant` whose ODE2 layout and reference reproduce a recorded run.

    Parameters
    ----------
    result : SimulationResult
        A run with ``"coordinates"`` (n, n_ode2) and ``"s"`` (n, 2); ``"alpha"`` (n, 2) is checked if present.
    robot : RobotParameters, optional
        Overrides ``meta["robot"]``.
    tol : float
        Largest admissible difference in rad between the recorded and the replayed frame angles.

    Returns
    -------
    LambdaPlant
        Built at the run's start ``meta["s0"]`` (or the one recovered from the first sample), without wall.

    Raises
    ------
    ParameterError
        The run is on the nonlinear plant (its coordinates are beam nodes, not the FFRF plant's layout), the data
        has no coordinates, or they do not fit the robot's plant (other mode counts or robot).
    """
    from lambda_exu.plant import LambdaPlant

    config = result.meta.get("config")
    plant_options = config.get("plant") if isinstance(config, Mapping) else None
    formulation = result.meta.get("formulation") or (
        plant_options.get("formulation") if isinstance(plant_options, Mapping) else None)
    if formulation not in (None, "ffrf"):
        raise ParameterError("plant.formulation", formulation,
                             "'ffrf' for a replay: the drawing rebuilds the FFRF plant from the recorded modal "
                             "coordinates; a run on the nonlinear plant records beam-node coordinates (its E, tip and "
                             "gauges are in the time series; rerun with --plant ffrf to animate)")
    data = result.data
    for key in ("coordinates", "s"):
        if key not in data or np.asarray(data[key]).shape[0] == 0:
            raise ParameterError("result", key, "a run with recorded 'coordinates' and 's' (lambda_exu plant >= "
                                 "the version that records every ODE2 coordinate)")
    robot = robot_for_result(result, robot)
    Q = np.asarray(data["coordinates"], dtype=float)
    s_rec = np.asarray(data["s"], dtype=float)
    s0 = result.meta.get("s0")
    plant = LambdaPlant(robot, s0=tuple(s0) if s0 is not None else None)
    layout = PlantLayout.from_plant(plant)
    if Q.shape[1] != layout.n_ode2:
        raise ParameterError("--robot", Q.shape[1],
                             f"a robot whose plant has {Q.shape[1]} ODE2 coordinates like the run (this robot's has "
                             f"{layout.n_ode2}: other reduction.long_modes / short_modes?)")
    if s0 is None:
        s_start = s_rec[0] - Q[0, list(layout.i_slider_x)]
        if np.max(np.abs(s_start - np.asarray(plant.s0))) > 1e-12:
            plant = LambdaPlant(robot, s0=(float(s_start[0]), float(s_start[1])))
            layout = PlantLayout.from_plant(plant)
    if "alpha" in data and np.asarray(data["alpha"]).shape[0]:
        st = layout.state(Q[0])
        err = max(abs(st.long.frame_angle - float(data["alpha"][0, 0])),
                  abs(st.short.frame_angle - float(data["alpha"][0, 1])))
        if not err <= tol:
            raise ParameterError("--robot", "robot parameters",
                                 f"the robot of the run (its frame angles differ by {err:.3g} rad from the "
                                 f"recording; give the run's --robot file)")
    return plant


def layout_for_result(result: SimulationResult, robot: RobotParameters | None = None,
                      tol: float = 1e-9) -> PlantLayout:
    """The :class:`~lambda_exu.drawing.PlantLayout` of :func:`plant_for_result` (builds the plant once, ~0.2 s)."""
    return PlantLayout.from_plant(plant_for_result(result, robot, tol))


def exudyn_solution(result: SimulationResult) -> dict[str, Any]:
    """The recorded run as an Exudyn solution dictionary (the format of ``exudyn.utilities.LoadSolutionFile``).

    Rows ``[t, ODE2 coordinates, ODE2 velocities]``; for ``exudyn.interactive.SolutionViewer`` or
    ``exudyn.utilities.SetSolutionState`` on the plant of :func:`plant_for_result`.
    """
    data = result.data
    Q = np.asarray(data["coordinates"], dtype=float)
    V = np.asarray(data["velocities"], dtype=float) if "velocities" in data else np.zeros((Q.shape[0], 0))
    n = Q.shape[1]
    rows = np.column_stack([np.asarray(data["t"], dtype=float), Q, V])
    return {"data": rows, "columnsExported": [n, V.shape[1], 0, 0, 0, 0, 0], "nColumns": n + V.shape[1],
            "nRows": rows.shape[0]}


def replay_in_exudyn(result: SimulationResult | str | Path, robot: RobotParameters | None = None,
                     row_increment: int = 1, timeout: float = 0.04) -> None:  # pragma: no cover (needs a display)
    """Replay a saved run in Exudyn's own renderer (OpenGL window and an interactive dialog; needs a display).

    Rebuilds the run's plant (:func:`plant_for_result`), loads the recorded coordinates
    (:func:`exudyn_solution`) and opens ``exudyn.interactive.SolutionViewer``.
    """
    from exudyn.interactive import SolutionViewer

    if not isinstance(result, SimulationResult):
        result = load_result(result)
    plant = plant_for_result(result, robot)
    SC = plant.SC
    SC.visualizationSettings.general.autoFitScene = False
    SC.renderer.Start()
    try:
        SolutionViewer(plant.mbs, exudyn_solution(result), rowIncrement=int(row_increment), timeout=float(timeout))
    finally:
        SC.renderer.Stop()


def frame_indices(n_samples: int, max_frames: int = 150) -> np.ndarray:
    """Evenly subsampled sample indices, first and last included, at most ``max_frames`` of them."""
    if not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
        raise ParameterError("max_frames", max_frames, "an integer >= 1")
    if n_samples < 1:
        raise ParameterError("result", n_samples, "a run with at least one sample")
    k = min(int(n_samples), int(max_frames))
    if k == 1:
        return np.array([n_samples - 1])
    return np.unique(np.round(np.linspace(0, n_samples - 1, k)).astype(int))


def result_snapshots(result: SimulationResult, layout: PlantLayout, indices: Sequence[int],
                     points_per_element: int = 6, amplify: float = 1.0) -> list[Snapshot]:
    """Drawn geometry of the run at the given sample indices (links deformed from the coordinates).

    The tool is drawn with its recorded length ``|tip - E|`` (compressed in contact) along the drawn tip
    direction.
    """
    data = result.data
    Q = np.asarray(data["coordinates"], dtype=float)
    tips = np.asarray(data["tip"], dtype=float) if "tip" in data else None
    E_rec = np.asarray(data["E"], dtype=float) if "E" in data else None
    out = []
    for k in indices:
        snap = snapshot_from_state(layout, layout.state(Q[k]), points_per_element, amplify)
        if tips is not None and E_rec is not None and np.all(np.isfinite(tips[k])) and np.all(np.isfinite(E_rec[k])):
            length = float(np.hypot(*(tips[k] - E_rec[k])))
            d = np.array([math.cos(snap.tip_angle), math.sin(snap.tip_angle)])
            snap = snapshot_from_state(layout, layout.state(Q[k]), points_per_element, amplify,
                                       tool_tip=snap.E + length * d)
        out.append(snap)
    return out


#: data keys of the desired end-effector path (n, 2), first found is drawn: position scenarios, contact scenarios
DESIRED_KEYS = ("x_desired", "E_desired")

_MARGINS = {"left": 0.09, "right": 0.98, "bottom": 0.1, "top": 0.93}


def auto_figsize(extent: tuple[float, float, float, float], dpi: int, width: float = 8.0) -> tuple[float, float]:
    """Figure size in inches, ``width`` wide, whose equal-aspect axes fill the margins for ``extent`` (m).

    The height is rounded to whole pixels at ``dpi`` and kept in [3, 10] inches.
    """
    x0, x1, y0, y1 = extent
    ax_w = width * (_MARGINS["right"] - _MARGINS["left"])
    ax_h = ax_w * (y1 - y0) / max(x1 - x0, 1e-12)
    height = float(np.clip(ax_h / (_MARGINS["top"] - _MARGINS["bottom"]), 3.0, 10.0))
    return width, round(height * dpi) / dpi


class RunAnimation:
    """A figure showing a recorded run and a method that moves it to a frame.

    Parameters
    ----------
    result : SimulationResult
        The run.
    robot : RobotParameters, optional
        Its robot (else ``meta["robot"]``, else the default).
    wall : Wall, optional
        Its wall (else ``meta["wall"]``, else none).
    max_frames : int
        Largest number of frames.
    figsize : (float, float), optional
        Size in inches; default :func:`auto_figsize` (8 inches wide, the height from the drawn extent).
    dpi : int
        Dots per inch; a frame has ``round(figsize * dpi)`` pixels.
    amplify : float
        Factor on the drawn elastic deformation (1: true scale).
    force_scale : float, optional
        Arrow length per newton in m/N; default: the largest recorded contact force is drawn 0.1 m long.
    points_per_element : int
        Samples per element of the link curves.
    title : str, optional
        Figure title; default from ``meta`` (scenario, controller, status).
    """

    def __init__(self, result: SimulationResult, robot: RobotParameters | None = None, wall: Wall | None = None,
                 max_frames: int = 150, figsize: tuple[float, float] | None = None, dpi: int = 80,
                 amplify: float = 1.0, force_scale: float | None = None, points_per_element: int = 6,
                 title: str | None = None):
        if not (isinstance(amplify, (int, float)) and math.isfinite(amplify) and amplify >= 0):
            raise ParameterError("amplify", amplify, "a finite number >= 0")
        self.result = result
        self.layout = layout_for_result(result, robot)
        self.robot = self.layout.robot
        self.wall = wall_for_result(result, wall)
        data = result.data
        self.t = np.asarray(data["t"], dtype=float)
        self.indices = frame_indices(self.t.size, max_frames)
        self.snaps = result_snapshots(result, self.layout, self.indices, points_per_element, amplify)
        self.amplify = float(amplify)
        # the path of E: the recorded truth (with amplify != 1 the drawn E leaves it), else the drawn E
        E_rec = np.asarray(data["E"], dtype=float)[self.indices] if "E" in data else None
        self.E_path = E_rec if E_rec is not None else np.vstack([s.E for s in self.snaps])
        key = next((k for k in DESIRED_KEYS if k in data and np.asarray(data[k]).ndim == 2), None)
        self.x_desired = np.asarray(data[key], dtype=float) if key is not None else None
        self.contact_desired = (np.asarray(data["x_contact_desired"], dtype=float)
                                if "x_contact_desired" in data and np.asarray(data["x_contact_desired"]).ndim == 2
                                else None)
        F = np.asarray(data["contact_force"], dtype=float) if "contact_force" in data else None
        self.force = F
        self.in_contact = (np.asarray(data["in_contact"], dtype=bool) if "in_contact" in data
                           else (np.zeros(self.t.size, dtype=bool)))
        fmax = float(np.nanmax(np.hypot(*F.T))) if F is not None and F.size and np.any(np.isfinite(F)) else 0.0
        self.force_scale = (0.1 / fmax if fmax > 0 else 0.0) if force_scale is None else float(force_scale)
        u = _scale(self.robot)
        extra = [self.E_path] + [a for a in (self.x_desired, self.contact_desired) if a is not None]
        x0, x1, y0, y1 = robot_extent(self.robot, self.snaps, extra)
        if self.force_scale > 0 and F is not None:
            tips = np.vstack([s.tool_tip for s in self.snaps])
            ends = tips + self.force_scale * F[self.indices]
            ends = ends[np.all(np.isfinite(ends), axis=1)]
            if ends.size:
                x0, x1 = min(x0, ends[:, 0].min() - u), max(x1, ends[:, 0].max() + u)
                y0, y1 = min(y0, ends[:, 1].min() - u), max(y1, ends[:, 1].max() + u)
        y1 += 5 * u  # room for the time stamp and the legend
        if figsize is None:
            figsize = auto_figsize((x0, x1, y0, y1), dpi)
        self.figsize = (float(figsize[0]), float(figsize[1]))
        self.fig, self.ax = new_figure(self.figsize, dpi)
        ax = self.ax
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        if self.wall is not None:
            avoid = np.vstack([np.vstack([sn.long_curve, sn.short_curve, sn.tool_tip]) for sn in self.snaps[::10]])
            draw_wall(ax, self.wall, (x0, x1, y0, y1), u, avoid=avoid)
        if self.contact_desired is not None:
            ax.plot(*self.contact_desired.T, ls=":", lw=1.2, color=COLORS["tool"], label="desired contact point",
                    zorder=2)
        if self.x_desired is not None:
            ax.plot(*self.x_desired.T, ls="--", lw=1.0, color=COLORS["desired"], label="desired path of E", zorder=2)
            (self.desired_dot,) = ax.plot([], [], "x", color=COLORS["desired"], ms=7, mew=1.6, zorder=8)
        else:
            self.desired_dot = None
        (self.trace,) = ax.plot([], [], lw=0.9, color=COLORS["trace"], alpha=0.7, label="path of E", zorder=2)
        self.robot_artist = RobotArtist(ax, self.robot, self.snaps[0])
        self.arrow = FancyArrowPatch((0, 0), (0, 0), arrowstyle="-|>", mutation_scale=14, lw=1.8,
                                     color=COLORS["force"], zorder=9, visible=False)
        ax.add_patch(self.arrow)
        self.force_text = ax.text(0.01, 0.90, "", transform=ax.transAxes, ha="left", va="top", fontsize=9,
                                  color=COLORS["force"])
        self.time_text = ax.text(0.01, 0.99, "", transform=ax.transAxes, ha="left", va="top", fontsize=10,
                                 family="monospace")
        ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
        ax.set_xlabel("x / m")
        ax.set_ylabel("y / m")
        ax.grid(True, lw=0.3, alpha=0.5)
        meta = result.meta
        if title is None:
            parts = [str(meta[k]) for k in ("scenario", "controller") if meta.get(k)] or \
                [str(meta[k]) for k in ("name",) if meta.get(k)]
            parts.append(f"status {meta.get('status', 'ok')}")
            if self.amplify != 1.0:
                parts.append(f"deformation × {self.amplify:g}")
            title = "λ-robot run: " + ", ".join(parts)
        ax.set_title(title, fontsize=9)
        self.fig.subplots_adjust(**_MARGINS)
        self._dynamic = sorted(self.draw_frame(0), key=lambda a: a.get_zorder())
        self._background = None

    def start_blitting(self) -> None:
        """Draw the static part once and blit only the moving artists in :meth:`blit_frame` (~5x faster)."""
        for a in self._dynamic:
            a.set_animated(True)
        self.fig.canvas.draw()
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def stop_blitting(self) -> None:
        """Back to full redraws (for ``savefig``)."""
        for a in self._dynamic:
            a.set_animated(False)
        self._background = None

    def blit_frame(self, j: int) -> np.ndarray:
        """Frame ``j`` as an RGBA array (height, width, 4), blitted over the static background."""
        if self._background is None:
            self.start_blitting()
        self.draw_frame(j)
        canvas = self.fig.canvas
        canvas.restore_region(self._background)
        for a in self._dynamic:
            self.ax.draw_artist(a)
        return np.asarray(canvas.buffer_rgba())

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.indices.size)

    def draw_frame(self, j: int) -> list[Any]:
        """Move the figure to frame ``j`` (0 ≤ j < n_frames); returns the changed artists."""
        k = int(self.indices[j])
        snap = self.snaps[j]
        changed = self.robot_artist.update(snap)
        self.trace.set_data(self.E_path[: j + 1, 0], self.E_path[: j + 1, 1])
        self.time_text.set_text(f"t = {self.t[k]:7.3f} s")
        changed += [self.trace, self.time_text]
        if self.desired_dot is not None and k < self.x_desired.shape[0] and np.all(np.isfinite(self.x_desired[k])):
            self.desired_dot.set_data([self.x_desired[k, 0]], [self.x_desired[k, 1]])
            changed.append(self.desired_dot)
        F = self.force[k] if self.force is not None else None
        show = bool(self.in_contact[k]) and F is not None and np.all(np.isfinite(F)) and self.force_scale > 0
        if show:
            p0 = snap.tool_tip
            self.arrow_segment = (p0.copy(), p0 + self.force_scale * F)
            self.arrow.set_positions(*(tuple(v) for v in self.arrow_segment))
            self.force_text.set_text(f"contact force |F| = {float(np.hypot(*F)):.3f} N")
        else:
            self.arrow_segment = None
            self.force_text.set_text("")
        self.arrow.set_visible(show)
        changed += [self.arrow, self.force_text]
        return changed

    @property
    def figure(self) -> Figure:
        """The matplotlib figure."""
        return self.fig


def quantizing_gif_writer(fps: float, colors: int = 128, blitted: bool = False) -> Any:
    """A matplotlib movie writer for GIF that turns every grabbed frame into a palette image at once.

    matplotlib's ``PillowWriter`` keeps RGB frames and lets Pillow quantize them all when the GIF is
    written, which grows to a minute for 150 frames; quantizing each frame when it is grabbed (fast
    octree, no dithering) keeps the cost linear and small. It is an ``AbstractMovieWriter`` like
    ``PillowWriter`` (Pillow is a matplotlib dependency) and works with ``FuncAnimation.save``.

    Parameters
    ----------
    fps : float
        Frames per second.
    colors : int
        Palette size per frame (<= 256).
    blitted : bool
        The caller has already drawn each frame into the canvas (:meth:`RunAnimation.blit_frame`): grab the
        canvas buffer as it is. Otherwise the figure is drawn with ``savefig`` per frame.
    """
    from io import BytesIO

    import matplotlib.animation as manim
    from PIL import Image

    class QuantizingGifWriter(manim.AbstractMovieWriter):
        def setup(self, fig: Figure, outfile: str, dpi: float | None = None) -> None:
            super().setup(fig, outfile, dpi=dpi)
            self.frames: list[Any] = []

        def grab_frame(self, **savefig_kwargs: Any) -> None:
            if blitted and not savefig_kwargs and self.dpi == self.fig.dpi:
                im = Image.fromarray(np.asarray(self.fig.canvas.buffer_rgba())).convert("RGB")
            else:
                buf = BytesIO()
                self.fig.savefig(buf, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
                im = Image.frombuffer("RGBA", self.frame_size, buf.getbuffer(), "raw", "RGBA", 0, 1).convert("RGB")
            self.frames.append(im.quantize(colors=colors, method=Image.Quantize.FASTOCTREE,
                                           dither=Image.Dither.NONE))

        def finish(self) -> None:
            self.frames[0].save(self.outfile, save_all=True, append_images=self.frames[1:],
                                duration=int(round(1000 / self.fps)), loop=0, optimize=False)

    return QuantizingGifWriter(fps=fps)


def writer_available(name: str) -> bool:
    """Whether a matplotlib animation writer (``"pillow"``, ``"ffmpeg"``) can run here."""
    import matplotlib.animation as manim

    return bool(manim.writers.is_available(name))


def animate_result(result: SimulationResult | str | Path, out: str | Path, robot: RobotParameters | None = None,
                   wall: Wall | None = None, max_frames: int = 150, fps: float | None = None,
                   figsize: tuple[float, float] | None = None, dpi: int = 80, amplify: float = 1.0,
                   force_scale: float | None = None, title: str | None = None) -> dict[str, Any]:
    """Write the animation of a run to ``out`` (``.gif`` with Pillow, ``.mp4`` with ffmpeg).

    Parameters
    ----------
    result : SimulationResult or path
        The run, or the directory it was saved to.
    out : str or Path
        Output file; the suffix picks the writer.
    robot, wall, max_frames, figsize, dpi, amplify, force_scale, title
        See :class:`RunAnimation`.
    fps : float, optional
        Frames per second; default real time (frames / recorded duration), clipped to [2, 30].

    Returns
    -------
    dict
        ``out``, ``frames``, ``fps``, ``width``, ``height`` (pixels), ``t_start``, ``t_end`` (s), ``writer``.

    Raises
    ------
    ParameterError
        An unknown suffix, or ``.mp4`` without ffmpeg.
    """
    import matplotlib.animation as manim

    if not isinstance(result, SimulationResult):
        result = load_result(result)
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        writer_name = "pillow"
    elif suffix == ".mp4":
        writer_name = "ffmpeg"
        if not writer_available("ffmpeg"):
            raise ParameterError("--out", str(out), "a .gif file here (ffmpeg is not installed, so no .mp4)")
    else:
        raise ParameterError("--out", str(out), "a file ending in .gif (or .mp4 where ffmpeg is installed)")
    anim = RunAnimation(result, robot=robot, wall=wall, max_frames=max_frames, figsize=figsize, dpi=dpi,
                        amplify=amplify, force_scale=force_scale, title=title)
    t = anim.t[anim.indices]
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    if fps is None:
        fps = float(np.clip(anim.n_frames / span, 2.0, 30.0)) if span > 0 else 10.0
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ParameterError("fps", fps, "a finite number > 0")
    out.parent.mkdir(parents=True, exist_ok=True)
    if writer_name == "pillow":
        # blit the moving artists over a static background, grab the canvas as it is
        writer = quantizing_gif_writer(fps, blitted=True)
        anim.start_blitting()
        with writer.saving(anim.fig, str(out), dpi=anim.fig.dpi):
            for j in range(anim.n_frames):
                anim.blit_frame(j)
                writer.grab_frame()
        anim.stop_blitting()
    else:
        fa = manim.FuncAnimation(anim.fig, anim.draw_frame, frames=anim.n_frames, blit=False, repeat=False,
                                 cache_frame_data=False)
        fa.save(str(out), writer=manim.FFMpegWriter(fps=fps), dpi=anim.fig.dpi)
    w, h = (int(round(v * anim.fig.dpi)) for v in anim.figsize)
    return {"out": str(out), "frames": anim.n_frames, "fps": float(fps), "width": w, "height": h,
            "t_start": float(t[0]), "t_end": float(t[-1]), "writer": writer_name}


def render_frame(result: SimulationResult | str | Path, out: str | Path, frame: int = -1,
                 robot: RobotParameters | None = None, wall: Wall | None = None,
                 figsize: tuple[float, float] | None = None, dpi: int = 80, amplify: float = 1.0,
                 max_frames: int = 150, force_scale: float | None = None, title: str | None = None) -> Path:
    """Write one frame of a run's animation as a still image (PNG, PDF or SVG by the suffix).

    ``frame`` indexes the animation's frames (negative from the end, default the last); the other
    parameters are those of :class:`RunAnimation`. Returns the written path.
    """
    if not isinstance(result, SimulationResult):
        result = load_result(result)
    anim = RunAnimation(result, robot=robot, wall=wall, max_frames=max_frames, figsize=figsize, dpi=dpi,
                        amplify=amplify, force_scale=force_scale, title=title)
    j = int(frame) % anim.n_frames
    anim.draw_frame(j)
    return save_figure(anim.fig, out)


def load_result(directory: str | Path) -> SimulationResult:
    """:meth:`SimulationResult.load` with a clear error for a directory that holds no run."""
    d = Path(directory)
    if not (d / "timeseries.npz").is_file():
        raise ParameterError("RESULT_DIR", str(d), "a directory with timeseries.npz (from SimulationResult.save)")
    result = SimulationResult.load(d)
    result.meta.setdefault("name", d.resolve().name)  # for the default title
    return result
