"""The boom cylinders' oil chambers: pressures, the pressure-dependent bulk modulus, and the locked stiffness.

Each boom cylinder has a piston chamber (area A_p, volume V_p = A_p s + V_0) and a rod chamber (annulus A_a,
volume V_r = A_a (S − s) + V_0) at stroke s (m). Pressures are absolute (Pa) unless a name says ``gauge``;
p_atm = 101 325 Pa. The force on the rod (N, positive pushing) balances the gauge pressures, since the
atmosphere acts on the rod's end area A_p − A_a:

    F = (p_p − p_atm) A_p − (p_r − p_atm) A_a                                               (1)

**Load holding at rest** (`equilibrium_pressures_pa`). The rod chamber of a locked boom cylinder is held by its
load-holding (counterbalance) valve at a back pressure p_b (gauge, ``[hydraulics] rod_back_pressure_pa``;
5-30 bar: the pilot pressure (setting − load)/pilot ratio a counterbalance valve needs, or the return line's
back pressure, review 3.3), and the piston chamber carries the load:

    p_r = p_atm + p_b,    p_p = p_atm + (F + p_b A_a) / A_p                                   (2)

If (2) would put the piston chamber below the vapour (gaseous cavitation) pressure p_v (absolute, 2-3 kPa), the
load pulls: the piston chamber sits at p_v and the rod chamber carries it, p_r = p_atm + ((p_v − p_atm) A_p − F)/A_a.
A chamber's absolute pressure is never below p_v > 0.

**Effective bulk modulus** (`effective_bulk_modulus_pa`). Oil with entrained free air in a compliant barrel,
Merritt, *Hydraulic Control Systems* (1967), section 2.6: the compliances add,
1/β_e = 1/β_c + 1/β_l + (V_g/V_t)/β_g. Here β_0 (the cylinder's ``bulk_modulus_pa``) is the air-free part,
1/β_0 = 1/β_l + 1/β_c (mineral oil β_l 1.5-1.8 GPa; steel barrel, tubes and short hoses β_c ≈ 8-15 GPa), and the
air is isothermal (β_g = p) with the free-air volume fraction x_0 at atmospheric pressure (``air_content``,
0.5-2 %; Merritt; Gholizadeh, Burton and Schoenau, "Fluid bulk modulus: a literature survey", Int. J. Fluid
Power 12(3), 2011), compressed by Boyle's law to the fraction x(p) of the mixture at p:

    x(p) = x_0 p_atm / (x_0 p_atm + (1 − x_0) p),     1/β(p) = 1/β_0 + x(p) / p     [Pa, p absolute]    (3)

With 1 % air, β is 0.64 GPa at 11 bar absolute and within 0.3 % of β_0 above 200 bar; with x_0 = 0, β = β_0.

**Locked stiffness** (`chamber_stiffness_n_per_m`). Each trapped chamber is a spring β(p) A²/V (eq. 6 of the paper
with no flow, dp = −β dV/V), so the cylinder's axial stiffness is

    k = k_p + k_r = β(p_p) A_p² / V_p + β(p_r) A_a² / V_r                [N/m]                           (4)

with the pressures (2) of the pose's static equilibrium; with x_0 = 0 it is `cylinders.oil_stiffness_n_per_m`.

**Pressures while the boom moves** (`ChamberPressures`). About a reference state (F_0, p_p0, p_r0) both trapped
chambers are springs: a change F − F_0 of the cylinder force compresses the column by (F − F_0)/k, so

    p_p = p_p0 + (k_p/k)(F − F_0)/A_p,     p_r = p_r0 − (k_r/k)(F − F_0)/A_a                          (5)

which balances (1) exactly; a chamber that (5) would take below p_v stays at p_v and the other carries the load
(the rod side of a pushing cylinder cavitates first). While its valve passes flow the cylinder's rod chamber is
connected through the valve to the return line at p_b again, so the reference follows the force (2).

The moduli β(p) that set the stiffness (4) follow the quasi-static load only: they are evaluated at eq. (2) of the
reference force seen through a first-order lag of ``BETA_LAG_S`` (2 s, four periods of the first mode), so that a
locked spring keeps its stiffness over a vibration cycle (MuJoCo's spring is linear: a stiffness that followed
the vibrating force would pump energy in and out, and a chamber swinging to p_v would lose its stiffness in one
refresh) while a movement to another pose (the unfolding takes 20 s) brings the moduli of the new pose.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from boompump.errors import InputError
from boompump.jit import JIT_ACTIVE, njit, purge_stale_caches

# numba for the hot-path kernels below and those of `boompump.boom.valves` (`boompump.jit`'s conventions); since the
# valves' cached kernel inlines these, numba's per-file cache check is not enough: this folder's cache is dropped
# whenever chambers.py or valves.py changed.
if JIT_ACTIVE:
    purge_stale_caches([os.path.dirname(os.path.abspath(__file__))], ("chambers.py", "valves.py"))

#: Standard atmospheric pressure, Pa (absolute).
P_ATM_PA = 101_325.0
#: Time constant (s) of the lag through which the moduli β(p) of the locked stiffness follow the load (module doc).
BETA_LAG_S = 2.0


@dataclass(frozen=True)
class Hydraulics:
    """The boom's hydraulic circuit (``[hydraulics]`` of the boom file; docs/boom-file.md).

    Pressures named ``_gauge`` or back/supply pressures are gauge (above atmospheric); ``vapour_pressure_pa`` is
    absolute.
    """

    air_content: float = 0.01  # free air volume fraction at atmospheric pressure (0.5-2 %)
    rod_back_pressure_pa: float = 10.0e5  # gauge, the rod chamber of a load-held cylinder (5-30 bar)
    vapour_pressure_pa: float = 2.5e3  # absolute, where the oil cavitates (2-3 kPa)
    supply_pressure_pa: float = 350.0e5  # gauge, the boom valves' supply (the cylinders' rating)
    valve_rated_pressure_drop_pa: float = 35.0e5  # the pressure drop at which a valve's rated flow is specified
    valve_model: str = "proportional"  # the co-simulation's actuator: "proportional" valves or the ideal "servo"


def parse_hydraulics(t, ranges: dict) -> Hydraulics:
    """The boom file's ``[hydraulics]`` table (a `boompump.tables.Table`; every key optional: `Hydraulics`' defaults,
    documented in docs/boom-file.md), with the overridable ranges ``ranges`` (`boomfile.RANGES`)."""
    d = Hydraulics()
    supply = t.number("supply_pressure_pa", d.supply_pressure_pa, **ranges["hydraulics.supply_pressure_pa"])
    h = Hydraulics(
        air_content=t.number("air_content", d.air_content, **ranges["hydraulics.air_content"]),
        rod_back_pressure_pa=t.number("rod_back_pressure_pa", d.rod_back_pressure_pa,
                                      **ranges["hydraulics.rod_back_pressure_pa"]),
        vapour_pressure_pa=t.number("vapour_pressure_pa", d.vapour_pressure_pa, positive=True, hi=0.5e5),
        supply_pressure_pa=supply,
        valve_rated_pressure_drop_pa=t.number("valve_rated_pressure_drop_pa", d.valve_rated_pressure_drop_pa,
                                              positive=True, lo=1e5, hi=supply),
        valve_model=t.string("valve_model", d.valve_model),
    )
    if h.valve_model not in ("proportional", "servo"):
        raise InputError(f"{t._name('valve_model')}: must be proportional or servo, got {h.valve_model!r}")
    if h.rod_back_pressure_pa >= supply:
        raise InputError(f"{t._name('rod_back_pressure_pa')}: must be below supply_pressure_pa ({supply:g} Pa), "
                         f"got {h.rod_back_pressure_pa:g}")
    t.done()
    return h


def effective_bulk_modulus_pa(bulk_modulus_pa, air_content: float, pressure_pa):
    """β(p) of eq. (3), Pa: oil (air-free modulus ``bulk_modulus_pa``) with ``air_content`` free air at
    atmospheric pressure, isothermal, at absolute ``pressure_pa`` (scalars or arrays)."""
    p = np.asarray(pressure_pa, dtype=float)
    if air_content == 0.0:
        return np.broadcast_to(np.asarray(bulk_modulus_pa, dtype=float), p.shape) * 1.0
    x = air_content * P_ATM_PA / (air_content * P_ATM_PA + (1.0 - air_content) * p)
    return 1.0 / (1.0 / np.asarray(bulk_modulus_pa, dtype=float) + x / p)


def equilibrium_pressures_pa(hyd: Hydraulics, piston_area_m2, annulus_area_m2, force_n):
    """(p_p, p_r), absolute Pa, of cylinders holding ``force_n`` (N, positive pushing) at rest: eq. (2) with the
    vapour floor (scalars or arrays)."""
    ap, aa = np.asarray(piston_area_m2, dtype=float), np.asarray(annulus_area_m2, dtype=float)
    f = np.asarray(force_n, dtype=float)
    pb = hyd.rod_back_pressure_pa
    p_rod_g = np.full(np.broadcast(ap, f).shape, pb)
    p_piston_g = (f + pb * aa) / ap
    floor_g = hyd.vapour_pressure_pa - P_ATM_PA
    pulled = p_piston_g < floor_g
    p_piston_g = np.where(pulled, floor_g, p_piston_g)
    p_rod_g = np.where(pulled, (floor_g * ap - f) / aa, p_rod_g)
    return p_piston_g + P_ATM_PA, p_rod_g + P_ATM_PA


def chamber_volumes_m3(cyl, stroke_m):
    """(V_p, V_r) of a cylinder at a stroke (clipped to its range), m³."""
    s = np.clip(stroke_m, 0.0, cyl.stroke_m)
    return cyl.piston_area_m2 * s + cyl.dead_volume_m3, cyl.annulus_area_m2 * (cyl.stroke_m - s) + cyl.dead_volume_m3


def chamber_stiffness_n_per_m(cyl, hyd: Hydraulics, stroke_m, piston_pressure_pa, rod_pressure_pa):
    """(k_p, k_r) of eq. (4), N/m: the two trapped chambers of ``cyl`` at ``stroke_m`` and absolute pressures."""
    v_p, v_r = chamber_volumes_m3(cyl, stroke_m)
    b_p = effective_bulk_modulus_pa(cyl.bulk_modulus_pa, hyd.air_content, piston_pressure_pa)
    b_r = effective_bulk_modulus_pa(cyl.bulk_modulus_pa, hyd.air_content, rod_pressure_pa)
    return b_p * cyl.piston_area_m2**2 / v_p, b_r * cyl.annulus_area_m2**2 / v_r


def locked_stiffness_n_per_m(cyl, hyd: Hydraulics, stroke_m, force_n) -> float:
    """k of eq. (4), N/m: the locked cylinder at ``stroke_m`` holding ``force_n`` at rest (pressures of eq. 2)."""
    p_p, p_r = equilibrium_pressures_pa(hyd, cyl.piston_area_m2, cyl.annulus_area_m2, force_n)
    k_p, k_r = chamber_stiffness_n_per_m(cyl, hyd, stroke_m, p_p, p_r)
    return float(k_p + k_r)


# Rows of `ChamberPressures`' state array (one column per cylinder): the reference force, the lagged force β(p) is
# taken at, the reference pressures, the moduli, the stiffness shares of eq. (5) ((k_p/k)/A_p, (k_r/k)/A_a), the live
# pressures, then the constants: areas, 1/β_0 and p_atm times the areas.
(F0, FB, PP0, PR0, BP, BR, SP, SR, PP, PR, AP, AA, IB0, PAA, PAP) = range(15)
N_ROWS = 15
# its scalars: back pressure (gauge), vapour floor (gauge), air content, p_atm
C_PB, C_FLOOR, C_X0, C_PATM = range(4)


@njit
def _beta(p, ib0, x0, patm):
    """β(p) of eq. (3), Pa (the operations of the former numpy method, in its order)."""
    if x0 == 0.0:
        return 1.0 / ib0
    u = (x0 * patm) / (p * (1.0 - x0) + x0 * patm)  # x(p)
    return 1.0 / (u / p + ib0)


@njit
def beta_kernel(cs, cc):
    """β of each chamber at the pressures (2) of the lagged force FB (rows BP, BR)."""
    pb, fl, x0, patm = cc[C_PB], cc[C_FLOOR], cc[C_X0], cc[C_PATM]
    for i in range(cs.shape[1]):
        pr = pb
        pp = (pr * cs[AA, i] + cs[FB, i]) / cs[AP, i]
        if pp < fl:
            pp = fl
            pr = (pp * cs[AP, i] - cs[FB, i]) / cs[AA, i]
        cs[BP, i] = _beta(pp + patm, cs[IB0, i], x0, patm)
        cs[BR, i] = _beta(pr + patm, cs[IB0, i], x0, patm)


@njit
def follow_kernel(cs, cc, c):
    """The lag of the moduli advanced by one interval (c = 1 − e^{−h/BETA_LAG_S}), then β (`beta_kernel`)."""
    for i in range(cs.shape[1]):
        cs[FB, i] += (cs[F0, i] - cs[FB, i]) * c
    beta_kernel(cs, cc)


@njit
def update_kernel(cs, cc, force, opened):
    """Pressures (5) at the forces ``force`` (N) into rows PP, PR; first the reference (eq. 2) moves to the force
    of every cylinder whose ``opened`` is non-zero."""
    n = cs.shape[1]
    pb, fl, patm = cc[C_PB], cc[C_FLOOR], cc[C_PATM]
    for i in range(n):
        if opened[i] != 0.0:
            cs[F0, i] = force[i]
            pr = pb
            pp = (pr * cs[AA, i] + cs[F0, i]) / cs[AP, i]
            if pp < fl:
                pp = fl
                pr = (pp * cs[AP, i] - cs[F0, i]) / cs[AA, i]
            cs[PP0, i] = pp + patm
            cs[PR0, i] = pr + patm
    floor = fl + patm
    for i in range(n):
        t = force[i] - cs[F0, i]
        pp = t * cs[SP, i] + cs[PP0, i]
        pr = cs[PR0, i] - t * cs[SR, i]
        if pr < floor:  # the vapour floor: the other chamber carries the load
            pr = floor
            pp = (pr * cs[AA, i] - cs[PAA, i] + force[i]) / cs[AP, i] + patm  # p_p,g = (F + p_r,g A_a)/A_p
        if pp < floor:
            pp = floor
            pr = (pp * cs[AP, i] - cs[PAP, i] - force[i]) / cs[AA, i] + patm  # p_r,g = (p_p,g A_p − F)/A_a
        cs[PP, i] = pp
        cs[PR, i] = pr


@njit
def stiffness_kernel(cs, k_p, k_r):
    """The shares of eq. (5) from the chambers' stiffnesses (N/m)."""
    for i in range(cs.shape[1]):
        t = k_p[i] + k_r[i]
        cs[SP, i] = k_p[i] / t / cs[AP, i]
        cs[SR, i] = k_r[i] / t / cs[AA, i]


