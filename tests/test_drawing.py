"""Pictures: sizes of the rendered images, the drawn link deformation against the plant's node positions,
plant mode shapes as eigenvectors, and the animation of a saved contact run."""

from __future__ import annotations

import math

import exudyn as exu
import numpy as np
import pytest
from matplotlib.image import imread
from PIL import Image

from fem_data.beam import beam_rows
from fem_data.errors import ParameterError
from fem_data.parameters import Wall, default_robot
from lambda_exu.animation import (
    RunAnimation,
    animate_result,
    attach_robot,
    exudyn_solution,
    frame_indices,
    layout_for_result,
    plant_for_result,
    render_frame,
    writer_available,
)
from lambda_exu.cli import main
from lambda_exu.drawing import (
    PlantLayout,
    beam_curve,
    curve_node_indices,
    draw_configuration,
    link_shape,
    plant_modes,
    plot_link_modes,
    plot_plant_modes,
    save_figure,
)
from lambda_exu.kinematics import rigid_pose
from lambda_exu.plant import LambdaPlant, PDController
from lambda_exu.result import SimulationResult

ROBOT = default_robot()
#: a wall just beyond the unloaded tool tip at the nominal pose: the tool touches it from the start
WALL = Wall(point=(0.8, 0.54), normal=(0.0, -1.0))


class _PushThenHold(PDController):
    """Joint PD at the start pose plus a drive push in the first 0.1 s (bends the links)."""

    def __call__(self, reading):
        u = super().__call__(reading)
        return u + (np.array([40.0, -40.0]) if reading.t < 0.1 else 0.0)


@pytest.fixture(scope="module")
def plant() -> LambdaPlant:
    return LambdaPlant(ROBOT)


@pytest.fixture(scope="module")
def contact_run(tmp_path_factory):
    """A short contact run, saved with its robot, start and wall; the plant is left in its final state."""
    p = LambdaPlant(ROBOT, wall=WALL)
    res = p.simulate(_PushThenHold(p.s0), 0.3, record_period=2e-3)
    n = res.t.size
    res.data["x_desired"] = np.column_stack([np.linspace(0.70, 0.85, n), np.full(n, 0.5)])
    attach_robot(res, ROBOT, p.s0, WALL)
    d = tmp_path_factory.mktemp("run")
    res.save(d, csv=False)
    return p, res, d


def _png_shape(path) -> tuple[int, ...]:
    img = imread(path)
    assert img.size > 0 and float(np.std(img[..., :3])) > 0.01  # not a blank canvas
    return img.shape


def _node_positions_from_points(body, frame_pos, frame_angle, q) -> np.ndarray:
    """Node centre points in world coordinates: frame pose + (reference point + point_mode_basis rows) of
    the point cloud the FFRF body is built from."""
    c = np.asarray(body.node_points)[:, 0]
    P = np.asarray(body.point_mode_basis)
    local = np.asarray(body.points)[c, :2] + np.stack([P[3 * c] @ q, P[3 * c + 1] @ q], axis=1)
    ca, sa = math.cos(frame_angle), math.sin(frame_angle)
    R = np.array([[ca, -sa], [sa, ca]])
    return np.asarray(frame_pos)[None, :] + local @ R.T


# ------------------------------------------------------------------------------------------ static pictures
def test_draw_configuration_png_size(tmp_path):
    fig = draw_configuration(ROBOT, 0.3, 0.7, wall=WALL, figsize=(6.0, 4.0), dpi=50)
    assert _png_shape(save_figure(fig, tmp_path / "robot.png"))[:2] == (200, 300)


def test_draw_labels_are_the_kinematics(tmp_path):
    pose = rigid_pose(ROBOT, 0.35, 0.62)
    fig = draw_configuration(ROBOT, 0.35, 0.62)
    texts = " | ".join(t.get_text() for t in fig.axes[0].texts)
    assert f"{math.degrees(pose.alpha1):.1f}°" in texts
    assert f"{math.degrees(pose.alpha2):.1f}°" in texts
    assert f"{math.degrees(0.5 * math.pi - pose.alpha1):.1f}°" in texts  # β of eq. 12, rigid links
    assert "0.350 m" in texts and "0.620 m" in texts and "tool axis" in texts


def test_cli_draw(tmp_path, capsys):
    out = tmp_path / "cli.png"
    assert main(["draw", "--s1", "0.32", "--s2", "0.68", "--wall-point", "0.9", "0.5", "--wall-normal", "-1", "-0.3",
                 "--width", "5", "--height", "3", "--dpi", "40", "--out", str(out)]) == 0
    assert _png_shape(out)[:2] == (120, 200)
    assert main(["draw", "--s1", "0.1", "--s2", "0.9", "--out", str(tmp_path / "bad.png")]) == 2
    assert "s2 - s1" in capsys.readouterr().err
    assert not (tmp_path / "bad.png").exists()


