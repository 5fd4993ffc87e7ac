"""Pictures of the λ-robot: the configuration to scale, link mode shapes, plant modes.

Everything draws with matplotlib's object API on an Agg canvas (no ``pyplot``, no display), so it runs
headless and in CI. Figures have a fixed size in inches and a fixed dpi and are saved without
``bbox_inches="tight"``, so a PNG has exactly ``figsize * dpi`` pixels.

Deformed links
--------------
A link's centre line is drawn from its reduced body: beam DOFs ``u = Psi q`` (``(ux, uy, rz)`` per
node), interpolated along each element with the FE's own shape functions (linear axial, cubic
Hermite or Timoshenko bending, :func:`fem_data.beam.element_shape_functions`), placed by the floating
frame: ``r = p_frame + R(phi) (x + u_x(x), u_y(x))``. At the mesh nodes this is exactly the point
the plant's FFRF body moves (the node centre points of the point cloud, ``point_mode_basis``).

The frame pose and the modal coordinates of each link are read from a full ODE2 coordinate vector with
the plant's layout (:class:`PlantLayout`): carriage x coordinates, frame node (x, y, z, rx, ry, rz) and
the modal node of each link, as ``mbs.GetNodeODE2Index`` gives them.

Labels follow the paper: joints A, B, C, the end-effector E with the tool along the long link's tip
direction, the carriage positions ``s1``, ``s2`` from the rail origin, the link angles ``α1`` (A→E)
and ``α2`` (B→C) against +x, and ``β = π/2 − (α1 + r q_e)`` (eq. 12) between the global y direction
and the tool axis; in this picture ``α1 + r q_e`` is the tip direction of the (deformed) long link.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Arc, FancyArrowPatch, Polygon, Rectangle

from fem_data.beam import element_shape_functions
from fem_data.errors import ParameterError
from fem_data.parameters import RobotParameters, Wall
from lambda_exu.contact import contact_force
from lambda_exu.kinematics import rigid_pose

__all__ = [
    "LinkState",
    "RobotState",
    "PlantLayout",
    "Snapshot",
    "RobotArtist",
    "beam_curve",
    "curve_node_indices",
    "link_shape",
    "snapshot_from_state",
    "rigid_snapshot",
    "new_figure",
    "save_figure",
    "draw_configuration",
    "plot_link_modes",
    "plant_modes",
    "linear_mode_displacement",
    "plot_plant_modes",
]

#: colours of the parts
COLORS = {"long": "#1f5fa8", "short": "#c0392b", "carriage": "#555555", "rail": "#222222", "joint": "white",
          "tool": "#2c8a3c", "wall": "#7f6a3f", "label": "#111111", "undeformed": "#b0b0b0", "force": "#d35400",
          "desired": "#8e44ad", "trace": "#1f5fa8"}


# --------------------------------------------------------------------------------------------- link geometry
def beam_curve(body: Any, u: np.ndarray, points_per_element: int = 8) -> np.ndarray:
    """Centre line of a link in its body frame for beam DOFs ``u``, sampled along every element.

    Parameters
    ----------
    body : ReducedBody
        The link (``x_nodes`` in m, ``fe.shear_phi``).
    u : ndarray, shape (3n,)
        Beam DOFs ``(ux, uy, rz)`` per node in m and rad (e.g. ``body.Psi @ q``).
    points_per_element : int
        Samples per element (>= 1); node ``k`` is sample ``k * points_per_element``.

    Returns
    -------
    ndarray, shape (points_per_element (n - 1) + 1, 2)
        Body-frame positions ``(x + u_x, u_y)`` in m.
    """
    k = int(points_per_element)
    if k < 1:
        raise ParameterError("points_per_element", points_per_element, "an integer >= 1")
    xn = np.asarray(body.x_nodes, dtype=float)
    u = np.asarray(u, dtype=float).reshape(-1)
    n = xn.size
    if u.size != 3 * n:
        raise ParameterError("u", u.shape, f"3 n = {3 * n} beam DOFs of the {body.name} link")
    Le = np.diff(xn)
    phi = np.asarray(body.fe.shear_phi, dtype=float)
    xi = np.arange(k) / k  # [0, 1): the element's end node is the next element's start
    N_u, N_v, _, _ = element_shape_functions(xi, Le, phi)  # (ne, k, 2), (ne, k, 4)
    U = u.reshape(n, 3)
    ax_dofs = np.stack([U[:-1, 0], U[1:, 0]], axis=1)  # (ne, 2)
    bend_dofs = np.stack([U[:-1, 1], U[:-1, 2], U[1:, 1], U[1:, 2]], axis=1)  # (ne, 4)
    ux = np.einsum("eqj,ej->eq", N_u, ax_dofs)
    uy = np.einsum("eqj,ej->eq", N_v, bend_dofs)
    x = xn[:-1, None] + Le[:, None] * xi[None, :]
    pts = np.column_stack([(x + ux).reshape(-1), uy.reshape(-1)])
    last = np.array([[xn[-1] + U[-1, 0], U[-1, 1]]])
    return np.vstack([pts, last])


def curve_node_indices(body: Any, points_per_element: int = 8) -> np.ndarray:
    """Indices of the mesh nodes among the samples of :func:`beam_curve`, shape (n,)."""
    return np.arange(np.asarray(body.x_nodes).size) * int(points_per_element)


def _rot(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


def link_shape(body: Any, frame_pos: Sequence[float], frame_angle: float, q_modal: np.ndarray,
               points_per_element: int = 8, amplify: float = 1.0) -> np.ndarray:
    """Deformed centre line of a link in world coordinates.

    Parameters
    ----------
    body : ReducedBody
        The link.
    frame_pos : (float, float)
        World position of the floating frame's origin (the link's start node) in m.
    frame_angle : float
        Angle of the frame's x axis against world +x in rad.
    q_modal : ndarray, shape (m,)
        Modal coordinates of the link (columns of ``body.Psi``).
    points_per_element : int
        Samples per element, see :func:`beam_curve`.
    amplify : float
        Factor on the elastic deformation (1: true scale).

    Returns
    -------
    ndarray, shape (points_per_element (n - 1) + 1, 2)
        Positions along the link in m.
    """
    q = np.asarray(q_modal, dtype=float).reshape(-1)
    if q.size != body.Psi.shape[1]:
        raise ParameterError("q_modal", q.shape, f"{body.Psi.shape[1]} modal coordinates of the {body.name} link")
    local = beam_curve(body, float(amplify) * (np.asarray(body.Psi) @ q), points_per_element)
    return np.asarray(frame_pos, dtype=float)[None, :2] + local @ _rot(float(frame_angle)).T


# --------------------------------------------------------------------------------------------- plant state
@dataclass(frozen=True)
class LinkState:
    """Floating-frame pose and modal coordinates of one link at one instant.

    Attributes
    ----------
    frame_pos : ndarray, shape (2,)
        Frame origin (the link's start node: A or B) in m.
    frame_angle : float
        Frame x axis against world +x in rad (α1 for the long link, α2 for the short one).
    q_modal : ndarray, shape (m,)
        Modal coordinates.
    """

    frame_pos: np.ndarray
    frame_angle: float
    q_modal: np.ndarray


@dataclass(frozen=True)
class RobotState:
    """The mechanism at one instant: carriages and both links.

    Attributes
    ----------
    s : ndarray, shape (2,)
        Carriage positions (s1, s2) in m.
    long, short : LinkState
        The links.
    """

    s: np.ndarray
    long: LinkState
    short: LinkState


@dataclass(frozen=True, eq=False)
class PlantLayout:
    """Where the plant's state sits in the ODE2 vector, plus what a drawing needs (no Exudyn objects).

    Attributes
    ----------
    robot : RobotParameters
        The robot.
    long_body, short_body : ReducedBody
        The reduced links.
    reference : ndarray, shape (n_ode2,)
        Reference ODE2 coordinates (the rigid pose at the plant's start; coordinates are displacements
        from it).
    i_slider_x : tuple of int
        ODE2 indices of the carriages' x coordinates.
    long_frame, long_modal, short_frame, short_modal : slice
        Frame node (6 coordinates: x, y, z, rot_x, rot_y, rot_z) and modal coordinates of each link.
    """

    robot: RobotParameters
    long_body: Any
    short_body: Any
    reference: np.ndarray
    i_slider_x: tuple[int, int]
    long_frame: slice
    long_modal: slice
    short_frame: slice
    short_modal: slice

    @property
    def n_ode2(self) -> int:
        """Number of ODE2 coordinates."""
        return int(self.reference.size)

    @classmethod
    def from_plant(cls, plant: Any) -> PlantLayout:
        """The layout of a :class:`~lambda_exu.plant.LambdaPlant`, read with ``mbs.GetNodeODE2Index``."""
        import exudyn as exu

        mbs = plant.mbs
        ref = np.array(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference), dtype=float)
        slices = []
        for h, body in ((plant.long, plant.long_body), (plant.short, plant.short_body)):
            i0 = int(mbs.GetNodeODE2Index(h.rigid_node))
            j0 = int(mbs.GetNodeODE2Index(h.modal_node))
            slices += [slice(i0, i0 + 6), slice(j0, j0 + int(body.Psi.shape[1]))]
        i_s = tuple(int(mbs.GetNodeODE2Index(n)) for n in plant.slider_nodes)
        return cls(robot=plant.robot, long_body=plant.long_body, short_body=plant.short_body, reference=ref,
                   i_slider_x=i_s, long_frame=slices[0], long_modal=slices[1], short_frame=slices[2],
                   short_modal=slices[3])

    def state(self, q: np.ndarray) -> RobotState:
        """The :class:`RobotState` of ODE2 displacement coordinates ``q`` (from the reference), shape (n_ode2,)."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.size != self.n_ode2:
            raise ParameterError("coordinates", q.shape,
                                 f"{self.n_ode2} ODE2 coordinates (the plant of this robot; a run of another "
                                 f"robot or reduction needs its --robot file)")
        x = self.reference + q
        s = np.array([x[i] for i in self.i_slider_x])

        def link(frame: slice, modal: slice) -> LinkState:
            f = x[frame]
            return LinkState(frame_pos=f[[0, 1]].copy(), frame_angle=float(f[5]), q_modal=x[modal].copy())

        return RobotState(s=s, long=link(self.long_frame, self.long_modal),
                          short=link(self.short_frame, self.short_modal))


# --------------------------------------------------------------------------------------------- snapshot
@dataclass(frozen=True)
class Snapshot:
    """Everything drawn of the robot at one instant (world coordinates, SI).

    Attributes
    ----------
    s : ndarray, shape (2,)
        Carriage positions in m.
    long_curve, short_curve : ndarray, shape (p, 2)
        Centre lines of the links in m.
    A, B, C, E : ndarray, shape (2,)
        Joints and the end-effector (on the long link's curve) in m.
    tip_angle : float
        Direction of the long link's tip (the tool axis) against +x in rad.
    tool_tip : ndarray, shape (2,)
        The tool's contact tip in m (unloaded: ``E + l0 d``).
    alpha1, alpha2 : float
        Frame angles of the long and short link in rad.
    """

    s: np.ndarray
    long_curve: np.ndarray
    short_curve: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    tip_angle: float
    tool_tip: np.ndarray
    alpha1: float
    alpha2: float

    @property
    def beta(self) -> float:
        """β = π/2 − tip angle in rad (eq. 12 with the tip direction α1 + r q_e)."""
        return 0.5 * math.pi - self.tip_angle


def snapshot_from_state(layout: PlantLayout, state: RobotState, points_per_element: int = 8, amplify: float = 1.0,
                        tool_tip: np.ndarray | None = None) -> Snapshot:
    """Drawn geometry of a :class:`RobotState` (links deformed, from their reduced bodies).

    Parameters
    ----------
    layout : PlantLayout
        Bodies and robot.
    state : RobotState
        Carriages, frames and modal coordinates.
    points_per_element : int
        Samples per element of the link curves.
    amplify : float
        Factor on the elastic deformation (1: true scale).
    tool_tip : ndarray, shape (2,), optional
        Recorded tool tip (compressed tool in contact); default the unloaded tip ``E + l0 d``.
    """
    lb, sb = layout.long_body, layout.short_body
    lc = link_shape(lb, state.long.frame_pos, state.long.frame_angle, state.long.q_modal, points_per_element, amplify)
    sc = link_shape(sb, state.short.frame_pos, state.short.frame_angle, state.short.q_modal, points_per_element,
                    amplify)
    ln = curve_node_indices(lb, points_per_element)
    iE = lb.node_sets["E"]
    rz_E = float(np.asarray(lb.Psi)[3 * iE + 2] @ state.long.q_modal) * float(amplify)
    tip_angle = state.long.frame_angle + rz_E
    E = lc[ln[iE]]
    if tool_tip is None or not np.all(np.isfinite(tool_tip)):
        tool_tip = E + layout.robot.tool.free_length * np.array([math.cos(tip_angle), math.sin(tip_angle)])
    return Snapshot(s=np.asarray(state.s, dtype=float), long_curve=lc, short_curve=sc, A=lc[0], B=sc[0],
                    C=lc[ln[lb.node_sets["C"]]], E=E, tip_angle=float(tip_angle), tool_tip=np.asarray(tool_tip),
                    alpha1=float(state.long.frame_angle), alpha2=float(state.short.frame_angle))


def rigid_snapshot(robot: RobotParameters, s1: float, s2: float) -> Snapshot:
    """The undeformed robot at carriage positions (s1, s2) in m (rigid loop closure, no Exudyn)."""
    pose = rigid_pose(robot, s1, s2)
    d = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])
    return Snapshot(s=np.array([pose.s1, pose.s2]), long_curve=np.vstack([pose.A, pose.C, pose.E]),
                    short_curve=np.vstack([pose.B, pose.C]), A=pose.A, B=pose.B, C=pose.C, E=pose.E,
                    tip_angle=pose.alpha1, tool_tip=pose.E + robot.tool.free_length * d,
                    alpha1=pose.alpha1, alpha2=pose.alpha2)


