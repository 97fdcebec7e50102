"""The lateral LQG through the slew drive inside the co-simulation (`boompump.cosim.control_loop.LateralLoop`).

The built-in `slew` scenario (boom40-spatial, long-span, 30° from 1 to 8 s, then ring-down), open loop and with
``make_controller("lqg-lateral")`` in the loop: the residual lateral tip vibration after the stop (RMS of the lateral
tip position about its mean from the slew's end) is cut by at least 15 dB (issue 16's floor), the slew command never
moves faster than the drive's maximum rate, and the washout brings the turret back to the operator's 30°.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from boompump.boom.boomfile import load_boom
from boompump.controllers import make_controller
from boompump.cosim.scenario import load_scenario
from boompump.cosim.simulation import CoSimulation


def _run(controller, config="long-span"):
    sc = dataclasses.replace(load_scenario("slew"), config=config)
    sim = CoSimulation(sc, controller=controller)
    res = sim.run(progress=False)
    assert res.status == "complete"
    t = np.asarray(res.time_s)
    end = sc.slews[0].start_s + sc.slews[0].duration_s
    after = t > end
    y = np.asarray(res.signals["tip5_lateral_position"])[after]
    cmd = np.asarray(res.signals["slew_angle_command"])
    return sim, sc, t, float(np.sqrt(np.mean((y - y.mean()) ** 2))), cmd


@pytest.mark.slow
def test_the_lateral_lqg_in_the_loop_cuts_the_slew_stop_residual_within_the_drive():
    boom = load_boom("boom40-spatial")
    _, sc, t, open_rms, open_cmd = _run(None)
    sim, _, _, closed_rms, cmd = _run(make_controller("lqg-lateral", boom, "long-span"))
    db = 20 * math.log10(closed_rms / open_rms)
    print(f"slew-stop residual: open {open_rms * 1e3:.0f} mm, lqg-lateral {closed_rms * 1e3:.0f} mm ({db:.1f} dB)")
    assert db <= -15.0
    slew = boom.spatial.slew
    rate = np.abs(np.diff(cmd)) / np.diff(t)
    plan_rate = np.abs(np.diff(open_cmd)) / np.diff(t)
    assert plan_rate.max() <= slew.max_rate_rad_s * (1 + 1e-6)
    assert rate.max() <= 2 * slew.max_rate_rad_s  # the plan's rate plus the correction's, each within the limit
    assert sim.control_loop.samples > 0
    target = math.radians(sc.slews[0].to_deg)
    last = t > t[-1] - 10.0
    offset = float(np.mean(cmd[last]) - target)
    print(f"slew command over the last 10 s: {math.degrees(offset):+.3f} deg off the operator's on average")
    assert abs(offset) < math.radians(0.1)  # the washout: back on the operator's command (without it: 1.35 deg off)
    before = t < sc.slews[0].start_s  # the boom at rest, the sensors noisy: the correction stays small
    assert np.abs(cmd[before]).max() < math.radians(0.15)


def test_a_lateral_controller_on_a_planar_boom_is_refused():
    from boompump.errors import InputError

    boom = load_boom("boom40-spatial")
    ctl = make_controller("lqg-lateral", boom, "long-span", scheduled=False)
    with pytest.raises(InputError, match="slew drive"):
        CoSimulation(dataclasses.replace(load_scenario("pumping"), duration_s=1.0), controller=ctl)


class _Wave:
    """A stand-in lateral controller: a square wave or a raised cosine a (1 − cos ωt) of slew correction (rad),
    whatever it measures."""

    sample_time_s, name, n_commands = 0.01, "wave", 1

    def __init__(self, names, amplitude_rad, f_hz, square):
        self.sensor_names, self.a, self.f, self.square, self.n = names, amplitude_rad, f_hz, square, 0
        self.applied = []

    def reset(self, y=None):
        self.n = 0

    def output(self, y):
        self.n += 1
        s = 2 * math.pi * self.f * self.n * self.sample_time_s
        self.u = self.a * (math.copysign(1.0, math.sin(s)) if self.square else 1.0 - math.cos(s))
        return np.array([self.u])

    def advance(self, u):
        self.applied.append((self.u, float(u[0])))


@pytest.mark.parametrize("square", [True, False])
def test_the_loop_keeps_the_correction_within_the_drive(square):
    """LateralLoop's limits against a controller that asks too much (a ±10° square wave at 0.1 Hz: a 10° step in one
    sample) and one that asks little (0.05° (1 − cos) at 0.2 Hz: at most 0.063°/s, 0.079°/s²), washout off: the
    applied correction's rate and acceleration never exceed the drive's [slew] 6°/s and 5°/s², and the large one
    reaches both; the small one passes untouched (no sample limited, the applied correction the controller's to
    1e-12)."""
    from boompump.coupling.linear_model import linear_model

    boom = load_boom("boom40-spatial")
    names = linear_model("long-span", boom=boom).output_names
    ctl = _Wave(names, math.radians(10.0 if square else 0.05), 0.1 if square else 0.2, square)
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=6.0, config="long-span")
    sim = CoSimulation(sc, boom=boom, controller=ctl)
    sim.control_loop._leak = 0.0  # washout off: the correction to apply is the controller's
    assert sim.run(progress=False).status == "complete"
    u, c = np.array(ctl.applied).T
    rate = np.diff(c) / ctl.sample_time_s
    acc = np.diff(rate) / ctl.sample_time_s
    slew = boom.spatial.slew
    print(f"square={square}: peak rate {np.degrees(np.abs(rate).max()):.3f} deg/s, acceleration "
          f"{np.degrees(np.abs(acc).max()):.3f} deg/s2, {sim.control_loop.saturated_samples} of "
          f"{sim.control_loop.samples} samples limited")
    assert np.abs(rate).max() <= slew.max_rate_rad_s * (1 + 1e-9)
    assert np.abs(acc).max() <= slew.max_acceleration_rad_s2 * (1 + 1e-9)
    if square:
        assert sim.control_loop.saturated_samples > 0.2 * sim.control_loop.samples
        assert np.abs(acc).max() > 0.99 * slew.max_acceleration_rad_s2  # the limits are reached, not undershot
        assert np.abs(rate).max() > 0.99 * slew.max_rate_rad_s
    else:
        assert sim.control_loop.saturated_samples == 0 and np.abs(c - u).max() < 1e-12
