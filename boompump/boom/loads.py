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
is on; for the turret t up and n toward the boom):

    axial_force_N    N = −F·t        (tension positive)
    shear_force_N    V = F·n         (the inboard part pushing the outboard part along +n positive)
    bending_moment_Nm M = −M_c·(n × t)  (top fibre, the +n side, in tension positive: hogging)

and the fibre stresses σ = N/A ± M/W of `boompump.boom.sections`. Left out: the sliver's centripetal force
(ω² d m, ω below 0.1 rad/s here); its Rayleigh α force is the piece's by the sliver's mass share. At a hinge (the sliver a whole piece) the recovery is exact: tests/test_loads.py
checks it against MuJoCo's hinge torque, and the default chain against a 4x finer one.

Hot path: `SectionLoads.sample` runs the two MuJoCo passes and copies a handful of rows into preallocated arrays
(no allocation); `SectionLoads.resultants` derives N, V, M for all samples at once, vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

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
        lumped = all_lumped_masses(boom)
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
        self._base_z = float(m.body_pos[turret][2])

        # the bodies whose rows a sample copies: the cut bodies and every child of a cut
        rows = sorted({int(b) for b in cut if b >= 0} | {c for ch in children for c in ch})
        self._rows = np.array(rows, dtype=int)
        pos = {b: r for r, b in enumerate(rows)}
        self._cut_row = np.array([pos[b] if b >= 0 else 0 for b in cut])
        self._child = np.zeros((S, len(rows)))
        for k, ch in enumerate(children):
            for c in ch:
                self._child[k, pos[c]] = 1.0
        # children of the cut body among all bodies (the cut body's own net force: cfrc_int[b] − Σ cfrc_int[child])
        self._sub_mass = m.body_subtreemass[self._rows].copy()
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
        self._raw = self._allocate(max(self.n_samples, 1))
        self._bufs = tuple(self._raw.values())  # (the order of `_allocate`)
        self._m, self._d = m, physics.data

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
        self._pipe = (W, W * C, a, e)
        self._pipe_src = (forces_n, path_points_m)
        self._raw = self._allocate(max(self.n_samples, 1))
        self._bufs = tuple(self._raw.values())

    def _allocate(self, n: int) -> dict[str, np.ndarray]:
        m = self.physics.model
        R, E, J = m.nbody, m.nsite, m.nu
        k, P = (0, 0) if self._pipe is None else (self._pipe[0].shape[1], self._pipe_src[1].shape[0])
        return {"cint": np.zeros((n, R, 6)), "xfrc": np.zeros((n, R, 6)), "xpos": np.zeros((n, R, 3)),
                "xmat": np.zeros((n, R, 9)), "scom": np.zeros((n, R, 3)), "svel": np.zeros((n, R, 3)),
                "samom": np.zeros((n, R, 3)), "o": np.zeros((n, 3)), "site": np.zeros((n, E, 3)),
                "force": np.zeros((n, J)), "pipe_force": np.zeros((n, k, 2)), "pipe_path": np.zeros((n, P, 2))}

    # ------------------------------------------------------------------------------------
    # Hot path

    def sample(self, row: int | None = None, raw: dict | None = None) -> None:
        """Copy the state's rows into sample ``row`` (default: the next one). The MuJoCo data must hold a forward pass
        (positions, velocities, accelerations and forces of one instant: after `mj_forward`, or after `mj_step`,
        whose stage data are those of the step's start)."""
        m, d = self._m, self._d
        r = self.row if row is None else row
        mujoco.mj_rnePostConstraint(m, d)
        cint, xfrc, xpos, xmat, scom, svel, samom, o, site, force, pf, pp = \
            self._bufs if raw is None else raw.values()
        # whole arrays by slice assignment (a fifth of np.take's cost); `resultants` picks the rows it needs
        cint[r] = d.cfrc_int
        xfrc[r] = d.xfrc_applied
        xpos[r] = d.xpos
        xmat[r] = d.xmat
        if self._alpha:
            mujoco.mj_subtreeVel(m, d)
            scom[r] = d.subtree_com
            svel[r] = d.subtree_linvel
            samom[r] = d.subtree_angmom
        o[r] = d.subtree_com[1]
        site[r] = d.site_xpos
        force[r] = d.actuator_force
        if self._pipe is not None:
            pf[r] = self._pipe_src[0]
            pp[r] = self._pipe_src[1]
        if row is None:
            self.row += 1

    # ------------------------------------------------------------------------------------
    # Read-outs

    def now(self) -> SectionForces:
        """The section forces of the MuJoCo data's current state (one sample)."""
        raw = self._allocate(1)
        self.sample(0, raw)
        return self.resultants(raw)

    def resultants(self, raw: dict | None = None) -> SectionForces:
        """N, V, M and the fibre stresses of every sample recorded so far (or of ``raw``), vectorised."""
        if raw is None:
            raw = {k: v[: self.row] for k, v in self._raw.items()}
        rows = self._rows  # the bodies a section needs, then the cylinders' sites and actuators
        raw = {k: (v[:, rows] if v.ndim == 3 and k not in ("site", "pipe_force", "pipe_path") else v) for k, v in raw.items()}
        raw["site"] = raw["site"][:, self._ends_site]
        raw["force"] = raw["force"][:, self._actuators]
        cint, xfrc = raw["cint"], raw["xfrc"]
        T = cint.shape[0]
        cut_children = self._child_of_cut
        o = raw["o"][:, None, :]  # (T, 1, 3)
        cr = self._cut_row
        xmat = raw["xmat"][:, cr].reshape(T, -1, 3, 3)
        t_ax, n_ax = xmat[..., :, 0], xmat[..., :, 2]  # (T, S, 3)
        c = raw["xpos"][:, cr] + t_ax * self._offset[None, :, None]
        # the turret: a vertical column under the pivot, its cut at the depth below it
        tur = self._is_turret
        if tur.any():
            c[:, tur] = np.array([0.0, 0.0, 1.0]) * (self._base_z - self._turret_depth[tur])[None, :, None]
            c[:, tur, 0] = 0.0
            c[:, tur, 1] = 0.0
            t_ax[:, tur] = np.array([0.0, 0.0, 1.0])
            n_ax[:, tur] = np.array([1.0, 0.0, 0.0])

        # cylinder end forces (rod +F u, barrel −F u, u from barrel to rod), at the sites
        site = raw["site"]  # (T, E, 3)
        rod, bar = site[:, 1::2], site[:, 0::2]
        u = rod - bar
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        f_cyl = raw["force"][:, :, None] * u  # (T, J, 3) on the rod end
        f_end = f_cyl[:, self._ends_cyl] * self._ends_sign[None, :, None]  # (T, E, 3)
        tq_end = _cross(site, f_end)  # about the origin

        # the children subtrees: cfrc_int (torque about o) and their momentum for the Rayleigh α term
        F = self._child @ cint[..., 3:]
        tq_o = self._child @ cint[..., :3]
        tq = tq_o + _cross(np.broadcast_to(o, F.shape), F)  # about the world origin
        if self._alpha:
            p = raw["svel"] * self._sub_mass[None, :, None]
            L = raw["samom"] + _cross(raw["scom"], p)  # about the world origin
            # the outboard children's momentum, and the cut piece's own (its subtree's less its children's) by the
            # sliver's mass share
            share = self._share_m[None, :, None] * (~self._is_turret)[None, :, None]
            p_out = self._child @ p
            L_out = self._child @ L
            p_own = p[:, self._cut_row] - cut_children @ p
            L_own = L[:, self._cut_row] - cut_children @ L
            F = F + self._alpha * (p_out + share * p_own)
            tq = tq + self._alpha * (L_out + share * L_own)

        # the cut piece's outboard sliver (rigid with the piece): its share of the piece's inertial force and moment.
        # The piece's own inertial force is cfrc_int − Σ children's + its external forces (pipe, its cylinder sites);
        # its angular acceleration follows from its inertial moment about its centre of mass, I α.
        own = cint[:, cr] - cut_children @ cint  # (T, S, 6) about o
        f_in = own[..., 3:] + xfrc[:, cr, :3] + self._own @ f_end
        r_com = raw["xpos"][:, cr] + t_ax * self._piece_com_off[None, :, None]
        tq_in = (own[..., :3] + _cross(np.broadcast_to(o, f_in.shape), own[..., 3:])  # about the world origin
                 + _cross(r_com, xfrc[:, cr, :3]) + xfrc[:, cr, 3:] + self._own @ tq_end)
        alpha_acc = (tq_in - _cross(r_com, f_in)) / self._piece_inertia[None, :, None]  # I α about the com
        r_sl = raw["xpos"][:, cr] + t_ax * self._com_off[None, :, None]
        f_sl = self._share_m[None, :, None] * f_in + self._sliver_mass[None, :, None] * _cross(alpha_acc, r_sl - r_com)
        tq_sl = _cross(r_sl, f_sl) + self._sliver_inertia[None, :, None] * alpha_acc
        if self._pipe is None:  # the sliver's length share of the piece's pipe forces
            f_sl = f_sl - self._share_l[None, :, None] * xfrc[:, cr, :3]
            tq_sl = tq_sl - _cross(r_sl, self._share_l[None, :, None] * xfrc[:, cr, :3]) \
                - self._share_l[None, :, None] * xfrc[:, cr, 3:]
        else:  # the outboard parts of the forces themselves (`attach_pipe`)
            W, WC, a, e = self._pipe
            pf, pp = raw["pipe_force"], raw["pipe_path"]  # (T, k, 2), (T, P, 2): world x, z
            pe, dp = pp[:, e], pp[:, a] - pp[:, e]  # each force's end point, and its start less its end
            fx, fz = pf[..., 0], pf[..., 1]
            g1 = pe[..., 1] * fx - pe[..., 0] * fz  # y of r × f at the end point
            g2 = dp[..., 1] * fx - dp[..., 0] * fz  # and per unit shift toward the start
            f_sl[..., 0] -= fx @ W.T
            f_sl[..., 2] -= fz @ W.T
            tq_sl[..., 1] -= g1 @ W.T + g2 @ WC.T
        live = (~tur).astype(float)[None, :, None]
        F = F + live * f_sl
        tq = tq + live * tq_sl

        # cylinder ends where MuJoCo's bodies and the brackets' physical places disagree
        F = F + self._kappa @ f_end
        tq = tq + self._kappa @ tq_end

        M_c = tq - _cross(c, F)
        axis = _cross(n_ax, t_ax)
        N = -(F * t_ax).sum(axis=-1)
        V = (F * n_ax).sum(axis=-1)
        M = -(M_c * axis).sum(axis=-1)
        area = np.array([s.area_m2 for s in self.sections])
        w_top = np.array([s.section_modulus_top_m3 for s in self.sections])
        w_bot = np.array([s.section_modulus_bottom_m3 for s in self.sections])
        return SectionForces(self.names, N, V, M, N / area + M / w_top, N / area - M / w_bot)

    @property
    def _child_of_cut(self) -> np.ndarray:
        """(S, R) 0/1: the children of each section's cut body (the same as the outboard children; the turret: none)."""
        out = self._child.copy()
        out[self._is_turret] = 0.0
        return out


def _cross(a, b):
    """a × b over the last axis (length 3), broadcasting: numpy.cross without its axis shuffles."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _sliver(boom, i: int, piece, x: float, lumped) -> tuple[float, float, float]:
    """Mass (kg), centre of mass (m along link i) and rotary inertia about that centre (kg m², the boom-plane normal)
    of piece ``piece``'s part beyond x: its beam and its lumped masses past x (a lumped mass exactly at x stays
    inboard)."""
    mu = boom.link_mass_per_length_kg_m(i)
    end = piece.start_m + piece.length_m
    parts = [(mu * (end - x), 0.5 * (x + end), mu * (end - x) ** 3 / 12.0)]  # (mass, centre, own inertia)
    for lm in lumped:  # (`structure.all_lumped_masses`)
        if lm.link == i + 1 and piece_index(boom, i, lm.position_m) == piece.index and lm.position_m > x:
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
