"""The boom definition file (TOML): schema, defaults and validation at the edge.

A boom file describes the paper's section III boom as data: links (flexible beams), the pipeline they carry, the
main joints with their hydraulic cylinders, lumped masses, the damping model of eq. (5) with its identification
targets, and named configurations; with ``planar = false`` also the spatial boom's keys (`boompump.boom.spatial`).
Every key is documented in docs/boom-file.md. The inner code trusts what `load_boom` returns: all checks happen
here, once, and every failure is an `InputError` whose one-line message names the field and says what is allowed.

Conventions: SI units; angles in the file are degrees (``*_deg``), inside radians. Joint ``i`` (0-based) sits at
the root of link ``i + 1``; joint 0 is between the base (turret) and link 1. A joint angle is the rigid-body angle
of a link's chord relative to the previous link's chord (joint 0: relative to horizontal), positive raising the link.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from boompump.boom import cylinders, spatial as sp
from boompump.boom.chambers import Hydraulics, parse_hydraulics
from boompump.boom.configurations import check_angles, check_configuration_slews, parse_configurations
from boompump.boom.cylinders import Cylinder
from boompump.boom.hose import Hose, parse_hose
from boompump.boom.sections import Sections, check_stiffness, parse_hot_spots, parse_section, parse_turret
from boompump.errors import InputError
from boompump.tables import Table

#: Elements per link when a link does not say: the midpoint-spring chain's third cantilever
#: frequency is within 1 % of Euler-Bernoulli from 12 elements on (see docs/boom-file.md).
DEFAULT_ELEMENTS = 12
#: Where the boom file's keys are documented (named in the unknown-key error).
DOCS = "docs/boom-file.md"
GRAVITY_M_S2 = 9.81


# The allowed ranges of the magnitudes other code may override (the uncertainty ensembles), as the keyword bounds of
# `boompump.tables.Table.number`; documented in docs/boom-file.md. The other keys carry their bounds inline.
RANGES: dict[str, dict[str, float | bool]] = {
    "pipeline.steel_mass_per_length_kg_m": {"nonneg": True, "hi": 1e3},
    "pipeline.concrete_density_kg_m3": {"positive": True, "lo": 500.0, "hi": 5000.0},
    "damping.alpha_per_s": {"nonneg": True, "hi": 10.0},
    "damping.beta_s": {"nonneg": True, "hi": 1.0},
    "links[].EI_Nm2": {"positive": True, "lo": 1e4, "hi": 1e15},
    "links[].mass_per_length_kg_m": {"positive": True, "hi": 1e4},
    "joints[].damper_Nms_per_rad": {"nonneg": True, "hi": 1e10},
    "joints[].cylinder.bulk_modulus_pa": {"positive": True, "lo": 1e7, "hi": 1e10},
    "joints[].cylinder.dead_volume_m3": {"positive": True, "hi": 1.0},
    "joints[].cylinder.valve_time_constant_s": {"positive": True, "hi": 10.0},
    "joints[].cylinder.valve_rated_flow_m3_s": {"positive": True, "hi": 1.0},
    "joints[].cylinder.valve_bandwidth_hz": {"positive": True, "lo": 0.5, "hi": 500.0},
    "joints[].cylinder.valve_deadband": {"nonneg": True, "hi": 0.5},
    "hydraulics.air_content": {"nonneg": True, "hi": 0.2},
    "hydraulics.rod_back_pressure_pa": {"nonneg": True, "hi": 100e5},
    "hydraulics.supply_pressure_pa": {"positive": True, "lo": 10e5, "hi": 1000e5},
    "joints[].cylinder.max_force_n": {"positive": True, "hi": 1e8},
    "lumped_masses[].mass_kg": {"positive": True, "hi": 1e5},
    "lumped_masses[].rot_inertia_kgm2": {"nonneg": True, "hi": 1e7},
}


def range_of(key: str) -> tuple[float, float, bool]:
    """(lowest, highest, whether the lowest itself is allowed) of a `RANGES` key."""
    r = RANGES[key]
    lo = float(r.get("lo", 0.0))
    return lo, float(r["hi"]), bool("lo" in r or r.get("nonneg", False))


@dataclass(frozen=True)
class Link:
    name: str
    length_m: float
    EI_Nm2: float
    mass_per_length_kg_m: float  # structure only; pipe and concrete are added from [pipeline]
    elements: int
    section_height_m: float
    section_width_m: float


@dataclass(frozen=True)
class Pipeline:
    inner_diameter_m: float
    steel_mass_per_length_kg_m: float
    concrete_density_kg_m3: float
    filled: bool
    offset_m: float  # pipe axis above the link axis, m (drawing and pipe path)
    joint_crossing: str = "swivel"  # the path across a joint: "swivel" or "chord" (`boompump.coupling.pipe_forces`)

    @property
    def bore_area_m2(self) -> float:
        return math.pi * self.inner_diameter_m**2 / 4.0

    @property
    def mass_per_length_kg_m(self) -> float:
        """Pipe steel plus, when filled, the concrete column, kg/m."""
        return self.steel_mass_per_length_kg_m + (self.concrete_density_kg_m3 * self.bore_area_m2 if self.filled else 0.0)


@dataclass(frozen=True)
class Joint:
    name: str
    limits_rad: tuple[float, float]
    damper_Nms_per_rad: float  # concentrated joint damper (paper, section III-A)
    cylinder: Cylinder | None  # None: the joint is clamped (welded), e.g. a test cantilever


@dataclass(frozen=True)
class LumpedMass:
    name: str
    link: int  # 1-based link index
    position_m: float  # along the link from its root
    mass_kg: float
    rot_inertia_kgm2: float  # about its own centre, axis normal to the boom plane


@dataclass(frozen=True)
class DampingTarget:
    config: str
    mode: int  # 1-based
    ratio: float


@dataclass(frozen=True)
class Damping:
    alpha_per_s: float  # Rayleigh mass-proportional coefficient, eq. (5), 1/s
    beta_s: float  # Rayleigh stiffness-proportional coefficient, eq. (5), s
    targets: tuple[DampingTarget, ...]


@dataclass(frozen=True)
class Simulation:
    timestep_s: float
    integrator: str


@dataclass(frozen=True)
class Boom:
    """A validated boom definition. Build with `load_boom` or `parse_boom`."""

    name: str
    description: str
    base_height_m: float
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    pipeline: Pipeline
    lumped_masses: tuple[LumpedMass, ...]
    damping: Damping
    simulation: Simulation
    configurations: dict[str, tuple[float, ...]] = field(default_factory=dict)  # radians
    default_config: str = ""
    source: str = ""  # the file's text, kept so results can store their full input
    hose: Hose | None = None  # the end hose as a chain ([hose]); None: no hose bodies (a lumped mass, if any)
    hydraulics: Hydraulics = Hydraulics()  # the cylinders' circuit: oil air content, back and supply pressures
    sections: Sections = Sections(())  # cross-sections of links and turret, and the fatigue hot spots
    planar: bool = True  # False: the spatial boom of `boompump.boom.spatial` (lateral bending, torsion, slew, base)
    spatial: sp.Spatial = sp.Spatial((), {})  # its keys (a planar boom's model ignores them)
    #: a spatial boom's named configurations that carry a slew angle (the table form's ``slew_deg``), rad; the
    #: others are at slew 0 (`slew_rad`)
    configuration_slews_rad: dict[str, float] = field(default_factory=dict)

    @property
    def n_links(self) -> int:
        return len(self.links)

    def link_mass_per_length_kg_m(self, i: int) -> float:
        """Total distributed mass of link i (0-based): structure + pipe (+ concrete), kg/m."""
        return self.links[i].mass_per_length_kg_m + self.pipeline.mass_per_length_kg_m

    def with_pipe(self, filled: bool) -> "Boom":
        return replace(self, pipeline=replace(self.pipeline, filled=filled))

    def with_damping(self, **changes) -> "Boom":
        return replace(self, damping=replace(self.damping, **changes))

    def with_structure_scaled(self, mass: float = 1.0, stiffness: float = 1.0) -> "Boom":
        """The boom with every link's distributed structural mass and bending stiffness EI scaled (a model error,
        for robustness studies); the pipe and its concrete are unchanged."""
        return replace(self, links=tuple(replace(l, EI_Nm2=l.EI_Nm2 * stiffness,
                                                 mass_per_length_kg_m=l.mass_per_length_kg_m * mass)
                                         for l in self.links))

    def angles(self, config: str | None = None, angles_deg: list[float] | None = None) -> np.ndarray:
        """Joint angles (rad) of a named configuration or of explicit angles in degrees, checked against limits."""
        if angles_deg is not None:
            if len(angles_deg) != self.n_links:
                raise InputError(f"--angles: expected {self.n_links} comma-separated degrees (one per joint), got {len(angles_deg)}")
            q = np.radians(np.asarray(angles_deg, dtype=float))
            label = "--angles"
        else:
            name = config or self.default_config
            if name not in self.configurations:
                known = ", ".join(sorted(self.configurations))
                raise InputError(f"config: unknown configuration {name!r}; known: {known}")
            q = np.asarray(self.configurations[name], dtype=float)
            label = f"configurations.{name}"
        check_angles(self, q, label)
        return q

    def slew_rad(self, config: str | None = None) -> float:
        """The slew angle (rad) of a named configuration (None: the default one): its ``slew_deg``, 0 when it gives
        none (and always on a planar boom); an unknown name is the one-line error of `angles`."""
        name = config or self.default_config
        if name not in self.configurations:
            self.angles(name)  # its error
        return self.configuration_slews_rad.get(name, 0.0)


# ----------------------------------------------------------------------------------------
# Parsing and validation


def _parse_cylinder(t: Table) -> Cylinder:
    bore = t.number("bore_m", positive=True, hi=1.0)
    rod = t.number("rod_m", positive=True, hi=1.0)
    if rod >= bore:
        raise InputError(f"{t.path}.rod_m: must be smaller than bore_m ({bore:g} m), got {rod:g}")
    c = Cylinder(
        proximal_anchor_m=t.vector("proximal_anchor_m", 2),
        distal_anchor_m=t.vector("distal_anchor_m", 2),
        bore_m=bore,
        rod_m=rod,
        retracted_length_m=t.number("retracted_length_m", positive=True, hi=20.0),
        stroke_m=t.number("stroke_m", positive=True, hi=20.0),
        max_force_n=t.number("max_force_n", **RANGES["joints[].cylinder.max_force_n"]),
        bulk_modulus_pa=t.number("bulk_modulus_pa", **RANGES["joints[].cylinder.bulk_modulus_pa"]),
        dead_volume_m3=t.number("dead_volume_m3", **RANGES["joints[].cylinder.dead_volume_m3"]),
        valve_time_constant_s=t.number("valve_time_constant_s", **RANGES["joints[].cylinder.valve_time_constant_s"]),
        mass_kg=t.number("mass_kg", nonneg=True, hi=1e5),
        valve_rated_flow_m3_s=t.number("valve_rated_flow_m3_s", Cylinder.valve_rated_flow_m3_s,
                                       **RANGES["joints[].cylinder.valve_rated_flow_m3_s"]),
        valve_bandwidth_hz=t.number("valve_bandwidth_hz", Cylinder.valve_bandwidth_hz,
                                    **RANGES["joints[].cylinder.valve_bandwidth_hz"]),
        valve_deadband=t.number("valve_deadband", Cylinder.valve_deadband, **RANGES["joints[].cylinder.valve_deadband"]),
    )
    t.done()
    return c


def _check_cylinder_reach(joint: Joint, path: str) -> None:
    """The cylinder must reach the joint's whole range within its stroke, with a lever arm of one sign."""
    cyl = joint.cylinder
    lo, hi = joint.limits_rad
    th = np.linspace(lo, hi, 181)
    length = cylinders.pin_length_m(cyl, th)
    arm = cylinders.lever_arm_m(cyl, th)
    if np.any(arm <= 0.05):
        raise InputError(
            f"{path}.cylinder: anchors give a lever arm below 0.05 m (or of the wrong sign) within the joint limits; "
            "a pushing cylinder must raise the distal link over the whole range"
        )
    lmin, lmax = cyl.retracted_length_m, cyl.retracted_length_m + cyl.stroke_m
    if length.min() < lmin - 1e-6 or length.max() > lmax + 1e-6:
        raise InputError(
            f"{path}.cylinder: the joint limits need pin lengths {length.min():.3f}..{length.max():.3f} m, "
            f"outside retracted_length_m..retracted_length_m+stroke_m = {lmin:.3f}..{lmax:.3f} m"
        )


