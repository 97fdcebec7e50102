"""The end hose (optional ``[hose]`` table of the boom file): a flexible chain hanging from the last link's tip.

Layout (docs/boom-file.md, "[hose]"): at the pipe outlet of the last link (its tip, ``pipeline.offset_m`` above
the link axis) a short rigid steel bend, body ``hose_bend`` welded to the link's last piece, turns the line down
by ``bend_angle_deg`` along an arc of radius ``bend_radius_m``; from the bend's end the rubber hose hangs as a
chain of ``n_links`` equal rigid segments ``hose_seg00`` … (each of length h = L/n, exact mass μh and rotary
inertia μh³/12 about its centre), joined by in-plane hinges ``hose_flex00`` … at the segment ends: the pivot at
the bend (``hose_flex00``) with 2EI/h (a clamped end lumps half a segment), the others with EI/h. This is the
notes' second-order rigid-segment chain: for a hanging chain (EI = 0) the first frequency converges to
1.2024 √(g/L) as 1/n² (+0.64 % at n = 2, +0.18 % at 4, +0.048 % at 8), whereas hinges at element midpoints (the
boom links' layout, made for actuated ends) would drop half a segment of hanging length (+3.3 % at 8). The site
``hose_outlet`` sits at the free end. At qpos = 0 the hose continues the bend's end tangent, so in a horizontal
pose with a 90° bend it starts hanging straight down.

Mass per length: the hose's own (rubber, wire, couplings) plus, when the line is filled, the concrete
(``pipeline.concrete_density_kg_m3`` × the hose bore area); the bend carries the pipeline's steel and concrete per
metre over its arc length. Hinge damping: one value c on every hose hinge, chosen so that the first mode of the
hose hanging from a fixed mount has the damping ratio ``damping_ratio`` (`hinge_damping_Nms_per_rad`, on the
complex eigenvalue of `chain_matrices`); the boom's explicit α M q̇ term (`BoomPhysics`) acts on the hose's
degrees of freedom too and adds about α/(2ω₁) on top.

`HosePipePoints` gives the hose's pipe axis points (world x, z) from MjData without allocating, for the pipe
coupling; `pipe_anchors` gives the same points as (body, local x, local z), the form the coupling's path uses.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import scipy.linalg as sl
from scipy.optimize import brentq

from boompump.errors import InputError
from boompump.tables import Table

if TYPE_CHECKING:
    from boompump.boom.boomfile import Boom, Pipeline

GRAVITY_M_S2 = 9.81
#: The lumped mass that a [hose] table replaces by default (boom40's point-mass model of the hose).
DEFAULT_REPLACES = "end_hose"
#: Largest ω_max·dt of the hose chain (fixed mount, no damping) accepted at load: semi-implicit Euler integrates
#: the hinge springs and gravity explicitly and is stable below 2; the margin covers the mount's flexibility.
MAX_OMEGA_DT = 1.5
_BEND_CHORD_RAD = math.pi / 6  # the bend's pipe axis as chords of at most 30 degrees


@dataclass(frozen=True)
class Hose:
    length_m: float
    n_links: int
    mass_per_length_kg_m: float  # the hose alone (rubber, steel wire, couplings), empty; concrete added if filled
    inner_diameter_m: float
    bending_stiffness_Nm2: float
    damping_ratio: float  # of the first hanging mode on a fixed mount, from the hose hinges' dampers
    bend_angle_rad: float
    bend_radius_m: float
    replaces_lumped_mass: str  # the lumped mass dropped from the boom ("" for none)

    @property
    def segment_length_m(self) -> float:
        return self.length_m / self.n_links

    @property
    def bore_area_m2(self) -> float:
        return math.pi * self.inner_diameter_m**2 / 4.0


def parse_hose(t: Table, pipeline: "Pipeline", timestep_s: float, lumped_names: list[str]) -> Hose:
    """Validate the ``[hose]`` table (ranges in docs/boom-file.md); refuses a chain too stiff for the time step."""
    explicit_replace = t.has("replaces_lumped_mass")
    hose = Hose(
        length_m=t.number("length_m", 4.0, positive=True, hi=20.0),
        n_links=t.integer("n_links", 8, lo=1, hi=100),
        mass_per_length_kg_m=t.number("mass_per_length_kg_m", 12.5, positive=True, hi=200.0),
        inner_diameter_m=t.number("inner_diameter_m", pipeline.inner_diameter_m, positive=True, hi=1.0),
        bending_stiffness_Nm2=t.number("bending_stiffness_Nm2", 300.0, nonneg=True, hi=1e5),
        damping_ratio=t.number("damping_ratio", 0.02, nonneg=True, hi=0.3),
        bend_angle_rad=math.radians(t.number("bend_angle_deg", 90.0, nonneg=True, hi=180.0)),
        bend_radius_m=t.number("bend_radius_m", 0.275, nonneg=True, hi=2.0),
        replaces_lumped_mass=t.string("replaces_lumped_mass", DEFAULT_REPLACES),
    )
    t.done()
    if explicit_replace and hose.replaces_lumped_mass and hose.replaces_lumped_mass not in lumped_names:
        raise InputError(f"{t.path}.replaces_lumped_mass: no [[lumped_masses]] named {hose.replaces_lumped_mass!r} "
                         f"(known: {', '.join(lumped_names) or 'none'}; \"\" keeps them all)")
    # The lightest hose (line empty) has the fastest highest mode.
    w, _ = chain_modes(hose, hose.mass_per_length_kg_m)
    wdt = float(w[-1]) * timestep_s
    if wdt > MAX_OMEGA_DT:
        key = "bending_stiffness_Nm2" if hose.bending_stiffness_Nm2 > 0 else "n_links"
        raise InputError(
            f"{t.path}.{key}: the hose chain's highest mode ({w[-1] / (2 * math.pi):.0f} Hz with n_links = "
            f"{hose.n_links}, bending_stiffness_Nm2 = {hose.bending_stiffness_Nm2:g}) gives omega*dt = {wdt:.2f} "
            f"> {MAX_OMEGA_DT} at simulation.timestep_s = {timestep_s:g}: use fewer links, a softer hose or a "
            "smaller step")
    return hose


def hose_mass_per_length_kg_m(hose: Hose, pipeline: "Pipeline") -> float:
    """The hose's distributed mass: its own plus, when the line is filled, the concrete in its bore, kg/m."""
    concrete = pipeline.concrete_density_kg_m3 * hose.bore_area_m2 if pipeline.filled else 0.0
    return hose.mass_per_length_kg_m + concrete


