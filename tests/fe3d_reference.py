"""An independent 3D frame finite-element model of a boom, fed only by `boompump describe --json` (issue 16).

The spatial counterpart of ``fe_reference`` (planar): it shares no code with boompump's MuJoCo model, reads the keys
`describe` prints, and solves the undamped generalized eigenproblem K x = w^2 M x densely (numpy/scipy eigh, refined
by block inverse iteration: `_lowest_modes`), gravity-free or (``gravity=True``, "Gravity" below) linearised about
the static equilibrium under the boom's weight. It is the "independent 3D frame finite-element code" of issue 16's
truth test.

Conventions
-----------
* World axes: X horizontal along the boom's plane at slew angle 0, Y horizontal (lateral), Z up. The boom plane is
  the X-Z plane rotated about Z by the slew angle ``slew.angle_rad`` (0 where absent); the joint-0 pivot sits on the
  slew axis (the world Z axis) at height ``base_height_m`` (the origin of the FE is the pivot; heights do not enter a
  gravity-free model except through the base rotation centre, below).
* A link at absolute in-plane angle ``a`` (describe's links[].angle_rad, from horizontal) has the right-handed local
  frame e1 = Rz(slew) (cos a, 0, sin a) (along the link), e2 = Rz(slew) (0, 1, 0) (normal to the boom plane: the
  main joints' pivot axis), e3 = Rz(slew) (-sin a, 0, cos a) (the link's upward normal in the plane); e1 x e2 = e3.
* ``EI_Nm2`` is in-plane bending (displacement along e3, rotation about e2), ``EI_lateral_Nm2`` bending out of the
  plane (displacement along e2, rotation about e3), ``GJ_Nm2`` torsion about e1 with the distributed polar inertia
  ``torsional_inertia_per_length_kgm`` (rho Ip), consistent torsional mass rho Ip L/6 [[2,1],[1,2]]. Axially the
  elements are rigid: inextensibility constraints (u2 - u1) . e1 = 0 imposed through an orthonormal null-space basis
  (``EA_N = None``; a number gives that EA as a spring instead, as fe_reference's 1e14 N), with consistent axial mass
  mu L/6 [[2,1],[1,2]].
  Bending in both planes: Hermite cubics with their consistent mass mu L/420 [...], no rotary inertia of the section
  (Euler-Bernoulli). Nodes: ``elements_per_link`` equal elements per link plus a node at every lumped mass.
* Main joints are hinges about e2 by master-slave condensation: the root node of link i+1 has the translations of the
  proximal node (link i's tip, or the turret node for joint 0) and its rotation vector plus phi_j e2, phi_j a
  generalized dof carrying joints[j].rotational_stiffness_Nm_per_rad (a clamped joint: no phi_j, rigid in all 6).
* Lumped masses (lumped_masses[]: link, position_m) sit on the link axis: mass_kg on all three translations,
  ``rot_inertia_kgm2`` about e2 (the pivot axis), ``rot_inertia_lateral_kgm2`` about e3 (the link's local vertical),
  ``rot_inertia_torsion_kgm2`` about e1 (the link axis); missing inertias are 0.
* Turret: one node at the joint-0 pivot with rotation vector (b_x, b_y, s) and translation (b_y d, -b_x d, 0):
  s the slew rotation about world Z against ``slew.stiffness_Nm_per_rad`` with ``slew.turret_inertia_kgm2`` about Z
  as a lumped rotary inertia; b_x, b_y the base roll (about world X) and pitch (about world Y) against
  ``base.roll_stiffness_Nm_per_rad`` / ``base.pitch_stiffness_Nm_per_rad``, about axes through a centre a depth
  d below the pivot: ``base_centre_depth_m`` if given, else ``base_height_m - base.pivot_height_m`` where describe
  gives the centre's height above ground (boompump's spatial describe: 0, ground level), else 0 (the pivot is the
  rotation centre). The base axes are fixed in the world (they do not slew). A null/absent stiffness is rigid (that
  dof does not exist). The turret has no mass of its own besides J about Z (the MuJoCo model's 1 kg turret and
  chassis bodies and the turret's 0.5 J about x and y are left out: < 0.1 % of the boom's inertia about the base).
* Not read: damping, hydraulics, ``pipeline_lateral_offset_m`` (the model keeps the pipe's mass on the link axis;
  the offset enters through ``torsional_inertia_per_length_kgm``); gravity only with ``gravity=True``.
* Planar descriptions (no EI_lateral_Nm2 / GJ_Nm2 in links[], or ``planar=True``): every node's out-of-plane dofs
  (translation along e2, rotations about e1 and e3) are removed, which reduces the model exactly to fe_reference's.
* Dofs without any mass (e.g. torsion where every torsional inertia is 0) are condensed statically (exact: their
  rows of M are zero) before the eigenproblem.
* Kinetic-energy shares: M is assembled as M_in + M_lat + M_tor: the elements' axial and in-plane bending mass and
  the lumped masses' e1/e3 translation and e2 inertia are in-plane ("vertical"); the elements' lateral bending mass,
  the lumped masses' e2 translation and e3 inertia and the turret's J_z are lateral; the elements' torsional mass
  and the lumped masses' e1 inertia torsional. A mode's shares are x^T M_k x / x^T M x.

Gravity (``modes(desc, ..., gravity=True)``; the gravity-free path is untouched, bit for bit)
-------
The linearisation about the static equilibrium under the weight, g = describe's ``gravity_m_s2`` (9.81 if absent)
along -Z, with every joint held at describe's angle by its cylinder (the boom's equilibrium: the strokes adjust, not
the angles), from describe's data only. Dead loads at points on the link axes: their potential is linear in the
translations, so all of it is in the strains' and the kinematics' second-order terms:

* Prestress (`GravityState`): statically determinate, every section carries the weight of what is outboard of it:
  n = -g m_out Z and m = -g (S_out - m_out r) x Z (m_out, S_out = sum m r of the distributed and lumped masses
  beyond the section, on describe's geometry); N = n.e1, V = n.e3, M = m.e2 (M' = V; no torsion and no lateral
  moment: the loads are in the boom's plane).
* Elements (`element_geometric`): the second-order work of these stresses on a Kirchhoff rod whose sections turn by
  R = exp([theta]) R0: with Gamma = R^T x' - e1 and the curvature theta' - theta x theta'/2 + ..., on the
  inextensible, shear-rigid motions (u' = theta x e1)
      1/2 dq^T Kg dq = int n.Gamma_2 + m.kappa_2 = int [N (v'^2 + w'^2) - V phi v' - M (v' phi' - phi v'')] / 2 dx,
  the axial force's term the heavy column's (Greenhill), the shear and moment's the lateral-torsional coupling
  (Michell, Prandtl), by 5-point Gauss quadrature on the Hermite and linear shapes.
* Joints: the pin's exact kinematics R_distal = R_proximal exp([phi e2]) adds to the root's rotation vector only
  theta x phi e2 / 2, normal to e2, on which the pin's static moment (along e2) does no work: nothing to add. The
  cylinder is a preloaded two-force member, energy k dL^2/2 - F dL: its joint's stiffness is k r^2 - F dr/dtheta,
  k r^2 describe's ``rotational_stiffness_Nm_per_rad``, F = M_pin / r from the FE's own statics (push positive), r
  and dr/dtheta from describe's ``proximal_anchor_m`` / ``distal_anchor_m`` (`cylinder_rates`; without anchors, e.g.
  a test's description, the joint is a pure spring).
* Turret (`_add_support_terms`): the pivot a depth d above the base axes drops by d (b_x^2 + b_y^2)/2 under the
  whole weight W: -W d on both base dofs; the slew bearing turns on the tilted chassis, R = R_base R_z(s), whose
  second-order rotation s (b x Z)/2 works against the overturning moment: a slew-tilt coupling (the elements' shear
  term gives as much again; together g sum m x for a rigid boom).
* Sag (``sag=True``, the default): K and M at the FE's own sagged geometry (`_sag_rotations`): the linear static
  deflection (consistent loads, the joint dofs held) turns each element's frame by its rigid rotation (its chord's
  and its mean twist), each lumped mass's axes by its node's rotation, each pin axis by the proximal node's, and
  the slew axis and the pivot's lever about the base axes with the turret; lengths are kept (inextensible) and the
  prestress is the described geometry's (the difference is of second order in g). ``sag=False``: about the
  described pose.

Checked in tests/test_fe3d.py against exact results: the pendulum on a joint spring, inverted and hanging; the heavy
cantilever standing and hanging against a spectral solution, and Greenhill's q L^3/EI = 7.8373; Michell's
P L^2/sqrt(EI_lat GJ) = 4.0126; a rigid boom on the base and slew springs against its exact Hessian; the sag of a
flexible link against its slew inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

EA_N: float | None = None  # None: inextensible elements (a constraint); a number: that EA in N
KINDS = ("vertical", "lateral", "torsional")


@dataclass
class Modes:
    frequencies_hz: np.ndarray  # (n,)
    shares: np.ndarray  # (n, 3): kinetic-energy shares in-plane ("vertical"), lateral, torsional; rows sum to 1
    shapes: np.ndarray  # (n_reduced, n) mode shapes in the reduced coordinates (after condensation, constraints)

    def kinds(self, threshold: float = 0.8) -> list[str]:
        """'vertical' / 'lateral' / 'torsional' where that share is >= threshold, else 'mixed'."""
        return [KINDS[int(np.argmax(s))] if s.max() >= threshold else "mixed" for s in self.shares]


def _hermite(EI: float, mu: float, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of (w1, t1, w2, t2), t = dw/dx."""
    k = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                              [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
    m = mu * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L],
                                 [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]])
    return k, m


