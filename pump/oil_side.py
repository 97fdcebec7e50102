"""Oil side of the pumping unit (paper section IV, Fig. 5-6): chambers, efflux, slave circuit, ducts, kinematics.

Layout (piston-side drive, "high-pressure" mode). Drive cylinders B (piston 1) and C (piston 2) are differential
cylinders; y = 0 is the retracted end, y = stroke at the end of a delivery stroke (extension pushes concrete).

- C1 / C4: piston-side chambers of B / C (area A_p). The direction valve feeds the main pump flow into the
  piston side of the delivering cylinder and drains the other piston side to tank through an orifice (eq. 7).
  In neutral (while the S-valve swings) both are blocked and the pump is unloaded.
- C2 + C3: rod-side chambers (area A_r) joined by the slave circuit (D); as one piston extends, its rod-side oil
  drives the other one back. The slave line is short and wide, so C2 and C3 form one pressure node P_s
  (its drop is neglected); it leaks to tank across the piston seals (laminar).
- Ducts (A) with check valves: a bypass from C1 (C4) into the slave node, open over the last `duct_port_m` of
  the delivery stroke, only towards the slave side. It brakes the end of the stroke and refills the slave circuit
  (what the seals leaked), so the pistons stay synchronised.
- Slave pressure-limiting valve: passes G_s (P_s - P_set,s) from the slave node to tank above its setting
  (`slave_relief_pressure_pa`, G_s = q_max / `slave_relief_override_pa`); with the ducts (in) it keeps the slave
  circuit's oil content, hence its pressure and the stroke rhythm, at a periodic steady state (docs/pump.md).
- The main relief valve caps the drive pressure at `relief_pressure_pa` (the 85 bar concrete rating): it passes
  G (P - P_set) to tank above the setting, G = q_max / override, so it passes the whole maximum pump flow at
  setting + override and more when a piston is pushed back into its drive chamber (`relief_flow`).
- End of stroke (model.py): stops at y = 0 and y = stroke + end_clearance are stiff spring-dampers (cushion
  stiffness / damping), and retracting into the last `cushion_length_m` the piston-side outflow passes the
  cushion spear's throttle, a damping force -c_z y' (N) that softens the interlock stop of the slave circuit.

Chamber pressure, eq. (6): dP/dt = beta / V(y) * (Q_in - Q_out - dV/dt), V = A y + V_dead (gauge pressures, Pa).
Efflux, eq. (7): Q = Cv sqrt(2 |dP| / rho) sign(dP), regularised (see `efflux`).
"""

from __future__ import annotations

import math

from boompump.errors import InputError


def efflux(dp_pa: float, cv_m2: float, rho_kg_m3: float, p_reg_pa: float) -> tuple[float, float]:
    """Regularised efflux law, eq. (7): flow and its derivative with respect to the pressure drop.

    Q = Cv sqrt(2/rho) dP / (dP^2 + p_reg^2)^(1/4): equal to eq. (7) for |dP| >> p_reg, linear (laminar) with
    finite slope Cv sqrt(2/rho) / sqrt(p_reg) at dP = 0, so the ODE right-hand side stays smooth.

    Returns
    -------
    (q_m3_s, dq_ddp) : flow in m3/s (positive from high to low), derivative in m3/(s Pa) (>= 0).
    """
    c = cv_m2 * math.sqrt(2.0 / rho_kg_m3)
    s = dp_pa * dp_pa + p_reg_pa * p_reg_pa
    r = math.sqrt(math.sqrt(s))  # s^(1/4)
    q = c * dp_pa / r
    dq = c * (0.5 * dp_pa * dp_pa + p_reg_pa * p_reg_pa) / (s * r)
    return q, dq


def chamber_step(p_pa: float, f_m3_s: float, d_m3_s_pa: float, volume_m3: float, beta_pa: float, h_s: float) -> float:
    """One linearly implicit Euler step of eq. (6) for one chamber.

    ``f`` is the net inflow minus dV/dt at the current state, ``d = -df/dP`` (>= 0) its self-derivative
    from the orifices connected to the chamber; the step P + h k f / (1 + h k d), k = beta / V, is
    unconditionally stable for the chamber's own (stiff) orifice modes.
    """
    k = beta_pa / volume_m3
    return p_pa + h_s * k * f_m3_s / (1.0 + h_s * k * d_m3_s_pa)


