"""The spatial boom (issue 16) against analytic references, and the planar model kept as it was.

Truth: a uniform cantilever from a spatial boom file against Euler-Bernoulli in both bending planes and the
clamped-free shaft in torsion; a rigid boom on the slew drive against sqrt(k / J)/2pi; boom40-spatial's vertical
modes against boom40's in every named configuration; the 1 ms step stable (the linearised step map), and the
torsional-inertia floor that keeps it so.
"""

from __future__ import annotations

import copy
import json
import tomllib

import numpy as np
import pytest

from boompump import models
from boompump.boom import modal, spatial
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.boom.describe import describe
from boompump.boom.physics import BoomPhysics
from boompump.boom.structure import all_lumped_masses, link_pieces
from boompump.errors import InputError

BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382])
CONFIGS = ["long-span", "high-reach", "m-fold"]

SPATIAL_CANTILEVER = """
name = "cantilever3d"
base_height_m = 0.0
planar = false
[simulation]
timestep_s = 1e-4
[pipeline]
inner_diameter_m = 0.125
steel_mass_per_length_kg_m = 0.0
concrete_density_kg_m3 = 2400.0
filled = false
offset_m = 0.0
[[links]]
name = "beam"
length_m = {L}
EI_Nm2 = {EI}
EI_lateral_Nm2 = {EI_lat}
GJ_Nm2 = {GJ}
torsional_inertia_per_length_kgm = {rho_ip}
mass_per_length_kg_m = {mu}
elements = {elements}
[[joints]]
name = "root"
clamped = true
[configurations]
straight = [0.0]
"""


def spatial_data() -> dict:
    return tomllib.loads(models.path("boom40-spatial.toml").read_text())


def undamped(data: dict) -> dict:
    data = copy.deepcopy(data)
    data["damping"]["alpha_per_s"] = data["damping"]["beta_s"] = 0.0
    for j in data["joints"]:
        j["damper_Nms_per_rad"] = 0.0
    if "slew" in data:
        data["slew"]["damping_Nms_per_rad"] = 0.0
    return data


def by_kind(md: modal.Modes, kind: str, n: int) -> np.ndarray:
    f = np.array([f for f, k in zip(md.frequencies_hz, md.kinds) if k == kind])
    assert len(f) >= n, (kind, md.kinds)
    return f[:n]


# ----------------------------------------------------------------------------------------
# Truth


def test_cantilever_matches_euler_bernoulli_in_both_planes_and_the_shaft_in_torsion():
    """24 elements: the torsion chain (lumped polar inertia, springs GJ/h) is second order with an error of about
    -(kh)^2/24, -1.8 % on the third torsion mode at 12 elements, -0.45 % at 24. The polar inertia is below the
    pieces' bending inertias (no raise to keep I_x <= I_y + I_z) and, at the file's 0.1 ms step, above the floor."""
    L, EI, EI_lat, GJ, mu, rho_ip, n = 10.0, 2.0e9, 8.0e8, 2.0e6, 100.0, 0.5, 24
    text = SPATIAL_CANTILEVER.format(L=L, EI=EI, EI_lat=EI_lat, GJ=GJ, mu=mu, rho_ip=rho_ip, elements=n)
    boom = parse_boom(tomllib.loads(text), source=text)
    assert spatial.link_torsional_inertia_kgm(boom, 0) == rho_ip  # the stability floor is not what is tested
    pieces = link_pieces(boom, 0)
    assert all(p.rot_inertia_kgm2 == pytest.approx(p.rot_inertia_lateral_kgm2) and
               2 * p.rot_inertia_kgm2 > p.rot_inertia_torsion_kgm2 for p in pieces)
    physics = BoomPhysics(boom, gravity=False)
    md = modal.modes(physics, count=None)
    for kind, stiffness in (("vertical", EI), ("lateral", EI_lat)):
        exact = BETA_L**2 / (2 * np.pi * L**2) * np.sqrt(stiffness / mu)
        err = by_kind(md, kind, 3) / exact - 1
        assert np.all(np.abs(err) < 0.01), (kind, err)
    exact = (2 * np.arange(1, 4) - 1) / (4 * L) * np.sqrt(GJ / rho_ip)
    err = by_kind(md, "torsional", 3) / exact - 1
    assert np.all(np.abs(err) < 0.01), err
    assert set(md.kinds) <= {"vertical", "lateral", "torsional"}  # a straight cantilever's modes are uncoupled


