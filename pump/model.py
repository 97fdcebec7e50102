"""The pump as one physics object: `Pump(params, oil_flow_m3_s=None, stroke_frequency_hz=None)`.

State: piston positions and velocities y1, y2, v1, v2 (m, m/s), LuGre bristle states z1, z2 (m), chamber pressures
P1 (C1), Ps (C2 + C3, slave node), P4 (C4) (gauge Pa), the concrete velocity in the pipe v (m/s), the column /
piston contact (in contact, or separated by a gap in m), the S-valve/direction-valve state and its swing timer.

Integration (see `Pump.advance` and docs/pump.md): each `advance(dt)` is split into n = ceil(dt / internal_step_s)
equal steps h of a linearly implicit Euler scheme of eqs. (6)-(8) with the pistons' two velocities solved
together, exact LuGre bristles, implicit end-of-stroke cushions and a tracked column/piston gap. The loop is
written out with local Python floats (no helper calls, no numpy, no allocation beyond one state tuple per call) in
one module-level function, `advance_kernel`, compiled by numba when it is available (`boompump.pump._jit`).
"""

from __future__ import annotations

import math

import numpy as np

from boompump.errors import InputError
from boompump.pump import changeover, concrete_side, oil_side
from boompump.pump._jit import JIT_ACTIVE, njit
from boompump.pump.config import PumpParameters
from boompump.pump.line.material import pressure_for_content


