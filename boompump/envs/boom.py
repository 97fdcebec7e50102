"""The boom as a dm_control domain: the tasks on a `Physics` that speaks the boom's language, and their registry.

Physics
    `boompump.envs.physics.Physics` (re-exported here): a ``dm_control.mujoco.Physics`` of the boom model stepped by
    boompump's `BoomPhysics`, with named read-outs in SI units (`tip_acceleration`, `inclinations`,
    `cylinder_strokes`, `cylinder_forces`, ...; on a spatial boom the slew and the lateral tip motion too).

Booms
    Every task takes ``boom`` (a boom file's name or path, or a `Boom`; default boom40). On a spatial boom
    (``boom40-spatial``, issue 16) the planar tasks run unchanged with the slew servo holding its angle (0) and their
    (x, z) read-outs in the boom's plane; ``damp_slew`` (`boompump.envs.damp_slew`) needs one.

Conventions shared by every task (the ones the controllers of the control issue use)
    * Control step ``control_timestep`` (default 0.02 s = 20 steps of the boom's 1 ms physics step).
    * Action: ``stroke_correction``, one per cylinder (``cylinder0..4``), metres, bounded to ±``action_bound_m``
      (default 0.02 m). The stroke command written to each cylinder is the operator's command plus the
      correction, clipped to the cylinder's stroke range.
    * Observation (sensors only, float64, an OrderedDict): ``inclinations`` (n_links,) rad, the inclinometers
      (mid-span angle of each link from horizontal); ``tip3_acceleration`` and ``tip5_acceleration`` (2,) m/s²,
      (x, z) accelerations of the link 3 and link 5 tips in the boom's plane (world x-z on a planar boom) with
      gravity removed (zero at rest);
      ``cylinder_strokes`` (n_cyl,) m; ``cylinder_forces`` (n_cyl,) N.
    * The pump acts in `before_step` exactly as in the co-simulation (`boompump.cosim.simulation`): the pump advances one
      control step with the boom's current head, then its pipe forces go into ``xfrc_applied`` and the boom
      steps with them held. Each episode starts with the pipeline full and settled (a 2 s pre-roll of the
      stopped pump at the static head); the oil flow then rises over ``pump_ramp_s`` (raised cosine).
    * Episodes last ``time_limit`` (default 30 s); the initial state is the static equilibrium plus a small random
      velocity of the elastic hinges (on a spatial boom also the lateral and torsion hinges and the slew;
      ``perturbation_rad_s``, normal, drawn from the task's RandomState), so an
      episode is deterministic given ``random`` (a seed or a RandomState).
    * Rewards are in [0, 1] (``dm_control.utils.rewards.tolerance``); formulas in each task's docstring.
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards
from dm_env import specs

from boompump.boom.boomfile import Boom, load_boom
from boompump.cosim.scenario import PumpSchedule
from boompump.cosim.simulation import minimum_jerk
from boompump.coupling.line_forces import make_coupling, make_pump
from boompump.envs.physics import Physics

DEFAULT_TIME_LIMIT_S = 30.0
DEFAULT_CONTROL_TIMESTEP_S = 0.02
DEFAULT_ACTION_BOUND_M = 0.02
PUMP_PREROLL_S = 2.0

SUITE = containers.TaggedTasks()


class BoomTask(base.Task):
    """What every boom task shares: stroke-correction actions, sensor observations, the pump in `before_step`.

    Parameters
    ----------
    control_timestep_s : float
        The environment's control step (the pump advances by it each step), s.
    pump_frequency_hz : float or None
        Pump stroke frequency, strokes/s; None or 0: pump stopped with the pipeline full (as the co-simulation).
    pump_ramp_s : float
        The oil flow rises over this time from the episode's start (raised cosine), s.
    action_bound_m : float
        Bound of each stroke correction, m.
    perturbation_rad_s : float
        Standard deviation of the random initial velocity of the elastic hinges, rad/s.
    random : int or RandomState, optional
        Seed or RandomState of the initial perturbation.
    """

    def __init__(self, control_timestep_s: float = DEFAULT_CONTROL_TIMESTEP_S, pump_frequency_hz: float | None = None,
                 pump_ramp_s: float = 2.0, action_bound_m: float = DEFAULT_ACTION_BOUND_M,
                 perturbation_rad_s: float = 1e-3, random=None):
        super().__init__(random=random)
        self.control_timestep_s = float(control_timestep_s)
        self.pump_frequency_hz = pump_frequency_hz or None
        self.pump_schedule = PumpSchedule(stroke_frequency_hz=self.pump_frequency_hz, ramp_s=pump_ramp_s)
        self.action_bound_m = float(action_bound_m)
        self.perturbation_rad_s = float(perturbation_rad_s)
        self.coupling = None
        self.pump = None
        self._bound_to = None
        self._u_lo = self._u_hi = None
        self._q_full = 0.0
        self._q_set = -1.0

    # ------------------------------------------------------------------ specs
    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        n = physics.n_cylinders
        b = self.action_bound_m
        return specs.BoundedArray((n,), np.float64, np.full(n, -b), np.full(n, b), name="stroke_correction")

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        n = physics.boom.n_links
        obs = collections.OrderedDict()
        obs["inclinations"] = physics.inclinations()
        obs["tip3_acceleration"] = physics.tip_acceleration(min(3, n))
        obs["tip5_acceleration"] = physics.tip_acceleration(n)
        obs["cylinder_strokes"] = physics.cylinder_strokes()
        obs["cylinder_forces"] = physics.cylinder_forces()
        return obs

    # ------------------------------------------------------------------ episode
    def _bind(self, physics: Physics) -> None:
        """Pipe coupling and pump on this physics (once per physics)."""
        if self._bound_to is physics.boom_physics:
            return
        from boompump.pump import config as pump_config
        from boompump.pump import oil_side

        self.coupling = make_coupling(physics.boom_physics, pump_config.load_pump())
        params = self.coupling.pump_params
        self._q_full = oil_side.oil_flow_for_stroke_frequency(params, self.pump_frequency_hz) \
            if self.pump_frequency_hz else 0.0
        self.pump = make_pump(self.coupling, oil_flow_m3_s=0.0)
        self._u_lo, self._u_hi = physics.stroke_command_range()
        self._bound_to = physics.boom_physics

    def start_configuration(self, physics: Physics) -> None:
        """Put the physics at the episode's starting equilibrium (subclasses)."""
        raise NotImplementedError

    def operator_commands(self, t_s: float) -> np.ndarray:
        """The operator's stroke commands at time t, m (subclasses)."""
        raise NotImplementedError

    def initialize_episode(self, physics: Physics) -> None:
        self._bind(physics)
        self.start_configuration(physics)
        bp = physics.boom_physics
        physics.data.qvel[bp.flex_dofs] = self.random.normal(0.0, self.perturbation_rad_s, len(bp.flex_dofs))
        mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        pump, coupling = self.pump, self.coupling
        pump.reset()
        pump.set_oil_flow(0.0)
        self._q_set = 0.0
        coupling.update_path()
        coupling.start(pump)
        for _ in range(int(round(PUMP_PREROLL_S / self.control_timestep_s))):
            coupling.advance_pump(pump, self.control_timestep_s, coupling.head_m())
        coupling.compute(pump)
        coupling.write_xfrc()
        self._last_action = np.zeros(self.action_spec(physics).shape)

    def before_step(self, action, physics: Physics) -> None:
        """The action into the commands (`apply_action`); the pump first with the boom's head, then its pipe forces."""
        t = physics.data.time
        self.apply_action(action, physics)
        q = self._q_full * self.pump_schedule.ramp(t)
        if q != self._q_set:
            self.pump.set_oil_flow(q)
            self._q_set = q
        self.coupling.update_path()
        self.coupling.advance_pump(self.pump, self.control_timestep_s, self.coupling.head_m())
        self.coupling.compute(self.pump)
        self.coupling.write_xfrc()

    def apply_action(self, action, physics: Physics) -> None:
        """Stroke commands = operator + correction (each bounded, the sum clipped to the stroke range)."""
        a = np.clip(np.asarray(action, dtype=np.float64), -self.action_bound_m, self.action_bound_m)
        self._last_action = a
        u = np.clip(self.operator_commands(physics.data.time) + a, self._u_lo, self._u_hi)
        physics.data.ctrl[physics.boom_physics.actuators] = u

    def effort_reward(self, bound: float | None = None) -> float:
        """1 for no correction, 0 at full correction on every entry: quadratic in the RMS correction / ``bound``
        (default ``action_bound_m``)."""
        e = float(np.sqrt(np.mean(np.square(self._last_action)))) / (self.action_bound_m if bound is None else bound)
        return float(rewards.tolerance(e, bounds=(0.0, 0.0), margin=1.0, value_at_margin=0.0, sigmoid="quadratic"))