def chain_matrices(hose: Hose, mu_kg_m: float, g: float = GRAVITY_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """M and K of the hose chain hanging straight from a fixed mount, in its hinge angles (relative, rad).

    In absolute angles θ from the vertical the rods' mass matrix is M_kl = h² (m_b/2 + mass below rod b) with
    b = max(k, l) (m h²/3 + h² × mass below on the diagonal) and gravity is diagonal, g h (m/2 + mass below);
    θ = T q with T lower-triangular ones, and the hinge springs 2EI/h (pivot) and EI/h add on the diagonal."""
    n, h = hose.n_links, hose.segment_length_m
    m = mu_kg_m * h
    below = m * (n - 1 - np.arange(n))  # mass below each rod
    b = np.maximum.outer(np.arange(n), np.arange(n))
    M_abs = h * h * (0.5 * m + below[b])
    M_abs[np.diag_indices(n)] = m * h * h / 3.0 + h * h * below
    K_abs = np.diag(g * h * (0.5 * m + below))
    T = np.tril(np.ones((n, n)))
    k = np.full(n, hose.bending_stiffness_Nm2 / h)
    k[0] *= 2.0
    return T.T @ M_abs @ T, T.T @ K_abs @ T + np.diag(k)


def chain_modes(hose: Hose, mu_kg_m: float, g: float = GRAVITY_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """Undamped natural frequencies (rad/s, ascending) and mode shapes (columns, hinge angles) of the chain."""
    M, K = chain_matrices(hose, mu_kg_m, g)
    w2, shapes = sl.eigh(K, M)
    return np.sqrt(np.clip(w2, 0.0, None)), shapes


def first_mode_damping_ratio(hose: Hose, mu_kg_m: float, c_Nms_per_rad: float) -> float:
    """Damping ratio of the chain's first mode (the oscillating root of lowest |λ| of the first-order form) with
    the damper c on every hinge (1 if no mode oscillates)."""
    M, K = chain_matrices(hose, mu_kg_m)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -c_Nms_per_rad * Minv]])
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 1e-9]  # oscillating modes (heavily damped higher modes may be overdamped: real roots)
    if lam.size == 0:
        return 1.0
    lowest = lam[np.argmin(np.abs(lam))]
    return float(-lowest.real / abs(lowest))


