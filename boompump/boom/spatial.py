"""The spatial boom (issue 16): lateral bending, torsion, the slew drive and the chassis compliance, as data.

A boom file with ``planar = false`` describes a boom that bends in two planes and twists on a slewing turret; its
extra keys are parsed and validated here (docs/boom-file.md, "The spatial boom"), once, like every boom-file key:

* per link ``EI_lateral_Nm2`` (bending about the link's vertical axis, N m²), ``GJ_Nm2`` (torsion, N m²) and
  ``torsional_inertia_per_length_kgm`` (the structure's polar mass moment per length, kg m). A link with a
  ``[links.section]`` box may leave them out; they are then derived from the box (height h, width b, flange t_f,
  web t_w):

      I_lat = [h b³ − (h − 2 t_f)(b − 2 t_w)³] / 12
      J     = 4 A_m² / (2 (b − t_w)/t_f + 2 (h − t_f)/t_w),   A_m = (b − t_w)(h − t_f)      (Bredt, thin-walled box)
      G     = E / 2.6                                                                     (steel, ν = 0.3)
      EI_lateral = c E I_lat,   GJ = c G J,   c = EI_Nm2 / (E I)                          (the file's calibration)
      ρ I_p = μ (I + I_lat) / A                                      (μ the link's mass_per_length_kg_m)

  so the lateral and torsional stiffnesses carry the same calibration factor c as the in-plane EI_Nm2 relative to
  the section (1.00 within 2 % for boom40, whose plates reproduce the calibrated EI), and the polar inertia is the
  file's structural mass spread like the box's plates (its radius of gyration (I + I_lat)/A).
* ``[pipeline] lateral_offset_m``: the pipe's axis beside the link axis (m, + toward +y), default 0.0: one number for
  every link, or a list of one per link (the line on the side of the box, crossing over at the joints where two
  links' values differ: `boompump.coupling.pipe_spatial`, "The crossover"; only with the swivel crossing).
* per lumped mass ``rot_inertia_lateral_kgm2`` (about the link's vertical axis; default ``rot_inertia_kgm2``:
  the hinge hardware is about as wide as it is tall) and ``rot_inertia_torsion_kgm2`` (about the link axis;
  default `LUMPED_TORSION_FRACTION` x ``rot_inertia_kgm2``).
* ``[slew]`` (optional: absent, the turret is fixed): the turret's inertia about the vertical axis, the drive's
  stiffness and damping at the turret, the slew range, rate and acceleration limits.
* ``[base]`` (optional: absent, the chassis is rigid): the roll and pitch stiffness of the chassis on its
  outriggers, each optional (absent: rigid about that axis).

The model's torsional inertia of a link (`link_torsional_inertia_kgm`) is the structure's plus the pipe's
(its mass per length times its squared distance from the link axis, offset_m² + y_i², y_i that link's lateral
offset), raised, if
needed, to the floor `torsion_inertia_floor_kgm` that keeps the explicit stiffness integration stable.
This module does not import the boom file module (which imports it); it reads a `Boom` by its attributes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from boompump.errors import InputError
from boompump.tables import Table

if TYPE_CHECKING:
    from boompump.boom.sections import Section

#: G = E / (2 (1 + ν)) with ν = 0.3 for structural steel (EN 1993-1-1 3.2.6: G ≈ 81 GPa).
E_OVER_G = 2.6
#: Default torsional inertia of a lumped mass as a fraction of its rot_inertia_kgm2: hinge hardware (pins across
#: the box's width, bosses at its sides) sits closer to the link axis in the cross-section than along it.
LUMPED_TORSION_FRACTION = 0.5
#: The torsion chain's highest frequency is kept below OMEGA_DT_MAX / dt (rad/s): MuJoCo integrates joint
#: stiffness explicitly, stable for ω dt < 2 undamped (notes/mujoco4.md); 1.8 leaves a margin (286 Hz at 1 ms).
OMEGA_DT_MAX = 1.8
#: The root link's first lateral hinge sits at this fraction of an element length from the turret (not at h/2):
#: the chain's one second-order boundary is the clamp (`lateral_hinges`). 1/sqrt(6) is the measured optimum.
ROOT_LATERAL_HINGE_FRACTION = 1.0 / math.sqrt(6.0)

RANGES: dict[str, dict[str, float | bool]] = {
    "links[].EI_lateral_Nm2": {"positive": True, "lo": 1e4, "hi": 1e15},
    "links[].GJ_Nm2": {"positive": True, "lo": 1e4, "hi": 1e15},
    "links[].torsional_inertia_per_length_kgm": {"nonneg": True, "hi": 1e3},
    "lumped_masses[].rot_inertia_lateral_kgm2": {"nonneg": True, "hi": 1e7},
    "lumped_masses[].rot_inertia_torsion_kgm2": {"nonneg": True, "hi": 1e7},
    "slew.turret_inertia_kgm2": {"positive": True, "hi": 1e7},
    "slew.stiffness_Nm_per_rad": {"positive": True, "lo": 1e4, "hi": 1e12},
    "slew.damping_Nms_per_rad": {"nonneg": True, "hi": 1e10},
    "slew.max_rate_deg_s": {"positive": True, "hi": 90.0},
    "slew.max_acceleration_deg_s2": {"positive": True, "hi": 360.0},
    "base.roll_stiffness_Nm_per_rad": {"positive": True, "lo": 1e5, "hi": 1e13},
    "base.pitch_stiffness_Nm_per_rad": {"positive": True, "lo": 1e5, "hi": 1e13},
}


@dataclass(frozen=True)
class LinkSpatial:
    EI_lateral_Nm2: float  # bending about the link's vertical (z) axis, N m²
    GJ_Nm2: float  # torsion about the link axis, N m²
    torsional_inertia_per_length_kgm: float  # the structure's polar mass moment per length, kg m (pipe added later)


@dataclass(frozen=True)
class Slew:
    turret_inertia_kgm2: float  # turret about the slew (vertical) axis
    stiffness_Nm_per_rad: float  # the drive's oil column and gear train, as seen at the turret
    damping_Nms_per_rad: float
    angle_limits_rad: tuple[float, float]
    max_rate_rad_s: float
    max_acceleration_rad_s2: float


@dataclass(frozen=True)
class Base:
    roll_stiffness_Nm_per_rad: float | None  # about world x at ground level; None: rigid
    pitch_stiffness_Nm_per_rad: float | None  # about world y at ground level; None: rigid


@dataclass(frozen=True)
class Spatial:
    """The spatial keys of a boom file: per link, per lumped mass (by name), the pipe's lateral offset, the slew
    drive and the base. A planar boom carries what its file gives (or its sections derive) but its model uses none."""

    links: tuple[LinkSpatial | None, ...]
    lumped: dict[str, tuple[float, float]]  # name -> (rot_inertia_lateral_kgm2, rot_inertia_torsion_kgm2)
    lateral_offsets_m: tuple[float, ...] = ()  # the pipe beside each link's axis, m (+ toward +y); () all 0
    slew: Slew | None = None
    base: Base | None = None

    def link_lateral_offset_m(self, i: int) -> float:
        """The pipe's lateral offset on link i (0-based), m."""
        return self.lateral_offsets_m[i] if self.lateral_offsets_m else 0.0

    @property
    def lateral_offset_m(self) -> float | None:
        """The pipe's lateral offset common to every link, m (0.0 without links); None where the links' differ
        (the line crosses over: `link_lateral_offset_m`)."""
        values = set(self.lateral_offsets_m)
        return 0.0 if not values else values.pop() if len(values) == 1 else None

    @property
    def crosses_over(self) -> bool:
        """Whether the pipe changes sides at a joint (two consecutive links' lateral offsets differ)."""
        return self.lateral_offset_m is None

    def lumped_inertias(self, name: str) -> tuple[float, float]:
        """(lateral, torsional) rotary inertia of a lumped mass, kg m²; 0 for masses the file does not list
        (the cylinders' halves, which sit on the link axis as points)."""
        return self.lumped.get(name, (0.0, 0.0))


