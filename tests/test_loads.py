"""Section forces at the hot spots (boompump.boom.loads) against hand statics, beam theory and MuJoCo's own hinges."""

from __future__ import annotations

import math
import tomllib

import mujoco
import numpy as np
import pytest

from boomfiles import CANTILEVER_TOML, boom40_with
from boompump.boom import cylinders
from boompump.boom.boomfile import GRAVITY_M_S2, load_boom, parse_boom
from boompump.boom.loads import SectionLoads
from boompump.boom.statics import hand_statics
from boompump.boom.physics import BoomPhysics
from boompump.boom.sections import HotSpot
from boompump.boom.structure import all_lumped_masses, link_pieces

POSES = ("long-span", "high-reach", "m-fold")
# sections where a cylinder force crosses the cut: between a pin and the rod bracket, past a barrel bracket
CROSSING = (HotSpot("link2_pin_side", 2, 0.4, 71, 1.15), HotSpot("link3_pin_side", 3, 0.3, 71, 1.15),
            HotSpot("link1_past_bracket", 1, 7.5, 71, 1.15), HotSpot("link1_tip_side", 1, 9.0, 71, 1.15),
            HotSpot("link4_past_bracket", 4, 7.0, 71, 1.15), HotSpot("turret_above_barrel", 0, 0.5, 71, 1.15))


def _stiff_boom():
    """The default boom with links 1000x stiffer: its rest pose is the undeformed geometry of the hand statics."""
    return load_boom().with_structure_scaled(stiffness=1000.0)


@pytest.mark.parametrize("pose", POSES)
def test_static_moments_match_hand_statics(pose):
    """At rest, every section's bending moment is the moment of the weights outboard of it (plus, where a cylinder
    crosses the section, that cylinder's), within 1 %. Sections with no lever arm (m-fold's link 5 hangs straight
    down) are held to 1e-4 of the pose's largest moment instead."""
    boom = _stiff_boom()
    physics = BoomPhysics(boom, pose)
    spots = boom.sections.hot_spots + CROSSING
    got = SectionLoads(physics, spots).now().bending_moment_nm[0]
    q = physics.joint_angles_rad()
    want = np.array([hand_statics(boom, q, s) for s in spots])
    floor = 1e-4 * np.abs(want).max()
    assert np.all(np.abs(got - want) <= 0.01 * np.abs(want) + floor), list(zip([s.name for s in spots], got, want))
    assert np.abs(want[-len(CROSSING):]).min() > 0.0  # the crossing sections do carry a cylinder's moment


@pytest.mark.parametrize("pose", POSES)
def test_cylinder_forces_balance_joint_moments(pose):
    """Each cylinder's force (MuJoCo, at the equilibrium) times its lever arm equals the weight moment of everything
    outboard of its joint (hand statics of the rigid boom), within 1 %."""
    boom = _stiff_boom()
    physics = BoomPhysics(boom, pose)
    q = physics.joint_angles_rad()
    n = boom.n_links
    joint_x, x, a = [], 0.0, 0.0
    mass_x = []  # (x, m) of every mass
    for i in range(n):
        a += q[i]
        joint_x.append(x)
        mu = boom.link_mass_per_length_kg_m(i)
        L = boom.links[i].length_m
        mass_x += [(x + math.cos(a) * s, mu * L / 400) for s in (np.arange(400) + 0.5) * L / 400]
        mass_x += [(x + math.cos(a) * lm.position_m, lm.mass_kg) for lm in all_lumped_masses(boom) if lm.link == i + 1]
        x += math.cos(a) * L
    link_of = []
    for i in range(n):
        link_of += [i] * 400 + [i] * sum(1 for lm in all_lumped_masses(boom) if lm.link == i + 1)
    moments = [GRAVITY_M_S2 * sum(m * (px - joint_x[j]) for (px, m), li in zip(mass_x, link_of) if li >= j)
               for j in physics.cylinder_joints]
    floor = 1e-4 * max(abs(v) for v in moments)  # m-fold's link 5 hangs straight down: no moment to balance
    for c, (j, moment) in enumerate(zip(physics.cylinder_joints, moments)):
        torque = physics.cylinder_force_n(c) * float(cylinders.lever_arm_m(boom.joints[j].cylinder, q[j]))
        assert abs(torque - moment) <= 0.01 * abs(moment) + floor, (pose, j, torque, moment)


