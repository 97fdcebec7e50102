"""The boom against analytic and independent references (issue 2, 'What it must show' 1-3)."""

import json

import numpy as np
import pytest

from boomfiles import boom40_data, boom40_with, cantilever
from boompump.boom import modal
from boompump.boom.boomfile import DEFAULT_ELEMENTS
from boompump.boom.describe import describe
from boompump.boom.physics import BoomPhysics
import fe_reference

BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382])


def test_cantilever_matches_euler_bernoulli_frequencies():
    L, EI, mu = 10.0, 2.0e9, 100.0
    boom = cantilever(L, EI, mu)  # no `elements` key: the default discretization
    assert boom.links[0].elements == DEFAULT_ELEMENTS
    physics = BoomPhysics(boom, gravity=False)
    f = modal.undamped_frequencies_hz(physics, 3)
    exact = BETA_L**2 / (2 * np.pi * L**2) * np.sqrt(EI / mu)
    err = f / exact - 1
    assert np.all(np.abs(err) < 0.01), err


def test_cantilever_converges_second_order():
    L, EI, mu = 10.0, 2.0e9, 100.0
    exact = BETA_L[0] ** 2 / (2 * np.pi * L**2) * np.sqrt(EI / mu)
    e = [modal.undamped_frequencies_hz(BoomPhysics(cantilever(L, EI, mu, n), gravity=False), 1)[0] / exact - 1 for n in (8, 16)]
    order = np.log2(abs(e[0]) / abs(e[1]))
    assert 1.8 < order < 2.2, (e, order)


def test_cantilever_static_tip_deflection_under_self_weight():
    L, EI, mu = 10.0, 2.0e9, 100.0
    physics = BoomPhysics(cantilever(L, EI, mu))
    tip_z = physics.tip_position_m(1)[1]
    q = mu * 9.81
    exact = q * L**4 / (8 * EI)
    assert abs(-tip_z / exact - 1) < 0.01, (-tip_z, exact)


def test_long_span_first_frequency_is_the_papers_047_hz(boom40):
    physics = BoomPhysics(boom40, "long-span")
    f1 = modal.modes(physics, 1).frequencies_hz[0]
    assert abs(f1 / 0.47 - 1) < 0.02, f1


@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
def test_default_discretization_converged(config):
    coarse = modal.undamped_frequencies_hz(BoomPhysics(boom40_with(), config), 4)
    n = boom40_with().links[0].elements
    fine = modal.undamped_frequencies_hz(BoomPhysics(boom40_with(elements=4 * n), config), 4)
    assert np.all(np.abs(coarse / fine - 1) < 0.01), coarse / fine - 1


@pytest.mark.parametrize("config", ["long-span", "high-reach", "m-fold"])
@pytest.mark.parametrize("filled", [True, False])
def test_describe_rebuilds_the_model_in_an_independent_fe_code(boom40, config, filled):
    """`describe` is complete: a separate Hermite-beam FE code gives the MuJoCo model's frequencies (gravity off).

    The FE is fed from the boom file's raw data (models/boom40.toml read with tomllib, the formulas of
    docs/boom-file.md: `fe_reference.description_from_boom_file`), not from boompump's helpers, so a fault the
    builder and `describe` share (masses, lumped halves of the cylinders, the oil columns' k_oil r²) is caught;
    and `describe` must report exactly that data. First 5 frequencies: at the default 3 elements per link within
    1 % (measured -0.05 ... +0.96 %, the chain's second-order discretization error, largest on mode 5); at 4x the
    elements, where that error is 16x smaller, modes 2-5 within 0.1 % (measured <= 0.06 %) and mode 1 within
    0.25 % (measured -0.16 ... +0.09 %: an offset between the two models that stays at 48 elements). A 2 %
    softer elastic hinge moves modes 2-5 of the fine chain by -0.3 ... -0.5 %; masses x1.10 move all by -2 ... -3 %."""
    data = boom40_data()
    boom = boom40.with_pipe(filled)
    desc = json.loads(json.dumps(describe(boom, boom.angles(config))))
    # the chamber pressures follow the cylinders' static forces: the elastic equilibrium's, as describe reports them,
    # within 1 % of each cylinder's rating of the FE's own rigid-body statics (measured <= 0.8 %: the links' sag)
    forces = [j.get("static_force_n", 0.0) for j in desc["joints"]]
    rigid = fe_reference.rigid_cylinder_forces_n(fe_reference.description_from_boom_file(data, config, filled), data)
    for f, r, joint in zip(forces, rigid, data["joints"]):
        assert abs(f - r) < 0.01 * joint["cylinder"]["max_force_n"], (f, r)
    raw = fe_reference.description_from_boom_file(data, config, filled, cylinder_forces_n=forces)
    fe = fe_reference.frequencies_hz(raw, elements_per_link=24, count=5)
    mj = modal.undamped_frequencies_hz(BoomPhysics(boom, config, gravity=False), 5)
    assert np.all(np.abs(mj / fe - 1) < 0.01), mj / fe - 1
    n = boom.links[0].elements
    fine_boom = boom40_with(elements=4 * n).with_pipe(filled)
    err = modal.undamped_frequencies_hz(BoomPhysics(fine_boom, config, gravity=False), 5) / fe - 1
    assert abs(err[0]) < 0.0025 and np.all(np.abs(err[1:]) < 0.001), err
    # describe (what `boompump describe --json` prints) reports exactly the file's mechanics
    for got, want in zip(desc["links"], raw["links"], strict=True):
        for key, value in want.items():
            assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-12), (got["name"], key)
    for got, want in zip(desc["joints"], raw["joints"], strict=True):
        assert got["clamped"] == want["clamped"]
        assert got["rotational_stiffness_Nm_per_rad"] == pytest.approx(want["rotational_stiffness_Nm_per_rad"],
                                                                       rel=1e-12), got["name"]
    key = lambda m: (m["link"], m["position_m"], m["mass_kg"], m["rot_inertia_kgm2"])  # noqa: E731
    got, want = sorted(map(key, desc["lumped_masses"])), sorted(map(key, raw["lumped_masses"]))
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert g == pytest.approx(w, rel=1e-12, abs=1e-12)


