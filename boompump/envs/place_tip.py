"""The task ``place_tip``: put the tip (the end hose's outlet, or the link-5 tip) on a target and hold it still.

The operator holds the start pose's trimmed stroke commands; the policy's action is the stroke offset from them
(``stroke_correction``, one per cylinder, m, bounded to ±``action_bound_m``, default 0.25 m here: enough to reach
every target the episode can draw). Each episode draws its target from the task's RandomState, within the working
envelope and reachable by `boompump.motion.ik`: main joint angles drawn uniformly within ±``spread_deg`` of the
start pose and inside the IK's usable angle bounds (joint and stroke limits less their margins,
`BoomKinematics.bounds_rad`), whose static equilibrium (`BoomKinematics.deflected`) keeps the deflected boom above
the ground clearance (`BoomKinematics.check_pose`), can be held within the push/pull limits, and whose trimmed
stroke commands lie within 80 % of the action bound of the start's. The target is that pose's deflected tip, so
holding the drawn pose's commands (or the IK's solution for the target, `BoomKinematics.solve`) reaches it.

Observation: the sensors of every boom task (`BoomTask.get_observation`) plus ``tip_position`` (2,) m, the tip's
world (x, z) (what a tip tracker, GNSS or camera, would give; not a sensor of the paper's rig) and ``target`` (2,) m.

Reward (in [0, 1]): ``r = tol(d; bounds (0, target_tolerance_m), margin=distance_margin_m) * (1 + r_still) / 2``,
``r_still = tol(|v|; margin=speed_margin_m_s) * tol(|a5|; margin=acc_margin_m_s2)``: d the tip's distance to the
target (m), v the tip's velocity (m/s), a5 the link-5 tip acceleration (m/s², gravity removed); gaussian
tolerances, 0.1 at the margin. A tip on the target earns 1 only when it is still; a tip far away earns nearly 0
however still it is. The pump is stopped with the line full (as ``move_and_settle``).
"""

from __future__ import annotations

import math

import numpy as np
from dm_control.utils import rewards

from boompump.envs.boom import DEFAULT_CONTROL_TIMESTEP_S, DEFAULT_TIME_LIMIT_S, SUITE, BoomTask, Physics, _environment
from boompump.errors import InputError

PLACE_TIP_ACTION_BOUND_M = 0.25
MAX_DRAWS = 200