def test_cantilever_root_stress_is_mc_over_i():
    """A uniform clamped box beam under its own weight: root moment μ g L²/2, root fibre stresses ± M c / I."""
    L, mu = 10.0, 150.0
    h, b, tf, tw = 0.5, 0.3, 0.02, 0.01
    inertia = (b * h**3 - (b - 2 * tw) * (h - 2 * tf) ** 3) / 12.0
    text = CANTILEVER_TOML.format(length=L, EI=210e9 * inertia, mu=mu, elements_line="elements = 8")
    text = text.replace("[[joints]]", f"""[links.section]
height_m = {h}
width_m = {b}
flange_thickness_m = {tf}
web_thickness_m = {tw}
[[hot_spots]]
name = "root"
link = 1
position_m = 0.0
detail_category_mpa = 71
[[joints]]""")
    boom = parse_boom(tomllib.loads(text), source=text)
    physics = BoomPhysics(boom, "straight")
    mujoco.mj_forward(physics.model, physics.data)
    r = SectionLoads(physics).now()
    # the clamped beam sags (its hinges deflect): the root moment of the sagged beam differs by its chord's shortening
    M = mu * GRAVITY_M_S2 * L**2 / 2
    assert r.bending_moment_nm[0, 0] == pytest.approx(M, rel=1e-3)
    assert r.stress_top_pa[0, 0] == pytest.approx(M * (h / 2) / inertia, rel=1e-3)
    assert r.stress_bottom_pa[0, 0] == pytest.approx(-M * (h / 2) / inertia, rel=1e-3)


def test_moment_at_an_elastic_hinge_is_its_spring_and_damper_torque():
    """In free vibration with pipe-like forces on the pieces, the recovered moment at an elastic hinge of link 1 (no
    bracket between it and the next joint's barrel site) equals that hinge's passive torque (spring + β damper) at
    every sample: d'Alembert's equilibrium of the whole outboard boom, its Rayleigh α forces and its external
    forces, against MuJoCo's own joint force."""
    boom = load_boom()
    physics = BoomPhysics(boom, "long-span")
    m, d = physics.model, physics.data
    pieces = link_pieces(boom, 0)
    spots = tuple(HotSpot(f"hinge{k}", 1, pieces[k].start_m, 71, 1.15) for k in (1, 2))
    loads = SectionLoads(physics, spots)
    rng = np.random.default_rng(1)
    d.qvel[:] = 0.05 * rng.standard_normal(m.nv)
    for b in range(2, m.nbody):
        d.xfrc_applied[b, [0, 2]] = 2e3 * rng.standard_normal(2)
    dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"link1_flex{k:02d}")] for k in (1, 2)]
    worst = 0.0
    mv = np.zeros(m.nv)
    for _ in range(20):
        physics.step(25)
        mujoco.mj_forward(m, d)
        mujoco.mj_mulM(m, d, mv, d.qvel)  # the α M q̇ of this very state (the step applied the previous one's)
        d.qfrc_applied[:] = -physics.alpha_per_s * mv
        mujoco.mj_forward(m, d)
        got = loads.now().bending_moment_nm[0]
        want = d.qfrc_passive[dofs]  # the hinge's torque on the outboard piece (about −y: hogging positive)
        worst = max(worst, float(np.max(np.abs(got - want) / np.abs(want))))
    assert worst < 1e-6


@pytest.mark.parametrize("pose", POSES)
def test_static_moments_converge_with_the_chain(pose):
    """The default chain (3 elements a link) against a 4x finer one: static moments of the sagging boom within 1 %."""
    coarse = load_boom()
    fine = boom40_with(elements=12)
    got = [SectionLoads(BoomPhysics(b, pose)).now().bending_moment_nm[0] for b in (coarse, fine)]
    floor = 1e-4 * np.abs(got[1]).max()
    assert np.all(np.abs(got[0] - got[1]) <= 0.01 * np.abs(got[1]) + floor)


