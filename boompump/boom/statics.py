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
"""

from __future__ import annotations

import math

import numpy as np

from boompump.boom import cylinders
from boompump.boom.boomfile import GRAVITY_M_S2, Boom
from boompump.boom.structure import link_pieces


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