@njit
def advance_kernel(k, state, dt_s, head_m, q, p_in, acc, h_ad, relief, j_in=0.0, z_in=1.0):
    """The body of `Pump.advance` (documented there): advance the state by dt_s (s) with the head head_m (m).

    ``k`` holds the constants (`Pump._k`, floats, in the order unpacked below; a tuple, or the same values as a
    float64 array for the numba-compiled version), ``state`` the state tuple (`Pump._state`), q the main oil
    flow (m3/s), and p_in (Pa), acc (m/s2), h_ad (s), relief (bool) the inlet pressure, concrete acceleration,
    next adaptive step and relief flag of the last internal step; j_in (Pa) and z_in (Pa s/m) the compressible
    line's inlet, used only with the compressible line (k's lmode = 1; `Pump.advance_into_line`): the line answers
    an inlet velocity v with the pressure j_in + z_in v over the call. Returns ``(state, p_in, acc, h_ad, relief)``.
    Only Python floats, ints and bools, no helper calls: compiled by numba when available (`boompump.pump._jit`),
    else run as it is; both give the same numbers (tests/test_kernels.py). Every variable keeps one type (ints
    stay ints, floats floats) for numba's type inference.
    """
    (Ap, Ar, Ad, L2, Vd, beta, kappa, m, mcol, grav, pmin, prel, g_rel, line, y_lo, y_hi, y_trip, y_duct,
     A_pipe, p_sep, pt, cvv, cvd, preg2, leak, fc, dfs, vs, s0, s1, s2, k1, k2, veps2, rho_line, ks, cs,
     t_swing, ad_line, mtot, y_cz, cz, t_close, czl, t_fine, fine_ratio, tau_c, psl, g_sl, h_max, h_big, dp_tol,
     dv_tol, rho_g, lmode, alpha_l, alpha_v, k_m, l_ch, patm) = k
    n = int(math.ceil(dt_s / h_max - 1e-9))
    if n < 1:
        n = 1
    h = dt_s / n
    inv_kappa = 1.0 / kappa
    rgh = rho_g * head_m
    h_nom = h
    damp = s1 + s2
    (y1, y2, v1, v2, z1, z2, p1, ps, p4, vcol, gap, c, coupled, swinging, swing_t, t, strokes, delivered, fine,
     pulse_a, pulse_t, ch_c, ch_g, p_ch, vin_mean) = state
    line_mode = lmode > 0.5
    vin_int = 0.0
    inv_h = 1.0 / h
    inv_tau = 1.0 / tau_c
    t_left = dt_s
    adaptive = h_big > h_nom * (1.0 + 1e-9)
    while t_left > 1e-12 * dt_s:
        # Step size: nominal, shortened to end exactly at a changeover event (end of the S-valve swing,
        # sensor crossing predicted from the current velocity), so event times do not depend on h.
        h = h_nom
        big = False
        if fine > 0.0:
            # Finer steps for fine_s after each changeover event (stop transients, interlock, decompression).
            h = h_nom * fine_ratio
            if h > fine:
                h = fine
            h_ad = 0.0
        elif adaptive:
            # Adaptive step in the quiet part of a delivery stroke: column in contact, relief closed, no
            # impact pulse, no piston in a cushion (stops or cap-end zone while retracting) or with its duct
            # ports open. The step h_ad (set after each step from the change it produced, below) is cut to
            # end where a piston reaches the duct ports or the cap-end zone at its current velocity.
            if (coupled and not swinging and not relief and pulse_t <= 0.0 and y_cz <= y1 <= y_duct
                    and y_cz <= y2 <= y_duct):
                if h_ad > h_nom:
                    h = h_ad
                    if v1 > 0.0:
                        hc = (y_duct - y1) / v1
                    elif v1 < 0.0:
                        hc = (y_cz - y1) / v1
                    else:
                        hc = h
                    if hc < h:
                        h = hc if hc > h_nom else h_nom
                    if v2 > 0.0:
                        hc = (y_duct - y2) / v2
                    elif v2 < 0.0:
                        hc = (y_cz - y2) / v2
                    else:
                        hc = h
                    if hc < h:
                        h = hc if hc > h_nom else h_nom
                big = True
            else:
                h_ad = 0.0
        if h > t_left * (1.0 - 1e-9):
            h = t_left
        elif big and t_left - h < 0.5 * h_nom:
            h = 0.5 * t_left  # no sliver step at the end of the interval
        if swinging:
            if swing_t + h > t_swing:
                h = t_swing - swing_t
        else:
            vp = v1 if c == 0 else v2
            if vp > 0.0:
                hc = (y_trip - (y1 if c == 0 else y2)) / vp
                if 0.0 < hc < h:
                    h = hc
        if h < 1e-9 * h_nom:
            h = 1e-9 * h_nom
        t_left -= h
        fine -= h
        inv_h = 1.0 / h
        hh = h * h
        hdamp = h * damp
        # (1) Oil side: orifice flows F (m3/s) and their self-derivatives d (m3/(s Pa)), eq. (7) regularised.
        f1 = f4 = d1 = d4 = 0.0
        relief = False
        fsl = -leak * (ps - pt)
        # Supply: the pump flow, closed by the direction valve over t_close after the sensor trips (the pump
        # is unloaded for the rest of the S-valve swing).
        if not swinging:
            qs = q
        elif swing_t < t_close:
            qs = q * (1.0 - (swing_t + 0.5 * h) / t_close)
        else:
            qs = 0.0
        dsl = leak
        if c == 0:
            if qs > 0.0:
                # Main relief valve on the pressure line: flow to tank G (p - p_set) above the setting
                # (G = q_max / override). Active when the predicted pressure exceeds the setting; the
                # branch is linear, so the chamber step stays exactly implicit.
                f1 = qs
                if p1 + h * beta * (qs - Ap * v1) / (Ap * y1 + Vd) > prel:
                    f1 = qs - g_rel * (p1 - prel)
                    d1 = g_rel
                    relief = True
            dp = p4 - pt
            s = dp * dp + preg2
            r = math.sqrt(math.sqrt(s))
            f4 = -cvv * dp / r
            d4 = cvv * (0.5 * dp * dp + preg2) / (s * r)
        else:
            if qs > 0.0:
                # Main relief valve on the pressure line: flow to tank G (p - p_set) above the setting
                # (G = q_max / override). Active when the predicted pressure exceeds the setting; the
                # branch is linear, so the chamber step stays exactly implicit.
                f4 = qs
                if p4 + h * beta * (qs - Ap * v2) / (Ap * y2 + Vd) > prel:
                    f4 = qs - g_rel * (p4 - prel)
                    d4 = g_rel
                    relief = True
            dp = p1 - pt
            s = dp * dp + preg2
            r = math.sqrt(math.sqrt(s))
            f1 = -cvv * dp / r
            d1 = cvv * (0.5 * dp * dp + preg2) / (s * r)
        if y1 > y_duct and p1 > ps:  # ducts (A): check valve piston side -> slave node near the delivery end
            dp = p1 - ps
            s = dp * dp + preg2
            r = math.sqrt(math.sqrt(s))
            qd = cvd * dp / r
            dq = cvd * (0.5 * dp * dp + preg2) / (s * r)
            f1 -= qd
            d1 += dq
            fsl += qd
            dsl += dq
        if y2 > y_duct and p4 > ps:
            dp = p4 - ps
            s = dp * dp + preg2
            r = math.sqrt(math.sqrt(s))
            qd = cvd * dp / r
            dq = cvd * (0.5 * dp * dp + preg2) / (s * r)
            f4 -= qd
            d4 += dq
            fsl += qd
            dsl += dq
        kh = h * beta / (Ap * y1 + Vd)
        g1 = kh / (1.0 + kh * d1)
        kh = h * beta / (Ap * y2 + Vd)
        g4 = kh / (1.0 + kh * d4)
        kh = h * beta / (Ar * (L2 - y1 - y2) + 2.0 * Vd)
        if ps + kh * (fsl + Ar * (v1 + v2)) > psl:
            # Slave-circuit pressure-limiting valve to tank: G_s (P_s - P_set,s) above its setting (linear
            # branch, exactly implicit like the main relief).
            fsl -= g_sl * (ps - psl)
            dsl += g_sl
            relief = True
        gs = kh / (1.0 + kh * dsl)
        # Pressures at the new velocities: p1' = P1 - g1 Ap v1', p4' = P4 - g4 Ap v2', ps' = PS + gs Ar (v1' + v2').
        P1 = p1 + g1 * f1
        P4 = p4 + g4 * f4
        PS = ps + gs * fsl

        # (2) LuGre bristles, exact at frozen velocity; friction force at the current velocity.
        xv = v1 / vs
        rate = s0 * abs(v1) / (fc + dfs * math.exp(-xv * xv))
        rh = rate * h
        if rh < 1e-9:
            zn = z1 + v1 * h
        else:
            zn = z1 * math.exp(-rh) + v1 / rate * (1.0 - math.exp(-rh))
        fl1 = s0 * zn + s1 * (zn - z1) * inv_h + s2 * v1
        z1 = zn
        xv = v2 / vs
        rate = s0 * abs(v2) / (fc + dfs * math.exp(-xv * xv))
        rh = rate * h
        if rh < 1e-9:
            zn = z2 + v2 * h
        else:
            zn = z2 * math.exp(-rh) + v2 / rate * (1.0 - math.exp(-rh))
        fl2 = s0 * zn + s1 * (zn - z2) * inv_h + s2 * v2
        z2 = zn

        # (3) Pistons, eq. (8): a11 v1' + a12 v2' = b1, a12 v1' + a22 v2' = b2.
        ar2gs = h * Ar * Ar * gs
        a11 = m + hdamp + h * Ap * Ap * g1 + ar2gs
        a22 = m + hdamp + h * Ap * Ap * g4 + ar2gs
        b1 = m * v1 + h * (Ap * P1 - Ar * PS - fl1 + damp * v1 + grav)
        b2 = m * v2 + h * (Ap * P4 - Ar * PS - fl2 + damp * v2 + grav)
        # End-of-stroke cushions: spring-damper ks, cs beyond the stops (implicit in y' = y + h v').
        if y1 < y_lo:
            a11 += hh * ks + h * cs
            b1 += h * ks * (y_lo - y1)
        elif y1 > y_hi:
            a11 += hh * ks + h * cs
            b1 += h * ks * (y_hi - y1)
        if y2 < y_lo:
            a22 += hh * ks + h * cs
            b2 += h * ks * (y_lo - y2)
        elif y2 > y_hi:
            a22 += hh * ks + h * cs
            b2 += h * ks * (y_hi - y2)
        # Cap-end cushion zone: retracting into the last y_cz of the stroke, the piston-side outflow passes
        # the cushion spear's throttle, an orifice (eq. 7): force -cz v |v| (N), linearised implicitly.
        if y1 < y_cz and v1 < 0.0:
            a11 += h * (czl - 2.0 * cz * v1)
            b1 -= h * cz * v1 * v1
        if y2 < y_cz and v2 < 0.0:
            a22 += h * (czl - 2.0 * cz * v2)
            b2 -= h * cz * v2 * v2
        # Concrete on the connected piston's face.
        vp = v1 if c == 0 else v2
        if line_mode:
            # Compressible line: the piston pushes the charge (the cylinder's concrete, atmospheric volume ch_c
            # with alpha_l air, plus ch_g of fill voids' gas), a compressible volume g = A_d (l_ch - y) at the
            # pressure p_ch, into the line, which answers v = (p - j_in) / z_in (closed, v = 0, while the S-valve
            # swings). Linearly implicit in p: p' = p + G (A_d y' - A_pipe v), G = h / (g C(p)) with C the
            # charge's compressibility (isothermal gas, concrete matrix); so p' = P0 + S y', a spring-damper on
            # the piston solved together with the oil side.
            yc = y1 if c == 0 else y2
            g = Ad * (l_ch - yc)
            if g < 1e-6 * Ad * l_ch:
                g = 1e-6 * Ad * l_ch
            ae = (alpha_l * ch_c + ch_g) / (ch_c + ch_g)
            pa = patm + p_ch
            vr = (1.0 - ae) * (1.0 - p_ch / k_m) + ae * patm / pa
            gg = h * vr / (g * ((1.0 - ae) / k_m + ae * patm / (pa * pa)))
            if swinging:
                p0c = p_ch
                sc_ = gg * Ad
            else:
                den = 1.0 + gg * A_pipe / z_in
                p0c = (p_ch + gg * A_pipe * j_in / z_in) / den
                sc_ = gg * Ad / den
            if c == 0:
                a11 += h * Ad * sc_
                b1 -= h * Ad * p0c
            else:
                a22 += h * Ad * sc_
                b2 -= h * Ad * p0c
            det = a11 * a22 - ar2gs * ar2gs
            v1n = (b1 * a22 - ar2gs * b2) / det
            v2n = (a11 * b2 - ar2gs * b1) / det
            pf = p0c + sc_ * (v1n if c == 0 else v2n)
            if pf < p_sep:
                # The piston retreats faster than the charge expands: the face sees the vapour pressure (a void
                # opens in the charge, `pressure_for_content` below keeps it at p_sep).
                if c == 0:
                    a11 -= h * Ad * sc_
                    b1 += h * Ad * (p0c - p_sep)
                else:
                    a22 -= h * Ad * sc_
                    b2 += h * Ad * (p0c - p_sep)
                det = a11 * a22 - ar2gs * ar2gs
                v1n = (b1 * a22 - ar2gs * b2) / det
                v2n = (a11 * b2 - ar2gs * b1) / det
                pf = p_sep
            vn = 0.0 if swinging else (pf - j_in) / z_in
            # the volume that left (entered, v < 0) is line concrete at pf: its atmospheric volume
            pa = patm + pf
            ch_c -= h * A_pipe * vn / ((1.0 - alpha_l) * (1.0 - pf / k_m) + alpha_l * patm / pa)
            if ch_c < 0.0:
                ch_c = 0.0
            p_in = pf
            acc = (vn - vcol) * inv_h
            vin_int += vn * h
        else:
            if coupled:
                # Column in contact: P_in = rho g h + L (k1 s(v) + k2 v) + rho L dv/dt with v = kappa y'; the
                # friction is linearised at v0 = kappa y', the inertia is the added mass mcol.
                v0 = kappa * vp
                sq = v0 * v0 + veps2
                rs = math.sqrt(sq)
                grad = k1 * v0 / rs + k2 * v0
                slope = k1 * veps2 / (sq * rs) + k2
                cd = h * ad_line * slope * kappa
                if c == 0:
                    a11 += mcol + cd
                    b1 += mcol * v1 + cd * v1 - h * Ad * (rgh + line * grad)
                else:
                    a22 += mcol + cd
                    b2 += mcol * v2 + cd * v2 - h * Ad * (rgh + line * grad)
                det = a11 * a22 - ar2gs * ar2gs
                v1n = (b1 * a22 - ar2gs * b2) / det
                v2n = (a11 * b2 - ar2gs * b1) / det
                vn = kappa * (v1n if c == 0 else v2n)
                p_in = rgh + line * (grad + slope * (vn - v0)) + rho_line * (vn - vcol) * inv_h
                if p_in < p_sep:
                    # The piston brakes faster than the column can: the column separates (gap opens). Undo
                    # the column terms and solve again with the face at the separation pressure.
                    coupled = False
                    gap = 0.0
                    if c == 0:
                        a11 -= mcol + cd
                        b1 -= mcol * v1 + cd * v1 - h * Ad * (rgh + line * grad)
                    else:
                        a22 -= mcol + cd
                        b2 -= mcol * v2 + cd * v2 - h * Ad * (rgh + line * grad)
            if not coupled:
                if c == 0:
                    b1 -= h * Ad * p_sep
                else:
                    b2 -= h * Ad * p_sep
                det = a11 * a22 - ar2gs * ar2gs
                v1n = (b1 * a22 - ar2gs * b2) / det
                v2n = (a11 * b2 - ar2gs * b1) / det
                # Free column: rho L dv/dt = p_sep - rho g h - L (k1 s(v) + k2 v), linearly implicit.
                sq = vcol * vcol + veps2
                rs = math.sqrt(sq)
                grad = k1 * vcol / rs + k2 * vcol
                slope = k1 * veps2 / (sq * rs) + k2
                vn = vcol + h * (p_sep - rgh - line * grad) / (rho_line + h * line * slope)
                p_in = p_sep
                gap += h * (vn * inv_kappa - (v1n if c == 0 else v2n))
                acc = (vn - vcol) * inv_h
                if gap <= 0.0:
                    # Contact closes: plastic impact of piston (m) and column (mcol), momentum conserved. Its
                    # pressure impulse rho L dv goes to the read-outs as a pulse of duration tau_c (below).
                    vp = (m * (v1n if c == 0 else v2n) + mcol * vn * inv_kappa) / mtot
                    if c == 0:
                        v1n = vp
                    else:
                        v2n = vp
                    dv = kappa * vp - vn
                    pulse_a += dv * inv_tau
                    pulse_t = tau_c
                    vn = kappa * vp
                    gap = 0.0
                    coupled = True
            else:
                acc = (vn - vcol) * inv_h
        # Chamber pressures at the new velocities, floored at the oil vapour pressure (cavitation).
        p1_old = p1
        p4_old = p4
        p1 = P1 - g1 * Ap * v1n
        p4 = P4 - g4 * Ap * v2n
        ps_old = ps
        ps = PS + gs * Ar * (v1n + v2n)
        if big:
            # Next quiet step: the one that changes the oil pressures by dp_tol and the column velocity by
            # dv_tol at the rates of this step, at most twice this step, within [h_nom, h_big].
            e = abs(p1 - p1_old) / dp_tol
            x = abs(p4 - p4_old) / dp_tol
            if x > e:
                e = x
            x = abs(ps - ps_old) / dp_tol
            if x > e:
                e = x
            x = abs(vn - vcol) / dv_tol
            if x > e:
                e = x
            x = 2.0 * (h if h > h_ad else h_ad)  # growth limit (h may have been cut to an interval end)
            h_ad = x if e * x < h else h / e
            if h_ad > h_big:
                h_ad = h_big
        if p1 < pmin:
            p1 = pmin
        if p4 < pmin:
            p4 = pmin
        if ps < pmin:
            ps = pmin
        # (5) Positions.
        v1 = v1n
        v2 = v2n
        y1 += h * v1
        y2 += h * v2
        vcol = vn
        if line_mode:
            # the charge's pressure from its content at the new volume (exact inverse of the material law)
            g = Ad * (l_ch - (y1 if c == 0 else y2))
            if g < 1e-6 * Ad * l_ch:
                g = 1e-6 * Ad * l_ch
            p_ch = pressure_for_content(ch_c + ch_g, g, (alpha_l * ch_c + ch_g) / (ch_c + ch_g), k_m, 0.0, patm,
                                        p_sep)
        if pulse_t > 0.0:
            # Impact pulse: the impulse of a plastic impact spread over tau_c (the compliance of the
            # incompletely filled cylinder), so the read-outs do not depend on the step (impulse kept).
            w = 1.0 if pulse_t >= h else pulse_t * inv_h
            p_in += rho_line * pulse_a * w
            acc += pulse_a * w
            pulse_t -= h
            if pulse_t <= 0.0:
                pulse_a = 0.0
        delivered += vn * A_pipe * h

        # Changeover logic (changeover.py).
        t += h
        if swinging:
            swing_t += h
            if swing_t >= t_swing * (1.0 - 1e-12):
                swinging = False
                c = 1 - c
                # The S-valve now joins the column to the other cylinder's concrete, in contact with its
                # piston: if the column moves back onto it (or the piston is faster), a plastic impact.
                vp = v1 if c == 0 else v2
                if line_mode:
                    # a fresh charge at atmospheric pressure: concrete and the fill voids' gas
                    g = Ad * (l_ch - (y1 if c == 0 else y2))
                    ch_c = (1.0 - alpha_v) * g
                    ch_g = alpha_v * g
                    p_ch = 0.0
                elif vcol * inv_kappa <= vp:
                    vp = (m * vp + mcol * vcol * inv_kappa) / mtot
                    if c == 0:
                        v1 = vp
                    else:
                        v2 = vp
                    pulse_a += (kappa * vp - vcol) * inv_tau
                    pulse_t = tau_c
                    vcol = kappa * vp
                    coupled = True
                else:
                    coupled = False
                gap = 0.0
                fine = t_fine
        elif (y1 if c == 0 else y2) >= y_trip - 1e-9:
            swinging = True
            swing_t = 0.0
            strokes += 1
            fine = t_fine
    vin_mean = vin_int / dt_s
    return ((y1, y2, v1, v2, z1, z2, p1, ps, p4, vcol, gap, c, coupled, swinging, swing_t, t, strokes, delivered,
             fine, pulse_a, pulse_t, ch_c, ch_g, p_ch, vin_mean), p_in, acc, h_ad, relief)


