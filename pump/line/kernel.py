"""The compressible line's two kernels: geometry (on a new pipe path) and one time step with its outputs.

Plain loops over Python floats and numpy arrays, compiled by numba when it is installed (`boompump.pump._jit`),
run as they are otherwise (the same function: correct, ~200x slower, 1.3x real time at 40 cells). They allocate
nothing; every result is written into the caller's buffers, whose layouts are below (`CompressibleLine` builds
them).

Grid (staggered finite volumes, n cells of length ds along the arc length s in [0, L]): cell i (centre
(i + 1/2) ds) holds its mass M[i] and pressure P[i]; face j (at j ds, j = 0..n) its velocity V[j]; face 0 is the
inlet, face n the outlet. Per sub-step h (symplectic Euler: faces first, then the cells with the new velocities):
    faces:  rho_f (V' - V) / h = -((p + q)_right - (p + q)_left) / dx - rho_f g GZ[j] - f(V')  (f linearised
            at V; q the limited shock viscosity of the cells, `shock_viscosity`, 0 at the boundary values)
            dx = ds inside, ds / 2 at the inlet (pressure inlet) and the outlet face, whose outer pressure is
            the boundary value; with a static yield ks a face at rest stays there while |rhs| <= ks
            (`face_velocity`); rho_f = (linear density of the adjacent cells) / A(p_f); inlet face with a flow
            inlet: V[0] = the given velocity.
    cells:  M[i] += h (F[i] - F[i+1]), F the mass flux: upwind linear density x V inside and at the inlet
            (cell 0), the outlet state's (at the outlet pressure) at the outlet;
            P[i] = material.pressure_for_content(M[i] / rho0, A ds, ...), floored at the vapour pressure.
f(v) is the wall friction gradient k1 s(v) + k2 v of `concrete_side.friction_gradient_pa_m` (the same function,
compiled here), its slope `concrete_side.friction_gradient_slope`.
"""

from __future__ import annotations

import math

from boompump.pump import concrete_side
from boompump.pump._jit import njit
from boompump.pump.line.material import content_for_pressure, pressure_for_content, volume_ratio, wave_speed

friction = njit(concrete_side.friction_gradient_pa_m, ieee_division=True)
friction_slope = njit(concrete_side.friction_gradient_slope, ieee_division=True)

# kc: float constants
(DS, AREA, RHO0, ALPHA, KM, WALL, PATM, PFLOOR, GRAV, K1, K2, VEPS, COURANT, POUT, MU_OUT, LEN0, HYDRO, CL,
 CQ, KS) = range(20)
N_KC = 20
# st: (8, n + 1) state and per-cell / per-face geometry rows (cells use columns 0..n-1): mass, pressure, velocity,
# cell elevation, slope term, friction gradient, shock viscosity pressure, the faces' mass fluxes (a sub-step's scratch)
M, P, V, ZC, GZ, FR, Q, FX = range(8)
N_ST = 8
# sc: scalars
# (DVQ: the largest compression |dv| of the last outputs' shock viscosity, reused by a `step_kernel` told the state is
# unchanged since)
(TIME, VIN, PIN, MASS_IN, MASS_OUT, ZIN, ZOUT, LAM, NSUB, MDOT_IN, MDOT_OUT, AIN, DVQ) = range(13)
N_SC = 13
# gp: (N, 7) per point: x, z, arc position sigma (on the grid's length), tangent of the segment to the next
# point (tx, tz; forward-filled over zero-length segments), that segment's length, the pressure of the full
# column at rest there (hydrostatic from the outlet with the compressed density)
GX, GZP, SIG, TX, TZ, SEGL, PREST = range(7)
N_GP = 7
# op: (3, N) per point: pressure (Pa), velocity (m/s), volume flow (m3/s)
OP_P, OP_V, OP_Q = range(3)


