"""The boom structure (paper section III-A): each link's Euler-Bernoulli beam as a chain of rigid pieces.

Discretization (a "rigid finite element" chain, springs at element midpoints): a link of length
L with N elements of length h = L/N becomes N + 1 rigid pieces — a half piece [0, h/2], N − 1
full pieces, a half piece [L − h/2, L] — joined by N hinges at the element midpoints
x_k = (k − 1/2) h, each of rotational stiffness EI/h (N m/rad). The bending compliance of each
element is lumped into its midpoint hinge (midpoint quadrature of ∫κ dx), and each piece
carries exactly the distributed mass and rotary inertia of the beam it replaces. The scheme is
second-order accurate (frequency error ∝ (βh)², about +0.9 % on a cantilever's third mode at
N = 12, +0.06 % on the first) and the rigid half pieces at both ends let the main joints and the
cylinder anchors sit on rigid bodies. Lumped masses are carried by the piece that contains them.
This replaces the paper's floating-frame FE beams: the rigid motion θ of eq. (1) is the main
joint angle, the elastic coordinates d are the midpoint hinge angles.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from boompump.boom.boomfile import Boom, LumpedMass
from boompump.boom.spatial import link_torsional_inertia_kgm


@dataclass(frozen=True)
class Piece:
    """One rigid body of a link chain. Positions are along the link from its root, m."""

    link: int  # 0-based
    index: int  # 0..N
    start_m: float
    length_m: float
    mass_kg: float
    com_m: float  # along the link from its root
    rot_inertia_kgm2: float  # about the piece's centre of mass, axis normal to the boom plane
    hinge_stiffness_Nm_per_rad: float  # of the elastic hinge at start_m (0 for the root piece)
    # The spatial boom only (`boompump.boom.spatial`; 0 in a planar one): rotary inertias about the piece's vertical
    # (z) axis and about the link axis (x), and the lateral-bending and torsion hinges' stiffness EI_lat/h and GJ/h.
    rot_inertia_lateral_kgm2: float = 0.0
    rot_inertia_torsion_kgm2: float = 0.0
    lateral_stiffness_Nm_per_rad: float = 0.0
    torsion_stiffness_Nm_per_rad: float = 0.0

    @property
    def name(self) -> str:
        return f"link{self.link + 1}_seg{self.index:02d}"


def all_lumped_masses(boom: Boom) -> list[LumpedMass]:
    """The file's lumped masses plus the cylinders' halves (barrel at the proximal anchor, rod end at the distal one).

    A cylinder's half mass is placed on the link axis at the anchor's along-link coordinate (clipped to the link),
    which is how `describe` reports it; the base carries joint 0's barrel, so that half is not on the boom.
    """
    masses = list(boom.lumped_masses)
    for j, joint in enumerate(boom.joints):
        cyl = joint.cylinder
        if cyl is None or cyl.mass_kg == 0:
            continue
        half = 0.5 * cyl.mass_kg
        if j > 0:
            proximal = boom.links[j - 1]
            x = float(np.clip(proximal.length_m + cyl.proximal_anchor_m[0], 0.0, proximal.length_m))
            masses.append(LumpedMass(f"{joint.name}_cylinder_barrel", j, x, half, 0.0))
        distal = boom.links[j]
        x = float(np.clip(cyl.distal_anchor_m[0], 0.0, distal.length_m))
        masses.append(LumpedMass(f"{joint.name}_cylinder_rod", j + 1, x, half, 0.0))
    return masses


def piece_index(boom: Boom, i: int, position_m: float) -> int:
    """The piece of link i (0-based) that carries a point at ``position_m`` along it: the piece whose span contains it,
    a point on a boundary belonging to the piece that starts there, the tip to the last piece."""
    n = boom.links[i].elements
    h = boom.links[i].length_m / n
    starts = np.r_[0.0, (np.arange(1, n + 1) - 0.5) * h]
    return min(int(np.searchsorted(starts, position_m, side="right")) - 1, n)


def link_pieces(boom: Boom, i: int) -> list[Piece]:
    """The rigid pieces of link i (0-based), root first."""
    link = boom.links[i]
    n = link.elements
    h = link.length_m / n
    mu = boom.link_mass_per_length_kg_m(i)
    starts = np.r_[0.0, (np.arange(1, n + 1) - 0.5) * h]
    lengths = np.r_[0.5 * h, np.full(n - 1, h), 0.5 * h]
    lumped = [m for m in all_lumped_masses(boom) if m.link == i + 1]
    pieces = []
    # Each lumped mass belongs to the piece whose span contains it (the tip point to the last piece).
    owner = [piece_index(boom, i, m.position_m) for m in lumped]
    for k, (s, l) in enumerate(zip(starts, lengths)):
        mine = [m for m, o in zip(lumped, owner) if o == k]
        m_beam = mu * l
        c_beam = s + 0.5 * l
        mass = m_beam + sum(m.mass_kg for m in mine)
        com = (m_beam * c_beam + sum(m.mass_kg * m.position_m for m in mine)) / mass
        inertia = m_beam * l * l / 12.0 + m_beam * (c_beam - com) ** 2
        inertia += sum(m.rot_inertia_kgm2 + m.mass_kg * (m.position_m - com) ** 2 for m in mine)
        stiffness = link.EI_Nm2 / h if k > 0 else 0.0
        piece = Piece(i, k, float(s), float(l), float(mass), float(com), float(inertia), float(stiffness))
        if not boom.planar:
            piece = _spatial_piece(boom, i, piece, m_beam, c_beam, mine, h)
        pieces.append(piece)
    return pieces


def _spatial_piece(boom: Boom, i: int, piece: Piece, m_beam: float, c_beam: float, mine: list[LumpedMass],
                   h: float) -> Piece:
    """A spatial boom's piece: the lateral rotary inertia like the in-plane one (the beam's m l²/12 and the lumped
    masses' parallel-axis terms) with the lumped masses' lateral inertias, the torsional one the link's polar inertia
    per length (`boompump.boom.spatial.link_torsional_inertia_kgm`) times the piece length plus the lumped masses'
    (on the link axis: no parallel-axis term), and the hinges' stiffness EI_lat/h and GJ/h."""
    sp = boom.spatial
    lat = m_beam * piece.length_m**2 / 12.0 + m_beam * (c_beam - piece.com_m) ** 2
    lat += sum(sp.lumped_inertias(m.name)[0] + m.mass_kg * (m.position_m - piece.com_m) ** 2 for m in mine)
    tor = link_torsional_inertia_kgm(boom, i) * piece.length_m + sum(sp.lumped_inertias(m.name)[1] for m in mine)
    # A rigid body's inertias obey I_x <= I_y + I_z; a short piece's Euler-Bernoulli bending inertias (m l²/12, no
    # section rotary inertia) can fall below its torsional one: then both are raised by the least amount that makes
    # the body physical (the section's own rotary inertia, which a real box has: ρI_y + ρI_z = ρI_p per length).
    # Not reached at boom40-spatial's 3 elements per link (its in-plane inertias stay exactly boom40's).
    extra = max(0.0, 0.5 * (tor - lat - piece.rot_inertia_kgm2))
    link = sp.links[i]
    hinge = piece.index > 0
    return replace(piece, rot_inertia_kgm2=piece.rot_inertia_kgm2 + extra,
                   rot_inertia_lateral_kgm2=float(lat + extra), rot_inertia_torsion_kgm2=float(tor),
                   lateral_stiffness_Nm_per_rad=float(link.EI_lateral_Nm2 / h) if hinge else 0.0,
                   torsion_stiffness_Nm_per_rad=float(link.GJ_Nm2 / h) if hinge else 0.0)
