"""The independent 3D frame FE of issue 16 (tests/fe3d_reference.py): analytic checks of the FE itself, its reduction
to the planar FE (tests/fe_reference.py), and the comparison with the spatial boom model (models/boom40-spatial.toml)
that issue 16's truth test asks for ("fed only `describe --json`, the first 8 frequencies within 1 %")."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import fe3d_reference as fe3d
import fe_reference

BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382])
CONFIGS = ["long-span", "high-reach", "m-fold"]
REPO = Path(__file__).resolve().parent.parent
SPATIAL = REPO / "models" / "boom40-spatial.toml"


def _cli(*argv) -> dict:
    proc = subprocess.run([sys.executable, "-m", "boompump", *argv, "--json"], capture_output=True, text=True,
                          timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@lru_cache(maxsize=None)
def _describe(boom: str, config: str) -> str:
    return json.dumps(_cli("describe", "--boom", boom, "--config", config))


def describe(boom: str, config: str) -> dict:
    return json.loads(_describe(boom, config))


def _beam(L=10.0, EI=2.0e9, EI_lat=5.0e9, GJ=1.0e9, mu=100.0, rho_ip=10.0, angle=0.0, slew=None, base=None,
          joint_stiffness=None, lumped=()):
    """A one-link description in describe's keys: clamped at the pivot unless ``joint_stiffness`` is given."""
    desc = {
        "base_height_m": 0.0,
        "links": [{"length_m": L, "EI_Nm2": EI, "EI_lateral_Nm2": EI_lat, "GJ_Nm2": GJ, "mass_per_length_kg_m": mu,
                   "torsional_inertia_per_length_kgm": rho_ip, "elements": 3, "angle_rad": angle}],
        "joints": [{"clamped": joint_stiffness is None,
                    "rotational_stiffness_Nm_per_rad": math.inf if joint_stiffness is None else joint_stiffness}],
        "lumped_masses": list(lumped),
        "slew": slew if slew is not None else {"stiffness_Nm_per_rad": None, "turret_inertia_kgm2": 0.0,
                                               "angle_rad": 0.0},
        "base": base if base is not None else {"roll_stiffness_Nm_per_rad": None, "pitch_stiffness_Nm_per_rad": None},
    }
    return desc


def _by_kind(modes: fe3d.Modes, share: float = 0.999) -> dict[str, np.ndarray]:
    return {kind: modes.frequencies_hz[modes.shares[:, k] > share] for k, kind in enumerate(fe3d.KINDS)}


# ---------------------------------------------------------------------------------------------- analytic checks


@pytest.mark.parametrize("angle, slew_angle", [(0.0, 0.0), (0.5, 0.7)])
def test_cantilever_bending_both_planes_and_torsion_match_the_analytic_values(angle, slew_angle):
    """A uniform clamped beam, 40 elements, at any in-plane angle and slew angle (the element frames): in-plane
    (EI), lateral (EI_lateral) bending against Euler-Bernoulli, torsion against (2n-1)/(4L) sqrt(GJ/(rho Ip)), the
    first three of each within 0.5 % (measured: bending < 1e-6, torsion +0.02 / +0.14 / +0.40 %, the linear
    torsion elements' (k h)^2/24); each mode pure (share > 0.999) in its kind: the frames keep the planes apart."""
    L, EI, EI_lat, GJ, mu, rho_ip = 10.0, 2.0e9, 5.0e9, 1.0e9, 100.0, 10.0
    desc = _beam(L, EI, EI_lat, GJ, mu, rho_ip, angle=angle,
                 slew={"stiffness_Nm_per_rad": None, "turret_inertia_kgm2": 0.0, "angle_rad": slew_angle})
    found = _by_kind(fe3d.modes(desc, count=12, elements_per_link=40))
    exact = {
        "vertical": BETA_L**2 / (2 * np.pi * L**2) * np.sqrt(EI / mu),
        "lateral": BETA_L**2 / (2 * np.pi * L**2) * np.sqrt(EI_lat / mu),
        "torsional": (2 * np.arange(1, 4) - 1) / (4 * L) * np.sqrt(GJ / rho_ip),
    }
    for kind, f in exact.items():
        assert len(found[kind]) >= 3, (kind, found)
        err = found[kind][:3] / f - 1
        assert np.all(np.abs(err) < 0.005), (kind, err)


