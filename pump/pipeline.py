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
    """Preallocated pipeline-force evaluator for a fixed number of points per link.

    Build once with ``counts`` (points per link) and the parameters; call ``update(...)`` each step. Results are
    in ``forces_n`` (k, 2), ``points_m`` (k, 2) and ``link_index`` (k,): first the N-1 segments (applied at their
    midpoints), then the N-2 bends (applied at the interior points), N the total number of points.
    """

    def __init__(self, counts: list[int], params):
        counts = [int(c) for c in counts]
        if any(c < 1 for c in counts) or sum(counts) < 2:
            raise InputError("pipe path needs at least two points in total and at least one per link")
        self.params = params
        n = sum(counts)
        self.n_points = n
        owner = np.repeat(np.arange(len(counts)), counts)
        self._pts = np.zeros((n, 2))
        self._d = np.zeros((n - 1, 2))
        self._len = np.zeros(n - 1)
        self._t = np.zeros((n - 1, 2))
        self._s = np.zeros(n)
        self._zhi = np.zeros(n)
        self._p = np.zeros(n)
        k = (n - 1) + max(n - 2, 0)
        self.forces_n = np.zeros((k, 2))
        self.points_m = np.zeros((k, 2))
        self.link_index = np.concatenate([owner[1:], owner[1:-1]]).astype(np.int64)
        self.pressures_pa = self._p  # pressure at each path point, Pa (read-only view)
        self._area = params.pipe_area_m2
        self._rho = params.concrete_density_kg_m3
        self._g = params.gravity_m_s2
        self._counts = counts

    def update(self, path_points_m: list[np.ndarray], inlet_pressure_pa: float, velocity_m_s: float,
               acceleration_m_s2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = self.params
        i = 0
        for pts, c in zip(path_points_m, self._counts):
            self._pts[i:i + c] = pts
            i += c
        pts = self._pts
        n = self.n_points
        np.subtract(pts[1:], pts[:-1], out=self._d)
        np.hypot(self._d[:, 0], self._d[:, 1], out=self._len)
        # Unit tangents; a zero-length segment takes the previous tangent (or the next one at the start).
        t = self._t
        for j in range(n - 1):
            lj = self._len[j]
            if lj > 1e-12:
                t[j, 0] = self._d[j, 0] / lj
                t[j, 1] = self._d[j, 1] / lj
            elif j > 0:
                t[j] = t[j - 1]
            else:
                t[j] = 0.0
        for j in range(n - 2, -1, -1):  # fill leading zero-length segments from the next tangent
            if t[j, 0] == 0.0 and t[j, 1] == 0.0 and j + 1 < n - 1:
                t[j] = t[j + 1]
        s = self._s
        s[0] = 0.0
        np.cumsum(self._len, out=s[1:])
        np.maximum.accumulate(pts[:, 1], out=self._zhi)
        rho, g, area = self._rho, self._g, self._area
        grad = concrete_side.friction_gradient_pa_m(velocity_m_s, p.friction_k1_pa_m, p.friction_k2_pa_s_m2,
                                                    p.yield_regularisation_m_s) + rho * acceleration_m_s2
        P = self._p
        np.multiply(s, -grad, out=P)
        P -= rho * g * (self._zhi - pts[0, 1])
        P += inlet_pressure_pa
        m = n - 1
        F = self.forces_n
        # Segments: [(P_in - P_out) A - rho A l (a + g t_z)] t, at the midpoints.
        mag = (P[:-1] - P[1:]) * area - rho * area * self._len * (acceleration_m_s2 + g * t[:, 1])
        np.multiply(t, mag[:, None], out=F[:m])
        np.add(pts[:-1], pts[1:], out=self.points_m[:m])
        self.points_m[:m] *= 0.5
        # Bends: (P + rho v^2) A (t_in - t_out), at the interior points.
        if n > 2:
            np.subtract(t[:-1], t[1:], out=F[m:])
            F[m:] *= ((P[1:-1] + rho * velocity_m_s * velocity_m_s) * area)[:, None]
            self.points_m[m:] = pts[1:-1]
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
