"""Time laws along a solved tip path, and the stroke-command trajectories the co-simulation follows.

A move is a path (`ik.PathPlan`: joint angles and trimmed stroke commands at points σ = 0..1 along a straight tip
line) and a time law σ(t). Shaping (`shaping`) changes only the time law: every shaper here has positive impulses
that sum to 1, so the shaped σ(t) stays in 0..1 and the tip stays on the line. The commands between the path's
points are a cubic spline in σ (smooth, C2), the commands at a time u(σ(t)).

The cylinder speed limit is the valve's flow over the area of the filling chamber: extending fills the piston
side (rate ≤ Q/A_piston), retracting the rod side (rate ≤ Q/A_annulus); `check_speed` refuses a time law that
asks for more, with the shortest duration that would not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boompump.errors import InputError
from boompump.motion.ik import MotionLimits, PathPlan, stroke_rate_limits_m_s  # noqa: F401 (re-exported)

SAMPLE_S = 0.002  # the sampled time law's interval (the co-simulation's coupling step is 0.02 s)


def minimum_jerk(u):
    """Minimum-jerk profile 0..1 of u = t/T (zero velocity and acceleration at both ends); arrays welcome."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


@dataclass(frozen=True)
class TimeLaw:
    """σ(t) sampled every ``dt_s`` from the move's start (σ = 0) to its end (σ = 1 from there on).

    ``nominal_s``: the unshaped move's duration; ``duration_s - nominal_s`` is the time shaping adds."""

    dt_s: float
    sigma: np.ndarray
    nominal_s: float
    name: str = "minimum-jerk"

    @property
    def duration_s(self) -> float:
        return (len(self.sigma) - 1) * self.dt_s

    @property
    def added_s(self) -> float:
        return self.duration_s - self.nominal_s

    def times_s(self) -> np.ndarray:
        return np.arange(len(self.sigma)) * self.dt_s


def minimum_jerk_law(duration_s: float, dt_s: float = SAMPLE_S) -> TimeLaw:
    """The unshaped straight-line move: minimum jerk along the line over ``duration_s`` (s)."""
    n = int(round(duration_s / dt_s))
    t = np.arange(n + 1) * dt_s
    return TimeLaw(dt_s, minimum_jerk(t / duration_s), duration_s)


def commands_along(plan: PathPlan, sigma) -> np.ndarray:
    """Trimmed stroke commands (len(sigma), n_cyl) m at path coordinates ``sigma`` (cubic spline over the plan)."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(plan.sigma, plan.commands_m, axis=0)(np.clip(sigma, 0.0, 1.0))


def angles_along(plan: PathPlan, sigma) -> np.ndarray:
    from scipy.interpolate import CubicSpline

    return CubicSpline(plan.sigma, plan.angles_rad, axis=0)(np.clip(sigma, 0.0, 1.0))


def peak_flow_share(boom, plan: PathPlan, law: TimeLaw, limits: MotionLimits) -> np.ndarray:
    """Each cylinder's largest commanded stroke rate as a share of its valve's limit (1 = at the limit)."""
    u = commands_along(plan, law.sigma)
    rate = np.diff(u, axis=0) / law.dt_s
    step = max(1, len(rate) // 200)  # the limits vary slowly along the path: evaluate them at ~200 poses
    mid = 0.5 * (law.sigma[1:] + law.sigma[:-1])
    ext, ret = stroke_rate_limits_m_s(boom, limits, angles_along(plan, mid[::step]))
    ext, ret = np.repeat(ext, step, axis=0)[:len(rate)], np.repeat(ret, step, axis=0)[:len(rate)]
    share = np.where(rate >= 0, rate / ext, -rate / ret)
    return share.max(axis=0) if len(share) else np.zeros(ext.shape[1])


def check_speed(boom, plan: PathPlan, law: TimeLaw, limits: MotionLimits, label: str = "duration_s") -> None:
    """One `InputError` line if the time law asks a cylinder for more stroke rate than its valve's flow gives."""
    share = peak_flow_share(boom, plan, law, limits)
    worst = int(np.argmax(share))
    if share[worst] > 1.0:
        j = [i for i, jt in enumerate(boom.joints) if jt.cylinder is not None][worst]
        raise InputError(f"{label}: the move asks cylinder{j} for {100 * share[worst]:.0f} % of its valve's flow "
                         f"at its pressures (the usable {100 * limits.usable_flow_share:.0f} % of full spool); it needs at least {law.nominal_s * share[worst]:.1f} s (or a shorter move)")


