"""The in-plane sensors of a slewed spatial boom (issue 16): inclinometers and horizontal accelerometers read in the
turret's vertical plane (`boompump.boom.sensors`), so a boom slewed by 30 deg reads what it reads unslewed.

Checked against independent paths: at rest, every link's inclination (the `BoomPhysics` read-out, the sensor bus's
live row and its recorded-row conversion) is the link's angle from the hinge chain (the sum of the in-plane hinge
angles from the turret to the inclinometer's piece, no sensor involved) and the unslewed read-out, in long-span,
high-reach and m-fold (whose last link hangs past the vertical, beyond -90 deg); in free vibration from the same
initial state the whole sensor vector of the slewed boom follows the unslewed one; the linear model's sensor rows
are the same at both slews; and the vertical LQG designed at slew 0 holds the slewed boom still.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from boompump.boom.boomfile import load_boom
from boompump.boom.physics import BoomPhysics
from boompump.boom.sensors import SensorBus, in_plane_inclination_rad
from boompump.coupling.linear_model import linearize_physics

warnings.filterwarnings("ignore", category=UserWarning)
SPATIAL = Path(__file__).resolve().parent.parent / "models" / "boom40-spatial.toml"
POSES = ("long-span", "high-reach", "m-fold")
SLEW_RAD = math.radians(30.0)


@pytest.fixture(scope="module")
def spatial():
    return load_boom(SPATIAL)


def _slew(physics: BoomPhysics, psi: float) -> None:
    """Turn the turret (at rest) to ``psi`` rad: its joint and the slew servo's command; forward."""
    m, d = physics.model, physics.data
    d.qpos[m.jnt_qposadr[m.dof_jntid[physics.slew_dof]]] = psi
    d.ctrl[physics.slew_actuator] = psi
    mujoco.mj_forward(m, d)


def _at(spatial, pose: str, psi: float) -> BoomPhysics:
    physics = BoomPhysics(spatial, pose)
    _slew(physics, psi)
    return physics


def _chain_angle_rad(physics: BoomPhysics, link: int) -> float:
    """The inclinometer piece's angle from horizontal from the hinge chain alone: the sum of the in-plane hinges'
    angles (axis -y: positive raises) from the turret to the piece that carries ``link``'s inclinometer site."""
    m, d = physics.model, physics.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{physics.boom.links[link - 1].name}_imu")
    assert np.allclose(m.site_quat[site], [1.0, 0.0, 0.0, 0.0])  # the site's x axis is its piece's
    body, angle = int(m.site_bodyid[site]), 0.0
    while body > 0:
        for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            if np.allclose(m.jnt_axis[j], [0.0, -1.0, 0.0]):
                angle += d.qpos[m.jnt_qposadr[j]]
            else:  # slew (about z), lateral (z) and torsion (x) hinges: at rest out of the plane, zero but the slew
                assert m.jnt_axis[j] @ [0.0, 1.0, 0.0] == 0.0
        body = int(m.body_parentid[body])
    return float(angle)


def _out_of_plane_qpos(physics: BoomPhysics) -> np.ndarray:
    m = physics.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    return physics.data.qpos[[m.jnt_qposadr[j] for j, n in enumerate(names) if n.endswith(("_lateral", "_torsion"))]]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("slew_deg", [0.0, 30.0])
def test_inclinometers_read_the_link_angle_in_the_boom_plane(spatial, pose, slew_deg):
    psi = math.radians(slew_deg)
    physics = _at(spatial, pose, psi)
    assert np.abs(_out_of_plane_qpos(physics)).max() == 0.0  # at rest the boom stays in its plane
    unslewed = BoomPhysics(spatial, pose)
    bus = SensorBus(physics)
    live = bus.read().copy()
    recorded = bus.from_sensordata(physics.data.sensordata.copy())[0]
    incl = bus.groups["inclination"]
    for i in range(spatial.n_links):
        want = _chain_angle_rad(physics, i + 1)
        got = physics.link_inclination_rad(i + 1)
        assert got == pytest.approx(want, abs=1e-9)
        assert got == pytest.approx(unslewed.link_inclination_rad(i + 1), abs=1e-9)
        assert live[incl][i] == pytest.approx(want, abs=1e-9) and recorded[incl][i] == pytest.approx(want, abs=1e-9)
    if pose == "m-fold":  # the last link hangs past the vertical: the read-out keeps it beyond -90 deg
        assert live[incl][-1] < -math.pi / 2 - 1e-3
    if slew_deg:  # the world-x formula atan2(a_z, a_x) is off by millirad here: the check can fail
        world_x = [math.atan2(a[2], a[0]) for a in (physics.sensor(f"{l.name}_inclinometer") for l in spatial.links)]
        assert np.abs(np.array(world_x) - live[incl]).max() > 1e-3