def box_properties(section: "Section") -> tuple[float, float]:
    """(I_lat m⁴, Bredt's J m⁴) of a box section (module docstring)."""
    h, b, tf, tw = section.height_m, section.width_m, section.flange_thickness_m, section.web_thickness_m
    i_lat = (h * b**3 - (h - 2.0 * tf) * (b - 2.0 * tw) ** 3) / 12.0
    a_m = (b - tw) * (h - tf)
    j = 4.0 * a_m**2 / (2.0 * (b - tw) / tf + 2.0 * (h - tf) / tw)
    return i_lat, j


def parse_link(t: Table, section: "Section | None", ei_nm2: float, mu_kg_m: float, planar: bool) -> LinkSpatial | None:
    """A link's spatial keys, given or derived from its box section; None for a planar boom's link that has neither.
    A spatial boom's link must have them (or a box to derive them from)."""
    box = section is not None and section.height_m is not None
    derived = {}
    if box:
        i_lat, j = box_properties(section)
        c = ei_nm2 / section.EI_Nm2
        e = section.youngs_modulus_pa
        derived = {"EI_lateral_Nm2": c * e * i_lat, "GJ_Nm2": c * e / E_OVER_G * j,
                   "torsional_inertia_per_length_kgm": mu_kg_m * (section.second_moment_m4 + i_lat) / section.area_m2}
    keys = ("EI_lateral_Nm2", "GJ_Nm2", "torsional_inertia_per_length_kgm")
    values = {}
    for key in keys:
        if t.has(key) or key in derived or not planar:
            if not t.has(key) and key not in derived:
                raise InputError(f"{t.path}.{key}: missing; a spatial boom (planar = false) needs it for a link "
                                 f"without a [links.section] box to derive it from (docs/boom-file.md)")
            values[key] = t.number(key, derived.get(key, ...), **RANGES[f"links[].{key}"])
    if len(values) < len(keys):
        return None
    return LinkSpatial(**values)