@functools.lru_cache(maxsize=64)
def hinge_damping_Nms_per_rad(hose: Hose, mu_kg_m: float) -> float:
    """The damper c on every hose hinge that gives the first mode of the hose hanging from a fixed mount the
    file's damping ratio (the dampers act on relative angles, so the damping is not classical: c is solved on the
    complex eigenvalue, starting from the classical estimate ζ₁ ≈ c φᵀφ / (2 ω₁ φᵀ M φ))."""
    target = hose.damping_ratio
    if target == 0.0:
        return 0.0
    M, _ = chain_matrices(hose, mu_kg_m)
    w, shapes = chain_modes(hose, mu_kg_m)
    phi = shapes[:, 0]
    hi = float(2.0 * target * w[0] * (phi @ M @ phi) / (phi @ phi))
    for _ in range(60):
        if first_mode_damping_ratio(hose, mu_kg_m, hi) >= target:
            break
        hi *= 2.0
    return float(brentq(lambda c: first_mode_damping_ratio(hose, mu_kg_m, c) - target, 0.0, hi, xtol=1e-12,
                        rtol=1e-12))


@dataclass(frozen=True)
class HoseSegment:
    name: str
    joint: str
    mass_kg: float
    rot_inertia_kgm2: float  # about its centre of mass (at h/2 along the segment)
    stiffness_Nm_per_rad: float  # of its hinge at the segment's top
    damping_Nms_per_rad: float


@dataclass(frozen=True)
class HoseLayout:
    """What the MJCF builder needs: the bend (in the frame of the last link piece's pipe outlet) and the segments."""

    bend_mass_kg: float
    bend_com_m: tuple[float, float]  # (x, z) in the bend's frame (the pipe outlet, axes of the last link)
    bend_rot_inertia_kgm2: float
    bend_points_m: tuple[tuple[float, float], ...]  # the bend's axis after its start, (x, z) in the bend's frame
    segment_length_m: float
    segments: tuple[HoseSegment, ...]
    outer_radius_m: float  # drawing only


def bend_points(hose: Hose) -> list[tuple[float, float]]:
    """The bend's pipe axis points after its start (its end last), (x, z) in the bend's frame; none for a point bend."""
    r, beta = hose.bend_radius_m, hose.bend_angle_rad
    if r == 0.0 or beta == 0.0:
        return []
    n = max(1, math.ceil(beta / _BEND_CHORD_RAD - 1e-9))
    return [(r * math.sin(beta * k / n), -r * (1.0 - math.cos(beta * k / n))) for k in range(1, n + 1)]


def hose_layout(boom: "Boom") -> HoseLayout:
    """Masses, inertias, hinge springs and dampers of the boom's hose (``boom.hose`` must be set)."""
    hose, pipe = boom.hose, boom.pipeline
    r, beta = hose.bend_radius_m, hose.bend_angle_rad
    arc_mass = pipe.mass_per_length_kg_m * r * beta
    if arc_mass > 0.0:
        com = (r * (1.0 - math.cos(beta)) / beta, -r + r * math.sin(beta) / beta)
        d2 = (2.0 * r * math.sin(0.5 * beta) / beta) ** 2  # centroid to the arc's centre, squared
        bend_inertia = arc_mass * (r * r - d2)
    else:
        com, bend_inertia = (0.0, 0.0), 0.0
    mu = hose_mass_per_length_kg_m(hose, pipe)
    h = hose.segment_length_m
    c = hinge_damping_Nms_per_rad(hose, mu)
    k = hose.bending_stiffness_Nm2 / h
    segments = tuple(HoseSegment(name=f"hose_seg{i:02d}", joint=f"hose_flex{i:02d}", mass_kg=mu * h,
                                 rot_inertia_kgm2=mu * h**3 / 12.0, stiffness_Nm_per_rad=(2.0 if i == 0 else 1.0) * k,
                                 damping_Nms_per_rad=c) for i in range(hose.n_links))
    return HoseLayout(bend_mass_kg=arc_mass, bend_com_m=com, bend_rot_inertia_kgm2=bend_inertia,
                      bend_points_m=tuple(bend_points(hose)), segment_length_m=h, segments=segments,
                      outer_radius_m=0.5 * hose.inner_diameter_m + 0.016)


