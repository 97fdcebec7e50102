"""Material law of the compressible concrete line: air + concrete matrix + elastic steel wall, and the charge
compression of a delivery cylinder.

A mass of fresh concrete occupies, per unit of its volume at atmospheric pressure (gauge p = 0),
    V(p) / V0 = (1 - alpha0) (1 - p / K_m) + alpha0 p_atm / (p_atm + p)
- alpha0: volume fraction of air at atmospheric pressure (entrapped air, plus any voids counted as air),
  compressed isothermally (air volume proportional to p_atm / p_abs; a pressure wave of a few Hz in a
  suspension of sub-millimetre bubbles is isothermal: the bubbles exchange heat with the paste within
  milliseconds). Default 2 %: ACI 211.1 (Table 6.3.3) gives 3 / 2.5 / 2 / 1.5 / 1 % entrapped air for non-air-
  entrained concrete with 9.5 / 12.5 / 19 / 25 / 37.5 mm maximum aggregate; pumped concrete uses 16-32 mm in a DN125
  line, so 1.5-2.5 %; air-entrained mixes carry 4-7 %. The brief's range 1-5 % is accepted.
- K_m: bulk modulus of the air-free concrete (water + cement + aggregate). Fresh concrete is a suspension of
  grains in water, so its modulus is the Reuss / Wood (1930) average 1 / K_m = phi_w / K_w + (1 - phi_w) / K_s:
  water K_w = 2.2 GPa, phi_w = 0.16-0.22 (160-220 L of water per m3), grains K_s = 37 GPa (quartz) to 70 GPa
  (limestone): K_m = 8.3-11.8 GPa; default 1.0e10 Pa (phi_w = 0.18, K_s = 40 GPa: 9.8 GPa). A cement paste alone
  (w/c 0.5, 60 % water by volume) gives 3.6 GPa, water 2.2 GPa, so 2-12 GPa spans paste to lean concrete.
- The pipe wall (thin-walled steel tube, free ends): the area grows by dA / A = p D / (E e), i.e.
  1 / K_wall = D / (E e) with D the inner diameter, e the wall thickness (4.5 mm, the usual wall of boom
  lines), E = 210 GPa (steel): 1.32e-10 1/Pa, K_wall = 7.6 GPa for DN125.
Effective modulus for waves in the pipe (Korteweg): 1 / K_eff = -(1/V) dV/dp + (1/A) dA/dp, density
rho(p) = rho0 V0 / V(p) (rho0 the density at atmospheric pressure, the pump's concrete_density_kg_m3), wave speed
c = sqrt(K_eff / rho). Defaults, DN125, c in m/s at 0 / 2 / 10 / 50 / 85 bar: no air 1339 at every pressure
(K_eff 4.3 GPa); 1 % air 65 / 190 / 620 / 1232 / 1294; 2 % 46 / 134 / 460 / 1145 / 1252; 5 % 29 / 83 / 294 / 952 /
1140 (`wave_speed_m_s`).

The scalar functions are numba-compiled when numba is present (`boompump.pump._jit`), as the line's kernel
calls them; the public functions below are plain Python wrappers with documented arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from boompump.errors import InputError
from boompump.pump._jit import njit

P_ATM_PA = 101325.0
MATRIX_BULK_MODULUS_PA = 1.0e10  # Reuss / Wood average, see the module docstring
STEEL_MODULUS_PA = 210.0e9
WALL_THICKNESS_M = 4.5e-3
VAPOUR_PRESSURE_ABS_PA = 2.3e3  # water at ~20 C, as pump/model.py's separation pressure


@dataclass(frozen=True)
class LineProperties:
    """Properties of the compressible line that `PumpParameters` does not hold (SI units, documented above).

    air_fraction: alpha0, air (+ voids) volume fraction at atmospheric pressure; matrix_bulk_modulus_pa: K_m of the
    air-free concrete; wall_modulus_pa and wall_thickness_m: the steel pipe (math.inf modulus: a rigid wall);
    cells: finite-volume cells along the line; courant: the sub-steps' fraction of the explicit stability limit;
    viscosity_linear, viscosity_quadratic: c_l, c_q of the limited shock viscosity (`kernel.shock_viscosity`; 0, 0:
    none); outlet_pressure_pa:
    gauge pressure at the outlet (0: atmosphere); vapour_pressure_abs_pa: floor of the absolute pressure (below it
    the column separates: the cell holds a void at that pressure); static_yield_gradient_pa_m: the pressure gradient
    a column at rest holds before it moves, 2 tau_0 / R of the concrete's (bulk, plug) yield stress (0: none; the
    flowing law k1 + k2 v applies once it moves).
    """

    air_fraction: float = 0.02
    matrix_bulk_modulus_pa: float = MATRIX_BULK_MODULUS_PA
    wall_modulus_pa: float = STEEL_MODULUS_PA
    wall_thickness_m: float = WALL_THICKNESS_M
    cells: int = 40
    courant: float = 0.9
    viscosity_linear: float = 1.0
    viscosity_quadratic: float = 1.0
    outlet_pressure_pa: float = 0.0
    vapour_pressure_abs_pa: float = VAPOUR_PRESSURE_ABS_PA
    static_yield_gradient_pa_m: float = 0.0

    def __post_init__(self):
        checks = (
            ("air_fraction", 0.0 <= self.air_fraction <= 0.5),
            ("matrix_bulk_modulus_pa", 1.0e6 <= self.matrix_bulk_modulus_pa < math.inf),
            ("wall_modulus_pa", self.wall_modulus_pa > 0.0),
            ("wall_thickness_m", self.wall_thickness_m > 0.0),
            ("cells", isinstance(self.cells, int) and 4 <= self.cells <= 2000),
            ("courant", 0.0 < self.courant <= 1.0),
            ("viscosity_linear", 0.0 <= self.viscosity_linear <= 2.0),
            ("viscosity_quadratic", 0.0 <= self.viscosity_quadratic <= 4.0),
            ("outlet_pressure_pa", -0.9e5 <= self.outlet_pressure_pa <= 1.0e8),
            ("vapour_pressure_abs_pa", 0.0 < self.vapour_pressure_abs_pa < 0.9e5),
            ("static_yield_gradient_pa_m", 0.0 <= self.static_yield_gradient_pa_m <= 1.0e6),
        )
        for name, ok in checks:
            if not ok:
                raise InputError(f"line.{name}: bad value {getattr(self, name)!r}")

    def wall_compliance_1_pa(self, diameter_m: float) -> float:
        """1 / K_wall = D / (E e), 1/Pa (0 for a rigid wall)."""
        return diameter_m / (self.wall_modulus_pa * self.wall_thickness_m)


@njit(ieee_division=True)
def volume_ratio(p, alpha0, k_m, p_atm):
    """V(p) / V(0) of a mass of concrete with air (gauge p, Pa)."""
    return (1.0 - alpha0) * (1.0 - p / k_m) + alpha0 * p_atm / (p_atm + p)


@njit(ieee_division=True)
def compressibility(p, alpha0, k_m, wall, p_atm):
    """1 / K_eff at gauge p: the concrete's -(1/V) dV/dp plus the wall's (1/A) dA/dp (wall = D / (E e))."""
    pa = p_atm + p
    mix = ((1.0 - alpha0) / k_m + alpha0 * p_atm / (pa * pa)) / volume_ratio(p, alpha0, k_m, p_atm)
    return mix + wall / (1.0 + p * wall)


@njit(ieee_division=True)
def wave_speed(p, rho0, alpha0, k_m, wall, p_atm):
    """sqrt(K_eff / rho(p)), m/s."""
    rho = rho0 / volume_ratio(p, alpha0, k_m, p_atm)
    return math.sqrt(1.0 / (compressibility(p, alpha0, k_m, wall, p_atm) * rho))


@njit(ieee_division=True)
def content_for_pressure(p, g, alpha0, k_m, wall, p_atm):
    """Atmospheric volume V0 of concrete that fills the geometric volume g (m3 at gauge 0) at gauge p."""
    return g * (1.0 + p * wall) / volume_ratio(p, alpha0, k_m, p_atm)


@njit(ieee_division=True)
def pressure_for_content(v0, g, alpha0, k_m, wall, p_atm, p_floor):
    """Gauge pressure at which concrete of atmospheric volume v0 fills a pipe cell of volume g (m3 at gauge 0).

    Exact inverse of `content_for_pressure`: V0 [(1-a)(1 - p/K_m) + a p_atm/(p_atm + p)] = g (1 + p w) is, times
    (p_atm + p), the quadratic B p^2 + (d + B p_atm) p + (d - V_a) p_atm = 0 with V_a = a V0, V_m = V0 - V_a,
    B = V_m / K_m + g w, d = g - V_m; its larger root is the physical one (the other is below -p_atm). Below
    p_floor (vapour pressure) the concrete no longer fills the cell: the rest is a void, at p_floor.
    """
    va = alpha0 * v0
    vm = v0 - va
    b2 = vm / k_m + g * wall
    d = g - vm
    b = d + b2 * p_atm
    c = (d - va) * p_atm
    e = d - b2 * p_atm
    r = math.sqrt(e * e + 4.0 * b2 * va * p_atm)
    if b > 0.0:
        x = 2.0 * c / (-b - r)
    else:
        x = (-b + r) / (2.0 * b2)
    return x if x > p_floor else p_floor


def effective_bulk_modulus_pa(pressure_pa: float, air_fraction: float,
                              matrix_bulk_modulus_pa: float = MATRIX_BULK_MODULUS_PA,
                              wall_compliance_1_pa: float = 0.0, atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """K_eff(p), Pa, at gauge pressure p: air (isothermal, fraction alpha0 at atmospheric), matrix and wall."""
    return 1.0 / float(compressibility(float(pressure_pa), float(air_fraction), float(matrix_bulk_modulus_pa),
                                       float(wall_compliance_1_pa), float(atmospheric_pressure_pa)))


def mixture_density_kg_m3(pressure_pa: float, density_at_atmospheric_kg_m3: float, air_fraction: float,
                          matrix_bulk_modulus_pa: float = MATRIX_BULK_MODULUS_PA,
                          atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """rho(p) = rho0 / (V(p) / V0), kg/m3: the concrete compressed to gauge p (mass conserved)."""
    return density_at_atmospheric_kg_m3 / float(volume_ratio(float(pressure_pa), float(air_fraction),
                                                             float(matrix_bulk_modulus_pa),
                                                             float(atmospheric_pressure_pa)))


def wave_speed_m_s(pressure_pa: float, density_at_atmospheric_kg_m3: float, air_fraction: float,
                   matrix_bulk_modulus_pa: float = MATRIX_BULK_MODULUS_PA, wall_compliance_1_pa: float = 0.0,
                   atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """c(p) = sqrt(K_eff(p) / rho(p)), m/s."""
    return float(wave_speed(float(pressure_pa), float(density_at_atmospheric_kg_m3), float(air_fraction),
                            float(matrix_bulk_modulus_pa), float(wall_compliance_1_pa),
                            float(atmospheric_pressure_pa)))


def charge_compression_volume_m3(p_line_pa: float, cylinder_volume_m3: float, air_fraction: float,
                                 matrix_bulk_modulus_pa: float = math.inf,
                                 atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """Volume the delivery piston must displace before the charge reaches the line pressure, m3.

    The cylinder holds ``cylinder_volume_m3`` of charge at atmospheric pressure with ``air_fraction`` of it air
    and voids (entrapped air plus the incompletely filled part); compressing it isothermally to the gauge line
    pressure p shrinks the gas to p_atm / (p_atm + p) of its volume:
        V_c = phi V (1 - p_atm / (p_atm + p)) + (1 - phi) V p / K_m
    (the second term, the air-free concrete's own compression, is 0.1 % of V at 100 bar and K_m = 10 GPa; it is
    left out by default, K_m = inf). Only then does the S-valve side of the piston deliver into the line.
    """
    p = float(p_line_pa)
    if not p > -atmospheric_pressure_pa:
        raise InputError(f"p_line_pa must be above -p_atm, got {p:g}")
    if not 0.0 <= air_fraction < 1.0 or not cylinder_volume_m3 >= 0.0:
        raise InputError("air_fraction must be in [0, 1) and cylinder_volume_m3 >= 0")
    gas = air_fraction * cylinder_volume_m3 * p / (atmospheric_pressure_pa + p)
    matrix = 0.0 if math.isinf(matrix_bulk_modulus_pa) else (1.0 - air_fraction) * cylinder_volume_m3 * p / \
        matrix_bulk_modulus_pa
    return gas + matrix


def charge_fill_efficiency(p_line_pa: float, air_fraction: float, matrix_bulk_modulus_pa: float = math.inf,
                           atmospheric_pressure_pa: float = P_ATM_PA) -> float:
    """Equivalent replenishment eta = 1 - V_c / V: the fraction of a stroke that delivers into the line.

    The rigid-column pump spreads this loss over the stroke (Q = y' A eta); physically it is the first
    (1 - eta) of the stroke, spent compressing the charge (`charge_compression_volume_m3`). The default pump's
    eta = 0.9 corresponds to phi = 10.2 % of air and voids at 56 bar (the long-span plateau); see docs/pump.md.
    """
    return 1.0 - charge_compression_volume_m3(p_line_pa, 1.0, air_fraction, matrix_bulk_modulus_pa,
                                              atmospheric_pressure_pa)