def parse_lumped(t: Table, rot_inertia_kgm2: float) -> tuple[float, float]:
    """A lumped mass's (lateral, torsional) rotary inertias, kg m², with the module docstring's defaults."""
    lat = t.number("rot_inertia_lateral_kgm2", rot_inertia_kgm2, **RANGES["lumped_masses[].rot_inertia_lateral_kgm2"])
    tor = t.number("rot_inertia_torsion_kgm2", LUMPED_TORSION_FRACTION * rot_inertia_kgm2,
                   **RANGES["lumped_masses[].rot_inertia_torsion_kgm2"])
    return lat, tor


def parse_slew(t: Table | None) -> Slew | None:
    """``[slew]``: None if absent (the turret is fixed)."""
    if t is None:
        return None
    lo, hi = t.vector("angle_limits_deg", 2, (-182.5, 182.5))
    if not lo <= 0.0 <= hi or lo == hi or lo < -720.0 or hi > 720.0:
        raise InputError(f"{t.path}.angle_limits_deg: must be [lower, upper] deg with lower <= 0 <= upper, lower < "
                         f"upper, within [-720, 720], got [{lo:g}, {hi:g}]")
    r = {k.split(".")[1]: v for k, v in RANGES.items() if k.startswith("slew.")}
    slew = Slew(
        turret_inertia_kgm2=t.number("turret_inertia_kgm2", **r["turret_inertia_kgm2"]),
        stiffness_Nm_per_rad=t.number("stiffness_Nm_per_rad", **r["stiffness_Nm_per_rad"]),
        damping_Nms_per_rad=t.number("damping_Nms_per_rad", 0.0, **r["damping_Nms_per_rad"]),
        angle_limits_rad=(math.radians(lo), math.radians(hi)),
        max_rate_rad_s=math.radians(t.number("max_rate_deg_s", **r["max_rate_deg_s"])),
        max_acceleration_rad_s2=math.radians(t.number("max_acceleration_deg_s2", **r["max_acceleration_deg_s2"])),
    )
    t.done()
    return slew


def parse_base(t: Table | None) -> Base | None:
    """``[base]``: None if absent (rigid chassis); each stiffness None where the file leaves it out (rigid)."""
    if t is None:
        return None
    k = {key: t.number(key, None, **RANGES[f"base.{key}"])
         for key in ("roll_stiffness_Nm_per_rad", "pitch_stiffness_Nm_per_rad")}
    t.done()
    return Base(**k)


#: the range of ``[pipeline] lateral_offset_m``, m (each link's)
LATERAL_OFFSET_RANGE_M = (-5.0, 5.0)


def parse_lateral_offsets(p: Table, n_links: int, pipeline) -> tuple[float, ...]:
    """``[pipeline] lateral_offset_m``: one number (every link) or a list of ``n_links`` numbers, each in
    `LATERAL_OFFSET_RANGE_M`; per link. Offsets that differ between links (a crossover) need the swivel crossing
    (``joint_crossing = "swivel"`` with ``offset_m`` > 0: the crossover runs along the pin between two elbows)."""
    lo, hi = LATERAL_OFFSET_RANGE_M
    name = p._name("lateral_offset_m")
    v = p.raw("lateral_offset_m", 0.0, "a number")
    kind = f"a number in [{lo}, {hi}] or a list of {n_links} such numbers (one per link)"

    def value(x) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not lo <= x <= hi:
            raise InputError(f"{name}: must be {kind}, got {v!r}")
        return float(x)

    values = tuple(value(x) for x in v) if isinstance(v, list) else (value(v),) * n_links
    if len(values) != n_links:
        raise InputError(f"{name}: must be {kind}, got a list of {len(values)}")
    if len(set(values)) > 1 and not (pipeline.joint_crossing == "swivel" and pipeline.offset_m > 0.0):
        raise InputError(f"{name}: offsets that differ between links (a crossover) need joint_crossing = \"swivel\" "
                         f"and offset_m > 0 (the pipe crosses along the pin)")
    return values