# --------------------------------------------------------------------------------------------- figures
def new_figure(figsize: tuple[float, float] = (8.0, 5.0), dpi: int = 100, nrows: int = 1, ncols: int = 1,
               **subplot_kw: Any) -> tuple[Figure, Any]:
    """A figure on an Agg canvas (headless) and its axes.

    Parameters
    ----------
    figsize : (float, float)
        Width and height in inches; the PNG has ``round(figsize * dpi)`` pixels.
    dpi : int
        Dots per inch.
    nrows, ncols : int
        Axes grid.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or ndarray of Axes
    """
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=True, **subplot_kw)
    return fig, axes


def save_figure(fig: Figure, out: str | Path) -> Path:
    """Save ``fig`` at its own size and dpi (PNG, PDF, SVG by the file name); returns the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=fig.dpi)
    return out


def _scale(robot: RobotParameters) -> float:
    """A drawing length unit in m (joint radius etc. scale with the robot)."""
    return 0.025 * robot.long_link.length


class RobotArtist:
    """The robot's artists on one axes; :meth:`update` moves them to a new :class:`Snapshot`.

    Parameters
    ----------
    ax : Axes
        Target axes (equal aspect, world coordinates in m).
    robot : RobotParameters
        Sizes of carriages, rail, tool.
    snap : Snapshot
        Initial geometry.
    """

    def __init__(self, ax: Axes, robot: RobotParameters, snap: Snapshot):
        self.ax = ax
        self.robot = robot
        u = _scale(robot)
        self.u = u
        rail_lo = min(robot.slider1.x_min, robot.slider2.x_min)
        rail_hi = max(robot.slider1.x_max, robot.slider2.x_max)
        ax.add_patch(Rectangle((rail_lo - u, -1.6 * u), rail_hi - rail_lo + 2 * u, 0.6 * u,
                               facecolor="#dddddd", edgecolor=COLORS["rail"], lw=1.0, zorder=1))
        ax.plot([rail_lo, rail_hi], [-u, -u], color=COLORS["rail"], lw=0.8, zorder=1)
        self.carriages = []
        for _ in range(2):
            r = Rectangle((0, 0), 3.2 * u, 1.6 * u, facecolor=COLORS["carriage"], edgecolor="black", lw=0.8,
                          alpha=0.9, zorder=2)
            ax.add_patch(r)
            self.carriages.append(r)
        (self.long_line,) = ax.plot([], [], color=COLORS["long"], lw=2.6, solid_capstyle="round", zorder=4)
        (self.short_line,) = ax.plot([], [], color=COLORS["short"], lw=2.6, solid_capstyle="round", zorder=3)
        self.ee = Polygon(np.zeros((4, 2)), closed=True, facecolor="#444444", edgecolor="black", lw=0.8, zorder=5)
        ax.add_patch(self.ee)
        (self.tool_line,) = ax.plot([], [], color=COLORS["tool"], lw=1.4, zorder=5)
        (self.tool_tip,) = ax.plot([], [], "o", color=COLORS["tool"], ms=5, zorder=6)
        (self.joints,) = ax.plot([], [], "o", mfc=COLORS["joint"], mec="black", ms=6.5, mew=1.2, zorder=7)
        self.update(snap)

    def update(self, snap: Snapshot) -> list[Any]:
        """Move every artist to ``snap``; returns the changed artists."""
        u = self.u
        for r, s in zip(self.carriages, snap.s, strict=True):
            r.set_xy((s - 1.6 * u, -1.0 * u))
        self.long_line.set_data(snap.long_curve[:, 0], snap.long_curve[:, 1])
        self.short_line.set_data(snap.short_curve[:, 0], snap.short_curve[:, 1])
        d = np.array([math.cos(snap.tip_angle), math.sin(snap.tip_angle)])
        nrm = np.array([-d[1], d[0]])
        half = 0.9 * u
        corners = [snap.E + a * half * d + b * half * nrm for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        self.ee.set_xy(np.array(corners))
        self.tool_line.set_data(*_spring_polyline(snap.E + half * d, snap.tool_tip, 0.35 * u).T)
        self.tool_tip.set_data([snap.tool_tip[0]], [snap.tool_tip[1]])
        J = np.vstack([snap.A, snap.B, snap.C])
        self.joints.set_data(J[:, 0], J[:, 1])
        return [*self.carriages, self.long_line, self.short_line, self.ee, self.tool_line, self.tool_tip, self.joints]


def _spring_polyline(p0: np.ndarray, p1: np.ndarray, width: float, coils: int = 5) -> np.ndarray:
    """A straight-ended zigzag (the tool spring) from ``p0`` to ``p1``, shape (k, 2)."""
    v = np.asarray(p1, dtype=float) - np.asarray(p0, dtype=float)
    L = float(np.hypot(*v))
    if L < 1e-12:
        return np.vstack([p0, p1])
    d = v / L
    nrm = np.array([-d[1], d[0]])
    a, b = 0.25 * L, 0.75 * L
    ts = np.linspace(a, b, 2 * coils + 1)
    off = np.zeros_like(ts)
    off[1::2] = width
    off[2::2] = -width
    off[-1] = 0.0
    pts = [p0] + [p0 + t * d + o * nrm for t, o in zip(ts, off, strict=True)] + [p1]
    return np.vstack(pts)


def draw_wall(ax: Axes, wall: Wall, extent: tuple[float, float, float, float], u: float,
              avoid: np.ndarray | None = None) -> None:
    """The wall line, hatched on its inside, with its label and outward normal ``n``.

    Parameters
    ----------
    ax : Axes
        Target axes.
    wall : Wall
        The wall (point and outward normal).
    extent : (float, float, float, float)
        View (x0, x1, y0, y1) in m; the label goes on the part of the wall inside it.
    u : float
        Drawing length unit in m (arrow length ``3 u``).
    avoid : ndarray, shape (k, 2), optional
        Points (the robot) the label is kept away from.
    """
    n = np.asarray(wall.unit_normal)
    t = np.array([-n[1], n[0]])
    w = np.asarray(wall.point)
    span = 2.0 * math.hypot(extent[1] - extent[0], extent[3] - extent[2])
    p0, p1 = w - span * t, w + span * t
    inside = [p0, p1, p1 - 2.0 * u * n, p0 - 2.0 * u * n]
    ax.add_patch(Polygon(np.array(inside), closed=True, facecolor="#e8dcc0", edgecolor="none", hatch="///",
                         zorder=0.5))
    ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color=COLORS["wall"], lw=2.0, zorder=0.6)
    x0, x1, y0, y1 = extent
    cand = w[None, :] + np.linspace(-span, span, 801)[:, None] * t[None, :]
    inside = ((cand[:, 0] > x0 + 4 * u) & (cand[:, 0] < x1 - 4 * u) & (cand[:, 1] > y0 + 4 * u)
              & (cand[:, 1] < y1 - 4 * u))
    if not np.any(inside):
        return
    cand = cand[inside]
    if avoid is not None and np.size(avoid):
        A = np.asarray(avoid, dtype=float).reshape(-1, 2)
        dist = np.min(np.hypot(cand[:, None, 0] - A[None, :, 0], cand[:, None, 1] - A[None, :, 1]), axis=1)
        c = cand[int(np.argmax(dist))]
    else:
        c = cand[int(np.argmin(np.hypot(*(cand - w).T)))]
    ax.add_patch(FancyArrowPatch(tuple(c), tuple(c + 3.0 * u * n), arrowstyle="-|>", mutation_scale=10,
                                 color=COLORS["wall"], lw=1.2, zorder=6))
    ax.text(*(c + 3.4 * u * n + 0.6 * u * t), "n", color=COLORS["wall"], fontsize=9, ha="left", va="center")
    ang = math.degrees(math.atan2(t[1], t[0]))
    ang = (ang + 90.0) % 180.0 - 90.0  # readable: in [-90, 90)
    ax.text(*(c + 1.2 * u * n - 4.0 * u * t), "wall", color=COLORS["wall"], fontsize=9, ha="center", va="center",
            rotation=ang)


def robot_extent(robot: RobotParameters, snaps: Sequence[Snapshot], extra: Sequence[np.ndarray] = ()
                 ) -> tuple[float, float, float, float]:
    """Axis limits (x0, x1, y0, y1) in m that hold the rail and every drawn snapshot."""
    u = _scale(robot)
    rail_lo = min(robot.slider1.x_min, robot.slider2.x_min)
    rail_hi = max(robot.slider1.x_max, robot.slider2.x_max)
    pts = [np.array([[rail_lo - 2 * u, -6 * u], [rail_hi + 2 * u, 0.0]])]
    for sn in snaps:
        pts += [sn.long_curve, sn.short_curve, sn.tool_tip[None, :]]
    pts += [np.atleast_2d(p) for p in extra if np.size(p)]
    P = np.vstack(pts)
    P = P[np.all(np.isfinite(P), axis=1)]
    lo, hi = P.min(axis=0), P.max(axis=0)
    return (float(lo[0] - 2 * u), float(hi[0] + 2 * u), float(lo[1] - u), float(hi[1] + 4 * u))


def _dimension(ax: Axes, x0: float, x1: float, y: float, text: str, u: float) -> None:
    ax.add_patch(FancyArrowPatch((x0, y), (x1, y), arrowstyle="<|-|>", mutation_scale=8, color=COLORS["label"],
                                 lw=0.9, shrinkA=0, shrinkB=0, zorder=6))
    for x in (x0, x1):
        ax.plot([x, x], [y - 0.4 * u, -1.6 * u if x == x1 else y + 0.4 * u], color=COLORS["label"], lw=0.5,
                ls=":" if x == x1 else "-")
    ax.text(0.5 * (x0 + x1), y + 0.35 * u, text, fontsize=9, ha="center", va="bottom", color=COLORS["label"])


def annotate_configuration(ax: Axes, robot: RobotParameters, snap: Snapshot) -> None:
    """Labels of the paper's Figs. 2 and 6: joints, s1, s2, α1, α2, β, the tool axis, the axes x, y."""
    u = _scale(robot)
    off = 1.3 * u
    # joints
    ax.text(snap.A[0] - off, snap.A[1] + 0.6 * off, "A", fontsize=10, ha="right", va="bottom", weight="bold")
    ax.text(snap.B[0] + off, snap.B[1] + 0.6 * off, "B", fontsize=10, ha="left", va="bottom", weight="bold")
    d1 = np.array([math.cos(snap.alpha1), math.sin(snap.alpha1)])
    n1 = np.array([-d1[1], d1[0]])
    ax.text(*(snap.C - 1.6 * off * n1), "C", fontsize=10, ha="center", va="center", weight="bold")
    ax.text(*(snap.E - 1.6 * off * n1), "E", fontsize=10, ha="center", va="center", weight="bold")
    # link names
    mid_long = snap.long_curve[int(0.75 * (len(snap.long_curve) - 1))]
    ax.text(*(mid_long + 1.4 * off * n1), "long link", fontsize=8, color=COLORS["long"], ha="center", va="center",
            rotation=math.degrees(snap.alpha1) if abs(snap.alpha1) < 0.5 * math.pi else math.degrees(snap.alpha1) - 180)
    mid_short = 0.5 * (snap.B + snap.C)
    d2 = np.array([math.cos(snap.alpha2), math.sin(snap.alpha2)])
    n2 = np.array([-d2[1], d2[0]])
    rot2 = math.degrees(snap.alpha2)
    rot2 = rot2 - 180 if rot2 > 90 else rot2
    ax.text(*(mid_short - 1.4 * off * n2), "short link", fontsize=8, color=COLORS["short"], ha="center",
            va="center", rotation=rot2)
    # s1, s2 from the rail origin
    _dimension(ax, 0.0, snap.s[0], -3.0 * u, f"$s_1$ = {snap.s[0]:.3f} m", u)
    _dimension(ax, 0.0, snap.s[1], -5.2 * u, f"$s_2$ = {snap.s[1]:.3f} m", u)
    # angles against +x
    # (labels with leader lines: α1 to the left of A, α2 to the right of B, so they never overlap; s1 < s2)
    for P, a, r, name, col, side in ((snap.A, snap.alpha1, 4.0 * u, r"$\alpha_1$", COLORS["long"], -1.0),
                                     (snap.B, snap.alpha2, 3.0 * u, r"$\alpha_2$", COLORS["short"], 1.0)):
        ax.plot([P[0], P[0] + 1.4 * r], [P[1], P[1]], color=col, lw=0.7, ls="--", zorder=5)
        lo, hi = sorted((0.0, math.degrees(a)))
        ax.add_patch(Arc(tuple(P), 2 * r, 2 * r, theta1=lo, theta2=hi, color=col, lw=1.1, zorder=6))
        am = 0.5 * a
        on_arc = P + r * np.array([math.cos(am), math.sin(am)])
        label_at = np.array([P[0] + side * 5.0 * u, P[1] + 4.5 * u])
        ax.annotate(f"{name} = {math.degrees(a):.1f}°", tuple(on_arc), xytext=tuple(label_at), color=col,
                    fontsize=9, ha="right" if side < 0 else "left", va="center", zorder=8,
                    arrowprops={"arrowstyle": "-", "color": col, "lw": 0.6, "shrinkA": 1, "shrinkB": 1})
    # tool axis and β between the global y direction and the tool axis
    d = np.array([math.cos(snap.tip_angle), math.sin(snap.tip_angle)])
    far = snap.E + (robot.tool.free_length + 4.0 * u) * d
    ax.plot([snap.E[0], far[0]], [snap.E[1], far[1]], color=COLORS["tool"], lw=0.8, ls="-.", zorder=4)
    ax.text(*(far + 0.5 * u * d), "tool axis", fontsize=8, color=COLORS["tool"], ha="left", va="bottom")
    ry = robot.tool.free_length + 3.0 * u
    ax.plot([snap.E[0], snap.E[0]], [snap.E[1], snap.E[1] + ry], color=COLORS["label"], lw=0.7, ls="--", zorder=4)
    ax.text(snap.E[0], snap.E[1] + ry + 0.3 * u, "y", fontsize=8, ha="center", va="bottom")
    r_beta = 0.8 * ry
    lo, hi = sorted((math.degrees(snap.tip_angle), 90.0))
    ax.add_patch(Arc(tuple(snap.E), 2 * r_beta, 2 * r_beta, theta1=lo, theta2=hi, color=COLORS["label"], lw=1.1,
                     zorder=6))
    side = -1.0 if snap.tip_angle < 0.5 * math.pi else 1.0  # label on the side of the y line away from the tool
    ax.text(snap.E[0] + side * 0.8 * u, snap.E[1] + 0.9 * r_beta, rf"$\beta$ = {math.degrees(snap.beta):.1f}°",
            fontsize=9, ha="right" if side < 0 else "left", va="center", color=COLORS["label"], zorder=8)
    ax.text(*(0.5 * (snap.E + snap.tool_tip) - 1.0 * u * n1), "tool", fontsize=8, color=COLORS["tool"],
            ha="left", va="top")
    # world axes at the rail origin
    ax.add_patch(FancyArrowPatch((0, 0), (3 * u, 0), arrowstyle="-|>", mutation_scale=8, lw=1.0, zorder=6))
    ax.add_patch(FancyArrowPatch((0, 0), (0, 3 * u), arrowstyle="-|>", mutation_scale=8, lw=1.0, zorder=6))
    ax.text(3.2 * u, 0.2 * u, "x", fontsize=9, va="bottom")
    ax.text(0.2 * u, 3.2 * u, "y", fontsize=9, ha="left")


