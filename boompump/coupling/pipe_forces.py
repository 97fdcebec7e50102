"""The boom/pump interaction (paper section V, Fig. 10): pipe path and head from the boom, pipe forces into it.

Each coupling step the boom's state gives the pipe path (the pipe axis on every rigid piece, in the world
frame) and the head h (highest pipe point above the pump outlet); the pump advances and its concrete state
gives the pipeline forces (eqs. 10-11 segment forces and the bend thrusts, `boompump.pump.pipeline`, beyond the
static weight of the concrete, which the boom carries as mass), which
are written into ``MjData.xfrc_applied`` of the pieces the pipe is clamped to, as the force plus its torque
about the piece's centre of mass (cleared and rewritten, never accumulated).

Path layout: the pump outlet on the truck, the top of the riser through the turret, then one point per
piece of every link, at the piece's distal end on the pipe axis (``offset_m`` above the link axis). Each point
is its own group of `PipelineForces`, so a segment (from the previous point to this one) lies on, and acts on,
this point's piece, and the bend at a piece's end acts on that piece. Forces on the truck and turret go to the
ground and are dropped.

The joints (``[pipeline] joint_crossing``):

- "swivel" (the default since issue 15): a rigid pipe off the link axis can only follow a joint's rotation through a
  rotary joint coaxial with the pin, as real booms cross their articulations. The riser tops out at the joint-0 pin,
  and at every further joint the path runs from the link's end down to the pin (on that link's last piece) and up to
  the next link's pipe start (on its first piece); in the plane the swivel's two lateral elbows project onto the pin
  point (their bend is put on the inboard link: at the pin, the moment about it is nil and the generalised force
  the same on either side). The crossing is the same for any number of elements (3 vs 12: stress ranges within 3 %
  at resonance), and a straight link between two swivels under steady flow feels no net force or moment (its wall
  friction is balanced by the pressure drop between its elbows); the boom is excited by the column's inertia and
  momentum at the elbows. Under a uniform pressure the pipe loads the part outboard of a pin only by its open end's
  thrust (tests/test_pipe_path.py).
- "chord" (the first rounds' path): straight from one link's last pipe point to the next link's first-piece point.
  Its bend at the joint depends on the first piece's length, so in the folded poses the stress ranges change by
  11-16 % between 3 and 12 elements per link, and in a straight pose steady wall friction at the offset is an
  unbalanced moment on the boom (long-span at 0.45 Hz: tip RMS 1.63 m/s² against the swivel's 1.07).

The spatial boom (``planar = false``): `boompump.coupling.pipe_spatial` (the mixin `SpatialPipe`, its methods
and its docstring).

Speed: with numba (`boompump.pump._jit`, the ``fast`` extra) `update_path`, `head_m`, `compute` and `write_xfrc`
run compiled kernels (`boompump.coupling.pipe_kernels`), and `exchange` does all four in one call; they write the same buffers with the
same formulas, in the same order, as the numpy methods (``_update_path_numpy``, ``_compute_numpy``,
``_write_xfrc_numpy``; `PipelineForces.update` with hydrostatic=False is the reference), which run without numba
or with BOOMPUMP_NO_JIT=1 (tests/test_kernels.py compares the two).
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.boom.physics import BoomPhysics
from boompump.pump._jit import JIT_ACTIVE
from boompump.pump.pipeline import PipelineForces
from boompump.boom.structure import link_pieces
from boompump.coupling.pipe_spatial import SpatialPipe

PUMP_OUTLET_M = (-2.5, 1.6)  # pump outlet on the truck (behind the turret, above the chassis), x and z, m

from boompump.coupling.pipe_kernels import (  # noqa: F401  (the kernels are part of this module's interface)
    _NC, _warm_up, exchange_kernel, forces_kernel, head_kernel, path_kernel, spatial_path_kernel, spatial_xfrc_kernel,
    xfrc_kernel)


class PipeCoupling(SpatialPipe):
    """Pipe path, head and pipe forces between a `BoomPhysics` and a `boompump.pump.Pump` (no allocation per step)."""

    def __init__(self, physics: BoomPhysics, pump_params):
        self.physics = physics
        m = physics.model
        boom = physics.boom
        offset = boom.pipeline.offset_m
        # The swivels (module docstring): with the pipe off the link axis (offset > 0) it crosses every joint through
        # a rotary joint coaxial with the pin: down from the link's end to the pin, up to the next link's pipe.
        swivels = offset > 0.0 and boom.pipeline.joint_crossing == "swivel"
        bodies, local, pieces, piece_points = [], [], [], []
        last = None  # (body, length) of the previous link's last piece
        where = []  # (link, position along it, m) of each point, for `pipe_layout`
        self._pins = []  # path index of the pin point of joints 1.. (swivels)
        for i, link in enumerate(boom.links):
            chain = link_pieces(boom, i)
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, piece.name) for piece in chain]
            if swivels:
                if last is not None:  # the pin of joint i, on the previous link's last piece
                    self._pins.append(len(bodies) + 2)
                    bodies.append(last[0])
                    local.append((last[1], 0.0, 0.0))
                    where.append((i - 1, boom.links[i - 1].length_m))
                bodies.append(ids[0])  # the pipe's start on this link, above the pin
                local.append((0.0, 0.0, offset))
                where.append((i, 0.0))
            for b, piece in zip(ids, chain):
                piece_points.append(len(bodies))
                bodies.append(b)
                local.append((piece.length_m, 0.0, offset))
                where.append((i, piece.start_m + piece.length_m))
            pieces += ids
            last = (ids[-1], chain[-1].length_m)
        self._where = where
        self.piece_bodies = np.array(pieces, dtype=int)  # the links' pieces, root to tip
        # index in `path_points_m` of each piece's distal pipe point (piece_bodies' order)
        self.piece_point_index = np.array(piece_points, dtype=int) + 2
        hose_bodies = []
        if boom.hose is not None:  # the tip bend and the hose's segments continue the path to the hose outlet
            from boompump.boom.hose import pipe_anchors

            for name, lx, lz in pipe_anchors(boom):
                hose_bodies.append(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))
                local.append((lx, 0.0, lz))
        self.hose_bodies = np.array(hose_bodies, dtype=int)  # bend and hose segments (the path's last points)
        bodies = bodies + hose_bodies
        self.path_bodies = np.array(bodies, dtype=int)
        self._local = np.array(local)  # (n, 3) pipe point in each piece's frame
        n = len(bodies)
        turret = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")
        # the riser tops out over the slewing joint: at the joint-0 swivel on the pin (offset > 0), else on the pipe
        self._fixed_points = np.array([PUMP_OUTLET_M, (0.0, boom.base_height_m + (0.0 if swivels else offset))])
        self._points = np.zeros((n + 2, 2))
        self._points[:2] = self._fixed_points
        self._groups = [self._points[k : k + 1] for k in range(n + 2)]  # views: one point per group
        self._xyz = np.zeros((n, 3))
        self._xmat = np.zeros((n, 9))
        self._lx, self._lz = self._local[:, 0].copy(), self._local[:, 2].copy()
        self._tmp1 = np.zeros(n)
        self._px_out, self._pz_out = self._points[2:, 0], self._points[2:, 1]  # views: written in place
        # Pipe length (riser + boom + bend and hose) for the pump's friction and column inertia: along the path.
        length = float(np.hypot(*(self._fixed_points[1] - self._fixed_points[0]))) + sum(l.length_m for l in boom.links)
        if swivels:  # up from the joint-0 pin, then down to and up from each further pin
            length += offset * (2 * len(boom.links) - 1)
        if boom.hose is not None:
            length += boom.hose.bend_radius_m * boom.hose.bend_angle_rad + boom.hose.length_m
        self.pipe_length_m = length
        self.pump_params = pump_params.replace(pipeline_length_m=length)
        # The concrete is carried as mass by the boom (its weight acts through the boom's gravity), so the pipe
        # forces exclude the static column weight (hydrostatic=False), or it would be counted twice.
        self.forces = PipelineForces([1] * (n + 2), self.pump_params, hydrostatic=False)
        # Which body each force acts on: group 0 is the truck (world), group 1 the turret, group k+2 piece k.
        group_body = np.r_[0, turret, self.path_bodies]
        self.force_body = group_body[self.forces.link_index]
        k = len(self.force_body)
        self._scatter = np.zeros((m.nbody, k))  # constant 0/1 matrix: body totals = S @ per-force values
        on_boom = np.isin(self.force_body, self.path_bodies)
        self._scatter[self.force_body[on_boom], np.nonzero(on_boom)[0]] = 1.0
        self._com = np.zeros((k, 3))
        self._torque = np.zeros(k)
        self._tmp = np.zeros(k)
        self._fx = np.zeros(m.nbody)
        self._fz = np.zeros(m.nbody)
        self._ty = np.zeros(m.nbody)
        self._xfrc = physics.data.xfrc_applied  # persistent views
        f, p = self.forces.forces_n, self.forces.points_m
        self._fxs, self._fzs = f[:, 0], f[:, 1]
        self._px, self._pz = p[:, 0], p[:, 1]
        self._comx, self._comz = self._com[:, 0], self._com[:, 2]
        # Kernel inputs (numba): persistent MjData views (like _xfrc), the piece bodies, each force's body (-1: not
        # on the boom, dropped), the float constants (see _NC) and the output buffers of the numpy methods.
        d = physics.data
        self._xpos, self._xmat_d, self._xipos = d.xpos, d.xmat, d.xipos
        self._bodies = np.ascontiguousarray(self.path_bodies, dtype=np.int64)
        self._force_body_k = np.where(on_boom, self.force_body, -1).astype(np.int64)
        pp = self.pump_params
        self._kc = np.r_[pp.pipe_area_m2, pp.concrete_density_kg_m3, pp.gravity_m_s2, pp.friction_k1_pa_m,
                         pp.friction_k2_pa_s_m2, pp.yield_regularisation_m_s, self._lx, self._lz].astype(float)
        self._f_out, self._p_out, self._pr_out = self.forces.forces_n, self.forces.points_m, self.forces.pressures_pa
        #: the pipe forces as last written into xfrc_applied (`write_xfrc`, `exchange`): a line's forces move on with
        #: its next step, these stay those the boom feels until the next exchange (`SectionLoads.attach_pipe`)
        self.applied_forces_n = np.zeros((k, 2))
        self.applied_path_m = np.zeros_like(self._points)  # and the path they were computed on
        self.jit = JIT_ACTIVE  # False: the numpy methods (set it to compare the two)
        #: equal parts of a coupling step whose pipe forces the boom holds in turn (`hold_block`; the co-simulation
        #: sets it from its scenario's force_step_s before the run; 1: one force per step)
        self.force_blocks = 1
        self._blocks = np.zeros((1, k, 2))  # the rigid column's forces at each block's end (`advance_pump`)
        self._blocks_fresh = False
        self._n_cross = 0  # the crossovers (`boompump.coupling.pipe_spatial`): none on a planar or uncrossed boom
        self._cross_acc = np.zeros(0)  # the concrete's acceleration at each crossover, m/s2 (`crossover_forces_n`)
        self._blocks_acc = np.zeros(1)  # the rigid column's acceleration at each block's end
        self.spatial = not boom.planar
        if self.spatial:  # its own kernels (`spatial_path_kernel`, `spatial_xfrc_kernel`) or numpy (self.jit False)
            self._init_spatial(boom, turret)
        _warm_up()

    def pipe_layout(self) -> dict[str, np.ndarray]:
        """Where each pipe force acts, for splitting a piece's pipe forces at a section (`SectionLoads.attach_pipe`):
        ``force_body`` (k,) its body (0: the ground, dropped), ``start_point`` / ``end_point`` (k,) the path points it
        spans (a segment: from one to the next, in flow order, its force spread evenly along it; a bend: both its
        point), ``point_link`` (P,) the link (0-based) each path point is on (-1: the truck, the turret, the hose)
        and ``point_position_m`` (P,) its place along that link's axis from the link's root, m."""
        P = self._points.shape[0]
        link = np.full(P, -1, dtype=int)
        pos = np.zeros(P)
        for k, (i, x) in enumerate(self._where):
            link[2 + k], pos[2 + k] = i, x
        n_seg = P - 1
        k = len(self.force_body)
        start, end = np.zeros(k, dtype=int), np.zeros(k, dtype=int)
        start[:n_seg], end[:n_seg] = np.arange(n_seg), np.arange(1, n_seg + 1)
        start[n_seg:] = end[n_seg:] = np.arange(1, P - 1)
        return {"force_body": np.asarray(self.force_body, dtype=int), "start_point": start, "end_point": end,
                "point_link": link, "point_position_m": pos}

    @property
    def path_points_m(self) -> np.ndarray:
        """(n + 2, 2) world (x, z) of the pipe points, pump outlet first, as of the last `update_path` (m); the
        live array, rewritten in place by every update: copy it to keep a snapshot."""
        return self._points

    def update_path(self) -> list[np.ndarray]:
        """Pipe points (world x, z) from the current boom state: a list of (1, 2) views, in flow order."""
        if self.spatial:
            if self.jit:
                spatial_path_kernel(self._xpos, self._xmat_d, self._bodies, self._local3, self._turret,
                                    self._fixed3, self._h, self._world, self._points)
            else:
                self._update_path_spatial()
            return self._groups
        if self.jit:
            path_kernel(self._xpos, self._xmat_d, self._bodies, self._kc, self._points)
            return self._groups
        return self._update_path_numpy()

    def _update_path_numpy(self) -> list[np.ndarray]:
        d = self.physics.data
        np.take(d.xmat, self.path_bodies, axis=0, out=self._xmat)
        np.take(d.xpos, self.path_bodies, axis=0, out=self._xyz)
        # world point = xpos + R (lx, 0, lz): x = x0 + lx R00 + lz R02, z = z0 + lx R20 + lz R22 (R row-major)
        R = self._xmat
        px, pz, lx, lz, tmp = self._px_out, self._pz_out, self._lx, self._lz, self._tmp1
        np.multiply(R[:, 0], lx, out=px)
        np.multiply(R[:, 2], lz, out=tmp)
        px += tmp
        px += self._xyz[:, 0]
        np.multiply(R[:, 6], lx, out=pz)
        np.multiply(R[:, 8], lz, out=tmp)
        pz += tmp
        pz += self._xyz[:, 2]
        return self._groups

    def update_path_head(self) -> float:
        """`update_path` and `head_m` in one call (one kernel with numba: `path_kernel` returns the head); the head, m."""
        if self.spatial and self.jit:
            return spatial_path_kernel(self._xpos, self._xmat_d, self._bodies, self._local3, self._turret,
                                       self._fixed3, self._h, self._world, self._points)
        if self.jit:
            return path_kernel(self._xpos, self._xmat_d, self._bodies, self._kc, self._points)
        self.update_path()
        return self.head_m()

    def head_m(self) -> float:
        """Static head: highest pipe point above the pump outlet, m (the paper's input h)."""
        # a Python float: numpy scalars would make the pump's scalar hot loop several times slower
        if self.jit:
            return head_kernel(self._points)  # numba returns a Python float
        return max(0.0, float(self._points[:, 1].max() - self._points[0, 1]))

    def exchange(self, pump) -> float:
        """One coupling exchange: the path from the current MjData (`update_path`), the pipe forces for the pump's
        current state (`compute`) written into xfrc_applied (`write_xfrc`); returns the head, m (`head_m`).

        One compiled call with numba; else (or for a path with a zero-length segment) the numpy methods."""
        if self.jit and not self.spatial:
            head = exchange_kernel(self._xpos, self._xmat_d, self._xipos, self._xfrc, self._bodies,
                                   self._force_body_k, self._kc, self._points, self._f_out, self._p_out,
                                   self._pr_out, pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                                   pump.concrete_acceleration_m_s2())
            if head >= 0.0:
                np.copyto(self.applied_forces_n, self._f_out)
                np.copyto(self.applied_path_m, self._points)
                return head
        elif self.spatial:  # its own path and xfrc kernels (or numpy), the planar forces between
            self.update_path()
            self.compute(pump)
            self.write_xfrc()
            return self.head_m()
        else:
            self._update_path_numpy()
        self._compute_numpy(pump)
        self._write_xfrc_numpy()
        np.copyto(self.applied_forces_n, self._f_out)
        np.copyto(self.applied_path_m, self._points)
        return self.head_m()

    def start(self, pump) -> None:
        """The concrete at rest on the path of the last `update_path`, held by the pump (nothing to do for the rigid
        column: its state is the pump's)."""

    def advance_pump(self, pump, dt_s: float, head_m: float) -> None:
        """The pump from t_k to t_k + dt_s with the head of the boom's path at t_k (`LineCoupling` also moves the
        line). With ``force_blocks`` > 1, in that many equal parts, the pipe forces at each part's end kept for
        `hold_block` (the next `compute` then gives the first part's)."""
        nb = self.force_blocks
        if nb == 1:
            pump.advance(dt_s, head_m)
            return
        if self._blocks.shape[0] != nb:  # set-up, once per run
            self._blocks = np.zeros((nb, *self._f_out.shape))
            self._blocks_acc = np.zeros(nb)
        for j in range(nb):
            pump.advance(dt_s / nb, head_m)
            self.compute(pump)
            np.copyto(self._blocks[j], self._f_out)
            if self._n_cross:
                self._blocks_acc[j] = pump.concrete_acceleration_m_s2()
        self._blocks_fresh = True

    def hold_block(self, j: int) -> None:
        """The pipe forces of the last advance's part ``j`` (of `force_blocks`) into xfrc_applied."""
        np.copyto(self._f_out, self._blocks[j])
        if self._n_cross:
            self._cross_acc.fill(self._blocks_acc[j])
        self.write_xfrc()

    def apply(self, pump) -> None:
        """Compute the pipe forces for the pump's current state and write them into xfrc_applied."""
        self.compute(pump)
        self.write_xfrc()

    def compute(self, pump) -> None:
        """Pipe forces for the pump's current state on the last path (no MjData); after a blocked advance, part 0's."""
        if self._blocks_fresh:
            self._blocks_fresh = False
            np.copyto(self._f_out, self._blocks[0])
            if self._n_cross:
                self._cross_acc.fill(self._blocks_acc[0])
            return
        if self._n_cross:  # the rigid column: one acceleration everywhere
            self._cross_acc.fill(pump.concrete_acceleration_m_s2())
        if self.jit and forces_kernel(self._kc, self._points, self._f_out, self._p_out, self._pr_out,
                                      pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                                      pump.concrete_acceleration_m_s2()):
            return
        self._compute_numpy(pump)

    def _compute_numpy(self, pump) -> None:
        self.forces.update(self._groups, pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                           pump.concrete_acceleration_m_s2())

    def write_xfrc(self) -> None:
        """Write the last computed pipe forces into xfrc_applied: force plus torque about each piece's CoM."""
        if self.spatial:
            if self.jit:
                spatial_xfrc_kernel(self._xipos, self._xmat_d, self._turret, self._force_body_k, self._f_out,
                                    self._world, len(self._seg_a), self._xfrc)
            else:
                self._write_xfrc_spatial()
            if self._n_cross:
                self._write_crossovers()
        elif self.jit:
            xfrc_kernel(self._xipos, self._force_body_k, self._f_out, self._p_out, self._xfrc)
        else:
            self._write_xfrc_numpy()
        np.copyto(self.applied_forces_n, self._f_out)
        np.copyto(self.applied_path_m, self._points)

    def _write_xfrc_numpy(self) -> None:
        d = self.physics.data
        np.take(d.xipos, self.force_body, axis=0, out=self._com)
        # torque about the body's centre of mass, y component of (p - c) x F in the x-z plane: rz Fx - rx Fz
        np.subtract(self._pz, self._comz, out=self._tmp)
        np.multiply(self._tmp, self._fxs, out=self._torque)
        np.subtract(self._px, self._comx, out=self._tmp)
        self._tmp *= self._fzs
        self._torque -= self._tmp
        S = self._scatter
        np.dot(S, self._fxs, out=self._fx)
        np.dot(S, self._fzs, out=self._fz)
        np.dot(S, self._torque, out=self._ty)
        x = self._xfrc
        x[:, 0] = self._fx
        x[:, 2] = self._fz
        x[:, 4] = self._ty