def _cantilever_errors(elements: int) -> dict[str, np.ndarray]:
    """The uniform clamped cantilever with EI_lateral = EI: the first three in-plane and lateral frequencies' errors
    against Euler-Bernoulli (the two chains differ only in the lateral root hinge, `spatial.lateral_hinges`)."""
    L, EI, GJ, mu, rho_ip = 10.0, 2.0e9, 2.0e6, 100.0, 0.5
    text = SPATIAL_CANTILEVER.format(L=L, EI=EI, EI_lat=EI, GJ=GJ, mu=mu, rho_ip=rho_ip, elements=elements)
    md = modal.modes(BoomPhysics(parse_boom(tomllib.loads(text), source=text), gravity=False), count=None)
    exact = BETA_L**2 / (2 * np.pi * L**2) * np.sqrt(EI / mu)
    return {kind: by_kind(md, kind, 3) / exact - 1 for kind in ("vertical", "lateral")}


def test_lateral_chain_from_the_turret_converges_at_third_order():
    """The clamp is a midpoint-hinge chain's one second-order boundary (free and pinned ends and the uniform interior
    are fourth order): the in-plane chain (the planar model's) is +0.16 / +0.56 / +0.91 % stiff at 12 elements and
    +0.04 / +0.14 / +0.23 % at 24 (order 2.0). The lateral chain's first hinge at h/sqrt(6) with the piece-centre
    compliance partition (`spatial.lateral_hinges`) makes it -0.003 / -0.036 / -0.096 % and -0.0003 / -0.004 /
    -0.012 % (order 3.0 / 3.1 / 2.95)."""
    coarse, fine = _cantilever_errors(12), _cantilever_errors(24)
    order = np.log2(np.abs(coarse["lateral"] / fine["lateral"]))
    assert np.all(order > 2.7), (coarse, fine, order)
    assert np.all(np.abs(fine["lateral"]) < 0.2 * np.abs(fine["vertical"])), fine


def _undamped_against_the_fe(config: str, elements: int) -> tuple[np.ndarray, np.ndarray]:
    """boom40-spatial at ``elements`` per link (a 0.1 ms step: no torsion floor, so describe is the same at every
    count): the model's first 8 undamped frequencies (gravity off) against tests/fe3d_reference.py's at 16 elements per
    link fed its `describe`, and the FE's lateral kinetic-energy shares."""
    import fe3d_reference as fe3d

    data = spatial_data()
    data["simulation"]["timestep_s"] = 1e-4
    for link in data["links"]:
        link["elements"] = elements
    boom = parse_boom(data)
    f = modal.undamped_frequencies_hz(BoomPhysics(boom, config, gravity=False), 8)
    fe = fe3d.modes(json.loads(json.dumps(describe(boom, boom.angles(config)))), count=8, elements_per_link=16)
    return f / fe.frequencies_hz - 1, fe.shares[:, 1]


@pytest.mark.slow
@pytest.mark.parametrize("config", CONFIGS)
def test_lateral_modes_converge_at_second_order_against_the_3d_fe(config):
    """Undamped (the FE has no damping), the model's lateral modes among the first 8 converge to the independent 3D FE
    at second order or better in the elements per link: 3 -> 6 elements the error falls at least 3.5x (order 1.8) or
    below the FE's own 2e-4, and at the default 3 it is under 0.5 %. Measured at 3 elements: long-span +0.04 / +0.09
    / +0.13 / +0.36 %, high-reach +0.07 / +0.08 / +0.08 / +0.28 %, m-fold +0.09 / +0.07 / +0.02 / +0.19 % (before
    the root hinge at h/sqrt(6): up to +1.05 %, high-reach mode 8, whose root is nearly clamped: the slew axis is
    almost the boom's). `modes` reports the damped |lambda|: the slew drive's damper, 12x the stiffness-proportional
    beta k, adds +0.00 ... +0.35 % to the lateral modes whatever the elements (< 0.003 % with beta k; the
    comparison of tests/test_fe3d.py includes it)."""
    e3, lateral = _undamped_against_the_fe(config, 3)
    e6, _ = _undamped_against_the_fe(config, 6)
    lat = lateral > 0.99
    assert lat.sum() == 4, lateral
    assert np.all(np.abs(e3[lat]) < 0.005), e3
    assert np.all((np.abs(e6[lat]) <= np.abs(e3[lat]) / 3.5) | (np.abs(e6[lat]) < 2e-4)), (e3, e6)


