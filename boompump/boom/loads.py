"""Section forces at the monitored sections (hot spots), from the MuJoCo state, by equilibrium of the outboard part.

At a section of link i at x (m from the link's root; the turret: at a depth below the joint-0 pivot) the internal
force of the inboard part on the outboard part, (F, M_c) about the section's centre c, balances everything that
acts on the outboard part (d'Alembert):

    F   = Σ_out m (a − g) − Σ_out f_ext − Σ_ends f_cyl + α p_out                                   (N)
    M_c = Σ_out [I α + ω × I ω + (r − c) × m (a − g)] − Σ_out (r − c) × f_ext − Σ_ends (p − c) × f_cyl + α L_out,c

with f_ext the pipe forces (MjData.xfrc_applied), f_cyl the force of every cylinder end that lies outboard of the
section while its other end does not (a cylinder crossing the section), at its bracket p, and the Rayleigh term
α M q̇ (`BoomPhysics.step` applies −α M q̇ as generalised force: on the bodies it is −α times their momentum, an
external force). MuJoCo's `mj_rnePostConstraint` gives the bodies' sums: cfrc_int of a body is the force its
parent transmits to its subtree, net of the subtree's external forces (cfrc_ext: xfrc_applied and the cylinder
tendons' forces at their sites). So the outboard bodies fully past the cut contribute cfrc_int of the cut piece's
children; the cut piece (a rigid piece of the hinge chain, `boompump.boom.structure`) contributes its outboard
sliver's share of its own inertial force (its mass share, at the sliver's centre of mass) and of its pipe force
(its length share) and its share of the piece's moment (the rigid piece's angular acceleration, from its inertial
moment about its centre of mass, times the sliver's rotary inertia and mass offset); and a cylinder bracket whose MuJoCo site sits on a rigid arm of a neighbouring piece (the
barrel brackets ride on the link's last piece) is counted where the bracket physically is, along the link.

The read-outs, in the section's frame (t along the link toward its tip, n its upward normal, the side the pipe
is on; for the turret t up and n toward the boom: its body's z and x axes, turning with a slew):

    axial_force_N    N = −F·t        (tension positive)
    shear_force_N    V = F·n         (the inboard part pushing the outboard part along +n positive)
    bending_moment_Nm M = −M_c·(n × t)  (top fibre, the +n side, in tension positive: hogging)

and the fibre stresses σ = N/A ± M/W of `boompump.boom.sections`. Left out: the sliver's centripetal force
(ω² d m, ω below 0.1 rad/s here); its Rayleigh α force is the piece's by the sliver's mass share. At a hinge (the sliver a whole piece) the recovery is exact: tests/test_loads.py
checks it against MuJoCo's hinge torque, and the default chain against a 4x finer one.

Hot path: `SectionLoads.sample` runs the two MuJoCo passes and copies a handful of rows into preallocated arrays
(no allocation); `SectionLoads.resultants` derives N, V, M for all samples after the run, in one numba pass
(`boompump.boom.loads_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom.loads_kernel import section_resultants_kernel
from boompump.boom.sections import HotSpot, Section
from boompump.boom.structure import all_lumped_masses, link_pieces, piece_index


@dataclass(frozen=True)
class SectionForces:
    """Section resultants over samples: arrays of shape (n_samples, n_sections), N, N, N m, and fibre stresses, Pa."""

    names: tuple[str, ...]
    axial_force_n: np.ndarray
    shear_force_n: np.ndarray
    bending_moment_nm: np.ndarray
    stress_top_pa: np.ndarray
    stress_bottom_pa: np.ndarray

    @property
    def stress_pa(self) -> np.ndarray:
        """The governing fibre's stress history per section: the fibre with the larger stress range (peak to peak)."""
        top, bot = self.stress_top_pa, self.stress_bottom_pa
        pick = np.ptp(top, axis=0) >= np.ptp(bot, axis=0)
        return np.where(pick[None, :], top, bot)


