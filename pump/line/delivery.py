"""The pump delivering into the compressible line: `Delivery(pump, line)`, both advanced together.

Coupling (issue 14, item 2): within each ``advance(dt)`` the two models exchange every ``exchange_step_s`` (about
one cell's transit time, 1 ms by default). Over an exchange interval the line's inlet answers an inlet velocity v
with the pressure

    p = J + Z v,   Z = rho(p_0) c(p_0)  (Pa s/m),   J = p_0 + dp_half - Z v_1  (`inlet_impedance`)

from its state at the start of the interval (p_in, v_in, cell 0's pressure p_0): the acoustic impedance of a pipe
end, the same relation the method of characteristics uses at a boundary. The pump's kernel
(`boompump.pump.model.advance_kernel`, with lmode = 1) takes it into its implicit piston solve: the delivery
piston pushes the charge (its cylinder's concrete and fill voids, a compressible volume) and the charge pushes the
line, so the piston, the oil, the charge and the line's inlet move together, implicitly, in every internal step.
Then the line advances the interval with the pump's mean inlet velocity over it (volume-consistent: the line
receives what left the charge). The scheme is explicit only in J, over one transit time of the first cell, as at
any characteristics boundary; halving the exchange step changes the steady tip response by < 1 % (tests).

With numba the whole exchange loop is one compiled call (`delivery_kernel`); without it the same function runs as
Python (slow but identical).
"""

from __future__ import annotations

import math

import numpy as np

from boompump.errors import InputError
from boompump.pump._jit import JIT_ACTIVE, njit
from boompump.pump.line import kernel as K
from boompump.pump.line.column import CompressibleLine
from boompump.pump.line.material import wave_speed
from boompump.pump.model import Pump, advance_kernel


@njit
def inlet_impedance(kc, st, sc):
    """(J, Z) of the line's inlet from its current state: Z = rho c at cell 0's pressure p_0 (Pa s/m) and
    J = p_0 + dp_half - Z v_1 (Pa; v_1 the velocity of the face between cells 0 and 1, dp_half the friction and
    weight of the half cell between the inlet and cell 0's centre, as the line's own inlet pressure has them, the
    friction linearised at the last inlet velocity, its slope added to Z): the inlet pressure of a velocity v into
    cell 0 is p_0 + dp_half + Z (v - v_1), the characteristic relation across the half cell. (J from the inlet's own
    p_in - Z v_in would carry the half cell's inertia rho ds/2 dv/dt of the last interval, lagged: at low pressure,
    where Z is small, that lag made the exchange oscillate.)"""
    p0 = st[K.P, 0]
    mu0 = st[K.M, 0] / kc[K.DS]
    rho = mu0 / (kc[K.AREA] * (1.0 + p0 * kc[K.WALL]))
    if rho <= 0.0:
        rho = kc[K.RHO0]
    z = rho * wave_speed(p0, kc[K.RHO0], kc[K.ALPHA], kc[K.KM], kc[K.WALL], kc[K.PATM])
    # the half cell from the inlet to cell 0's centre: its weight, and its friction linearised at the inlet's last
    # velocity v0 (implicit: its slope joins Z; explicit, it would make the exchange oscillate at low pressure,
    # where 0.5 ds k2 is as large as rho c)
    v0 = sc[K.VIN]
    half_ds = 0.5 * kc[K.DS]
    slope = half_ds * K.friction_slope(v0, kc[K.K1], kc[K.K2], kc[K.VEPS])
    half = half_ds * K.friction(v0, kc[K.K1], kc[K.K2], kc[K.VEPS]) - slope * v0 + \
        rho * kc[K.GRAV] * (st[K.ZC, 0] - sc[K.ZIN])
    return p0 + st[K.Q, 0] + half - z * st[K.V, 1], z + slope


@njit
def delivery_kernel(pk, state, dt_s, q, p_in, acc, h_ad, relief, kc, st, sc, gp, op, forces, n_exchange, means,
                    average):
    """``n_exchange`` exchanges of dt_s / n_exchange each: the pump (`advance_kernel`, head 0: the line carries the
    gravity) on the line's (J, Z), then the line (`kernel.step_kernel`, flow inlet) with the pump's mean inlet
    velocity. ``forces`` ends as the pipe forces at t + dt_s. ``means`` (n_blocks, n_forces, 2), n_exchange a
    multiple of n_blocks: with ``average``, block b's mean pipe forces over its n_exchange / n_blocks exchanges (the
    trapezoidal rule on the exchanges, the forces at the block's start its first node: what a held load must be to
    give the boom the block's impulse); else every block the end forces. Returns the pump's
    ``(state, p_in, acc, h_ad, relief)``."""
    h = dt_s / n_exchange
    nf = forces.shape[0]
    nb = means.shape[0]
    per = n_exchange // nb
    i = 0
    for b in range(nb):
        if average:
            for r in range(nf):
                means[b, r, 0] = 0.5 * forces[r, 0]
                means[b, r, 1] = 0.5 * forces[r, 1]
        for e in range(per):
            j_in, z_in = inlet_impedance(kc, st, sc)
            state, p_in, acc, h_ad, relief = advance_kernel(pk, state, h, 0.0, q, p_in, acc, h_ad, relief, j_in,
                                                            z_in)
            # (from the second exchange on, the line's shock viscosity of the last exchange's outputs still holds)
            K.step_kernel(kc, st, sc, gp, op, forces, h, 0, state[24], average or i == n_exchange - 1, i > 0)
            i += 1
            if average:
                w = 0.5 if e == per - 1 else 1.0
                for r in range(nf):
                    means[b, r, 0] += w * forces[r, 0]
                    means[b, r, 1] += w * forces[r, 1]
        if average:
            inv = 1.0 / per
            for r in range(nf):
                means[b, r, 0] *= inv
                means[b, r, 1] *= inv
    if not average:
        for b in range(nb):
            for r in range(nf):
                means[b, r, 0] = forces[r, 0]
                means[b, r, 1] = forces[r, 1]
    return state, p_in, acc, h_ad, relief


