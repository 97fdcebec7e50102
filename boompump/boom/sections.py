"""Cross-sections of the boom's links and turret, and the monitored sections ("hot spots") of the fatigue check.

A link is a welded box (paper section III: the links are box beams; the boom file gives one uniform section per
link) of outer height h, width b, flange thickness t_f (top and bottom plates) and web thickness t_w, or its
properties given directly. For a doubly symmetric box (m, m², m⁴, m³):

    A = b h − (b − 2 t_w)(h − 2 t_f)
    I = [b h³ − (b − 2 t_w)(h − 2 t_f)³] / 12                                   (about the horizontal axis)
    W_top = W_bottom = I / (h / 2)

and a fibre's normal stress under an axial force N (N, tension positive) and a bending moment M (N m, positive when
the top fibre is in tension: hogging, what a cantilevered boom carries) is

    σ_top = N/A + M/W_top,    σ_bottom = N/A − M/W_bottom                     (Pa; MPa in the outputs)

The link's bending stiffness EI_Nm2 stays the boom file's calibrated number (it sets f1 = 0.47 Hz); a section
must agree with it: |E·I − EI| ≤ `EI_TOLERANCE` · EI, or, where a link gives no EI_Nm2, EI = E·I. The turret
(link 0 of a hot spot) is the slewing column under the joint-0 pivot, a box about the horizontal axis normal to
the boom plane, its "top" fibre the one on the boom's side.

A hot spot names a place (link, position along it from the link's root, m; on the turret, the depth below the
pivot), its EN 1993-1-9 detail category ΔσC (MPa, Table 8.1-8.10) and the partial factor γMf (Table 3.1).
Parsed and validated here, once, like every boom-file table; docs/boom-file.md documents the keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from boompump.errors import InputError
from boompump.fatigue import DETAIL_CATEGORIES_MPA
from boompump.tables import Table

#: Allowed relative mismatch between a section's E·I and the link's EI_Nm2 (the plates are rounded to 0.1 mm;
#: 2 % of EI moves f1 by 1 %, the boom's verified accuracy against independent finite elements).
EI_TOLERANCE = 0.02
#: Steel defaults: E of structural steel (EN 1993-1-1 3.2.6), the yield strength of S700MC (EN 10149-2).
STEEL_E_PA = 210e9
STEEL_YIELD_PA = 700e6


@dataclass(frozen=True)
class Section:
    """A beam cross-section: area A (m²), second moment I (m⁴) about the bending axis, elastic section moduli of the
    top and bottom fibres (m³), the steel's E and yield strength (Pa), and the box's outer dimensions if it is one."""

    area_m2: float
    second_moment_m4: float
    section_modulus_top_m3: float
    section_modulus_bottom_m3: float
    youngs_modulus_pa: float = STEEL_E_PA
    yield_strength_pa: float = STEEL_YIELD_PA
    height_m: float | None = None
    width_m: float | None = None
    flange_thickness_m: float | None = None
    web_thickness_m: float | None = None

    @property
    def EI_Nm2(self) -> float:
        return self.youngs_modulus_pa * self.second_moment_m4

    def stresses_pa(self, axial_force_n, bending_moment_nm):
        """(σ_top, σ_bottom), Pa, of N (tension positive) and M (top fibre in tension positive)."""
        n_a = axial_force_n / self.area_m2
        return n_a + bending_moment_nm / self.section_modulus_top_m3, n_a - bending_moment_nm / self.section_modulus_bottom_m3

    def as_dict(self) -> dict:
        d = {"area_m2": self.area_m2, "second_moment_m4": self.second_moment_m4,
             "section_modulus_top_m3": self.section_modulus_top_m3,
             "section_modulus_bottom_m3": self.section_modulus_bottom_m3,
             "youngs_modulus_pa": self.youngs_modulus_pa, "yield_strength_pa": self.yield_strength_pa}
        if self.height_m is not None:
            d |= {"height_m": self.height_m, "width_m": self.width_m, "flange_thickness_m": self.flange_thickness_m,
                  "web_thickness_m": self.web_thickness_m}
        return d


def box_section(height_m: float, width_m: float, flange_thickness_m: float, web_thickness_m: float,
                youngs_modulus_pa: float = STEEL_E_PA, yield_strength_pa: float = STEEL_YIELD_PA) -> Section:
    """The welded box of the module docstring's equations."""
    h, b, tf, tw = height_m, width_m, flange_thickness_m, web_thickness_m
    hi, bi = h - 2.0 * tf, b - 2.0 * tw
    area = b * h - bi * hi
    inertia = (b * h**3 - bi * hi**3) / 12.0
    w = inertia / (0.5 * h)
    return Section(area, inertia, w, w, youngs_modulus_pa, yield_strength_pa, h, b, tf, tw)


@dataclass(frozen=True)
class HotSpot:
    """A monitored section: where (link 1.. from the root, 0 for the turret; position along it, m) and its fatigue
    detail (EN 1993-1-9 category ΔσC, MPa, and the partial factor γMf)."""

    name: str
    link: int
    position_m: float
    detail_category_mpa: float
    gamma_mf: float
    description: str = ""


