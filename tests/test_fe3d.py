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


# ------------------------------------------------------------------------------------------------ with gravity

GREENHILL = 7.8373  # q L^3 / EI at which a uniform column, clamped at its foot, buckles under its weight (Greenhill)
MICHELL = 4.0126  # P L^2 / sqrt(EI_lat GJ): a cantilever's lateral-torsional buckling under a tip load at the centroid


def _with_g(desc: dict, g: float) -> dict:
    desc = copy.deepcopy(desc)
    desc["gravity_m_s2"] = g
    return desc


@pytest.mark.parametrize("angle", [0.5 * math.pi, 0.4, 0.0, -0.5 * math.pi])
def test_pendulum_on_a_joint_spring_with_gravity(angle):
    """A rigid link (1e13 N m2) with a tip mass on a joint spring, upright (the inverted pendulum), inclined,
    horizontal and hanging: exactly w^2 = (k - g (mu L^2/2 + m L) sin a) / J, J = mu L^3/3 + m L^2 + J_tip, within
    1e-5 (measured <= 2e-7); upright it drops 3.5 %, hanging it rises 3.4 %. The joint is a pure spring here (no
    cylinder anchors in the description: no preload term)."""
    L, mu, k, m, J_tip = 10.0, 100.0, 1.0e6, 200.0, 50.0
    tip = {"link": 1, "position_m": L, "mass_kg": m, "rot_inertia_kgm2": J_tip}
    desc = _beam(L, 1e13, 1e13, 1e13, mu, 10.0, angle=angle, joint_stiffness=k, lumped=[tip],
                 slew={"stiffness_Nm_per_rad": None, "turret_inertia_kgm2": 0.0, "angle_rad": 0.9})
    f = fe3d.modes(desc, count=1, elements_per_link=4, gravity=True).frequencies_hz[0]
    J = mu * L**3 / 3 + m * L**2 + J_tip
    exact = math.sqrt((k - 9.81 * (mu * L**2 / 2 + m * L) * math.sin(angle)) / J) / (2 * np.pi)
    assert abs(f / exact - 1) < 1e-5, (f, exact)