def test_link_modes_plot_size(tmp_path, plant):
    body = plant.long_body
    fig = plot_link_modes(body, dpi=40)
    m = body.Psi.shape[1]
    assert _png_shape(save_figure(fig, tmp_path / "modes.png"))[:2] == (round((1.25 * m + 0.8) * 40), 480)


def test_cli_modes_and_plant_eig_plots(tmp_path):
    out = tmp_path / "cb.png"
    assert main(["modes", "--link", "short", "--bc", "craig-bampton", "--plot", str(out)]) == 0
    assert _png_shape(out)[:2] == (round((1.25 * 3 + 0.8) * 110), 12 * 110)
    out = tmp_path / "plant.png"
    assert main(["plant-eig", "--n", "2", "--plot", str(out)]) == 0
    assert _png_shape(out)[:2] == (round((3.6 + 0.4) * 110), 12 * 110)


# ------------------------------------------------------------------------------------------ link geometry
def test_beam_curve_is_the_fe_interpolation(plant):
    """Between the nodes the drawn curve is the FE field: against fem_data.beam.beam_rows at the samples."""
    body = plant.long_body
    rng = np.random.default_rng(3)
    u = np.asarray(body.Psi) @ rng.normal(size=body.Psi.shape[1]) * 1e-2
    k = 5
    curve = beam_curve(body, u, k)
    xn = np.asarray(body.x_nodes)
    for e in (0, 7, xn.size - 2):
        for j in range(k):
            x = xn[e] + (xn[e + 1] - xn[e]) * j / k
            ux, uy = beam_rows(xn, np.asarray(body.fe.shear_phi), x)[:2] @ u
            np.testing.assert_allclose(curve[e * k + j], [x + ux, uy], atol=1e-12)


def test_drawn_links_are_the_plant_nodes_in_exudyn(contact_run):
    """At the plant's final state: the drawn curves at the mesh nodes = Exudyn's own mesh-node positions of
    the FFRF objects, and = frame pose + point_mode_basis rows of the node centre points, to 1e-9 m."""
    p, _, _ = contact_run
    q = np.asarray(p.mbs.systemData.GetODE2Coordinates())
    layout = PlantLayout.from_plant(p)
    st = layout.state(q)
    assert np.max(np.abs(q[layout.long_modal])) > 1e-5  # the links are bent
    for handles, body, ls, frame in ((p.long, p.long_body, st.long, layout.long_frame),
                                     (p.short, p.short_body, st.short, layout.short_frame)):
        curve = link_shape(body, ls.frame_pos, ls.frame_angle, ls.q_modal, points_per_element=7)
        drawn = curve[curve_node_indices(body, 7)]
        exudyn_nodes = np.array([p.mbs.GetObjectOutputSuperElement(handles.object, exu.OutputVariableType.Position,
                                                                    int(c))[:2]
                                 for c in np.asarray(body.node_points)[:, 0]])
        np.testing.assert_allclose(drawn, exudyn_nodes, rtol=0, atol=1e-9)
        x_frame = np.asarray(p._ref)[frame] + q[frame]  # the plant's own reference + displacement
        independent = _node_positions_from_points(body, x_frame[:2], x_frame[5], q[p._long_view.modal if body is
                                                  p.long_body else p._short_view.modal])
        np.testing.assert_allclose(drawn, independent, rtol=0, atol=1e-9)