class PlaceTip(BoomTask):
    """Reach a target drawn per episode with the tip and hold it still (module doc).

    Parameters
    ----------
    start_config : str
        The start pose (a named configuration); the operator holds its trimmed commands.
    spread_deg : float
        Half-width of the uniform draw of each main joint angle about the start's, deg.
    target_m : (2,) array-like, optional
        A fixed target (world x, z, m) instead of the draw; it must be reachable (`BoomKinematics.solve`).
    target_tolerance_m, distance_margin_m, speed_margin_m_s, acc_margin_m_s2 : float
        The reward's bounds and margins (module doc).
    """

    def __init__(self, start_config: str = "long-span", spread_deg: float = 10.0, target_m=None,
                 target_tolerance_m: float = 0.05, distance_margin_m: float = 1.0, speed_margin_m_s: float = 0.1,
                 acc_margin_m_s2: float = 1.0, action_bound_m: float = PLACE_TIP_ACTION_BOUND_M, **kwargs):
        super().__init__(action_bound_m=action_bound_m, **kwargs)
        self.start_config = start_config
        self.spread_rad = math.radians(float(spread_deg))
        self.fixed_target_m = None if target_m is None else np.asarray(target_m, dtype=float)
        self.target_tolerance_m = float(target_tolerance_m)
        self.distance_margin_m = float(distance_margin_m)
        self.speed_margin_m_s = float(speed_margin_m_s)
        self.acc_margin_m_s2 = float(acc_margin_m_s2)
        self.kinematics = None
        self.target_m = None  # this episode's target, world (x, z), m
        self.target_angles_rad = None  # a pose that reaches it (drawn, or the IK's), rad
        self.target_commands_m = None  # that pose's trimmed stroke commands, m
        self._kin_for = None
        self._u_start = None

    def _kin(self, physics: Physics):
        if self._kin_for is not physics.boom_physics:
            from boompump.motion.ik import BoomKinematics

            self.kinematics = BoomKinematics(physics.boom)
            self._kin_for = physics.boom_physics
        return self.kinematics

    def draw_target(self, physics: Physics) -> None:
        """This episode's target (module doc), from the task's RandomState."""
        kin = self._kin(physics)
        q0 = np.asarray(physics.boom.angles(self.start_config), dtype=float)
        if self.fixed_target_m is not None:
            from boompump.motion.ik import Posture

            pose = kin.solve(self.fixed_target_m, Posture("near", self.start_config), q0, label="target_m")
            self.target_m, self.target_angles_rad, self.target_commands_m = (
                self.fixed_target_m.copy(), pose.angles_rad, pose.commands_m)
            return
        u0 = kin.deflected(q0).commands_m
        lo, hi = kin.bounds_rad[:, 0], kin.bounds_rad[:, 1]
        for _ in range(MAX_DRAWS):
            q = np.clip(q0 + self.random.uniform(-self.spread_rad, self.spread_rad, len(q0)), lo, hi)
            try:
                pose = kin.deflected(q)
                kin.check_pose(pose, "target")
            except InputError:
                continue
            if np.max(np.abs(pose.commands_m - u0)) <= 0.8 * self.action_bound_m:
                self.target_m, self.target_angles_rad, self.target_commands_m = pose.tip_m, pose.angles_rad, \
                    pose.commands_m
                return
        raise InputError(f"place_tip: no reachable target within {math.degrees(self.spread_rad):g} deg of "
                         f"{self.start_config} in {MAX_DRAWS} draws")

    def start_configuration(self, physics: Physics) -> None:
        self.draw_target(physics)
        physics.set_configuration(self.start_config)
        self._u_start = physics.stroke_commands()

    def operator_commands(self, t_s: float) -> np.ndarray:
        return self._u_start

    def hold_action(self) -> np.ndarray:
        """The action that holds the target pose's trimmed commands (its offset from the start's), m."""
        return self.target_commands_m - self._u_start

    def get_observation(self, physics: Physics):
        obs = super().get_observation(physics)
        obs["tip_position"] = physics.outlet_position()
        # (before the first episode, e.g. for the observation spec, no target is drawn yet: zeros)
        obs["target"] = np.zeros(2) if self.target_m is None else np.asarray(self.target_m, dtype=np.float64).copy()
        return obs

    def get_reward(self, physics: Physics) -> float:
        d = float(np.linalg.norm(physics.outlet_position() - self.target_m))
        r_dist = rewards.tolerance(d, bounds=(0.0, self.target_tolerance_m), margin=self.distance_margin_m)
        speed = float(np.linalg.norm(physics.outlet_velocity()))
        acc = float(np.linalg.norm(physics.tip_acceleration(physics.boom.n_links)))
        r_still = rewards.tolerance(speed, bounds=(0.0, 0.0), margin=self.speed_margin_m_s) * \
            rewards.tolerance(acc, bounds=(0.0, 0.0), margin=self.acc_margin_m_s2)
        return float(r_dist) * (1.0 + float(r_still)) / 2.0


@SUITE.add("benchmarking")
def place_tip(time_limit=DEFAULT_TIME_LIMIT_S, random=None, environment_kwargs=None, boom=None,
              control_timestep=DEFAULT_CONTROL_TIMESTEP_S, **options):
    """From long span, put the tip on a target drawn per episode and hold it still; pump stopped.

    Options: those of `PlaceTip` and `BoomTask`. A planar boom only (`boompump.motion.ik` has no slew yet).
    """
    def setup(physics, opts):
        if not physics.boom.planar:
            raise InputError(f"place_tip: boom {physics.boom.name!r} is spatial; the task's inverse kinematics "
                             f"(boompump.motion.ik) is planar so far: use a planar boom (boom40)")
        return opts

    return _environment(PlaceTip, boom, time_limit, control_timestep, random, environment_kwargs, setup, **options)