@dataclass(frozen=True)
class CommandTrajectory:
    """Operator stroke commands sampled every ``dt_s`` from ``start_s`` (m, (m, n_cyl)); before the start the first
    row holds, after the end the last. ``end_angles_rad``: the pose the move ends in."""

    start_s: float
    dt_s: float
    commands_m: np.ndarray
    end_angles_rad: np.ndarray

    @property
    def end_s(self) -> float:
        return self.start_s + (len(self.commands_m) - 1) * self.dt_s

    def at(self, t: float, out: np.ndarray, scratch: np.ndarray) -> None:
        """The commands at time t (s), linear between samples, into ``out`` (``scratch``: a work row); no
        allocation beyond row views."""
        u = self.commands_m
        x = (t - self.start_s) / self.dt_s
        if x <= 0.0:
            out[:] = u[0]
            return
        i = int(x)
        if i >= len(u) - 1:
            out[:] = u[-1]
            return
        w = x - i
        np.subtract(u[i + 1], u[i], out=scratch)
        scratch *= w
        np.add(u[i], scratch, out=out)


def valve_rest_m(commands_m: np.ndarray, width_extend_m: np.ndarray, width_retract_m: np.ndarray) -> np.ndarray:
    """Where the valves' stroke loops leave the set-points at the end of the command samples ``commands_m`` (m,
    (m, n_cyl)), starting on the first row: the deadband's play. The loop drives the spool by K (u − a) and meters
    nothing until that exceeds the deadband d (`boompump.boom.valves`), so on a slow approach the set-point a stops
    d/K short of the command, on the side it comes from: a play of half-widths ``width_extend_m`` (d/K of the
    extending loop: a stops below a rising command) and ``width_retract_m`` (d/K retracting)."""
    u = np.asarray(commands_m, dtype=float)
    a = u[0].copy()
    for row in u[1:]:
        np.maximum(a, row - width_extend_m, out=a)
        np.minimum(a, row + width_retract_m, out=a)
    return a


def deadband_compensated(traj: CommandTrajectory, width_extend_m, width_retract_m,
                         passes: int = 4) -> tuple[CommandTrajectory, np.ndarray]:
    """The command trajectory whose valves come to rest on ``traj``'s last row (the plan's end commands) in spite
    of their deadband (`valve_rest_m`): each cylinder's shortfall δ added along the move in proportion to the
    commands' progress (their cumulative path length in stroke space, 0 at the start, 1 at the end: smooth, the
    first row and the time law unchanged), repeated until the play ends on the target (one pass when each cylinder
    approaches its end from one side). Returns the trajectory and δ (m, per cylinder)."""
    u = traj.commands_m
    w_ext, w_ret = np.asarray(width_extend_m, dtype=float), np.asarray(width_retract_m, dtype=float)
    step = np.linalg.norm(np.diff(u, axis=0), axis=1)
    length = np.concatenate([[0.0], np.cumsum(step)])
    if len(u) < 2 or length[-1] <= 0.0 or not (w_ext.any() or w_ret.any()):
        return traj, np.zeros(u.shape[1])
    progress = (length / length[-1])[:, None]
    delta = np.zeros(u.shape[1])
    out = u
    for _ in range(passes):
        miss = u[-1] - valve_rest_m(out, w_ext, w_ret)
        if np.max(np.abs(miss)) < 1e-9:
            break
        delta += miss
        out = u + progress * delta
    return CommandTrajectory(traj.start_s, traj.dt_s, np.ascontiguousarray(out), traj.end_angles_rad), delta


def command_trajectory(plan: PathPlan, law: TimeLaw, start_s: float) -> CommandTrajectory:
    """The stroke-command trajectory of a move: the plan's commands along the time law, from ``start_s`` (s)."""
    return CommandTrajectory(start_s, law.dt_s, np.ascontiguousarray(commands_along(plan, law.sigma)),
                             plan.angles_rad[-1].copy())


def concatenate(trajectories: list[CommandTrajectory]) -> CommandTrajectory:
    """Moves one after another (each starting where the previous ended, holding in between) as one trajectory."""
    if len(trajectories) == 1:
        return trajectories[0]
    dt = trajectories[0].dt_s
    start = trajectories[0].start_s
    end = trajectories[-1].end_s
    n = int(round((end - start) / dt)) + 1
    rows = np.zeros((n, trajectories[0].commands_m.shape[1]))
    scratch = np.zeros(rows.shape[1])
    k = 0
    for i in range(n):
        t = start + i * dt
        while k + 1 < len(trajectories) and t >= trajectories[k + 1].start_s - 1e-12:
            k += 1
        trajectories[k].at(t, rows[i], scratch)
    return CommandTrajectory(start, dt, rows, trajectories[-1].end_angles_rad)