def test_drawn_links_are_the_recorded_truth(contact_run):
    """At recorded instants: drawn curves at the nodes against node positions from the run's own records
    (frame angles "alpha", modal coordinates "q_long"/"q_short", frame origins at the pins A = (s1, 0),
    B = (s2, 0)), and the drawn E against the recorded "E", to 1e-9 m."""
    _, res, d = contact_run
    anim = RunAnimation(SimulationResult.load(d), max_frames=12, points_per_element=4)
    for j, k in enumerate(anim.indices):
        snap = anim.snaps[j]
        for curve, body, key, col in ((snap.long_curve, anim.layout.long_body, "q_long", 0),
                                      (snap.short_curve, anim.layout.short_body, "q_short", 1)):
            frame_pos = np.array([res["s"][k, col], 0.0])
            truth = _node_positions_from_points(body, frame_pos, res["alpha"][k, col], res[key][k])
            np.testing.assert_allclose(curve[curve_node_indices(body, 4)], truth, rtol=0, atol=1e-9)
        np.testing.assert_allclose(snap.E, res["E"][k], rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------ plant modes
def test_plant_modes_are_eigenvectors(plant, tmp_path):
    modes = plant_modes(plant)
    M, K, N = modes["M"], modes["K"], modes["N"]
    f_ref = np.asarray(plant.eigenfrequencies()["frequencies_hz"])
    np.testing.assert_allclose(modes["frequencies_hz"], f_ref, rtol=1e-9)
    assert modes["mechanism_modes"] == 2
    for i in range(4):
        q = modes["shapes"][:, i]
        w2 = (2 * math.pi * modes["frequencies_hz"][i]) ** 2
        r = N.T @ (K @ q - w2 * (M @ q))
        assert np.linalg.norm(r) <= 1e-8 * np.linalg.norm(N.T @ (K @ q))
        assert abs(q @ M @ q - 1.0) < 1e-9  # mass-normalised
    fig = plot_plant_modes(plant, n_modes=3, dpi=40, modes=modes)
    assert _png_shape(save_figure(fig, tmp_path / "plant_modes.png"))[:2] == (round((2 * 3.6 + 0.4) * 40), 480)


# ------------------------------------------------------------------------------------------ animation
def test_frame_indices():
    idx = frame_indices(1001, 150)
    assert idx.size == 150 and idx[0] == 0 and idx[-1] == 1000 and np.all(np.diff(idx) > 0)
    assert frame_indices(10, 150).tolist() == list(range(10))


def test_animation_gif_and_still(contact_run, tmp_path, capsys):
    _, res, d = contact_run
    info = animate_result(d, tmp_path / "run.gif", max_frames=6, dpi=30)
    with Image.open(tmp_path / "run.gif") as im:
        assert im.format == "GIF" and im.n_frames == info["frames"] == 6
        assert im.size == (info["width"], info["height"]) == (240, info["height"])
    png = render_frame(d, tmp_path / "last.png", dpi=30)
    assert _png_shape(png)[:2] == (info["height"], 240)
    assert main(["animate", str(d), "--out", str(tmp_path / "cli.gif"), "--max-frames", "4", "--dpi", "20"]) == 0
    with Image.open(tmp_path / "cli.gif") as im:
        assert im.n_frames == 4
    if not writer_available("ffmpeg"):
        assert main(["animate", str(d), "--out", str(tmp_path / "run.mp4")]) == 2
        assert "ffmpeg" in capsys.readouterr().err


def test_animation_contact_arrow_and_time_stamp(contact_run):
    _, res, d = contact_run
    anim = RunAnimation(SimulationResult.load(d), max_frames=5)
    assert np.all(res["in_contact"][anim.indices])
    for j, k in enumerate(anim.indices):
        anim.draw_frame(j)
        assert anim.arrow.get_visible()
        start, end = anim.arrow_segment
        np.testing.assert_allclose(start, anim.snaps[j].tool_tip, atol=1e-15)
        np.testing.assert_allclose(end - start, anim.force_scale * res["contact_force"][k], atol=1e-12)
        assert f"{res['t'][k]:7.3f} s" in anim.time_text.get_text()
    assert anim.x_desired is not None and anim.desired_dot.get_xdata()[0] == res["x_desired"][anim.indices[-1], 0]


def test_animation_refuses_another_robot(contact_run):
    _, res, _ = contact_run
    other = ROBOT.replace(reduction={"long_modes": 4})
    with pytest.raises(ParameterError, match="ODE2 coordinates"):
        layout_for_result(res, other)
    bare = SimulationResult(data={k: v for k, v in res.data.items() if k != "coordinates"}, meta={})
    with pytest.raises(ParameterError, match="coordinates"):
        layout_for_result(bare)


def test_exudyn_solution_replays_the_run(contact_run):
    """The run without its stored start pose: the rebuilt plant (start recovered from the first sample), loaded
    with a row of the Exudyn solution dictionary, has the recorded end-effector position (SolutionViewer input)."""
    _, res, _ = contact_run
    meta = {k: v for k, v in res.meta.items() if k != "s0"}
    bare = SimulationResult(data=res.data, meta=meta)
    plant = plant_for_result(bare)
    np.testing.assert_allclose(plant.s0, res["s"][0], atol=1e-12)
    sol = exudyn_solution(bare)
    assert sol["nRows"] == res.t.size and sol["columnsExported"][:2] == [plant.n_ode2, plant.n_ode2]
    from exudyn.utilities import SetSolutionState

    for k in (0, res.t.size // 2, res.t.size - 1):
        SetSolutionState(plant.mbs, sol, k, exu.ConfigurationType.Current)
        np.testing.assert_allclose(plant.current_truth()["E"], res["E"][k], rtol=0, atol=1e-12)


def test_cli_animate_needs_out_or_viewer(contact_run, capsys):
    _, _, d = contact_run
    assert main(["animate", str(d)]) == 2
    assert "--viewer" in capsys.readouterr().err


def test_animation_desired_path_of_contact_scenarios(contact_run):
    """Contact scenarios record the desired E path as "E_desired" (and the desired contact point)."""
    _, res, _ = contact_run
    data = {k: v for k, v in res.data.items() if k != "x_desired"}
    data["E_desired"] = res["x_desired"]
    data["x_contact_desired"] = res["x_desired"] + np.array([0.0, 0.05])
    anim = RunAnimation(SimulationResult(data=data, meta=dict(res.meta)), max_frames=3)
    np.testing.assert_array_equal(anim.x_desired, res["x_desired"])
    labels = [t.get_text() for t in anim.ax.get_legend().get_texts()]
    assert "desired path of E" in labels and "desired contact point" in labels