@dataclass(frozen=True)
class Sections:
    """The boom's sections: one per link (None where the file gives none), the turret's column (None: no turret
    section) at ``turret_depth_m`` below the joint-0 pivot at most, and the hot spots."""

    links: tuple[Section | None, ...]
    turret: Section | None = None
    turret_depth_m: float | None = None
    hot_spots: tuple[HotSpot, ...] = ()


def parse_turret(t: Table | None, base_height_m: float) -> tuple[Section | None, float | None]:
    """``[turret]``: the slewing column's ``section`` and ``column_depth_m`` (the pivot to the slewing bearing)."""
    if t is None:
        return None, None
    depth = t.number("column_depth_m", positive=True, hi=max(base_height_m, 1e-3))
    section = parse_section(t.table("section"), 1.0, 1.0)
    t.done()
    return section, depth


def parse_section(t: Table | None, default_height_m: float, default_width_m: float) -> Section | None:
    """A ``section`` table (a box by its plates, or A, I and the section moduli given directly); None if absent."""
    if t is None:
        return None
    e = t.number("youngs_modulus_pa", STEEL_E_PA, lo=1e9, hi=1e12)
    fy = t.number("yield_strength_pa", STEEL_YIELD_PA, lo=1e7, hi=5e9)
    if t.has("second_moment_m4"):
        area = t.number("area_m2", positive=True, hi=10.0)
        inertia = t.number("second_moment_m4", positive=True, hi=10.0)
        w_top = t.number("section_modulus_top_m3", positive=True, hi=10.0)
        w_bot = t.number("section_modulus_bottom_m3", w_top, positive=True, hi=10.0)
        t.done()
        return Section(area, inertia, w_top, w_bot, e, fy)
    h = t.number("height_m", default_height_m, positive=True, hi=5.0)
    b = t.number("width_m", default_width_m, positive=True, hi=5.0)
    tf = t.number("flange_thickness_m", positive=True, hi=1.0)
    tw = t.number("web_thickness_m", positive=True, hi=1.0)
    if 2.0 * tf >= h:
        raise InputError(f"{t.path}.flange_thickness_m: two flanges of {tf:g} m do not fit in the box's height "
                         f"{h:g} m; must be below {0.5 * h:g} m")
    if 2.0 * tw >= b:
        raise InputError(f"{t.path}.web_thickness_m: two webs of {tw:g} m do not fit in the box's width {b:g} m; "
                         f"must be below {0.5 * b:g} m")
    t.done()
    return box_section(h, b, tf, tw, e, fy)


def check_stiffness(section: Section, ei_nm2: float | None, path: str) -> float:
    """The link's EI (N m²): the file's, checked against the section within `EI_TOLERANCE`, or the section's."""
    if ei_nm2 is None:
        return section.EI_Nm2
    mismatch = abs(section.EI_Nm2 - ei_nm2) / ei_nm2
    if mismatch > EI_TOLERANCE:
        raise InputError(f"{path}.section: E·I = {section.EI_Nm2:.4g} N m² disagrees with EI_Nm2 = {ei_nm2:.4g} by "
                         f"{100 * mismatch:.1f} %; allowed {100 * EI_TOLERANCE:g} % (or leave EI_Nm2 out)")
    return ei_nm2


def parse_hot_spots(tables: list[Table], link_lengths_m: list[float], turret_depth_m: float | None) -> tuple[HotSpot, ...]:
    """``[[hot_spots]]``: each on an existing link (1..n) within its length, or on the turret (0) if it has a section."""
    spots, names = [], set()
    n = len(link_lengths_m)
    for t in tables:
        name = t.string("name")
        if name in names:
            raise InputError(f"{t.path}.name: {name!r} is used twice; hot-spot names must be unique")
        names.add(name)
        link = t.integer("link", lo=0, hi=n)
        if link == 0 and turret_depth_m is None:
            raise InputError(f"{t.path}.link: 0 is the turret, which has no [turret] section in this boom file")
        length = turret_depth_m if link == 0 else link_lengths_m[link - 1]
        pos = t.number("position_m", nonneg=True)
        if pos > length:
            where = "the turret's column depth" if link == 0 else f"link {link}'s length"
            raise InputError(f"{t.path}.position_m: {pos:g} m is past {where}; allowed 0..{length:g} m")
        cat = t.number("detail_category_mpa", positive=True)
        if cat not in DETAIL_CATEGORIES_MPA:
            allowed = ", ".join(f"{c:g}" for c in sorted(DETAIL_CATEGORIES_MPA, reverse=True))
            raise InputError(f"{t.path}.detail_category_mpa: {cat:g} is not an EN 1993-1-9 detail category; "
                             f"allowed {allowed}")
        gamma = t.number("gamma_mf", 1.15)
        if not (gamma > 0.0 and math.isfinite(gamma)) or gamma > 3.0:
            raise InputError(f"{t.path}.gamma_mf: must be a partial factor above 0 (EN 1993-1-9 Table 3.1: 1.0-1.35), "
                             f"got {gamma:g}")
        spots.append(HotSpot(name, link, pos, cat, gamma, t.string("description", "")))
        t.done()
    return tuple(spots)
