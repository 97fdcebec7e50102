"""The section-force recovery of `boompump.boom.loads`, sample by sample: one numba kernel over all recorded samples.

`SectionLoads.resultants` hands it the rows `SectionLoads.sample` copied from MuJoCo (cfrc_int, xfrc_applied,
xpos, xmat, the subtrees' centres of mass and momenta, the cylinder sites and forces, the pipe forces and path) and
the constants its constructor derived from the boom (which bodies lie outboard of each section, the cut piece's
sliver, the cylinder ends' corrections, the pipe forces' outboard shares). The equations and the frames are those of
`boompump.boom.loads`' docstring (equilibrium of the outboard part, d'Alembert, about the section's centre c):

    F   = Σ_out m (a − g) − Σ_out f_ext − Σ_ends f_cyl + α p_out                       (N)
    M_c = Σ_out [...] − Σ_out (r − c) × f_ext − Σ_ends (p − c) × f_cyl + α L_out,c      (N m)
    N = −F·t,  V = F·n,  M = −M_c·(n × t)

One pass over the samples with 3-vectors in registers: about 1 ms for 1,500 samples of 15 sections, where the
vectorised numpy form it replaces took 20-30 ms (issue 15's cost floor: stress recovery and fatigue at most +10 % of
a co-simulation). Without numba (``BOOMPUMP_NO_JIT=1``) the same function runs as Python, slowly (seconds per run).
"""

from __future__ import annotations

import numpy as np

from boompump.jit import njit


@njit
def _weighted_sum(weights, rows, out) -> None:
    """out[:] = Σ_k weights[k] rows[k, :] over the nonzero weights (a 0/1 selection or a correction's ±1)."""
    out[:] = 0.0
    for k in range(weights.shape[0]):
        w = weights[k]
        if w != 0.0:
            for i in range(rows.shape[1]):
                out[i] += w * rows[k, i]


