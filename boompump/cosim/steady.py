"""Steady pumping without the wait (issue 18): a run that starts on its predicted periodic steady state
(`periodic_start`) and stops when its per-stroke statistics have converged (`SteadyStop`, `StrokeMonitor`).

The periodic start, for a steady pumping scenario (constant oil flow, no movement, no slew):

1. The pump and its line (or the rigid column) run alone on the pose's static pipe path at the scenario's oil flow
   (a ``ramp_s`` = 5 s ramp, then ``settle_s`` = 15 s of settling, as the linear engine's pump spectra; the pump
   alone on the static path repeats its per-stroke force RMS to 0.2 % from then on) and stop exactly at a stroke
   boundary: that state is the run's t = 0, so the pump is on its own periodic orbit, at the phase of the stroke
   timing. It is run per point, not cached per frequency and head: the line's state belongs to the pose's own path
   (its cells' elevations), so a state cached on another pose's path of the same head would start the line off its
   orbit; and it costs ~0.1-0.2 s of a point's ~1-3 s (the line kernel, ~35 s of pump time).
2. Over the last pump cycle before it (two strokes: the two concrete cylinders alternate) the pipe forces that the
   boom would have received (``xfrc_applied``, N and N m at the bodies' centres of mass) are resolved into harmonics
   of the cycle, c_n (n = 0 .. ``n_harmonics``), phase-referenced to t = 0, and projected on the boom's degrees of
   freedom at its equilibrium, Q_n = G c_n (G: the bodies' CoM Jacobians, transposed).
3. The boom's periodic response to them from its linearisation about the equilibrium (`boompump.boom.modal.linearize`,
   the linear engine's M, R, K): X_n = (K - w_n^2 M + i w_n R)^-1 Q_n, w_n = n 2 pi / T_cycle (X_0 = K^-1 Q_0, the
   mean deflection); the boom starts at q(0) = q_eq + Re sum X_n, v(0) = Re sum i w_n X_n.

What is left is the transient of what the linear prediction misses (the line's reaction to the boom's motion, the
cylinders' chamber and valve states, which start at their equilibrium values, the nonlinearity). Controller states
are not started on the orbit (a controller's run starts "bumpless" as before): documented, not done.

The convergence window: the run advances stroke by stroke (a stroke ends when the pump's stroke counter trips);
after each stroke its mean square and peak of the tip-3 and tip-5 acceleration magnitudes (m/s^2) and the
monitored sections' stress extremes (MPa, both fibres) are kept. The window is the last half of the whole strokes
after the first ``settle_strokes`` (at least ``window_strokes`` of them, all of them until there are that many): it
slides, so that what is left of the start's transient leaves it. Its statistics (the tips' RMS and each
section's mean stress range per stroke, both fibres; the tips' peaks are kept but not judged: since the swivels'
8-25 Hz content, sampled at 50 Hz, a stroke's largest sample jitters by several per cent, and their window mean
still beats by 0.5-1 % per stroke in m-fold while the RMS moves 0.05 %) after each stroke are compared with those
after each
of the last ``lookback_strokes`` strokes: the run has converged when none changed by more than ``tolerance``
(relative; default 0.5 %) of its value (with a floor of 1e-6 of the unit, so that a zero signal converges), and the
window holds at least ``window_strokes`` strokes. (The steady state is periodic to that level: long-span at its f1,
150-300 s of a run from rest, the per-stroke tip-5 RMS varies by 0.15 % and its peak by 0.65 %, coefficients of
variation.) A run that reaches ``max_duration_s`` without converging stops there and says so
(``converged = False``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from boompump.errors import InputError

#: the default convergence tolerance: 0.5 % change of every window statistic over the last strokes
DEFAULT_TOLERANCE = 0.005


@dataclass(frozen=True)
class SteadyStop:
    """When a steady run stops: the window is the last half of the whole strokes after the first ``settle_strokes``
    (at least ``window_strokes``); once it holds ``window_strokes`` strokes, the run stops at the first stroke where
    every window statistic changed by at most ``tolerance`` (relative) over the last ``lookback_strokes`` strokes; at
    the latest at ``max_duration_s`` (s, simulated), unconverged."""

    tolerance: float = DEFAULT_TOLERANCE
    window_strokes: int = 8
    lookback_strokes: int = 3
    settle_strokes: int = 1
    max_duration_s: float = 110.0

    def check(self, field: str = "steady") -> "SteadyStop":
        """This stop, validated (an `InputError` naming ``field``'s part otherwise)."""
        if not (math.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0):
            raise InputError(f"{field}.tolerance: must be a fraction in (0, 1), got {self.tolerance}")
        for name in ("window_strokes", "lookback_strokes"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise InputError(f"{field}.{name}: must be a whole number >= 1, got {v}")
        if not (isinstance(self.settle_strokes, int) and self.settle_strokes >= 0):
            raise InputError(f"{field}.settle_strokes: must be a whole number >= 0, got {self.settle_strokes}")
        if not (math.isfinite(self.max_duration_s) and self.max_duration_s > 0):
            raise InputError(f"{field}.max_duration_s: must be a positive number of seconds, got {self.max_duration_s}")
        return self


def check_steady_scenario(scenario, field: str = "--steady") -> None:
    """A periodic start needs steady pumping: a constant oil flow, no movement, slew or tip move."""
    sc = scenario
    if sc.pump is None or sc.pump.profile:
        raise InputError(f"{field}: needs steady pumping at one stroke frequency (the scenario has "
                         f"{'no pump' if sc.pump is None else 'a stroke-frequency profile'})")
    if sc.movements or sc.slews or getattr(sc, "tip_moves", ()) or getattr(sc, "tip_velocity", None):
        raise InputError(f"{field}: needs steady pumping in one pose (the scenario has movements, slews or tip "
                         f"moves)")


# ------------------------------------------------------------------------------------------------ periodic start
def periodic_start(sim, ramp_s: float = 5.0, settle_s: float = 15.0, n_harmonics: int = 60) -> dict:
    """Put ``sim`` (a `boompump.cosim.simulation.CoSimulation` before its run) on its predicted periodic steady
    state (module docstring) and return what was done: the cycle's period (s), the pump's simulated seconds, the
    boom's start offset (rad, rad/s, largest over the dofs). The scenario's oil-flow ramp is removed (the pump is
    already at full flow at t = 0)."""
    check_steady_scenario(sim.scenario)
    sc = sim.scenario
    sim.scenario = replace(sc, pump=replace(sc.pump, start_s=0.0, ramp_s=0.0))
    physics, coupling, pump = sim.physics, sim.coupling, sim.pump
    m, d = physics.model, physics.data
    Tc = sc.coupling_step_s
    q_full = sim.nominal_oil_flow_m3_s
    mujoco.mj_forward(m, d)
    coupling.update_path()
    coupling.start(pump)
    head = coupling.head_m()
    bodies = np.unique(coupling.force_body[coupling.force_body >= 0])
    # run alone to a stroke boundary after ramp and settling; keep the boom's forces over the last cycle
    n_ramp, n_settle = int(round(ramp_s / Tc)), int(round(settle_s / Tc))
    T_guess = 1.0 / max(sc.pump.stroke_frequency_hz or 0.1, 0.05)
    cap = n_ramp + n_settle + int(round(6 * T_guess / Tc)) + 10
    rows = np.zeros((cap, len(bodies), 6))
    boundaries = []
    last = pump.stroke_count()
    k = 0
    n_record = n_ramp + n_settle - int(round(1.5 * T_guess / Tc))  # the forces are read from here on only
    while True:
        if k <= n_ramp:
            t = k * Tc
            pump.set_oil_flow(q_full * (1.0 if t >= ramp_s else 0.5 - 0.5 * math.cos(math.pi * t / ramp_s)))
        coupling.advance_pump(pump, Tc, head)
        if k >= n_record:  # the step's mean load: its force blocks' (xfrc_applied is linear in the pipe forces)
            coupling.compute(pump)
            coupling.write_xfrc()
            d.xfrc_applied.take(bodies, axis=0, out=rows[k])
            for j in range(1, coupling.force_blocks):
                coupling.hold_block(j)
                rows[k] += d.xfrc_applied[bodies]
            rows[k] /= coupling.force_blocks
        k += 1
        c = pump.stroke_count()
        if c != last:
            last = c
            if k > n_ramp + n_settle:
                boundaries.append(k)
                if len(boundaries) == 3:
                    break
        if k >= cap:
            raise InputError(f"--steady: the pump made too few strokes at {sc.pump.stroke_frequency_hz} Hz to "
                             f"start on its orbit (in {k * Tc:.0f} s)")
    i0, i1 = boundaries[0], boundaries[2]
    x = rows[i0:i1].reshape(i1 - i0, -1)  # (M, 6 nb): the forces over the last cycle, acting over (j-1, j) Tc
    M_s = i1 - i0
    T_cycle = M_s * Tc
    tau = (np.arange(i0, i1) + 0.5 - i1) * Tc  # each row's mid-interval instant, t = 0 at the start
    N = min(n_harmonics, M_s // 2 - 1)
    w = 2 * np.pi * np.arange(N + 1) / T_cycle
    Ecoef = np.exp(-1j * np.outer(w, tau)) * (2.0 / M_s)
    Ecoef[0] *= 0.5
    C = Ecoef @ x  # (N+1, 6 nb) complex force harmonics at t = 0
    # the generalised forces: G (nv, 6 nb) from the bodies' CoM Jacobians at the equilibrium
    from boompump.boom.modal import linearize

    mujoco.mj_forward(m, d)
    nv = m.nv
    G = np.zeros((nv, len(bodies) * 6))
    jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
    for j, b in enumerate(bodies):
        mujoco.mj_jacBodyCom(m, d, jacp, jacr, int(b))
        G[:, 6 * j:6 * j + 3] = jacp.T
        G[:, 6 * j + 3:6 * j + 6] = jacr.T
    Q = C @ G.T  # (N+1, nv)
    lin = linearize(physics)
    dq = np.zeros(nv)
    dv = np.zeros(nv)
    for n in range(N + 1):
        X = np.linalg.solve(lin.K - w[n] ** 2 * lin.M + 1j * w[n] * lin.R, Q[n])
        dq += X.real
        dv += (1j * w[n] * X).real
    mujoco.mj_integratePos(m, d.qpos, dq, 1.0)
    d.qvel[:] = dv
    mujoco.mj_forward(m, d)
    coupling.update_path()
    coupling.compute(pump)
    coupling.write_xfrc()
    return {"cycle_period_s": T_cycle, "pump_presimulated_s": k * Tc, "harmonics": int(N),
            "start_offset_rad": float(np.abs(dq).max()), "start_velocity_rad_s": float(np.abs(dv).max())}


# ------------------------------------------------------------------------------------------------ convergence
class StrokeMonitor:
    """Per-stroke statistics of a running co-simulation and the convergence test of a `SteadyStop` (module
    docstring). `stroke` is called at each stroke boundary with the recorder's current row; it returns True when
    the run has converged. Preallocated for the cap; the per-stroke read-out converts that stroke's raw rows."""

    def __init__(self, stop: SteadyStop, recorder, physics, max_strokes: int):
        self.stop = stop
        self.recorder = recorder
        boom = physics.boom
        nl = boom.n_links
        bus = recorder._bus
        self._acc = [bus.index(f"{boom.links[li].name}_tip_acceleration_x_m_s2") for li in (min(2, nl - 1), nl - 1)]
        n_sec = len(boom.sections.hot_spots) if recorder.loads is not None else 0
        self.n_sections = n_sec
        # per stroke: tip3 ms, tip3 max, tip5 ms, tip5 max, then per section: top min, top max, bottom min, bottom max
        self._per = np.zeros((max_strokes + 2, 4 + 4 * n_sec))
        self._win = np.zeros((max_strokes + 2, 4 + 2 * n_sec))  # window statistics after each stroke
        self._judged = np.ones(4 + 2 * n_sec, dtype=bool)  # the statistics convergence is judged on: not the peaks
        self._judged[[1, 3]] = False
        self._bounds = np.zeros(max_strokes + 3, dtype=np.int64)  # the recorder row each stroke started at
        self._bounds[0] = recorder.row
        self.strokes = 0
        self._first = 0
        self.converged = False

    def stroke(self, row: int) -> bool:
        """The stroke that ends at recorder row ``row`` (exclusive); True when converged."""
        i0, i1 = int(self._bounds[self.strokes]), row
        if i1 <= i0 or self.strokes >= len(self._per) - 2:
            return False
        self._bounds[self.strokes + 1] = row
        rec = self.recorder
        y = rec._bus.from_sensordata(rec._raw_sensor[i0:i1])
        p = self._per[self.strokes]
        for j, a in enumerate(self._acc):
            mag2 = y[:, a] ** 2 + y[:, a + 1] ** 2
            p[2 * j] = mag2.mean()
            p[2 * j + 1] = math.sqrt(mag2.max())
        if self.n_sections:
            loads = rec.loads
            sf = loads.resultants({k: v[i0:i1] for k, v in loads._raw.items()})
            top, bot = sf.stress_top_pa / 1e6, sf.stress_bottom_pa / 1e6
            S = self.n_sections
            p[4:4 + S], p[4 + S:4 + 2 * S] = top.min(axis=0), top.max(axis=0)
            p[4 + 2 * S:4 + 3 * S], p[4 + 3 * S:4 + 4 * S] = bot.min(axis=0), bot.max(axis=0)
        self.strokes += 1
        st = self.stop
        n = self.strokes - st.settle_strokes  # strokes in the window so far (it starts after the settling strokes)
        if n < 1:
            return False
        self._first = self.strokes - max(min(n, st.window_strokes), (n + 1) // 2)  # the window's first stroke
        win = self._per[self._first:self.strokes]
        W = self._win[self.strokes]
        W[0], W[1] = math.sqrt(win[:, 0].mean()), win[:, 1].mean()
        W[2], W[3] = math.sqrt(win[:, 2].mean()), win[:, 3].mean()
        S = self.n_sections
        if S:  # the strokes' mean stress range, each fibre (the window's max - min grows with it, as the peaks)
            W[4:4 + S] = (win[:, 4 + S:4 + 2 * S] - win[:, 4:4 + S]).mean(axis=0)
            W[4 + S:] = (win[:, 4 + 3 * S:4 + 4 * S] - win[:, 4 + 2 * S:4 + 3 * S]).mean(axis=0)
        if n < max(st.window_strokes, st.lookback_strokes + 1):
            return False
        scale = np.maximum(np.abs(W), 1e-6)
        judged = self._judged
        for j in range(1, st.lookback_strokes + 1):
            if (np.abs(W - self._win[self.strokes - j]) > st.tolerance * scale)[judged].any():
                return False
        self.converged = True
        return True

    @property
    def window_start_row(self) -> int:
        """The recorder row at which the window (the last half of the whole strokes after the settling strokes, at
        least ``window_strokes``) begins."""
        return int(self._bounds[self._first])

    def summary(self, sample_interval_s: float) -> dict:
        """What the stop did: strokes simulated, converged, the window's start (s) and the rule."""
        st = self.stop
        return {"strokes_simulated": int(self.strokes), "converged": bool(self.converged),
                "window_start_s": self.window_start_row * sample_interval_s, "tolerance": st.tolerance,
                "window_strokes": st.window_strokes, "lookback_strokes": st.lookback_strokes,
                "max_duration_s": st.max_duration_s}