class Pump:
    """Two-cylinder concrete pump with S-valve changeover (paper section IV).

    Parameters
    ----------
    params : PumpParameters
    oil_flow_m3_s : float, optional
        Main pump oil flow, m3/s. Give this or ``stroke_frequency_hz``; default: the flow for
        ``params.stroke_frequency_hz``.
    stroke_frequency_hz : float, optional
        Target stroke frequency, strokes/s (one stroke = one delivery stroke of one piston = one pulse).
    into_line : bool
        False (default): the pump alone against the rigid column of eqs. (10)-(11), whatever the pump file's
        line.model (the paper's pump model: `advance` with a head). True: the delivery piston pushes a compressible
        charge into the compressible line, and the pump advances only through
        `boompump.pump.line.delivery.Delivery` (which passes the line's inlet to the kernel); `advance` refuses.
    """

    def __init__(self, params: PumpParameters, oil_flow_m3_s: float | None = None,
                 stroke_frequency_hz: float | None = None, into_line: bool = False):
        if oil_flow_m3_s is not None and stroke_frequency_hz is not None:
            raise InputError("give either oil_flow_m3_s or stroke_frequency_hz, not both")
        if oil_flow_m3_s is None:
            f = params.stroke_frequency_hz if stroke_frequency_hz is None else stroke_frequency_hz
            oil_flow_m3_s = oil_side.oil_flow_for_stroke_frequency(params, f)
        self.params = params
        self.oil_flow_m3_s = oil_side.check_oil_flow(params, oil_flow_m3_s)
        self.into_line = bool(into_line)
        p = params
        kappa = concrete_side.velocity_ratio(p)
        mcol = concrete_side.column_added_mass_kg(p)
        rho_o = p.oil_density_kg_m3
        # Constants of the hot loop, computed once, all floats (order as unpacked in `advance_kernel`).
        self._k = tuple(float(x) for x in (
            p.piston_area_m2, p.annulus_area_m2, p.delivery_area_m2, 2.0 * p.stroke_m, p.dead_volume_m3,
            p.bulk_modulus_pa, kappa, p.piston_mass_kg, mcol,
            p.piston_mass_kg * p.gravity_m_s2 * math.sin(math.radians(p.inclination_deg)),
            -p.atmospheric_pressure_pa + 2.3e3,  # oil vapour pressure (abs ~2.3 kPa), gauge
            p.relief_pressure_pa, oil_side.max_oil_flow_m3_s(p) / p.relief_override_pa, p.pipeline_length_m,
            0.0,  # y_lo: retracted end, the cylinder bottom (the refilling piston is driven home)
            p.stroke_m + p.end_clearance_m,  # y_hi: cushion at the delivery end
            p.stroke_m - p.sensor_offset_m,  # proximity sensor
            p.stroke_m - p.duct_port_m,  # duct ports open beyond this stroke
            p.pipe_area_m2,
            -p.atmospheric_pressure_pa + 2.3e3,  # concrete separates from the piston at its water's vapour pressure
            p.tank_pressure_pa,
            p.valve_cv_m2 * math.sqrt(2.0 / rho_o), p.duct_cv_m2 * math.sqrt(2.0 / rho_o),
            p.efflux_regularisation_pa ** 2, p.slave_leak_m3_s_pa,
            p.coulomb_n, p.static_n - p.coulomb_n, p.stribeck_velocity_m_s, p.sigma0_n_m, p.sigma1_n_s_m,
            p.sigma2_n_s_m, p.friction_k1_pa_m, p.friction_k2_pa_s_m2, p.yield_regularisation_m_s ** 2,
            p.concrete_density_kg_m3 * p.pipeline_length_m, p.cushion_stiffness_n_m, p.cushion_damping_n_s_m,
            p.swing_time_s, p.delivery_area_m2 * p.pipeline_length_m, p.piston_mass_kg + mcol,
            p.cushion_length_m, p.cushion_throttle_n_s2_m2, p.valve_closing_time_s, p.cushion_leak_damping_n_s_m,
            p.event_refinement_s, 1.0 / p.event_refinement_factor, p.impact_duration_s,
            p.slave_relief_pressure_pa, oil_side.max_oil_flow_m3_s(p) / p.slave_relief_override_pa,
            p.internal_step_s, p.max_internal_step_s, p.adaptive_pressure_change_pa, p.adaptive_velocity_change_m_s,
            p.concrete_density_kg_m3 * p.gravity_m_s2,
            1.0 if into_line else 0.0, p.air_fraction, p.fill_void_fraction, p.matrix_bulk_modulus_pa,
            p.stroke_m + p.end_clearance_m, p.atmospheric_pressure_pa,
        ))
        # The kernel's constants: the tuple for the pure-Python loop (its floats are the fastest to unpack
        # there), the same values as one float64 array for the numba-compiled kernel (an array argument is
        # typed in ~0.1 us, a 54-float tuple in ~1 us).
        self._kernel_k = np.array(self._k) if JIT_ACTIVE else self._k
        self.reset()
        if JIT_ACTIVE and not advance_kernel.signatures:
            # Compile (or load from numba's cache) now, once per process, rather than inside the first advance:
            # a side-effect-free call (the state is an immutable tuple, the result is dropped).
            advance_kernel(self._kernel_k, self._state, 1e-6, 0.0, self.oil_flow_m3_s, self._p_in, self._a_col,
                           self._h_ad, self._relief)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Piston 1 retracted and about to deliver, piston 2 extended; oil at tank pressure; column at rest."""
        p = self.params
        pt = p.tank_pressure_pa
        # y1, y2, v1, v2, z1, z2, p1, ps, p4, v_col, gap, connected, coupled, swinging, swing_t, t, strokes, delivered
        # (types fixed: floats, c and strokes int, coupled and swinging bool; the numba kernel is typed on them)
        # then the compressible line's charge of the connected cylinder (atmospheric volumes of its concrete and
        # of its fill voids' gas, m3; its pressure, Pa) and the mean line-inlet velocity of the last call (m/s)
        g = p.delivery_area_m2 * (p.stroke_m + p.end_clearance_m)
        self._state = (0.0, float(p.stroke_m), 0.0, 0.0, 0.0, 0.0, float(pt), float(pt), float(pt), 0.0, 0.0,
                       int(changeover.CYLINDER_1), True, False, 0.0, 0.0, 0, 0.0, 0.0, 0.0, 0.0,
                       float((1.0 - p.fill_void_fraction) * g), float(p.fill_void_fraction * g), 0.0, 0.0)
        self._a_col = 0.0
        self._p_in = 0.0
        self._h_ad = 0.0  # adaptive step (s) for the next quiet step; 0: start from the nominal step
        self._relief = False  # relief valve active in the last step

    def settle_charge(self, pressure_pa: float) -> None:
        """The connected cylinder's charge compressed to ``pressure_pa`` (gauge) at the piston's position, as a piston
        that holds a line at rest has it: its fill voids' gas isothermally, its concrete by the material law (the
        compressible line's start; no effect on the rigid column)."""
        p = self.params
        s = self._state
        y = s[0] if s[11] == changeover.CYLINDER_1 else s[1]
        g = p.delivery_area_m2 * (p.stroke_m + p.end_clearance_m - y)
        pa = p.atmospheric_pressure_pa
        pr = max(float(pressure_pa), 0.0)
        gas = s[22] * pa / (pa + pr)  # the voids' gas at pr, m3
        a = p.air_fraction
        vr = (1.0 - a) * (1.0 - pr / p.matrix_bulk_modulus_pa) + a * pa / (pa + pr)
        self._state = s[:21] + (float((g - gas) / vr), s[22], pr, s[24])

    def set_oil_flow(self, oil_flow_m3_s: float) -> None:
        """Change the main oil flow (validated)."""
        self.oil_flow_m3_s = oil_side.check_oil_flow(self.params, oil_flow_m3_s)

    # ------------------------------------------------------------------ stepping
    def advance(self, dt_s: float, head_m: float) -> None:
        """Advance the pump by dt_s seconds with the static head head_m (m, highest pipe point above the outlet).

        The interval is split into n = ceil(dt_s / internal_step_s) equal steps h. One step (all in Python floats,
        no allocation, no helper calls in the loop; the helpers in oil_side.py / pistons.py / concrete_side.py
        document the same formulas):

        1. Oil side, eq. (6)-(7): the orifice flows of each chamber (direction valve, relief, ducts, slave leak,
           slave pressure-limiting valve)
           at the current pressures with their self-derivative d = -dQ/dP; the chamber step
           P' = P + g (F - A v'),  g = h k / (1 + h k d),  k = beta / V(y),
           is linearly implicit in P and fully implicit in the volume change A v' (the stiff oil-spring modes).
        2. LuGre bristles advanced exactly at the current velocity (pistons.lugre_step).
        3. Pistons, eq. (8): both new velocities from one 2 x 2 linear system (the pistons are coupled through
           the slave pressure P_s), implicit in the oil springs, the LuGre damping sigma1 + sigma2, the line
           friction slope, the end-of-stroke cushions and, for the connected piston in contact with the column,
           the column's added mass rho L A_d kappa (N, kg, m/s).
        4. Column / piston contact: if the contact pressure would fall below the concrete's vapour pressure the
           column separates; its gap (m, along the cylinder) is integrated and the contact closes, with a
           momentum-conserving (plastic) impact, when the gap returns to zero.
        5. Positions y' = y + h v' (implicit Euler overall: unconditionally stable for the stiff modes),
           then the changeover logic.
        """
        if self.into_line:
            raise RuntimeError("a pump built with into_line=True advances through boompump.pump.line.delivery.Delivery")
        if JIT_ACTIVE:  # numba would compile another version for a Python int (int64)
            dt_s, head_m = float(dt_s), float(head_m)
        self._state, self._p_in, self._a_col, self._h_ad, self._relief = advance_kernel(
            self._kernel_k, self._state, dt_s, head_m, self.oil_flow_m3_s, self._p_in, self._a_col, self._h_ad,
            self._relief)

    # ------------------------------------------------------------------ read-outs
    def time_s(self) -> float:
        return self._state[15]

    def inlet_pressure_pa(self) -> float:
        """Pipeline inlet pressure, gauge Pa (rho g h + line friction + column inertia; the separation pressure
        while the column is separated from the piston), over the last internal step."""
        return self._p_in

    def concrete_flow_m3_s(self) -> float:
        """Concrete flow into the pipeline, m3/s (Q = y' A_delivery eta of the connected piston in contact)."""
        return self._state[9] * self.params.pipe_area_m2

    def concrete_velocity_m_s(self) -> float:
        """Mean concrete velocity in the pipe, m/s."""
        return self._state[9]

    def concrete_acceleration_m_s2(self) -> float:
        """Concrete acceleration in the pipe over the last internal step, m/s2."""
        return self._a_col

    def chamber_pressures_pa(self) -> tuple[float, float, float, float]:
        """Oil pressures (gauge Pa) of C1, C2, C3, C4; C2 and C3 are one slave node, so P2 == P3."""
        s = self._state
        return (s[6], s[7], s[7], s[8])

    def piston_positions_m(self) -> tuple[float, float]:
        """Piston strokes y1, y2 (m; 0 retracted, stroke_m at the end of delivery)."""
        return (self._state[0], self._state[1])

    def piston_velocities_m_s(self) -> tuple[float, float]:
        return (self._state[2], self._state[3])

    def column_gap_m(self) -> float:
        """Gap between the connected piston's face and the concrete column, m along the cylinder (0 in contact)."""
        return self._state[10]

    def column_in_contact(self) -> bool:
        return self._state[12]

    def s_valve_state(self) -> int:
        """changeover.CYLINDER_1, changeover.CYLINDER_2 or changeover.SWINGING."""
        return changeover.SWINGING if self._state[13] else self._state[11]

    def stroke_count(self) -> int:
        """Number of delivery strokes completed (counted when the end-of-stroke sensor trips)."""
        return self._state[16]

    def delivered_volume_m3(self) -> float:
        """Concrete volume delivered into the pipeline since reset, m3."""
        return self._state[17]