@njit
def section_resultants_kernel(cint, xfrc, xpos, xmat, scom, svel, samom, o, site, force, pipe_force, pipe_path,
                              child, cut_body, is_turret, offset, turret_body, turret_depth, ends_site, actuators, ends_cyl, ends_sign,
                              own_end, kappa, share_m, share_l, com_off, sliver_mass, sliver_inertia, piece_com_off,
                              piece_inertia, sub_mass, alpha, has_pipe, pipe_w, pipe_wc, pipe_a, pipe_e, pipe_j,
                              out_n, out_v, out_m):
    """Axial force, shear force and bending moment (N, N, N m) of every section ``s`` at every sample ``t`` into
    ``out_n``, ``out_v``, ``out_m`` (T, S).

    Inputs per sample (first axis T): ``cint`` (nbody, 6) cfrc_int (torque about ``o``, then force), ``xfrc``
    (nbody, 6) xfrc_applied (force, then torque), ``xpos`` (nbody, 3), ``xmat`` (nbody, 9), ``scom``, ``svel``,
    ``samom`` (nbody, 3) subtree_com / subtree_linvel / subtree_angmom, ``o`` (3) the reference point of cfrc_int,
    ``site`` (nsite, 3), ``force`` (nu) actuator forces, ``pipe_force`` (k, 2) and ``pipe_path`` (P, 2) the pipe's
    world (x, z) forces and path points. Constants (per section S, per cylinder end E): ``child`` (S, nbody) 0/1
    the cut's children (``is_turret`` rows: the turret subtree), ``cut_body`` (S), ``offset`` (S) the cut along the
    cut body's x axis, m; ``turret_body`` the turret's body, ``turret_depth`` (S) a turret cut's depth below its
    origin (the joint-0 pivot) along its z axis, m (the turret's frame: t its z axis, n its x axis, toward the boom,
    turning with a slew); ``ends_site`` (E), ``actuators`` (J),
    ``ends_cyl`` (E), ``ends_sign`` (E, −1 barrel, +1 rod); ``own_end`` and ``kappa`` (S, E) the ends on the cut
    body and the bodies-versus-brackets correction; the sliver's mass share, length share, centre offset, mass and
    rotary inertia and the piece's centre offset and inertia (S); ``sub_mass`` (nbody) subtree masses, kg;
    ``alpha`` the Rayleigh α, 1/s; with ``has_pipe`` the outboard shares ``pipe_w``, ``pipe_wc`` (S, q) of the
    forces ``pipe_j`` (q) between points ``pipe_a`` and ``pipe_e`` (q), else the sliver's length share of the cut
    body's xfrc_applied."""
    T, S = out_n.shape
    nb = cint.shape[1]
    J = actuators.shape[0]
    E = ends_site.shape[0]
    q_n = pipe_j.shape[0]
    ends = np.empty((E, 6))  # per cylinder end: its force, then its moment about the origin
    mom = np.empty((nb, 6))  # per subtree: its momentum, then its angular momentum about the origin
    kids = np.empty(6)  # the children's cfrc_int summed (torque about o, then force)
    own = np.empty(6)  # the cut piece's own cfrc_int: its subtree's less its children's
    acc = np.empty(6)
    for t in range(T):
        o0, o1, o2 = o[t, 0], o[t, 1], o[t, 2]
        # cylinder end forces (rod +F u, barrel −F u, u from barrel to rod) and their moments about the origin
        for c in range(J):
            rb, bb = ends_site[2 * c + 1], ends_site[2 * c]
            u0 = site[t, rb, 0] - site[t, bb, 0]
            u1 = site[t, rb, 1] - site[t, bb, 1]
            u2 = site[t, rb, 2] - site[t, bb, 2]
            un = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            fc = force[t, actuators[c]] / un
            for e in (2 * c, 2 * c + 1):
                sg = ends_sign[e] * fc
                f0, f1, f2 = sg * u0, sg * u1, sg * u2
                s0, s1, s2 = site[t, ends_site[e], 0], site[t, ends_site[e], 1], site[t, ends_site[e], 2]
                ends[e, 0], ends[e, 1], ends[e, 2] = f0, f1, f2
                ends[e, 3] = s1 * f2 - s2 * f1
                ends[e, 4] = s2 * f0 - s0 * f2
                ends[e, 5] = s0 * f1 - s1 * f0
        if alpha != 0.0:  # every subtree's momentum and angular momentum about the origin
            for b in range(nb):
                m = sub_mass[b]
                p0, p1, p2 = m * svel[t, b, 0], m * svel[t, b, 1], m * svel[t, b, 2]
                c0, c1, c2 = scom[t, b, 0], scom[t, b, 1], scom[t, b, 2]
                mom[b, 0], mom[b, 1], mom[b, 2] = p0, p1, p2
                mom[b, 3] = samom[t, b, 0] + c1 * p2 - c2 * p1
                mom[b, 4] = samom[t, b, 1] + c2 * p0 - c0 * p2
                mom[b, 5] = samom[t, b, 2] + c0 * p1 - c1 * p0
        for s in range(S):
            cb = cut_body[s]
            tur = is_turret[s]
            if tur:  # a vertical column under the pivot in the turret's frame, its cut at the depth below it
                t0, t1, t2 = xmat[t, turret_body, 2], xmat[t, turret_body, 5], xmat[t, turret_body, 8]
                n0, n1, n2 = xmat[t, turret_body, 0], xmat[t, turret_body, 3], xmat[t, turret_body, 6]
                x0, x1, x2 = 0.0, 0.0, 0.0
                dp = turret_depth[s]
                cc0 = xpos[t, turret_body, 0] - dp * t0
                cc1 = xpos[t, turret_body, 1] - dp * t1
                cc2 = xpos[t, turret_body, 2] - dp * t2
            else:
                t0, t1, t2 = xmat[t, cb, 0], xmat[t, cb, 3], xmat[t, cb, 6]
                n0, n1, n2 = xmat[t, cb, 2], xmat[t, cb, 5], xmat[t, cb, 8]
                x0, x1, x2 = xpos[t, cb, 0], xpos[t, cb, 1], xpos[t, cb, 2]
                cc0, cc1, cc2 = x0 + t0 * offset[s], x1 + t1 * offset[s], x2 + t2 * offset[s]
            # the children subtrees: cfrc_int (torque about o, moved to the origin)
            _weighted_sum(child[s], cint[t], kids)
            F0, F1, F2 = kids[3], kids[4], kids[5]
            tq0 = kids[0] + o1 * F2 - o2 * F1
            tq1 = kids[1] + o2 * F0 - o0 * F2
            tq2 = kids[2] + o0 * F1 - o1 * F0
            if alpha != 0.0:  # the Rayleigh α force on the outboard bodies: their momentum, and by the sliver's
                _weighted_sum(child[s], mom, acc)  # mass share the cut piece's own (its subtree's less its children's)
                sh = 0.0 if tur else share_m[s]
                F0 += alpha * (acc[0] + sh * (mom[cb, 0] - acc[0]))
                F1 += alpha * (acc[1] + sh * (mom[cb, 1] - acc[1]))
                F2 += alpha * (acc[2] + sh * (mom[cb, 2] - acc[2]))
                tq0 += alpha * (acc[3] + sh * (mom[cb, 3] - acc[3]))
                tq1 += alpha * (acc[4] + sh * (mom[cb, 4] - acc[4]))
                tq2 += alpha * (acc[5] + sh * (mom[cb, 5] - acc[5]))
            if not tur:
                # the cut piece's outboard sliver: its share of the piece's inertial force and moment; the piece's
                # own inertial force is its cfrc_int less its children's plus its external forces, its angular
                # acceleration from its inertial moment about its centre of mass
                for i in range(6):
                    own[i] = cint[t, cb, i] - kids[i]
                fi0 = own[3] + xfrc[t, cb, 0]
                fi1 = own[4] + xfrc[t, cb, 1]
                fi2 = own[5] + xfrc[t, cb, 2]
                rc0, rc1, rc2 = x0 + t0 * piece_com_off[s], x1 + t1 * piece_com_off[s], x2 + t2 * piece_com_off[s]
                ti0 = own[0] + o1 * own[5] - o2 * own[4] + rc1 * xfrc[t, cb, 2] - rc2 * xfrc[t, cb, 1] + xfrc[t, cb, 3]
                ti1 = own[1] + o2 * own[3] - o0 * own[5] + rc2 * xfrc[t, cb, 0] - rc0 * xfrc[t, cb, 2] + xfrc[t, cb, 4]
                ti2 = own[2] + o0 * own[4] - o1 * own[3] + rc0 * xfrc[t, cb, 1] - rc1 * xfrc[t, cb, 0] + xfrc[t, cb, 5]
                _weighted_sum(own_end[s], ends, acc)  # the cylinder ends on the piece itself
                fi0, fi1, fi2 = fi0 + acc[0], fi1 + acc[1], fi2 + acc[2]
                ti0, ti1, ti2 = ti0 + acc[3], ti1 + acc[4], ti2 + acc[5]
                ip = piece_inertia[s]
                aa0 = (ti0 - (rc1 * fi2 - rc2 * fi1)) / ip
                aa1 = (ti1 - (rc2 * fi0 - rc0 * fi2)) / ip
                aa2 = (ti2 - (rc0 * fi1 - rc1 * fi0)) / ip
                rs0, rs1, rs2 = x0 + t0 * com_off[s], x1 + t1 * com_off[s], x2 + t2 * com_off[s]
                d0, d1, d2 = rs0 - rc0, rs1 - rc1, rs2 - rc2
                sm, ms = share_m[s], sliver_mass[s]
                fs0 = sm * fi0 + ms * (aa1 * d2 - aa2 * d1)
                fs1 = sm * fi1 + ms * (aa2 * d0 - aa0 * d2)
                fs2 = sm * fi2 + ms * (aa0 * d1 - aa1 * d0)
                si = sliver_inertia[s]
                ts0 = rs1 * fs2 - rs2 * fs1 + si * aa0
                ts1 = rs2 * fs0 - rs0 * fs2 + si * aa1
                ts2 = rs0 * fs1 - rs1 * fs0 + si * aa2
                if not has_pipe:  # the sliver's length share of the piece's pipe forces
                    sl = share_l[s]
                    g0, g1, g2 = sl * xfrc[t, cb, 0], sl * xfrc[t, cb, 1], sl * xfrc[t, cb, 2]
                    fs0 -= g0
                    fs1 -= g1
                    fs2 -= g2
                    ts0 -= rs1 * g2 - rs2 * g1 + sl * xfrc[t, cb, 3]
                    ts1 -= rs2 * g0 - rs0 * g2 + sl * xfrc[t, cb, 4]
                    ts2 -= rs0 * g1 - rs1 * g0 + sl * xfrc[t, cb, 5]
                else:  # the outboard parts of the pipe forces themselves (world x, z; their moment about y)
                    for q in range(q_n):
                        w = pipe_w[s, q]
                        if w != 0.0:
                            fx, fz = pipe_force[t, pipe_j[q], 0], pipe_force[t, pipe_j[q], 1]
                            ex, ez = pipe_path[t, pipe_e[q], 0], pipe_path[t, pipe_e[q], 1]
                            dx, dz = pipe_path[t, pipe_a[q], 0] - ex, pipe_path[t, pipe_a[q], 1] - ez
                            fs0 -= w * fx
                            fs2 -= w * fz
                            ts1 -= w * (ez * fx - ex * fz) + pipe_wc[s, q] * (dz * fx - dx * fz)
                F0 += fs0
                F1 += fs1
                F2 += fs2
                tq0 += ts0
                tq1 += ts1
                tq2 += ts2
            # cylinder ends where MuJoCo's bodies and the brackets' physical places disagree
            _weighted_sum(kappa[s], ends, acc)
            F0, F1, F2 = F0 + acc[0], F1 + acc[1], F2 + acc[2]
            tq0, tq1, tq2 = tq0 + acc[3], tq1 + acc[4], tq2 + acc[5]
            m0 = tq0 - (cc1 * F2 - cc2 * F1)
            m1 = tq1 - (cc2 * F0 - cc0 * F2)
            m2 = tq2 - (cc0 * F1 - cc1 * F0)
            a0, a1, a2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0  # n × t
            out_n[t, s] = -(F0 * t0 + F1 * t1 + F2 * t2)
            out_v[t, s] = F0 * n0 + F1 * n1 + F2 * n2
            out_m[t, s] = -(m0 * a0 + m1 * a1 + m2 * a2)
