"""The spatial boom's pipe forces follow the pieces they are clamped to (`boompump.coupling.pipe_spatial`, "Forces
that follow the pipe"; kernel `boompump.coupling.pipe_kernels.follow`).

The planar pipe model gives each force in the turret's boom plane; on the boom it is turned with its piece's own
bending plane, by the smallest rotation taking the turret's y axis to the piece's y axis. Checked against exact
statements: in the boom's plane the forces are the turret-plane forces bit for bit; a rigid lateral rotation of the
outboard boom turns every outboard force and torque by exactly that rotation; in any deformed state each piece's
force lies in its own plane with its planar magnitude; the numba kernel equals the numpy reference.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from boompump import models
from boompump.boom.boomfile import load_boom
from boompump.boom.physics import BoomPhysics
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.pump.config import load_pump


@pytest.fixture(scope="module")
def coupling():
    physics = BoomPhysics(load_boom(models.path("boom40-spatial.toml")), "long-span")
    c = PipeCoupling(physics, load_pump())
    physics.data.qpos[:] = physics.data.qpos  # the configuration's pose
    mujoco.mj_forward(physics.model, physics.data)
    c.update_path()
    c.forces.update(c._groups, 60e5, 0.6, 2.0)  # a pumping state: 60 bar at the inlet, 0.6 m/s, 2 m/s^2
    return c, physics.data.qpos.copy(), c.forces.forces_n.copy()


def _write(c, qpos, forces, jit: bool = True) -> np.ndarray:
    """xfrc_applied for the pose ``qpos`` with the planar forces held at ``forces`` (the path is the pose's)."""
    m, d = c.physics.model, c.physics.data
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    c.update_path()
    c.forces.forces_n[:] = forces
    jit0, c.jit = c.jit, jit
    try:
        c.write_xfrc()
    finally:
        c.jit = jit0
    return d.xfrc_applied.copy()


def _qadr(c, name: str) -> int:
    m = c.physics.model
    return int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)])


def _outboard_bodies(c, first_link: int) -> np.ndarray:
    m = c.physics.model
    return np.array([b for b in range(m.nbody) if m.body(b).name.startswith(tuple(f"link{k}_" for k in
                                                                                   range(first_link, 6)))])


def test_in_the_boom_plane_the_forces_are_the_turret_plane_forces_bit_for_bit(coupling):
    c, q0, f = coupling
    xf = _write(c, q0, f)
    d = c.physics.data
    R = d.xmat[c._turret].reshape(3, 3)
    ex, ez = R[:, 0], R[:, 2]
    want = np.zeros_like(xf)
    for j, b in enumerate(c._force_body_k):  # the dead-load form, force by force, in the kernel's order
        if b < 0:
            continue
        F = f[j, 0] * ex + f[j, 1] * ez
        p = 0.5 * (c._world[j] + c._world[j + 1]) if j < len(c._seg_a) else c._world[j - len(c._seg_a) + 1]
        r = p - d.xipos[b]
        want[b, :3] += F
        want[b, 3:] += np.array([r[1] * F[2] - r[2] * F[1], r[2] * F[0] - r[0] * F[2], r[0] * F[1] - r[1] * F[0]])
    assert np.abs(want).max() > 1e3
    np.testing.assert_array_equal(xf, want)


@pytest.mark.parametrize("hinge, alpha_deg", [("link2_flex01_lateral", 3.0), ("link2_flex01_torsion", -4.0)])
def test_a_rigid_out_of_plane_rotation_turns_the_outboard_forces_by_exactly_that_rotation(coupling, hinge, alpha_deg):
    """The hinge's rotation R takes the turret's y axis to every outboard piece's y axis about an axis normal to it
    (a lateral hinge's axis is the piece's z, a torsion hinge's its x), so the smallest such rotation is R itself:
    the outboard forces and torques (about centres of mass that turn with them) are R times the unrotated ones.
    As dead loads they would stay unturned: the check fails by |R - I| ~ 5-7 % of the force."""
    c, q0, f = coupling
    bodies = _outboard_bodies(c, 3)  # every force point of links 3-5 is outboard of link 2's first hinge
    xf0 = _write(c, q0, f)
    q = q0.copy()
    q[_qadr(c, hinge)] = math.radians(alpha_deg)
    xf1 = _write(c, q, f)
    d = c.physics.data
    R = d.xmat[bodies[0]].reshape(3, 3) @ _rotation_at(c, q0, bodies[0]).T  # the outboard boom's rigid rotation
    assert abs(math.degrees(math.acos((np.trace(R) - 1) / 2)) - abs(alpha_deg)) < 1e-9
    scale = np.abs(xf0[bodies]).max()
    np.testing.assert_allclose(xf1[bodies, :3], xf0[bodies, :3] @ R.T, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(xf1[bodies, 3:], xf0[bodies, 3:] @ R.T, rtol=0, atol=1e-10 * scale)
    assert np.abs(xf1[bodies, :3] - xf0[bodies, :3]).max() > 0.03 * np.abs(xf0[bodies, :3]).max()


def _rotation_at(c, qpos, body: int) -> np.ndarray:
    d = c.physics.data
    q_now = d.qpos.copy()
    d.qpos[:] = qpos
    mujoco.mj_kinematics(c.physics.model, d)
    R = d.xmat[body].reshape(3, 3).copy()
    d.qpos[:] = q_now
    mujoco.mj_kinematics(c.physics.model, d)
    return R


def test_in_a_deformed_state_each_piece_force_lies_in_its_own_plane_and_the_kernel_equals_numpy(coupling):
    c, q0, f = coupling
    m = c.physics.model
    rng = np.random.default_rng(7)
    q = q0.copy()
    for j in range(m.njnt):
        name = m.joint(j).name
        if name.endswith(("_lateral", "_torsion")):
            q[m.jnt_qposadr[j]] = math.radians(rng.uniform(-2.0, 2.0))
    q[_qadr(c, "slew")] = math.radians(25.0)
    xf_planar = _write(c, q0, f)
    xf = _write(c, q, f)
    xf_np = _write(c, q, f, jit=False)
    scale = np.abs(xf).max()
    np.testing.assert_allclose(xf_np, xf, rtol=0, atol=1e-12 * scale)
    d = c.physics.data
    _write(c, q, f)  # the deformed pose's frames
    pieces = np.asarray(c.piece_bodies)
    v = d.xmat[pieces][:, [1, 4, 7]]  # each piece's y axis
    F = xf[pieces, :3]
    assert np.abs(np.einsum("ij,ij->i", F, v)).max() <= 1e-12 * scale  # in the piece's own plane
    np.testing.assert_allclose(np.linalg.norm(F, axis=1), np.linalg.norm(xf_planar[pieces, :3], axis=1),
                               rtol=1e-12, atol=1e-12 * scale)  # turned, not scaled
