"""The end hose as a chain ([hose], boompump/boom/hose.py): pendulum frequency, statics, stability, the unchanged
default model, the pipe points and the edge checks."""

from __future__ import annotations

import math
import re
import tomllib
import tracemalloc

import mujoco
import numpy as np
import pytest
import scipy.linalg as sl
from scipy.special import jn_zeros

from boompump import models
from boompump.boom import cylinders, hose as hose_mod, modal
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.boom.generate import model_xml
from boompump.boom.physics import BoomPhysics
from boompump.errors import InputError

BOOM40 = models.path("boom40.toml").read_text(encoding="utf-8")
G = 9.81


def with_hose(**keys) -> tuple:
    """boom40's text plus a [hose] table with these keys: (Boom, text)."""
    lines = "".join(f"{k} = {v!r}\n" if not isinstance(v, str) else f'{k} = "{v}"\n' for k, v in keys.items())
    text = BOOM40 + "\n[hose]\n" + lines
    return parse_boom(tomllib.loads(text), name="boom40_hose", source=text), text


def hose_dofs(model: mujoco.MjModel, n: int) -> np.ndarray:
    j0 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "hose_flex00")
    return model.jnt_dofadr[j0] + np.arange(n)


def hanging_frequency_hz(n_links: int, length_m: float = 4.0) -> tuple[float, float]:
    """First frequency of the hose on the boom held rigid (the hose's rows of the long-span linear model), Hz, and
    the same from hose.chain_modes."""
    boom, _ = with_hose(length_m=length_m, n_links=n_links, bending_stiffness_Nm2=0.0, damping_ratio=0.0)
    physics = BoomPhysics(boom, "long-span")
    lin = modal.linearize(physics)
    idx = hose_dofs(physics.model, n_links)
    w2 = sl.eigh(lin.K[np.ix_(idx, idx)], lin.M[np.ix_(idx, idx)], eigvals_only=True)
    mu = hose_mod.hose_mass_per_length_kg_m(boom.hose, boom.pipeline)
    w_chain, _ = hose_mod.chain_modes(boom.hose, mu)
    return math.sqrt(w2[0]) / (2 * math.pi), float(w_chain[0]) / (2 * math.pi)


def test_hanging_pendulum_frequency_converges_to_the_hanging_chain():
    """Hanging chain: ω1 = (j0,1 / 2) sqrt(g/L) = 1.2024 sqrt(g/L); the segment chain converges as 1/n²."""
    length = 4.0
    exact = 0.5 * jn_zeros(0, 1)[0] * math.sqrt(G / length) / (2 * math.pi)  # 0.2997 Hz
    errors = []
    for n in (2, 4, 8, 16):
        f, f_chain = hanging_frequency_hz(n, length)
        assert f == pytest.approx(f_chain, rel=1e-6)  # the model's masses and inertias are the chain's
        errors.append(f / exact - 1)
    # measured: +0.643 %, +0.182 %, +0.048 %, +0.013 %
    assert all(0 < e < 0.02 for e in errors), errors
    assert errors[2] < 0.001  # the default n_links = 8
    for coarse, fine in zip(errors, errors[1:]):
        assert 3.0 < coarse / fine < 4.5, errors  # second order


def test_first_mode_damping_ratio_is_the_files():
    """The hose hinges' dampers give the first hanging mode (boom rigid) the file's damping ratio."""
    boom, _ = with_hose(damping_ratio=0.05, bending_stiffness_Nm2=0.0)
    physics = BoomPhysics(boom.with_damping(alpha_per_s=0.0), "long-span")
    lin = modal.linearize(physics)
    idx = hose_dofs(physics.model, boom.hose.n_links)
    sub = np.ix_(idx, idx)
    m = modal.modes_of(lin.M[sub], lin.R[sub], lin.K[sub], count=1)
    assert m.damping_ratios[0] == pytest.approx(0.05, rel=1e-3)


def _point_load_reference(total_mass_kg: float):
    text = re.sub(r'(name = "end_hose"\nlink = 5\nposition_m = 6.4\nmass_kg = )150.0', rf"\g<1>{total_mass_kg!r}",
                  BOOM40)
    assert text != BOOM40
    return parse_boom(tomllib.loads(text), name="boom40_point", source=text)