class DampLongSpan(BoomTask):
    """Long span, pumping near the first natural frequency: keep the tip still with small corrections.

    The operator holds the trimmed commands of the equilibrium; the policy adds stroke corrections.
    Reward (in [0, 1]): ``r = tol(|a5|; margin=acc_margin_m_s2, gaussian, 0.1 at the margin) * (4 + r_u) / 5``
    with |a5| the magnitude of the link 5 tip acceleration (m/s²) and ``r_u = 1 - (rms(action)/bound)²``.
    """

    def __init__(self, config: str = "long-span", acc_margin_m_s2: float = 1.0, **kwargs):
        super().__init__(**kwargs)
        self.config = config
        self.acc_margin_m_s2 = float(acc_margin_m_s2)
        self._u_trim = None

    def start_configuration(self, physics: Physics) -> None:
        physics.set_configuration(self.config)
        self._u_trim = physics.stroke_commands()

    def operator_commands(self, t_s: float) -> np.ndarray:
        return self._u_trim

    def get_reward(self, physics: Physics) -> float:
        acc = float(np.linalg.norm(physics.tip_acceleration(physics.boom.n_links)))
        r_acc = rewards.tolerance(acc, bounds=(0.0, 0.0), margin=self.acc_margin_m_s2)
        return float(r_acc) * (4.0 + self.effort_reward()) / 5.0


