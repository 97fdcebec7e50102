"""The boom's rest under gravity *and* the full, stopped line's static pipe forces.

`BoomPhysics.set_configuration` trims a pose under gravity alone: the stroke commands (the oil columns' set-points)
that hold the main joints at their angles. The co-simulation starts there, then its pre-roll fills the line and
holds it at the pump's charge pressure, and the line's static pipe forces (the bend thrusts of that pressure beyond
the hydrostatic column, a few kN: +3.7 kN up in m-fold) are switched on at t = 0 onto a boom trimmed without them.
The boom then rings about a rest 30-40 mm away (the oil columns compress, the links bend) with its light damping:
+82 mm at t = 1 s in m-fold. That was the "resting tip offset" of every motion strategy (issue 17).

What this module does about it:

* `settle` solves the boom's static equilibrium under gravity and its ``xfrc_applied`` with the oil columns'
  set-points held (Newton on every degree of freedom, the generalised force ``qfrc_smooth`` at rest driven to zero).
  `simulate.TrajectorySimulation` calls it after the co-simulation's own pre-roll, on the forces the pre-roll
  wrote: the move starts from the rest the co-simulation really has (m-fold: tip at rest to 0.05 mm over 12 s
  instead of ringing by ±60 mm), and the evaluation's final rest is the run's last state settled the same way.
* `LineLoads` gives those pipe forces at any pose by the co-simulation's own coupling and pre-roll, for a look
  at them outside a run. They are *not* put into the IK's sag compensation: the stopped line's static state (its
  pressure held by the concrete's yield stress, with a vacuum near the top) is not a smooth function of the pose.
  Along the long-span -5 m line the tip offset it gives jumps between 0 and 179 mm from one path point to the
  next, and at some poses a bend next to the riser top carries 460 kN after the line's reset
  (a coupling-side anomaly, reported in docs/motion.md). A move's target is therefore the co-simulation's
  resting start tip plus the move (`evaluate`), and the line-load offset the move carries along is measured
  (the final tip error), not predicted.
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.errors import InputError

PREROLL_S = 2.0  # as the co-simulation's `_preroll`


def settle(physics, tol_n: float = 1e-6) -> None:
    """The static equilibrium of ``physics`` under gravity and its ``xfrc_applied`` with the actuator states (the
    stroke set-points) and controls held: every joint position solved (Newton, finite-difference stiffness), the
    velocities zero. Raises `InputError` if it does not converge."""
    m, d = physics.model, physics.data
    d.qvel[:] = 0.0
    d.qfrc_applied[:] = 0.0  # the Rayleigh alpha M qdot term (`BoomPhysics.step`): zero at rest
    d.qacc_warmstart[:] = 0.0
    nv = m.nv
    if m.nq != nv:
        raise InputError("rest: only hinge and slide joints (nq == nv) are supported")

    def residual():
        mujoco.mj_forward(m, d)
        return d.qfrc_smooth.copy()  # passive - bias + applied + actuator + J^T xfrc_applied

    q = d.qpos.copy()
    r = residual()
    jac = np.empty((nv, nv))
    for it in range(12):
        if np.max(np.abs(r)) < tol_n:
            break
        if it < 3:  # the stiffness barely changes over a few cm: reuse it after three passes
            for c in range(nv):
                d.qpos[:] = q
                d.qpos[c] += 1e-7
                jac[:, c] = (residual() - r) / 1e-7
        q = q - np.linalg.solve(jac, r)
        d.qpos[:] = q
        r = residual()
    else:
        raise InputError(f"rest: no static equilibrium under the line's forces (residual {np.max(np.abs(r)):.3g} N)")
    d.qpos[:] = q
    mujoco.mj_forward(m, d)


class LineLoads:
    """The full, stopped line's static pipe forces on a `BoomPhysics` (module doc), by the co-simulation's coupling."""

    def __init__(self, physics, pump_file: str | None = None):
        from boompump.coupling.line_forces import make_coupling, make_pump
        from boompump.pump import config as pump_config

        self.physics = physics
        self.coupling = make_coupling(physics, pump_config.load_pump(pump_file))
        self._make_pump = make_pump

    def apply(self, coupling_step_s: float = 0.02) -> None:
        """Fill and settle the line on the current pose's path (pump stopped, as the co-simulation's pre-roll) and
        write its pipe forces into the physics' ``xfrc_applied``."""
        c = self.coupling
        pump = self._make_pump(c, oil_flow_m3_s=0.0)
        mujoco.mj_forward(self.physics.model, self.physics.data)
        c.update_path()
        c.start(pump)
        for _ in range(int(round(PREROLL_S / coupling_step_s))):
            c.advance_pump(pump, coupling_step_s, c.head_m())
        c.compute(pump)
        c.write_xfrc()

    def rest(self, passes: int = 1) -> None:
        """The current trim's rest under the line's forces: forces on the pose's path, settle, forces again on the
        settled path (the path moves by a few cm: the second pass changes the rest by well under a millimetre)."""
        for _ in range(passes):
            self.apply()
            settle(self.physics)


def line_offset_m(kin, angles_rad) -> np.ndarray:
    """How far the full stopped line's static forces move the tip at rest at joint angles ``angles_rad`` (rad) with
    the pose's trimmed stroke commands held: (dx, dz) m (a freshly filled line, `LineLoads.rest`; ``kin`` a
    `ik.BoomKinematics`, whose scratch physics it uses). +18/+42 mm in m-fold (+16/+41 with the
    chord crossing), nil in long-span and high-reach."""
    pose = kin.deflected(angles_rad)
    loads = LineLoads(kin.physics)
    loads.rest(2)
    site = kin._tip
    out = kin.physics.data.site_xpos[site][[0, 2]] - pose.tip_m
    kin.physics.data.xfrc_applied[:] = 0.0
    return out
