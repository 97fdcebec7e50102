"""The task ``damp_slew`` (issue 16): after a slew stop in long span, damp the lateral ring-down through the slew drive.

The boom is spatial (default ``boom40-spatial``; a planar boom is refused: it has no slew drive). The operator holds
the start pose's trimmed stroke commands and slews the turret by ``slew_deg`` (default 30°) from ``slew_start_s``
over ``slew_duration_s`` (default 0.5 s and 7 s, trapezoidal in rate: the built-in ``slew`` scenario's move),
checked against the drive's rate and acceleration limits (`boompump.cosim.slew`); the stop leaves the boom ringing
sideways at its first lateral mode (0.28 Hz in long span; the zero action's ring-down has that mode's frequency
and damping, tests/test_envs.py). The pump is stopped with the line full.

Action: ``slew_correction`` (1,), rad, added to the operator's slew angle command (the set-point of the slew drive's
position servo, actuator ``slew``), bounded to ±``action_bound_deg`` (default 2°). As in the co-simulation's
`boompump.cosim.control_loop.LateralLoop`, the applied correction moves by at most the drive's maximum slew rate
times the control step from the last applied one (``[slew] max_rate_deg_s``: 0.12° per 20 ms step on
boom40-spatial), and the corrected command stays within the slew range; the operator's own profile is within the
drive's limits. The cylinders are not in the action: they act in the boom's plane, from which the lateral motion of
a boom symmetric about it is decoupled (`boompump.controllers.lateral`). `applied_correction_rad` is what was applied.

Observation: the sensors of every boom task (`BoomTask.get_observation`, in the boom's plane) plus, each (1,):
``slew_angle`` (rad, the turret's encoder), ``operator_slew_command`` (rad, what the operator asks, the correction
excluded), ``tip3_lateral_acceleration`` and ``tip5_lateral_acceleration`` (m/s², the tips' accelerations along the
turret's y axis, the normal to the boom's plane, as `LateralLoop` reads the lateral accelerometers) and
``tip5_lateral_position`` (m, the link-5 tip's position normal to the vertical plane of the operator's slew command:
what a tip tracker gives; positive to the boom's left).

Reward (in [0, 1]): ``r = tol(|y5|; margin=position_margin_m, gaussian, 0.1 at the margin) * (4 + r_u) / 5``, y5
the ``tip5_lateral_position`` (so the tip's swing and any offset the correction leaves both cost) and
``r_u = 1 - (|c| / bound)²`` on the applied correction c.
"""

from __future__ import annotations

import math

import numpy as np
from dm_control.utils import rewards
from dm_env import specs

from boompump.cosim.slew import PROFILES, SlewMove, SlewSchedule, shortest_duration_s
from boompump.envs.boom import DEFAULT_CONTROL_TIMESTEP_S, DEFAULT_TIME_LIMIT_S, SUITE, BoomTask, Physics, _environment
from boompump.errors import InputError

DEFAULT_BOOM = "boom40-spatial"
DEFAULT_ACTION_BOUND_DEG = 2.0


def slew_schedule(boom, slew_deg: float, slew_start_s: float, slew_duration_s: float,
                  slew_profile: str) -> SlewSchedule:
    """The operator's slew (module doc) on ``boom``, checked: one `InputError` line naming the option at fault."""
    if boom.planar or boom.spatial.slew is None:
        raise InputError(f"damp_slew: boom {boom.name!r} has no slew drive; it needs a spatial boom with a [slew] "
                         f"table (planar = false, e.g. {DEFAULT_BOOM})")
    if slew_profile not in PROFILES:
        raise InputError(f"damp_slew: slew_profile must be one of {', '.join(PROFILES)}, got {slew_profile!r}")
    for name, value in (("slew_start_s", slew_start_s), ("slew_duration_s", slew_duration_s)):
        if not (math.isfinite(value) and value >= 0.0 and (value > 0.0 or name == "slew_start_s")):
            raise InputError(f"damp_slew: {name} must be a {'non-negative' if name == 'slew_start_s' else 'positive'} "
                             f"number of seconds, got {value!r}")
    slew = boom.spatial.slew
    lo, hi = slew.angle_limits_rad
    delta = math.radians(slew_deg)
    if not lo <= delta <= hi:
        raise InputError(f"damp_slew: slew_deg {slew_deg:g} is outside the slew range [{math.degrees(lo):g}, "
                         f"{math.degrees(hi):g}] deg (boom file [slew] angle_limits_deg)")
    need = shortest_duration_s(delta, slew_profile, slew.max_rate_rad_s, slew.max_acceleration_rad_s2)
    if slew_duration_s < need * (1.0 - 1e-9):
        raise InputError(f"damp_slew: slew_duration_s {slew_duration_s:g} s is too short to slew {abs(slew_deg):g} deg "
                         f"{slew_profile} within the drive's limits (boom file [slew]); it needs at least "
                         f"{math.ceil(need * 1000.0) / 1000.0:g} s")
    return SlewSchedule([SlewMove(slew_start_s, slew_duration_s, to_deg=slew_deg, profile=slew_profile)], slew)


