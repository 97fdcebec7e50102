"""The pump as one physics object: `Pump(params, oil_flow_m3_s=None, stroke_frequency_hz=None)`.

State: piston positions and velocities y1, y2, v1, v2 (m, m/s), LuGre bristle states z1, z2 (m), chamber pressures
P1 (C1), Ps (C2 + C3, slave node), P4 (C4) (gauge Pa), the S-valve/direction-valve state and its swing timer.

Integration (see docs/pump.md): each `advance(dt)` is split into n = ceil(dt / internal_step_s) equal steps h.
Per step: (1) chamber pressures by a linearly implicit Euler step of eq. (6) (stable for the stiff orifice modes),
(2) LuGre bristles advanced exactly at the current velocity, (3) piston velocities by a linearly implicit step of
eq. (8) using the new pressures (implicit in the line-friction and LuGre damping terms), (4) positions with the new
velocities (symplectic Euler for the oil-spring / mass modes), (5) end stops and the changeover logic.
The hot loop uses Python floats only and allocates nothing but the small tuples of the helper calls.
"""

from __future__ import annotations

import math

from boompump.errors import InputError
from boompump.pump import changeover, concrete_side, oil_side, pistons
from boompump.pump.config import PumpParameters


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
    """

    def __init__(self, params: PumpParameters, oil_flow_m3_s: float | None = None,
                 stroke_frequency_hz: float | None = None):
        if oil_flow_m3_s is not None and stroke_frequency_hz is not None:
            raise InputError("give either oil_flow_m3_s or stroke_frequency_hz, not both")
        if oil_flow_m3_s is None:
            f = params.stroke_frequency_hz if stroke_frequency_hz is None else stroke_frequency_hz
            oil_flow_m3_s = oil_side.oil_flow_for_stroke_frequency(params, f)
        self.params = params
        self.oil_flow_m3_s = oil_side.check_oil_flow(params, oil_flow_m3_s)
        p = params
        # Constants of the hot loop, computed once.
        self._Ap = p.piston_area_m2
        self._Ar = p.annulus_area_m2
        self._Ad = p.delivery_area_m2
        self._L = p.stroke_m
        self._Vd = p.dead_volume_m3
        self._beta = p.bulk_modulus_pa
        self._kappa = concrete_side.velocity_ratio(p)
        self._m = p.piston_mass_kg
        self._m_col = concrete_side.column_added_mass_kg(p)
        self._gravity_force = p.piston_mass_kg * p.gravity_m_s2 * math.sin(math.radians(p.inclination_deg))
        self._p_min = -p.atmospheric_pressure_pa + 2.3e3  # oil vapour pressure (abs ~2.3 kPa)
        self._p_relief = p.relief_pressure_pa
        self._line_L = p.pipeline_length_m
        self._y_lo = 0.0  # retracted end: the cylinder bottom (the refilling piston is driven home)
        self._y_hi = p.stroke_m + p.end_clearance_m
        self._y_trip = p.stroke_m - p.sensor_offset_m
        self._y_duct = p.stroke_m - p.duct_port_m
        self._A_pipe = p.pipe_area_m2
        # Concrete separates from the piston face at (absolute) vapour pressure of its water, ~2.3 kPa.
        self._p_sep = -p.atmospheric_pressure_pa + 2.3e3
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Piston 1 retracted and about to deliver, piston 2 extended; oil at tank pressure; column at rest."""
        p = self.params
        self._y = [0.0, p.stroke_m]
        self._v = [0.0, 0.0]
        self._z = [0.0, 0.0]
        pt = p.tank_pressure_pa
        self._p1, self._ps, self._p4 = pt, pt, pt
        self._connected = changeover.CYLINDER_1
        self._swinging = False
        self._swing_t = 0.0
        self._t = 0.0
        self._strokes = 0
        self._delivered = 0.0
        self._v_col = 0.0
        self._a_col = 0.0
        self._coupled = True
        self._p_in = 0.0

    def set_oil_flow(self, oil_flow_m3_s: float) -> None:
        """Change the main oil flow (validated)."""
        self.oil_flow_m3_s = oil_side.check_oil_flow(self.params, oil_flow_m3_s)

    # ------------------------------------------------------------------ stepping
    def advance(self, dt_s: float, head_m: float) -> None:
        """Advance the pump by dt_s seconds with the static head head_m (m, highest pipe point above the outlet)."""
        n = int(math.ceil(dt_s / self.params.internal_step_s - 1e-9))
        if n < 1:
            n = 1
        h = dt_s / n
        for _ in range(n):
            self._step(h, head_m)

    def _step(self, h: float, head_m: float) -> None:
        p = self.params
        Ap, Ar, L = self._Ap, self._Ar, self._L
        rho_o, preg = p.oil_density_kg_m3, p.efflux_regularisation_pa
        pt = p.tank_pressure_pa
        y1, y2 = self._y
        v1, v2 = self._v
        p1, ps, p4 = self._p1, self._ps, self._p4
        c = self._connected
        q = self.oil_flow_m3_s

        # (1) Oil side, eq. (6)-(7): net inflow f and self-derivative d of each chamber.
        f1 = -Ap * v1
        f4 = -Ap * v2
        fs = Ar * (v1 + v2) - p.slave_leak_m3_s_pa * (ps - pt)
        d1 = d4 = 0.0
        ds = p.slave_leak_m3_s_pa
        # Direction valve: supply into the piston side of the connected cylinder (blocked while the S-valve
        # swings: the pump is unloaded), drain of the other piston side to tank (always open).
        if c == 0:
            if not self._swinging:
                qr, dqr = oil_side.relief_bypass(p1, q, self._p_relief, p.relief_override_pa)
                f1 += q - qr
                d1 += dqr
            qo, dqo = oil_side.efflux(p4 - pt, p.valve_cv_m2, rho_o, preg)
            f4 -= qo
            d4 += dqo
        else:
            if not self._swinging:
                qr, dqr = oil_side.relief_bypass(p4, q, self._p_relief, p.relief_override_pa)
                f4 += q - qr
                d4 += dqr
            qo, dqo = oil_side.efflux(p1 - pt, p.valve_cv_m2, rho_o, preg)
            f1 -= qo
            d1 += dqo
        # Ducts (A): check valves from the piston side into the slave node, open near the delivery end.
        if y1 > self._y_duct and p1 > ps:
            qd, dqd = oil_side.efflux(p1 - ps, p.duct_cv_m2, rho_o, preg)
            f1 -= qd
            d1 += dqd
            fs += qd
            ds += dqd
        if y2 > self._y_duct and p4 > ps:
            qd, dqd = oil_side.efflux(p4 - ps, p.duct_cv_m2, rho_o, preg)
            f4 -= qd
            d4 += dqd
            fs += qd
            ds += dqd
        beta, Vd = self._beta, self._Vd
        p1 = oil_side.chamber_step(p1, f1, d1, Ap * y1 + Vd, beta, h)
        p4 = oil_side.chamber_step(p4, f4, d4, Ap * y2 + Vd, beta, h)
        ps = oil_side.chamber_step(ps, fs, ds, Ar * (2.0 * L - y1 - y2) + 2.0 * Vd, beta, h)
        pmin = self._p_min
        if p1 < pmin:
            p1 = pmin
        if p4 < pmin:
            p4 = pmin
        if ps < pmin:
            ps = pmin

        # (2)-(3) Pistons, eq. (8) with LuGre and, for the connected piston, the pipe column.
        fc, fs_n, vs = p.coulomb_n, p.static_n, p.stribeck_velocity_m_s
        s0, s1, s2 = p.sigma0_n_m, p.sigma1_n_s_m, p.sigma2_n_s_m
        z1, ff1 = pistons.lugre_step(self._z[0], v1, h, fc, fs_n, vs, s0, s1, s2)
        z2, ff2 = pistons.lugre_step(self._z[1], v2, h, fc, fs_n, vs, s0, s1, s2)
        grav = self._gravity_force
        force1 = p1 * Ap - ps * Ar - ff1 + grav
        force2 = p4 * Ap - ps * Ar - ff2 + grav
        damp = s1 + s2  # LuGre damping slope, treated implicitly
        kappa = self._kappa
        vc_old = v1 if c == 0 else v2
        k1, k2, veps = p.friction_k1_pa_m, p.friction_k2_pa_s_m2, p.yield_regularisation_m_s
        line = self._line_L
        rho_c = p.concrete_density_kg_m3
        rho_g_h = rho_c * p.gravity_m_s2 * head_m
        m, Ad = self._m, self._Ad
        v_col = self._v_col
        # Refilling piston: concrete at atmospheric pressure.
        if c == 0:
            v2 = v2 + h * force2 / (m + h * damp)
            force_c = force1
        else:
            v1 = v1 + h * force1 / (m + h * damp)
            force_c = force2
        coupled = self._coupled
        if coupled:
            # Column moves with the connected piston: its inertia is an added mass (concrete_side.py).
            vcol = kappa * vc_old
            grad = concrete_side.friction_gradient_pa_m(vcol, k1, k2, veps)
            slope = concrete_side.friction_gradient_slope(vcol, k1, k2, veps)
            col_force = Ad * (rho_g_h + line * grad)
            col_damp = Ad * line * slope * kappa
            vc_new = vc_old + h * (force_c - col_force) / (m + self._m_col + h * (damp + col_damp))
            v_col = kappa * vc_new
            p_in = rho_g_h + line * (grad + slope * (v_col - vcol)) + rho_c * line * (v_col - kappa * vc_old) / h
            if p_in < self._p_sep:
                coupled = False  # the piston brakes faster than the column: the column separates from it
        if not coupled:
            p_in = self._p_sep
            vc_new = vc_old + h * (force_c - Ad * p_in) / (m + h * damp)
            grad = concrete_side.friction_gradient_pa_m(self._v_col, k1, k2, veps)
            slope = concrete_side.friction_gradient_slope(self._v_col, k1, k2, veps)
            v_col = self._v_col + h * (p_in - rho_g_h - line * grad) / (rho_c * line + h * line * slope)
            if kappa * vc_new >= v_col:
                coupled = True  # the piston has caught up with the column (the small gap is neglected)
                v_col = kappa * vc_new
        if c == 0:
            v1 = vc_new
        else:
            v2 = vc_new

        # (4) Positions, (5) end stops (inelastic cushions at the cylinder ends).
        y1 += h * v1
        y2 += h * v2
        if y1 < self._y_lo:
            y1 = self._y_lo
            if v1 < 0.0:
                v1 = 0.0
        elif y1 > self._y_hi:
            y1 = self._y_hi
            if v1 > 0.0:
                v1 = 0.0
        if y2 < self._y_lo:
            y2 = self._y_lo
            if v2 < 0.0:
                v2 = 0.0
        elif y2 > self._y_hi:
            y2 = self._y_hi
            if v2 > 0.0:
                v2 = 0.0
        if coupled:
            # Consistent with the end stops: the column moves with the (possibly stopped) piston.
            v_col = kappa * (v1 if c == 0 else v2)
            p_in = (rho_g_h + line * concrete_side.friction_gradient_pa_m(v_col, k1, k2, veps)
                    + rho_c * line * (v_col - self._v_col) / h)

        # Concrete side read-outs.
        self._a_col = (v_col - self._v_col) / h
        self._v_col = v_col
        self._coupled = coupled
        self._p_in = p_in
        self._delivered += v_col * self._A_pipe * h

        # Changeover logic.
        self._t += h
        if self._swinging:
            self._swing_t += h
            if self._swing_t >= p.swing_time_s:
                self._swinging = False
                self._connected = 1 - c
        elif (y1 if c == 0 else y2) >= self._y_trip:
            self._swinging = True
            self._swing_t = 0.0
            self._strokes += 1

        self._y[0], self._y[1] = y1, y2
        self._v[0], self._v[1] = v1, v2
        self._z[0], self._z[1] = z1, z2
        self._p1, self._ps, self._p4 = p1, ps, p4

    # ------------------------------------------------------------------ read-outs
    def time_s(self) -> float:
        return self._t

    def inlet_pressure_pa(self) -> float:
        """Pipeline inlet pressure, gauge Pa (rho g h + line friction + column inertia)."""
        return self._p_in

    def concrete_flow_m3_s(self) -> float:
        """Concrete flow into the pipeline, m3/s (Q = y' A_delivery eta of the connected piston)."""
        return self._v_col * self.params.pipe_area_m2

    def concrete_velocity_m_s(self) -> float:
        """Mean concrete velocity in the pipe, m/s."""
        return self._v_col

    def concrete_acceleration_m_s2(self) -> float:
        """Concrete acceleration in the pipe over the last internal step, m/s2."""
        return self._a_col

    def chamber_pressures_pa(self) -> tuple[float, float, float, float]:
        """Oil pressures (gauge Pa) of C1, C2, C3, C4; C2 and C3 are one slave node, so P2 == P3."""
        return (self._p1, self._ps, self._ps, self._p4)

    def piston_positions_m(self) -> tuple[float, float]:
        """Piston strokes y1, y2 (m; 0 retracted, stroke_m at the end of delivery)."""
        return (self._y[0], self._y[1])

    def piston_velocities_m_s(self) -> tuple[float, float]:
        return (self._v[0], self._v[1])

    def s_valve_state(self) -> int:
        """changeover.CYLINDER_1, changeover.CYLINDER_2 or changeover.SWINGING."""
        return changeover.SWINGING if self._swinging else self._connected

    def stroke_count(self) -> int:
        """Number of delivery strokes completed (counted when the end-of-stroke sensor trips)."""
        return self._strokes

    def delivered_volume_m3(self) -> float:
        """Concrete volume delivered into the pipeline since reset, m3."""
        return self._delivered