def draw_configuration(robot: RobotParameters, s1: float, s2: float, wall: Wall | None = None,
                       figsize: tuple[float, float] = (10.0, 6.5), dpi: int = 120) -> Figure:
    """The robot at carriage positions (s1, s2), to scale and labelled like the paper's Figs. 2 and 6.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    s1, s2 : float
        Carriage positions in m (assembly branch: C above the rail).
    wall : Wall or None
        The environment, drawn as a hatched line with its outward normal; if the unloaded tool would reach
        into it, the tool is drawn compressed (:func:`~lambda_exu.contact.contact_force`, static) with the
        contact force on its tip.
    figsize : (float, float)
        Size in inches.
    dpi : int
        Dots per inch.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ParameterError
        An unreachable pose or a carriage off the rail (from :func:`~lambda_exu.kinematics.rigid_pose`).
    """
    snap = rigid_snapshot(robot, s1, s2)
    u = _scale(robot)
    contact = None
    if wall is not None:  # the tool against the wall at this pose (static: rigid links, no velocity)
        d = np.array([math.cos(snap.tip_angle), math.sin(snap.tip_angle)])
        contact = contact_force(robot.tool, wall, snap.E, np.zeros(2), d)
        if contact.in_contact:
            snap = replace(snap, tool_tip=np.asarray(contact.tip, dtype=float))
    fig, ax = new_figure(figsize, dpi)
    x0, x1, y0, y1 = robot_extent(robot, [snap])
    y1 += 3 * u
    if wall is not None:
        w = np.asarray(wall.point)
        x0, x1 = min(x0, w[0] - 2 * u), max(x1, w[0] + 2 * u)
        y0, y1 = min(y0, w[1] - 2 * u), max(y1, w[1] + 2 * u)
    y0 = min(y0, -7.0 * u)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    if wall is not None:
        draw_wall(ax, wall, (x0, x1, y0, y1), u, avoid=np.vstack([snap.long_curve, snap.short_curve, snap.tool_tip]))
    RobotArtist(ax, robot, snap)
    annotate_configuration(ax, robot, snap)
    if contact is not None and contact.in_contact:
        F = np.asarray(contact.force, dtype=float)
        tip = snap.tool_tip
        e_F = F / max(float(np.hypot(*F)), 1e-300)
        end = tip + 3.0 * u * e_F
        ax.add_patch(FancyArrowPatch(tuple(tip), tuple(end), arrowstyle="-|>", mutation_scale=12, lw=1.6,
                                     color=COLORS["force"], zorder=9))
        ax.text(*(end + 0.8 * u * e_F), "F", fontsize=9, color=COLORS["force"], ha="center", va="center", zorder=9)
        ax.text(0.99, 0.3, f"tool on the wall (static, rigid links):\n|F| = {float(np.hypot(*F)):.3f} N, "
                f"tool compressed {1e3 * contact.compression:.2f} mm", transform=ax.transAxes, fontsize=8,
                color=COLORS["force"], ha="right", va="bottom", zorder=9,
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8})
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x / m (along the rail)")
    ax.set_ylabel("y / m")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(f"λ-robot at s1 = {snap.s[0]:.3f} m, s2 = {snap.s[1]:.3f} m (to scale; rigid links): "
                 f"α1 = {math.degrees(snap.alpha1):.1f}°, α2 = {math.degrees(snap.alpha2):.1f}°, "
                 f"β = π/2 − α1 = {math.degrees(snap.beta):.1f}°", fontsize=9)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.08, top=0.93)
    return fig