def element_matrices(L, EI, EI_lat, GJ, mu, rho_ip, EA=0.0):
    """Local 12x12 stiffness and the three mass parts (in-plane, lateral, torsional) of a straight beam element.

    Local dofs per node: u, v, w (along e1, e2, e3), rx, ry, rz (about e1, e2, e3); nodes 1 then 2."""
    K = np.zeros((12, 12))
    Min, Mlat, Mtor = np.zeros((12, 12)), np.zeros((12, 12)), np.zeros((12, 12))
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    cons = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    ax, tx = [0, 6], [3, 9]
    K[np.ix_(ax, ax)] += EA / L * bar
    Min[np.ix_(ax, ax)] += mu * L * cons
    K[np.ix_(tx, tx)] += GJ / L * bar
    Mtor[np.ix_(tx, tx)] += rho_ip * L * cons
    # lateral bending in the e1-e2 plane: (v, rz), rz = dv/dx
    kb, mb = _hermite(EI_lat, mu, L)
    lat = [1, 5, 7, 11]
    K[np.ix_(lat, lat)] += kb
    Mlat[np.ix_(lat, lat)] += mb
    # in-plane bending in the e1-e3 plane: (w, ry), ry = -dw/dx
    kb, mb = _hermite(EI, mu, L)
    s = np.diag([1.0, -1.0, 1.0, -1.0])
    inp = [2, 4, 8, 10]
    K[np.ix_(inp, inp)] += s @ kb @ s
    Min[np.ix_(inp, inp)] += s @ mb @ s
    return K, Min, Mlat, Mtor