def rigid_boom_data() -> dict:
    """boom40-spatial with every link 1000x stiffer in all three directions (its section tables, which would refuse
    the scaled EI, and the hot spots on them left out) and a 10 us step (the torsion floor, which scales with dt^2,
    stays below the links' own polar inertia)."""
    data = spatial_data()
    boom = parse_boom(copy.deepcopy(data))
    for link, sp in zip(data["links"], boom.spatial.links):
        link.pop("section")
        link["EI_Nm2"] *= 1000.0
        link["EI_lateral_Nm2"] = 1000.0 * sp.EI_lateral_Nm2
        link["GJ_Nm2"] = 1000.0 * sp.GJ_Nm2
        link["torsional_inertia_per_length_kgm"] = sp.torsional_inertia_per_length_kgm
    data.pop("hot_spots")
    data.pop("turret")
    data["simulation"]["timestep_s"] = 1e-5
    return data


def test_rigid_boom_on_the_slew_drive_matches_the_rigid_body_slew_mode():
    """Long-span: f = sqrt(k / (J_turret + sum m r^2 + sum I_zz)) / 2pi, the boom's inertia about the slew axis from
    the boom file alone (each link's uniform mass mu (b^3 - a^3)/3 between its ends a, b; the lumped masses and the
    cylinders' halves m r^2 plus their lateral inertias)."""
    boom = parse_boom(rigid_boom_data())
    for i in range(boom.n_links):
        assert spatial.link_torsional_inertia_kgm(boom, i) > spatial.torsion_inertia_floor_kgm(boom, i)
    physics = BoomPhysics(boom, "long-span", gravity=False)
    md = modal.modes(physics, count=None)
    starts = np.r_[0.0, np.cumsum([link.length_m for link in boom.links])]
    J = boom.spatial.slew.turret_inertia_kgm2
    J += sum(boom.link_mass_per_length_kg_m(i) * (starts[i + 1] ** 3 - starts[i] ** 3) / 3 for i in range(boom.n_links))
    for m in all_lumped_masses(boom):
        J += m.mass_kg * (starts[m.link - 1] + m.position_m) ** 2 + boom.spatial.lumped_inertias(m.name)[0]
    exact = np.sqrt(boom.spatial.slew.stiffness_Nm_per_rad / J) / (2 * np.pi)
    f = by_kind(md, "lateral", 1)[0]
    assert abs(f / exact - 1) < 0.01, (f, exact)
    assert 0.3 <= exact <= 0.6  # boom40-spatial's drive: the rigid slew mode in the intended band


@pytest.mark.parametrize("config", CONFIGS)
def test_the_planar_models_vertical_frequencies_are_unchanged_in_the_spatial_model(boom40, config):
    planar = modal.modes(BoomPhysics(boom40, config), 5)
    md = modal.modes(BoomPhysics(load_boom("boom40-spatial"), config), 16)
    f = by_kind(md, "vertical", 5)
    err = f / planar.frequencies_hz - 1
    assert np.all(np.abs(err) < 0.005), err
    zeta = [z for z, k in zip(md.damping_ratios, md.kinds) if k == "vertical"][:5]
    assert np.allclose(zeta, planar.damping_ratios, rtol=0.005)
    assert md.kinds[0] == "lateral" and planar.kinds == ("vertical",) * 5


# ----------------------------------------------------------------------------------------
# Stability at the 1 ms step


@pytest.mark.parametrize("config", CONFIGS)
def test_spatial_step_map_is_stable_at_the_default_step(config):
    rho = modal.spectral_radius(BoomPhysics(load_boom("boom40-spatial"), config))
    assert rho < 1.0, rho


def test_undamped_spatial_step_map_is_stable_too():
    boom = parse_boom(undamped(spatial_data()))
    for i in range(boom.n_links):  # boom40-spatial's own polar inertias, not the floor
        assert spatial.link_torsional_inertia_kgm(boom, i) > spatial.torsion_inertia_floor_kgm(boom, i)
    rho = modal.spectral_radius(BoomPhysics(boom, "long-span"))
    assert rho <= 1.0 + 1e-7, rho


def test_torsional_inertia_floor_keeps_a_light_boom_stable(monkeypatch):
    """Links of 0.5 kg m polar inertia and the pipe on the axis: torsion chains near 2 kHz, unstable at 1 ms without
    the floor (explicit stiffness); the floor raises the inertia to 4 GJ dt^2 / (h 1.8)^2 and the step is stable."""
    data = undamped(spatial_data())
    data["pipeline"]["offset_m"] = 0.0
    for link in data["links"]:
        link["torsional_inertia_per_length_kgm"] = 0.5
    boom = parse_boom(copy.deepcopy(data))
    floors = [spatial.torsion_inertia_floor_kgm(boom, i) for i in range(boom.n_links)]
    assert all(spatial.link_torsional_inertia_kgm(boom, i) == floors[i] > 0.5 for i in range(boom.n_links))
    assert modal.spectral_radius(BoomPhysics(boom, "long-span")) <= 1.0 + 1e-7
    monkeypatch.setattr(spatial, "OMEGA_DT_MAX", 1e9)  # no floor
    assert spatial.link_torsional_inertia_kgm(boom, 0) == 0.5
    assert modal.spectral_radius(BoomPhysics(boom, "long-span")) > 1.01