class SectionLoads:
    """The hot spots of a `BoomPhysics`'s boom, and their section forces from its MuJoCo state.

    ``n_samples``: rows to preallocate for `sample` (0: only `now`, one state at a time).
    """

    def __init__(self, physics, hot_spots: tuple[HotSpot, ...] | None = None, n_samples: int = 0):
        boom = physics.boom
        m = physics.model
        self.physics = physics
        self.spots = tuple(boom.sections.hot_spots if hot_spots is None else hot_spots)
        self.names = tuple(s.name for s in self.spots)
        self.sections: tuple[Section, ...] = tuple(self._section_of(boom, s) for s in self.spots)
        S = len(self.spots)
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        parent = m.body_parentid
        subtree = [set() for _ in range(m.nbody)]  # descendants of each body, itself included
        for b in range(m.nbody - 1, -1, -1):
            subtree[b].add(b)
            if b:
                subtree[parent[b]] |= subtree[b]
        turret = body("turret")

        # per section: the cut piece (or the turret: no cut body, the whole turret subtree outboard), its children
        cut = np.full(S, -1)
        offset = np.zeros(S)  # the cut's position in the cut body's frame, along its x axis, m
        share_m, share_l, com_off = np.zeros(S), np.zeros(S), np.zeros(S)
        sliver_mass, sliver_inertia = np.zeros(S), np.zeros(S)
        piece_com_off, piece_inertia = np.zeros(S), np.ones(S)
        children: list[list[int]] = []
        pieces_of = {}  # link -> its pieces, built once
        lumped = [(lm, piece_index(boom, lm.link - 1, lm.position_m)) for lm in all_lumped_masses(boom) if lm.link >= 1]
        for k, s in enumerate(self.spots):
            if s.link == 0:
                children.append([turret])
                continue
            i = s.link - 1
            pieces = pieces_of.setdefault(i, link_pieces(boom, i))
            pc = pieces[piece_index(boom, i, s.position_m)]
            b = body(pc.name)
            cut[k] = b
            offset[k] = s.position_m - pc.start_m
            children.append([c for c in range(m.nbody) if parent[c] == b and c != b])
            m_sl, c_sl, sliver_inertia[k] = _sliver(boom, i, pc, s.position_m, lumped)
            sliver_mass[k] = m_sl
            share_m[k] = m_sl / pc.mass_kg
            piece_com_off[k] = pc.com_m - pc.start_m
            piece_inertia[k] = pc.rot_inertia_kgm2
            share_l[k] = (pc.start_m + pc.length_m - s.position_m) / pc.length_m
            com_off[k] = c_sl - pc.start_m
        self._cut, self._offset = cut, offset
        self._share_m, self._share_l, self._com_off = share_m, share_l, com_off
        self._sliver_mass, self._sliver_inertia = sliver_mass, sliver_inertia
        self._piece_com_off, self._piece_inertia = piece_com_off, piece_inertia
        self._turret_depth = np.array([s.position_m if s.link == 0 else 0.0 for s in self.spots])
        self._is_turret = np.array([s.link == 0 for s in self.spots])
        self._turret = int(turret)

        # per section, 0/1 over all bodies: the children of its cut (whose cfrc_int carry the outboard subtrees)
        self._cut_body = np.where(cut >= 0, cut, 0)  # (the turret: any row; its sliver terms are masked)
        self._child = np.zeros((S, m.nbody))
        for k, ch in enumerate(children):
            self._child[k, ch] = 1.0
        # the cut body's own net force is cfrc_int[b] − Σ cfrc_int[child]: the children of each cut (turret: none)
        self._child_of_cut = self._child * (cut >= 0)[:, None]
        self._sub_mass = m.body_subtreemass.copy()
        self._alpha = float(physics.alpha_per_s)

        # cylinder ends: site, physical place (link 0 = turret; x along the link, or minus the depth on the turret)
        ends_site, ends_link, ends_x, ends_sign, ends_cyl = [], [], [], [], []
        for c, j in enumerate(physics.cylinder_joints):
            cyl = boom.joints[j].cylinder
            for kind, sign in (("barrel", -1.0), ("rod", 1.0)):
                ends_site.append(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{boom.joints[j].name}_{kind}"))
                if kind == "rod":
                    ends_link.append(j + 1)
                    ends_x.append(cyl.distal_anchor_m[0])
                elif j == 0:
                    ends_link.append(0)
                    ends_x.append(cyl.proximal_anchor_m[1])  # minus its depth below the pivot
                else:
                    ends_link.append(j)
                    ends_x.append(boom.links[j - 1].length_m + cyl.proximal_anchor_m[0])
                ends_sign.append(sign)
                ends_cyl.append(c)
        self._ends_site = np.array(ends_site, dtype=int)
        self._ends_sign = np.array(ends_sign)
        self._ends_cyl = np.array(ends_cyl, dtype=int)
        site_body = m.site_bodyid[self._ends_site]
        E = len(ends_site)
        # κ = (model-outboard) − (physically outboard): the correction of cfrc_int's accounting of each end
        self._kappa = np.zeros((S, E))
        self._own = np.zeros((S, E))  # ends whose site is on the cut body itself (its inertial force needs them)
        for k, s in enumerate(self.spots):
            model_out = set().union(*(subtree[c] for c in children[k]))
            for e in range(E):
                if s.link == 0:
                    phys = ends_link[e] >= 1 or -ends_x[e] < s.position_m
                else:
                    phys = ends_link[e] > s.link or (ends_link[e] == s.link and ends_x[e] > s.position_m)
                self._kappa[k, e] = float(site_body[e] in model_out) - float(phys)
                self._own[k, e] = float(site_body[e] == cut[k])
        self._actuators = physics.actuators
        self.n_samples = int(n_samples)
        self.row = 0
        self._pipe = None  # `attach_pipe`
        self._m, self._d = m, physics.data
        self._raw = self._allocate(max(self.n_samples, 1))
        self._copies = self._pairs(self._raw)
        self._area = np.array([s.area_m2 for s in self.sections])
        self._w_top = np.array([s.section_modulus_top_m3 for s in self.sections])
        self._w_bot = np.array([s.section_modulus_bottom_m3 for s in self.sections])

    @staticmethod
    def _section_of(boom, spot: HotSpot) -> Section:
        from boompump.errors import InputError

        sec = boom.sections.turret if spot.link == 0 else boom.sections.links[spot.link - 1]
        if sec is None:
            where = "the turret" if spot.link == 0 else f"link {spot.link}"
            raise InputError(f"hot_spots.{spot.name}: {where} has no section in the boom file")
        return sec

    def attach_pipe(self, layout: dict[str, np.ndarray], forces_n: np.ndarray, path_points_m: np.ndarray) -> None:
        """Split the cut pieces' pipe forces at the sections exactly, from the forces themselves rather than their
        resultant on the piece (MjData.xfrc_applied, shared by the sliver's length share without this).

        ``layout``: `boompump.coupling.pipe_forces.PipeCoupling.pipe_layout` (each force's body and path points,
        each point's link and place along it); ``forces_n`` (k, 2) and ``path_points_m`` (P, 2): live arrays holding,
        whenever a sample is taken, the world (x, z) pipe forces that xfrc_applied holds and the path they act on
        (the coupling's ``applied_forces_n`` / ``applied_path_m``), copied by every `sample`. Of a force on the cut
        piece, the part outboard of the section is the sliver's: a bend's whole force if its point lies beyond the
        section, a segment's (spread evenly along it) by the length beyond, at the middle of that length; a force
        at the piece's inboard end (a swivel's elbow at the link's root) is the inboard part's."""
        S = len(self.spots)
        body = np.asarray(layout["force_body"], dtype=int)
        a, e = np.asarray(layout["start_point"], dtype=int), np.asarray(layout["end_point"], dtype=int)
        link, pos = np.asarray(layout["point_link"], dtype=int), np.asarray(layout["point_position_m"], dtype=float)
        k = len(body)
        W, C = np.zeros((S, k)), np.zeros((S, k))  # outboard share; the shift of its point toward the start
        for s, spot in enumerate(self.spots):
            if spot.link == 0:
                continue  # the turret: every pipe force on the boom is outboard, through cfrc_int
            i, x = spot.link - 1, spot.position_m
            for j in np.nonzero(body == self._cut[s])[0]:
                se = pos[e[j]] - x  # the end beyond the section, m (the flow runs root to tip)
                sa = (pos[a[j]] if link[a[j]] == i else 0.0) - x  # a start on the link before: its root
                if a[j] == e[j] or se <= sa:  # a bend, or a segment across the link (a swivel's leg)
                    W[s, j] = float(se > 0.0)
                else:
                    W[s, j] = min(max(se, 0.0), se - sa) / (se - sa)
                    C[s, j] = 0.5 * W[s, j]
        j = np.nonzero(W.any(axis=0))[0]  # the forces on a cut piece: the only ones a sliver takes a part of
        self._pipe = (W[:, j], (W * C)[:, j], a[j], e[j], j)
        self._pipe_src = (forces_n, path_points_m)
        n = max(self.n_samples, 1)
        self._raw["pipe_force"] = np.empty((n, k, 2))
        self._raw["pipe_path"] = np.empty((n, path_points_m.shape[0], 2))
        self._copies = self._pairs(self._raw)

    def _allocate(self, n: int) -> dict[str, np.ndarray]:
        """The sample buffers, uninitialised: `sample` writes every row `resultants` reads (the subtrees' momenta are
        read only with a Rayleigh α, the pipe's only once attached)."""
        m = self.physics.model
        R, E, J = m.nbody, m.nsite, m.nu
        k, P = (0, 0) if self._pipe is None else (self._pipe_src[0].shape[0], self._pipe_src[1].shape[0])
        shapes = {"cint": (R, 6), "xfrc": (R, 6), "xpos": (R, 3), "xmat": (R, 9), "scom": (R, 3), "svel": (R, 3),
                  "samom": (R, 3), "o": (3,), "site": (E, 3), "force": (J,), "pipe_force": (k, 2), "pipe_path": (P, 2)}
        return {key: np.empty((n, *shape)) for key, shape in shapes.items()}

    # ------------------------------------------------------------------------------------
    # Hot path

    def sample(self, row: int | None = None, raw: dict | None = None) -> None:
        """Copy the state's rows into sample ``row`` (default: the next one). The MuJoCo data must hold a forward pass
        (positions, velocities, accelerations and forces of one instant: after `mj_forward`, or after `mj_step`,
        whose stage data are those of the step's start)."""
        m, d = self._m, self._d
        r = self.row if row is None else row
        mujoco.mj_rnePostConstraint(m, d)
        if self._alpha:
            mujoco.mj_subtreeVel(m, d)
        # whole arrays by slice assignment (a fifth of np.take's cost) from views of MjData's arrays taken once;
        # `resultants` picks the rows it needs
        for buf, src in (self._copies if raw is None else self._pairs(raw)):
            buf[r] = src
        if row is None:
            self.row += 1

    def _pairs(self, raw: dict) -> tuple:
        """(buffer, live source) of every row `sample` copies: views of MjData's arrays (valid for the data's
        lifetime) and the pipe's live arrays; the subtrees' momenta only with a Rayleigh α."""
        d = self._d
        src = {"cint": d.cfrc_int, "xfrc": d.xfrc_applied, "xpos": d.xpos, "xmat": d.xmat, "o": d.subtree_com[1],
               "site": d.site_xpos, "force": d.actuator_force}
        if self._alpha:
            src.update(scom=d.subtree_com, svel=d.subtree_linvel, samom=d.subtree_angmom)
        if self._pipe is not None:
            src.update(pipe_force=self._pipe_src[0], pipe_path=self._pipe_src[1])
        return tuple((raw[k], v) for k, v in src.items())

    # ------------------------------------------------------------------------------------
    # Read-outs

    def now(self) -> SectionForces:
        """The section forces of the MuJoCo data's current state (one sample)."""
        raw = self._allocate(1)
        self.sample(0, raw)
        return self.resultants(raw)

    def resultants(self, raw: dict | None = None) -> SectionForces:
        """N, V, M and the fibre stresses of every sample recorded so far (or of ``raw``): one pass of
        `boompump.boom.loads_kernel.section_resultants_kernel` over the samples."""
        if raw is None:
            raw = {k: v[: self.row] for k, v in self._raw.items()}
        T, S = raw["cint"].shape[0], len(self.spots)
        N, V, M = np.empty((T, S)), np.empty((T, S)), np.empty((T, S))
        if self._pipe is None:
            pipe = (False, np.zeros((S, 0)), np.zeros((S, 0)), *(np.zeros(0, dtype=np.int64),) * 3)
        else:
            pipe = (True, *self._pipe)
        section_resultants_kernel(
            *(np.ascontiguousarray(raw[k]) for k in ("cint", "xfrc", "xpos", "xmat", "scom", "svel", "samom", "o",
                                                     "site", "force", "pipe_force", "pipe_path")),
            self._child, self._cut_body, self._is_turret, self._offset, self._turret, self._turret_depth,
            self._ends_site, self._actuators, self._ends_cyl, self._ends_sign, self._own, self._kappa,
            self._share_m, self._share_l, self._com_off, self._sliver_mass, self._sliver_inertia,
            self._piece_com_off, self._piece_inertia, self._sub_mass, self._alpha, *pipe, N, V, M)
        return SectionForces(self.names, N, V, M, N / self._area + M / self._w_top, N / self._area - M / self._w_bot)


def _sliver(boom, i: int, piece, x: float, lumped: list) -> tuple[float, float, float]:
    """Mass (kg), centre of mass (m along link i) and rotary inertia about that centre (kg m², the boom-plane normal)
    of piece ``piece``'s part beyond x: its beam and its lumped masses past x (a lumped mass exactly at x stays
    inboard)."""
    mu = boom.link_mass_per_length_kg_m(i)
    end = piece.start_m + piece.length_m
    parts = [(mu * (end - x), 0.5 * (x + end), mu * (end - x) ** 3 / 12.0)]  # (mass, centre, own inertia)
    for lm, k in lumped:  # (`structure.all_lumped_masses` with each one's piece)
        if lm.link == i + 1 and k == piece.index and lm.position_m > x:
            parts.append((lm.mass_kg, lm.position_m, lm.rot_inertia_kgm2))
    mass = sum(p[0] for p in parts)
    if mass <= 0:
        return 0.0, 0.5 * (x + end), 0.0
    com = sum(p[0] * p[1] for p in parts) / mass
    return mass, com, sum(p[2] + p[0] * (p[1] - com) ** 2 for p in parts)


def section_rows(loads: SectionLoads, forces: SectionForces, row: int = 0) -> list[dict]:
    """One sample's section forces as records (the JSON `sections` of `boompump loads`), links numbered from 1 (0: the
    turret), with the static utilisation: the larger fibre stress over the steel's yield strength."""
    out = []
    for k, (spot, sec) in enumerate(zip(loads.spots, loads.sections)):
        top, bot = float(forces.stress_top_pa[row, k]), float(forces.stress_bottom_pa[row, k])
        out.append({"name": spot.name, "link": spot.link, "position_m": spot.position_m,
                    "bending_moment_Nm": float(forces.bending_moment_nm[row, k]),
                    "axial_force_N": float(forces.axial_force_n[row, k]),
                    "shear_force_N": float(forces.shear_force_n[row, k]),
                    "stress_top_mpa": top / 1e6, "stress_bottom_mpa": bot / 1e6,
                    "utilisation": max(abs(top), abs(bot)) / sec.yield_strength_pa,
                    "detail_category_mpa": spot.detail_category_mpa, "gamma_mf": spot.gamma_mf})
    return out
