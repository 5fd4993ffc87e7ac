"""Contact scenarios on the 11-DOF plant (paper Figs. 8/9): static press, contact detection, safety,
saturation, the scenarios end to end (registry and command line)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from control.impedance import ImpedanceController
from control.models import controller_model
from fem_data.parameters import default_robot
from lambda_exu.kinematics import rigid_pose
from lambda_exu.plant import LambdaPlant
from studies.config import ScenarioConfig
from studies.contact import CONTACT_SCENARIOS, run_contact, wall_for
from studies.scenarios import get

pytestmark = pytest.mark.slow  # simulations of the scenarios on the plant

KNOWN = CONTACT_SCENARIOS["known-surface"]
UNKNOWN = CONTACT_SCENARIOS["unknown-surface"]


@pytest.fixture(scope="module")
def default_runs():
    """The default scenarios with the flexible controller (paper law)."""
    return {name: run_contact(sc, "flexible") for name, sc in CONTACT_SCENARIOS.items()}


@pytest.mark.parametrize("law", ["paper", "jung"])
@pytest.mark.parametrize("base", [KNOWN, UNKNOWN], ids=["known", "unknown"])
def test_static_press_converges_to_f_d(base, law):
    sc = replace(base, slide_length=0.0, hold=0.6, force_law=law)
    oc = run_contact(sc, "flexible")
    assert oc.info["status"] == "ok"
    res = oc.result
    last = res.t >= res.t[-1] - 0.1
    f_true = res["tool_force"][last]
    # ground truth: k times the true tool compression, against f_d = 1 N
    assert np.mean(f_true) == pytest.approx(sc.f_d, rel=0.02)
    assert np.ptp(f_true) < 0.02 * sc.f_d
    assert oc.metrics["contact_losses"] == 0


def test_no_false_contact_in_free_motion_with_noise():
    robot = default_robot().replace(sensors={"force_noise": 0.03, "seed": 3})
    model = controller_model(robot, "flexible")
    ctrl = ImpedanceController(model, 1.0, v_d=0.3)
    res = LambdaPlant(robot).simulate(ctrl, 0.5)  # approaching in free space, no wall at all
    assert res.meta["status"] == "ok"
    assert np.std(res["sensor_force"]) > 0.02  # the noise is really on
    assert ctrl.t_first_contact is None
    assert not np.any(ctrl.log_arrays()["contact"])
    # it did move toward where a surface would be, along the tool axis
    E = res["E"]
    pose = rigid_pose(robot, *robot.s_nominal)
    d0 = np.array([math.cos(pose.alpha1), math.sin(pose.alpha1)])
    assert (E[-1] - E[0]) @ d0 > 0.01


def test_contact_found_on_an_unknown_wall_with_noise():
    robot = default_robot().replace(sensors={"force_noise": 0.03, "seed": 4})
    sc = replace(UNKNOWN, slide_length=0.0, hold=0.0)
    oc = run_contact(sc, "rigid", robot)
    res = oc.result
    t_true = oc.metrics["first_contact_s"]
    detected = res.t[np.argmax(res["detected_contact"])]
    assert res["detected_contact"].any()
    # detected a few samples after the true first contact (filter + persistence), never before
    assert t_true <= detected <= t_true + 0.05
    # the wall the controller found is the real one: the tip is on it
    wall, _ = wall_for(sc, robot)
    gap = (res["tip"][-1] - np.asarray(wall.point)) @ np.asarray(wall.unit_normal)
    assert abs(gap) < 1e-4


def test_default_scenarios_never_hit_the_stop_nor_lose_contact(default_runs):
    for name, oc in default_runs.items():
        assert oc.info["status"] == "ok", name
        assert oc.metrics["stop_samples"] == 0, name
        assert not oc.result["stop_engaged"].any(), name
        assert np.max(oc.result["tool_compression"]) < default_robot().tool.stroke, name
        assert oc.metrics["contact_losses"] == 0, name


def test_default_scenarios_metrics_from_ground_truth(default_runs):
    kn = default_runs["known-surface"]
    res = kn.result
    t0, t1 = res.t[res["phase"] == 2][[0, -1]]
    sel = (res.t >= t0) & (res.t <= t1)
    f = default_robot().tool.stiffness * res["tool_compression"][sel]
    assert kn.metrics["force_nrmse"] == pytest.approx(np.sqrt(np.mean((f - 1.0) ** 2)) / 1.0, rel=0.05)
    err = np.linalg.norm(res["tip"][sel] - res["x_contact_desired"][sel], axis=1)
    assert kn.metrics["position_nrmse"] == pytest.approx(np.sqrt(np.mean(err**2)) / 0.20, rel=0.05)
    # the contact point really slid 0.20 m along the wall
    tip = res["tip"]
    assert tip[-1, 0] - tip[res.t.searchsorted(t0), 0] == pytest.approx(0.20, abs=0.01)
    un = default_runs["unknown-surface"]
    assert 0.5 < un.metrics["force_accuracy"] <= 1.0
    assert 0.5 < un.metrics["velocity_accuracy"] <= 1.0
    assert un.metrics["first_contact_s"] > 0.1


def test_drive_saturation_is_applied_and_reported():
    robot = default_robot().replace(slider1={"force_limit": 3.0}, slider2={"force_limit": 3.0})
    sc = replace(KNOWN, slide_length=0.0, hold=0.0, settle=0.1, check_drives=False)  # (a need the check refuses)
    oc = run_contact(sc, "rigid", robot)
    res = oc.result
    assert oc.metrics["saturated_samples"] > 0
    assert np.max(np.abs(res["u_applied"])) <= 3.0 + 1e-12
    assert np.max(np.abs(res["u_command"])) > 3.0


def _limited_robot(limit: float):
    return default_robot().replace(slider1={"force_limit": limit}, slider2={"force_limit": limit})


def _saturated_runs(base, shaper: str | None):
    # held: the defaults (the anti-windup and the slide governor on); free: neither. Run as given: the drive-need
    # check (decision 506) refuses the task on 8 N drives
    base = replace(base, check_drives=False)
    robot = _limited_robot(8.0)
    imp = {} if shaper is None else {"slide_shaper": shaper}
    held = run_contact(base, "flexible", robot, controller_options={"impedance": imp})
    free = run_contact(base, "flexible", robot, controller_options={
        "impedance": {**imp, "anti_windup": False, "slide_governor": False}})
    return held, free


def _check_no_windup(base, held, free):
    assert held.metrics["saturated_samples"] > 0 and free.metrics["saturated_samples"] > 0
    assert held.metrics["contact_losses"] == 0
    if base.known:
        assert held.metrics["force_nrmse"] < 0.05 < 0.2 < free.metrics["force_nrmse"]  # the paper's 5 % bound
        # the path integral's offset kept in E_d while its integration is held (fifth session): 0.93 % on the tool
        # before decision 112, 2.81 % with the friction's axial share in the tool; with the offset dropped for the
        # saturated samples (before the fifth session) 2.04 %
        assert held.metrics["force_nrmse"] < 0.04
    else:
        assert held.metrics["force_accuracy"] > 0.99 > free.metrics["force_accuracy"]  # the paper's 99 %


@pytest.mark.parametrize("base", [KNOWN, UNKNOWN], ids=["known", "unknown-unshaped"])
def test_saturation_does_not_wind_up_the_set_point_nor_lose_the_contact(base):
    # drives of 8 N (the default tasks peak at 17 N): with the anti-windup (decisions 503, 505) the force law's
    # integration, the force reference (and the known surface's rotation rate) hold while a drive saturates.
    # Measured: known surface force NRMSE 0.93 %, 340 saturated samples, no contact loss (without it: 94 %, 4
    # losses, the press depth wound up; 3.2 % before the rotation rate, decision 503); unknown surface (its slide's
    # ramps not shaped) force accuracy 99.37 %, 110 saturated samples, no loss (without the anti-windup and the
    # slide governor: 91.7 %)
    _check_no_windup(base, *_saturated_runs(base, None if base.known else "none"))


@pytest.mark.xfail(strict=True, reason="not met: force accuracy 98.90 % (the paper's 99 %) on 8 N drives with the "
                                       "friction's axial share in the tool (decision 112); 99.39 % before it")
def test_saturation_with_the_shaped_slide_does_not_lose_the_contact():
    # the unknown surface's default ZV-shaped slide (decision 503), 8 N drives. Measured (decision 505): force
    # accuracy 99.39 %, 71 saturated samples, no loss, whole-slide velocity 97.07 % (the governor does not act
    # here); without the anti-windup and the governor 97.77 %, 580 saturated; with 503's hold of eq. 17's set
    # point (before 505) 43 %, one contact loss
    _check_no_windup(UNKNOWN, *_saturated_runs(UNKNOWN, None))


@pytest.mark.parametrize("shaper", [None, "none"], ids=["shaped", "unshaped"])
def test_slide_governor_keeps_the_force_when_the_drives_cannot_slide_as_planned(shaper):
    # 6 N drives: below the nominal slide's own need (7.3 N at its ramps, 4 N at cruise, 150 N drives). The
    # governor (decision 505) slows the slide's clock by the drives' headroom. Measured: force accuracy
    # 85.05 % shaped against 74.54 % without it (with the rotation feed-forward's rate from the estimate, decision
    # 019; 84.98 / 63.25 % with the set point's), unshaped 91.51 / 72.14 % (505), no loss either way; slower by
    # design: whole-slide velocity accuracy against the planned profile 56.9 / 56.9 % (without: 81.3 / 86.3 %)
    robot = _limited_robot(6.0)
    imp = {} if shaper is None else {"slide_shaper": shaper}
    task = replace(UNKNOWN, check_drives=False)  # run as given (the drive-need check refuses it, decision 506)
    on = run_contact(task, "flexible", robot, controller_options={"impedance": imp}).metrics
    off = run_contact(task, "flexible", robot, controller_options={"impedance": {**imp, "slide_governor": False}})
    off = off.metrics
    assert on["contact_losses"] == 0
    assert 1.0 - on["force_accuracy"] < 2.0 / 3.0 * (1.0 - off["force_accuracy"])  # a third of the error less


def test_slide_governor_is_the_planned_profile_below_its_onset_and_a_dilation_above():
    from control.setpoints import GOVERNOR_MIN_RATE, GOVERNOR_ONSET, SlideGovernor, SpeedProfile
    from control.state import ImpedanceState

    dt = 0.001
    profile = SpeedProfile(0.3, 0.2, 0.5, "zv", 3.6)
    gov = SlideGovernor((150.0, 150.0), profile.ramp, dt)
    # below the onset: the planned profile, bit for bit
    st = ImpedanceState(u_command=(0.99 * GOVERNOR_ONSET * 150.0, -10.0))
    for k in range(int(profile.duration / dt) + 50):
        tau = (k + 1) * dt
        assert gov.sample(st, profile, tau) == (tau, *profile.sample(tau)[1:])
    assert st.slide_lag == 0.0 and st.slide_rate == 1.0
    # at the limit throughout: the clock slows to r_min but never stops; the distance is the planned one
    st = ImpedanceState(u_command=(150.0, 0.0))
    dist, v_prev, taus = 0.0, 0.0, []
    for k in range(int(profile.duration / GOVERNOR_MIN_RATE / dt) + 2000):
        tau_g, v, a = gov.sample(st, profile, (k + 1) * dt)
        taus.append(tau_g)
        assert st.slide_rate >= GOVERNOR_MIN_RATE
        assert abs((v - v_prev) / dt - a) < 0.05  # the dilated acceleration is the dilated speed's rate
        dist += 0.5 * (v + v_prev) * dt
        v_prev = v
    assert np.all(np.diff(taus) > 0)
    assert taus[-1] > profile.duration  # finished (no deadlock)
    assert st.slide_lag > 0.5 * profile.duration
    assert dist == pytest.approx(profile.length, rel=1e-3)


def test_registered_scenarios_run_from_a_config():
    cfg = ScenarioConfig(scenario="unknown-surface", controller="rigid",
                         scenario_options={"slide_length": 0.16, "hold": 0.05, "force_law": "jung"})
    row = get("unknown-surface")(cfg)
    assert row["status"] == "ok" and row["force_law"] == "jung"
    assert 0 < row["force_accuracy"] <= 1 and 0 < row["velocity_accuracy"] <= 1
    assert row["t"].shape == row["tool_force"].shape


def test_bad_contact_option_is_refused():
    from fem_data.errors import ParameterError

    cfg = ScenarioConfig(scenario="known-surface", controller="rigid", scenario_options={"stiffness": 3.0})
    with pytest.raises(ParameterError, match="scenario.stiffness"):
        get("known-surface")(cfg)
    with pytest.raises(ParameterError, match="scenario.force_law"):
        replace(KNOWN, force_law="hogan")


def test_run_command_json_and_figure(tmp_path):
    out = subprocess.run([sys.executable, "-m", "lambda_exu", "run", "known-surface", "--controller", "rigid",
                          "--force-law", "paper", "--json", "--out", str(tmp_path)],
                         capture_output=True, text=True, check=True)
    data = json.loads(out.stdout)
    for key in ("scenario", "controller", "force_law", "force_nrmse", "force_accuracy", "position_nrmse",
                "contact_losses", "peak_force_n"):
        assert key in data
    assert data["scenario"] == "known-surface" and data["controller"] == "rigid" and data["force_law"] == "paper"
    assert (tmp_path / "known-surface_rigid.png").is_file()
    assert (tmp_path / "timeseries.npz").is_file()


def test_unknown_tilted_wall_is_followed():
    # the controller's only hint is "slide toward +x"; the wall rises by 10 degrees: theta (eq. 13) must turn
    # to the wall's tangent and the tool must stay in contact
    sc = replace(UNKNOWN, tilt_deg=10.0, slide_length=0.15, hold=0.05)
    oc = run_contact(sc, "flexible")
    assert oc.info["status"] == "ok"
    assert oc.metrics["contact_losses"] == 0
    res = oc.result
    _, geo = wall_for(sc, default_robot())
    theta_wall = math.atan2(geo["tangent"][0], geo["tangent"][1])  # from +y toward +x
    sliding = res["phase"] == 2
    assert abs(res["theta"][sliding][-1] - theta_wall) < math.radians(1.0)
    assert abs(res["theta"][sliding][0] - math.pi / 2) < math.radians(1.0)  # started from the +x guess
    assert oc.metrics["force_accuracy"] > 0.9


def test_default_flexible_meets_the_targets(default_runs):
    # issue targets (paper and ours), from ground truth: the tool's spring force and the true contact point
    kn, un = default_runs["known-surface"].metrics, default_runs["unknown-surface"].metrics
    assert kn["force_nrmse"] <= 0.02  # ours (paper: 5 %)
    assert kn["position_nrmse"] <= 0.01  # paper
    assert un["force_accuracy"] > 0.99  # paper (measured 99.21 %; ours 99.5 % is not met: tests/test_claims.py)
    # ours: 95 % over the whole slide against the scenario's planned profile (measured 95.40 %; the paper's 88 %)
    # and over the constant-speed part (measured 99.8 %)
    assert un["velocity_accuracy_slide"] >= 0.95
    assert un["velocity_accuracy"] >= 0.95
    assert kn["contact_losses"] == 0 and un["contact_losses"] == 0
    assert kn["saturated_samples"] == 0 and un["saturated_samples"] == 0


_WORST = [pytest.param({"wall_stiffness": 1e3}),
          pytest.param({"tilt_deg": 10.0}),  # 99.06 % with the friction's axial share in the tool (decision 112;
          # 98.997 % before it)
          pytest.param({"tilt_deg": -10.0})]  # 99.45 % (online friction estimate 018, rotation feed-forward 019)


@pytest.mark.parametrize("change", _WORST, ids=["soft-wall", "tilt+10", "tilt-10"])
def test_unknown_surface_robust_worst_cases(change):
    # the worst cases of the robustness table (studies.contact) against the paper's nominal claim, force accuracy
    # > 99 %, no contact loss, no stop
    oc = run_contact(replace(UNKNOWN, **change), "flexible")
    assert oc.info["status"] == "ok"
    assert oc.metrics["contact_losses"] == 0
    assert oc.metrics["stop_samples"] == 0
    assert oc.metrics["force_accuracy"] > 0.99