# ----------------------------------------------------------------------------------------
# The boom file, the model and describe


def test_planar_is_the_default_and_boom40_has_no_spatial_dofs(boom40):
    assert boom40.planar
    physics = BoomPhysics(boom40, "long-span")
    names = [physics.model.joint(j).name for j in range(physics.model.njnt)]
    assert not any(n.endswith(("_lateral", "_torsion")) or n in ("slew", "base_roll", "base_pitch") for n in names)
    desc = describe(boom40, boom40.angles())
    assert "GJ_Nm2" not in desc["links"][0] and "rot_inertia_torsion_kgm2" not in desc["lumped_masses"][0]
    assert desc["slew"] is None and desc["base"]["roll_stiffness_Nm_per_rad"] is None


def test_spatial_model_structure_and_describe():
    boom = load_boom("boom40-spatial")
    physics = BoomPhysics(boom, "long-span")
    m = physics.model
    names = {m.joint(j).name for j in range(m.njnt)}
    assert {"slew", "link3_flex02", "link3_flex02_lateral", "link3_flex02_torsion"} <= names
    assert m.nv == 1 + 5 + 5 * 3 * 3  # slew, main joints, three hinges per element point
    k = m.jnt_stiffness[m.joint("link3_flex02_torsion").id]
    assert k == pytest.approx(boom.spatial.links[2].GJ_Nm2 / (8.0 / 3))
    assert m.actuator("slew").gainprm[0] == boom.spatial.slew.stiffness_Nm_per_rad
    assert physics.slew_angle_rad() == pytest.approx(0.0, abs=1e-9)
    desc = json.loads(json.dumps(describe(boom, boom.angles())))
    link = desc["links"][0]
    assert link["GJ_Nm2"] == boom.spatial.links[0].GJ_Nm2 and link["EI_lateral_Nm2"] > 0
    assert link["torsional_inertia_per_length_kgm"] == pytest.approx(
        boom.spatial.links[0].torsional_inertia_per_length_kgm + boom.pipeline.mass_per_length_kg_m * 0.45**2)
    assert desc["lumped_masses"][0]["rot_inertia_torsion_kgm2"] == 0.5 * desc["lumped_masses"][0]["rot_inertia_kgm2"]
    assert desc["slew"]["stiffness_Nm_per_rad"] == 3.0e7 and desc["slew"]["angle_rad"] == 0.0
    assert desc["base"] == {"roll_stiffness_Nm_per_rad": None, "pitch_stiffness_Nm_per_rad": None, "pivot_height_m": 0.0}


def test_spatial_mjcf_prints_the_model_it_builds():
    """`boompump generate`'s MJCF of boom40-spatial compiles to the model `build_model` makes (the turret's inertia
    and every joint's stiffness and point to the file's 6 digits), link 1's first lateral hinge at h/sqrt(6)."""
    import mujoco

    from boompump.boom.generate import model_xml
    from boompump.boom.mjcf import build_model

    boom = load_boom("boom40-spatial")
    printed, built = mujoco.MjModel.from_xml_string(model_xml(boom)), build_model(boom)
    assert printed.nkey == 3 and printed.nv == built.nv
    turret = built.body("turret").id
    assert np.allclose(printed.body_inertia[turret], [1250.0, 1250.0, 2500.0], rtol=1e-6)
    assert np.allclose(printed.body_inertia, built.body_inertia, rtol=1e-5)
    assert np.allclose(printed.jnt_stiffness, built.jnt_stiffness, rtol=1e-5)
    h = boom.links[0].length_m / boom.links[0].elements
    for m in (printed, built):
        assert m.jnt_pos[m.joint("link1_flex01_lateral").id][0] == pytest.approx((6**-0.5 - 0.5) * h, rel=1e-5)
        assert not m.jnt_pos[m.joint("link1_flex03_lateral").id].any()


