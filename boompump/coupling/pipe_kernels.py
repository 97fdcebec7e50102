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


@njit
def spatial_path_kernel(xpos, xmat, bodies, local3, turret, fixed3, h, world, points):
    """The spatial boom's path (`PipeCoupling._update_path_spatial`): every point's world position into ``world``
    (P, 3) (rows 0, 1: the fixed outlet and riser top, ``fixed3`` in the turret's frame; rows 2..: xpos[b] +
    R_b local3[i]) and its turret-frame (x, z + h) into ``points`` (P, 2). Returns the head, m."""
    t = turret
    for k in range(2):
        for r in range(3):
            world[k, r] = xpos[t, r] + (xmat[t, 3 * r] * fixed3[k, 0] + xmat[t, 3 * r + 1] * fixed3[k, 1]
                                        + xmat[t, 3 * r + 2] * fixed3[k, 2])
    for i in range(bodies.shape[0]):
        b = bodies[i]
        for r in range(3):
            world[2 + i, r] = xpos[b, r] + (xmat[b, 3 * r] * local3[i, 0] + xmat[b, 3 * r + 1] * local3[i, 1]
                                            + xmat[b, 3 * r + 2] * local3[i, 2])
    for k in range(world.shape[0]):  # R_t^T (w - o_t): the turret's x and z components
        d0 = world[k, 0] - xpos[t, 0]
        d1 = world[k, 1] - xpos[t, 1]
        d2 = world[k, 2] - xpos[t, 2]
        points[k, 0] = xmat[t, 0] * d0 + xmat[t, 3] * d1 + xmat[t, 6] * d2
        points[k, 1] = xmat[t, 2] * d0 + xmat[t, 5] * d1 + xmat[t, 8] * d2 + h
    return head_kernel(points)


@njit
def add_wrench(xfrc, b, f0, f1, f2, r0, r1, r2):
    """Add the force (f0, f1, f2) applied at r (from body ``b``'s centre of mass) to ``xfrc[b]``: force and r x F."""
    xfrc[b, 0] += f0
    xfrc[b, 1] += f1
    xfrc[b, 2] += f2
    xfrc[b, 3] += r1 * f2 - r2 * f1
    xfrc[b, 4] += r2 * f0 - r0 * f2
    xfrc[b, 5] += r0 * f1 - r1 * f0


@njit
def follow(xmat, b, ey0, ey1, ey2, f0, f1, f2):
    """The force (f0, f1, f2), given in the turret's boom plane, turned with body ``b``'s own plane: by the smallest
    rotation that takes the turret's y axis (ey, the plane's normal) to the body's y axis v (its in-plane hinges'
    axis), Rodrigues' formula with k = ey x v, c = ey . v: f' = f + k x f + k x (k x f) / (1 + c)
    (`boompump.coupling.pipe_spatial`, "Forces that follow the pipe"). f' = f exactly when v = ey."""
    v0, v1, v2 = xmat[b, 1], xmat[b, 4], xmat[b, 7]
    k0, k1, k2 = ey1 * v2 - ey2 * v1, ey2 * v0 - ey0 * v2, ey0 * v1 - ey1 * v0
    if k0 == 0.0 and k1 == 0.0 and k2 == 0.0:
        return f0, f1, f2
    w = 1.0 / (1.0 + ey0 * v0 + ey1 * v1 + ey2 * v2)
    a0, a1, a2 = k1 * f2 - k2 * f1, k2 * f0 - k0 * f2, k0 * f1 - k1 * f0  # k x f
    b0, b1, b2 = k1 * a2 - k2 * a1, k2 * a0 - k0 * a2, k0 * a1 - k1 * a0  # k x (k x f)
    return f0 + a0 + w * b0, f1 + a1 + w * b1, f2 + a2 + w * b2


@njit
def spatial_xfrc_kernel(xipos, xmat, turret, force_body, forces, world, n_seg, xfrc):
    """The spatial boom's xfrc_applied (`PipeCoupling._write_xfrc_spatial`): each planar force (turret x, z) turned
    into the world and on with its body's plane (`follow`), applied at its 3-D point (segment j: the middle of world
    points j, j + 1; the bend of row n_seg + i: world point i + 1), force plus (p - c) x F about its body's centre of
    mass c, summed per body (``force_body`` < 0: dropped). Every row of ``xfrc`` is rewritten."""
    t = turret
    ex0, ex1, ex2 = xmat[t, 0], xmat[t, 3], xmat[t, 6]
    ey0, ey1, ey2 = xmat[t, 1], xmat[t, 4], xmat[t, 7]
    ez0, ez1, ez2 = xmat[t, 2], xmat[t, 5], xmat[t, 8]
    for b in range(xfrc.shape[0]):
        for r in range(6):
            xfrc[b, r] = 0.0
    for j in range(force_body.shape[0]):
        b = force_body[j]
        if b < 0:
            continue
        fa, fb = forces[j, 0], forces[j, 1]
        f0, f1, f2 = follow(xmat, b, ey0, ey1, ey2, fa * ex0 + fb * ez0, fa * ex1 + fb * ez1, fa * ex2 + fb * ez2)
        if j < n_seg:
            p0 = 0.5 * (world[j, 0] + world[j + 1, 0])
            p1 = 0.5 * (world[j, 1] + world[j + 1, 1])
            p2 = 0.5 * (world[j, 2] + world[j + 1, 2])
        else:
            q = j - n_seg + 1
            p0, p1, p2 = world[q, 0], world[q, 1], world[q, 2]
        add_wrench(xfrc, b, f0, f1, f2, p0 - xipos[b, 0], p1 - xipos[b, 1], p2 - xipos[b, 2])