def _cantilever_errors(kind: str, mode: int, elements: tuple[int, ...]) -> np.ndarray:
    L, EI, EI_lat, GJ, mu, rho_ip = 10.0, 2.0e9, 5.0e9, 1.0e9, 100.0, 10.0
    exact = {"vertical": BETA_L[mode] ** 2 / (2 * np.pi * L**2) * np.sqrt(EI / mu),
             "lateral": BETA_L[mode] ** 2 / (2 * np.pi * L**2) * np.sqrt(EI_lat / mu),
             "torsional": (2 * mode + 1) / (4 * L) * np.sqrt(GJ / rho_ip)}[kind]
    errs = []
    for n in elements:
        found = _by_kind(fe3d.modes(_beam(L, EI, EI_lat, GJ, mu, rho_ip, angle=0.3), count=18, elements_per_link=n))
        errs.append(found[kind][mode] / exact - 1)
    return np.array(errs)


@pytest.mark.parametrize("kind, mode, elements, lowest", [
    # Hermite cubics, consistent mass: frequency error ~ h^4 (measured order 3.87, errors 1.2e-3 -> 8.0e-5)
    ("vertical", 1, (4, 8), 3.5),
    ("lateral", 2, (8, 16), 3.5),  # (measured 3.94: 6.1e-4 -> 4.0e-5)
    ("torsional", 0, (4, 8), 1.8),  # linear elements, consistent mass: ~ h^2 (measured 2.00: 6.4e-3 -> 1.6e-3)
])
def test_cantilever_converges_at_second_order_or_better(kind, mode, elements, lowest):
    """The FE's own discretization error against the analytic values: positive (consistent mass, an upper bound)
    and falling at least as h^2 (bending h^4) when the elements are doubled."""
    e = _cantilever_errors(kind, mode, elements)
    assert np.all(e > 0), e
    order = math.log2(e[0] / e[1])
    assert order > lowest, (e, order)


@pytest.mark.parametrize("angle, slew_angle", [(0.0, 0.0), (0.6, 1.1)])
def test_rigid_boom_on_the_slew_spring(angle, slew_angle):
    """A rigid (1e13 N m2) link at an in-plane angle on the slew spring: f = sqrt(k / J)/2pi with J = J_turret +
    mu (L cos a)^3 / (3 cos a) + m_tip (L cos a)^2 + J_lat cos^2 a + J_tor sin^2 a (the tip mass's inertias about the
    link's vertical e3 and its axis e1, projected on world z; its pivot-axis inertia adds nothing), within 0.5 %
    (measured < 1e-5)."""
    L, mu, J_t, k = 10.0, 100.0, 5000.0, 1.0e6
    tip = {"link": 1, "position_m": L, "mass_kg": 200.0, "rot_inertia_kgm2": 900.0,
           "rot_inertia_lateral_kgm2": 300.0, "rot_inertia_torsion_kgm2": 150.0}
    desc = _beam(L, 1e13, 1e13, 1e13, mu, 10.0, angle=angle, lumped=[tip],
                 slew={"stiffness_Nm_per_rad": k, "turret_inertia_kgm2": J_t, "angle_rad": slew_angle})
    c, s = math.cos(angle), math.sin(angle)
    J = J_t + mu * L**3 * c**2 / 3 + tip["mass_kg"] * (L * c) ** 2 + 300.0 * c**2 + 150.0 * s**2
    modes = fe3d.modes(desc, count=1, elements_per_link=4)
    exact = math.sqrt(k / J) / (2 * np.pi)
    assert abs(modes.frequencies_hz[0] / exact - 1) < 0.005, (modes.frequencies_hz[0], exact)
    assert modes.shares[0, 1] > 0.99, modes.shares[0]  # the turret and the link's sway: lateral


