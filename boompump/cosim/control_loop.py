"""A controller in the co-simulation's loop: noisy sensors in, limited and held stroke corrections out.

The controller (any design of `boompump.controllers`: ``sample_time_s``, ``sensor_names``, ``reset``, ``output``,
``advance``) sees only the realistic sensor vector of `boompump.boom.sensors`, with the white, seeded noise of
`SensorNoise` added; its correction (m) is limited by `ActuatorLimits` (magnitude, rate from the valve's rated flow,
and the cylinder's stroke range together with the operator's command) and held until the next sample.
"""

from __future__ import annotations

import numpy as np

from boompump.boom.cylinders import ActuatorLimits
from boompump.boom.sensors import SensorNoise, force_noise_areas
from boompump.pump._jit import njit


@njit
def _maximum(a, b):
    """np.maximum of two floats (a NaN wins)."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit
def _minimum(a, b):
    """np.minimum of two floats (a NaN wins)."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit
def limit_kernel(u, u_operator, u_lo, u_hi, lim, max_step, correction):
    """`ControlLoop.update`'s limits, element by element as its former numpy calls: the stroke range with the
    operator's command, the magnitude ``lim``, the rate ``max_step`` from the last ``correction``; ``u`` clipped into
    ``correction`` (in place). Returns whether any element was limited."""
    sat = False
    for i in range(u.shape[0]):
        c = correction[i]
        lo = _maximum(_maximum(u_lo[i] - u_operator[i], -lim), c - max_step[i])
        hi = _minimum(_minimum(u_hi[i] - u_operator[i], lim), c + max_step[i])
        x = u[i]
        if x < lo or x > hi:
            sat = True
        correction[i] = _minimum(_maximum(x, lo), hi)
    return sat


class ControlLoop:
    """A controller in the loop: noisy sensors in, limited and held corrections out (see the module doc)."""

    def __init__(self, controller, bus, physics, noise: SensorNoise | None = SensorNoise(),
                 limits: ActuatorLimits = ActuatorLimits(), start: str = "bumpless", stroke_counter=None):
        """``start``: "bumpless" (the controller starts in the steady state that holding its first measurement
        would give, so it applies no correction at the first sample, whatever the pose) or "rest" (its state is
        zero: it takes the design equilibrium as the reference, e.g. to judge a release from a deflected pose).
        ``stroke_counter``: a callable returning the pump's changeover count (its end-of-stroke sensor trips), fed
        with the simulated time to a controller that has a ``stroke_clock`` (`boompump.controllers.harmonic`)."""
        if start not in ("bumpless", "rest"):
            raise ValueError(f"ControlLoop start: 'bumpless' or 'rest', got {start!r}")
        self.start = start
        self.controller = controller
        self.bus = bus
        self.sample_time_s = controller.sample_time_s
        if tuple(controller.sensor_names) != tuple(bus.names):
            raise ValueError("controller: its sensors do not match the boom's sensor vector")
        cyl = [physics.boom.joints[j].cylinder for j in physics.cylinder_joints]
        areas = np.array([c.piston_area_m2 for c in cyl])
        self.noise_std = (noise.std_for(bus.names, force_noise_areas(physics.boom, physics.cylinder_joints))
                          if noise is not None else np.zeros(bus.n))
        self._rng = np.random.default_rng(noise.seed if noise is not None else 0)
        self._noise = np.zeros(bus.n)
        self._y = np.zeros(bus.n)
        self.limits = limits
        self._max_step = limits.valve_flow_m3_s / areas * self.sample_time_s
        self.correction = np.zeros(len(cyl))
        m = physics.model
        self._u_lo = m.actuator_ctrlrange[physics.actuators, 0].copy()
        self._u_hi = m.actuator_ctrlrange[physics.actuators, 1].copy()
        self.saturated_samples = 0
        self.samples = 0
        self._started = False
        self._clock = getattr(controller, "stroke_clock", None) if stroke_counter is not None else None
        self._stroke_counter = stroke_counter
        self._data = physics.data

    def measure(self) -> np.ndarray:
        """The sensor vector with noise (the controller's view)."""
        self.bus.read(self._y)
        if self.noise_std.any():
            self._rng.standard_normal(out=self._noise)
            self._noise *= self.noise_std
            self._y += self._noise
        return self._y

    def update(self, u_operator: np.ndarray) -> np.ndarray:
        """One controller sample: measure, compute, limit; returns the correction to hold until the next sample."""
        y = self.measure()
        c = self.controller
        if self._clock is not None:
            self._clock.observe(self._stroke_counter(), self._data.time)
        if not self._started:
            c.reset(y if self.start == "bumpless" else None)
            self._started = True
        u = c.output(y)
        # stroke range with the operator's command, magnitude, rate (valve flow); one compiled call
        sat = limit_kernel(np.asarray(u, dtype=float), u_operator, self._u_lo, self._u_hi,
                           float(self.limits.max_correction_m), self._max_step, self.correction)
        c.advance(self.correction)
        self.samples += 1
        self.saturated_samples += sat
        return self.correction