def _cheb(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points t_j = cos(pi j / n) and their differentiation matrix (Trefethen, Spectral Methods, ch. 6)."""
    t = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.r_[2.0, np.ones(n - 1), 2.0] * (-1.0) ** np.arange(n + 1)
    dt = t[:, None] - t[None, :]
    D = np.outer(c, 1.0 / c) / (dt + np.eye(n + 1))
    return D - np.diag(D.sum(axis=1)), t


def _heavy_cantilever_w2(EI: float, mu: float, L: float, g: float, standing: bool, n: int = 32) -> np.ndarray:
    """Independent truth (no FE): the eigenvalues w^2 of a uniform cantilever under its own weight,
    EI w'''' - (N w')' = mu w^2 w, N = -/+ mu g (L - x) standing / hanging (x from the clamp), w = w' = 0 at the clamp,
    w'' = w''' = 0 at the free end, by Chebyshev collocation (the boundary values eliminated)."""
    D, t = _cheb(n)
    x = 0.5 * L * (1 - t)
    D = -2.0 / L * D
    D2 = D @ D
    D3 = D2 @ D
    s = 1.0 if standing else -1.0
    A = EI * D3 @ D + np.diag(s * mu * g * (L - x)) @ D2 - s * mu * g * D
    bc = np.array([np.eye(n + 1)[0], D[0], D2[n], D3[n]])
    b = [0, 1, n - 1, n]
    i = [k for k in range(n + 1) if k not in b]
    A = A[np.ix_(i, i)] - A[np.ix_(i, b)] @ np.linalg.solve(bc[:, b], bc[:, i])
    w2 = np.linalg.eigvals(A) / mu
    return np.sort(w2[np.abs(w2.imag) < 1e-6 * np.abs(w2)].real)


def test_the_spectral_heavy_cantilever_is_right():
    """The truth of the next test checked against what is known exactly: without gravity (beta L)^4 = 12.362, 485.52;
    the standing column's lowest w^2 changes sign at Greenhill's q L^3/EI = 7.8373; hanging it stays stable."""
    EI, mu, L = 2.0e9, 100.0, 10.0
    w2 = _heavy_cantilever_w2(EI, mu, L, 0.0, True)[:2] * mu * L**4 / EI
    assert np.allclose(w2, BETA_L[:2] ** 4, rtol=1e-7), w2
    g_cr = GREENHILL * EI / (mu * L**3)
    assert _heavy_cantilever_w2(EI, mu, L, 0.9995 * g_cr, True)[0] > 0
    assert _heavy_cantilever_w2(EI, mu, L, 1.0005 * g_cr, True)[0] < 0
    assert _heavy_cantilever_w2(EI, mu, L, 1.0005 * g_cr, False)[0] > 0


@pytest.mark.parametrize("standing", [True, False])
@pytest.mark.parametrize("plane", ["vertical", "lateral"])
@pytest.mark.parametrize("share", [0.5, 0.9])
def test_heavy_cantilever_standing_and_hanging(standing, plane, share):
    """A uniform cantilever clamped at its foot (standing) or its head (hanging) under its own weight, at half and
    nine tenths of Greenhill's load in the plane's bending stiffness: its first two bending frequencies in that
    plane against the spectral solution within 1e-4 (16 elements; measured <= 6e-6). Standing, f1 drops to 0.708 /
    0.317 of its gravity-free value; hanging it rises to 1.224 / 1.376 (the axial force term N (v'^2 + w'^2)/2)."""
    L, EI, EI_lat, GJ, mu = 10.0, 2.0e9, 5.0e9, 1.0e9, 100.0
    stiff = EI if plane == "vertical" else EI_lat
    g = share * GREENHILL * stiff / (mu * L**3)
    desc = _with_g(_beam(L, EI, EI_lat, GJ, mu, 10.0, angle=(0.5 if standing else -0.5) * math.pi), g)
    modes = fe3d.modes(desc, count=8, elements_per_link=16, gravity=True)
    f = _by_kind(modes)[plane][:2]
    exact = np.sqrt(_heavy_cantilever_w2(stiff, mu, L, g, standing)[:2]) / (2 * np.pi)
    assert np.all(np.abs(f / exact - 1) < 1e-4), (f, exact)
    free = BETA_L[0] ** 2 / (2 * np.pi * L**2) * math.sqrt(stiff / mu)
    assert (f[0] < 0.75 * free) if standing else (f[0] > 1.2 * free), (f[0], free)


def _buckles_between(desc: dict, g_cr: float, elements: int, lo: float, hi: float) -> bool:
    """Whether the FE's lowest frequency (about the described, unsagged pose) is still positive at lo x g_cr and gone
    (w^2 <= 0) at hi x g_cr."""
    f = [fe3d.frequencies_hz(_with_g(desc, s * g_cr), count=1, elements_per_link=elements, gravity=True, sag=False)[0]
         for s in (lo, hi)]
    return f[0] > 0.0 and f[1] == 0.0


def test_greenhill_and_michell_critical_loads():
    """The geometric stiffness's two parts at their classical buckling loads. The axial force: a standing column under
    its own weight buckles at q L^3/EI_lat = 7.8373 (16 elements; measured 7.83735). The shear and bending moment's
    coupling of lateral bending and torsion, -V phi v'/2 - M (v' phi' - phi v'')/2: a horizontal cantilever with a
    weight at its tip's centroid (its own mass negligible) buckles laterally at P L^2/sqrt(EI_lat GJ) = 4.0126
    (Michell 1899; Timoshenko & Gere, Theory of Elastic Stability, 6.3; 32 elements, measured 4.01357, 4.01284 at 64:
    second order). Both within +-0.1 % about the straight pose, as the classical theory has it (``sag=False``; about
    the FE's sagged pose the cantilever's pre-buckling curvature raises Michell's load by 0.99 %, the effect Pi and
    Trahair describe); with torsion rigid the same cantilever does not buckle at 1.5x that load."""
    L, EI, EI_lat, GJ = 10.0, 2.0e10, 5.0e8, 1.0e8
    column = _beam(L, EI, EI_lat, GJ, 100.0, 1.0, angle=0.5 * math.pi)
    assert _buckles_between(column, GREENHILL * EI_lat / (100.0 * L**3), 16, 0.999, 1.001)
    m = 1000.0
    tip = {"link": 1, "position_m": L, "mass_kg": m, "rot_inertia_kgm2": 10.0}
    cantilever = _beam(L, EI, EI_lat, GJ, 1e-6, 1.0, angle=0.0, lumped=[tip])
    assert _buckles_between(cantilever, MICHELL * math.sqrt(EI_lat * GJ) / (m * L**2), 32, 0.999, 1.001)
    no_coupling = _beam(L, EI, EI_lat, GJ, 1e-6, 1.0, angle=0.0, lumped=[tip])
    no_coupling["links"][0]["GJ_Nm2"] = 1e13  # torsion rigid: no lateral-torsional buckling near Michell's load
    f = fe3d.frequencies_hz(_with_g(no_coupling, 1.5 * MICHELL * math.sqrt(EI_lat * GJ) / (m * L**2)), count=1,
                            elements_per_link=8, gravity=True, sag=False)[0]
    assert f > 0.5 * fe3d.frequencies_hz(no_coupling, count=1, elements_per_link=8)[0]


def _rigid_body_modes(points, J_rot, J_turret, k, depth, g):
    """Truth for a rigid boom on the base roll, pitch and slew springs (the turret a depth d above the base axes,
    the slew bearing on the tilted chassis: R = R_x(b_x) R_y(b_y) R_z(s)): frequencies of M q'' + (K + H) q = 0 about
    q = 0, H the Hessian of the exact potential g sum m z(q) by central differences, M from the points' velocities.
    points: (mass, position from the pivot); J_rot: the body's rotary inertia tensor (world axes) at q = 0."""
    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R

    centre = np.array([0.0, 0.0, -depth])

    def positions(q):
        Rb = rot(0, q[0]) @ rot(1, q[1])
        return [centre + Rb @ (np.array([0.0, 0.0, depth]) + rot(2, q[2]) @ r) for _, r in points]

    def potential(q):
        return g * sum(m * p[2] for (m, _), p in zip(points, positions(q)))

    h = 1e-4
    E = np.eye(3) * h
    H = np.array([[(potential(E[i] + E[j]) - potential(E[i] - E[j]) - potential(-E[i] + E[j])
                    + potential(-E[i] - E[j])) / (4 * h * h) for j in range(3)] for i in range(3)])
    M = np.zeros((3, 3))
    axes = np.eye(3)
    for m, r in points:
        Jv = np.array([np.cross(axes[i], r - centre) if i < 2 else np.cross(axes[2], r) for i in range(3)]).T
        M += m * Jv.T @ Jv
    M += J_rot  # the angular velocity is q' itself (x, y, z) at q = 0
    M[2, 2] += J_turret
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, np.diag(k) + H)).real)
    return np.sqrt(w2) / (2 * np.pi)