class ChamberPressures:
    """The chamber pressures of a set of cylinders about a reference state, eq. (5), allocation-free.

    ``reference(force_n)`` sets the reference state: the forces and the pressures of eq. (2) at them, and each
    chamber's β(p) of eq. (3) at its reference pressure (``beta_piston_pa``, ``beta_rod_pa``: what the locked
    stiffness uses); ``set_stiffness(k_p, k_r)`` gives the chambers' stiffnesses (N/m) whose shares split a change of
    force in eq. (5); ``update(force_n, open_mask)`` writes ``piston_pa`` and ``rod_pa`` (absolute) at the current
    forces, first moving the reference of the cylinders whose valve passes flow (``open_mask``) to their force;
    ``follow_load(interval_s)`` lets the moduli follow the reference force through their lag (module doc).

    The state lives in one array (rows `F0` ..., the named attributes are views of it) and the updates are the
    kernels above (numba-compiled like the pump's, `JIT_ACTIVE`; the proportional valves call them from their own).
    """

    def __init__(self, hyd: Hydraulics, cyls):
        n = len(cyls)
        self._hyd = hyd
        cs = self._cs = np.zeros((N_ROWS, n))
        cs[AP] = [c.piston_area_m2 for c in cyls]
        cs[AA] = [c.annulus_area_m2 for c in cyls]
        cs[IB0] = 1.0 / np.array([c.bulk_modulus_pa for c in cyls], dtype=float)
        cs[PAP], cs[PAA] = P_ATM_PA * cs[AP], P_ATM_PA * cs[AA]
        self._cc = np.array([hyd.rod_back_pressure_pa, hyd.vapour_pressure_pa - P_ATM_PA, hyd.air_content, P_ATM_PA])
        self._ap, self._aa = cs[AP], cs[AA]
        self.force0_n = cs[F0]
        self.force_beta_n = cs[FB]  # the reference force through the lag BETA_LAG_S: what β(p) is taken at
        self.piston0_pa, self.rod0_pa = cs[PP0], cs[PR0]
        self.piston0_pa[:] = P_ATM_PA
        self.rod0_pa[:] = P_ATM_PA
        self.beta_piston_pa, self.beta_rod_pa = cs[BP], cs[BR]
        self.beta_piston_pa[:] = 1.0 / cs[IB0]
        self.beta_rod_pa[:] = 1.0 / cs[IB0]
        cs[SP] = self._ap / (self._ap**2 + self._aa**2)  # (k_p/k)/A_p until set_stiffness
        cs[SR] = self._aa / (self._ap**2 + self._aa**2)
        self.piston_pa, self.rod_pa = cs[PP], cs[PR]
        self._closed, self._all = np.zeros(n), np.ones(n)
        self._f = np.zeros(n)
        self._lag: dict[float, float] = {}
        self.reference(np.zeros(n))

    def reference(self, force_n) -> None:
        """The reference state at ``force_n`` (N): the pressures of eq. (2) and the chambers' β(p) at them."""
        np.copyto(self._f, force_n)
        update_kernel(self._cs, self._cc, self._f, self._all)
        self.force_beta_n[:] = self._f
        beta_kernel(self._cs, self._cc)

    def lag_factor(self, interval_s: float) -> float:
        """1 − e^{−h/BETA_LAG_S} of the moduli's lag over an interval h (s), cached per interval."""
        c = self._lag.get(interval_s)
        if c is None:
            c = self._lag[interval_s] = -float(np.expm1(-interval_s / BETA_LAG_S))
        return c

    def follow_load(self, interval_s: float) -> None:
        """Advance the moduli's lag by ``interval_s`` (s) towards the reference force, and update β (no allocation)."""
        follow_kernel(self._cs, self._cc, self.lag_factor(interval_s))

    def set_stiffness(self, k_p: np.ndarray, k_r: np.ndarray) -> None:
        """The chambers' stiffnesses (N/m) whose shares split a change of force between them (eq. 5)."""
        stiffness_kernel(self._cs, k_p, k_r)

    def update(self, force_n: np.ndarray, open_mask: np.ndarray | None = None) -> None:
        """Pressures (5) at the current forces (N); the reference follows the force where ``open_mask`` is True."""
        update_kernel(self._cs, self._cc, force_n, self._closed if open_mask is None else open_mask)
