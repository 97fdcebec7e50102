"""Forces of the concrete on the pipeline, hence on the boom (paper section V, eqs. 10-11).

Geometry: the pipe path is a list, one entry per boom link, of points (n_i, 2) in the boom's vertical plane
(x horizontal, z up, m, world frame), in flow order from the pump outward. All points are joined into one
polyline; segment j runs from point j to point j+1 and belongs to the link of point j+1 (so the piece that
crosses a joint belongs to the downstream link); the bend at an interior point belongs to that point's link.
A repeated point (a joint listed at the end of one link and the start of the next) gives a zero-length segment
with zero force; the bend there is carried by the second of the two points (the downstream link).

Pressure profile (gauge): with s the arc length from the inlet and z_hi(s) the highest elevation reached so far,
    P(s) = P_in - (k1 s(v) + k2 v + rho a) s - rho g (z_hi(s) - z_0).
Downhill legs past the highest point do not regain hydrostatic pressure: the concrete falls there in a partly
filled pipe. This is the assumption behind the paper's input h (the highest point), and with
P_in = rho g h + L (k1 + k2 v) + rho L a the profile reaches 0 at the outlet.

Forces ON THE PIPE (sign convention: the force the concrete exerts on the pipe wall, N, world frame):
- Segment (eq. 10 momentum balance of the concrete in the segment, mass M = rho A l, unit tangent t in the flow
  direction):  F_seg = [(P_in - P_out) A - M a - M g t_z] t.
  This is the wall shear (friction) force, in the flow direction. It equals eq. (11)'s (P_in - P_out) A for steady
  horizontal flow; note that eq. (10) gives the inertia term with a minus sign (the paper's eq. 11 prints a plus),
  and we add the weight component along the axis so that a static vertical column puts no shear on the wall
  (its weight is carried by the pressure on the bend below it).
- Bend at a point with pressure P: pressure thrust plus momentum flux, F_bend = (P + rho v^2) A (t_in - t_out).
  The momentum flux rho v^2 is 0.02 bar at 3 m/s, below 0.1 % of the working pressure; it is kept because it
  costs nothing.
The weight of the concrete in the pipe is not a force returned here (it belongs to the boom's mass model), except
as it appears through the pressure on the bends.
"""

from __future__ import annotations

import numpy as np

from boompump.errors import InputError
from boompump.pump import concrete_side


def head_from_path(path_points_m: list[np.ndarray]) -> float:
    """Static head h, m: the highest pipe point above the pump outlet (the first point), >= 0."""
    pts = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in path_points_m])
    return float(max(0.0, pts[:, 1].max() - pts[0, 1]))