@pytest.mark.parametrize("depth", [0.0, 2.0])
@pytest.mark.parametrize("axis, slew_angle", [("pitch", 0.0), ("roll", 0.5 * math.pi), ("roll", 0.0)])
def test_rigid_boom_on_the_base_springs(axis, slew_angle, depth):
    """A rigid horizontal link on one base spring about an axis a depth d below the pivot: pitch at slew 0, and roll
    at slew 90 deg, tilt the boom in its plane, J = mu (L^3/3 + L d^2) + m (L^2 + d^2) + J_pivot; roll at slew 0
    twists it about its axis, J = (rho Ip + mu d^2) L + m d^2 + J_tor. f = sqrt(k/J)/2pi within 0.5 %."""
    L, mu, rho_ip, m, k = 10.0, 100.0, 10.0, 200.0, 1.0e7
    tip = {"link": 1, "position_m": L, "mass_kg": m, "rot_inertia_kgm2": 900.0,
           "rot_inertia_lateral_kgm2": 300.0, "rot_inertia_torsion_kgm2": 150.0}
    base = {"roll_stiffness_Nm_per_rad": k if axis == "roll" else None,
            "pitch_stiffness_Nm_per_rad": k if axis == "pitch" else None}
    desc = _beam(L, 1e13, 1e13, 1e13, mu, rho_ip, lumped=[tip], base=base,
                 slew={"stiffness_Nm_per_rad": None, "turret_inertia_kgm2": 0.0, "angle_rad": slew_angle})
    tilts = abs(math.cos(slew_angle)) < 0.5 if axis == "roll" else True
    if tilts:
        J = mu * (L**3 / 3 + L * depth**2) + m * (L**2 + depth**2) + 900.0
    else:
        J = (rho_ip + mu * depth**2) * L + m * depth**2 + 150.0
    f = fe3d.frequencies_hz(desc, count=1, elements_per_link=4, base_centre_depth_m=depth)[0]
    exact = math.sqrt(k / J) / (2 * np.pi)
    assert abs(f / exact - 1) < 0.005, (f, exact)


def test_a_joint_hinges_about_the_pivot_axis_only():
    """A link on a joint spring (not clamped), rigid otherwise: one mode on the spring about the pivot axis,
    sqrt(k / (mu L^3/3))/2pi, in-plane; lateral and torsion stay rigid (the hinge's other 5 dofs)."""
    L, mu, k = 10.0, 100.0, 1.0e6
    desc = _beam(L, 1e13, 1e13, 1e13, mu, 10.0, angle=0.4, joint_stiffness=k,
                 slew={"stiffness_Nm_per_rad": None, "turret_inertia_kgm2": 0.0, "angle_rad": 0.9})
    modes = fe3d.modes(desc, count=2, elements_per_link=4)
    exact = math.sqrt(k / (mu * L**3 / 3)) / (2 * np.pi)
    assert abs(modes.frequencies_hz[0] / exact - 1) < 0.005
    assert modes.shares[0, 0] > 0.999 and modes.frequencies_hz[1] > 100 * exact


def test_base_pitch_and_joint_0_in_series_about_the_pivot():
    """Base pitch about the pivot itself (depth 0) and joint 0's spring turn the boom about the same axis with nothing
    between them (a massless combination of dofs, condensed): one spring 1/(1/k_pitch + 1/k_joint)."""
    L, mu, kp, kj = 10.0, 100.0, 3.0e6, 1.0e6
    desc = _beam(L, 1e13, 1e13, 1e13, mu, 10.0, joint_stiffness=kj,
                 base={"roll_stiffness_Nm_per_rad": None, "pitch_stiffness_Nm_per_rad": kp})
    f = fe3d.frequencies_hz(desc, count=1, elements_per_link=4, base_centre_depth_m=0.0)[0]
    exact = math.sqrt(1.0 / (1.0 / kp + 1.0 / kj) / (mu * L**3 / 3)) / (2 * np.pi)
    assert abs(f / exact - 1) < 0.005, (f, exact)


# -------------------------------------------------------------------------------- reduction to the planar FE