def test_loads_cli_json(capsys):
    """`boompump loads --json`: every hot spot with the documented keys, links numbered as in `describe`, the
    stresses σ = N/A ± M/W of its section, and the cylinder forces of the equilibrium."""
    import json

    from boompump.cli import main

    assert main(["loads", "--config", "high-reach", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    boom = load_boom()
    assert [s["name"] for s in out["sections"]] == [h.name for h in boom.sections.hot_spots]
    keys = {"name", "link", "position_m", "bending_moment_Nm", "axial_force_N", "shear_force_N", "stress_top_mpa",
            "stress_bottom_mpa", "detail_category_mpa"}
    for row, spot in zip(out["sections"], boom.sections.hot_spots):
        assert keys <= set(row) and row["link"] == spot.link
        sec = boom.sections.turret if spot.link == 0 else boom.sections.links[spot.link - 1]
        top = row["axial_force_N"] / sec.area_m2 + row["bending_moment_Nm"] / sec.section_modulus_top_m3
        assert row["stress_top_mpa"] == pytest.approx(top / 1e6, rel=1e-9)
    assert [c["name"] for c in out["cylinders"]] == [f"cylinder{j}" for j in range(5)]
    assert all(c["force_n"] > 0 for c in out["cylinders"][:4])


def test_linear_stress_outputs_match_the_recovery_near_equilibrium():
    """The stress outputs of the linearised boom (`coupling.section_response`: accelerations eliminated through
    M, R, K) against the nonlinear recovery of a perturbed state, where MuJoCo computes the accelerations itself:
    within 1e-3 of the stress change for a small random displacement and velocity."""
    from boompump.boom.modal import linearize
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.coupling.section_response import section_outputs
    from boompump.pump.config import load_pump

    boom = load_boom()
    physics = BoomPhysics(boom, "m-fold")
    m, d = physics.model, physics.data
    lin = linearize(physics)
    out = section_outputs(physics, PipeCoupling(physics, load_pump()), lin)
    loads = SectionLoads(physics)
    rng = np.random.default_rng(3)
    dq, dv = 1e-5 * rng.standard_normal(m.nv), 1e-4 * rng.standard_normal(m.nv)
    q0, v0 = d.qpos.copy(), d.qvel.copy()
    d.qpos[:] = q0 + dq
    d.qvel[:] = v0 + dv
    mujoco.mj_forward(m, d)
    mv = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, mv, d.qvel)
    d.qfrc_applied[:] = -physics.alpha_per_s * mv  # the Rayleigh α force `BoomPhysics.step` applies
    mujoco.mj_forward(m, d)
    r = loads.now()
    got = np.r_[r.stress_top_pa[0], r.stress_bottom_pa[0]] - out.static_pa
    want = out.state_rows @ np.r_[dq, dv]
    d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q0, v0, 0.0
    assert np.abs(got - want).max() <= 1e-3 * np.abs(want).max()


_CHORD = pytest.mark.xfail(strict=True, reason=(
    "with the default joint crossing (a chord from one link's last pipe point to the next link's first-piece point, "
    "whose bend depends on the first piece's length) m-fold and high-reach differ by 11-16 % between 3 and 12 "
    "elements; with the swivels they agree within 3 %: issue 15's note"))


@pytest.mark.parametrize("crossing, pose", [("chord", "long-span"), pytest.param("chord", "m-fold", marks=_CHORD),
                                            pytest.param("chord", "high-reach", marks=_CHORD),
                                            ("swivel", "long-span"), ("swivel", "m-fold"), ("swivel", "high-reach")])
def test_resonant_stress_ranges_converge_with_the_chain(tmp_path, crossing, pose):
    """Pumping at the pose's own first natural frequency (each chain's: the resonance itself; m-fold's 0.57 Hz needs
    the high-output pump), the linear engine's stress range at every section of the default chain within 5 % of a
    4x finer chain's, with either joint crossing of the pipe (`boompump.coupling.pipe_forces`)."""
    import xarray as xr

    from boompump import models
    from boompump.boom.modal import modes
    from boompump.cli import main

    text = models.path("boom40.toml").read_text()
    assert 'joint_crossing = "swivel"' in text  # the default since issue 15
    text = text.replace('joint_crossing = "swivel"', f'joint_crossing = "{crossing}"')
    coarse, fine = tmp_path / "boom3.toml", tmp_path / "boom12.toml"
    coarse.write_text(text, encoding="utf-8")
    fine.write_text(text.replace("elements = 3", "elements = 12"), encoding="utf-8")
    ranges = []
    for path in (coarse, fine):
        f1 = modes(BoomPhysics(load_boom(path), pose), 1).frequencies_hz[0]
        out = tmp_path / path.stem
        assert main(["sweep", "--configs", pose, "--frequencies", f"{f1:.5f}:{f1:.5f}:0.01", "--out", str(out)]
                    + ["--boom", str(path)] + (["--pump", "high-output"] if pose == "m-fold" else [])) == 0
        with xr.open_dataset(out / "sweep.nc") as ds:
            ranges.append(ds.section_stress_range.values[0, 0])
    assert ranges[1].max() > 10.0  # MPa: the resonance does load the sections
    assert np.all(np.abs(ranges[0] / ranges[1] - 1) < 0.05), ranges