@njit(ieee_division=True)
def face_velocity(v, rhs, rho_f, h, k1, k2, veps, ks):
    """A face's new velocity (m/s) over the sub-step h from the driving force per volume ``rhs`` (Pa/m: the pressure
    and gravity terms): rho_f (v' - v) / h = rhs - f(v'), f linearised at v. With the plug's static yield ks (Pa/m,
    0: none) a face creeping (|v| below the yield's regularisation velocity veps) or one the step would bring through
    zero stops at 0 when the force that stops it within the step, |rho_f v / h + rhs|, is within ks: the column at
    rest holds like a yield-stress plug (implicit Coulomb)."""
    vn = v + h * (rhs - friction(v, k1, k2, veps)) / (rho_f + h * friction_slope(v, k1, k2, veps))
    if ks > 0.0 and (abs(v) < veps or vn * v <= 0.0) and abs(rho_f * v / h + rhs) <= ks:
        return 0.0
    return vn


@njit(ieee_division=True)
def shock_viscosity(kc, st):
    """The limited shock viscosity Q[i] of every cell from the face velocities (Caramana, Shashkov & Whalen 1998,
    1-D): in compression (dv = V[i+1] - V[i] < 0), q = (1 - psi) rho |dv| (c_q |dv| + c_l c), psi the MC limiter
    of the neighbours' dv ratios (1 where the velocity profile is smooth, so smooth waves are not damped; 0 at a
    jump). Returns the largest |dv| in compression (for the time-step bound)."""
    n = st.shape[1] - 1
    cl = kc[CL]
    cq = kc[CQ]
    dv_max = 0.0
    for i in range(n):
        dv = st[V, i + 1] - st[V, i]
        q = 0.0
        if dv < 0.0:
            # the end cells have one neighbour: no smoothness can be judged there, full viscosity (psi = 0)
            r_l = (st[V, i] - st[V, i - 1]) / dv if i > 0 else 0.0
            r_r = (st[V, i + 2] - st[V, i + 1]) / dv if i < n - 1 else 0.0
            psi = 0.5 * (r_l + r_r)
            if 2.0 * r_l < psi:
                psi = 2.0 * r_l
            if 2.0 * r_r < psi:
                psi = 2.0 * r_r
            if psi > 1.0:
                psi = 1.0
            if psi < 0.0:
                psi = 0.0
            if psi < 1.0:
                p = st[P, i]
                rho = st[M, i] / (kc[DS] * kc[AREA] * (1.0 + p * kc[WALL]))
                c = wave_speed(p, kc[RHO0], kc[ALPHA], kc[KM], kc[WALL], kc[PATM])
                q = (1.0 - psi) * rho * (-dv) * (cq * (-dv) + cl * c)
            if -dv > dv_max:
                dv_max = -dv
        st[Q, i] = q
    return dv_max


