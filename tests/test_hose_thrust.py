"""The end hose in the pipe coupling (issue 14, item 1): the tip bend's thrust and the hose's own pipe forces act
on the boom where the hand statics says. With the pump at steady delivery the change of every main cylinder force
equals the moment of the pipe forces outboard of its joint over the cylinder's lever arm (the bend thrust at the
tip, the wall shear of the hose), within 2 %; both for the rigid column and for the compressible line."""

from __future__ import annotations

import math
import tomllib

import mujoco
import numpy as np
import pytest

from boompump import models
from boompump.boom import cylinders
from boompump.boom.boomfile import parse_boom
from boompump.boom.physics import BoomPhysics
from boompump.coupling.line_forces import LineCoupling
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.pump import concrete_side
from boompump.pump.config import load_pump

BOOM40 = models.path("boom40.toml").read_text(encoding="utf-8")


class _SteadyDelivery:
    """The pump's read-outs at steady delivery at v (m/s) with the head h: the rigid column's inlet pressure."""

    def __init__(self, params, v, head_m, length_m):
        grad = concrete_side.friction_gradient_pa_m(v, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                                    params.yield_regularisation_m_s)
        self._p = params.concrete_density_kg_m3 * params.gravity_m_s2 * head_m + length_m * grad
        self._v = v

    def inlet_pressure_pa(self):
        return self._p

    def concrete_velocity_m_s(self):
        return self._v

    def concrete_acceleration_m_s2(self):
        return 0.0


def _hold_pose_under_applied_forces(physics):
    """Static equilibrium with the current xfrc_applied: elastic hinges (and hose hinges) and stroke commands solved
    (Newton on MuJoCo's qfrc_smooth, which includes xfrc_applied) with the main joints held at their angles."""
    m, d = physics.model, physics.data
    nf = len(physics.flex_dofs)
    act = physics.actuators
    qadr = np.array([m.jnt_qposadr[m.dof_jntid[v]] for v in physics.flex_dofs])

    def residual(x):
        d.qpos[qadr] = x[:nf]
        d.ctrl[act] = x[nf:]
        d.act[act] = x[nf:]
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        return d.qfrc_smooth.copy()

    x = np.r_[d.qpos[qadr], d.act[act]]
    for _ in range(30):
        r = residual(x)
        if np.abs(r).max() < 1e-6:
            break
        jac = np.empty((m.nv, x.size))
        for c in range(x.size):
            xp = x.copy()
            xp[c] += 1e-7
            jac[:, c] = (residual(xp) - r) / 1e-7
        x = x - np.linalg.lstsq(jac, r, rcond=None)[0]
    residual(x)
    return np.abs(r).max()


def _outboard(m, body, joint_body):
    while body > 0:
        if body == joint_body:
            return True
        body = m.body_parentid[body]
    return False


@pytest.mark.parametrize("model", ["rigid", "compressible"])
def test_tip_thrust_and_hose_forces_load_the_cylinders_as_hand_statics_says(model):
    text = BOOM40 + "\n[hose]\n"
    # links 1000x stiffer: the hand statics is that of the undeformed boom (with the file's EI the pipe forces' few
    # mm of extra sag shift the 1.9 MN cylinder 1's weight moment by ~4 %, a second-order effect this test is not
    # about)
    boom = parse_boom(tomllib.loads(text), name="boom40_hose", source=text).with_structure_scaled(stiffness=1e3)
    physics = BoomPhysics(boom, "long-span")
    m, d = physics.model, physics.data
    f0 = np.array([physics.cylinder_force_n(j) for j in range(boom.n_links)])
    params = load_pump().replace(line_model=model)
    coupling = (LineCoupling if model == "compressible" else PipeCoupling)(physics, params)
    coupling.update_path()
    v = 3.1  # m/s, the default delivery
    if model == "compressible":
        coupling.line.set_path_points(coupling.path_points_m)
        coupling.line.reset(v)  # the steady flow of the line at this inlet velocity
        coupling.hold_current()
    else:
        coupling.compute(_SteadyDelivery(coupling.pump_params, v, coupling.head_m(), coupling.pipe_length_m))
    coupling.write_xfrc()
    forces = coupling.forces.forces_n.copy()
    points = coupling.forces.points_m.copy()
    bodies = coupling.force_body.copy()
    # the hose outlet hangs below the tip and the bend turns the line down: a thrust up and out at the tip,
    # (p + rho v^2) A (t_in - t_out) with the pressure that the rest of the line (bend and hose) needs, ~ A p (1, 1)
    assert len(coupling.hose_bodies) >= 2
    pts = coupling.path_points_m
    n_bend = len(coupling.hose_bodies) - boom.hose.n_links  # the bend's chord points after link 5's pipe outlet
    tip = len(pts) - 1 - len(coupling.hose_bodies)  # link 5's pipe outlet
    segments = len(pts) - 1  # rows: the segments, then the bends at the interior points k = 1 .. (row segments + k - 1)
    thrust = forces[segments + tip - 1: segments + tip + n_bend].sum(axis=0)  # the bends from the tip to the hose
    p_tip = coupling.forces.pressures_pa[tip]
    a = coupling.pump_params.pipe_area_m2
    rest = np.hypot(*np.diff(pts[tip:], axis=0).T).sum()  # bend and hose, m
    grad = concrete_side.friction_gradient_pa_m(v, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                                params.yield_regularisation_m_s)
    rho_g = params.concrete_density_kg_m3 * params.gravity_m_s2
    # the full compressible line regains its weight down the hanging hose (at rest the tip is at -rho g drop: the
    # hanging column's weight, which the boom carries as the hose's mass, so the thrust leaves that rest pressure
    # out); the rigid column's highest-point rule has no regain
    drop = pts[tip, 1] - pts[-1, 1]
    p_rest = -rho_g * drop if model == "compressible" else 0.0
    assert p_tip == pytest.approx(grad * rest + p_rest, rel=0.05)
    expected_thrust = (p_tip - p_rest) * a  # per component: t_in - t_out = (1, 0) - (0, -1) for the 90 deg bend
    assert thrust[0] == pytest.approx(expected_thrust, rel=0.05)
    assert thrust[1] == pytest.approx(expected_thrust, rel=0.05)
    assert 5e3 < thrust[1] < 12e3  # the review's 6-11 kN at the tip
    assert _hold_pose_under_applied_forces(physics) < 1e-4
    angles = boom.angles("long-span")
    joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, boom.joints[j].name) for j in range(boom.n_links)]
    for j in range(boom.n_links):
        jb = m.jnt_bodyid[joint_ids[j]]
        anchor = d.xanchor[joint_ids[j]]
        moment = 0.0
        for f, p, b in zip(forces, points, bodies):
            if b > 0 and _outboard(m, b, jb):
                moment += (p[1] - anchor[2]) * f[0] - (p[0] - anchor[0]) * f[1]
        expected = moment / cylinders.lever_arm_m(boom.joints[j].cylinder, angles[j])
        change = physics.cylinder_force_n(j) - f0[j]
        assert abs(expected) > 1e3  # kN-scale loads: the test means something
        assert change == pytest.approx(expected, rel=0.02), (j, change, expected)