def _spatial_keys(desc: dict, lateral: float, torsion: float, slew_k) -> dict:
    """The planar description with the spatial keys added: EI_lateral = lateral x EI, GJ = torsion x EI, rho Ip =
    0.01 mu (m^2), lumped masses' lateral and torsional inertias, a slew spring and a compliant base roll (both out of
    the boom plane at slew 0)."""
    desc = copy.deepcopy(desc)
    for link in desc["links"]:
        link["EI_lateral_Nm2"] = lateral * link["EI_Nm2"]
        link["GJ_Nm2"] = torsion * link["EI_Nm2"]
        link["torsional_inertia_per_length_kgm"] = 0.01 * link["mass_per_length_kg_m"]
    for m in desc["lumped_masses"]:
        m["rot_inertia_lateral_kgm2"] = m["rot_inertia_kgm2"] + 10.0
        m["rot_inertia_torsion_kgm2"] = 0.5 * m["rot_inertia_kgm2"] + 1.0
    desc["slew"] = {"stiffness_Nm_per_rad": slew_k, "turret_inertia_kgm2": 2.0e4, "angle_rad": 0.0}
    desc["base"] = {"roll_stiffness_Nm_per_rad": None if slew_k is None else 3.0e9, "pitch_stiffness_Nm_per_rad": None}
    return desc


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("variant", ["planar keys absent", "out-of-plane very stiff", "out-of-plane realistic"])
def test_reduces_to_the_planar_fe(config, variant):
    """boom40's describe --json: the 3D FE's in-plane frequencies equal fe_reference's (the same nodes: 8 elements per
    link and the lumped masses') within 0.1 %, the first 8 (measured <= 1.3e-4 on mode 1, fe_reference's own
    numerical error: its eigh subset driver, see fe3d_reference._lowest_modes; modes 2-8 <= 2.4e-5, asserted
    < 1e-4). Three ways: the planar keys absent (the out-of-plane dofs removed); lateral and torsion 1e5 x stiffer
    than in-plane bending, slew and base rigid (the first 8 modes are then all in-plane); realistic lateral
    (EI_lat = 2 EI), torsion, slew and base-roll springs, the in-plane modes picked by their kinetic-energy share
    (> 0.999), which the boom's plane of symmetry decouples exactly."""
    desc = describe("boom40", config)
    planar = fe_reference.frequencies_hz(desc, elements_per_link=8, count=8)
    if variant == "planar keys absent":
        modes = fe3d.modes(desc, count=8)
        f = modes.frequencies_hz
    elif variant == "out-of-plane very stiff":
        modes = fe3d.modes(_spatial_keys(desc, 1e5, 1e5, None), count=8)
        f = modes.frequencies_hz
    else:
        modes = fe3d.modes(_spatial_keys(desc, 2.0, 0.5, 5.0e8), count=30)
        assert modes.shares[:, 1:].max() > 0.5  # lateral and torsional modes are among them
        f = modes.frequencies_hz[modes.shares[:, 0] > 0.999][:8]
    assert len(f) == 8
    err = f / planar - 1
    assert np.all(np.abs(err) < 0.001), err
    assert np.abs(err[1:]).max() < 1e-4, err


# ------------------------------------------------------------------------------------ against the spatial model

# the [base] that models/boom40-spatial.toml gives in a comment: roll and pitch ~3e8 N m/rad about ground level
BASE = "\n[base]\nroll_stiffness_Nm_per_rad = 3.0e8\npitch_stiffness_Nm_per_rad = 3.0e8\n"


@pytest.mark.skipif(not SPATIAL.exists(), reason="models/boom40-spatial.toml (issue 16's spatial boom) does not exist "
                                                 "yet: nothing to compare the 3D FE with")
