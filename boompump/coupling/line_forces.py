"""The boom/pump interaction through the compressible concrete line (issue 14, item 2): `LineCoupling`.

`PipeCoupling` with the rigid column of eqs. (10)-(11) replaced by `boompump.pump.line.CompressibleLine` on the
same pipe path (the pump outlet, the riser top, one point per link piece and, with a ``[hose]``, the tip bend's and
the hose segments' points to the hose outlet). Each coupling step the line takes the boom's path at t_k, the pump
and the line advance together to t_k + T_c (`boompump.pump.line.delivery.Delivery`: the delivery piston, its
compressible charge and the line's inlet solved together every exchange), and the line's own pipe forces (the wall
shear of each segment's cells, the bend thrusts (p + rho v^2) A (t_in - t_out) with the local pressure, beyond the
column at rest, ``hydrostatic=False``: the boom carries the concrete as mass) go into ``xfrc_applied`` by the
same kernels and body mapping as the rigid forces (the layouts are the same). The boom holds impulses, not
samples: each coupling step is cut into ``force_blocks`` equal blocks (the scenario's ``force_step_s``, 5 ms by
default, set by the co-simulation) and the boom holds each block's mean forces (trapezoidal on the line's
exchanges) over that block (`hold_block`). With the swivel crossing the elbows' thrusts carry the changeover's
transients into the boom above 8 Hz: forces held for a 20 ms coupling step, at its end value or its mean, cut that
band by 40 % (steady long-span tip RMS 0.91-1.04 m/s² against 1.08 at 2 ms), 5 ms blocks keep it
(`benchmarks/pipe_crossing.py coupling`). The head h is then only a read-out:
the line carries gravity cell by cell (full pipe: downhill legs such as the hanging hose regain hydrostatic
pressure, unlike the rigid model's highest-point rule).
"""

from __future__ import annotations

import numpy as np

from boompump.boom.physics import BoomPhysics
from boompump.coupling.pipe_forces import PipeCoupling
from boompump.pump.line import CompressibleLine, LineProperties
from boompump.pump.line.delivery import Delivery
from boompump.pump.model import Pump


def line_properties(params) -> LineProperties:
    """The `LineProperties` of a pump file's [line] section (`PumpParameters`); the static yield gradient
    2 tau_0 / R = 4 tau_0 / D, Pa/m."""
    return LineProperties(air_fraction=params.air_fraction, matrix_bulk_modulus_pa=params.matrix_bulk_modulus_pa,
                          wall_modulus_pa=params.wall_modulus_pa, wall_thickness_m=params.wall_thickness_m,
                          cells=int(params.cells),
                          static_yield_gradient_pa_m=4.0 * params.static_yield_stress_pa / params.pipe_diameter_m)


class LineCoupling(PipeCoupling):
    """`PipeCoupling` whose pipe forces come from the compressible line fed by the pump (module docstring)."""

    def __init__(self, physics: BoomPhysics, pump_params):
        if not pump_params.compressible:
            pump_params = pump_params.replace(line_model="compressible")
        super().__init__(physics, pump_params)
        self.update_path() if self.spatial else self._update_path_numpy()
        self.line = CompressibleLine(self._groups, self.pump_params, line_properties(self.pump_params),
                                     hydrostatic=False)
        # the line's outputs replace PipelineForces' (same layout: one point per group, segments then bends)
        self.forces = self.line
        # the boom holds the mean pipe forces of each force block (its impulse; `Delivery` with average_forces):
        # `hold_block` copies block j into this buffer, which `write_xfrc` writes
        self.held_forces_n = np.zeros_like(self.line.forces_n)
        self._f_out, self._p_out, self._pr_out = self.held_forces_n, self.line.points_m, self.line.pressures_pa
        f, p = self.held_forces_n, self.line.points_m
        self._fxs, self._fzs = f[:, 0], f[:, 1]
        self._px, self._pz = p[:, 0], p[:, 1]
        self._delivery = None
        # the crossovers' lateral force (`boompump.coupling.pipe_spatial`, "The crossover"): the line's velocity at
        # each crossover's pin point before and after a coupling step
        self._cross_v0 = np.zeros(self._n_cross)
        self._cross_v1 = np.zeros(self._n_cross)
        self._cross_pts = self._cross_q if self._n_cross else np.zeros(0, dtype=np.int64)
        Delivery(Pump(self.pump_params, oil_flow_m3_s=0.0, into_line=True), self.line)  # compiles the kernels now

    def advance_pump(self, pump, dt_s: float, head_m: float) -> None:
        """The pump and the line from t_k to t_k + dt_s on the path of the last `update_path` (head_m unused: the
        line carries gravity)."""
        d = self._delivery
        if d is None or d.pump is not pump or d.force_blocks != self.force_blocks:
            d = self._delivery = Delivery(pump, self.line, average_forces=True, force_blocks=self.force_blocks)
        if self._n_cross:
            np.take(self.line.velocities_m_s, self._cross_pts, out=self._cross_v0)
        d.advance_on_path(dt_s, self._points)  # the line's set_path_points and the advance in one compiled call
        np.copyto(self.held_forces_n, d.means[0])
        if self._n_cross:  # the step's mean dv/dt at each pin (its impulse), held over the step's blocks
            np.take(self.line.velocities_m_s, self._cross_pts, out=self._cross_v1)
            np.subtract(self._cross_v1, self._cross_v0, out=self._cross_acc)
            self._cross_acc *= 1.0 / dt_s

    def hold_current(self) -> None:
        """Hold the line's forces as they are now (after a direct `CompressibleLine.reset` or step, outside the
        co-simulation's advance) for the next `write_xfrc`."""
        np.copyto(self.held_forces_n, self.line.forces_n)

    def hold_block(self, j: int) -> None:
        """The mean pipe forces of the last advance's block ``j`` (of `force_blocks`) into xfrc_applied."""
        np.copyto(self.held_forces_n, self._delivery.means[j])
        self.write_xfrc()

    def start(self, pump) -> None:
        """The line at rest on the path of the last `update_path` (hydrostatic, full), held by the pump: the
        connected cylinder's charge compressed to the line's inlet pressure (else the column would first flow back
        into a charge at atmospheric pressure)."""
        self.line.set_path_points(self._points)
        self.line.reset()
        np.copyto(self.held_forces_n, self.line.forces_n)
        self._cross_acc[:] = 0.0
        pump.settle_charge(self.line.inlet_pressure_pa)

    def compute(self, pump) -> None:
        """Nothing to do: the line's last step wrote its pipe forces (`advance_pump`)."""

    def exchange(self, pump) -> float:
        """The path from the current MjData and the line's pipe forces into xfrc_applied; returns the head, m."""
        self.update_path()
        self.write_xfrc()
        return self.head_m()


def make_pump(coupling: PipeCoupling, **kwargs) -> Pump:
    """The pump for this coupling: feeding the line (`LineCoupling`) or against the rigid column (`PipeCoupling`);
    ``kwargs`` as `Pump` (oil_flow_m3_s or stroke_frequency_hz)."""
    return Pump(coupling.pump_params, into_line=isinstance(coupling, LineCoupling), **kwargs)


def make_coupling(physics: BoomPhysics, pump_params) -> PipeCoupling:
    """The coupling a pump file asks for: `LineCoupling` for line.model = "compressible", else `PipeCoupling`."""
    return LineCoupling(physics, pump_params) if pump_params.compressible else PipeCoupling(physics, pump_params)