class MoveAndSettle(BoomTask):
    """Move from a start pose to a target pose on a minimum-jerk operator profile, and stop the ring-down fast.

    The operator's commands go from the start's trimmed commands to the target's (both static equilibria) on a
    minimum-jerk profile over [move_start_s, move_start_s + move_duration_s], then hold the target's; the policy
    adds stroke corrections. The target is fixed per environment (``target_inclinations_rad``, the inclinometer
    readings at the target's equilibrium), so observations stay the sensors only.
    Reward (in [0, 1]): ``r = tol(max_i |incl_i - target_i|; bounds ±pose_tolerance_rad, margin=pose_margin_rad)
    * tol(|v5|; margin=speed_margin_m_s) * (4 + r_u) / 5`` (gaussian tolerances, 0.1 at the margin), v5 the link 5
    tip velocity (m/s) and ``r_u`` the effort term of `DampLongSpan`.
    """

    def __init__(self, start_config: str = "long-span", target_delta_deg=(2.0, 0.0, 0.0, 0.0, 0.0),
                 target_angles_deg=None, move_start_s: float = 0.5, move_duration_s: float = 4.0,
                 pose_tolerance_rad: float = np.radians(0.05), pose_margin_rad: float = np.radians(1.0),
                 speed_margin_m_s: float = 0.1, **kwargs):
        super().__init__(**kwargs)
        self.start_config = start_config
        self.target_delta_deg = None if target_delta_deg is None else np.asarray(target_delta_deg, dtype=float)
        self.target_angles_deg = None if target_angles_deg is None else np.asarray(target_angles_deg, dtype=float)
        self.move_start_s = float(move_start_s)
        self.move_duration_s = float(move_duration_s)
        self.pose_tolerance_rad = float(pose_tolerance_rad)
        self.pose_margin_rad = float(pose_margin_rad)
        self.speed_margin_m_s = float(speed_margin_m_s)
        self.target_angles_rad = None  # main joint angles of the target, rad
        self.target_inclinations_rad = None  # inclinometer readings at the target's equilibrium, rad
        self._plan_for = None
        self._u = None

    def _plan(self, physics: Physics) -> None:
        """Trimmed commands and inclinometer readings of the target (solved once per physics)."""
        if self._plan_for is physics.boom_physics:
            return
        boom = physics.boom
        q0 = boom.angles(self.start_config)
        q1 = np.radians(self.target_angles_deg) if self.target_angles_deg is not None \
            else q0 + np.radians(self.target_delta_deg)
        physics.set_configuration(angles_rad=q1)
        self.target_angles_rad = q1
        self.target_inclinations_rad = physics.inclinations()
        self._u_target = physics.stroke_commands()
        self._plan_for = physics.boom_physics

    def start_configuration(self, physics: Physics) -> None:
        self._plan(physics)
        physics.set_configuration(self.start_config)
        self._u_start = physics.stroke_commands()
        self._u = self._u_start.copy()

    def operator_commands(self, t_s: float) -> np.ndarray:
        s = minimum_jerk((t_s - self.move_start_s) / self.move_duration_s)
        np.subtract(self._u_target, self._u_start, out=self._u)
        self._u *= s
        self._u += self._u_start
        return self._u

    def get_reward(self, physics: Physics) -> float:
        err = float(np.max(np.abs(physics.inclinations() - self.target_inclinations_rad)))
        tol = self.pose_tolerance_rad
        r_pose = rewards.tolerance(err, bounds=(-tol, tol), margin=self.pose_margin_rad)
        speed = float(np.linalg.norm(physics.tip_velocity(physics.boom.n_links)))
        r_still = rewards.tolerance(speed, bounds=(0.0, 0.0), margin=self.speed_margin_m_s)
        return float(r_pose) * float(r_still) * (4.0 + self.effort_reward()) / 5.0