def parse_boom(data: dict, name: str = "boom", source: str = "") -> Boom:
    """Validate a parsed TOML document and return a `Boom`."""
    top = Table(data, "", docs=DOCS)
    name = top.string("name", name)
    description = top.string("description", "")
    base_height = top.number("base_height_m", nonneg=True, hi=20.0)

    planar = top.boolean("planar", True)
    links, link_sections, link_spatial, lumped_spatial = [], [], [], {}
    for t in top.array("links"):
        height = t.number("section_height_m", 0.5, positive=True, hi=5.0)
        width = t.number("section_width_m", 0.4, positive=True, hi=5.0)
        section = parse_section(t.table("section", None), height, width)
        ei = t.number("EI_Nm2", **RANGES["links[].EI_Nm2"]) if section is None or t.has("EI_Nm2") else None
        if section is not None:
            ei = check_stiffness(section, ei, t.path)
        links.append(
            Link(
                name=t.string("name", f"link{len(links) + 1}"),
                length_m=t.number("length_m", positive=True, hi=100.0),
                EI_Nm2=ei,
                mass_per_length_kg_m=t.number("mass_per_length_kg_m", **RANGES["links[].mass_per_length_kg_m"]),
                elements=t.integer("elements", DEFAULT_ELEMENTS, lo=1, hi=200),
                section_height_m=height,
                section_width_m=width,
            )
        )
        link_sections.append(section)
        link_spatial.append(sp.parse_link(t, section, ei, links[-1].mass_per_length_kg_m, planar))
        t.done()
    if not links:
        raise InputError("links: at least one [[links]] table is required")

    joint_tables = top.array("joints")
    if len(joint_tables) != len(links):
        raise InputError(f"joints: need one [[joints]] per link ({len(links)}), got {len(joint_tables)}")
    joints = []
    for i, t in enumerate(joint_tables):
        clamped = t.boolean("clamped", False)
        if clamped:
            if t.has("cylinder"):
                raise InputError(f"{t.path}.cylinder: a clamped joint has no cylinder")
            limits = (0.0, 0.0)
            cyl = None
        else:
            lo, hi = t.vector("limits_deg", 2)
            if not lo < hi:
                raise InputError(f"{t.path}.limits_deg: lower limit must be below upper limit, got [{lo:g}, {hi:g}]")
            if lo < -170 or hi > 170:
                raise InputError(f"{t.path}.limits_deg: limits must lie within [-170, 170] deg, got [{lo:g}, {hi:g}]")
            limits = (math.radians(lo), math.radians(hi))
            cyl = _parse_cylinder(t.table("cylinder"))
        joint = Joint(
            name=t.string("name", f"joint{i}"),
            limits_rad=limits,
            damper_Nms_per_rad=t.number("damper_Nms_per_rad", 0.0, **RANGES["joints[].damper_Nms_per_rad"]),
            cylinder=cyl,
        )
        t.done()
        if cyl is not None:
            _check_cylinder_reach(joint, t.path)
        joints.append(joint)

    p = top.table("pipeline")
    pipeline = Pipeline(
        inner_diameter_m=p.number("inner_diameter_m", positive=True, hi=1.0),
        steel_mass_per_length_kg_m=p.number("steel_mass_per_length_kg_m", **RANGES["pipeline.steel_mass_per_length_kg_m"]),
        concrete_density_kg_m3=p.number("concrete_density_kg_m3", **RANGES["pipeline.concrete_density_kg_m3"]),
        filled=p.boolean("filled"),
        offset_m=p.number("offset_m", 0.4, nonneg=True, hi=5.0),
        joint_crossing=p.choice("joint_crossing", ("swivel", "chord"), "swivel"),
    )
    lateral_offsets = sp.parse_lateral_offsets(p, len(links), pipeline)
    p.done()

    lumped = []
    for t in top.array("lumped_masses", []):
        link = t.integer("link", lo=1, hi=len(links))
        pos = t.number("position_m", nonneg=True)
        if pos > links[link - 1].length_m:
            raise InputError(f"{t.path}.position_m: must lie on link {link} (0..{links[link - 1].length_m:g} m), got {pos:g}")
        lumped.append(
            LumpedMass(
                name=t.string("name", f"mass{len(lumped)}"),
                link=link,
                position_m=pos,
                mass_kg=t.number("mass_kg", **RANGES["lumped_masses[].mass_kg"]),
                rot_inertia_kgm2=t.number("rot_inertia_kgm2", 0.0, **RANGES["lumped_masses[].rot_inertia_kgm2"]),
            )
        )
        lumped_spatial[lumped[-1].name] = sp.parse_lumped(t, lumped[-1].rot_inertia_kgm2)
        t.done()

    configs, config_slews_deg = parse_configurations(top.table("configurations", {}), len(links))
    default_config = top.string("default_config", next(iter(configs), ""))
    if configs and default_config not in configs:
        raise InputError(f"default_config: {default_config!r} is not one of [configurations]: {', '.join(configs)}")

    d = top.table("damping", {})
    targets = []
    for t in d.array("targets", []):
        cfg = t.string("config")
        if cfg not in configs:
            raise InputError(f"{t.path}.config: unknown configuration {cfg!r}; known: {', '.join(configs)}")
        targets.append(DampingTarget(config=cfg, mode=t.integer("mode", lo=1, hi=50), ratio=t.number("ratio", lo=0.0, hi=1.0)))
        t.done()
    damping = Damping(
        alpha_per_s=d.number("alpha_per_s", 0.0, **RANGES["damping.alpha_per_s"]),
        beta_s=d.number("beta_s", 0.0, **RANGES["damping.beta_s"]),
        targets=tuple(targets),
    )
    d.done()

    s = top.table("simulation", {})
    integrator = s.string("integrator", "implicitfast")
    if integrator not in ("euler", "implicit", "implicitfast", "rk4"):
        raise InputError(f"simulation.integrator: must be one of euler, implicit, implicitfast, rk4, got {integrator!r}")
    simulation = Simulation(timestep_s=s.number("timestep_s", 5e-4, positive=True, hi=0.01), integrator=integrator)
    s.done()
    hydraulics = parse_hydraulics(top.table("hydraulics", {}), RANGES)
    turret, depth = parse_turret(top.table("turret", None), base_height)
    sections = Sections(tuple(link_sections), turret, depth,
                        parse_hot_spots(top.array("hot_spots", []), [l.length_m for l in links], depth))
    hose = None
    if top.has("hose"):
        hose = parse_hose(top.table("hose"), pipeline, simulation.timestep_s, [m.name for m in lumped])
        # the chain replaces the point mass that stood for the hose (docs/boom-file.md, "[hose]")
        lumped = [m for m in lumped if m.name != hose.replaces_lumped_mass]
    spatial = sp.parse_spatial(top, planar, link_spatial, lumped_spatial, lateral_offsets)
    config_slews = check_configuration_slews(config_slews_deg, planar, spatial)
    top.done()

    boom = Boom(
        name=name,
        description=description,
        base_height_m=base_height,
        links=tuple(links),
        joints=tuple(joints),
        pipeline=pipeline,
        lumped_masses=tuple(lumped),
        damping=damping,
        simulation=simulation,
        configurations=configs,
        default_config=default_config,
        source=source,
        hose=hose,
        hydraulics=hydraulics,
        sections=sections,
        planar=planar,
        spatial=spatial,
        configuration_slews_rad=config_slews,
    )
    for cname, q in configs.items():
        check_angles(boom, np.asarray(q), f"configurations.{cname}")
    return boom


DEFAULT_BOOM = "boom40"


def resolve_boom_path(path: str | Path | None) -> Path:
    """A boom file path: an explicit path, a name in models/ (``boom40``), or the default boom."""
    from boompump import models

    if path is None:
        return models.path(f"{DEFAULT_BOOM}.toml")
    p = Path(path)
    if not p.exists() and not p.suffix:
        candidate = models.path(f"{p.name}.toml")
        if candidate.exists():
            return candidate
    return p


def load_boom(path: str | Path | None = None) -> Boom:
    """Load and validate a boom file (default: models/boom40.toml)."""
    from boompump.io import read_toml

    p = resolve_boom_path(path)
    text, data = read_toml(p, "--boom", "boom file")
    try:
        return parse_boom(data, name=p.stem, source=text)
    except InputError as exc:
        raise InputError(f"{p.name}: {exc}") from None
