"""The same tip move with each strategy, and what it leaves behind (`boompump motion-eval`).

A move: from a start pose (a named configuration), the tip (end-hose outlet or link-5 tip) by (dx, dz) m in
``duration_s``, starting at ``START_S`` after a second at rest. Strategies:

* ``joint``: the unshaped joint-space move of the same duration, the reference (the co-simulation's own
  ``[[movements]]`` law: a minimum-jerk blend of the trimmed stroke commands to the IK's end pose, run as a command
  trajectory so that it starts from the same settled rest, `joint_space_commands`);
* the straight tip line (`ik.plan_line`) with a time law: ``none`` (minimum jerk along the line), ``zv``, ``zvd``,
  ``ei`` (input shapers) or ``optimal`` (the minimum-jerk zero-residual law on those modes frozen) on the end
  pose's first ``n_modes`` modes, or ``path-optimal`` (the robust zero-residual law on the path's time-varying
  modal model, `pathmodal`) (`shaping`); each run open loop or with a feedback controller of
  `boompump.controllers` in the loop.

The residual is measured **without pumping** (the pump stopped, the line full): pumping forces the boom steadily at
its stroke harmonics whatever the move did, which would hide the move's own residual under a floor that no motion
strategy changes. Read-outs (mm, s, N), over the ``REST_S`` = 10 s after the move's end (the shaped end: the
unshaped end plus what the shaper adds):

* ``final_tip_error_mm``: the tip's final rest (the run's last state settled statically, `final_rest_m`) against
  the target, the co-simulation's resting start tip plus the move (`boompump.motion.rest`: the start is settled
  under the line's static forces, so the move starts from rest). Every strategy's final commands are aimed past
  the plan's by the valves' deadband (`simulate.TrajectorySimulation`: the stroke loops would stop each set-point
  d/K short, 21.8 mm of tip on the m-fold to long-span move);
* ``residual_tip_rms_mm`` / ``residual_tip_peak_mm``: the tip's displacement vector about that final rest over the
  window (vibration, not the offset: the final error is its own read-out);
* ``settling_time_s``: from the move's start until the tip stays within ±20 mm (both axes) of the target;
* ``added_move_time_s``: the shaped move's duration minus the unshaped one's;
* ``max_cylinder_force_n`` (and each cylinder's share of its push/pull limit), ``max_flow_share`` (the commanded
  stroke rate over the valve's limit), and the fatigue damage of the run at the boom's monitored sections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.boom.modal import modes
from boompump.errors import InputError
from boompump.motion import ik, shaping, simulate, trajectory as tr

START_S = 1.0
REST_S = 10.0
SETTLE_BAND_M = 0.020


@dataclass
class Move:
    """A prepared tip move: its kinematics, solved path, end-pose modes and unshaped time law."""

    boom: Boom
    config: str
    by_m: np.ndarray
    duration_s: float
    kin: ik.BoomKinematics
    plan: ik.PathPlan
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    law: tr.TimeLaw
    limits: ik.MotionLimits
    path_modes: object = None  # the path's modal model (`pathmodal.PathModes`), built when a strategy needs it


def prepare(config: str, by_m, duration_s: float, boom: Boom | None = None, posture: str | None = None,
            n_modes: int = 2, limits: ik.MotionLimits = ik.MotionLimits(), points: int = 31,
            line_offsets: bool = False) -> Move:
    """Solve the move's path and its end pose's modes; refuse an unreachable target or a too fast move (one line).

    ``line_offsets``: aim the IK's (line-free) end at the target less the change of the line's static tip offset
    between the start and the end pose (`rest.line_offset_m`, a freshly filled line at each), so that the real
    tip, which starts displaced by the start's offset, ends on the start plus the move. Off by default: along a
    path the line's static state is erratic (docs/motion.md); for a move between configurations (m-fold's
    +18/+42 mm, +16/+41 with the chord crossing, to long-span's nil) it removes most of the line's part."""
    boom = boom or load_boom()
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and 0.5 <= duration_s <= 120.0):
        raise InputError(f"--duration: must be 0.5..120 s, got {duration_s}")
    if not 1 <= n_modes <= 5:
        raise InputError(f"--modes: must be 1..5, got {n_modes}")
    kin = ik.BoomKinematics(boom, limits)
    q0 = boom.angles(config)
    pose = ik.parse_posture(posture or f"near:{config}", boom)
    start = kin.deflected(q0).tip_m
    aim = start + np.asarray(by_m, dtype=float)
    if line_offsets:
        from boompump.motion import rest

        end = kin.solve(aim, pose, q0, "--by-m")
        aim = aim + rest.line_offset_m(kin, q0) - rest.line_offset_m(kin, end.angles_rad)
    plan = ik.plan_line(kin, q0, aim, pose, points, label="--by-m")
    law = tr.minimum_jerk_law(duration_s)
    tr.check_speed(boom, plan, law, limits, "--duration")
    kin.physics.set_configuration(angles_rad=plan.angles_rad[-1])
    md = modes(kin.physics, n_modes)
    return Move(boom, config, np.asarray(by_m, dtype=float), duration_s, kin, plan, md.frequencies_hz,
                md.damping_ratios, law, limits)


def strategy_law(move: Move, shaper: str, frequency_error: float = 0.0) -> tr.TimeLaw:
    """The time law of a shaper designed on the end pose's modes scaled by (1 + ``frequency_error``);
    ``path-optimal`` on the path's modal model (`pathmodal`, the same number of modes), its frequencies so scaled."""
    if shaper == "path-optimal" and move.path_modes is None:
        from boompump.motion.pathmodal import path_modes

        move.path_modes = path_modes(move.kin, move.plan, len(move.frequencies_hz))

    def feasible(law):
        return bool(tr.peak_flow_share(move.boom, move.plan, law, move.limits).max() <= 1.0)

    return shaping.shaped_law(shaper, move.law, move.frequencies_hz * (1.0 + frequency_error), move.damping_ratios,
                              move.path_modes, feasible, 1.0 + frequency_error)


