"""The coupling's compiled kernels (numba, `boompump.jit`): the pipe path from the boom's state, the rigid column's
pipe forces on it, and their force-plus-torque into MjData.xfrc_applied (`boompump.coupling.pipe_forces`, whose
numpy methods are the reference: the same buffers, formulas and order; tests/test_kernels.py compares the two).
"""

from __future__ import annotations

import math

import numpy as np

from boompump.pump._jit import JIT_ACTIVE, njit

# Layout of the kernels' float constants (`PipeCoupling._kc`): these six, then the n local x, then the n local z.
_AREA, _RHO, _G, _K1, _K2, _VEPS, _NC = 0, 1, 2, 3, 4, 5, 6


@njit
def path_kernel(xpos, xmat, bodies, kc, points):
    """Pipe points from the boom state, into ``points`` rows 2.. (rows 0, 1: the fixed outlet and riser top).

    Point i of piece body b: world = xpos[b] + R_b (lx_i, 0, lz_i), x = (R00 lx + R02 lz) + x0,
    z = (R20 lx + R22 lz) + z0 (R = xmat[b] row-major; the numpy method's operation order). Returns the head, m.
    """
    n = bodies.shape[0]
    for i in range(n):
        b = bodies[i]
        lx = kc[_NC + i]
        lz = kc[_NC + n + i]
        points[2 + i, 0] = (xmat[b, 0] * lx + xmat[b, 2] * lz) + xpos[b, 0]
        points[2 + i, 1] = (xmat[b, 6] * lx + xmat[b, 8] * lz) + xpos[b, 2]
    return head_kernel(points)


@njit
def head_kernel(points):
    """Static head: highest pipe point above the first (the pump outlet), m, >= 0 (0 if any z is NaN, as
    ``max(0.0, nan)`` gives in the numpy method)."""
    z0 = points[0, 1]
    zmax = z0
    for i in range(points.shape[0]):
        z = points[i, 1]
        if z != z:
            return 0.0
        if z > zmax:
            zmax = z
    h = float(zmax - z0)  # a Python float also when run uncompiled (numpy scalars slow the pump's loop)
    return h if h > 0.0 else 0.0


@njit
def forces_kernel(kc, points, forces, fpoints, pressures, p_in, v, a):
    """Pipe forces of `PipelineForces.update` with hydrostatic=False (pump/pipeline.py: its fast path's formulas,
    in its order) for the polyline ``points`` (N, 2) and the concrete state (inlet pressure p_in Pa, velocity v m/s,
    acceleration a m/s2): rows 0..N-2 of ``forces`` / ``fpoints`` the segments (eq. 10: A (k1 s(v) + k2 v) d at the
    midpoints, the profile P(s) = P_in - rho g (z_max - z_0) - (k1 s(v) + k2 v + rho a) s being linear without
    gravity), rows N-1.. the bends ((P + rho v^2) A (t_in - t_out) at the interior points); ``pressures`` (N,) the
    profile at the points. Returns False, having written nothing, if a segment is shorter than 1e-12 m (the
    caller then uses `PipelineForces.update`'s general path)."""
    npt = points.shape[0]
    m = npt - 1
    zmax = points[0, 1]
    for j in range(m):
        if not math.hypot(points[j + 1, 0] - points[j, 0], points[j + 1, 1] - points[j, 1]) > 1e-12:
            return False
        if points[j + 1, 1] > zmax:
            zmax = points[j + 1, 1]
    area = kc[_AREA]
    rho = kc[_RHO]
    p0 = p_in - rho * kc[_G] * (zmax - points[0, 1])
    veps = kc[_VEPS]
    friction = kc[_K1] * v / math.sqrt(v * v + veps * veps) + kc[_K2] * v  # concrete_side.friction_gradient_pa_m
    ngrad = -(friction + rho * a)
    af = area * friction
    rv2 = rho * v * v
    s = 0.0
    pressures[0] = s * ngrad + p0
    tx0 = 0.0
    tz0 = 0.0
    for j in range(m):
        x0 = points[j, 0]
        z0 = points[j, 1]
        x1 = points[j + 1, 0]
        z1 = points[j + 1, 1]
        dx = x1 - x0
        dz = z1 - z0
        length = math.hypot(dx, dz)
        inv = 1.0 / length  # numpy's complex division d / (l + 0j) is d * (1 / l)
        tx = dx * inv
        tz = dz * inv
        p_lo = pressures[j]
        s += length
        pressures[j + 1] = s * ngrad + p0
        forces[j, 0] = dx * af
        forces[j, 1] = dz * af
        fpoints[j, 0] = (x0 + x1) * 0.5
        fpoints[j, 1] = (z0 + z1) * 0.5
        if j > 0:  # the bend at point j (interior): row m + j - 1
            b = (p_lo + rv2) * area
            forces[m + j - 1, 0] = (tx0 - tx) * b
            forces[m + j - 1, 1] = (tz0 - tz) * b
            fpoints[m + j - 1, 0] = x0
            fpoints[m + j - 1, 1] = z0
        tx0 = tx
        tz0 = tz
    return True


@njit
def xfrc_kernel(xipos, force_body, forces, fpoints, xfrc):
    """Columns 0, 2, 4 (Fx, Fz, torque y) of every row of ``xfrc`` rewritten: the sum over the forces on each
    boom body (``force_body`` >= 0) of the force and its torque about the body's CoM, rz Fx - rx Fz."""
    for b in range(xfrc.shape[0]):
        xfrc[b, 0] = 0.0
        xfrc[b, 2] = 0.0
        xfrc[b, 4] = 0.0
    for j in range(force_body.shape[0]):
        b = force_body[j]
        if b >= 0:
            fx = forces[j, 0]
            fz = forces[j, 1]
            xfrc[b, 0] += fx
            xfrc[b, 2] += fz
            xfrc[b, 4] += (fpoints[j, 1] - xipos[b, 2]) * fx - (fpoints[j, 0] - xipos[b, 0]) * fz


@njit
def exchange_kernel(xpos, xmat, xipos, xfrc, bodies, force_body, kc, points, forces, fpoints, pressures, p_in, v,
                    a):
    """`path_kernel`, `forces_kernel` and `xfrc_kernel` in one call; returns the head (m), or -1.0 if the path has
    a zero-length segment (then nothing but the path was written)."""
    head = path_kernel(xpos, xmat, bodies, kc, points)
    if not forces_kernel(kc, points, forces, fpoints, pressures, p_in, v, a):
        return -1.0
    xfrc_kernel(xipos, force_body, forces, fpoints, xfrc)
    return head


def _warm_up() -> None:
    """Compile (or load from numba's cache) the kernels once per process, on scratch arrays of the coupling's
    types, so that the first `update_path` / `exchange` of a run does not pay it (~0.5 s with a warm cache)."""
    if not JIT_ACTIVE or exchange_kernel.signatures:
        return
    f2, f1, i1 = np.zeros((3, 2)), np.zeros(_NC + 2), np.zeros(1, dtype=np.int64)
    f3, f6, f9 = np.zeros((1, 3)), np.zeros((1, 6)), np.zeros((1, 9))
    path_kernel(f3, f9, i1, f1, f2)
    head_kernel(f2)
    forces_kernel(f1, f2, f2.copy(), f2.copy(), np.zeros(3), 0.0, 0.0, 0.0)
    xfrc_kernel(f3, i1, f2, f2, f6)
    exchange_kernel(f3, f9, f3, f6, i1, i1, f1, f2, f2.copy(), f2.copy(), np.zeros(3), 0.0, 0.0, 0.0)
