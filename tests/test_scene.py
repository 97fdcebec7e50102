"""models/scene.xml (Menagerie layout: the viewer scene including models/boom40.xml): in sync with the generator,
and at rest as MuJoCo opens it (mj_resetData, no keyframe) in the default configuration's equilibrium."""

import mujoco
import numpy as np
import pytest

from boompump.boom.generate import model_xml, scene_xml
from boompump.boom.physics import BoomPhysics
from boompump.cli import main


@pytest.fixture(scope="module")
def scene(repo):
    return mujoco.MjModel.from_xml_path(str(repo / "models" / "scene.xml"))


def test_checked_in_scene_is_in_sync(repo, boom40):
    assert scene_xml(boom40) == (repo / "models" / "scene.xml").read_text(), \
        "models/scene.xml is stale: run `boompump generate`"


def test_scene_includes_the_boom_and_adds_floor_light_cameras(repo, scene):
    boom = mujoco.MjModel.from_xml_path(str(repo / "models" / "boom40.xml"))
    assert scene.nv == boom.nv and scene.nu == boom.nu and scene.nkey == boom.nkey == 3
    np.testing.assert_array_equal(scene.body_mass, boom.body_mass)
    names = lambda kind, n: {mujoco.mj_id2name(scene, kind, i) for i in range(n)}  # noqa: E731
    assert {"side", "tip", "overview", "operator"} <= names(mujoco.mjtObj.mjOBJ_CAMERA, scene.ncam)
    assert {"sun", "fill"} <= names(mujoco.mjtObj.mjOBJ_LIGHT, scene.nlight)
    assert {"ground", "floor"} <= names(mujoco.mjtObj.mjOBJ_GEOM, scene.ngeom)


def test_opens_at_rest_in_the_default_configuration(scene, boom40):
    """mj_resetData, then 2 s of mj_step: the tip stays above ground, where the default configuration's keyframe
    puts it, and nothing moves; no MuJoCo warning."""
    m = scene
    d = mujoco.MjData(m)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "link5_tip")
    start = d.site_xpos[tip].copy()
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, boom40.default_config)
    k = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, k, key)
    mujoco.mj_forward(m, k)
    np.testing.assert_allclose(d.qpos, k.qpos, atol=1e-4)  # the rest pose is the keyframe's, within 1e-4 rad
    np.testing.assert_allclose(start, k.site_xpos[tip], atol=3e-3)
    np.testing.assert_allclose(d.actuator_force, k.actuator_force, rtol=1e-3)  # ctrl = 0: the trimmed forces
    lowest, moved = np.inf, 0.0
    for _ in range(int(round(2.0 / m.opt.timestep))):
        mujoco.mj_step(m, d)
        lowest = min(lowest, d.site_xpos[tip, 2])
        moved = max(moved, np.linalg.norm(d.site_xpos[tip] - start))
    assert lowest > 2.0  # the long span's tip, 2.7 m up, does not fold through the ground
    assert moved < 1e-4, moved
    assert all(w.number == 0 for w in d.warning), [(i, w.number) for i, w in enumerate(d.warning) if w.number]


def test_file_controls_count_from_the_trim(scene, boom40):
    """In the MJCF files ctrl is the stroke command minus the default configuration's trim (ctrl = 0 holds it);
    the simulations' own model keeps absolute strokes."""
    physics = BoomPhysics(boom40, boom40.default_config)
    k = scene.actuator_gainprm[:, 0]
    lret = np.array([j.cylinder.retracted_length_m for j in boom40.joints])
    held = scene.actuator_biasprm[:, 0] / k - lret  # b0 = k (L_ret + trim)
    # the file's gains are the default configuration's without BoomPhysics's stiffness/stroke fixed point: 0.1 mm
    np.testing.assert_allclose(held, physics.data.ctrl, atol=3e-4)
    np.testing.assert_allclose(scene.actuator_ctrlrange[:, 0], -held, atol=1e-5)
    np.testing.assert_allclose(scene.actuator_ctrlrange[:, 1], [j.cylinder.stroke_m for j in boom40.joints] - held,
                               atol=1e-5)
    np.testing.assert_array_equal(scene.qpos_spring, 0.0)  # the elastic hinges' springs still rest straight
    np.testing.assert_array_equal(physics.model.qpos0, 0.0)  # and the simulations' model is unchanged


def test_generate_writes_the_model_and_its_scene(tmp_path, boom40, capsys):
    out = tmp_path / "mine.xml"
    assert main(["generate", "--out", str(out)]) == 0
    assert out.read_text() == model_xml(boom40)
    assert (tmp_path / "scene.xml").read_text() == scene_xml(boom40, model_file="mine.xml")
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "scene.xml"))
    assert m.nkey == 3
    assert main(["generate", "--out", str(tmp_path / "scene.xml")]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("boompump generate: error: --out")