@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("base", ["rigid", "compliant"])
def test_spatial_model_matches_the_independent_3d_fe(config, base, tmp_path, request):
    """Issue 16, 'What it must show' 1: the 3D FE fed only `describe --json` of the spatial boom reproduces the
    model's first 8 frequencies (gravity off: `modes --no-gravity --json`) within 1 %: models/boom40-spatial.toml as
    it is (chassis rigid), and with its commented-out [base] (roll and pitch 3e8 N m/rad about ground level) added.

    The FE at 16 elements per link; its own convergence checked here: 8 against 16 elements per link within 1e-4
    (measured <= 2.1e-5). The model's chain has describe's `elements` per link (3): its discretization error is what
    this measures, all positive (the chain stiffer). First measured (the spatial model as of commit f5e0abf plus its
    author's work in progress), rigid base: long-span +0.08 ... +0.86 %, high-reach +0.06 ... +1.22 %, m-fold
    +0.09 ... +1.06 %, the largest on mode 8 (lateral): the two fail; compliant base: +0.08 ... +0.78 / +0.06 ...
    +0.70 / +0.08 ... +0.61 %. The same boom file at 6 elements per link: rigid <= 0.39 / 0.38 / 0.45 %, compliant
    <= 0.34 / 0.19 / 0.14 % (the lateral modes converge at order ~1.1-1.9 in the elements, the vertical ones ~2).
    Where the model gives each mode a kind, a mode the FE finds pure (one share > 0.95) must have that kind or
    'mixed' (measured: the 8 kinds agree in all six cases)."""
    if base == "rigid" and config in ("high-reach", "m-fold"):
        request.node.add_marker(pytest.mark.xfail(strict=True, reason=(
            "the 3-element chain's lateral mode 8 is 1.06-1.22 % stiff against the FE (lateral modes converge at order "
            "~1.1-1.9 in the elements); 6 elements per link meet 1 % everywhere but make the undamped torsion chain "
            "unstable at the 1 ms step (tests/test_spatial.py): issue 16, open")))
    boom = SPATIAL
    if base == "compliant":
        text = SPATIAL.read_text()
        assert "\n[base]" not in text, "the spatial boom file has a [base] table now: revisit this test"
        boom = tmp_path / "boom40-spatial-base.toml"
        boom.write_text(text + BASE)
    desc = describe(str(boom), config)
    assert not fe3d.is_planar(desc), "the spatial boom's describe lacks EI_lateral_Nm2 / GJ_Nm2"
    if base == "compliant":
        assert desc["base"]["roll_stiffness_Nm_per_rad"] == desc["base"]["pitch_stiffness_Nm_per_rad"] == 3.0e8
    model = _cli("modes", "--boom", str(boom), "--config", config, "--no-gravity", "--count", "8")
    f_model = np.asarray(model["frequencies_hz"][:8])
    fine = fe3d.modes(desc, count=8, elements_per_link=16)
    coarse = fe3d.frequencies_hz(desc, count=8, elements_per_link=8)
    assert np.all(np.abs(coarse / fine.frequencies_hz - 1) < 1e-4), coarse / fine.frequencies_hz - 1
    err = f_model / fine.frequencies_hz - 1
    print(config, base, "model", f_model, "FE", fine.frequencies_hz, "error", err, "FE kinds", fine.kinds())
    kinds = model.get("kinds") or [m.get("kind") for m in model.get("modes", [])]
    for got, share in zip(kinds, fine.shares):
        if share.max() > 0.95:
            assert got in (fe3d.KINDS[int(np.argmax(share))], "mixed"), (got, share)
    assert np.all(np.abs(err) < 0.01), (err, fine.kinds())


@pytest.mark.skipif(not SPATIAL.exists(), reason="models/boom40-spatial.toml does not exist")
@pytest.mark.parametrize("config", CONFIGS)
def test_spatial_model_with_gravity_against_the_3d_fe(config, request):
    """Issue 16, 'What it must show' 1, second half: with gravity on (`modes --json`, the weight's geometric
    stiffness in the linearisation about the sagged pose) the model's first 8 frequencies within 3 % of the same FE
    (which has no geometric stiffness: the comparison bounds gravity's effect plus the discretization's). Measured:
    long-span ≤ 1.50 %, m-fold ≤ 1.52 %; high-reach −3.94 / −3.04 % on modes 1-2 (the nearly upright boom's weight
    softens its first bending modes; without gravity the same modes are +0.19 / +0.06 %)."""
    if config == "high-reach":
        request.node.add_marker(pytest.mark.xfail(strict=True, reason=(
            "high-reach's first two modes are 3.94 / 3.04 % below the FE with gravity on: the FE has no geometric "
            "stiffness of the weight, which softens the upright boom; issue 16, open")))
    desc = describe(str(SPATIAL), config)
    fe = fe3d.modes(desc, count=8, elements_per_link=16).frequencies_hz
    model = np.asarray(_cli("modes", "--boom", str(SPATIAL), "--config", config, "--count", "8")["frequencies_hz"][:8])
    err = model / fe - 1
    print(config, "with gravity, model vs FE", err)
    assert np.all(np.abs(err) < 0.03), err
