"""The generated MuJoCo model: in sync with its boom file, well formed, stable and warning-free (issue 2, item 4)."""

import mujoco
import numpy as np
import pytest

from boompump.boom import modal
from boompump.boom.generate import model_xml
from boompump.boom.physics import BoomPhysics

CONFIGS = ["long-span", "high-reach", "m-fold"]


def test_checked_in_xml_is_in_sync_with_the_boom_file(repo, boom40):
    checked_in = (repo / "models" / "boom40.xml").read_text()
    assert model_xml(boom40) == checked_in, "models/boom40.xml is stale: run `boompump generate`"


def test_checked_in_xml_loads_on_its_own_and_matches_the_generated_model(repo, boom40):
    m = mujoco.MjModel.from_xml_path(str(repo / "models" / "boom40.xml"))
    physics = BoomPhysics(boom40)
    assert m.nv == physics.model.nv and m.nu == 5 and m.ntendon == 5 and m.nkey == 3
    np.testing.assert_allclose(m.body_mass, physics.model.body_mass, rtol=2e-5)  # MJCF prints ~6 digits
    np.testing.assert_allclose(m.jnt_stiffness, physics.model.jnt_stiffness, rtol=2e-5)
    for name in ("turret", "link3_seg02", "link5_seg03"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) >= 0
    for name in ("side", "tip"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, name) >= 0
    assert m.nlight >= 1


@pytest.mark.parametrize("config", CONFIGS)
def test_keyframe_is_a_static_equilibrium_of_the_file(repo, boom40, config):
    m = mujoco.MjModel.from_xml_path(str(repo / "models" / "boom40.xml"))
    d = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, config)
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    # The MJCF prints 6 significant digits, so the keyframe is an equilibrium up to rounding: the residual
    # generalised force would deflect the boom by less than 1e-5 rad (solved with the model's own stiffness).
    def force(q):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        return d.qfrc_passive + d.qfrc_actuator - d.qfrc_bias

    q0 = d.qpos.copy()
    resid = force(q0)
    K = np.array([(force(q0 - 1e-7 * e) - force(q0 + 1e-7 * e)) / 2e-7 for e in np.eye(m.nv)]).T
    assert np.abs(np.linalg.solve(K, resid)).max() < 1e-5
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "link5_tip")
    start = d.site_xpos[tip].copy()
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.linalg.norm(d.site_xpos[tip] - start) < 2e-3  # the boom stays put in the viewer


@pytest.mark.parametrize("config", CONFIGS)
def test_equilibrium_holds_the_configured_angles(boom40, config):
    physics = BoomPhysics(boom40, config)
    q = boom40.angles(config)
    np.testing.assert_allclose(physics.joint_angles_rad(), q, atol=1e-12)
    physics.step(400)  # 0.2 s at rest: nothing moves
    np.testing.assert_allclose(physics.joint_angles_rad(), q, atol=1e-6)


@pytest.mark.parametrize("config", CONFIGS)
def test_linearised_step_map_is_stable_at_the_default_step(boom40, config):
    physics = BoomPhysics(boom40, config)
    rho = modal.spectral_radius(physics)
    assert rho < 1.0, rho


def test_undamped_step_map_is_stable_too(boom40):
    """The default step is stable even without the implicit stiffness-proportional damping (explicit stiffness limit)."""
    from boomfiles import boom40_with

    physics = BoomPhysics(boom40_with(damping=False), "long-span")
    rho = modal.spectral_radius(physics)
    assert rho <= 1.0 + 1e-7, rho


@pytest.mark.parametrize("config", CONFIGS)
def test_ten_seconds_of_random_stroke_commands_raise_no_warning(boom40, config):
    physics = BoomPhysics(boom40, config)
    m, d = physics.model, physics.data
    rng = np.random.default_rng(7)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    u0 = d.ctrl.copy()
    steps = int(round(10.0 / m.opt.timestep))
    target = u0.copy()
    for k in range(steps // 1000):
        target = np.clip(target + rng.uniform(-0.15, 0.15, m.nu) * (hi - lo), lo, hi)
        for _ in range(1000):
            d.ctrl[:] = target
            physics.step()
    assert all(w.number == 0 for w in d.warning), [(i, w.number) for i, w in enumerate(d.warning) if w.number]
    assert np.all(np.isfinite(d.qpos))