@njit
def path_delivery_kernel(points, pts, fpoints, pk, state, dt_s, q, p_in, acc, h_ad, relief, kc, st, sc, gp, op, forces,
                         n_exchange, means, average):
    """`CompressibleLine.set_path_points` (``points`` copied into the line's ``pts``, `kernel.geometry_kernel`) and
    `delivery_kernel` in one call. Returns ``(state, p_in, acc, h_ad, relief, L_path)``; with a path of zero length
    (L_path <= 0) nothing is advanced (the caller raises)."""
    for k in range(pts.shape[0]):
        pts[k, 0] = points[k, 0]
        pts[k, 1] = points[k, 1]
    total = K.geometry_kernel(kc, st, sc, gp, fpoints, pts)
    if not total > 0.0:
        return state, p_in, acc, h_ad, relief, total
    state, p_in, acc, h_ad, relief = delivery_kernel(pk, state, dt_s, q, p_in, acc, h_ad, relief, kc, st, sc, gp, op,
                                                     forces, n_exchange, means, average)
    return state, p_in, acc, h_ad, relief, total


class Delivery:
    """A `Pump` (built with ``into_line=True``) feeding a `CompressibleLine`; ``advance(dt_s)`` moves both.

    The pump's read-outs (inlet pressure: the charge's, at the S-valve outlet; concrete velocity: the line's inlet
    velocity) and the line's (pressure, velocity and flow at every pipe point, the pipe forces) describe the state
    after the call. ``means`` ((force_blocks, n_forces, 2), N): with ``average_forces``, the pipe forces' mean over
    each of the call's ``force_blocks`` equal parts (trapezoidal on the exchanges: the load that, held over its part,
    gives the boom the part's impulse), else their value at the call's end. This class reads the pump's kernel state
    directly (same package: the pump's stepping is the kernel's, not a copy)."""

    def __init__(self, pump: Pump, line: CompressibleLine, exchange_step_s: float | None = None,
                 average_forces: bool = False, force_blocks: int = 1):
        if not pump.into_line:
            raise ValueError("Delivery needs a pump built with into_line=True")
        if int(force_blocks) < 1:
            raise ValueError("force_blocks must be at least 1")
        self.pump, self.line = pump, line
        self.average_forces, self.force_blocks = bool(average_forces), int(force_blocks)
        self.exchange_step_s = float(pump.params.exchange_step_s if exchange_step_s is None else exchange_step_s)
        self.means = np.zeros((self.force_blocks, *line.forces_n.shape))
        if JIT_ACTIVE and not delivery_kernel.signatures:
            # compile (or load from numba's cache) once per process, on copies: nothing of the models changes
            delivery_kernel(pump._kernel_k, pump._state, 1e-6, pump.oil_flow_m3_s, pump._p_in, pump._a_col,
                            pump._h_ad, pump._relief, line._kc.copy(), line._st.copy(), line._sc.copy(),
                            line._gp.copy(), line._op.copy(), line.forces_n.copy(), 1, self.means.copy()[:1], False)
        if JIT_ACTIVE and not path_delivery_kernel.signatures:
            path_delivery_kernel(line._pts.copy(), line._pts.copy(), line.points_m.copy(), pump._kernel_k,
                                 pump._state, 1e-6, pump.oil_flow_m3_s, pump._p_in, pump._a_col, pump._h_ad,
                                 pump._relief, line._kc.copy(), line._st.copy(), line._sc.copy(), line._gp.copy(),
                                 line._op.copy(), line.forces_n.copy(), 1, self.means.copy()[:1], False)

    def _exchanges(self, dt_s: float) -> int:
        """Exchanges for dt_s: at most ``exchange_step_s`` apart, a multiple of ``force_blocks``."""
        nb = self.force_blocks
        return nb * max(1, int(math.ceil(dt_s / (self.exchange_step_s * nb) - 1e-9)))

    def advance(self, dt_s: float) -> None:
        """Advance the pump and the line by dt_s (s), exchanging every ``exchange_step_s`` (or more often, so that
        the exchanges are equal)."""
        pump, line = self.pump, self.line
        pump._state, pump._p_in, pump._a_col, pump._h_ad, pump._relief = delivery_kernel(
            pump._kernel_k, pump._state, float(dt_s), pump.oil_flow_m3_s, pump._p_in, pump._a_col, pump._h_ad,
            pump._relief, line._kc, line._st, line._sc, line._gp, line._op, line.forces_n, self._exchanges(dt_s),
            self.means, self.average_forces)

    def advance_on_path(self, dt_s: float, points_m) -> None:
        """`CompressibleLine.set_path_points` (points_m: (n_points, 2), float64, C-contiguous) then `advance`, in one
        compiled call (the co-simulation's coupling step)."""
        pump, line = self.pump, self.line
        pump._state, pump._p_in, pump._a_col, pump._h_ad, pump._relief, total = path_delivery_kernel(
            points_m, line._pts, line.points_m, pump._kernel_k, pump._state, float(dt_s), pump.oil_flow_m3_s,
            pump._p_in, pump._a_col, pump._h_ad, pump._relief, line._kc, line._st, line._sc, line._gp, line._op,
            line.forces_n, self._exchanges(dt_s), self.means, self.average_forces)
        if not total > 0.0:
            raise InputError("pipe path has zero length")

    def reset(self) -> None:
        """Pump at its reset state, line at rest (hydrostatic, full)."""
        self.pump.reset()
        self.line.reset()