class PipelineForces:
    """Preallocated, allocation-free pipeline-force evaluator for a fixed number of points per link.

    Build once with ``counts`` (points per link) and the parameters; call ``update(...)`` each step. Results are
    in ``forces_n`` (k, 2), ``points_m`` (k, 2) and ``link_index`` (k,): first the N-1 segments (applied at their
    midpoints), then the N-2 bends (applied at the interior points), N the total number of points.
    ``update`` allocates no arrays: every intermediate lives in a buffer (and every slice in a view) made here,
    and all numpy operations write with ``out=``.
    """

    def __init__(self, counts: list[int], params, hydrostatic: bool = True):
        """``hydrostatic=False`` returns only the forces beyond the static weight of the concrete column: the
        head rho g h is removed from the inlet pressure and gravity from the profile and the segment terms.
        A simulator that already carries the concrete as mass on the boom (its weight acting through the
        boom's own gravity) must use this, or the column's weight is counted twice."""
        counts = [int(c) for c in counts]
        self.hydrostatic = bool(hydrostatic)
        if any(c < 1 for c in counts) or sum(counts) < 2:
            raise InputError("pipe path needs at least two points in total and at least one per link")
        self.params = params
        n = sum(counts)
        self.n_points = n
        m = n - 1
        owner = np.repeat(np.arange(len(counts)), counts)
        self._pts = np.zeros((n, 2))
        self._d = np.zeros((m, 2))
        self._len = np.zeros(m)
        self._t = np.zeros((m, 2))
        self._s = np.zeros(n)
        self._zhi = np.zeros(n)
        self._p = np.zeros(n)
        self._tmp_n = np.zeros(n)
        self._tmp_m = np.zeros(m)
        self._mag = np.zeros(m)
        self._lt = np.zeros(m)
        self._mask = np.zeros(m, dtype=bool)
        self._idx = np.zeros(m, dtype=np.intp)
        self._arange = np.arange(m, dtype=np.intp)
        self._tmp_b = np.zeros(max(n - 2, 0))
        k = m + max(n - 2, 0)
        self.forces_n = np.zeros((k, 2))
        self.points_m = np.zeros((k, 2))
        self.link_index = np.concatenate([owner[1:], owner[1:-1]]).astype(np.int64)
        self.pressures_pa = self._p  # pressure at each path point, Pa (read-only view)
        self._area = params.pipe_area_m2
        self._rho = params.concrete_density_kg_m3
        self._g = params.gravity_m_s2
        self._k1 = params.friction_k1_pa_m
        self._k2 = params.friction_k2_pa_s_m2
        self._veps = params.yield_regularisation_m_s
        self._counts = counts
        # Views, made once.
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self._link_views = [self._pts[i:i + c] for i, c in zip(starts, counts)]
        pts = self._pts
        self._pts_lo, self._pts_hi, self._pts_mid = pts[:-1], pts[1:], pts[1:-1]
        self._z = pts[:, 1]
        self._dx, self._dy = self._d[:, 0], self._d[:, 1]
        self._tx, self._tz = self._t[:, 0], self._t[:, 1]
        self._t_lo, self._t_hi = self._t[:-1], self._t[1:]
        self._s_tail = self._s[1:]
        self._p_lo, self._p_hi, self._p_mid = self._p[:-1], self._p[1:], self._p[1:-1]
        self._f_seg, self._f_bend = self.forces_n[:m], self.forces_n[m:]
        self._pm_seg, self._pm_bend = self.points_m[:m], self.points_m[m:]
        self._f_seg_x, self._f_seg_z = self._f_seg[:, 0], self._f_seg[:, 1]
        self._f_bend_x, self._f_bend_z = self._f_bend[:, 0], self._f_bend[:, 1]
        # Fast path (no zero-length segment): the points as complex numbers x + i z (views of the same buffers),
        # so that one ufunc call handles both components; real operands of a complex product live in the real
        # part of a complex buffer whose imaginary part stays 0 (no mixed-type, buffered, allocating operation).
        c128 = np.complex128
        self._zc = pts.view(c128).reshape(n)
        self._zc_lo, self._zc_hi, self._zc_mid = self._zc[:-1], self._zc[1:], self._zc[1:-1]
        self._dc = self._d.view(c128).reshape(m)
        self._tc = self._t.view(c128).reshape(m)
        self._tc_lo, self._tc_hi = self._tc[:-1], self._tc[1:]
        self._lenc = np.zeros(m, dtype=c128)
        self._lenc_re = self._lenc.real
        self._bc = np.zeros(max(n - 2, 0), dtype=c128)
        self._bc_re = self._bc.real
        self._fseg_c = self._f_seg.view(c128).reshape(m)
        self._fbend_c = self._f_bend.view(c128).reshape(max(n - 2, 0))
        self._pmseg_c = self._pm_seg.view(c128).reshape(m)
        self._s_mid = self._s[1:-1]
        # Input gathering: when the caller passes the same list of the same arrays as before and they are
        # consecutive rows of one buffer (as the co-simulation's (1, 2) views are), one copy replaces one per link.
        self._src_list = None
        self._src_items = ()
        self._src_view = None

    def _gather(self, path_points_m) -> None:
        items = self._src_items
        if (path_points_m is self._src_list and len(path_points_m) == len(items)
                and all(a is b for a, b in zip(path_points_m, items))):
            if self._src_view is not None:
                np.copyto(self._pts, self._src_view)
                return
        else:
            self._src_list = path_points_m
            self._src_items = tuple(path_points_m)
            self._src_view = self._contiguous_view(self._src_items)
            if self._src_view is not None:
                np.copyto(self._pts, self._src_view)
                return
        for view, pts in zip(self._link_views, path_points_m):
            np.copyto(view, pts)

    def _contiguous_view(self, items):
        """One (n, 2) view over the caller's arrays if they are consecutive C-ordered rows of one buffer, else None."""
        if len(items) != len(self._counts):
            return None
        ptr = None
        for a, c in zip(items, self._counts):
            if (not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.shape != (c, 2)
                    or (a.strides[1] != 8) or (c > 1 and a.strides[0] != 16)):
                return None
            p = a.__array_interface__["data"][0]
            if ptr is not None and p != ptr:
                return None
            ptr = p + 16 * c
        base = items[0].base
        if base is None or any(a.base is not base for a in items):
            return None
        return np.lib.stride_tricks.as_strided(items[0], shape=(self.n_points, 2), strides=(16, 8), writeable=False)

    def update(self, path_points_m: list[np.ndarray], inlet_pressure_pa: float, velocity_m_s: float,
               acceleration_m_s2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forces for the current path and concrete state (see the module doc); returns the preallocated arrays."""
        self._gather(path_points_m)
        n = self.n_points
        if not self.hydrostatic:
            # Fast path (the co-simulation's case): 17 numpy calls. With no gravity the profile is linear,
            # P(s) = P_in' - grad s, so the segment force [(P_lo - P_hi) A - rho A l a] t = A (k1 s(v) + k2 v) d,
            # d the segment vector; the results equal the general path's to rounding.
            dc, lenr = self._dc, self._lenc_re
            np.subtract(self._zc_hi, self._zc_lo, out=dc)
            np.abs(dc, out=lenr)
            if lenr.min() > 1e-12:
                np.divide(dc, self._lenc, out=self._tc)
                s = self._s
                np.cumsum(lenr, out=self._s_tail)
                rho, area = self._rho, self._area
                p_in = inlet_pressure_pa - rho * self._g * (self._z.max() - self._pts[0, 1])
                friction = concrete_side.friction_gradient_pa_m(velocity_m_s, self._k1, self._k2, self._veps)
                grad = friction + rho * acceleration_m_s2
                P = self._p
                np.multiply(s, -grad, out=P)
                P += p_in
                np.multiply(dc, area * friction, out=self._fseg_c)
                np.add(self._zc_lo, self._zc_hi, out=self._pmseg_c)
                self._pmseg_c *= 0.5
                if n > 2:
                    np.subtract(self._tc_lo, self._tc_hi, out=self._fbend_c)
                    bre = self._bc_re
                    np.add(self._p_mid, rho * velocity_m_s * velocity_m_s, out=bre)
                    bre *= area
                    self._fbend_c *= self._bc
                    np.copyto(self._pm_bend, self._pts_mid)
                return self.forces_n, self.points_m, self.link_index
        np.subtract(self._pts_hi, self._pts_lo, out=self._d)
        np.hypot(self._dx, self._dy, out=self._len)
        # Unit tangents; a zero-length segment takes the previous tangent (or the next one at the start):
        # forward-fill the index of the last segment with length, then lift leading ones to the first.
        t = self._t
        mask, idx = self._mask, self._idx
        np.greater(self._len, 1e-12, out=mask)
        if mask.any():
            idx.fill(0)
            np.copyto(idx, self._arange, where=mask)  # (a bool x int multiply would buffer the cast)
            np.maximum.accumulate(idx, out=idx)
            np.maximum(idx, mask.argmax(), out=idx)
            np.take(self._d, idx, axis=0, out=t, mode="clip")  # 'clip': unbuffered
            np.take(self._len, idx, out=self._lt, mode="clip")
            np.divide(self._tx, self._lt, out=self._tx)  # column by column: a broadcast (m, 1) operand would
            np.divide(self._tz, self._lt, out=self._tz)  # make numpy buffer (allocate) the (m, 2) operation
        else:
            t.fill(0.0)
        s = self._s
        s[0] = 0.0
        np.cumsum(self._len, out=self._s_tail)
        np.maximum.accumulate(self._z, out=self._zhi)
        rho, g, area = self._rho, self._g, self._area
        if not self.hydrostatic:
            # P_dyn(s) = P(s) - rho g (h - (z_hi(s) - z_0)): the static column's weight is the boom's
            inlet_pressure_pa = inlet_pressure_pa - rho * g * (self._zhi[-1] - self._pts[0, 1])
            g = 0.0
        grad = concrete_side.friction_gradient_pa_m(velocity_m_s, self._k1, self._k2, self._veps) \
            + rho * acceleration_m_s2
        # P(s) = P_in - grad s - rho g (z_hi(s) - z_0)
        P = self._p
        np.multiply(s, -grad, out=P)
        np.subtract(self._zhi, self._pts[0, 1], out=self._tmp_n)
        self._tmp_n *= rho * g
        P -= self._tmp_n
        P += inlet_pressure_pa
        # Segments: [(P_in - P_out) A - rho A l (a + g t_z)] t, at the midpoints.
        mag, tmp = self._mag, self._tmp_m
        np.subtract(self._p_lo, self._p_hi, out=mag)
        mag *= area
        np.multiply(self._tz, g, out=tmp)
        tmp += acceleration_m_s2
        tmp *= self._len
        tmp *= rho * area
        mag -= tmp
        np.multiply(self._tx, mag, out=self._f_seg_x)
        np.multiply(self._tz, mag, out=self._f_seg_z)
        np.add(self._pts_lo, self._pts_hi, out=self._pm_seg)
        self._pm_seg *= 0.5
        # Bends: (P + rho v^2) A (t_in - t_out), at the interior points.
        if n > 2:
            np.subtract(self._t_lo, self._t_hi, out=self._f_bend)
            np.add(self._p_mid, rho * velocity_m_s * velocity_m_s, out=self._tmp_b)
            self._tmp_b *= area
            self._f_bend_x *= self._tmp_b
            self._f_bend_z *= self._tmp_b
            np.copyto(self._pm_bend, self._pts_mid)
        return self.forces_n, self.points_m, self.link_index


def pipeline_forces(path_points_m: list[np.ndarray], inlet_pressure_pa: float, velocity_m_s: float,
                    acceleration_m_s2: float, params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forces of the concrete on the pipe: (forces_n (k,2), points_m (k,2), link_index (k,)); see module doc.

    Allocates a `PipelineForces`; inside a simulation loop build one once and call its ``update``.
    """
    arrays = [np.asarray(pts, dtype=float).reshape(-1, 2) for pts in path_points_m]
    evaluator = PipelineForces([len(a) for a in arrays], params)
    forces, points, links = evaluator.update(arrays, inlet_pressure_pa, velocity_m_s, acceleration_m_s2)
    return forces.copy(), points.copy(), links.copy()
