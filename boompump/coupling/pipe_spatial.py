"""The pipe forces on the spatial boom (``planar = false``): `SpatialPipe`, the part of
`boompump.coupling.pipe_forces.PipeCoupling` that places the planar pipe model's forces at the pipe's 3-D points.

The spatial boom (``planar = false``): the pipe model stays planar in the boom's plane, the turret's x-z plane,
which turns with the slew (and tilts on the base's compliance). Each exchange takes the pipe's 3-D points (the
links' pieces with ``[pipeline] lateral_offset_m`` beside the axis), gives the model their (x, z) in the turret's
frame (the boom's lateral deflection, a few mm, leaves the model's geometry), and applies the model's forces turned
into the world at the 3-D points: force plus the full torque about each body's centre of mass. So the offset pipe
twists the links (y0 Fz about their axis) and yaws the turret (-y0 Fx), and a slewed boom feels its unslewed forces
turned by the slew (tests/test_spatial_pipe.py). Its kernels are `spatial_path_kernel` and `spatial_xfrc_kernel`
(numpy methods `_update_path_spatial` and `_write_xfrc_spatial` the reference, without numba or with jit False).
"""

from __future__ import annotations

import numpy as np


class SpatialPipe:
    """The spatial boom's path and xfrc_applied (module docstring); mixed into `PipeCoupling`, whose attributes
    (``physics``, ``path_bodies``, ``_local``, ``_points``, ``_f_out``, ...) it uses."""

    def _init_spatial(self, boom, turret: int) -> None:
        """Buffers of the spatial boom's path (module docstring, "The spatial boom")."""
        n = len(self.path_bodies)
        local3 = self._local.copy()
        local3[:n - len(self.hose_bodies), 1] = boom.spatial.lateral_offset_m  # the links' pipe points beside the axis
        self._local3 = local3
        self._turret = turret
        self._h = boom.base_height_m
        P = n + 2
        self._world = np.zeros((P, 3))  # every path point in the world frame, m (the fixed two on the turret)
        self._fixed3 = np.array([[x, 0.0, z - self._h] for x, z in self._fixed_points])  # in the turret's frame
        self._rel = np.zeros((n, 3))
        self._tur_local = np.zeros((P, 3))
        k = len(self.force_body)
        n_seg = P - 1
        self._seg_a, self._seg_b = np.arange(n_seg), np.arange(1, n_seg + 1)
        self._bend_pt = np.arange(1, P - 1)
        self._P3 = np.zeros((k, 3))  # each force's world application point
        self._F3 = np.zeros((k, 3))  # and the force, N
        self._T3 = np.zeros((k, 3))  # its torque about its body's centre of mass, N m
        self._c3 = np.zeros((k, 3))
        self._body_tot = np.zeros((self.physics.model.nbody, 3))

    def plane_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World directions of the pipe model's x (along the boom's plane, horizontal) and z axes: the turret's x and
        z axes on a spatial boom (they turn with the slew), the world's on a planar one."""
        if not self.spatial:
            return np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
        R = self.physics.data.xmat[self._turret].reshape(3, 3)
        return R[:, 0].copy(), R[:, 2].copy()

    def force_points_world(self) -> np.ndarray:
        """(k, 3) world application points of the pipe forces on the last path (the planar forces' (x, 0, z); on a
        spatial boom the 3-D points, with the pipe's lateral offset)."""
        if not self.spatial:
            p = self.forces.points_m
            return np.column_stack([p[:, 0], np.zeros(len(p)), p[:, 1]])
        self._application_points()
        return self._P3.copy()

    def _update_path_spatial(self) -> None:
        """World points of the pipe (the links' pieces with the lateral offset), and their (x, z) in the turret's
        frame for the pipe model: the boom's plane, turning with the slew; lateral deflection leaves the model's
        geometry (a few mm of a 40 m path)."""
        d = self.physics.data
        np.take(d.xmat, self.path_bodies, axis=0, out=self._xmat)
        np.take(d.xpos, self.path_bodies, axis=0, out=self._xyz)
        R = self._xmat.reshape(-1, 3, 3)
        np.einsum("nij,nj->ni", R, self._local3, out=self._rel)
        w = self._world
        np.add(self._xyz, self._rel, out=w[2:])
        Rt = d.xmat[self._turret].reshape(3, 3)
        ot = d.xpos[self._turret]
        np.matmul(self._fixed3, Rt.T, out=w[:2])
        w[:2] += ot
        np.subtract(w, ot, out=self._tur_local)
        np.matmul(self._tur_local, Rt, out=self._tur_local)  # rows: Rt^T (w - o_t)
        self._points[:, 0] = self._tur_local[:, 0]
        self._points[:, 1] = self._tur_local[:, 2]
        self._points[:, 1] += self._h

    def _application_points(self) -> None:
        m = len(self._seg_a)
        w = self._world
        np.add(w[self._seg_a], w[self._seg_b], out=self._P3[:m])
        self._P3[:m] *= 0.5
        self._P3[m:] = w[self._bend_pt]

    def _write_xfrc_spatial(self) -> None:
        """The planar model's forces (in the turret's x-z plane) turned into the world and applied at the 3-D points:
        force plus torque about each body's centre of mass (the lateral offset's moment twists the links)."""
        d = self.physics.data
        ex, ez = self.plane_axes()
        f = self._f_out
        np.multiply(f[:, 0:1], ex, out=self._F3)
        self._F3 += f[:, 1:2] * ez
        self._application_points()
        np.take(d.xipos, self.force_body, axis=0, out=self._c3)
        np.subtract(self._P3, self._c3, out=self._c3)
        r, F, T = self._c3, self._F3, self._T3  # T = r x F, component by component (np.cross has no out=)
        np.multiply(r[:, 1], F[:, 2], out=T[:, 0])
        T[:, 0] -= r[:, 2] * F[:, 1]
        np.multiply(r[:, 2], F[:, 0], out=T[:, 1])
        T[:, 1] -= r[:, 0] * F[:, 2]
        np.multiply(r[:, 0], F[:, 1], out=T[:, 2])
        T[:, 2] -= r[:, 1] * F[:, 0]
        xf = self._xfrc
        xf[:] = 0.0
        np.dot(self._scatter, self._F3, out=self._body_tot)
        xf[:, :3] = self._body_tot
        np.dot(self._scatter, self._T3, out=self._body_tot)
        xf[:, 3:] = self._body_tot
