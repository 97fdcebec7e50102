"""An independent 3D frame finite-element model of a boom, fed only by `boompump describe --json` (issue 16).

The spatial counterpart of ``fe_reference`` (planar): it shares no code with boompump's MuJoCo model, reads the keys
`describe` prints, and solves the undamped, gravity-free generalized eigenproblem K x = w^2 M x densely
(numpy/scipy eigh, refined by block inverse iteration: `_lowest_modes`). It is the "independent 3D frame
finite-element code" of issue 16's truth test.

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
  the offset enters through ``torsional_inertia_per_length_kgm``), gravity (the model is gravity-free).
* Planar descriptions (no EI_lateral_Nm2 / GJ_Nm2 in links[], or ``planar=True``): every node's out-of-plane dofs
  (translation along e2, rotations about e1 and e3) are removed, which reduces the model exactly to fe_reference's.
* Dofs without any mass (e.g. torsion where every torsional inertia is 0) are condensed statically (exact: their
  rows of M are zero) before the eigenproblem.
* Kinetic-energy shares: M is assembled as M_in + M_lat + M_tor: the elements' axial and in-plane bending mass and
  the lumped masses' e1/e3 translation and e2 inertia are in-plane ("vertical"); the elements' lateral bending mass,
  the lumped masses' e2 translation and e3 inertia and the turret's J_z are lateral; the elements' torsional mass
  and the lumped masses' e1 inertia torsional. A mode's shares are x^T M_k x / x^T M x.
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
             base_centre_depth_m: float | None = None):
    """K, (M_in, M_lat, M_tor) in the generalized dofs, the constraint rows C (C q = 0: the elements' inextensibility,
    empty if ``EA_N`` is a number), and a list naming each generalized dof."""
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
    if k_roll is not None:
        i = new("base_roll")
        turret.append((np.array([0.0, -d, 0.0, 1.0, 0.0, 0.0]), i))
    if k_pitch is not None:
        i = new("base_pitch")
        turret.append((np.array([d, 0.0, 0.0, 0.0, 1.0, 0.0]), i))
    if k_slew is not None:
        i = new("slew")
        turret.append((np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0]), i))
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
            root.append((np.r_[0.0, 0.0, 0.0, e2], i))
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

    def T_node(nmap):
        T = np.zeros((6, n))
        for col, i in nmap:
            T[:, i] += col
        return T

    K = np.zeros((n, n))
    Ms = [np.zeros((n, n)) for _ in range(3)]
    constraints: list[np.ndarray] = []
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
        for k in range(len(xs) - 1):
            ke, *me = element_matrices(xs[k + 1] - xs[k], EI, EI_lat, GJ, mu, rho_ip, EA)
            Te = Rt @ np.vstack([Ts[k], Ts[k + 1]])  # local element dofs from generalized dofs
            if EA_N is None:  # inextensible: u2 - u1 = 0 along e1
                constraints.append(Te[6] - Te[0])
            K += Te.T @ ke @ Te
            for Mk, mk in zip(Ms, me):
                Mk += Te.T @ mk @ Te
        e1, e2l, e3 = R[:, 0], R[:, 1], R[:, 2]
        for mass in lumped:
            if mass["link"] != li + 1:
                continue
            Tn = Ts[int(np.argmin(np.abs(xs - float(mass["position_m"]))))]
            m = float(mass["mass_kg"])
            parts = [np.zeros((6, 6)) for _ in range(3)]
            parts[0][:3, :3] = m * (np.outer(e1, e1) + np.outer(e3, e3))
            parts[1][:3, :3] = m * np.outer(e2l, e2l)
            parts[0][3:, 3:] = float(mass.get("rot_inertia_kgm2", 0.0) or 0.0) * np.outer(e2l, e2l)
            parts[1][3:, 3:] = float(mass.get("rot_inertia_lateral_kgm2", 0.0) or 0.0) * np.outer(e3, e3)
            parts[2][3:, 3:] = float(mass.get("rot_inertia_torsion_kgm2", 0.0) or 0.0) * np.outer(e1, e1)
            for Mk, p in zip(Ms, parts):
                Mk += Tn.T @ p @ Tn
    C = np.array(constraints) if constraints else np.zeros((0, n))
    return K, Ms, C, names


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
          base_centre_depth_m: float | None = None) -> Modes:
    """The lowest ``count`` undamped modes (gravity off) of the boom ``desc`` (describe --json's dict)."""
    K, Ms, C, _ = assemble(desc, elements_per_link, planar=planar, base_centre_depth_m=base_centre_depth_m)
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