@pytest.mark.parametrize("angle, slew_angle, depth", [(0.0, 0.0, 2.0), (0.6, 0.0, 2.0), (0.6, 0.8, 3.0),
                                                       (1.3, 2.0, 0.0)])
def test_rigid_boom_on_the_base_and_slew_springs_with_gravity(angle, slew_angle, depth):
    """A rigid link with a tip mass on the turret (joint clamped), the turret on the slew drive and on base roll and
    pitch springs about axes a depth d below the pivot, with gravity: the FE's three frequencies (its geometric
    stiffness about the described pose, ``sag=False``: what the truth linearises about) against the rigid body's
    exact linearisation (`_rigid_body_modes`) within 1e-4 (measured <= 7e-7). This holds the turret's second-order
    terms: the weight on the pivot's drop d (b_x^2 + b_y^2)/2, and the slew bearing turning on the tilted chassis (a
    slew-tilt coupling of g sum m x, half of it from the turret's second-order rotation, half from the element's
    shear-torsion term); gravity moves the three frequencies by 0.5-6.4 % here, and without those turret terms the FE
    is 0.6-3.5 % off."""
    L, mu, m, rho_ip = 10.0, 100.0, 400.0, 10.0
    J = {"rot_inertia_kgm2": 900.0, "rot_inertia_lateral_kgm2": 300.0, "rot_inertia_torsion_kgm2": 150.0}
    tip = {"link": 1, "position_m": L, "mass_kg": m, **J}
    k = np.array([1.0e6, 1.5e6, 5.0e5])
    desc = _beam(L, 1e13, 1e13, 1e13, mu, rho_ip, angle=angle, lumped=[tip],
                 slew={"stiffness_Nm_per_rad": k[2], "turret_inertia_kgm2": 3000.0, "angle_rad": slew_angle},
                 base={"roll_stiffness_Nm_per_rad": k[0], "pitch_stiffness_Nm_per_rad": k[1]})
    R = fe3d.link_frame(angle, slew_angle)
    xg, wg = np.polynomial.legendre.leggauss(4)  # the rod's mass at Gauss points: exact for its quadratic energy
    points = [(mu * L * 0.5 * w, 0.5 * L * (1 + x) * R[:, 0]) for x, w in zip(xg, wg)] + [(m, L * R[:, 0])]
    J_rot = R @ np.diag([rho_ip * L + J["rot_inertia_torsion_kgm2"], J["rot_inertia_kgm2"],
                         J["rot_inertia_lateral_kgm2"]]) @ R.T
    f = fe3d.frequencies_hz(desc, count=3, elements_per_link=4, base_centre_depth_m=depth, gravity=True, sag=False)
    exact = _rigid_body_modes(points, J_rot, 3000.0, k, depth, 9.81)
    free = _rigid_body_modes(points, J_rot, 3000.0, k, depth, 0.0)
    assert np.all(np.abs(f / exact - 1) < 1e-4), (f, exact)
    assert np.abs(exact / free - 1).max() > 0.01, (exact, free)


