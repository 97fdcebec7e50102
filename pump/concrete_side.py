"""Concrete side ("CLS", paper section IV): delivery and refill pressures, output flow, pipeline inlet pressure.

- The delivering cylinder is connected by the S-valve to the pipeline and sees its inlet pressure; the refilling
  one is at atmospheric pressure (gauge 0).
- Output flow Q = y' A_delivery eta (eta: replenishment coefficient); the concrete velocity in the pipe is
  v = Q / A_pipe = kappa y' with kappa = eta A_delivery / A_pipe.
- Inlet pressure (gauge, Pa):  P_in = rho g h + L (k1 s(v) + k2 v) + rho L dv/dt
  with h the highest point of the pipeline above the pump outlet (the paper's input h), L the pipeline length, the
  lubrication-layer (Bingham-type, Kaplan 2005) friction law dp/L = k1 + k2 v, and the inertia of the column.
  s(v) = v / sqrt(v^2 + v_eps^2) regularises the yield term so that it vanishes at rest: a column at rest holds
  exactly the hydrostatic rho g h.
- Because the column moves with the connected piston, its inertia rho L A_delivery kappa is an added mass on
  that piston (`column_added_mass_kg`), treated exactly in the piston equation rather than through dv/dt.
- Contact (model.py): the concrete cannot pull on the piston beyond its water's vapour pressure (~1 bar below
  atmospheric). When the contact pressure would fall below that, the column separates and moves on its own,
  rho L dv/dt = P_sep - rho g h - L (k1 s(v) + k2 v); the gap (m along the cylinder, d gap/dt = v / kappa - y')
  is integrated, and when it closes the piston and column meet in a plastic, momentum-conserving impact. The
  impact's pressure impulse rho L dv (Pa s) is reported in the inlet pressure and acceleration read-outs spread
  over impact_duration_s (5 ms: the compliance of the incompletely filled cylinder), not over one step.
"""

from __future__ import annotations

import math


def friction_gradient_pa_m(v_m_s: float, k1_pa_m: float, k2_pa_s_m2: float, v_eps_m_s: float) -> float:
    """Line friction pressure gradient dp/L, Pa/m, of the lubrication-layer law (signed with v)."""
    return k1_pa_m * v_m_s / math.sqrt(v_m_s * v_m_s + v_eps_m_s * v_eps_m_s) + k2_pa_s_m2 * v_m_s


def friction_gradient_slope(v_m_s: float, k1_pa_m: float, k2_pa_s_m2: float, v_eps_m_s: float) -> float:
    """d(dp/L)/dv, Pa s/m2 (>= 0), used for the implicit piston velocity update."""
    s = v_m_s * v_m_s + v_eps_m_s * v_eps_m_s
    return k1_pa_m * v_eps_m_s * v_eps_m_s / (s * math.sqrt(s)) + k2_pa_s_m2


def velocity_ratio(params) -> float:
    """kappa = v_pipe / y' = eta A_delivery / A_pipe."""
    return params.replenishment * params.delivery_area_m2 / params.pipe_area_m2


def column_added_mass_kg(params) -> float:
    """Added mass of the concrete column on the connected piston, kg: rho L A_delivery kappa."""
    return params.concrete_density_kg_m3 * params.pipeline_length_m * params.delivery_area_m2 * velocity_ratio(params)


def static_head_pa(params, head_m: float) -> float:
    """rho g h, Pa."""
    return params.concrete_density_kg_m3 * params.gravity_m_s2 * head_m


def inlet_pressure_pa(params, head_m: float, v_m_s: float, a_m_s2: float) -> float:
    """Pipeline inlet pressure (gauge, Pa) for concrete velocity v and acceleration a in the pipe."""
    L = params.pipeline_length_m
    grad = friction_gradient_pa_m(v_m_s, params.friction_k1_pa_m, params.friction_k2_pa_s_m2,
                                  params.yield_regularisation_m_s)
    return static_head_pa(params, head_m) + L * grad + params.concrete_density_kg_m3 * L * a_m_s2
