"""The co-simulation following a sampled stroke-command trajectory (a tip move) instead of joint-space movements.

`TrajectorySimulation` is a `boompump.cosim.simulation.CoSimulation` whose operator commands come from a
`trajectory.CommandTrajectory` (linear between its 2 ms samples, no allocation); everything else (the valves, the
pump, a controller in the loop through `ControlLoop`, the recorder) is the co-simulation's own. The trajectory's
end is aimed past the plan's final commands by each valve's deadband width d/K (`deadband_widths_m`), so that the
stroke loops, which stop a slowly approached set-point d/K short of its command, stop it on the plan's. `plan_tip_moves`
turns a scenario's ``[[tip_moves]]`` / ``tip_velocity`` into that trajectory before the run (every target and
every speed checked first: an unreachable target or a too fast move is one `InputError` line).
"""

from __future__ import annotations

import tomllib

import numpy as np

from boompump.boom.boomfile import load_boom
from boompump.cosim.scenario import Scenario, parse_scenario
from boompump.cosim.simulation import CoSimulation
from boompump.errors import InputError
from boompump.motion import ik, rest, trajectory as tr


class TrajectorySimulation(CoSimulation):
    """A co-simulation whose operator stroke commands follow ``commands`` (a `CommandTrajectory`)."""

    follows_tip_moves = True

    def __init__(self, scenario: Scenario, commands: tr.CommandTrajectory, boom=None,
                 deadband_compensation: bool = True, **kwargs):
        self._trajectory = commands
        self._scratch = np.zeros(commands.commands_m.shape[1])
        super().__init__(scenario, boom=boom, **kwargs)
        gap = float(np.max(np.abs(commands.commands_m[0] - self.start_commands[self.physics.actuators])))
        if gap > 1e-6:
            raise InputError(f"tip_moves: the trajectory starts {gap * 1e3:.3f} mm of stroke away from the start pose's "
                             f"trimmed commands (a different boom or start pose)")
        #: the stroke added to each cylinder's final command for its valve's deadband (m; `deadband_widths_m`)
        self.deadband_offset_m = np.zeros(len(self.physics.actuators))
        if deadband_compensation and not self.valves.servo:
            self._trajectory, self.deadband_offset_m = tr.deadband_compensated(commands, *self.deadband_widths_m())

    def deadband_widths_m(self) -> tuple[np.ndarray, np.ndarray]:
        """(extend, retract) m: how far short of a slowly approached command each valve's stroke loop leaves its
        set-point, d/K (the residual deadband d over the loop gain K of that direction, as commissioned at the start
        pose for the valves' command interval: the coupling step, or the controller's sample time inside it, as
        `boompump.cosim.control_loop.Commands` commands them). The one-lever control knows both (its amplifiers'
        settings): it aims each move's final commands past the plan's by these widths, so the set-points stop on
        the plan's (`trajectory.deadband_compensated`; docs/motion.md, "The valves' deadband")."""
        k = self.steps_per_coupling
        p = self.control_steps if self.control_loop is not None else k
        interval = min(p, k) * self.boom.simulation.timestep_s
        v = self.valves
        d = np.array([self.boom.joints[j].cylinder.valve_deadband for j in self.physics.cylinder_joints])
        return d / v.loop_gain_per_m(interval, True), d / v.loop_gain_per_m(interval, False)

    def commands_at(self, t: float) -> np.ndarray:
        self._trajectory.at(t, self._u, self._scratch)
        return self._u

    def _preroll(self) -> None:
        """The co-simulation's pre-roll (the line filled and settled, its forces written), then the boom settled at
        rest under them with the start's stroke set-points held (`rest.settle`): the move starts from rest, not
        from the gravity-only trim the line's static forces would knock into a ring-down (`boompump.motion.rest`)."""
        super()._preroll()
        rest.settle(self.physics)
        self.coupling.update_path()

    def _final_angles(self) -> np.ndarray:
        return self._trajectory.end_angles_rad.copy()


def rest_scenario(config: str | None, angles_deg, duration_s: float, boom: str | None = None,
                  name: str = "motion") -> Scenario:
    """A scenario without pumping (pump stopped, line full) in a start pose, for a move's own vibration."""
    text = f'name = "{name}"\nduration_s = {float(duration_s)!r}\n'
    if boom:
        text += f'boom = "{boom}"\n'
    if angles_deg is not None:
        text += f"angles_deg = [{', '.join(repr(float(a)) for a in angles_deg)}]\n"
    elif config:
        text += f'config = "{config}"\n'
    return parse_scenario(tomllib.loads(text), name=name, source=text)