def test_gravity_geometric_stiffness_lowers_high_reach_frequency(boom40):
    """Standing near vertical, gravity softens the boom (an inverted pendulum effect): f1 with gravity < without."""
    with_g = modal.undamped_frequencies_hz(BoomPhysics(boom40, "high-reach"), 1)[0]
    without = modal.undamped_frequencies_hz(BoomPhysics(boom40, "high-reach", gravity=False), 1)[0]
    assert with_g < without


def test_empty_pipe_raises_frequencies(boom40):
    full = modal.modes(BoomPhysics(boom40, "long-span"), 3).frequencies_hz
    empty = modal.modes(BoomPhysics(boom40.with_pipe(False), "long-span"), 3).frequencies_hz
    assert np.all(empty > full)


def test_locked_cylinder_stiffness_single_joint():
    """One stiff link on one cylinder: f = sqrt(k_oil r^2 / J_root)/2pi (joint stiffness analytic: k_oil from the
    chambers' pressures that hold the link's weight moment mu L g (L/2) cos(theta) / r, eqs. 2-4 of chambers.py)."""
    from boomfiles import boom40_data
    from boompump.boom.boomfile import parse_boom
    from boompump.boom import chambers, cylinders

    data = boom40_data()
    data["links"] = [dict(data["links"][0], EI_Nm2=1e13, elements=2)]
    del data["links"][0]["section"], data["hot_spots"]  # a rigid link: no box section matches its EI
    data["joints"] = [dict(data["joints"][0], damper_Nms_per_rad=0.0)]
    data["joints"][0]["cylinder"] = dict(data["joints"][0]["cylinder"], mass_kg=0.0)
    data["lumped_masses"] = []
    data["configurations"] = {"flat": [0.0], "up": [45.0]}
    data["default_config"] = "flat"
    data["damping"] = {"alpha_per_s": 0.0, "beta_s": 0.0}
    boom = parse_boom(data)
    for name, th in (("flat", 0.0), ("up", np.pi / 4)):
        physics = BoomPhysics(boom, name, gravity=False)
        f = modal.undamped_frequencies_hz(physics)[0]
        link = boom.links[0]
        J = boom.link_mass_per_length_kg_m(0) * link.length_m**3 / 3
        cyl = boom.joints[0].cylinder
        r = cylinders.lever_arm_m(cyl, th)
        force = boom.link_mass_per_length_kg_m(0) * link.length_m * 9.81 * 0.5 * link.length_m * np.cos(th) / r
        k = chambers.locked_stiffness_n_per_m(cyl, boom.hydraulics, cylinders.stroke_m(cyl, th), force) * r**2
        assert abs(f / (np.sqrt(k / J) / (2 * np.pi)) - 1) < 1e-3
