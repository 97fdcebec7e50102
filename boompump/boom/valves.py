"""The boom cylinders' proportional valves: the stroke command acts through a spool, a deadband and an orifice.

Each cylinder's valve meters oil into one chamber: into the piston chamber to extend, into the rod chamber to
retract (the other chamber returns through the load-holding valve). Per cylinder, with the stroke set-point a (m:
the oil column's unstrained length, MuJoCo's actuator state, `boompump.boom.mjcf`) and the stroke command u (m):

1. **Stroke loop** (the valve amplifier's electronics, sampled once per command interval h, the coupling step or
   the controller's sample time if shorter): spool command c = sat(K (u − a)), |c| ≤ 1, with the gain K
   commissioned separately for each direction so that a small step settles with the time constant
   ``valve_time_constant_s`` (τ_v) at the pressures of the pose the run starts in: the sampled loop's pole is
   e^{−h/τ_v}, K = (1 − d)(1 − e^{−h/τ_v}) / (h G_0) (→ (1 − d)/(τ_v G_0) for h ≪ τ_v), G_0 the hydraulic gain
   (m/s per unit opening, below) at those pressures. The
   controllers' linear models keep exactly this first-order servo (τ_v), so the small-signal actuator they were
   designed on is the valve's; spool lag, deadband, saturation and load-dependent flow are what they meet in
   addition.
2. **Spool**: a first-order lag of corner frequency f_b (``valve_bandwidth_hz``, τ_s = 1/(2π f_b); proportional
   valves 5-30 Hz small-signal, e.g. Danfoss PVG 32 with PVEH actuators react in about 0.1 s full scale,
   servo-proportional valves reach 50-100 Hz), integrated exactly over the interval with c held:
   x(t + h) = c + (x − c) e^{−h/τ_s}; the interval's mean opening x̄ = c + (x − c)(τ_s/h)(1 − e^{−h/τ_s}).
3. **Deadband** (``valve_deadband`` d, the spool overlap the amplifier leaves uncompensated, 0-5 % of the spool
   stroke; uncompensated overlap is 10-20 %): the metering opening is
   x_e = sign(x̄) max(|x̄| − d, 0) / (1 − d), so a full spool still gives the rated flow.
4. **Orifice law** (turbulent flow through the metering edge):

       Q = Q_r x_e sqrt(Δp / Δp_r),    Δp = max(p_s − p_in, 0)                         [m³/s]

   with Q_r the rated flow (``valve_rated_flow_m3_s``) at the rated pressure drop Δp_r
   (``[hydraulics] valve_rated_pressure_drop_pa``; catalogues rate proportional valves at 10 bar per control edge
   or 35 bar over the valve), p_s the supply pressure (``[hydraulics] supply_pressure_pa``, gauge; a constant
   supply: a load-sensing pump that follows the load is not modelled) and p_in the gauge pressure of the chamber the
   oil enters, from the live chamber pressures (`boompump.boom.chambers`, eq. 5). A load above the supply stalls
   the extension (Δp = 0: the check valve holds).
5. **Set-point**: ȧ = Q / A_in (A_p extending, A_a retracting), held over the interval and stopped at the stroke
   ends: a moves by exactly Q h / A_in.

Why this split: the oil column is stiff (k r² up to 6e8 N m/rad), so its spring stays MuJoCo's implicit position
servo on the set-point a (force k (L_ret + a − L) − β k L̇), which MuJoCo integrates stably at its 1 ms step,
and only the valve, whose dynamics are 1-2 orders slower than the oil spring, is advanced in Python, once per
command interval: the actuators' dynamics are switched to MuJoCo's integrator (ȧ = ctrl) and ``ctrl`` carries the
set-point rate, so a ramps linearly within the interval (no force steps) and MuJoCo's stepping stays one call per
interval. The update allocates nothing. The sampling (50 Hz at the default 20 ms coupling) is the amplifier's
digital loop; it adds at most half an interval of delay to a loop of τ_v = 50 ms.

``[hydraulics] valve_model = "servo"`` replaces the valves by the ideal stroke servo the controllers are designed on
(the command straight into MuJoCo's first-order lag ``valve_time_constant_s``; no spool, deadband or orifice), to
separate what a design achieves from what the valves let it achieve (benchmarks/valve_sensitivity.py).

While a valve passes flow (x_e ≠ 0) its cylinder's rod chamber is open to the return line, so the chambers'
reference state follows the force (eq. 2 of `boompump.boom.chambers`); closed, both chambers are trapped. The
moduli of the locked stiffness follow that reference through their 2 s lag (`ChamberPressures.follow_load`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from boompump.boom.chambers import P_ATM_PA


class ProportionalValves:
    """The proportional valves of a `BoomPhysics`'s cylinders (attached as ``physics.valves``).

    Construct once the physics is at its starting equilibrium: the valves hold the set-points it solved (command =
    set-point, spool closed) and their gains are commissioned at its chamber pressures. Then `command` once per
    command interval, before the boom steps over it. ``command_m`` (the last stroke command), ``spool`` (the spool
    positions, −1..1) and ``opening`` (the metering openings x_e of the last interval) are read-outs.
    """

    def __init__(self, physics):
        boom, m, d = physics.boom, physics.model, physics.data
        cyls = [boom.joints[j].cylinder for j in physics.cylinder_joints]
        hyd = boom.hydraulics
        n = len(cyls)
        self._physics, self._d = physics, d
        self._acts = np.asarray(physics.actuators, dtype=int)
        self._adr = np.array([m.actuator_actadr[a] for a in self._acts], dtype=int)
        self.servo = hyd.valve_model == "servo"
        if not self.servo:
            for a in self._acts:  # ȧ = ctrl: the set-point rate, written by `command`
                m.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_INTEGRATOR
                m.actuator_ctrllimited[a] = 0
        a0 = int(self._acts[0]) if n else 0
        contiguous = n and np.array_equal(self._acts, np.arange(a0, a0 + n))
        self._ctrl = d.ctrl[a0:a0 + n] if contiguous else None
        self._ap = np.array([c.piston_area_m2 for c in cyls])
        self._aa = np.array([c.annulus_area_m2 for c in cyls])
        self._stroke = np.array([c.stroke_m for c in cyls])
        self._q_rated = np.array([c.valve_rated_flow_m3_s for c in cyls])
        self._deadband = np.array([c.valve_deadband for c in cyls])
        self._tau_spool = np.array([1.0 / (2.0 * math.pi * c.valve_bandwidth_hz) for c in cyls])
        self._supply_abs = hyd.supply_pressure_pa + P_ATM_PA
        self._dp_rated = hyd.valve_rated_pressure_drop_pa
        # commissioning: the hydraulic gain G_0 (m/s per unit opening) of each direction at the start pose
        ch = physics.chambers
        g_ext = self.hydraulic_gain_m_s(ch.piston0_pa, extend=True)
        g_ret = self.hydraulic_gain_m_s(ch.rod0_pa, extend=False)
        self._tau_loop = np.array([c.valve_time_constant_s for c in cyls])
        self._k_ext = (1.0 - self._deadband) / g_ext  # per unit of (1 − e^{−h/τ_v})/h: `_lags`
        self._k_ret = (1.0 - self._deadband) / g_ret
        self.command_m = d.act[self._adr].copy()
        self.spool = np.zeros(n)
        self.opening = np.zeros(n)
        self._a, self._f, self._e, self._c, self._t, self._u = (np.zeros(n) for _ in range(6))
        self._neg, self._open = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self._lag: dict[float, tuple[np.ndarray, ...]] = {}
        self._write_ctrl(self.command_m if self.servo else np.zeros(n))
        physics.valves = self

    def hydraulic_gain_m_s(self, chamber_pressure_pa, extend: bool) -> np.ndarray:
        """Set-point rate per unit metering opening, m/s: Q_r sqrt(Δp/Δp_r)/A_in with the inlet chamber at
        ``chamber_pressure_pa`` (absolute; floored at 5 % of the rated drop, so a stalled pose still has a gain)."""
        dp = np.maximum(self._supply_abs - np.asarray(chamber_pressure_pa, dtype=float), 0.05 * self._dp_rated)
        return self._q_rated * np.sqrt(dp / self._dp_rated) / (self._ap if extend else self._aa)

    def _lags(self, interval_s: float) -> tuple[np.ndarray, ...]:
        """Per interval length: the spool's decay and mean factors, and the loop gains K of each direction."""
        lag = self._lag.get(interval_s)
        if lag is None:
            e = np.exp(-interval_s / self._tau_spool)
            pole = -np.expm1(-interval_s / self._tau_loop) / interval_s
            lag = self._lag[interval_s] = (e, (1.0 - e) * self._tau_spool / interval_s, self._k_ext * pole,
                                           self._k_ret * pole)
        return lag

    def loop_gain_per_m(self, interval_s: float, extend: bool = True) -> np.ndarray:
        """The stroke loop's gain K (spool command per m of stroke error) at this command interval. A copy."""
        return self._lags(interval_s)[2 if extend else 3].copy()

    def _write_ctrl(self, rate: np.ndarray) -> None:
        if self._ctrl is not None:
            self._ctrl[:] = rate
        else:
            self._d.ctrl[self._acts] = rate

    def command(self, u_m: np.ndarray, interval_s: float) -> None:
        """Stroke commands ``u_m`` (m) for the next ``interval_s`` (s): the valve's steps 1-5 (module doc); writes the
        set-point rates into the actuators' ``ctrl``. No allocation (after the first call per interval length)."""
        d, ch = self._d, self._physics.chambers
        a, f, e, c, t, u = self._a, self._f, self._e, self._c, self._t, self._u
        neg, is_open = self._neg, self._open
        np.copyto(self.command_m, u_m)
        if self.servo:  # the ideal servo: the command is MuJoCo's control (its first-order lag)
            self._write_ctrl(u_m)
            return
        # the live chamber pressures; the reference follows the force where the valve passed flow
        np.not_equal(self.opening, 0.0, out=is_open)
        np.take(d.actuator_force, self._acts, out=f)
        ch.update(f, is_open)
        ch.follow_load(interval_s)
        # 1. the stroke loop
        np.take(d.act, self._adr, out=a)
        np.subtract(u_m, a, out=e)
        decay, mean, k_ext, k_ret = self._lags(interval_s)
        np.less(e, 0.0, out=neg)
        np.copyto(c, k_ext)
        np.copyto(c, k_ret, where=neg)
        c *= e
        np.clip(c, -1.0, 1.0, out=c)
        # 2. the spool, exact over the interval: mean opening into t, end position into spool
        np.subtract(self.spool, c, out=t)
        np.multiply(t, decay, out=self.spool)
        self.spool += c
        t *= mean
        t += c
        # 3. the deadband
        np.abs(t, out=u)
        u -= self._deadband
        np.maximum(u, 0.0, out=u)
        u /= 1.0 - self._deadband
        np.copysign(u, t, out=self.opening)
        # 4. the orifice: Δp over the inlet chamber's edge
        np.less(self.opening, 0.0, out=neg)
        np.copyto(t, ch.piston_pa)
        np.copyto(t, ch.rod_pa, where=neg)
        np.subtract(self._supply_abs, t, out=t)
        np.maximum(t, 0.0, out=t)
        t /= self._dp_rated
        np.sqrt(t, out=t)
        t *= self._q_rated
        t *= self.opening  # Q, m³/s
        np.copyto(u, self._ap)
        np.copyto(u, self._aa, where=neg)
        t /= u  # ȧ, m/s
        # 5. the set-point, stopped at the stroke ends
        np.negative(a, out=u)
        u /= interval_s
        np.maximum(t, u, out=t)
        np.subtract(self._stroke, a, out=u)
        u /= interval_s
        np.minimum(t, u, out=t)
        self._write_ctrl(t)

    def flow_m3_s(self) -> np.ndarray:
        """The valves' flows of the current interval (m³/s, positive into the piston chamber): ȧ A_in. A copy."""
        if self.servo:
            return np.zeros(len(self._acts))
        rate = self._d.ctrl[self._acts]
        return rate * np.where(self.opening < 0.0, self._aa, self._ap)