def parse_spatial(top: Table, planar: bool, links: list, lumped: dict, lateral_offsets_m: tuple[float, ...]) -> Spatial:
    """The top-level spatial tables and the per-link and per-mass values read in the boom file's loops."""
    slew = parse_slew(top.table("slew", None))
    base = parse_base(top.table("base", None))
    if planar and (slew is not None or base is not None):
        raise InputError(f"{'slew' if slew is not None else 'base'}: only for a spatial boom; set planar = false "
                         f"(docs/boom-file.md)")
    return Spatial(tuple(links), dict(lumped), tuple(lateral_offsets_m), slew, base)


# ----------------------------------------------------------------------------------------
# Derived model values


def torsion_inertia_floor_kgm(boom, i: int) -> float:
    """The lowest polar inertia per length (kg m) of link i (0-based) whose torsion chain stays below
    `OMEGA_DT_MAX` / dt: by Gershgorin's theorem the chain's ω² ≤ 4 GJ / (ρI_p h²) (an interior piece of inertia
    ρI_p h between two springs GJ/h, and the free tip's half piece alike), so ρI_p ≥ 4 GJ dt² / (h OMEGA_DT_MAX)²."""
    link = boom.links[i]
    h = link.length_m / link.elements
    dt = boom.simulation.timestep_s
    return 4.0 * boom.spatial.links[i].GJ_Nm2 * (dt / (h * OMEGA_DT_MAX)) ** 2


def lateral_hinges(boom, i: int) -> list[tuple[float, float]]:
    """The lateral-bending hinges of link i (0-based), k = 1..N: (position of the hinge axis along the link from its
    root, m; stiffness, N m/rad).

    Every link but the first: the in-plane hinges' points (k − 1/2) h, each EI_lateral/h, like the planar chain.
    Laterally the main joints are rigid, so the links form one continuous beam from the turret to the tip whose only
    boundaries are the free tip and the root, where link 1 is clamped to the turret (the slew drive turns the turret,
    not the clamp). A midpoint-hinge chain of rigid pieces with their exact mass and rotary inertia is fourth-order
    accurate inside a uniform beam and at a free or pinned end, but only second order at a clamp: there the clamped
    piece's rotation, not the beam's slope, is held (the rotation of a piece is the slope times
    tan(βh/2)/(βh/2) for a bending wave, tanh for the clamp's decaying wave), which makes the chain stiff by
    ≈ 0.23 / 0.80 / 1.30 % on a uniform cantilever's first three modes at 10 elements. Link 1's first hinge is
    therefore placed at ``ROOT_LATERAL_HINGE_FRACTION`` h = h/√6 from the root, on the same pieces (its axis on the
    root piece's side of the piece it turns), and each of the first two hinges carries the compliance between the
    centres of the pieces on either side of it (the clamp, (h/√6 + 3h/2)/2, 2h): k₁ = EI_lateral/c₁,
    k₂ = EI_lateral/(2h − c₁), c₁ = (1/√6 + 3/2) h/2 (for one element the tip's 'centre' L: k₁ = EI_lateral/L).
    Measured on a uniform cantilever: −0.005 / −0.06 / −0.15 % at 10 elements, −0.0006 / −0.008 / −0.022 % at 20
    (order ~3 instead of 2); the optimum fraction converges to 1/√6 (0.4088 at 40 elements, 0.4085 at 80); an elastic
    root (a spring and inertia on the turret) also gains, a pinned root stays ~third order (tests/test_spatial.py).
    The in-plane chain is the planar model's, untouched."""
    link = boom.links[i]
    n = link.elements
    h = link.length_m / n
    ei = boom.spatial.links[i].EI_lateral_Nm2
    hinges = [((k - 0.5) * h, ei / h) for k in range(1, n + 1)]
    if i == 0:
        a = ROOT_LATERAL_HINGE_FRACTION * h
        c1 = 0.5 * (a + 1.5 * h) if n > 1 else link.length_m
        hinges[0] = (a, ei / c1)
        if n > 1:
            hinges[1] = (hinges[1][0], ei / (2.0 * h - c1))
    return hinges


def link_torsional_inertia_kgm(boom, i: int) -> float:
    """The polar mass moment per length (kg m) of link i (0-based) that the spatial model uses: the structure's,
    plus the pipe's (steel and concrete if filled) at (offset_m, y_i) from the link axis (y_i its lateral offset on
    this link), raised to `torsion_inertia_floor_kgm` if below it."""
    sp = boom.spatial
    pipe = boom.pipeline.mass_per_length_kg_m * (boom.pipeline.offset_m**2 + sp.link_lateral_offset_m(i)**2)
    value = sp.links[i].torsional_inertia_per_length_kgm + pipe
    return max(value, torsion_inertia_floor_kgm(boom, i))