class DampSlew(BoomTask):
    """Slew, stop, and damp the lateral ring-down with slew corrections (module doc).

    Parameters
    ----------
    config : str
        The start pose (a named configuration); the operator holds its trimmed stroke commands.
    slew_deg, slew_start_s, slew_duration_s, slew_profile
        The operator's slew: angle (deg), start and duration (s), ``trapezoidal`` (in rate) or ``minimum-jerk``.
    action_bound_deg : float
        Bound of the slew correction, deg.
    position_margin_m : float
        The reward's margin on the tip's lateral position, m.
    perturbation_rad_s : float
        As `BoomTask`'s, default 1e-4 rad/s here (a tenth of the planar tasks'): the slew is the excitation, the
        draw only tells the seeds apart.
    """

    def __init__(self, config: str = "long-span", slew_deg: float = 30.0, slew_start_s: float = 0.5,
                 slew_duration_s: float = 7.0, slew_profile: str = "trapezoidal",
                 action_bound_deg: float = DEFAULT_ACTION_BOUND_DEG, position_margin_m: float = 1.0,
                 perturbation_rad_s: float = 1e-4, **kwargs):
        super().__init__(perturbation_rad_s=perturbation_rad_s, **kwargs)
        self.config = config
        self.slew_options = (float(slew_deg), float(slew_start_s), float(slew_duration_s), slew_profile)
        self.action_bound_rad = math.radians(float(action_bound_deg))
        self.position_margin_m = float(position_margin_m)
        self.slew_stop_s = float(slew_start_s) + float(slew_duration_s)  # the operator's slew ends here, s
        self.schedule = None  # the operator's slew (`SlewSchedule`), once bound to a physics
        self.applied_correction_rad = 0.0
        self._u_trim = None
        self._slew = -1
        self._max_step = self._lo = self._hi = 0.0

    def _bind(self, physics: Physics) -> None:
        if self._bound_to is physics.boom_physics:
            return
        super()._bind(physics)
        boom = physics.boom
        self.schedule = slew_schedule(boom, *self.slew_options)
        self._slew = physics.boom_physics.slew_actuator
        self._max_step = boom.spatial.slew.max_rate_rad_s * self.control_timestep_s
        self._lo, self._hi = physics.model.actuator_ctrlrange[self._slew]

    @property
    def slew_range_rad(self) -> tuple[float, float]:
        """The lowest and highest slew angle the operator commands, rad (what a camera frames)."""
        a, b = (self.schedule.start_rad, self.schedule.final_rad) if self.schedule is not None else (0.0, 0.0)
        return min(a, b), max(a, b)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        b = self.action_bound_rad
        return specs.BoundedArray((1,), np.float64, np.full(1, -b), np.full(1, b), name="slew_correction")

    def operator_slew_command(self, t_s: float) -> float:
        """The operator's slew angle command at time t, rad (0 before the task is bound to a physics)."""
        return self.schedule.command_at(t_s) if self.schedule is not None else 0.0

    def start_configuration(self, physics: Physics) -> None:
        physics.set_configuration(self.config)  # slew angle and its command 0
        self._u_trim = physics.stroke_commands()
        self.applied_correction_rad = 0.0

    def operator_commands(self, t_s: float) -> np.ndarray:
        return self._u_trim

    def apply_action(self, action, physics: Physics) -> None:
        """The cylinders hold the trim; slew command = operator + correction (bounded, rate-limited, in range)."""
        t = physics.data.time
        physics.data.ctrl[physics.boom_physics.actuators] = self._u_trim
        a = min(max(float(np.asarray(action, dtype=np.float64).reshape(-1)[0]), -self.action_bound_rad),
                self.action_bound_rad)
        last = self.applied_correction_rad
        u_op = self.operator_slew_command(t)
        lo = max(self._lo - u_op, last - self._max_step)
        hi = min(self._hi - u_op, last + self._max_step)
        c = min(max(a, lo), hi)
        self.applied_correction_rad = c
        self._last_action = np.array([c])
        physics.data.ctrl[self._slew] = u_op + c

    def get_observation(self, physics: Physics):
        obs = super().get_observation(physics)
        n = physics.boom.n_links
        u_op = self.operator_slew_command(physics.data.time)
        obs["slew_angle"] = np.array([physics.slew_angle()])
        obs["operator_slew_command"] = np.array([u_op])
        obs["tip3_lateral_acceleration"] = np.array([physics.tip_lateral_acceleration(min(3, n))])
        obs["tip5_lateral_acceleration"] = np.array([physics.tip_lateral_acceleration(n)])
        obs["tip5_lateral_position"] = np.array([physics.tip_lateral_position(n, u_op)])
        return obs

    def get_reward(self, physics: Physics) -> float:
        n = physics.boom.n_links
        y = abs(physics.tip_lateral_position(n, self.operator_slew_command(physics.data.time)))
        r_pos = rewards.tolerance(y, bounds=(0.0, 0.0), margin=self.position_margin_m)
        return float(r_pos) * (4.0 + self.effort_reward(self.action_bound_rad)) / 5.0


@SUITE.add("benchmarking")
def damp_slew(time_limit=DEFAULT_TIME_LIMIT_S, random=None, environment_kwargs=None, boom=DEFAULT_BOOM,
              control_timestep=DEFAULT_CONTROL_TIMESTEP_S, **options):
    """boom40-spatial in long span slews 30° (0.5-7.5 s, trapezoidal), stops; damp the lateral ring-down through the
    slew drive; pump stopped. Options: those of `DampSlew` and `BoomTask`.
    """
    env = _environment(DampSlew, boom, time_limit, control_timestep, random, environment_kwargs, **options)
    env.task._bind(env.physics)  # checks the boom and the slew (one InputError line) at load, not at the first reset
    return env