@pytest.mark.parametrize("stiffness", [0.0, None])
def test_hanging_hose_loads_the_cylinders_as_hand_statics_says(stiffness):
    """Change of every main cylinder force, hose against the same mass as a point load at the tip of link 5, equals
    the change of the weight moment about each joint over the cylinder's lever arm. EI = 0: from the geometry
    alone (the bend rigid on the tip, the hose hanging straight down from the bend's end); the file's EI (the hose
    leans ~2 cm at its clamped top): from the hose's own hanging shape."""
    keys = {} if stiffness is None else {"bending_stiffness_Nm2": stiffness}
    boom, _ = with_hose(**keys)
    total = hose_mod.total_mass_kg(boom)  # 189.2 kg at the defaults (bend 21.4 kg)
    hosed, point = BoomPhysics(boom, "long-span"), BoomPhysics(_point_load_reference(total), "long-span")
    m, d = hosed.model, hosed.data
    layout = hose_mod.hose_layout(boom)
    tip_x = hosed.tip_position_m(5)[0]
    if stiffness == 0.0:
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "link5_pipe_out")
        R, p0 = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
        bend_x = (p0 + R @ [layout.bend_com_m[0], 0.0, layout.bend_com_m[1]])[0]
        end = layout.bend_points_m[-1]
        pivot_x = (p0 + R @ [end[0], 0.0, end[1]])[0]
        moment = G * (layout.bend_mass_kg * (bend_x - tip_x) + (total - layout.bend_mass_kg) * (pivot_x - tip_x))
        outlet = hose_mod.HosePipePoints(m, boom)(d)[-1]
        assert outlet[0] == pytest.approx(pivot_x, abs=1e-6)  # hanging straight down
    else:
        bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
                  for n in ["hose_bend"] + [s.name for s in layout.segments]]
        moment = G * sum(m.body_mass[b] * (d.xipos[b][0] - tip_x) for b in bodies)
    angles = boom.angles("long-span")
    for j in range(boom.n_links):
        expected = moment / cylinders.lever_arm_m(boom.joints[j].cylinder, angles[j])
        change = hosed.cylinder_force_n(j) - point.cylinder_force_n(j)
        # measured (EI = 0): within 0.17 % (the slightly different elastic deflections of the two booms)
        assert change == pytest.approx(expected, rel=0.02), (j, change, expected)


def test_hose_replaces_the_end_hose_point_mass():
    boom, _ = with_hose()
    assert "end_hose" not in [m.name for m in boom.lumped_masses]
    kept, _ = with_hose(replaces_lumped_mass="")
    assert "end_hose" in [m.name for m in kept.lumped_masses]
    base = BoomPhysics(load_boom(), "long-span").model
    hosed = BoomPhysics(boom, "long-span").model
    added = hosed.body_subtreemass[0] - base.body_subtreemass[0]
    assert added == pytest.approx(hose_mod.total_mass_kg(boom) - 150.0, rel=1e-12)
    with pytest.raises(InputError, match=r"^boom40\.toml: hose\.replaces_lumped_mass: no \[\[lumped_masses\]\] named"):
        _load_text(BOOM40 + '\n[hose]\nreplaces_lumped_mass = "tip_hose"\n')