def relief_flow(p_pa: float, setting_pa: float, conductance_m3_s_pa: float) -> tuple[float, float]:
    """Flow through the main relief valve to tank, m3/s, and its derivative, m3/(s Pa): G (P - P_set) above the
    setting, 0 below (the model's law; G = q_max / override)."""
    if p_pa <= setting_pa:
        return 0.0, 0.0
    return conductance_m3_s_pa * (p_pa - setting_pa), conductance_m3_s_pa


def relief_bypass(p_pa: float, flow_m3_s: float, setting_pa: float, override_pa: float) -> tuple[float, float]:
    """Former relief law (kept for reference, not used by the model): the bypassed flow is capped at the pump flow,
    so a piston pushed back into its drive chamber could raise the pressure without limit; see `relief_flow`."""
    x = (p_pa - setting_pa) / override_pa
    if x <= 0.0:
        return 0.0, 0.0
    if x >= 1.0:
        return flow_m3_s, 0.0
    return flow_m3_s * x, flow_m3_s / override_pa


# --- Stroke kinematics (used for the inputs and by the tests) -------------------------------------------------
#
# Stroke frequency f (Hz) = delivery strokes per second, all pistons together: each piston's delivery stroke is
# one stroke = one pumping pulse into the pipe (a full cycle of both pistons is two strokes). A stroke lasts the
# time to feed the drive chamber, A_p L / Q_oil, plus the changeover (S-valve swing) during which the pump is
# unloaded: 1/f = A_p L / Q_oil + t_swing.


def stroke_frequency_for_oil_flow(params, oil_flow_m3_s: float) -> float:
    """Kinematic stroke frequency, Hz, for a main oil flow in m3/s (0 for zero flow)."""
    if oil_flow_m3_s <= 0.0:
        return 0.0
    return 1.0 / (params.piston_area_m2 * params.stroke_m / oil_flow_m3_s + params.swing_time_s)


def max_stroke_frequency_hz(params) -> float:
    """Stroke frequency at which the theoretical output (eta = 1) is max_output_m3_per_h."""
    stroke_volume = params.delivery_area_m2 * params.stroke_m
    return params.max_output_m3_per_h / 3600.0 / stroke_volume


def max_oil_flow_m3_s(params) -> float:
    """Main pump flow that gives the maximum stroke frequency, m3/s."""
    return params.piston_area_m2 * params.stroke_m / (1.0 / max_stroke_frequency_hz(params) - params.swing_time_s)


def oil_flow_for_stroke_frequency(params, f_hz: float) -> float:
    """Main oil flow, m3/s, that gives the stroke frequency ``f_hz`` (strokes/s, see above).

    Raises InputError for a frequency that is not finite, not positive, or beyond what the maximum oil flow gives.
    """
    if not math.isfinite(f_hz) or f_hz <= 0.0:
        raise InputError(f"stroke frequency must be a positive number of Hz, got {f_hz}")
    f_max = max_stroke_frequency_hz(params)
    if f_hz > f_max * (1.0 + 1e-12):
        raise InputError(f"stroke frequency {f_hz:g} Hz is beyond the pump's maximum {f_max:.3f} Hz at maximum oil flow")
    return params.piston_area_m2 * params.stroke_m / (1.0 / f_hz - params.swing_time_s)


def check_oil_flow(params, oil_flow_m3_s: float) -> float:
    """Validate a main oil flow, m3/s: finite, >= 0 and not above the maximum."""
    if not math.isfinite(oil_flow_m3_s) or oil_flow_m3_s < 0.0:
        raise InputError(f"oil flow must be a finite number of m3/s >= 0, got {oil_flow_m3_s}")
    q_max = max_oil_flow_m3_s(params)
    if oil_flow_m3_s > q_max * (1.0 + 1e-9):
        raise InputError(f"oil flow {oil_flow_m3_s:g} m3/s is above the pump's maximum {q_max:.5f} m3/s")
    return float(oil_flow_m3_s)
