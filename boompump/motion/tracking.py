"""Feedback during a planned move: the controller regulates the deviation from the plan, not from its design pose.

A controller of `boompump.controllers` (an LQG, scheduled or not) regulates the sensor vector about its design
equilibrium ``y_ref`` (its bias states absorb a constant offset, slowly: 0.03 Hz). During a 5 m move the
inclinations, strokes and forces leave that equilibrium by far more than the biases follow, so the controller
fights the move (final tip errors of 0.55-0.99 m before this wrapper). `PlannedReference` gives it the planned move
as its reference:

    y_seen(t) = y(t) − (y_plan(t − τ_v) − y_plan(0))

with y_plan(σ) the sensor vector at the static rest of the plan's pose at σ (`boompump.boom.sensors.SensorBus` on
`BoomPhysics.set_configuration` at the path's points, a cubic spline in σ), σ(t) the move's own time law, and τ_v
the valves' time constant (the stroke servo's lag, by which the boom follows its commands). The controller so sees
only what the move leaves beside the plan (the vibration, the lag beyond τ_v) and damps that; its correction stays
near zero at the end (the final tip error is the open-loop one). A scheduled controller's blend (`Scheduled`)
still follows the *measured* strokes; only its error signal is shifted, and its ``y_ref`` is held at the start's
blend so the blend does not step the error.

The interface is the one `boompump.cosim.control_loop.ControlLoop` uses (``sample_time_s``, ``sensor_names``,
``reset``, ``output``, ``advance``); the reference is sampled at the controller's rate before the run, so a sample
allocates nothing but the scheduled blend's own work.
"""

from __future__ import annotations

import numpy as np


def planned_sensors(move, sigma_points=None) -> np.ndarray:
    """(len(plan.sigma), n_sensors) the sensor vector at the static rest of each of the plan's poses."""
    from boompump.boom.physics import BoomPhysics
    from boompump.boom.sensors import SensorBus

    plan = move.plan
    p = BoomPhysics(move.boom, angles_deg=list(np.degrees(plan.angles_rad[0])))
    bus = SensorBus(p)
    out = np.zeros((len(plan.sigma), bus.n))
    import mujoco

    for i, q in enumerate(plan.angles_rad):
        p.set_configuration(angles_rad=q)
        mujoco.mj_forward(p.model, p.data)
        bus.read(out[i])
    return out, tuple(bus.names)


class PlannedReference:
    """``controller`` tracking the planned move of ``commands`` (module doc)."""

    def __init__(self, controller, move, commands, lag_s: float | None = None):
        from scipy.interpolate import CubicSpline

        self.inner = controller
        self.sample_time_s = controller.sample_time_s
        self.sensor_names = controller.sensor_names
        ys, names = planned_sensors(move)
        if tuple(names) != tuple(self.sensor_names):
            raise ValueError("PlannedReference: the controller's sensors are not the boom's sensor vector")
        tau = (float(np.mean([j.cylinder.valve_time_constant_s for j in move.boom.joints if j.cylinder is not None]))
               if lag_s is None else lag_s)
        # the move's σ(t), recovered from the commands: the plan's commands are monotone in σ along the path's
        # largest stroke change, so σ at a command sample is its share of that stroke's travel
        u = commands.commands_m
        c = int(np.argmax(np.abs(u[-1] - u[0])))
        span = u[-1, c] - u[0, c]
        sigma_u = np.clip((u[:, c] - u[0, c]) / span, 0.0, 1.0) if abs(span) > 1e-9 else np.zeros(len(u))
        spline = CubicSpline(move.plan.sigma, ys, axis=0)
        n = int(np.ceil((commands.end_s + tau) / self.sample_time_s)) + 2
        t = np.arange(n) * self.sample_time_s - tau
        sig = np.interp(t, commands.start_s + np.arange(len(u)) * commands.dt_s, sigma_u, left=0.0, right=1.0)
        shift = spline(sig) - ys[0]
        self._shift = np.ascontiguousarray(shift)
        self._k = 0
        self._y = np.zeros(len(self.sensor_names))
        self._y_ref = None

    def __getattr__(self, name):  # the rest of the inner controller's attributes (info, description, ...)
        return getattr(self.__dict__["inner"], name)

    def _seen(self, y):
        k = min(self._k, len(self._shift) - 1)
        np.subtract(y, self._shift[k], out=self._y)
        return self._y

    def reset(self, y=None) -> None:
        self._k = 0
        self.inner.reset(y)
        self._y_ref = self.inner.y_ref.copy()

    def output(self, y):
        from boompump.controllers.base import LinearController

        c = self.inner
        if hasattr(c, "schedule"):
            c.schedule(y)  # the blend follows the measured strokes
            c.y_ref[...] = self._y_ref  # the error's reference stays the start's
        return LinearController.output(c, self._seen(y))

    def advance(self, u_applied) -> None:
        self.inner.advance(u_applied)
        self._k += 1
