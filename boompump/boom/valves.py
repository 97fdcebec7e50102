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

from boompump.boom import chambers as C
from boompump.boom.chambers import P_ATM_PA
from boompump.jit import njit

# Rows of `ProportionalValves`' state array (one column per cylinder): the last command, the spool, the metering
# opening, the actuator forces (scratch); of its constants: areas, strokes, rated flows, deadbands; of each interval's
# lags (`_lags`): the spool's decay and mean factors, the loop gains of each direction.
CMD, SPOOL, OPEN, FORCE = range(4)
V_AP, V_AA, V_STROKE, V_QR, V_DB = range(5)
L_DECAY, L_MEAN, L_EXT, L_RET = range(4)


@njit
def command_kernel(vs, vc, lag, cs, cc, force, act, ctrl, idx, u_m, interval_s, c_follow, supply_abs, dp_rated,
                   limits, clamp):
    """`ProportionalValves.command`'s steps 1-5 (module doc) for MjData's ``actuator_force``, ``act`` and ``ctrl``
    (``idx``: the actuators, their act addresses), with the chambers' update (`chambers.update_kernel`, the reference
    following where the valve passed flow) and lag (`chambers.follow_kernel`) first: the operations of the former
    numpy method, element by element, in its order. ``clamp``: the commands are first clamped in place to
    ``limits`` (rows: low, high), as np.maximum then np.minimum would."""
    n = vs.shape[1]
    for i in range(n):
        if clamp:
            u = u_m[i]
            if limits[0, i] > u:
                u = limits[0, i]
            if limits[1, i] < u:
                u = limits[1, i]
            u_m[i] = u
        vs[CMD, i] = u_m[i]
        vs[FORCE, i] = force[idx[0, i]]
    # the live chamber pressures; the reference follows the force where the valve passed flow (the last opening)
    C.update_kernel(cs, cc, vs[FORCE], vs[OPEN])
    C.follow_kernel(cs, cc, c_follow)
    for i in range(n):
        # 1. the stroke loop
        a = act[idx[1, i]]
        e = u_m[i] - a
        c = (lag[L_RET, i] if e < 0.0 else lag[L_EXT, i]) * e
        if c < -1.0:
            c = -1.0
        if c > 1.0:
            c = 1.0
        # 2. the spool, exact over the interval: the mean opening into t, the end position into the spool
        t = vs[SPOOL, i] - c
        vs[SPOOL, i] = t * lag[L_DECAY, i] + c
        t = t * lag[L_MEAN, i] + c
        # 3. the deadband
        db = vc[V_DB, i]
        u = abs(t) - db
        if u < 0.0:
            u = 0.0
        opening = math.copysign(u / (1.0 - db), t)
        vs[OPEN, i] = opening
        # 4. the orifice: Δp over the inlet chamber's edge
        neg = opening < 0.0
        dp = supply_abs - (cs[C.PR, i] if neg else cs[C.PP, i])
        if dp < 0.0:
            dp = 0.0
        rate = math.sqrt(dp / dp_rated) * vc[V_QR, i] * opening / (vc[V_AA, i] if neg else vc[V_AP, i])
        # 5. the set-point, stopped at the stroke ends
        lo = -a / interval_s
        if lo > rate:
            rate = lo
        hi = (vc[V_STROKE, i] - a) / interval_s
        if hi < rate:
            rate = hi
        ctrl[idx[0, i]] = rate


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
        vc = self._vc = np.zeros((5, n))
        vc[V_AP] = [c.piston_area_m2 for c in cyls]
        vc[V_AA] = [c.annulus_area_m2 for c in cyls]
        vc[V_STROKE] = [c.stroke_m for c in cyls]
        vc[V_QR] = [c.valve_rated_flow_m3_s for c in cyls]
        vc[V_DB] = [c.valve_deadband for c in cyls]
        self._ap, self._aa, self._stroke, self._q_rated, self._deadband = vc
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
        vs = self._vs = np.zeros((4, n))
        self.command_m, self.spool, self.opening = vs[CMD], vs[SPOOL], vs[OPEN]
        self.command_m[:] = d.act[self._adr]
        # the kernel's inputs: persistent MjData views, the actuators and their act addresses
        self._force_d, self._act_d, self._ctrl_d = d.actuator_force, d.act, d.ctrl
        self._idx = np.array([self._acts, self._adr], dtype=np.int64).reshape(2, n)
        self._lag: dict[float, np.ndarray] = {}
        self._no_limits = np.zeros((2, n))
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
            lag = self._lag[interval_s] = np.array([e, (1.0 - e) * self._tau_spool / interval_s, self._k_ext * pole,
                                                    self._k_ret * pole]).reshape(4, -1)
        return lag

    def loop_gain_per_m(self, interval_s: float, extend: bool = True) -> np.ndarray:
        """The stroke loop's gain K (spool command per m of stroke error) at this command interval. A copy."""
        return self._lags(interval_s)[2 if extend else 3].copy()

    def _write_ctrl(self, rate: np.ndarray) -> None:
        if self._ctrl is not None:
            self._ctrl[:] = rate
        else:
            self._d.ctrl[self._acts] = rate

    def command(self, u_m: np.ndarray, interval_s: float, limits: np.ndarray | None = None) -> None:
        """Stroke commands ``u_m`` (m) for the next ``interval_s`` (s): the valve's steps 1-5 (module doc); writes the
        set-point rates into the actuators' ``ctrl``. ``limits`` ((2, n): low, high; optional): ``u_m`` is first
        clamped to them, in place. No allocation (after the first call per interval length)."""
        if self.servo:  # the ideal servo: the command is MuJoCo's control (its first-order lag)
            if limits is not None:
                np.maximum(u_m, limits[0], out=u_m)
                np.minimum(u_m, limits[1], out=u_m)
            np.copyto(self.command_m, u_m)
            self._write_ctrl(u_m)
            return
        ch = self._physics.chambers
        command_kernel(self._vs, self._vc, self._lags(interval_s), ch._cs, ch._cc, self._force_d, self._act_d,
                       self._ctrl_d, self._idx, u_m, float(interval_s), ch.lag_factor(interval_s),
                       self._supply_abs, self._dp_rated, self._no_limits if limits is None else limits,
                       limits is not None)

    def flow_m3_s(self) -> np.ndarray:
        """The valves' flows of the current interval (m³/s, positive into the piston chamber): ȧ A_in. A copy."""
        if self.servo:
            return np.zeros(len(self._acts))
        rate = self._d.ctrl[self._acts]
        return rate * np.where(self.opening < 0.0, self._aa, self._ap)
