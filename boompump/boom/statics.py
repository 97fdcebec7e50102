"""Rigid-body statics of the boom: the cylinder forces that hold a pose against gravity (virtual work).

With the links straight (elastic hinges at zero) and the main joints at θ, joint j carries the weight moment of
everything distal to it, M_j = g Σ m_i (x_i − x_j) (N m; x horizontal, world, over every rigid piece of links
j+1.. with its lumped masses and the cylinders' half masses, `structure.link_pieces`; the end hose, if any,
hangs from its bend, so its weight acts at the bend's pivot), and the cylinder's force (N, positive pushing) is

    F_j = M_j / r_j(θ_j)                                                                 (virtual work, τ = r F)

with r the lever arm of `cylinders.lever_arm_m`. The cylinders of the distal joints are internal forces of the
distal part. This ignores the links' elastic sag (1.2 m at the tip in long-span), which moves the moments by
less than 0.1 % (tested against the MuJoCo equilibrium): it gives the chamber pressures of a pose without
solving the elastic equilibrium (the MJCF file's gains and `describe`).

`hand_statics` gives the bending moment at a monitored section by the same rigid statics: the independent path the
section loads of `boompump.boom.loads` are tested against.
"""

from __future__ import annotations

import math

import numpy as np

from boompump.boom import cylinders
from boompump.boom.boomfile import GRAVITY_M_S2, Boom
from boompump.boom.structure import all_lumped_masses, link_pieces


def cylinder_forces_n(boom: Boom, angles_rad) -> np.ndarray:
    """Static force (N, positive pushing) of each main joint's cylinder in the rigid pose ``angles_rad`` (0 for
    clamped joints)."""
    n = boom.n_links
    xs, ms = [], []  # per link: world x of each piece's centre of mass, its mass
    joint_x = np.zeros(n)
    x, absolute = 0.0, 0.0
    for i in range(n):
        absolute += float(angles_rad[i])
        c = math.cos(absolute)
        joint_x[i] = x
        pieces = link_pieces(boom, i)
        xs.append(np.array([x + c * p.com_m for p in pieces]))
        ms.append(np.array([p.mass_kg for p in pieces]))
        x += c * boom.links[i].length_m
    extra_x, extra_m = 0.0, 0.0
    if boom.hose is not None:  # hanging from the bend's end, at the last link's pipe outlet (offset normal to it)
        from boompump.boom.hose import hose_layout

        layout = hose_layout(boom)
        s = math.sin(absolute)
        tip_x = x - s * boom.pipeline.offset_m
        extra_m = sum(seg.mass_kg for seg in layout.segments) + layout.bend_mass_kg
        extra_x = tip_x  # the bend's own centre of mass sits within its radius of the outlet (< 1 % of a lever)
    forces = np.zeros(n)
    for j, joint in enumerate(boom.joints):
        if joint.cylinder is None:
            continue
        moment = sum(float(np.dot(ms[i], xs[i] - joint_x[j])) for i in range(j, n))
        moment += extra_m * (extra_x - joint_x[j])
        forces[j] = GRAVITY_M_S2 * moment / float(cylinders.lever_arm_m(joint.cylinder, angles_rad[j]))
    return forces


def hand_statics(boom, angles_rad, spot) -> float:
    """Bending moment (N m, hogging positive) at a hot spot of the rigid boom at rest in ``angles_rad``: the moment
    of the weights outboard of it (the links' distributed mass and the lumped masses at their places, the
    cylinders' halves at their brackets), plus that of any cylinder crossing the section (its force from
    `cylinder_forces_n`), about the section's centre. For tests and `describe`: an independent path."""
    n = boom.n_links
    origin, absolute = np.zeros(2), 0.0
    frames = []  # per link: root point (x, z) and direction
    for i in range(n):
        absolute += float(angles_rad[i])
        d = np.array([math.cos(absolute), math.sin(absolute)])
        frames.append((origin.copy(), d))
        origin = origin + d * boom.links[i].length_m
    point = lambda i, x, y=0.0: frames[i][0] + frames[i][1] * x + np.array([-frames[i][1][1], frames[i][1][0]]) * y  # noqa: E731
    if spot.link == 0:
        c = np.array([0.0, -spot.position_m])
    else:
        c = point(spot.link - 1, spot.position_m)
    moment = 0.0  # of the outboard loads about c, counter-clockwise (x toward z) positive
    out = lambda i, x: spot.link == 0 or i + 1 > spot.link or (i + 1 == spot.link and x > spot.position_m)  # noqa: E731
    weight = lambda p, mass: -(p[0] - c[0]) * mass * GRAVITY_M_S2  # noqa: E731
    for i in range(n):
        if spot.link and i + 1 < spot.link:
            continue
        L = boom.links[i].length_m
        lo = spot.position_m if i + 1 == spot.link else 0.0
        moment += weight(point(i, 0.5 * (lo + L)), boom.link_mass_per_length_kg_m(i) * (L - lo))
        moment += sum(weight(point(i, lm.position_m), lm.mass_kg)
                      for lm in all_lumped_masses(boom) if lm.link == i + 1 and out(i, lm.position_m))
    if boom.hose is not None:  # hanging from the tip's pipe outlet, as in `boompump.boom.statics`
        from boompump.boom.hose import hose_layout

        layout = hose_layout(boom)
        hose_mass = sum(seg.mass_kg for seg in layout.segments) + layout.bend_mass_kg
        moment += weight(point(n - 1, boom.links[-1].length_m, boom.pipeline.offset_m), hose_mass)
    forces = cylinder_forces_n(boom, angles_rad)
    for j, joint in enumerate(boom.joints):
        cyl = joint.cylinder
        if cyl is None:
            continue
        rod = (j + 1, cyl.distal_anchor_m[0], point(j, *cyl.distal_anchor_m))
        if j == 0:
            bar = (0, cyl.proximal_anchor_m[1], np.array(cyl.proximal_anchor_m, dtype=float))
            bar_out = spot.link == 0 and -cyl.proximal_anchor_m[1] < spot.position_m
        else:
            xb = boom.links[j - 1].length_m + cyl.proximal_anchor_m[0]
            bar = (j, xb, point(j - 1, xb, cyl.proximal_anchor_m[1]))
            bar_out = out(j - 1, xb)
        rod_out = out(j, rod[1])
        if rod_out == bar_out:
            continue
        u = rod[2] - bar[2]
        u = u / np.linalg.norm(u)
        f, p = (forces[j] * u, rod[2]) if rod_out else (-forces[j] * u, bar[2])
        moment += (p[0] - c[0]) * f[1] - (p[1] - c[1]) * f[0]
    # the inboard part holds the outboard loads: its moment on the outboard part is −moment; hogging positive
    if spot.link == 0:
        return float(moment)  # the column: n = +x, t = +z, top fibre on the boom side (compressed by the boom's weight)
    return float(-moment)