GAUSS = np.polynomial.legendre.leggauss(5)  # exact for the element integrands (degree <= 5 in N v'^2)


def _hermite_shapes(xi: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values, x-derivatives and second x-derivatives (rows: points) of the cubic Hermite shapes on (w1, t1, w2, t2),
    t = dw/dx, at xi = x/L in [0, 1]."""
    x2, x3 = xi * xi, xi**3
    h = np.stack([1 - 3 * x2 + 2 * x3, L * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, L * (x3 - x2)], axis=1)
    d1 = np.stack([(-6 * xi + 6 * x2) / L, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / L, 3 * x2 - 2 * xi], axis=1)
    d2 = np.stack([(-6 + 12 * xi) / L**2, (-4 + 6 * xi) / L, (6 - 12 * xi) / L**2, (6 * xi - 2) / L], axis=1)
    return h, d1, d2


def element_geometric(L: float, xi: np.ndarray, weights: np.ndarray, N: np.ndarray, V: np.ndarray,
                      M: np.ndarray) -> np.ndarray:
    """Local 12x12 geometric (initial-stress) stiffness of a straight element under the in-plane resultants N (axial,
    tension +), V (shear along e3) and M (bending moment about e2, M' = V) at the quadrature points xi = x/L (weights
    summing to 1): the second-order work of the Kirchhoff rod's stresses on the rotation-vector field (module
    docstring, "Gravity"),

        1/2 d^T Kg d = int [ N (v'^2 + w'^2) / 2  -  V phi v' / 2  -  M (v' phi' - phi v'') / 2 ] dx,

    v lateral (v, rz = v'), w in-plane (w, ry = -w'), phi torsion (rx, linear)."""
    _, d1, d2 = _hermite_shapes(xi, L)
    n = len(xi)
    av1, av2, aw1, aph, aph1 = (np.zeros((n, 12)) for _ in range(5))
    lat, inp = [1, 5, 7, 11], [2, 4, 8, 10]
    av1[:, lat], av2[:, lat] = d1, d2
    aw1[:, inp] = d1 * np.array([1.0, -1.0, 1.0, -1.0])
    aph[:, 3], aph[:, 9] = 1 - xi, xi
    aph1[:, 3], aph1[:, 9] = -1.0 / L, 1.0 / L
    Kg = np.zeros((12, 12))
    for k in range(n):
        c = weights[k] * L
        sym = lambda a, b: np.outer(a, b) + np.outer(b, a)  # noqa: E731
        Kg += c * (N[k] * (np.outer(av1[k], av1[k]) + np.outer(aw1[k], aw1[k]))
                   - 0.5 * V[k] * sym(aph[k], av1[k])
                   - 0.5 * M[k] * (sym(av1[k], aph1[k]) - sym(aph[k], av2[k])))
    return Kg


@dataclass
class GravityState:
    """The static state of the boom under its weight (statically determinate: every section carries the weight of
    what is outboard of it), in world axes with the origin at the joint-0 pivot."""

    g: float
    frames: list  # per link: link_frame (columns e1, e2, e3)
    roots: list  # per link: the root (joint) position
    outboard_mass: list  # per link: the mass of the links beyond it (kg)
    outboard_moment: list  # per link: their first moment sum m r (kg m, 3-vector)
    links: list  # per link: (length, mass per length, [(position, mass) of its lumped masses])
    total_mass: float
    total_moment: np.ndarray  # sum m r over the whole boom (kg m)

    def _outboard(self, li: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mass (n,) and first moment (n, 3) of everything outboard of the points x (n,) of link li."""
        L, mu, lumped = self.links[li]
        P, t = self.roots[li], self.frames[li][:, 0]
        m = mu * (L - x) + self.outboard_mass[li]
        S = (mu * (L - x))[:, None] * (P + np.outer(0.5 * (x + L), t)) + self.outboard_moment[li]
        for pos, mass in lumped:
            beyond = (pos > x).astype(float)
            m = m + mass * beyond
            S = S + np.outer(mass * beyond, P + pos * t)
        return m, S

    def resultants(self, li: int, xa: float, xb: float):
        """L, quadrature points xi and weights, and N, V, M there, for the element [xa, xb] of link li."""
        xi = 0.5 * (GAUSS[0] + 1.0)
        w = 0.5 * GAUSS[1]
        L = xb - xa
        x = xa + xi * L
        R = self.frames[li]
        r = self.roots[li] + np.outer(x, R[:, 0])
        m, S = self._outboard(li, x)
        z = np.array([0.0, 0.0, 1.0])
        force = -self.g * np.outer(m, z)  # n: the force of the outboard part on the inboard one
        moment = -self.g * np.cross(S - m[:, None] * r, z)  # its moment about the section
        return L, xi, w, force @ R[:, 0], force @ R[:, 2], moment @ R[:, 1]

    def joint_moment(self, li: int) -> float:
        """The weight's moment about joint li's pin (about e2) that its cylinder holds: M at the root of link li."""
        m, S = self._outboard(li, np.array([0.0]))
        moment = -self.g * np.cross(S[0] - m[0] * self.roots[li], [0.0, 0.0, 1.0])
        return float(moment @ self.frames[li][:, 1])


def _gravity_state(desc: dict, psi: float) -> GravityState:
    links = desc["links"]
    lumped = desc.get("lumped_masses", [])
    g = 9.81 if desc.get("gravity_m_s2") is None else float(desc["gravity_m_s2"])
    frames, roots, per_link = [], [], []
    P = np.zeros(3)
    masses, moments = [], []
    for li, link in enumerate(links):
        R = link_frame(float(link["angle_rad"]), psi)
        L, mu = float(link["length_m"]), float(link["mass_per_length_kg_m"])
        mine = [(float(m["position_m"]), float(m["mass_kg"])) for m in lumped if m["link"] == li + 1]
        frames.append(R)
        roots.append(P.copy())
        per_link.append((L, mu, mine))
        masses.append(mu * L + sum(m for _, m in mine))
        moments.append(mu * L * (P + 0.5 * L * R[:, 0]) + sum((m * (P + x * R[:, 0]) for x, m in mine), np.zeros(3)))
        P = P + L * R[:, 0]
    out_m = [sum(masses[li + 1:]) for li in range(len(links))]
    out_S = [sum(moments[li + 1:], np.zeros(3)) for li in range(len(links))]
    return GravityState(g, frames, roots, out_m, out_S, per_link, float(sum(masses)), sum(moments, np.zeros(3)))


def cylinder_rates(joint: dict) -> tuple[float, float, float] | None:
    """(pin length L, lever arm r = dL/dtheta, dr/dtheta) of a joint's cylinder from its anchors (describe's
    ``proximal_anchor_m`` in the proximal body's frame at the joint, ``distal_anchor_m`` in the distal link's,
    [along, normal]) at the joint angle ``angle_rad``: L = |R(theta) b - a|; None if describe gives no anchors."""
    if joint.get("clamped") or "proximal_anchor_m" not in joint or "distal_anchor_m" not in joint:
        return None
    a = np.asarray(joint["proximal_anchor_m"], dtype=float)
    b = np.asarray(joint["distal_anchor_m"], dtype=float)
    c, s = math.cos(float(joint["angle_rad"])), math.sin(float(joint["angle_rad"]))
    p = np.array([c * b[0] - s * b[1], s * b[0] + c * b[1]])
    dp = np.array([-p[1], p[0]])
    d = p - a
    L = float(np.hypot(*d))
    r = float(d @ dp) / L
    return L, r, float(b @ b - d @ p - r * r) / L


def _add_support_terms(KG: np.ndarray, names: list[str], state: GravityState, depth: float, desc: dict) -> None:
    """The second-order terms of the gravity load that are not in the elements: the turret's (the pivot a depth d
    above the base axes drops by d (b_x^2 + b_y^2)/2; the slew bearing turns on the tilted chassis, R = R_base R_z(s),
    whose second-order rotation s (b x z)/2 works against the boom's overturning moment) and each cylinder's preload
    (its force F on the rate of its lever arm: -F dr/dtheta on the joint)."""
    W = state.g * state.total_mass
    g_theta = state.g * np.cross(state.total_moment, [0.0, 0.0, 1.0])  # dPi/d(turret rotation) = -(overturning moment)
    idx = {name: i for i, name in enumerate(names)}
    for axis in ("base_roll", "base_pitch"):
        if axis in idx:
            KG[idx[axis], idx[axis]] -= W * depth
    if "slew" in idx:
        s = idx["slew"]
        for axis, coef in (("base_roll", -0.5 * g_theta[1]), ("base_pitch", 0.5 * g_theta[0])):
            if axis in idx:
                KG[s, idx[axis]] += coef
                KG[idx[axis], s] += coef
    for j, joint in enumerate(desc["joints"]):
        rates = cylinder_rates(joint)
        if rates is None or f"joint{j}" not in idx:
            continue
        L, r, dr = rates
        force = state.joint_moment(j) / r  # push positive: its torque r F holds the weight's moment about the pin
        KG[idx[f"joint{j}"], idx[f"joint{j}"]] -= force * dr


def _rz(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def link_frame(angle_rad: float, slew_rad: float = 0.0) -> np.ndarray:
    """Columns e1 (along the link), e2 (pivot axis, normal to the boom plane), e3 (upward normal in the plane)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return _rz(slew_rad) @ np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _stiffness(entry, key):
    """A spring stiffness from describe, None where rigid (null, absent, or infinite)."""
    if not entry:
        return None
    value = entry.get(key)
    if value is None or not math.isfinite(float(value)):
        return None
    return float(value)


def is_planar(desc: dict) -> bool:
    return not all("EI_lateral_Nm2" in link and "GJ_Nm2" in link for link in desc["links"])


def assemble(desc: dict, elements_per_link: int = 8, *, planar: bool | None = None,
             base_centre_depth_m: float | None = None, gravity: bool = False, sag: bool = True):
    """K, (M_in, M_lat, M_tor) in the generalized dofs, the constraint rows C (C q = 0: the elements' inextensibility,
    empty if ``EA_N`` is a number), and a list naming each generalized dof.

    ``gravity``: about the static equilibrium under the weight (module docstring, "Gravity"): K holds the geometric
    stiffness of the weight (`element_geometric`, `_add_support_terms`) and, with ``sag``, K and M are those of the
    sagged geometry (`_sag_rotations`: the FE's own static deflection, the joints held)."""
    kw = dict(planar=planar, base_centre_depth_m=base_centre_depth_m, gravity=gravity)
    if not gravity or not sag:
        return _assemble(desc, elements_per_link, **kw)[:4]
    return _assemble(desc, elements_per_link, rotations=_sag_rotations(desc, elements_per_link, **kw), **kw)[:4]


def _assemble(desc: dict, elements_per_link: int, *, planar: bool | None, base_centre_depth_m: float | None,
              gravity: bool, rotations: dict | None = None):
    """`assemble`'s K, Ms, C, names, then the gravity load vector (``gravity`` only, else None), per element (link,
    index, Te: its local dofs from the generalized ones, length, frame), per link its nodes' 6 x n maps, and K without
    the geometric stiffness. ``rotations``:
    (element rotation vectors by (link, element), node rotation vectors by (link, node), the turret's), world axes:
    each element's frame, each lumped mass's axes and each hinge's pivot axis turned by them (the sagged geometry)."""
    planar = is_planar(desc) if planar is None else planar
    links, joints = desc["links"], desc["joints"]
    slew = desc.get("slew") or {}
    base = desc.get("base") or {}
    psi = float(slew.get("angle_rad", 0.0) or 0.0)
    k_slew = None if planar else _stiffness(slew, "stiffness_Nm_per_rad")
    k_roll = None if planar else _stiffness(base, "roll_stiffness_Nm_per_rad")
    k_pitch = None if planar else _stiffness(base, "pitch_stiffness_Nm_per_rad")
    e2 = _rz(psi)[:, 1]
    lumped = desc.get("lumped_masses", [])
    if base_centre_depth_m is None:
        height = base.get("pivot_height_m")
        base_centre_depth_m = 0.0 if height is None else float(desc.get("base_height_m", 0.0)) - float(height)

    names: list[str] = []

    def new(name):
        names.append(name)
        return len(names) - 1

    # Generalized dofs and, for every FE node, its 6 world dofs as rows of a map into them: node_map[n] is a list of
    # (6-vector column, generalized index) pairs, world dofs = sum col * q[index].
    # Turret node.
    turret: list[tuple[np.ndarray, int]] = []
    d = base_centre_depth_m
    tilt = None if rotations is None else _expm(rotations[2])  # the sagged turret (the chassis's tilt)
    if k_roll is not None:
        i = new("base_roll")
        col = np.array([0.0, -d, 0.0, 1.0, 0.0, 0.0])
        if tilt is not None:  # about the world-fixed axis through the centre, the pivot at tilt (0, 0, d) above it
            col[:3] = np.cross([1.0, 0.0, 0.0], tilt @ [0.0, 0.0, d])
        turret.append((col, i))
    if k_pitch is not None:
        i = new("base_pitch")
        col = np.array([d, 0.0, 0.0, 0.0, 1.0, 0.0])
        if tilt is not None:
            col[:3] = np.cross([0.0, 1.0, 0.0], tilt @ [0.0, 0.0, d])
        turret.append((col, i))
    if k_slew is not None:
        i = new("slew")
        col = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        if tilt is not None:  # the slew bearing's axis tilts with the chassis
            col[3:] = tilt @ [0.0, 0.0, 1.0]
        turret.append((col, i))
    springs = {names.index(n): k for n, k in (("base_roll", k_roll), ("base_pitch", k_pitch), ("slew", k_slew))
               if k is not None}

    node_maps = []  # per link: list over nodes of the node's map
    node_xs = []
    for li, link in enumerate(links):
        R = link_frame(float(link["angle_rad"]), psi)
        xs = set(np.linspace(0.0, link["length_m"], elements_per_link + 1).round(12))
        xs |= {round(float(m["position_m"]), 12) for m in lumped if m["link"] == li + 1}
        xs = np.array(sorted(xs))
        node_xs.append(xs)
        maps = []
        proximal = turret if li == 0 else node_maps[li - 1][-1]
        root = [(col.copy(), i) for col, i in proximal]
        joint = joints[li]
        if not joint["clamped"]:
            i = new(f"joint{li}")
            axis = e2
            if rotations is not None:  # the pin turns with the proximal body: the turret or link li-1's tip
                turn = rotations[2] if li == 0 else rotations[1][(li - 1, len(node_xs[li - 1]) - 1)]
                axis = _expm(turn) @ e2
            root.append((np.r_[0.0, 0.0, 0.0, axis], i))
            springs[i] = float(joint["rotational_stiffness_Nm_per_rad"])
        maps.append(root)
        if planar:  # the boom plane's dofs only: translations along e1, e3 (world x', z'), rotation about e2
            basis = [np.r_[R[:, 0], 0, 0, 0], np.r_[R[:, 2], 0, 0, 0], np.r_[0, 0, 0, e2]]
        else:
            basis = list(np.eye(6))
        for k in range(1, len(xs)):
            maps.append([(b, new(f"link{li + 1}_node{k}_{j}")) for j, b in enumerate(basis)])
        node_maps.append(maps)

    n = len(names)
    KG = np.zeros((n, n)) if gravity else None
    if gravity:
        state = _gravity_state(desc, psi)

    def T_node(nmap):
        T = np.zeros((6, n))
        for col, i in nmap:
            T[:, i] += col
        return T

    K = np.zeros((n, n))
    Ms = [np.zeros((n, n)) for _ in range(3)]
    constraints: list[np.ndarray] = []
    load = np.zeros(n) if gravity else None
    elements, link_T = [], []
    for i, k in springs.items():
        K[i, i] += k
    if k_slew is not None:
        Ms[1][names.index("slew"), names.index("slew")] += float(slew.get("turret_inertia_kgm2", 0.0) or 0.0)
    for li, link in enumerate(links):
        R = link_frame(float(link["angle_rad"]), psi)
        Rt = sl.block_diag(R.T, R.T, R.T, R.T)  # world -> local, both nodes
        xs = node_xs[li]
        Ts = [T_node(m) for m in node_maps[li]]
        EI = float(link["EI_Nm2"])
        EI_lat = float(link.get("EI_lateral_Nm2", EI))
        GJ = float(link.get("GJ_Nm2", EI))
        rho_ip = float(link.get("torsional_inertia_per_length_kgm", 0.0) or 0.0)
        mu = float(link["mass_per_length_kg_m"])
        EA = EA_N if EA_N is not None else 0.0
        link_T.append(Ts)
        for k in range(len(xs) - 1):
            ke, *me = element_matrices(xs[k + 1] - xs[k], EI, EI_lat, GJ, mu, rho_ip, EA)
            if rotations is not None:
                Re = _expm(rotations[0][(li, k)]) @ R
                Rt = sl.block_diag(Re.T, Re.T, Re.T, Re.T)
            Te = Rt @ np.vstack([Ts[k], Ts[k + 1]])  # local element dofs from generalized dofs
            if EA_N is None:  # inextensible: u2 - u1 = 0 along e1
                constraints.append(Te[6] - Te[0])
            K += Te.T @ ke @ Te
            for Mk, mk in zip(Ms, me):
                Mk += Te.T @ mk @ Te
            if gravity:
                KG += Te.T @ element_geometric(*state.resultants(li, xs[k], xs[k + 1])) @ Te
                load += Te.T @ element_load(xs[k + 1] - xs[k], -state.g * mu * (Rt[:3, :3] @ [0.0, 0.0, 1.0]))
                elements.append((li, k, Te, xs[k + 1] - xs[k], R))
        for mass in lumped:
            if mass["link"] != li + 1:
                continue
            node = int(np.argmin(np.abs(xs - float(mass["position_m"]))))
            Tn = Ts[node]
            Rn = R if rotations is None else _expm(rotations[1][(li, node)]) @ R
            e1, e2l, e3 = Rn[:, 0], Rn[:, 1], Rn[:, 2]
            m = float(mass["mass_kg"])
            if gravity:
                load += Tn[2] * (-state.g * m)
            parts = [np.zeros((6, 6)) for _ in range(3)]
            parts[0][:3, :3] = m * (np.outer(e1, e1) + np.outer(e3, e3))
            parts[1][:3, :3] = m * np.outer(e2l, e2l)
            parts[0][3:, 3:] = float(mass.get("rot_inertia_kgm2", 0.0) or 0.0) * np.outer(e2l, e2l)
            parts[1][3:, 3:] = float(mass.get("rot_inertia_lateral_kgm2", 0.0) or 0.0) * np.outer(e3, e3)
            parts[2][3:, 3:] = float(mass.get("rot_inertia_torsion_kgm2", 0.0) or 0.0) * np.outer(e1, e1)
            for Mk, p in zip(Ms, parts):
                Mk += Tn.T @ p @ Tn
    C = np.array(constraints) if constraints else np.zeros((0, n))
    K_elastic = K
    if gravity:
        _add_support_terms(KG, names, state, d, desc)
        K = K + KG
    return K, Ms, C, names, load, elements, link_T, K_elastic


def _expm(w) -> np.ndarray:
    """The rotation matrix of the rotation vector w (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    a = float(np.linalg.norm(w))
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if a < 1e-12:
        return np.eye(3) + W
    return np.eye(3) + math.sin(a) / a * W + (1 - math.cos(a)) / a**2 * W @ W


def element_load(L: float, q_local: np.ndarray) -> np.ndarray:
    """Consistent nodal loads (local 12 dofs) of a uniform load q_local (force per length along e1, e2, e3)."""
    f = np.zeros(12)
    qa, qv, qw = q_local
    f[[0, 6]] = 0.5 * qa * L
    f[[1, 5, 7, 11]] = qv * np.array([L / 2, L * L / 12, L / 2, -L * L / 12])  # (v, rz = v')
    f[[2, 4, 8, 10]] = qw * np.array([L / 2, -L * L / 12, L / 2, L * L / 12])  # (w, ry = -w')
    return f


def _sag_rotations(desc: dict, elements_per_link: int, **kw) -> tuple[dict, dict, np.ndarray]:
    """The static deflection under the weight with every joint held at its angle (the cylinders' strokes hold the
    pose; the elastic dofs, the slew and the base springs deflect): K q = f on the constraints' null space, the joint
    dofs fixed, one step of iterative refinement. Returned as rotation vectors (world axes): each element's rigid
    rotation (its chord's, and the mean twist of its ends), each node's rotation, and the turret's."""
    _, _, C, names, load, elements, link_T, K0 = _assemble(desc, elements_per_link, **kw)
    fixed = [i for i, name in enumerate(names) if name.startswith("joint")]
    E = np.zeros((len(fixed), len(names)))
    E[np.arange(len(fixed)), fixed] = 1.0
    Z = sl.null_space(np.vstack([C, E]))
    A = Z.T @ K0 @ Z
    A = 0.5 * (A + A.T)
    b = Z.T @ load
    lu = sl.lu_factor(A)
    y = sl.lu_solve(lu, b)
    y += sl.lu_solve(lu, b - A @ y)
    q = Z @ y
    element_rot = {}
    for li, k, Te, L, R in elements:
        u = Te @ q  # u v w rx ry rz of both ends in the element's (unsagged) frame R
        element_rot[(li, k)] = R @ np.array([0.5 * (u[3] + u[9]), -(u[8] - u[2]) / L, (u[7] - u[1]) / L])
    node_rot = {(li, j): (T @ q)[3:] for li, Ts in enumerate(link_T) for j, T in enumerate(Ts)}
    return element_rot, node_rot, (link_T[0][0] @ q)[3:]  # link 1's root with joint 0 held: the turret


def _lowest_modes(K: np.ndarray, M: np.ndarray, count: int, iterations: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest eigenpairs of K x = w2 M x (M positive definite).

    This pencil is stiff (stiff short elements beside soft joint springs: cond(K) ~ 1e14), and a dense solver's
    eigenvectors of its lowest modes are only good to eps x cond: eigh's subset driver (gvx) loses f1 by 1e-4 at 8
    elements per link on boom40 long-span, 3e-4 at 24, 3 % at 48 (so does fe_reference.frequencies_hz, which uses it:
    its f1 at 24 elements is 0.1-0.2 % off); the full divide-and-conquer solve, now good, now 0.3 % off at 16
    elements. So the dense solve (M's eigenbasis, a standard symmetric problem) only starts a block inverse
    iteration, X <- (K + tau M)^-1 M X with Rayleigh-Ritz on count + 8 vectors, run until the Ritz values settle
    (relative change < 1e-12): inverse iteration is immune to the ill-conditioned solves, and the Ritz values are then
    as good as K x can be evaluated (~1e-9 on boom40)."""
    n = len(K)
    p = min(n, count + 8)
    lam, V = np.linalg.eigh(M)
    S = V / np.sqrt(lam)
    A = S.T @ K @ S
    w, y = np.linalg.eigh(0.5 * (A + A.T))
    X = S @ y[:, :p]
    tau = max(abs(w[0]), 1e-6 * abs(w[p - 1]), 1e-12)
    lu = sl.lu_factor(K + tau * M)
    previous = None
    for _ in range(iterations):
        X = np.linalg.qr(sl.lu_solve(lu, M @ X))[0]
        Kr, Mr = X.T @ K @ X, X.T @ M @ X
        w, Y = sl.eigh(0.5 * (Kr + Kr.T), 0.5 * (Mr + Mr.T))
        X = X @ Y
        if previous is not None and np.all(np.abs(w[:count] - previous) <= 1e-12 * np.abs(w[:count]).clip(tau)):
            break
        previous = w[:count]
    return w[:count], X[:, :count]


def modes(desc: dict, count: int = 8, elements_per_link: int = 8, *, planar: bool | None = None,
          base_centre_depth_m: float | None = None, gravity: bool = False, sag: bool = True) -> Modes:
    """The lowest ``count`` undamped modes of the boom ``desc`` (describe --json's dict): gravity off, or with
    ``gravity`` the linearisation about the static equilibrium under the weight (module docstring, "Gravity"), about
    the FE's own sagged geometry unless ``sag`` is False (then about the described pose)."""
    K, Ms, C, _ = assemble(desc, elements_per_link, planar=planar, base_centre_depth_m=base_centre_depth_m,
                           gravity=gravity, sag=sag)
    M = Ms[0] + Ms[1] + Ms[2]
    scale = np.abs(np.diag(M)).max()
    massless = np.where(np.abs(M).max(axis=1) <= 1e-13 * scale)[0]
    keep = np.setdiff1d(np.arange(len(M)), massless)
    if len(massless):  # static condensation, exact for rows of M that are zero
        Kss = K[np.ix_(massless, massless)]
        Kks = K[np.ix_(keep, massless)]
        K = K[np.ix_(keep, keep)] - Kks @ np.linalg.solve(Kss, Kks.T)
        assert not np.abs(C[:, massless]).any(), "a massless dof in a constraint"
        C = C[:, keep]
    Ms = [Mk[np.ix_(keep, keep)] for Mk in Ms]
    # the constraints by an orthonormal null-space basis Z (q = Z r): exact, and no stiff axial springs to spoil the
    # conditioning (an EA of 1e14 N puts ~1e-3 noise on the lowest eigenvalue at 24 elements per link)
    Z = sl.null_space(C) if len(C) else np.eye(len(K))
    K = Z.T @ K @ Z
    K = 0.5 * (K + K.T)
    Ms = [Z.T @ Mk @ Z for Mk in Ms]
    # massless combinations of dofs (e.g. base pitch and joint 0 about one axis through the pivot: two springs in
    # series with nothing between them): condensed statically in M's eigenbasis
    lam, V = np.linalg.eigh(Ms[0] + Ms[1] + Ms[2])
    null = lam <= 1e-11 * lam.max()
    if null.any():
        K = V.T @ K @ V
        Ms = [V[:, ~null].T @ Mk @ V[:, ~null] for Mk in Ms]
        coupling = K[np.ix_(~null, null)]
        K = K[np.ix_(~null, ~null)] - coupling @ np.linalg.solve(K[np.ix_(null, null)], coupling.T)
        K = 0.5 * (K + K.T)
    M = Ms[0] + Ms[1] + Ms[2]
    M = 0.5 * (M + M.T)
    w2, x = _lowest_modes(K, M, count)
    order = np.argsort(w2)
    w2, x = w2[order], x[:, order]
    shares = np.array([[xi @ Mk @ xi for Mk in Ms] for xi in x.T])
    shares /= shares.sum(axis=1, keepdims=True)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    return Modes(frequencies_hz=f, shares=shares, shapes=x / np.sqrt(np.einsum("ij,ik,kj->j", x, M, x)))


def frequencies_hz(desc: dict, count: int = 8, elements_per_link: int = 8, **kw) -> np.ndarray:
    return modes(desc, count, elements_per_link, **kw).frequencies_hz