def test_without_hose_the_model_is_unchanged(repo):
    """No [hose]: the checked-in boom40 MJCF is still what the file generates, and no hose body exists; with one,
    the boom's bodies and degrees of freedom come first, unchanged, and the hose's follow."""
    boom = load_boom()
    assert boom.hose is None
    assert model_xml(boom) == (repo / "models" / "boom40.xml").read_text(encoding="utf-8")
    base = BoomPhysics(boom, "long-span").model
    assert mujoco.mj_name2id(base, mujoco.mjtObj.mjOBJ_BODY, "hose_seg00") == -1
    hosed_boom, _ = with_hose()
    hosed = BoomPhysics(hosed_boom, "long-span").model
    names = lambda m, obj, n: [mujoco.mj_id2name(m, obj, i) for i in range(n)]  # noqa: E731
    assert names(hosed, mujoco.mjtObj.mjOBJ_BODY, base.nbody) == names(base, mujoco.mjtObj.mjOBJ_BODY, base.nbody)
    assert names(hosed, mujoco.mjtObj.mjOBJ_JOINT, base.njnt) == names(base, mujoco.mjtObj.mjOBJ_JOINT, base.njnt)
    assert hosed.nv == base.nv + hosed_boom.hose.n_links
    assert [mujoco.mj_id2name(hosed, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(base.nbody, hosed.nbody)] == \
        ["hose_bend"] + [f"hose_seg{k:02d}" for k in range(8)]


@pytest.mark.parametrize("n_links", [8, 26])
def test_step_map_with_the_hose_is_stable_at_the_boom_step(n_links):
    """The hose at boom40's 1 ms step, with the default 8 links and with 26, the most the load check accepts at
    EI = 300 N m² (ω_max·dt = 1.43): stable with the file's damping, and undamped (the explicit limit)."""
    boom, _ = with_hose(n_links=n_links)
    assert modal.spectral_radius(BoomPhysics(boom, "long-span")) < 1.0
    data = tomllib.loads(BOOM40)
    data["damping"]["alpha_per_s"] = data["damping"]["beta_s"] = 0.0
    for j in data["joints"]:
        j["damper_Nms_per_rad"] = 0.0
    data["hose"] = {"damping_ratio": 0.0, "n_links": n_links}
    rho = modal.spectral_radius(BoomPhysics(parse_boom(data), "long-span"))
    assert rho <= 1.0 + 1e-7, rho
    if n_links == 26:
        with pytest.raises(InputError, match=r"^hose\.bending_stiffness_Nm2: .*omega\*dt = 1\.54 > 1\.5"):
            parse_boom({**data, "hose": {"n_links": 27}})


def test_pipe_points_follow_the_model_without_allocating():
    boom, _ = with_hose()
    physics = BoomPhysics(boom, "long-span")
    m, d = physics.model, physics.data
    points = hose_mod.HosePipePoints(m, boom)
    physics.step(50)
    mujoco.mj_forward(m, d)
    p = points(d)
    assert p.shape == (1 + 3 + 8, 2)  # the link-5 pipe outlet, 3 bend chords, 8 segments
    site = lambda name: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)][[0, 2]]  # noqa: E731
    np.testing.assert_allclose(p[0], site("link5_pipe_out"), atol=1e-12)
    np.testing.assert_allclose(p[-1], site("hose_outlet"), atol=1e-12)
    np.testing.assert_allclose(p[3], d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hose_seg00")][[0, 2]],
                               atol=1e-12)  # the bend ends at the pivot
    for k in range(1, 8):  # each segment's end is the next one's hinge
        np.testing.assert_allclose(p[4 + k - 1], d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY,
                                                                        f"hose_seg{k:02d}")][[0, 2]], atol=1e-12)
    assert np.hypot(*(p[-1] - p[3])) == pytest.approx(4.0, rel=1e-3)  # the hose hangs nearly straight
    assert points(d) is p
    points(d)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(200):
        points(d)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0
                and "hose.py" in str(s.traceback))
    assert grown == 0


def _load_text(text: str):
    import pathlib
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / "boom40.toml"
        path.write_text(text, encoding="utf-8")
        return load_boom(path)


@pytest.mark.parametrize("line, field", [
    ("length_m = -4.0", "hose.length_m"),
    ("n_links = 0", "hose.n_links"),
    ("mass_per_length_kg_m = nan", "hose.mass_per_length_kg_m"),
    ("bending_stiffness_Nm2 = nan", "hose.bending_stiffness_Nm2"),
    ("bend_angle_deg = 200.0", "hose.bend_angle_deg"),
    ("damping_ratio = -0.1", "hose.damping_ratio"),
    ("lenght_m = 4.0", "hose.lenght_m"),
    ("n_links = 100\nbending_stiffness_Nm2 = 1e5", "hose.bending_stiffness_Nm2"),
])
def test_bad_hose_input_is_one_line_naming_the_field(line, field):
    with pytest.raises(InputError) as exc:
        _load_text(BOOM40 + "\n[hose]\n" + line + "\n")
    message = str(exc.value)
    assert message.startswith(f"boom40.toml: {field}: ")
    assert "\n" not in message


@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_hanging_hinge_angles_hang_the_hose_straight_down(config):
    """The starting point for the equilibrium in any pose: with the links straight, the hose points down."""
    boom, _ = with_hose()
    physics = BoomPhysics(boom, "long-span")
    m, d = physics.model, physics.data
    d.qpos[:] = 0.0
    q = boom.angles(config)
    d.qpos[physics.main_dofs] = q
    d.qpos[hose_dofs(m, boom.hose.n_links)] = hose_mod.hanging_hinge_angles(boom, q)
    mujoco.mj_kinematics(m, d)
    for k in range(boom.hose.n_links):
        axis = d.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"hose_seg{k:02d}")].reshape(3, 3)[:, 0]
        np.testing.assert_allclose(axis, [0.0, 0.0, -1.0], atol=1e-12)


@pytest.mark.parametrize("config", ["high-reach", "m-fold"])
def test_equilibrium_with_the_hose_in_a_pose_whose_last_link_is_not_level(config):
    boom, _ = with_hose()
    BoomPhysics(boom, config)