def total_mass_kg(boom: "Boom") -> float:
    """The bend's and the hose's mass, kg (what replaces the point mass)."""
    layout = hose_layout(boom)
    return layout.bend_mass_kg + sum(s.mass_kg for s in layout.segments)


def pipe_anchors(boom: "Boom") -> list[tuple[str, float, float]]:
    """The hose's pipe axis points in flow order after the last link's pipe outlet (site ``<link>_pipe_out``, the
    coupling's last point today), as (body name, local x, local z): the bend's points (``hose_bend``, its end
    last) and each segment's lower end (``hose_segNN`` at (h, 0)); the last row is the hose outlet."""
    rows = [("hose_bend", x, z) for x, z in bend_points(boom.hose)]
    rows += [(f"hose_seg{i:02d}", boom.hose.segment_length_m, 0.0) for i in range(boom.hose.n_links)]
    return rows


class HosePipePoints:
    """World (x, z) of the hose's pipe axis points, the last link's pipe outlet first and the hose outlet last.

    ``points = HosePipePoints(model, boom)`` once; then ``points(data)`` writes and returns the live (n, 2) array
    (rewritten in place by every call; copy it to keep a snapshot) from ``data.xpos``/``xmat`` (valid after
    ``mj_forward``, ``mj_kinematics`` or ``mj_step1``), allocating nothing: world = xpos[b] + R_b (lx, 0, lz).
    """

    def __init__(self, model: mujoco.MjModel, boom: "Boom"):
        if boom.hose is None:
            raise ValueError("the boom has no [hose]")
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{boom.links[-1].name}_pipe_out")
        tip_body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.site_bodyid[site]))
        rows = [(tip_body, float(model.site_pos[site, 0]), float(model.site_pos[site, 2]))] + pipe_anchors(boom)
        self.body_names = [r[0] for r in rows]
        self.bodies = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in self.body_names],
                               dtype=np.int64)
        if np.any(self.bodies < 0):
            raise ValueError("the model has no hose bodies (not built from this boom file?)")
        n = len(rows)
        self.local_x = np.array([r[1] for r in rows])
        self.local_z = np.array([r[2] for r in rows])
        self.points = np.zeros((n, 2))
        self._x, self._z = self.points[:, 0], self.points[:, 1]  # views, written in place
        self._R = np.zeros((n, 9))
        self._p = np.zeros((n, 3))
        self._tmp = np.zeros(n)

    def __call__(self, data: mujoco.MjData) -> np.ndarray:
        np.take(data.xmat, self.bodies, axis=0, out=self._R)
        np.take(data.xpos, self.bodies, axis=0, out=self._p)
        R, x, z, tmp = self._R, self._x, self._z, self._tmp
        np.multiply(R[:, 0], self.local_x, out=x)
        np.multiply(R[:, 2], self.local_z, out=tmp)
        x += tmp
        x += self._p[:, 0]
        np.multiply(R[:, 6], self.local_x, out=z)
        np.multiply(R[:, 8], self.local_z, out=tmp)
        z += tmp
        z += self._p[:, 2]
        return self.points


def hanging_hinge_angles(boom: "Boom", angles_rad) -> np.ndarray:
    """Hose hinge angles (rad, ``hose_flex00`` first) that hang the hose straight down when the main joints are at
    ``angles_rad`` and the links are straight: a starting point for the static equilibrium in any pose (at zero
    the hose continues the bend, which hangs it only in a pose whose last link is level)."""
    tangent = float(np.sum(angles_rad)) - boom.hose.bend_angle_rad  # the bend's end, from the horizontal
    q = np.zeros(boom.hose.n_links)
    q[0] = math.remainder(-0.5 * math.pi - tangent, 2.0 * math.pi)
    return q
