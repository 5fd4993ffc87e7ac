"""The plant's step hook: the Python side of one plant step, called by Exudyn before the step.

Per step, from the state at the step's start (two reads: ``GetODE2Coordinates`` and
``GetODE2Coordinates_t``):

1. the output rows ``y = c + W q`` (:class:`lambda_exu.outputs.OutputMap`), then the checks:
   finite state, carriages on their rails, loop closure at C within the plant's tolerance;
2. with a wall, the contact law (:class:`lambda_exu.contact.ContactLaw`) at E, applied as a
   force and a moment at E for this step (explicit in the contact);
3. at the controller's sample instants, the :class:`~lambda_exu.sensors.SensorModel`'s reading,
   the controller, the drive saturation, and the drive loads set and held until the next
   sample (zero-order hold);
4. at the record instants, a raw record (:class:`lambda_exu.recorder.Recorder`).

A failed check or an exception stops the run (the hook returns False) and keeps the reason.
See docs/decisions/101-plant-step-fast-paths.md.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from lambda_exu.contact import ContactLaw
from lambda_exu.outputs import N_LIN, OutputMap, joint_c_gap, tool_frame_cs
from lambda_exu.recorder import Recorder
from lambda_exu.sensors import Controller, SensorModel, SensorReading

__all__ = ["StepHook"]

isfinite, perf_counter = math.isfinite, time.perf_counter
cos, sin, sqrt = math.cos, math.sin, math.sqrt
tool_frame = OutputMap.tool_frame


class StepHook:
    """The pre-step function of one run (:meth:`step`), and what it found.

    Parameters
    ----------
    plant : LambdaPlant
        The plant (its Exudyn system, output map, loads, limits, wall and tool).
    controller : Controller or None
        ``None``: zero drive forces at the samples.
    sample_time : float
        Controller sample time in s.
    recorder : Recorder
        Where the records go.

    Attributes
    ----------
    error : (reason, time, detail) or None
        Why the hook stopped the run.
    last_t : float
        Start time of the last step the hook saw, in s.
    controller_s : float
        Wall time spent in the controller, in s.
    controller_times : list of float
        Wall time of each controller call, in s.
    samples, saturated : int
        Controller samples, and those whose command the drives saturated.
    """

    def __init__(self, plant: Any, controller: Controller | None, sample_time: float, recorder: Recorder):
        robot, opt, mbs = plant.robot, plant.options, plant.mbs
        self.h = opt.step
        self.controller = controller
        self.recorder = recorder
        outputs = self.outputs = plant.outputs
        self.lin_c, self.lin_dot = outputs.c, outputs.W.dot
        i_s1, i_s2 = plant.i_slider_x
        s_dot_index = slice(i_s1, i_s2 + 1, i_s2 - i_s1) if i_s2 > i_s1 else np.array([i_s1, i_s2])
        self.sensors = SensorModel(robot.sensors, s_dot_index, N_LIN)
        self.read = self.sensors.read
        sd = self.system_data = mbs.systemData
        self.get_q, self.get_v, self.set_load = sd.GetODE2Coordinates, sd.GetODE2Coordinates_t, mbs.SetLoadParameter
        self.rails = (robot.slider1.x_min, robot.slider1.x_max, robot.slider2.x_min, robot.slider2.x_max)
        self.loop_tolerance = opt.loop_tolerance
        self.wall = plant.wall
        self.contact_law = (ContactLaw(robot.tool, plant.wall, axial_friction=opt.tool_axial_friction)
                            if plant.wall is not None else None)
        self.contact_force_load = plant.contact_force_load
        moment_object = getattr(plant, "contact_moment_object", None)
        if moment_object is not None:  # the FFRF plant: the moment as generalized forces (plant._build)
            set_object, row = mbs.SetObjectParameter, plant.contact_moment_row
            self.set_moment = lambda m: set_object(moment_object, "forceVector", [m * r for r in row])
        else:  # a torque load (the nonlinear plant)
            torque_load = plant.contact_torque_load
            self.set_moment = lambda m: mbs.SetLoadParameter(torque_load, "loadVector", [0.0, 0.0, m])
        self.was_in_contact = True
        self.limits = (float(robot.slider1.force_limit), float(robot.slider2.force_limit))
        self.drives = tuple(plant.drive_loads)
        self.applied = [0.0, 0.0]  # drive loads as set in Exudyn
        self.u = (0.0, 0.0, 0.0, 0.0)  # commanded and applied drive forces held
        # sample instants k*Ts: Exudyn's time drifts by round-off over many steps, so an instant counts
        # as reached within a small fraction of a step (the recorder's instants alike)
        self.sample_time, self.eps = sample_time, 1e-3 * self.h
        self.samples = 0
        self.next_sample = 0.0
        self.saturated = 0
        self.controller_s = 0.0
        self.controller_times: list[float] = []
        self.last_t = 0.0
        self.error: tuple[str, float, str] | None = None

    def step(self, mbs_: Any, t_exu: float) -> bool:
        """Exudyn's pre-step function: False stops the run (the reason is in :attr:`error`)."""
        # Exudyn passes the time at the END of the step about to be computed; the state read here is
        # the one at its start
        t = t_exu - self.h
        try:
            q = self.get_q()
            v = self.get_v()
            self.last_t = t
            # checks: finite, on the rails, loop closed
            if not isfinite(q.dot(q) + v.dot(v)) and not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                return self._fail("not finite", t, "coordinates contain NaN or inf")
            y_arr = self.lin_c + self.lin_dot(q)
            y = y_arr.tolist()
            s1, s2, xl, yl, phl, _, _, rCx, rCy, _, xs, ys, phs, rCsx, rCsy = y[:N_LIN]
            r1min, r1max, r2min, r2max = self.rails
            if s1 < r1min or s1 > r1max or s2 < r2min or s2 > r2max:
                return self._fail_rail(t, s1, s2)
            # the loop closure at C (OutputMap.loop_residual, with cos/sin of the long frame's angle kept for
            # the contact's tool frame: the same operations)
            ca, sa = cos(phl), sin(phl)
            dx, dy = joint_c_gap(ca, sa, cos(phs), sin(phs), xl, yl, rCx, rCy, xs, ys, rCsx, rCsy)
            loop = sqrt(dx * dx + dy * dy)
            if loop > self.loop_tolerance:
                return self._fail("constraint violated", t,
                                  f"loop closure at C off by {loop:.3g} m (> {self.loop_tolerance:g} m)")
            contact = None
            force = 0.0
            if self.contact_law is not None:
                contact = self._apply_contact(tool_frame_cs(ca, sa, y, self.lin_dot(v).tolist()))
                force = contact.sensor_force
            reading = None
            eps = self.eps
            nxt = self.next_sample
            if t >= nxt - eps:
                # the nominal instant k Ts, not Exudyn's time with its accumulated round-off
                reading = self.read(nxt if t - nxt <= eps else t, y_arr, v, force)
                if not self._control(t, reading):
                    return False
            recorder = self.recorder
            nxt = recorder.next
            if t >= nxt - eps and recorder.count < recorder.n_max:
                t_rec = nxt if t - nxt <= eps else t
                if reading is None:
                    reading = self.read(t_rec, y_arr, v, force)
                recorder.store(t_rec, q, v, reading, contact, self.u)
            return True
        except Exception as err:  # keep what was computed; report where it failed
            return self._fail("controller error" if "controller" in repr(err) else "hook error", t,
                              f"{type(err).__name__}: {err}")

    def _fail(self, reason: str, t: float, detail: str) -> bool:
        self.error = (reason, t, detail)
        return False

    def _fail_rail(self, t: float, s1: float, s2: float) -> bool:
        r1min, r1max, r2min, r2max = self.rails
        if s1 < r1min or s1 > r1max:
            i, s_i, lo, hi = 0, s1, r1min, r1max
        else:
            i, s_i, lo, hi = 1, s2, r2min, r2max
        return self._fail("limit hit", t,
                          f"carriage {i + 1} at s{i + 1} = {s_i:.4g} m left the rail [{lo:g}, {hi:g}] m")

    def _apply_contact(self, frame: tuple) -> Any:
        """The contact at the tool frame ``frame`` (:meth:`OutputMap.tool_frame`), its force and moment set as the
        loads at E for this step."""
        contact = self.contact_law(*frame)
        if contact.in_contact:
            fx, fy = contact.force
            self.set_load(self.contact_force_load, "loadVector", [fx, fy, 0.0])
            self.set_moment(contact.moment)
            self.was_in_contact = True
        elif self.was_in_contact:
            self.set_load(self.contact_force_load, "loadVector", [0.0, 0.0, 0.0])
            self.set_moment(0.0)
            self.was_in_contact = False
        return contact

    def _control(self, t: float, reading: SensorReading) -> bool:
        """One controller sample: command, saturation, drive loads held until the next sample. False: it failed."""
        controller = self.controller
        if controller is not None:
            t0 = perf_counter()
            out = controller(reading)
            dt = perf_counter() - t0
            self.controller_s += dt
            self.controller_times.append(dt)
            if type(out) is np.ndarray and out.shape == (2,):
                c1, c2 = out.tolist()
                c1, c2 = float(c1), float(c2)
            else:
                c1, c2 = np.asarray(out, dtype=float).reshape(2).tolist()
            if not (isfinite(c1) and isfinite(c2)):
                return self._fail("controller error", t, f"controller returned {np.array([c1, c2])}")
        else:
            c1 = c2 = 0.0
        lim1, lim2 = self.limits
        a1 = min(max(c1, -lim1), lim1)
        a2 = min(max(c2, -lim2), lim2)
        if a1 != c1 or a2 != c2:
            self.saturated += 1
        self.u = (c1, c2, a1, a2)
        applied = self.applied
        if a1 != applied[0]:
            self.set_load(self.drives[0], "load", a1)
            applied[0] = a1
        if a2 != applied[1]:
            self.set_load(self.drives[1], "load", a2)
            applied[1] = a2
        self.samples += 1
        self.next_sample = self.samples * self.sample_time
        return True

    def record_final(self) -> None:
        """Record the state at the end of a completed run if it is a record instant."""
        if self.recorder.count >= self.recorder.n_max:
            return
        sd = self.system_data
        q_fin = np.asarray(sd.GetODE2Coordinates())
        v_fin = np.asarray(sd.GetODE2Coordinates_t())
        t_fin = self.recorder.due(float(sd.GetTime()))
        if t_fin is None:
            return
        outputs = self.outputs
        y_arr = outputs.rows(q_fin)
        contact = None
        if self.wall is not None:
            contact = self.contact_law(*tool_frame(y_arr.tolist(), outputs.rows_dot(v_fin).tolist()))
        reading = self.sensors.read(t_fin, y_arr, v_fin, contact.sensor_force if contact else 0.0)
        self.recorder.store(t_fin, q_fin, v_fin, reading, contact, self.u)