def test_box_section_derivation():
    """Link 1 of boom40: I_lat and Bredt's J of the 800 x 450 mm box by hand, with E/2.6 and EI's calibration."""
    boom = load_boom("boom40-spatial")
    s = boom.sections.links[0]
    h, b, tf, tw = 0.80, 0.45, 0.0337, 0.010
    i_lat = (h * b**3 - (h - 2 * tf) * (b - 2 * tw) ** 3) / 12
    j = 4 * ((b - tw) * (h - tf)) ** 2 / (2 * (b - tw) / tf + 2 * (h - tf) / tw)
    c = boom.links[0].EI_Nm2 / s.EI_Nm2
    assert boom.spatial.links[0].EI_lateral_Nm2 == pytest.approx(c * 210e9 * i_lat, rel=1e-12)
    assert boom.spatial.links[0].GJ_Nm2 == pytest.approx(c * 210e9 / 2.6 * j, rel=1e-12)


def test_base_compliance_adds_roll_and_pitch_and_lowers_the_first_vertical_mode():
    data = spatial_data()
    data["base"] = {"roll_stiffness_Nm_per_rad": 3.0e8, "pitch_stiffness_Nm_per_rad": 3.0e8}
    boom = parse_boom(data)
    physics = BoomPhysics(boom, "long-span")
    names = {physics.model.joint(j).name for j in range(physics.model.njnt)}
    assert {"base_roll", "base_pitch"} <= names
    md = modal.modes(physics, 8)
    assert by_kind(md, "vertical", 1)[0] < 0.47 * 0.99
    assert modal.spectral_radius(physics) < 1.0
    assert describe(boom, boom.angles())["base"]["pitch_stiffness_Nm_per_rad"] == 3.0e8


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(planar=1), r"^planar: must be true or false"),
    (lambda d: d["slew"].update(stiffness_Nm_per_rad=-1.0), r"^slew\.stiffness_Nm_per_rad: must be a positive number"),
    (lambda d: d["slew"].update(angle_limits_deg=[10.0, 20.0]), r"^slew\.angle_limits_deg: must be"),
    (lambda d: d["slew"].pop("max_rate_deg_s"), r"^slew\.max_rate_deg_s: missing"),
    (lambda d: d["slew"].update(torque=1.0), r"^slew\.torque: unknown key"),
    (lambda d: d.update(base={"roll_stiffness_Nm_per_rad": 0.0}), r"^base\.roll_stiffness_Nm_per_rad: must be"),
    (lambda d: d["links"][0].update(GJ_Nm2=-5.0), r"^links\[0\]\.GJ_Nm2: must be a positive number"),
    (lambda d: d["links"][1].pop("section"), r"^links\[1\]\.EI_lateral_Nm2: missing; a spatial boom"),
    (lambda d: d["pipeline"].update(lateral_offset_m=9.0), r"^pipeline\.lateral_offset_m: must be a number in"),
    (lambda d: d["lumped_masses"][0].update(rot_inertia_torsion_kgm2=-1.0),
     r"^lumped_masses\[0\]\.rot_inertia_torsion_kgm2: must be a non-negative number"),
    (lambda d: d.update(planar=True), r"^slew: only for a spatial boom"),
])
def test_spatial_keys_are_validated_at_the_edge(change, message):
    data = spatial_data()
    if "section" in message or "EI_lateral" in message:
        data.pop("hot_spots")
    change(data)
    with pytest.raises(InputError, match=message):
        parse_boom(data)


def test_spatial_boom_steps_a_slew_command_and_conserves_energy_undamped():
    """BoomPhysics steps the spatial model: a 1 deg slew command swings the tip sideways (the rigid 40 m x 1 deg =
    0.70 m with a step's overshoot: 1.56 m, the flexible modes adding up) with no MuJoCo warning; undamped and without gravity, random elastic velocities
    keep the total energy (kinetic, hinge springs, oil columns, slew spring) within 0.5 % over 5 s."""
    physics = BoomPhysics(load_boom("boom40-spatial"), "long-span")
    physics.data.ctrl[physics.slew_actuator] = np.radians(1.0)
    lateral = []
    for _ in range(30):
        physics.step(100)
        lateral.append(physics.data.site_xpos[physics.tip_site(5)][1])
    assert 40.0 * np.radians(1.0) < max(lateral) < 3 * 40.0 * np.radians(1.0), max(lateral)
    assert not any(w.number for w in physics.data.warning)
    physics = BoomPhysics(parse_boom(undamped(spatial_data())), "long-span", gravity=False)
    physics.data.qvel[physics.flex_dofs] = np.random.default_rng(0).normal(0.0, 1e-3, len(physics.flex_dofs))
    e0 = physics.total_energy_j()
    drift = []
    for _ in range(10):
        physics.step(500)
        drift.append(physics.total_energy_j() / e0 - 1)
    assert np.max(np.abs(drift)) < 0.005, drift
