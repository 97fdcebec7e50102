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

Forces that follow the pipe. The pipe is clamped to the pieces, so its forces turn with them: the planar model's
force on a piece, given in the turret's plane, is turned with the piece's own bending plane, by the smallest
rotation that takes the turret's y axis e_y to the piece's y axis v (the axis of its in-plane hinges; the rotation
is about e_y x v, so it is the piece's lateral bending and torsion, without its in-plane pitch): Rodrigues' formula
f' = f + k x f + k x (k x f) / (1 + c), k = e_y x v, c = e_y . v (`pipe_kernels.follow`). In the boom's plane
(v = e_y) it is the identity, bit for bit, so a symmetric boom's forces are unchanged. Kept in the turret's plane
instead, the forces would be dead loads: a pumping boom's kN of wall friction and bend thrust, pulsating at the
stroke harmonics, then act on every laterally deflected or twisted piece with a lateral component the real pipe
does not have (-y F_x about the slew axis, 0.45 m x F_z about the link axis), a parametric forcing of the lateral
modes: it drove the lateral LQG's 1.2 Hz mode into a 1.5 m limit cycle while pumping (tests/test_spatial_control.py).

Per-link offsets (``lateral_offset_m = [y_1, ..., y_n]``): the pipe points of link i, its pin point at the next
joint included, lie at y_i, so the in-plane forces of link i's pipe act at y_i (torsion y_i F_n per link).

The crossover (tests/test_crossover.py). At a swivel joint i (1..n-1) where y_i (the inboard link) differs from
y_{i+1}, the pipe comes down link i's swivel leg at y_i to the pin, runs along the pin axis (the boom's lateral
direction e, the inboard piece's y axis) from y_i to y_{i+1} through two elbows, and goes up link i+1's leg at
y_{i+1}. The planar model sees the run as its pin point (it is normal to the plane). Momentum balance of the
concrete in the run and its elbows (control volume from the down leg's end to the up leg's start; force of the
concrete on the pipe, B = (p + rho v^2) A at each elbow, f the wall friction gradient, a = dv/dt,
L_y = |y_{i+1} - y_i|, s = sign(y_{i+1} - y_i) e the flow's direction in the run, p_2 = p_1 - (f + rho a) L_y):

    elbow 1 (at y_i):      B_1 (t_down - s)       run wall:  f A L_y s
    elbow 2 (at y_{i+1}):  B_2 (s - t_up)
    along e:  -B_1 + f A L_y + B_2 = A (p_2 - p_1 + f L_y) = -rho A L_y a        F_y = -rho A (y_{i+1} - y_i) dv/dt

The lateral parts +-B s lie on the pin axis, on one line with the run: in steady flow they cancel without a couple.
In the plane the two elbows are the planar model's pin bend B (t_down - t_up) (B at the pin's pressure: the
run's pressure drop (f + rho a) L_y, below 1 % of B, is left out), but its two parts act at different y: B t_down
at y_i, -B t_up at y_{i+1}. So on top of the per-link placement (`_write_crossovers`, kernel `crossover_kernel`):

- the up leg's segment force (link i+1's first piece) acts at y_{i+1}, not at the middle of its 3-D chord:
  moved by (y_{i+1} - y_i) e / 2;
- the pin bend's outgoing part -B t_up is moved by (y_{i+1} - y_i) e (on the inboard link's last piece, where
  the bend is: the pin carries moments about the link's axis), B = F_bend . d / d . d, d = t_down - t_up, exact
  for the rigid column and for the line's block means alike (the path is fixed over a coupling step);
- the lateral force F_y e, F_y = -rho A (y_{i+1} - y_i) dv/dt, on the inboard link's last piece at the pin (on its
  line of action, the pin axis, any point gives the same moment). rho is the pump file's concrete density; dv/dt
  the rigid column's acceleration (per force block), or for the compressible line (`LineCoupling`) the change of
  the line's velocity at the pin point over the coupling step over its length (the step's mean, its impulse).

