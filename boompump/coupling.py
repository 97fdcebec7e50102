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
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.physics import BoomPhysics
from boompump.pump.pipeline import PipelineForces
from boompump.structure import link_pieces

PUMP_OUTLET_M = (-2.5, 1.6)  # pump outlet on the truck (behind the turret, above the chassis), x and z, m


class PipeCoupling:
    """Pipe path, head and pipe forces between a `BoomPhysics` and a `boompump.pump.Pump` (no allocation per step)."""

    def __init__(self, physics: BoomPhysics, pump_params):
        self.physics = physics
        m = physics.model
        boom = physics.boom
        offset = boom.pipeline.offset_m
        bodies, local = [], []
        for i, link in enumerate(boom.links):
            for piece in link_pieces(boom, i):
                bodies.append(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, piece.name))
                local.append((piece.length_m, 0.0, offset))
        self.piece_bodies = np.array(bodies, dtype=int)
        self._local = np.array(local)  # (n, 3) pipe point in each piece's frame
        n = len(bodies)
        turret = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")
        # the riser tops out over the slewing joint at the pipe's height above the link axis
        self._fixed_points = np.array([PUMP_OUTLET_M, (0.0, boom.base_height_m + offset)])
        self._points = np.zeros((n + 2, 2))
        self._points[:2] = self._fixed_points
        self._groups = [self._points[k : k + 1] for k in range(n + 2)]  # views: one point per group
        self._xyz = np.zeros((n, 3))
        self._xmat = np.zeros((n, 9))
        self._lx, self._lz = self._local[:, 0].copy(), self._local[:, 2].copy()
        self._tmp1 = np.zeros(n)
        self._px_out, self._pz_out = self._points[2:, 0], self._points[2:, 1]  # views: written in place
        # Pipe length (riser + boom) for the pump's friction and column inertia: straight-line along the path.
        length = float(np.hypot(*(self._fixed_points[1] - self._fixed_points[0]))) + sum(l.length_m for l in boom.links)
        self.pipe_length_m = length
        self.pump_params = pump_params.replace(pipeline_length_m=length)
        # The concrete is carried as mass by the boom (its weight acts through the boom's gravity), so the pipe
        # forces exclude the static column weight (hydrostatic=False), or it would be counted twice.
        self.forces = PipelineForces([1] * (n + 2), self.pump_params, hydrostatic=False)
        # Which body each force acts on: group 0 is the truck (world), group 1 the turret, group k+2 piece k.
        group_body = np.r_[0, turret, self.piece_bodies]
        self.force_body = group_body[self.forces.link_index]
        k = len(self.force_body)
        self._scatter = np.zeros((m.nbody, k))  # constant 0/1 matrix: body totals = S @ per-force values
        on_boom = np.isin(self.force_body, self.piece_bodies)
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

    def update_path(self) -> list[np.ndarray]:
        """Pipe points (world x, z) from the current boom state: a list of (1, 2) views, in flow order."""
        d = self.physics.data
        np.take(d.xmat, self.piece_bodies, axis=0, out=self._xmat)
        np.take(d.xpos, self.piece_bodies, axis=0, out=self._xyz)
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

    def head_m(self) -> float:
        """Static head: highest pipe point above the pump outlet, m (the paper's input h)."""
        # a Python float: numpy scalars would make the pump's scalar hot loop several times slower
        return max(0.0, float(self._points[:, 1].max() - self._points[0, 1]))

    def apply(self, pump) -> None:
        """Compute the pipe forces for the pump's current state and write them into xfrc_applied."""
        self.compute(pump)
        self.write_xfrc()

    def compute(self, pump) -> None:
        """Pipe forces for the pump's current state on the last path (touches no MjData: may run beside mj_step)."""
        self.forces.update(self._groups, pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                           pump.concrete_acceleration_m_s2())

    def write_xfrc(self) -> None:
        """Write the last computed pipe forces into xfrc_applied: force plus torque about each piece's CoM."""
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
