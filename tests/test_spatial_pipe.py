"""The pipe forces on the spatial boom (`boompump.coupling.pipe_spatial`; the crossover: tests/test_crossover.py).

The pipe model stays planar in the boom's plane (the turret's x-z plane, turning with the slew); its forces are
turned into the world and applied at the pipe's 3-D points, beside the link axis by ``[pipeline] lateral_offset_m``.
Checked: at slew 0 with no offset the planar coupling's numbers exactly; a slewed boom's forces and torques are the
unslewed ones turned by the slew; the offset's moment about the links' axis is y0 times the vertical force, and it
twists the boom under pumping (lateral response that is absent without it).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import mujoco
import numpy as np
import pytest

from boompump import models
from boompump.boom.boomfile import parse_boom
from boompump.boom.physics import BoomPhysics
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.pump.config import load_pump


def spatial_boom(lateral_offset_m: float = 0.0):
    data = tomllib.loads(models.path("boom40-spatial.toml").read_text())
    data["pipeline"]["lateral_offset_m"] = lateral_offset_m
    return parse_boom(data)


def _forces(coupling, slew_rad: float = 0.0):
    """xfrc_applied (copy) and the planar forces for a fixed concrete state on the pose at ``slew_rad``."""
    physics = coupling.physics
    m, d = physics.model, physics.data
    d.qpos[m.jnt_qposadr[m.dof_jntid[physics.slew_dof]]] = slew_rad
    mujoco.mj_forward(m, d)
    coupling.update_path()
    coupling.forces.update(coupling._groups, 60e5, 0.6, 2.0)
    coupling.write_xfrc()
    return d.xfrc_applied.copy(), coupling.forces.forces_n.copy()


def test_unslewed_without_offset_is_the_planar_coupling():
    physics = BoomPhysics(spatial_boom(), "long-span")
    c = PipeCoupling(physics, load_pump())
    assert c.spatial
    xf, f = _forces(c)
    planar_points = c._points.copy()
    c._update_path_numpy()  # the planar formulas: world x, z
    np.testing.assert_allclose(c._points, planar_points, rtol=0, atol=1e-12)
    c._write_xfrc_numpy()
    want = physics.data.xfrc_applied.copy()
    scale = np.abs(want).max()
    assert scale > 1e3
    np.testing.assert_allclose(xf[:, [0, 2, 4]], want[:, [0, 2, 4]], rtol=0, atol=1e-9 * scale)
    assert np.abs(xf[:, [1, 3, 5]]).max() <= 1e-9 * scale


def test_a_slewed_boom_feels_the_same_forces_turned_by_the_slew():
    physics = BoomPhysics(spatial_boom(0.35), "high-reach")
    c = PipeCoupling(physics, load_pump())
    xf0, f0 = _forces(c, 0.0)
    psi = math.radians(30.0)
    xf1, f1 = _forces(c, psi)
    np.testing.assert_allclose(f1, f0, rtol=1e-12, atol=1e-9)  # the boom's own plane: the same pipe model
    Rz = np.array([[math.cos(psi), -math.sin(psi), 0.0], [math.sin(psi), math.cos(psi), 0.0], [0.0, 0.0, 1.0]])
    scale = np.abs(xf0).max()
    np.testing.assert_allclose(xf1[:, :3], xf0[:, :3] @ Rz.T, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(xf1[:, 3:], xf0[:, 3:] @ Rz.T, rtol=0, atol=1e-9 * scale)


def test_the_lateral_offset_twists_the_links_by_y0_times_the_vertical_force():
    y0 = 0.35
    physics = BoomPhysics(spatial_boom(y0), "long-span")
    c = PipeCoupling(physics, load_pump())
    xf, f = _forces(c)
    d = physics.data
    on_links = np.isin(np.arange(physics.model.nbody), c.piece_bodies)
    # total moment about the world x axis of the forces on the links: xipos x F + T, x component
    mx = np.sum((d.xipos[on_links, 1] * xf[on_links, 2] - d.xipos[on_links, 2] * xf[on_links, 1]) + xf[on_links, 3])
    fz = sum(f[i, 1] for i, b in enumerate(c.force_body) if b in c.piece_bodies)
    assert abs(fz) > 1e3
    # every force on the links acts at y0 but the swivel riser's (segment 1: from the riser's top on the centre line,
    # at the joint-0 pin, up to link 1's pipe; it acts at its middle, y0 / 2)
    assert c.force_body[1] in c.piece_bodies
    assert mx == pytest.approx(y0 * fz - 0.5 * y0 * f[1, 1], rel=1e-9)
    xf_centre, f_centre = _forces(PipeCoupling(BoomPhysics(spatial_boom(0.0), "long-span"), load_pump()))
    np.testing.assert_allclose(f, f_centre, rtol=1e-12, atol=1e-6)  # the offset moves no force, only its point


@pytest.mark.slow
def test_slewing_while_pumping_and_the_offset_pipe_twists_the_boom():
    """boom40-spatial pumping at 0.45 Hz in long-span: while it slews 20 deg the run completes and reaches the angle;
    without a slew, the pipe 0.35 m beside the axis makes a lateral tip response (torsion and lateral bending) where
    the centred pipe, in the boom's plane of symmetry, makes none."""
    from boompump.cosim.scenario import parse_scenario
    from boompump.cosim.simulation import CoSimulation

    base = ('boom = "boom40-spatial"\nconfig = "long-span"\nduration_s = 30.0\n[pump]\nstroke_frequency_hz = 0.45\n'
            'ramp_s = 5.0\n')
    slew = base + '[[slews]]\nstart_s = 2.0\nduration_s = 8.0\nto_deg = 20.0\n'
    res = CoSimulation(parse_scenario(tomllib.loads(slew), source=slew), boom=spatial_boom(0.35)).run(progress=False)
    assert res.status == "complete"
    # on the drive's compliance: the offset pipe's horizontal forces are a yaw moment, -y0 Fx
    assert abs(np.asarray(res.signals["slew_angle"])[-1] - math.radians(20.0)) < math.radians(0.5)
    rms = []
    for y0 in (0.0, 0.35):
        res = CoSimulation(parse_scenario(tomllib.loads(base), source=base), boom=spatial_boom(y0)).run(progress=False)
        assert res.status == "complete"
        t = np.asarray(res.time_s)
        lat = np.asarray(res.signals["tip5_lateral_acceleration"])[t > 10.0]
        rms.append(float(np.sqrt(np.mean(lat**2))))
    assert rms[1] > 1e-2 and rms[1] > 100.0 * rms[0], rms  # m/s2


def test_the_spatial_kernels_equal_the_numpy_methods():
    """`spatial_path_kernel` and `spatial_xfrc_kernel` against `_update_path_spatial` and `_write_xfrc_spatial` on a
    slewed, offset boom (with numba; without it both are the numpy methods)."""
    physics = BoomPhysics(spatial_boom(0.35), "m-fold")
    c = PipeCoupling(physics, load_pump())
    c.jit = True
    xf_k, f_k = _forces(c, math.radians(-40.0))
    pts_k = c._points.copy()
    c.jit = False
    xf_n, f_n = _forces(c, math.radians(-40.0))
    np.testing.assert_allclose(c._points, pts_k, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f_n, f_k, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(xf_n, xf_k, rtol=0, atol=1e-9 * np.abs(xf_n).max())