Under a uniform static pressure the crossover thus adds no net force and no moment (each leg's thrust pair acts
on the leg's line); pumping, F_y pushes the pins sideways even when the offsets are symmetric (sum y_i = 0).
Joint 0 (the riser, on the turret's centre line, up to link 1's y_1) stays as before: its riser top is on the
turret, whose forces go to the ground. Not modelled: the runs' length (sum L_y; models/boom40-crossover.toml:
4 x 0.70 = 2.8 m against its 47.4 m path, 6 %) in the pump's friction and column inertia and in the line's cells
(both follow the planar path, whose pressure profile then ends at the outlet's pressure), and the runs' mass in
the boom's (the concrete and steel, 35 kg per 0.7 m crossover full, against the links' tonnes). The linear
engine (`linear_response.pattern_generalised_forces`, `section_response`) takes each force pattern's xfrc_applied
from `write_xfrc` itself, with rho a = u_2 - u_0 for the rigid column.
"""

from __future__ import annotations

import numpy as np

from boompump.coupling.pipe_kernels import crossover_kernel


class SpatialPipe:
    """The spatial boom's path and xfrc_applied (module docstring); mixed into `PipeCoupling`, whose attributes
    (``physics``, ``path_bodies``, ``_local``, ``_points``, ``_f_out``, ...) it uses."""

    def _init_spatial(self, boom, turret: int) -> None:
        """Buffers of the spatial boom's path (module docstring, "The spatial boom")."""
        n = len(self.path_bodies)
        local3 = self._local.copy()
        for k, (link, _) in enumerate(self._where):  # the links' pipe points beside the axis (a pin: its inboard link's)
            local3[k, 1] = boom.spatial.link_lateral_offset_m(link)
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
        # the crossovers: pin point q (path index) of every joint whose two links' offsets differ, dy = y_out - y_in
        cross = [(q, local3[q - 1, 1] - local3[q - 2, 1]) for q in self._pins if local3[q - 1, 1] != local3[q - 2, 1]]
        self._n_cross = len(cross)
        self._cross_q = np.array([q for q, _ in cross], dtype=np.int64)
        self._cross_dy = np.array([dy for _, dy in cross], dtype=float)
        self._cross_body = np.ascontiguousarray(self.path_bodies[self._cross_q - 2], dtype=np.int64)  # the pin's
        self._cross_up = np.ascontiguousarray(self.force_body[self._cross_q], dtype=np.int64)  # the up leg's
        self._cross_acc = np.zeros(self._n_cross)
        pp = self.pump_params
        self._rho_area = pp.concrete_density_kg_m3 * pp.pipe_area_m2  # kg/m

    @property
    def crossover_forces_n(self) -> np.ndarray:
        """(c,) the lateral force at each crossover as last written, N, along the inboard piece's y axis
        (-rho A dy dv/dt; module docstring, "The crossover")."""
        return -self._rho_area * self._cross_dy * self._cross_acc

    def _write_crossovers(self) -> None:
        """The crossovers' corrections on top of the spatial xfrc_applied (module docstring, "The crossover"):
        `crossover_kernel`, or the numpy formulas with jit off."""
        d = self.physics.data
        if self.jit:
            crossover_kernel(self._xipos, self._xmat_d, self._turret, self._points, self._world, self._f_out,
                             self._cross_q, self._cross_dy, self._cross_body, self._cross_up, len(self._seg_a),
                             self._rho_area, self._cross_acc, self._xfrc)
            return
        ex, ez = self.plane_axes()
        n_seg = len(self._seg_a)
        for c in range(self._n_cross):
            q, dy, b, bu = self._cross_q[c], self._cross_dy[c], self._cross_body[c], self._cross_up[c]
            e = d.xmat[b].reshape(3, 3)[:, 1]
            f_up = self._follow((self._f_out[q, 0] * ex + self._f_out[q, 1] * ez)[None], [bu])[0]
            self._xfrc[bu, 3:] += np.cross(0.5 * dy * e, f_up)
            t_in = self._points[q] - self._points[q - 1]
            t_out = self._points[q + 1] - self._points[q]
            t_in, t_out = t_in / np.hypot(*t_in), t_out / np.hypot(*t_out)
            dd = t_in - t_out
            bend = self._f_out[n_seg + q - 1]
            B = float(bend @ dd) / float(dd @ dd) if dd @ dd > 1e-24 else 0.0
            self._xfrc[b, 3:] += np.cross(dy * e, self._follow((-B * (t_out[0] * ex + t_out[1] * ez))[None], [b])[0])
            f_lat = -self._rho_area * dy * self._cross_acc[c] * e
            self._xfrc[b, :3] += f_lat
            self._xfrc[b, 3:] += np.cross(self._world[q] - d.xipos[b], f_lat)

    def _follow(self, F: np.ndarray, bodies) -> np.ndarray:
        """Forces F (rows, world) given in the turret's boom plane, each turned with its body's own plane (module
        docstring, "Forces that follow the pipe"; the numpy form of `pipe_kernels.follow`, the same formula)."""
        xmat = self.physics.data.xmat
        ey = xmat[self._turret].reshape(3, 3)[:, 1]
        v = xmat[np.asarray(bodies)][:, [1, 4, 7]]
        k = np.cross(ey, v)
        w = 1.0 / (1.0 + v @ ey)
        a = np.cross(k, F)
        return F + a + w[:, None] * np.cross(k, a)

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
        out = self._P3.copy()
        for q, dy, b in zip(self._cross_q, self._cross_dy, self._cross_body):  # the up legs at the outboard offset
            out[q] += 0.5 * dy * self.physics.data.xmat[b].reshape(3, 3)[:, 1]
        return out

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
        self._F3[:] = self._follow(self._F3, self.force_body)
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
