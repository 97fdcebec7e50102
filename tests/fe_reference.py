"""An independent planar finite-element model of a boom, built from the boom file's raw data or from
`boompump describe --json`.

Used by the tests as the "independent FE code" the describe output promises: Hermite-cubic
Euler-Bernoulli frame elements (consistent mass, axially near-rigid), rotational springs at the
joints, lumped masses on the link axes. It shares no code with boompump's MuJoCo model:
`description_from_boom_file` derives its input (the same keys `describe` prints) from the parsed TOML of a
boom file alone, with the formulas of docs/boom-file.md (pipe and concrete mass per length, each cylinder's
half masses at its anchors, the locked cylinder's k_oil r(θ)² from its anchors and its chambers' pressures), so
that an error in boompump's own helpers (boompump.boom.structure, cylinders, chambers, describe) shows as a mismatch
instead of being copied. The cylinders' static forces, which set the chamber pressures, are an input (the elastic
equilibrium's, as `describe` reports them) or, by default, this module's own rigid-body statics (`rigid_cylinder_forces_n`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sl


P_ATM = 101_325.0


def _chamber_stiffness(cyl: dict, hyd: dict, stroke: float, force: float) -> float:
    """k_p + k_r (N/m) of a locked cylinder holding ``force`` at rest: the rod chamber at the back pressure, the piston
    chamber carrying the load (or at the vapour pressure, the rod then carrying it), each chamber beta(p) A^2/V with
    1/beta(p) = 1/beta_0 + x(p)/p, x(p) = x0 p_atm/(x0 p_atm + (1 - x0) p) (docs/boom-file.md, [hydraulics])."""
    a_p = math.pi * cyl["bore_m"] ** 2 / 4.0
    a_a = math.pi * (cyl["bore_m"] ** 2 - cyl["rod_m"] ** 2) / 4.0
    v0 = cyl["dead_volume_m3"]
    x0, pb, pv = hyd.get("air_content", 0.01), hyd.get("rod_back_pressure_pa", 10e5), hyd.get("vapour_pressure_pa", 2.5e3)
    p_rod = P_ATM + pb
    p_piston = P_ATM + (force + pb * a_a) / a_p
    if p_piston < pv:
        p_piston = pv
        p_rod = P_ATM + ((pv - P_ATM) * a_p - force) / a_a

    def beta(p):
        x = x0 * P_ATM / (x0 * P_ATM + (1.0 - x0) * p)
        return 1.0 / (1.0 / cyl["bulk_modulus_pa"] + x / p)

    return beta(p_piston) * a_p**2 / (a_p * stroke + v0) + beta(p_rod) * a_a**2 / (a_a * (cyl["stroke_m"] - stroke) + v0)


def rigid_cylinder_forces_n(desc: dict, data: dict) -> list[float]:
    """Each joint's cylinder force (N) holding the straight (rigid) pose of ``desc`` against gravity: the weight
    moment of everything distal to the joint (distributed link masses at mid-link, lumped masses) over the lever arm
    (virtual work). 0 for clamped joints."""
    g = 9.81
    roots, x = [], 0.0
    for link in desc["links"]:
        roots.append(x)
        x += math.cos(link["angle_rad"]) * link["length_m"]
    forces = []
    for j, joint in enumerate(desc["joints"]):
        if joint["clamped"]:
            forces.append(0.0)
            continue
        moment = 0.0
        for i in range(j, len(desc["links"])):
            link = desc["links"][i]
            c = math.cos(link["angle_rad"])
            moment += link["mass_per_length_kg_m"] * link["length_m"] * (roots[i] + 0.5 * c * link["length_m"] - roots[j])
            for m in desc["lumped_masses"]:
                if m["link"] == i + 1:
                    moment += m["mass_kg"] * (roots[i] + c * m["position_m"] - roots[j])
        forces.append(g * moment / joint["lever_arm_m"])
    return forces


def description_from_boom_file(data: dict, config: str, filled: bool | None = None, cylinder_forces_n=None) -> dict:
    """The FE input (links, joints, lumped masses, as `describe` prints them) of a boom file's parsed TOML ``data``
    (`tomllib`) at a named configuration, pipe full or empty (default: the file's ``filled``). No boompump code.
    ``cylinder_forces_n``: the cylinders' static forces (one per joint) that set the chamber pressures; default: the
    rigid-body statics of `rigid_cylinder_forces_n`."""
    pipe = data["pipeline"]
    filled = pipe.get("filled", True) if filled is None else filled
    bore = pipe["inner_diameter_m"]
    mu_pipe = pipe["steel_mass_per_length_kg_m"]
    if filled:
        mu_pipe += pipe["concrete_density_kg_m3"] * math.pi * bore**2 / 4.0
    angles = np.radians(data["configurations"][config])
    links, absolute = [], 0.0
    for i, link in enumerate(data["links"]):
        absolute += float(angles[i])
        links.append({"length_m": link["length_m"], "EI_Nm2": link["EI_Nm2"],
                      "mass_per_length_kg_m": link["mass_per_length_kg_m"] + mu_pipe, "angle_rad": absolute})
    lumped = [{"link": m["link"], "position_m": m["position_m"], "mass_kg": m["mass_kg"],
               "rot_inertia_kgm2": m.get("rot_inertia_kgm2", 0.0)} for m in data.get("lumped_masses", [])]
    joints = []
    for j, joint in enumerate(data["joints"]):
        cyl = joint.get("cylinder")
        if joint.get("clamped", False) or cyl is None:
            joints.append({"clamped": True, "rotational_stiffness_Nm_per_rad": math.inf})
            continue
        th = float(angles[j])
        ax, az = cyl["proximal_anchor_m"]  # in the proximal body's frame at the joint
        bx, bz = cyl["distal_anchor_m"]  # in the distal link's frame, rotated by the joint angle
        px, pz = math.cos(th) * bx - math.sin(th) * bz, math.sin(th) * bx + math.cos(th) * bz
        length = math.hypot(px - ax, pz - az)
        lever = ((px - ax) * -pz + (pz - az) * px) / length  # dL/dθ
        stroke = length - cyl["retracted_length_m"]
        joints.append({"clamped": False, "lever_arm_m": lever, "stroke_m": stroke, "cylinder": cyl})
        half = 0.5 * cyl.get("mass_kg", 0.0)
        if half > 0.0:  # barrel at the proximal anchor (joint 0's on the turret), rod end at the distal one
            if j > 0:
                prox = data["links"][j - 1]["length_m"]
                lumped.append({"link": j, "position_m": min(max(prox + ax, 0.0), prox), "mass_kg": half,
                               "rot_inertia_kgm2": 0.0})
            lumped.append({"link": j + 1, "position_m": min(max(bx, 0.0), data["links"][j]["length_m"]),
                           "mass_kg": half, "rot_inertia_kgm2": 0.0})
    desc = {"links": links, "joints": joints, "lumped_masses": lumped}
    forces = rigid_cylinder_forces_n(desc, data) if cylinder_forces_n is None else cylinder_forces_n
    hyd = data.get("hydraulics", {})
    for joint, force in zip(joints, forces):
        if not joint["clamped"]:
            cyl = joint.pop("cylinder")
            k_oil = _chamber_stiffness(cyl, hyd, joint["stroke_m"], float(force))
            joint["static_force_n"] = float(force)
            joint["rotational_stiffness_Nm_per_rad"] = k_oil * joint["lever_arm_m"] ** 2
    return desc


def _beam(EI, mu, L, EA):
    k = np.zeros((6, 6))
    m = np.zeros((6, 6))
    # local dofs: u1, w1, t1, u2, w2, t2
    a = EA / L
    k[np.ix_([0, 3], [0, 3])] = a * np.array([[1, -1], [-1, 1]])
    b = EI / L**3 * np.array(
        [[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L], [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]]
    )
    idx = [1, 2, 4, 5]
    k[np.ix_(idx, idx)] = b
    m[np.ix_([0, 3], [0, 3])] = mu * L / 6 * np.array([[2, 1], [1, 2]])
    mb = mu * L / 420 * np.array(
        [[156, 22 * L, 54, -13 * L], [22 * L, 4 * L * L, 13 * L, -3 * L * L], [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L * L, -22 * L, 4 * L * L]]
    )
    m[np.ix_(idx, idx)] = mb
    return k, m


def frequencies_hz(desc: dict, elements_per_link: int = 24, count: int = 6) -> np.ndarray:
    links = desc["links"]
    joints = desc["joints"]
    # Nodes per link: uniform mesh plus the lumped-mass positions.
    node_pos = []
    for i, link in enumerate(links):
        xs = set(np.linspace(0.0, link["length_m"], elements_per_link + 1).round(12))
        xs |= {round(m["position_m"], 12) for m in desc["lumped_masses"] if m["link"] == i + 1}
        node_pos.append(np.array(sorted(xs)))
    # Global dofs: each link node has its own rotation; a link's root node shares translation with the previous tip.
    dof = []  # per link: array (n_nodes, 3) of global dof indices (u, w, theta in global x, z)
    n = 0
    fixed = []
    for i, xs in enumerate(node_pos):
        idx = np.zeros((len(xs), 3), dtype=int)
        for k in range(len(xs)):
            if k == 0 and i > 0:
                idx[k, :2] = dof[i - 1][-1, :2]
            else:
                idx[k, :2] = [n, n + 1]
                if k == 0 and i == 0:
                    fixed += [n, n + 1]
                n += 2
            idx[k, 2] = n
            n += 1
        dof.append(idx)
    K = np.zeros((n, n))
    M = np.zeros((n, n))
    EA = 1e14
    for i, (link, xs) in enumerate(zip(links, node_pos)):
        c, s = np.cos(link["angle_rad"]), np.sin(link["angle_rad"])
        T3 = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # global (x, z, theta) -> local (u, w, theta)
        T = sl.block_diag(T3, T3)
        for k in range(len(xs) - 1):
            ke, me = _beam(link["EI_Nm2"], link["mass_per_length_kg_m"], xs[k + 1] - xs[k], EA)
            g = np.r_[dof[i][k], dof[i][k + 1]]
            K[np.ix_(g, g)] += T.T @ ke @ T
            M[np.ix_(g, g)] += T.T @ me @ T
        for mass in desc["lumped_masses"]:
            if mass["link"] == i + 1:
                k = int(np.argmin(np.abs(xs - mass["position_m"])))
                u, w, t = dof[i][k]
                M[u, u] += mass["mass_kg"]
                M[w, w] += mass["mass_kg"]
                M[t, t] += mass["rot_inertia_kgm2"]
    for j, joint in enumerate(joints):
        t_distal = dof[j][0, 2]
        if joint["clamped"]:
            if j == 0:
                fixed.append(t_distal)
            else:
                raise NotImplementedError("clamped inner joints")
            continue
        kr = joint["rotational_stiffness_Nm_per_rad"]
        if j == 0:
            K[t_distal, t_distal] += kr
        else:
            t_prox = dof[j - 1][-1, 2]
            g = [t_prox, t_distal]
            K[np.ix_(g, g)] += kr * np.array([[1, -1], [-1, 1]])
    free = np.setdiff1d(np.arange(n), fixed)
    w2 = sl.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], eigvals_only=True, subset_by_index=[0, count - 1])
    return np.sqrt(w2) / (2 * np.pi)