@njit(ieee_division=True)
def geometry_kernel(kc, st, sc, gp, fpoints, pts):
    """Geometry of the path ``pts`` (N, 2): gp (with the rest pressures), the cells' elevations ZC and slope terms
    GZ, z_in, z_out, the
    length ratio LAM = L_path / L0 (arc positions are scaled onto the grid's length L0), and the application
    points ``fpoints`` (segment midpoints, then the interior points, as `PipelineForces`). Returns L_path."""
    npt = pts.shape[0]
    m = npt - 1
    n = st.shape[1] - 1
    ds = kc[DS]
    total = 0.0
    first = -1
    for k in range(m):
        dx = pts[k + 1, 0] - pts[k, 0]
        dz = pts[k + 1, 1] - pts[k, 1]
        length = math.hypot(dx, dz)
        gp[k, SEGL] = length
        if length > 1e-12:
            gp[k, TX] = dx / length
            gp[k, TZ] = dz / length
            if first < 0:
                first = k
        elif k > 0:
            gp[k, TX] = gp[k - 1, TX]
            gp[k, TZ] = gp[k - 1, TZ]
        total += length
    if first < 0 or not total > 0.0:
        return 0.0
    for k in range(first):  # leading zero-length segments take the first tangent
        gp[k, TX] = gp[first, TX]
        gp[k, TZ] = gp[first, TZ]
    gp[m, TX] = gp[m - 1, TX]
    gp[m, TZ] = gp[m - 1, TZ]
    gp[m, SEGL] = 0.0
    scale = kc[LEN0] / total
    sc[LAM] = total / kc[LEN0]
    s = 0.0
    for k in range(npt):
        gp[k, GX] = pts[k, 0]
        gp[k, GZP] = pts[k, 1]
        gp[k, SIG] = s * scale
        if k < m:
            s += gp[k, SEGL]
    gp[m, SIG] = kc[LEN0]
    # elevations of the cell centres (linear along each segment)
    k = 0
    for i in range(n):
        sig = (i + 0.5) * ds
        while k < m - 1 and gp[k + 1, SIG] < sig:
            k += 1
        span = gp[k + 1, SIG] - gp[k, SIG]
        w = (sig - gp[k, SIG]) / span if span > 0.0 else 0.0
        st[ZC, i] = gp[k, GZP] + w * (gp[k + 1, GZP] - gp[k, GZP])
    sc[ZIN] = pts[0, 1]
    sc[ZOUT] = pts[m, 1]
    st[GZ, 0] = (st[ZC, 0] - sc[ZIN]) / (0.5 * ds)
    for j in range(1, n):
        st[GZ, j] = (st[ZC, j] - st[ZC, j - 1]) / ds
    st[GZ, n] = (sc[ZOUT] - st[ZC, n - 1]) / (0.5 * ds)
    # the full column at rest: dp = rho(p) g dz from the outlet (predictor-corrector per segment): the weight a full,
    # flowing line carries by its pressure (where it would fall below the vapour pressure, as at the top of an m-fold
    # at rest, the line holds a void instead and the plug's yield carries the rest: docs/pump.md)
    # The reference stays the full column's where it would hang in tension (below the line's floor, kc[PFLOOR]): the
    # boom carries the concrete as a full column's mass, and a void in the line's state then shows as the weight it
    # lacks. There the concrete is taken at its nominal density (volume ratio 1): the air's volume ratio has a pole
    # at -1 bar gauge, and a column crossing it got a wrong reference (at a pose near m-fold, 460 kN on one bend).
    rg = kc[RHO0] * kc[GRAV]
    pfloor = kc[PFLOOR]
    gp[m, PREST] = kc[POUT]
    for k in range(m - 1, -1, -1):
        p1 = gp[k + 1, PREST]
        dz = pts[k + 1, 1] - pts[k, 1]
        vr1 = volume_ratio(p1, kc[ALPHA], kc[KM], kc[PATM]) if p1 > pfloor else 1.0
        p_mid = p1 + 0.5 * dz * rg / vr1
        vr = volume_ratio(p_mid, kc[ALPHA], kc[KM], kc[PATM]) if p_mid > pfloor else 1.0
        gp[k, PREST] = p1 + dz * rg / vr
    for k in range(m):
        fpoints[k, 0] = 0.5 * (pts[k, 0] + pts[k + 1, 0])
        fpoints[k, 1] = 0.5 * (pts[k, 1] + pts[k + 1, 1])
    for k in range(1, m):
        fpoints[m + k - 1, 0] = pts[k, 0]
        fpoints[m + k - 1, 1] = pts[k, 1]
    return total