def test_the_sag_turns_the_geometry():
    """With ``sag`` (the default) the FE is linearised about its own static deflection: a rigid inclined link (angle
    0.6) with a tip mass on a short, in-plane flexible first link (0.5 m, 0.5 kg, laterally and torsionally rigid),
    on the slew drive. The weight bends the first link down by theta = P l^2/(2 EI) + M l / EI (2.2 deg) and the
    slew mode's inertia becomes J_t + int mu rho^2 + m rho_tip^2 with rho = l + x cos(0.6 - theta): the FE's slew
    frequency against that within 1e-3 (measured -1.2e-4: the linear sag's second-order error), 2.2 % from the
    unsagged FE's."""
    l, L, mu, m, EI, k, J_t = 0.5, 10.0, 100.0, 400.0, 1.0e6, 2.0e7, 3000.0
    a = 0.6
    rigid = {"EI_Nm2": 1e13, "EI_lateral_Nm2": 1e13, "GJ_Nm2": 1e13}
    desc = _beam(l, EI, 1e13, 1e13, 1.0, 0.0, angle=0.0,  # 1 kg/m: 0.5 kg, < 1e-5 of the slew inertia
                 slew={"stiffness_Nm_per_rad": k, "turret_inertia_kgm2": J_t, "angle_rad": 0.0})
    desc["links"].append({"length_m": L, **rigid, "mass_per_length_kg_m": mu, "torsional_inertia_per_length_kgm": 0.0,
                          "elements": 3, "angle_rad": a})
    desc["joints"].append({"clamped": True, "rotational_stiffness_Nm_per_rad": math.inf})
    desc["lumped_masses"] = [{"link": 2, "position_m": L, "mass_kg": m, "rot_inertia_kgm2": 0.0}]
    g = 9.81
    P = g * (mu * L + m)
    M = g * math.cos(a) * (mu * L**2 / 2 + m * L)
    theta = P * l**2 / (2 * EI) + M * l / EI
    c = math.cos(a - theta)
    J = J_t + mu * (l**2 * L + l * c * L**2 + c * c * L**3 / 3) + m * (l + c * L) ** 2
    exact = math.sqrt(k / J) / (2 * np.pi)
    sagged = _by_kind(fe3d.modes(desc, count=4, elements_per_link=8, gravity=True), 0.99)["lateral"][0]
    unsagged = _by_kind(fe3d.modes(desc, count=4, elements_per_link=8, gravity=True, sag=False), 0.99)["lateral"][0]
    assert abs(sagged / exact - 1) < 1e-3, (sagged, exact, theta)
    assert abs(unsagged / exact - 1) > 0.015, (unsagged, exact)