def plan_tip_moves(scenario: Scenario, boom=None, limits: ik.MotionLimits = ik.MotionLimits(),
                   points: int = 31) -> tr.CommandTrajectory:
    """The stroke-command trajectory of a scenario's ``[[tip_moves]]`` (straight lines, minimum jerk along each)
    or ``tip_velocity`` (the joystick profile integrated), every target and speed checked before the run."""
    boom = boom or load_boom(scenario.boom)
    if scenario.pipe_filled is not None:
        boom = boom.with_pipe(scenario.pipe_filled)
    kin = ik.BoomKinematics(boom, limits)
    q = boom.angles(scenario.config, list(scenario.angles_deg) if scenario.angles_deg is not None else None)
    tip = kin.deflected(q).tip_m
    pieces = []
    for k, mv in enumerate(scenario.tip_moves):
        label = f"tip_moves[{k}]"
        end = np.asarray(mv.to_m, dtype=float) if mv.to_m is not None else tip + np.asarray(mv.by_m, dtype=float)
        posture = ik.parse_posture(mv.posture, boom, f"{label}.posture")
        plan = ik.plan_line(kin, q, end, posture, points, label=f"{label}.{'to_m' if mv.to_m is not None else 'by_m'}")
        law = tr.minimum_jerk_law(mv.duration_s)
        tr.check_speed(boom, plan, law, limits, f"{label}.duration_s")
        pieces.append(tr.command_trajectory(plan, law, mv.start_s))
        q, tip = plan.angles_rad[-1], plan.tips_m[-1]
    if scenario.tip_velocity:
        pieces.append(_joystick(kin, boom, scenario, q, tip, limits))
    if not pieces:
        raise InputError("tip_moves: the scenario has no [[tip_moves]] and no tip_velocity")
    return tr.concatenate(pieces)


def _joystick(kin, boom, scenario, q, tip, limits) -> tr.CommandTrajectory:
    """``tip_velocity = [[t_s, vx, vz], ...]`` (m/s, linear between rows, zero outside): the tip path integrated at
    0.1 s and solved by minimum motion from point to point (a continuous branch), the commands between them linear."""
    prof = np.asarray(scenario.tip_velocity, dtype=float)
    dt = 0.1
    t = np.arange(prof[0, 0], prof[-1, 0] + 0.5 * dt, dt)
    v = np.stack([np.interp(t, prof[:, 0], prof[:, i]) for i in (1, 2)], axis=1)
    path = tip + np.concatenate([[np.zeros(2)], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, axis=0)])
    posture = ik.Posture("minimum-motion")
    rows, prev, prev_pose = [], q, kin.deflected(q)
    rows.append(prev_pose.commands_m)
    angles = [q]
    for i in range(1, len(t)):
        defl = (prev_pose.deflection_m, prev_pose.points_m[:, 1] - kin.rigid_points(prev)[:, 1])
        pose = kin.solve(path[i], posture, prev, f"tip_velocity (at {t[i]:.1f} s)", starts=[prev], deflection=defl)
        rows.append(pose.commands_m)
        angles.append(pose.angles_rad)
        prev, prev_pose = pose.angles_rad, pose
    u = np.array(rows)
    rate = np.diff(u, axis=0) / dt
    ext, ret = tr.stroke_rate_limits_m_s(boom, limits, np.array(angles[:-1]))
    share = np.where(rate >= 0, rate / ext, -rate / ret).max(axis=0)
    if share.max() > 1.0:
        raise InputError(f"tip_velocity: the profile asks cylinder{int(np.argmax(share))} for "
                         f"{100 * share.max():.0f} % of its valve's flow; slow it down")
    # resample on the trajectory's 2 ms grid (linear between the 0.1 s points)
    tt = np.arange(t[0], t[-1] + 1e-9, tr.SAMPLE_S)
    fine = np.stack([np.interp(tt, t, u[:, i]) for i in range(u.shape[1])], axis=1)
    return tr.CommandTrajectory(float(t[0]), tr.SAMPLE_S, np.ascontiguousarray(fine), prev.copy())


def run_tip_scenario(scenario: Scenario, progress=None, boom=None, **kwargs):
    """Plan a scenario's tip moves and run it (`Results`)."""
    commands = plan_tip_moves(scenario, boom)
    return TrajectorySimulation(scenario, commands, boom=boom, **kwargs).run(progress)