# ---------------------------------------------------------------------- the registry
def _environment(task_cls, boom, time_limit, control_timestep, random, environment_kwargs, setup=None, **options):
    boom = boom if isinstance(boom, Boom) else load_boom(boom)
    dt = boom.simulation.timestep_s
    n_sub = int(round(control_timestep / dt))
    physics = Physics.from_boom(boom, damping_update_steps=n_sub, stiffness_update_steps=max(20, n_sub))
    if setup is not None:
        options = setup(physics, options)
    task = task_cls(control_timestep_s=control_timestep, random=random, **options)
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=control_timestep,
                               **(environment_kwargs or {}))


def resonant_stroke_frequency_hz(physics: Physics, config: str = "long-span") -> float:
    """The first natural frequency at ``config`` (`boompump.boom.modal`; on a spatial boom the first vertical mode's),
    or the pump's maximum if it is lower, Hz."""
    from boompump.boom.modal import modes
    from boompump.pump import config as pump_config
    from boompump.pump import oil_side

    physics.set_configuration(config)
    if physics.boom.planar:
        f1 = float(modes(physics.boom_physics, 1).frequencies_hz[0])
    else:  # the first vertical mode: the pump's forces act in the boom's plane (a spatial boom's lowest is lateral)
        md = modes(physics.boom_physics, 8)
        f1 = float(md.frequencies_hz[md.kinds.index("vertical")])
    return min(f1, oil_side.max_stroke_frequency_hz(pump_config.load_pump()))


@SUITE.add("benchmarking")
def damp_long_span(time_limit=DEFAULT_TIME_LIMIT_S, random=None, environment_kwargs=None, boom=None,
                   control_timestep=DEFAULT_CONTROL_TIMESTEP_S, **options):
    """Long span, pumping at resonance (stroke frequency = first natural frequency, or the pump's max below it).

    Options: those of `DampLongSpan` and `BoomTask` (``pump_frequency_hz`` overrides the resonant frequency).
    """
    def setup(physics, opts):
        if opts.get("pump_frequency_hz") is None:
            opts = dict(opts, pump_frequency_hz=resonant_stroke_frequency_hz(physics, opts.get("config", "long-span")))
        return opts

    return _environment(DampLongSpan, boom, time_limit, control_timestep, random, environment_kwargs, setup, **options)


@SUITE.add("benchmarking")
def move_and_settle(time_limit=DEFAULT_TIME_LIMIT_S, random=None, environment_kwargs=None, boom=None,
                    control_timestep=DEFAULT_CONTROL_TIMESTEP_S, **options):
    """Long span raised by 2° on joint 0 in 4 s (the paper's Fig. 3a movement), then settle; pump stopped.

    Options: those of `MoveAndSettle` and `BoomTask`.
    """
    return _environment(MoveAndSettle, boom, time_limit, control_timestep, random, environment_kwargs, **options)