def test_zero_gravity_is_the_gravity_free_model():
    """``gravity=True`` with describe's gravity_m_s2 = 0: the gravity-free frequencies (within 1e-9)."""
    desc = _beam(10.0, 2.0e9, 5.0e9, 1.0e9, 100.0, 10.0, angle=0.7, joint_stiffness=3.0e7,
                 slew={"stiffness_Nm_per_rad": 2.0e7, "turret_inertia_kgm2": 3000.0, "angle_rad": 0.4},
                 base={"roll_stiffness_Nm_per_rad": 3.0e8, "pitch_stiffness_Nm_per_rad": 4.0e8})
    free = fe3d.frequencies_hz(desc, count=6, elements_per_link=6)
    zero = fe3d.frequencies_hz(_with_g(desc, 0.0), count=6, elements_per_link=6, gravity=True)
    assert np.allclose(zero, free, rtol=1e-9, atol=0.0), (zero, free)


@pytest.mark.skipif(not SPATIAL.exists(), reason="models/boom40-spatial.toml does not exist")
def test_cylinders_from_describe():
    """What the gravity path reads of the cylinders: its lever arm r = dL/dtheta from describe's anchors
    (`fe3d_reference.cylinder_rates`) is describe's lever_arm_m (within 1e-9 m), and the FE's own statics (each
    cylinder's force F = M_pin / r from the weight outboard of the pin, on the described geometry) is describe's
    static_force_n, the model's equilibrium under gravity, within 0.1 % in long-span (measured <= 5.3e-4: the model's
    sag). The preload term -F dr/dtheta is there +1.5 ... +1.9 % of joints 1-4's k r^2."""
    desc = describe(str(SPATIAL), "long-span")
    state = fe3d._gravity_state(desc, 0.0)
    for j, joint in enumerate(desc["joints"]):
        _, r, dr = fe3d.cylinder_rates(joint)
        assert abs(r - joint["lever_arm_m"]) < 1e-9, (j, r, joint["lever_arm_m"])
        force = state.joint_moment(j) / r
        assert abs(force / joint["static_force_n"] - 1) < 1e-3, (j, force, joint["static_force_n"])
        if j > 0:
            assert 0.01 < -force * dr / joint["rotational_stiffness_Nm_per_rad"] < 0.025, (j, force, dr)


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
    (measured <= 2.1e-5). The model's chain has describe's `elements` per link (3); `modes` reports the damped
    |lambda|, the FE is undamped. Measured (link 1's first lateral hinge at h/sqrt(6) from the turret,
    boompump/boom/spatial.py lateral_hinges), rigid base: long-span +0.06 ... +0.71 % (mode 8, lateral), high-reach
    +0.07 ... +0.46 % (mode 7, vertical), m-fold +0.09 ... +0.53 % (mode 7, vertical; mode 8 +0.53 %); compliant base:
    +0.06 ... +0.65 / +0.06 ... +0.34 / +0.08 ... +0.37 %, all positive (the chain stiffer). Of these, up to +0.35 %
    on the lateral modes is the slew drive's damper (6.6e5 N m s/rad, 12x beta k: not proportional, it raises |lambda|
    by the same amount at any element count), up to +0.25 % on the vertical ones the joint dampers; undamped the chain
    is within 0.45 % everywhere and its lateral modes converge at second order or better (tests/test_spatial.py).
    Before the root hinge moved (commit a6c2a3f): high-reach mode 8 +1.22 %, m-fold +1.06 % (then strict xfails), of
    which +1.05 / +0.69 % undamped (the clamp at the turret, the midpoint chain's one second-order boundary). At 6
    elements per link: rigid <= 0.35 / 0.26 / 0.32 %, compliant <= 0.30 / 0.19 / 0.12 %.
    Where the model gives each mode a kind, a mode the FE finds pure (one share > 0.95) must have that kind or
    'mixed' (measured: the 8 kinds agree in all six cases)."""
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


def _spatial_boom(base: str, tmp_path: Path) -> Path:
    """models/boom40-spatial.toml as it is (chassis rigid), or with its commented-out [base] added."""
    if base == "rigid":
        return SPATIAL
    text = SPATIAL.read_text()
    assert "\n[base]" not in text, "the spatial boom file has a [base] table now: revisit this test"
    boom = tmp_path / "boom40-spatial-base.toml"
    boom.write_text(text + BASE)
    return boom


@pytest.mark.skipif(not SPATIAL.exists(), reason="models/boom40-spatial.toml does not exist")
@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("base", ["rigid", "compliant"])
def test_spatial_model_with_gravity_against_the_3d_fe(config, base, tmp_path):
    """Issue 16, 'What it must show' 1, second half: with gravity on (`modes --json`: MuJoCo linearised about the sagged
    equilibrium) the model's first 8 frequencies within 3 % of the independent FE with gravity (``gravity=True``: the
    weight's geometric stiffness, the cylinders' preload, the turret's second-order terms, about the FE's own sagged
    geometry; fe3d_reference's docstring, "Gravity"), rigid chassis and with the commented-out [base]. The FE at 16
    elements per link, its convergence checked against 8 (within 1e-4; measured <= 4.2e-5).

    Measured (the model at a6c2a3f), rigid: long-span <= 0.94 %, high-reach <= 0.55 %, m-fold <= 0.56 %; compliant
    base <= 0.70 / 0.40 / 0.35 %; all positive but one (the 3-element chain stiff, as without gravity). Against the
    gravity-free FE the model was -4.06 / -3.03 % on high-reach's modes 1-2 (the upright boom's weight): the FE's
    gravity lowers them by 4.12 / 3.21 %, the model's by 4.12 / 3.10 %.

    The gravity shifts f(gravity)/f(no gravity) of the two also agree within 0.75 % (the discretization cancels):
    measured high-reach and m-fold <= 0.12 %, long-span <= 0.66 % on its in-plane modes 2, 4, 6, 7, where the model's
    gravity linearisation stiffens the cylinders: it evaluates each chamber's beta A^2/V at the stroke command
    (geometric stroke + F/k, the oil's compression, 2-8 mm) where describe (and the gravity-free model) take the
    geometric stroke: k +3.0 / +2.4 / +1.5 % on joints 1-3 in long-span, +0.60 / +0.34 / +0.28 / +0.41 % on those
    modes (the model's undamped frequencies with k at the geometric stroke are <= 0.46 % from the FE's in all three
    poses). The rest is <= 0.2 %, largest on long-span's lateral mode 1: the FE's lateral-torsional coupling of the
    in-plane moment lowers it by 0.13 / 0.23 % (rigid / compliant), the 3-element chain's by 0.01 / 0.04 %."""
    boom = _spatial_boom(base, tmp_path)
    desc = describe(str(boom), config)
    fine = fe3d.modes(desc, count=8, elements_per_link=16, gravity=True)
    coarse = fe3d.frequencies_hz(desc, count=8, elements_per_link=8, gravity=True)
    assert np.all(np.abs(coarse / fine.frequencies_hz - 1) < 1e-4), coarse / fine.frequencies_hz - 1
    fe_free = fe3d.frequencies_hz(desc, count=8, elements_per_link=16)
    model = _cli("modes", "--boom", str(boom), "--config", config, "--count", "8")
    f_model = np.asarray(model["frequencies_hz"][:8])
    f_model_free = np.asarray(_cli("modes", "--boom", str(boom), "--config", config, "--count", "8",
                                   "--no-gravity")["frequencies_hz"][:8])
    err = f_model / fine.frequencies_hz - 1
    shift = (f_model / f_model_free) / (fine.frequencies_hz / fe_free) - 1
    print(config, base, "with gravity: model", f_model, "FE", fine.frequencies_hz, "error", err, "shift difference",
          shift, "FE kinds", fine.kinds())
    for got, share in zip(model["kinds"], fine.shares):
        if share.max() > 0.95:
            assert got in (fe3d.KINDS[int(np.argmax(share))], "mixed"), (got, share)
    assert np.all(np.abs(err) < 0.03), (err, fine.kinds())
    assert np.all(np.abs(shift) < 0.0075), shift