def _controller(name, boom, config):
    if name in (None, "none"):
        return None
    from boompump.controllers import make_controller

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_controller(name, boom, config)


def run(move: Move, shaper: str = "none", controller=None, controller_name: str = "none",
        frequency_error: float = 0.0, deadband_compensation: bool = True) -> dict:
    """One strategy's run and read-outs (module doc); ``shaper`` "joint" is the joint-space reference;
    ``deadband_compensation``: the final commands aimed past the plan's by the valves' deadband
    (`simulate.TrajectorySimulation.deadband_widths_m`; off: the set-points stop d/K short)."""
    boom = move.boom
    if shaper == "joint":
        law, flow = None, None
        end_s = START_S + move.duration_s
        commands = joint_space_commands(move, START_S)
    else:
        law = strategy_law(move, shaper, frequency_error)
        end_s = START_S + law.duration_s
        commands = tr.command_trajectory(move.plan, law, START_S)
        flow = tr.peak_flow_share(boom, move.plan, law, move.limits)
    sc = simulate.rest_scenario(move.config, None, end_s + REST_S + 0.1)
    sim = simulate.TrajectorySimulation(sc, commands, boom=boom, controller=_reference_controller(controller, move,
                                                                                                     commands),
                                        deadband_compensation=deadband_compensation)
    res = sim.run(progress=False)
    if res.status != "complete":
        raise InputError(f"{shaper}: the run did not complete ({res.status})")
    out = measures(res, move, end_s, final_rest_m(sim))
    out.update({"shaper": shaper, "controller": controller_name, "frequency_error": frequency_error,
                "move_time_s": end_s - START_S, "added_move_time_s": (law.added_s if law is not None else 0.0),
                "max_flow_share": None if flow is None else float(flow.max())})
    return out


def joint_space_commands(move: Move, start_s: float) -> tr.CommandTrajectory:
    """The reference: the co-simulation's joint-space movement (`CoSimulation.commands_at`: a minimum-jerk blend of
    the trimmed stroke commands from the start pose's to the IK's end pose's) as a command trajectory, so it runs in
    `TrajectorySimulation` and starts from the same rest as the tip-space strategies."""
    law = tr.minimum_jerk_law(move.duration_s)
    u0, u1 = move.plan.commands_m[0], move.plan.commands_m[-1]
    rows = u0 + law.sigma[:, None] * (u1 - u0)
    return tr.CommandTrajectory(start_s, law.dt_s, np.ascontiguousarray(rows), move.plan.angles_rad[-1].copy())


def final_rest_m(sim) -> np.ndarray:
    """The tip's final rest position (x, z, m): the run's last state settled statically with its stroke set-points
    and the line's forces held (`rest.settle`), where the boom comes to rest once its vibration has died out."""
    import mujoco

    from boompump.motion import rest

    p = sim.physics
    rest.settle(p)
    site = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_SITE, "hose_outlet")
    site = site if site >= 0 else p.tip_site(p.boom.n_links)
    return p.data.site_xpos[site][[0, 2]].copy()


