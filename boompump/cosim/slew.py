"""Slew commands of a scenario (issue 16): the spatial boom's slew angle command as a function of time.

A scenario's ``[[slews]]`` (docs/scenario-file.md)::

    [[slews]]
    start_s = 1.0
    duration_s = 7.0
    to_deg = 30.0               # the slew angle to reach (deg), or by_deg = ... relative to the previous target
    profile = "trapezoidal"     # or "minimum-jerk" (default)

The command u(t) is the control of the position servo ``slew`` (`boompump.boom.mjcf._add_slew_drive`: torque
k (u − ψ) − c ψ̇), set once per coupling step (`SlewSchedule.apply`, held over the step as the cylinders'
commands are). Profiles of a move of Δ in T from θ0 (τ = t − start_s):

* ``minimum-jerk``: θ0 + Δ s(τ/T), s(x) = 10x³ − 15x⁴ + 6x⁵ (zero rate and acceleration at both ends); peak
  rate 1.875 |Δ|/T (at x = 1/2), peak acceleration 10/√3 |Δ|/T² (at x = (3 ± √3)/6).
* ``trapezoidal`` (in rate): the drive's maximum acceleration a for t_a, a constant rate v = a t_a, then −a for
  t_a, with a t_a (T − t_a) = |Δ|: the lowest cruise rate that fits the duration at the drive's acceleration
  limit. It needs T² ≥ 4 |Δ|/a and v ≤ the maximum rate, i.e. T ≥ |Δ|/v_max + v_max/a (|Δ| ≥ v_max²/a) or
  2 √(|Δ|/a).

Both are checked against the boom file's ``[slew] max_rate_deg_s`` and ``max_acceleration_deg_s2`` and the slew
range before the run (`plan_slews`); a move too fast is refused with one line naming its ``duration_s`` and the
shortest duration that would do. After its end a move holds its target exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from boompump.errors import InputError
from boompump.tables import Table

PROFILES = ("minimum-jerk", "trapezoidal")
MJ_PEAK_RATE = 1.875  # max of s'(x) = 30 x² (1 − x)², at x = 1/2
MJ_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)  # max of |s''(x)| = |60 x − 180 x² + 120 x³|, at x = (3 ± √3)/6
_TOL = 1e-9  # relative slack on the limits (a duration computed as the shortest one passes)


@dataclass(frozen=True)
class SlewMove:
    start_s: float
    duration_s: float
    to_deg: float | None = None
    by_deg: float | None = None
    profile: str = "minimum-jerk"


def parse_slews(top: Table) -> tuple[SlewMove, ...]:
    """A scenario's ``[[slews]]``, validated (types, one of to_deg/by_deg, the profile's name, no overlap)."""
    moves = []
    for t in top.array("slews", []):
        targets = [k for k in ("to_deg", "by_deg") if t.has(k)]
        if len(targets) != 1:
            raise InputError(f"{t.path}: give exactly one of to_deg, by_deg")
        start, duration = t.number("start_s", nonneg=True), t.number("duration_s", positive=True)
        value = t.number(targets[0], lo=-720.0, hi=720.0)
        profile = t.string("profile", "minimum-jerk")
        if profile not in PROFILES:
            raise InputError(f"{t.path}.profile: must be one of {', '.join(PROFILES)}, got {profile!r}")
        t.done()
        moves.append(SlewMove(start, duration, profile=profile, **{targets[0]: value}))
    for a, b in zip(moves, moves[1:]):
        if b.start_s < a.start_s + a.duration_s:
            raise InputError(f"slews: slew starting at {b.start_s:g} s overlaps the previous one "
                             f"(ends at {a.start_s + a.duration_s:g} s)")
    return tuple(moves)


def shortest_duration_s(delta_rad: float, profile: str, max_rate: float, max_acceleration: float) -> float:
    """The shortest duration (s) of a move of ``delta_rad`` with ``profile`` within the rate and acceleration limits."""
    d = abs(delta_rad)
    if profile == "minimum-jerk":
        return max(MJ_PEAK_RATE * d / max_rate, math.sqrt(MJ_PEAK_ACCELERATION * d / max_acceleration))
    if d >= max_rate**2 / max_acceleration:
        return d / max_rate + max_rate / max_acceleration
    return 2.0 * math.sqrt(d / max_acceleration)


def peak_rate_and_acceleration(delta_rad: float, duration_s: float, profile: str,
                               max_acceleration: float) -> tuple[float, float]:
    """(peak rate, peak acceleration) of a move (rad/s, rad/s²); the trapezoid's acceleration is the drive's limit."""
    d, T = abs(delta_rad), duration_s
    if profile == "minimum-jerk":
        return MJ_PEAK_RATE * d / T, MJ_PEAK_ACCELERATION * d / T**2
    if d == 0.0:
        return 0.0, 0.0
    ta = _ramp_time(d, T, max_acceleration)
    return max_acceleration * ta, max_acceleration


def _ramp_time(d: float, T: float, a: float) -> float:
    """t_a of the trapezoid, a t_a (T − t_a) = d (the smaller root; cancellation-free form); NaN if T² < 4 d / a."""
    disc = T * T - 4.0 * d / a
    if disc < -_TOL * T * T:
        return math.nan
    return 2.0 * d / a / (T + math.sqrt(max(disc, 0.0)))


class SlewSchedule:
    """The slew angle command of a scenario's moves: `command_at` (rad) and `apply` (into the ``slew`` control)."""

    def __init__(self, moves, slew, start_rad: float = 0.0):
        """``moves``: `SlewMove` s; ``slew``: the boom's `boompump.boom.spatial.Slew`; ``start_rad``: the command
        before the first move. Raises `InputError` (one line naming the move's field) for a target outside the slew
        range or a move too fast for the drive's limits."""
        vmax, amax = slew.max_rate_rad_s, slew.max_acceleration_rad_s2
        lo, hi = slew.angle_limits_rad
        self._segments = []  # (t0, t1, θ0, Δ, T, target, trapezoid: t_a, signed a, signed v; or None)
        theta = start_rad
        for k, mv in enumerate(moves):
            field = "to_deg" if mv.to_deg is not None else "by_deg"
            target = math.radians(mv.to_deg) if mv.to_deg is not None else theta + math.radians(mv.by_deg)
            if not lo - 1e-12 <= target <= hi + 1e-12:
                raise InputError(f"slews[{k}].{field}: the target {math.degrees(target):g} deg is outside the slew "
                                 f"range [{math.degrees(lo):g}, {math.degrees(hi):g}] deg (boom file [slew] "
                                 f"angle_limits_deg)")
            delta, T = target - theta, mv.duration_s
            need = shortest_duration_s(delta, mv.profile, vmax, amax)
            if T < need * (1.0 - _TOL):
                raise InputError(f"slews[{k}].duration_s: {T:g} s is too short to slew {math.degrees(abs(delta)):g} deg "
                                 f"{mv.profile} within the drive's {math.degrees(vmax):g} deg/s and "
                                 f"{math.degrees(amax):g} deg/s^2 (boom file [slew]); it needs at least "
                                 f"{math.ceil(need * 1000.0) / 1000.0:g} s")
            trap = None
            if mv.profile == "trapezoidal":
                ta = min(_ramp_time(abs(delta), T, amax), 0.5 * T)
                a = math.copysign(amax, delta) if delta else 0.0
                trap = (ta, a, a * ta)
            self._segments.append((mv.start_s, mv.start_s + T, theta, delta, T, target, trap))
            theta = target
        self.start_rad = start_rad
        self.final_rad = theta
        self._ctrl = None
        self._actuator = -1

    def command_at(self, t: float) -> float:
        """The slew angle command at time t (rad); scalar arithmetic only (no allocation in the loop)."""
        u = self.start_rad
        for t0, t1, theta0, delta, T, target, trap in self._segments:
            if t < t0:
                return u
            if t >= t1:
                u = target  # exactly
                continue
            tau = t - t0
            if trap is None:
                x = tau / T
                return theta0 + delta * (x * x * x * (10.0 + x * (-15.0 + 6.0 * x)))
            ta, a, v = trap
            if tau < ta:
                return theta0 + 0.5 * a * tau * tau
            if tau < T - ta:
                return theta0 + 0.5 * a * ta * ta + v * (tau - ta)
            r = T - tau
            return theta0 + delta - 0.5 * a * r * r
        return u

    def bind(self, physics) -> "SlewSchedule":
        """Write the commands into ``physics``' ``slew`` control from here on (`apply`)."""
        self._ctrl, self._actuator = physics.data.ctrl, physics.slew_actuator
        return self

    def apply(self, t: float) -> None:
        """The command at t into the bound boom's ``slew`` control (once per coupling step)."""
        self._ctrl[self._actuator] = self.command_at(t)


def plan_slews(moves, physics) -> SlewSchedule | None:
    """The scenario's slews on a boom, checked before the run and bound to its ``slew`` control (None without
    slews); a planar boom, or one without a slew drive, refuses them in one line."""
    if not moves:
        return None
    boom = physics.boom
    if boom.planar or boom.spatial.slew is None or physics.slew_actuator < 0:
        raise InputError(f"slews: the boom {boom.name!r} has no slew drive (a spatial boom, planar = false, with a "
                         f"[slew] table, e.g. boom = \"boom40-spatial\")")
    start = float(physics.data.ctrl[physics.slew_actuator])
    return SlewSchedule(moves, boom.spatial.slew, start).bind(physics)
