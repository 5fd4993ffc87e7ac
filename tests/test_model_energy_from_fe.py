"""The flexible model's kinetic and potential energy against a second computation straight from the beam FE.

The model's ``T`` and ``V`` (eqs. 1-9, derived symbolically from the Gram matrices of the FFRF bases) are
compared with the quadratic forms of the unreduced FE matrices: each link's nodal velocity vector in its frame
(the frame's translation and rotation, the elastic field ``φ q_e`` carried along, its rate ``φ q̇_e``) under the
FE mass matrix (payloads included), the carriages as point masses, and ``½ (φ q_e)ᵀ K (φ q_e)``. This holds the
velocity-coupling terms (``q_e α̇1``, the Gram blocks between the rigid and the elastic bases) that an energy
balance computed with the model's own ``T`` cannot see.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.models import controller_model
from fem_data.beam import link_fe
from fem_data.parameters import default_robot

ROBOT = default_robot()


def _rot_T(angle: float, v: np.ndarray) -> np.ndarray:
    """``R(angle)ᵀ v`` for a 2-vector."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


def _fe_energy(q: np.ndarray, q_dot: np.ndarray) -> tuple[float, float]:
    s1, s2, q_e, a1, a2 = q
    sd1, sd2, qe_dot, a1_dot, a2_dot = q_dot
    mode = controller_model(ROBOT, "flexible").inertia.mode
    phi = np.asarray(mode.phi)
    fe = link_fe(ROBOT, "long", payload=True)
    R = fe.rigid_body_modes()
    u = phi * q_e
    turned = np.zeros_like(u)  # z x (elastic displacement) per node: (-u_y, u_x, 0)
    turned[0::3], turned[1::3] = -u[1::3], u[0::3]
    ax, ay = _rot_T(a1, np.array([sd1, 0.0]))  # joint A moves with carriage 1 along the rail
    v_long = R[:, 0] * ax + R[:, 1] * ay + a1_dot * (R[:, 2] + turned) + phi * qe_dot
    fes = link_fe(ROBOT, "short", payload=True)
    Rs = fes.rigid_body_modes()
    bx, by = _rot_T(a2, np.array([sd2, 0.0]))
    v_short = Rs[:, 0] * bx + Rs[:, 1] * by + a2_dot * Rs[:, 2]
    T = (0.5 * v_long @ (fe.M @ v_long) + 0.5 * v_short @ (fes.M @ v_short)
         + 0.5 * ROBOT.slider1.mass * sd1**2 + 0.5 * ROBOT.slider2.mass * sd2**2)
    V = 0.5 * u @ (fe.K @ u)
    return float(T), float(V)


@pytest.mark.parametrize("pose,rates", [
    ((0.30, 0.70, 0.0), (0.3, -0.2, 0.0)),
    ((0.31, 0.69, 0.02), (0.0, 0.0, 0.5)),         # the elastic rate alone
    ((0.28, 0.74, -0.03), (0.4, -0.5, 0.3)),       # everything moving: q_e a1_dot and the Gram couplings
    ((0.35, 0.66, 0.01), (-0.6, 0.2, -0.8)),
])
def test_flexible_model_energy_equals_the_fe_quadratic_forms(pose, rates):
    model = controller_model(ROBOT, "flexible")
    q, q_dot = model.full_state(np.array(pose, dtype=float), np.array(rates, dtype=float))
    T, V = model.energy(q, q_dot)
    T_fe, V_fe = _fe_energy(q, q_dot)
    assert T > 1e-4 and (V > 1e-6 or pose[2] == 0.0)
    assert T == pytest.approx(T_fe, rel=1e-9)
    assert V == pytest.approx(V_fe, rel=1e-9, abs=1e-15)


def test_the_fe_energy_sees_the_coupling_terms():
    # the elastic field carried by the frame's rotation is not negligible: dropping it changes T
    model = controller_model(ROBOT, "flexible")
    q, q_dot = model.full_state(np.array([0.28, 0.74, -0.03]), np.array([0.4, -0.5, 0.3]))
    T_fe, _ = _fe_energy(q, q_dot)
    T_rigid_frame, _ = _fe_energy(np.r_[q[:2], 0.0, q[3:]], np.r_[q_dot[:2], q_dot[2], q_dot[3:]])
    assert abs(T_fe - T_rigid_frame) > 1e-6 * T_fe