def measures(res, move: Move, end_s: float, rest_m: np.ndarray) -> dict:
    """The read-outs (module doc) of a run; ``rest_m``: the tip's final rest (`final_rest_m`)."""
    sig, t = res.signals, res.time_s
    pos = sig["hose_outlet_position"] if "hose_outlet_position" in sig else sig["tip5_position"]
    target = pos[0] + move.by_m  # the co-simulation's resting start tip (after its pre-roll, settled) plus the move
    win = (t >= end_s - 1e-9) & (t <= end_s + REST_S + 1e-9)
    p = pos[win]
    dev = p - rest_m
    disp = np.hypot(dev[:, 0], dev[:, 1])
    err = pos - target
    outside = np.nonzero((np.abs(err) > SETTLE_BAND_M).any(axis=1) & (t <= end_s + REST_S + 1e-9))[0]
    last = int(np.nonzero(t <= end_s + REST_S + 1e-9)[0][-1])
    # never back inside by the window's end: not settled (inf)
    settled = 0.0 if not len(outside) else (math.inf if outside[-1] >= last else float(t[outside[-1] + 1] - START_S))
    forces = sig["cylinder_force"]
    cyl = [j.cylinder for j in move.boom.joints if j.cylinder is not None]
    share = np.array([max(forces[:, i].max() / c.max_force_n, -forces[:, i].min() / c.max_pull_n)
                      for i, c in enumerate(cyl)])
    out = {
        "final_tip_error_mm": float(np.hypot(*(rest_m - target)) * 1e3),
        "residual_tip_rms_mm": float(np.sqrt(np.mean(disp**2)) * 1e3),
        "residual_tip_peak_mm": float(disp.max() * 1e3),
        "settling_time_s": settled,
        "max_cylinder_force_n": float(np.abs(forces).max()),
        "max_cylinder_force_share": float(share.max()),
        "fatigue_damage": _damage(res),
        "_trace": (t - START_S, pos - pos[0], end_s - START_S),  # for the plot (not in the JSON)
    }
    return out


def _damage(res) -> float | None:
    """Miner damage of the whole run at the worst monitored section (None without hot spots)."""
    from boompump.fatigue import assess

    sig = res.signals
    if "section_stress_top" not in sig:
        return None
    t = res.time_s
    duration = float(t[-1] - t[0])
    worst = 0.0
    for k, spot in enumerate(res.boom.sections.hot_spots):
        for fibre in ("top", "bottom"):
            r = assess(sig[f"section_stress_{fibre}"][:, k], duration, spot.detail_category_mpa, spot.gamma_mf)
            worst = max(worst, r.damage_per_hour * duration / 3600.0)
    return worst


def evaluate(config: str, by_m, duration_s: float, shapers=None, controllers=("none",), boom: Boom | None = None,
             posture: str | None = None, n_modes: int = 2, frequency_error: float = 0.0) -> dict:
    """Every strategy (shapers × controllers; the joint-space reference first, open loop) on one move: the report
    (``strategies``: a list of read-out dicts, each with ``reduction_db`` against the reference)."""
    shapers = list(shaping.SHAPERS) if shapers is None else list(shapers)
    for s in shapers:
        if s not in shaping.SHAPERS:
            raise InputError(f"--shaper: must be one of {', '.join(shaping.SHAPERS)}, got {s!r}")
    move = prepare(config, by_m, duration_s, boom, posture, n_modes)
    ref = run(move, "joint")
    rows = [ref]
    built = {}
    for cname in controllers:
        if cname not in built:
            built[cname] = _controller(cname, move.boom, config)
        for s in shapers:
            rows.append(run(move, s, built[cname], cname, frequency_error))
    for r in rows:
        r["reduction_db"] = 20.0 * math.log10(ref["residual_tip_rms_mm"] / max(r["residual_tip_rms_mm"], 1e-9))
    return {"config": config, "by_m": [float(x) for x in move.by_m], "duration_s": duration_s,
            "tip": move.kin.tip_name, "posture": str(move.plan.posture),
            "start_tip_m": move.plan.start_m.tolist(), "target_tip_m": move.plan.end_m.tolist(),
            "end_angles_deg": np.degrees(move.plan.angles_rad[-1]).tolist(),
            "shaped_modes_hz": move.frequencies_hz.tolist(), "shaped_damping_ratios": move.damping_ratios.tolist(),
            "frequency_error": frequency_error, "pumping": False, "strategies": rows}


def _reference_controller(controller, move: Move, commands: tr.CommandTrajectory):
    """The feedback controller given the planned move as its reference (`tracking.PlannedReference`), or None."""
    if controller is None:
        return None
    from boompump.motion.tracking import PlannedReference

    return PlannedReference(controller, move, commands)