# --------------------------------------------------------------------------------------------- link modes
def _rayleigh_hz(body: Any, j: int) -> float:
    """sqrt(ψᵀKψ / ψᵀMψ) / 2π of basis column j in Hz (the eigenfrequency for a fixed-interface mode)."""
    k = float(body.K_reduced[j, j])
    m = float(body.M_reduced[j, j])
    return math.sqrt(max(k, 0.0) / m) / (2 * math.pi) if m > 0 else float("nan")


def _shape_scale(curve0: np.ndarray, curve1: np.ndarray, target: float) -> float:
    """Factor that makes the largest displacement between two curves equal ``target``."""
    dmax = float(np.max(np.hypot(*(curve1 - curve0).T)))
    return target / dmax if dmax > 0 else 0.0


def plot_link_modes(body: Any, points_per_element: int = 8, dpi: int = 110, panel_height: float = 1.25) -> Figure:
    """The reduced link's basis on the link: each column of ``Psi`` (for Craig-Bampton the static modes of the
    interface and the fixed-interface modes), and the eigenmodes of the reduced body with its frequencies.

    Each shape is drawn in the link frame (x along the undeformed link from its start node), scaled so that
    its largest displacement is 15 % of the link length, over the undeformed link; joints are marked.

    Parameters
    ----------
    body : ReducedBody
        The reduced link.
    points_per_element : int
        Samples per element of the curves.
    dpi : int
        Dots per inch.
    panel_height : float
        Height of one panel in inches; the figure is ``(12, panel_height * m + 0.8)`` inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from reduction.body import lowest_eigh

    m = int(body.Psi.shape[1])
    Psi = np.asarray(body.Psi)
    _, X = lowest_eigh(np.asarray(body.K_reduced), np.asarray(body.M_reduced))  # ascending, as frequencies_hz
    f_eig = np.asarray(body.frequencies_hz)
    fig, axes = new_figure((12.0, panel_height * m + 0.8), dpi, nrows=m, ncols=2)
    axes = np.asarray(axes).reshape(m, 2)
    L = float(body.length)
    straight = beam_curve(body, np.zeros(Psi.shape[0]), points_per_element)
    nodes = curve_node_indices(body, points_per_element)
    target = 0.15 * L
    x_lo, x_hi = 0.0, L
    titles = (f"{body.name} link basis ({body.method}; {body.boundary})", "eigenmodes of the reduced body")
    for j in range(m):
        shapes = (Psi[:, j], Psi @ X[:, j])
        name_j = body.mode_labels[j]
        if name_j.startswith("fixed"):  # an eigenmode with the interfaces held: its Rayleigh quotient is exact
            basis_label = f"{name_j}: f = {_rayleigh_hz(body, j):.4g} Hz (interfaces fixed)"
        elif name_j.startswith("static"):
            basis_label = f"{name_j} (unit interface DOF; Rayleigh quotient {_rayleigh_hz(body, j):.4g} Hz)"
        else:
            basis_label = f"{name_j}: Rayleigh quotient {_rayleigh_hz(body, j):.4g} Hz"
        labels = (basis_label,
                  f"mode {j + 1}: f = {f_eig[j]:.4g} Hz")
        for col in range(2):
            ax = axes[j, col]
            unit = beam_curve(body, shapes[col], points_per_element) - straight
            a = _shape_scale(np.zeros_like(unit), unit, target)
            curve = straight + a * unit
            ax.plot(straight[:, 0], straight[:, 1], color=COLORS["undeformed"], lw=1.5)
            ax.plot(curve[:, 0], curve[:, 1], color=COLORS["long" if body.name == "long" else "short"], lw=1.8)
            for name, i in body.node_sets.items():
                p = curve[nodes[i]]
                joint = name in ("A", "B", "C", "E")
                ax.plot(*p, "o" if joint else "|", mfc="white", mec="black", color="black", ms=5 if joint else 7)
                ax.annotate(name, p, xytext=(0, 5) if joint else (0, -11), textcoords="offset points", ha="center",
                            fontsize=8 if joint else 6, color="black" if joint else "#666666")
            x_lo, x_hi = min(x_lo, curve[:, 0].min()), max(x_hi, curve[:, 0].max())
            ax.set_ylim(-1.35 * target, 1.35 * target)
            ax.text(0.01, 0.92, labels[col], transform=ax.transAxes, fontsize=8, va="top")
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_title(titles[col], fontsize=9)
            if j < m - 1:
                ax.set_xticklabels([])
            else:
                ax.set_xlabel("x / m along the link (shapes normalised to 15 % of the length)", fontsize=8)
    for ax in axes.reshape(-1):  # one x range for all panels (axial shapes stretch the link)
        ax.set_xlim(x_lo - 0.04 * L, x_hi + 0.04 * L)
    height = panel_height * m + 0.8
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.45 / height, top=1.0 - 0.3 / height, hspace=0.15,
                        wspace=0.08)
    return fig


# --------------------------------------------------------------------------------------------- plant modes
def plant_modes(plant: Any, zero_tol_hz: float = 1e-3) -> dict[str, Any]:
    """Undamped modes of the plant linearized at its initial configuration, in the constraint null space.

    Solves ``(Nᵀ K N) z = ω² (Nᵀ M N) z`` (``scipy.linalg.eigh``) with ``M, K, N`` from
    ``plant._linearized()`` (``N``: null-space basis of the constraint Jacobian, columns) and returns the
    ODE2 displacement shapes ``q = N z``.

    Returns
    -------
    dict
        ``frequencies_hz`` (ascending, the nonzero ones, Hz), ``shapes`` (n_ode2, k) matching them
        (mass-normalised, ``qᵀ M q = 1``), ``mechanism_modes`` (count of ~0 Hz modes), ``M``, ``K``, ``N``.
    """
    import scipy.linalg

    M, K, N = plant._linearized()
    Mn = N.T @ M @ N
    Kn = N.T @ K @ N
    Mn = 0.5 * (Mn + Mn.T)
    Kn = 0.5 * (Kn + Kn.T)
    lam, Z = scipy.linalg.eigh(Kn, Mn)
    f = np.sqrt(np.abs(lam)) / (2 * math.pi)
    order = np.argsort(f)
    f, Z = f[order], Z[:, order]
    keep = f >= zero_tol_hz
    return {"frequencies_hz": f[keep], "shapes": N @ Z[:, keep], "mechanism_modes": int((~keep).sum()),
            "M": M, "K": K, "N": N}


def linear_mode_displacement(layout: PlantLayout, q: np.ndarray, points_per_element: int = 6,
                             eps: float = 1e-6) -> dict[str, np.ndarray]:
    """Linearized displacement of everything drawn, per unit of the ODE2 shape ``q`` (central differences).

    A plant mode is a linear object: its frame rotations and the static Craig-Bampton modes can cancel to
    first order (a rigid rotation of a link is representable by both), so it is drawn as the reference
    geometry plus an amplified *linear* displacement, not as a finitely rotated state.

    Parameters
    ----------
    layout : PlantLayout
        The plant's layout.
    q : ndarray, shape (n_ode2,)
        The mode shape in ODE2 coordinates.
    points_per_element : int
        Samples per element of the link curves.
    eps : float
        Step of the central difference relative to ``q`` (-).

    Returns
    -------
    dict
        ``long_curve``, ``short_curve`` (p, 2), ``A``, ``B``, ``C``, ``E`` (2,) in m per unit ``q``, and
        ``s`` (2,) the carriage displacements.
    """
    q = np.asarray(q, dtype=float)
    sp = snapshot_from_state(layout, layout.state(eps * q), points_per_element)
    sm = snapshot_from_state(layout, layout.state(-eps * q), points_per_element)
    keys = ("long_curve", "short_curve", "A", "B", "C", "E", "s")
    return {key: (np.asarray(getattr(sp, key)) - np.asarray(getattr(sm, key))) / (2 * eps) for key in keys}


def plot_plant_modes(plant: Any, n_modes: int = 4, points_per_element: int = 6, target: float | None = None,
                     dpi: int = 110, figsize: tuple[float, float] | None = None,
                     modes: dict[str, Any] | None = None) -> Figure:
    """The first modes of the assembled plant: deformed (amplified) over undeformed, frequency in the title.

    Parameters
    ----------
    plant : LambdaPlant
        The plant (linearized at its initial configuration).
    n_modes : int
        Number of modes drawn (the nonzero ones, ascending).
    points_per_element : int
        Samples per element of the link curves.
    target : float, optional
        Largest drawn displacement of the links in m (the amplification is chosen for it); default
        12 % of the long link length.
    dpi : int
        Dots per inch.
    figsize : (float, float), optional
        Size in inches; default ``(6 ncols, 4 nrows)`` for a grid of at most two columns.
    modes : dict, optional
        The output of :func:`plant_modes` (computed if omitted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if modes is None:
        modes = plant_modes(plant)
    f, Q = modes["frequencies_hz"], modes["shapes"]
    k = int(min(n_modes, f.size))
    if k < 1:
        raise ParameterError("n_modes", n_modes, f"an integer >= 1 (the plant has {f.size} nonzero modes)")
    layout = PlantLayout.from_plant(plant)
    robot = plant.robot
    target = 0.12 * robot.long_link.length if target is None else float(target)
    ncols = 1 if k == 1 else 2
    nrows = (k + ncols - 1) // ncols
    figsize = figsize or (6.0 * ncols, 3.6 * nrows + 0.4)
    fig, axes = new_figure(figsize, dpi, nrows=nrows, ncols=ncols)
    axes = np.atleast_1d(np.asarray(axes)).reshape(-1)
    zero = np.zeros(layout.n_ode2)
    snap0 = snapshot_from_state(layout, layout.state(zero), points_per_element)
    for i in range(k):
        ax = axes[i]
        d = linear_mode_displacement(layout, Q[:, i], points_per_element)
        dmax = float(np.max(np.hypot(*np.vstack([d["long_curve"], d["short_curve"]]).T)))
        amp = target / dmax if dmax > 0 else 0.0
        curves = {key: getattr(snap0, key) + amp * d[key] for key in d}
        ax.plot(*snap0.long_curve.T, color=COLORS["undeformed"], lw=2.0, zorder=1)
        ax.plot(*snap0.short_curve.T, color=COLORS["undeformed"], lw=2.0, zorder=1)
        ax.plot(*curves["long_curve"].T, color=COLORS["long"], lw=2.2, zorder=3)
        ax.plot(*curves["short_curve"].T, color=COLORS["short"], lw=2.2, zorder=3)
        J0 = np.vstack([snap0.A, snap0.B, snap0.C, snap0.E])
        J = np.vstack([curves[key] for key in ("A", "B", "C", "E")])
        ax.plot(J0[:, 0], J0[:, 1], "o", mfc="white", mec=COLORS["undeformed"], ms=4.5, zorder=2)
        ax.plot(J[:, 0], J[:, 1], "o", mfc="white", mec="black", ms=4.5, zorder=4)
        for name, P in zip("ABCE", J, strict=True):
            ax.annotate(name, P, xytext=(4, 4), textcoords="offset points", fontsize=8)
        ax.plot([snap0.s.min() - 0.1, snap0.s.max() + 0.1], [0, 0], color=COLORS["rail"], lw=1.0, zorder=0)
        ax.plot(snap0.s + amp * d["s"], [0, 0], "s", color=COLORS["carriage"], ms=7, zorder=2)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"mode {i + 1}: f = {f[i]:.4g} Hz (amplified: largest displacement {target:.3g} m)", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes[k:]:
        ax.set_visible(False)
    locked = getattr(plant.options, "lock_sliders", False)
    fig.suptitle(f"plant modes at s = ({plant.s0[0]:g}, {plant.s0[1]:g}) m, sliders {'locked' if locked else 'free'}"
                 f" ({modes['mechanism_modes']} mechanism modes at 0 Hz left out); grey: undeformed", fontsize=9)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.06, top=0.9, hspace=0.35, wspace=0.15)
    return fig