@njit
def crossover_kernel(xipos, xmat, turret, points, world, forces, cross_q, cross_dy, cross_body, cross_up, n_seg,
                     rho_area, acc, xfrc):
    """The crossovers' corrections added to a spatial ``xfrc`` (`SpatialPipe._write_crossovers`, the same formulas;
    `boompump.coupling.pipe_spatial`, "The crossover"): per crossover c at pin point q (dy its offset step, e the
    pin body's y axis), the up leg's segment force moved by dy e / 2 (torque on the up leg's body), the pin bend's
    outgoing part -B t_out (B = F . d / d . d, d = t_in - t_out) moved by dy e, and the lateral force
    -rho_area dy acc[c] e at world point q, all on the pin's body."""
    t = turret
    ex0, ex1, ex2 = xmat[t, 0], xmat[t, 3], xmat[t, 6]
    ey0, ey1, ey2 = xmat[t, 1], xmat[t, 4], xmat[t, 7]
    ez0, ez1, ez2 = xmat[t, 2], xmat[t, 5], xmat[t, 8]
    for c in range(cross_q.shape[0]):
        q = cross_q[c]
        dy = cross_dy[c]
        b = cross_body[c]
        bu = cross_up[c]
        e0, e1, e2 = xmat[b, 1], xmat[b, 4], xmat[b, 7]
        fa, fb = forces[q, 0], forces[q, 1]
        f0, f1, f2 = follow(xmat, bu, ey0, ey1, ey2, fa * ex0 + fb * ez0, fa * ex1 + fb * ez1, fa * ex2 + fb * ez2)
        s0, s1, s2 = 0.5 * dy * e0, 0.5 * dy * e1, 0.5 * dy * e2
        xfrc[bu, 3] += s1 * f2 - s2 * f1
        xfrc[bu, 4] += s2 * f0 - s0 * f2
        xfrc[bu, 5] += s0 * f1 - s1 * f0
        ax, az = points[q, 0] - points[q - 1, 0], points[q, 1] - points[q - 1, 1]
        la = math.hypot(ax, az)
        bx, bz = points[q + 1, 0] - points[q, 0], points[q + 1, 1] - points[q, 1]
        lb = math.hypot(bx, bz)
        ax, az, bx, bz = ax / la, az / la, bx / lb, bz / lb
        dx, dz = ax - bx, az - bz
        dd = dx * dx + dz * dz
        r = n_seg + q - 1
        B = (forces[r, 0] * dx + forces[r, 1] * dz) / dd if dd > 1e-24 else 0.0
        f0, f1, f2 = follow(xmat, b, ey0, ey1, ey2, -B * (bx * ex0 + bz * ez0), -B * (bx * ex1 + bz * ez1),
                            -B * (bx * ex2 + bz * ez2))
        s0, s1, s2 = dy * e0, dy * e1, dy * e2
        xfrc[b, 3] += s1 * f2 - s2 * f1
        xfrc[b, 4] += s2 * f0 - s0 * f2
        xfrc[b, 5] += s0 * f1 - s1 * f0
        g = -rho_area * dy * acc[c]
        f0, f1, f2 = g * e0, g * e1, g * e2
        add_wrench(xfrc, b, f0, f1, f2, world[q, 0] - xipos[b, 0], world[q, 1] - xipos[b, 1], world[q, 2] - xipos[b, 2])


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
    w3 = np.zeros((3, 3))
    spatial_path_kernel(f3, f9, np.zeros(1, dtype=np.int64), f3, 0, np.zeros((2, 3)), 0.0, w3, f2)
    spatial_xfrc_kernel(f3, f9, 0, i1, f2, w3, 2, f6)
    crossover_kernel(f3, f9, 0, f2, w3, f2, np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64),
                     np.zeros(0, dtype=np.int64), 2, 0.0, np.zeros(0), f6)
