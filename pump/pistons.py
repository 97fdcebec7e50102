"""Pistons (paper eq. 8) with LuGre friction (Canudas de Wit, Olsson, Astrom, Lischinsky 1995).

Eq. (8), per piston i (y along the delivery direction, m):
    m_i y_i'' = P_drive A_p - P_slave A_r - P_cls A_delivery - F_LuGre(y_i', z_i) + m g sin(alpha)
For the piston connected to the pipe the concrete pressure P_cls includes the inertia of the concrete column
(see concrete_side.py), which appears as an added mass on the left-hand side.

LuGre: dz/dt = v - sigma0 |v| z / g(v),  g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2),
       F = sigma0 z + sigma1 dz/dt + sigma2 v   (N).
The bristle equation is linear in z for a given v, so it is advanced exactly over a step (`lugre_step`): no
stiffness limit from the fast bristle relaxation sigma0 |v| / g.

End-of-stroke forces added to eq. (8) in model.py (N): beyond a stop, k_s delta - c_s y' (cushion spring-damper,
delta the penetration); retracting within cushion_length_m of the cap end, -c_z y' (cushion throttle).
Pump.advance inlines these formulas (same equations) for speed.
"""

from __future__ import annotations

import math


def lugre_step(z_m: float, v_m_s: float, h_s: float, fc_n: float, fs_n: float, vs_m_s: float,
               sigma0: float, sigma1: float, sigma2: float) -> tuple[float, float]:
    """Advance the LuGre bristle state over h at constant velocity v; returns (z_new in m, friction force in N).

    The force opposes positive v (it enters eq. 8 with a minus sign).
    """
    x = v_m_s / vs_m_s
    g = fc_n + (fs_n - fc_n) * math.exp(-x * x)
    rate = sigma0 * abs(v_m_s) / g  # 1/s
    rh = rate * h_s
    if rh < 1e-9:
        z_new = z_m + v_m_s * h_s
    else:
        e = math.exp(-rh)
        z_new = z_m * e + v_m_s / rate * (1.0 - e)
    zdot = (z_new - z_m) / h_s
    return z_new, sigma0 * z_new + sigma1 * zdot + sigma2 * v_m_s


def lugre_steady_force(v_m_s: float, fc_n: float, fs_n: float, vs_m_s: float, sigma2: float) -> float:
    """Steady-state LuGre friction at constant velocity, N: g(v) sign(v) + sigma2 v."""
    if v_m_s == 0.0:
        return 0.0
    x = v_m_s / vs_m_s
    g = fc_n + (fs_n - fc_n) * math.exp(-x * x)
    return math.copysign(g, v_m_s) + sigma2 * v_m_s