def test_the_planar_formula_is_the_world_x_one():
    axis = np.array([-0.02, 0.0, -0.9998])  # pointing back past the vertical
    assert in_plane_inclination_rad(axis) == math.atan2(axis[2], axis[0])
    assert in_plane_inclination_rad(axis, 0.0) == math.atan2(axis[2], axis[0])
    assert in_plane_inclination_rad(axis) < -math.pi / 2
    c, s = math.cos(SLEW_RAD), math.sin(SLEW_RAD)
    turned = np.array([axis[0] * c, axis[0] * s, axis[2]])
    assert in_plane_inclination_rad(turned, SLEW_RAD) == pytest.approx(in_plane_inclination_rad(axis), abs=1e-15)


@pytest.mark.parametrize("pose", ["long-span", "m-fold"])
def test_slewed_sensor_vector_follows_the_unslewed_one_in_free_vibration(spatial, pose):
    """The same release from a deflected state at slew 0 and 30 deg (rotation about the vertical commutes with
    gravity on a rigid base): the whole sensor vector, inclinations and horizontal tip accelerations included, is
    the same along 0.5 s of vibration, live and from the recorded rows."""
    runs = []
    for psi in (0.0, SLEW_RAD):
        physics = _at(spatial, pose, psi)
        d = physics.data
        d.qvel[physics.flex_dofs] = 0.02  # every elastic hinge (in and out of plane) set moving at 0.02 rad/s
        bus = SensorBus(physics)
        live, rows = [], []
        for _ in range(50):
            physics.step(10)
            live.append(bus.read().copy())
            rows.append(d.sensordata.copy())
        runs.append((np.array(live), bus.from_sensordata(np.array(rows)), bus))
    (y0, r0, bus), (y1, r1, _) = runs
    np.testing.assert_array_equal(r1, y1)  # recorded rows convert as the live read-out
    scale = np.abs(y0).max(axis=0) + 1e-30
    for g, sl in bus.groups.items():
        moved = np.abs(y0[:, sl] - y0[0, sl]).max()
        assert moved > 1e-6 * scale[sl].max(), g  # the vibration shows in every group
        np.testing.assert_allclose(y1[:, sl], y0[:, sl], rtol=0, atol=1e-6 * max(moved, 1e-12), err_msg=g)


def test_linear_model_sensor_rows_do_not_depend_on_the_slew(spatial):
    """The linearisation at slew 30 deg has the unslewed one's operating point and sensor rows (C, D of the bus)."""
    lins = []
    for psi in (0.0, SLEW_RAD):
        lins.append(linearize_physics(_at(spatial, "long-span", psi)))
    a, b = lins
    nb = SensorBus(BoomPhysics(spatial, "long-span")).n
    np.testing.assert_allclose(b.y0[:nb], a.y0[:nb], rtol=0, atol=1e-6 * np.abs(a.y0[:nb]).max())
    incl = slice(0, spatial.n_links)
    np.testing.assert_allclose(b.y0[incl], a.y0[incl], rtol=0, atol=1e-9)
    for M in ("C", "D"):
        Ma, Mb = getattr(a, M)[:nb], getattr(b, M)[:nb]
        np.testing.assert_allclose(Mb, Ma, rtol=0, atol=1e-6 * np.abs(Ma).max(), err_msg=M)
    slew_col = a.state_names.index("slew_rad")
    assert np.abs(b.C[incl, slew_col]).max() <= 1e-6  # an inclinometer does not see the turret's heading


def _closed_loop_commands(spatial, controller, psi: float, seconds: float = 2.0) -> np.ndarray:
    """The vertical LQG (through the five cylinders, on the bus's sensors: `linear_model.vertical_submodel`) on the
    MuJoCo boom at rest at slew ``psi``, started at rest (its reference the design's y0). The commands, (n, 5)."""
    physics = _at(spatial, "long-span", psi)
    m, d = physics.model, physics.data
    bus = SensorBus(physics)
    acts = list(physics.actuators)
    u0 = d.ctrl[acts].copy()
    controller.reset(None)
    steps = int(round(controller.sample_time_s / m.opt.timestep))
    out = []
    for _ in range(int(round(seconds / controller.sample_time_s))):
        u = controller.output(bus.read()).copy()
        controller.advance(u)
        d.ctrl[acts] = u0 + u
        physics.step(steps)
        out.append(u)
    return np.array(out)


def test_vertical_lqg_designed_unslewed_holds_the_slewed_boom_still(spatial):
    from boompump.controllers import make_controller

    c = make_controller("lqg", spatial, "long-span", scheduled=False)
    assert tuple(c.sensor_names) == tuple(SensorBus(_at(spatial, "long-span", 0.0)).names) and c.n_commands == 5
    u_rest = _closed_loop_commands(spatial, c, 0.0)
    u_slewed = _closed_loop_commands(spatial, c, SLEW_RAD)
    strokes = slice(0, 5)
    print(f"peak stroke correction unslewed {np.abs(u_rest[:, strokes]).max():.3g} m, slewed "
          f"{np.abs(u_slewed[:, strokes]).max():.3g} m")
    assert np.abs(u_rest[:, strokes]).max() < 1e-5  # at rest on its own design pose: still (well below 0.01 mm)
    np.testing.assert_allclose(u_slewed, u_rest, rtol=0, atol=1e-6)