@njit(ieee_division=True)
def step_kernel(kc, st, sc, gp, op, forces, dt, mode, value, points=True, q_ready=False):
    """Advance the line by dt (s) and write its outputs; mode 0: inlet velocity ``value`` (m/s, held over dt),
    mode 1: inlet pressure ``value`` (gauge Pa). dt = 0 only recomputes the outputs. ``points`` False skips the
    per-point outputs (pressure, velocity, flow, the pipe forces and the faces' friction but the inlet's; the inlet's
    scalars are still written): for the intermediate steps of a caller that reads them only at its last.
    ``q_ready`` True: the cells and faces are unchanged since the last call's outputs (as between the exchanges of
    `delivery.delivery_kernel`), so their shock viscosity Q and sc[DVQ] still hold and are not recomputed (the same
    numbers). Returns the sub-steps.

    The sub-step's face and cell loops run over the state's rows as 1-D arrays, each loop without a carried
    dependency (the mass fluxes into the FX row first, then the masses), so that LLVM can vectorise them; the
    operations per face and cell are the former single loop's, in its order."""
    n = st.shape[1] - 1
    ds = kc[DS]
    area = kc[AREA]
    rho0 = kc[RHO0]
    alpha = kc[ALPHA]
    k_m = kc[KM]
    wall = kc[WALL]
    patm = kc[PATM]
    pfloor = kc[PFLOOR]
    grav = kc[GRAV]
    k1 = kc[K1]
    k2 = kc[K2]
    veps = kc[VEPS]
    pout = kc[POUT]
    mu_out = kc[MU_OUT]
    ks = kc[KS]
    g_cell = area * ds
    inv_ds = 1.0 / ds
    v0_old = st[V, 0]
    mr, pr, vr, qr, gzr, fx = st[M], st[P], st[V], st[Q], st[GZ], st[FX]
    nsub = 0
    if dt > 0.0:
        pmax = pout
        for i in range(n):
            if st[P, i] > pmax:
                pmax = st[P, i]
        if mode == 1 and value > pmax:
            pmax = value
        c = wave_speed(pmax, rho0, alpha, k_m, wall, patm)
        dv_max = sc[DVQ] if q_ready else shock_viscosity(kc, st)
        # explicit acoustics with the viscosity's diffusion D = (c_l c + c_q dv) ds: stable for
        # h <= ds / (c (c_l + sqrt(1 + c_l^2)) + 2 c_q dv)
        cl = kc[CL]
        speed = c * (cl + math.sqrt(1.0 + cl * cl)) + 2.0 * kc[CQ] * dv_max
        nsub = int(math.ceil(dt * speed / (kc[COURANT] * ds) - 1e-9))
        if nsub < 1:
            nsub = 1
        h = dt / nsub
        mu_in = 0.0
        if mode == 1:
            pin_c = value if value > pfloor else pfloor
            mu_in = rho0 * content_for_pressure(pin_c, area, alpha, k_m, wall, patm)
        for sub in range(nsub):
            if sub > 0:
                shock_viscosity(kc, st)
            # faces: the inlet
            if mode == 0:
                st[V, 0] = value
            else:
                mu = st[M, 0] * inv_ds
                rho_f = mu / (area * (1.0 + 0.5 * (value + st[P, 0]) * wall))
                v = st[V, 0]
                rhs = -(st[P, 0] + st[Q, 0] - value) / (0.5 * ds) - rho_f * grav * st[GZ, 0]
                st[V, 0] = face_velocity(v, rhs, rho_f, h, k1, k2, veps, ks)
            # interior faces
            for j in range(1, n):
                mu = 0.5 * (mr[j - 1] + mr[j]) * inv_ds
                rho_f = mu / (area * (1.0 + 0.5 * (pr[j - 1] + pr[j]) * wall))
                rhs = -((pr[j] + qr[j]) - (pr[j - 1] + qr[j - 1])) * inv_ds - rho_f * grav * gzr[j]
                vr[j] = face_velocity(vr[j], rhs, rho_f, h, k1, k2, veps, ks)
            # the outlet face (half a cell to the outlet pressure)
            mu = st[M, n - 1] * inv_ds
            rho_f = mu / (area * (1.0 + 0.5 * (st[P, n - 1] + pout) * wall))
            v = st[V, n]
            rhs = -(pout - st[P, n - 1] - st[Q, n - 1]) / (0.5 * ds) - rho_f * grav * st[GZ, n]
            st[V, n] = face_velocity(v, rhs, rho_f, h, k1, k2, veps, ks)
            # cells: mass fluxes with the new velocities (upwind inside), then masses, then pressures
            v = st[V, 0]
            if mode == 1 and v > 0.0:
                f_in = mu_in * v
            else:
                f_in = st[M, 0] * inv_ds * v
            fx[0] = f_in
            for j in range(1, n):
                v = vr[j]
                fx[j] = (mr[j - 1] if v > 0.0 else mr[j]) * inv_ds * v
            v = st[V, n]  # the outlet: the state at the outlet pressure (no more than the cell holds)
            mu = st[M, n - 1] * inv_ds
            f_left = (mu_out if (v <= 0.0 or mu_out < mu) else mu) * v
            fx[n] = f_left
            for i in range(n):
                mass = mr[i] + h * (fx[i] - fx[i + 1])
                mr[i] = mass if mass > 0.0 else 0.0
            sc[MASS_IN] += h * f_in
            sc[MASS_OUT] += h * f_left
            sc[MDOT_IN] = f_in
            sc[MDOT_OUT] = f_left
            for i in range(n):
                pr[i] = pressure_for_content(mr[i] / rho0, g_cell, alpha, k_m, wall, patm, pfloor)
        sc[TIME] += dt
    # ---- outputs (pressures at the points and the inlet: the normal stress p + q, as in the momentum equations)
    sc[DVQ] = shock_viscosity(kc, st)
    for j in range(n + 1 if points else 1):
        st[FR, j] = friction(st[V, j], k1, k2, veps)
    mu0 = st[M, 0] * inv_ds
    rho_0 = mu0 / (area * (1.0 + st[P, 0] * wall))
    if mode == 0:
        a_in = (value - sc[VIN]) / dt if dt > 0.0 else 0.0
        sc[VIN] = value
        sc[PIN] = st[P, 0] + st[Q, 0] + 0.5 * ds * (rho_0 * a_in + st[FR, 0]) + rho_0 * grav * (st[ZC, 0] - sc[ZIN])
    else:
        a_in = (st[V, 0] - v0_old) / dt if dt > 0.0 else 0.0
        sc[VIN] = st[V, 0]
        sc[PIN] = value
    sc[AIN] = a_in
    sc[NSUB] = nsub
    if not points:
        return nsub
    npt = gp.shape[0]
    m = npt - 1
    lam = sc[LAM]
    hydro = kc[HYDRO] > 0.0
    zout = sc[ZOUT]
    # friction integral C(sigma) = int_0^sigma f, f piecewise constant over the faces' control volumes
    # (face j: [(j - 1/2) ds, (j + 1/2) ds] within [0, L0]); points are in increasing sigma
    j = 0
    cum = 0.0  # integral up to the start of face j's control volume
    c_prev = 0.0
    for k in range(npt):
        sig = gp[k, SIG]
        # locate the pressure interval (nodes: inlet at 0, cell centres, outlet at L0) and interpolate p + rho g z
        if sig <= 0.5 * ds:
            rho_i = rho_0
            za = sc[ZIN]
            zb = st[ZC, 0]
            pa = sc[PIN]
            pb = st[P, 0] + st[Q, 0]
            w = sig / (0.5 * ds)
        elif sig >= (n - 0.5) * ds:
            rho_i = st[M, n - 1] * inv_ds / (area * (1.0 + st[P, n - 1] * wall))
            za = st[ZC, n - 1]
            zb = zout
            pa = st[P, n - 1] + st[Q, n - 1]
            pb = pout
            w = (sig - (n - 0.5) * ds) / (0.5 * ds)
        else:
            i = int(sig * inv_ds - 0.5)
            if i > n - 2:
                i = n - 2
            rho_i = 0.5 * (st[M, i] + st[M, i + 1]) * inv_ds / (
                area * (1.0 + 0.5 * (st[P, i] + st[P, i + 1]) * wall))
            za = st[ZC, i]
            zb = st[ZC, i + 1]
            pa = st[P, i] + st[Q, i]
            pb = st[P, i + 1] + st[Q, i + 1]
            w = sig * inv_ds - 0.5 - i
        zk = gp[k, GZP]
        gq = rho_i * grav
        p_k = (pa + gq * za) + w * ((pb + gq * zb) - (pa + gq * za)) - gq * zk
        jv = int(sig * inv_ds)
        if jv > n - 1:
            jv = n - 1
        wv = sig * inv_ds - jv
        v_k = st[V, jv] + wv * (st[V, jv + 1] - st[V, jv])
        op[OP_P, k] = p_k
        op[OP_V, k] = v_k
        op[OP_Q, k] = v_k * area * (1.0 + p_k * wall)
        # friction integral to sig
        while j < n and sig > (j + 0.5) * ds:
            lo = (j - 0.5) * ds if j > 0 else 0.0
            cum += st[FR, j] * ((j + 0.5) * ds - lo)
            j += 1
        lo = (j - 0.5) * ds if j > 0 else 0.0
        c_k = cum + st[FR, j] * (sig - lo)
        if k > 0:
            fs = area * lam * (c_k - c_prev)
            forces[k - 1, 0] = fs * gp[k - 1, TX]
            forces[k - 1, 1] = fs * gp[k - 1, TZ]
        c_prev = c_k
        if 0 < k < m:
            pd = p_k
            if not hydro:
                pd = p_k - gp[k, PREST]
            b = (pd + rho_i * v_k * v_k) * area
            forces[m + k - 1, 0] = (gp[k - 1, TX] - gp[k, TX]) * b
            forces[m + k - 1, 1] = (gp[k - 1, TZ] - gp[k, TZ]) * b
    return nsub
