"""The `boompump view` command: a co-simulation live in MuJoCo's interactive viewer (`boompump.render.viewer`)."""

from __future__ import annotations

import sys

from boompump.cli.options import add_scenario_arguments, scenario_of


def _run(args) -> int:
    from boompump.render.viewer import view

    scenario = scenario_of(args, default_duration_s=60.0)
    summary = view(scenario, speed=args.speed, nudge_m=args.nudge_mm / 1e3, hold=not args.no_hold)
    print(f"boompump view: {summary['status']} at t = {summary['simulated_s']:.2f} s, "
          f"{summary['achieved_speed']:.2f}x real time (asked {summary['asked_speed']:g}x)", file=sys.stderr)
    return 0 if summary["status"] in ("complete", "closed") else 1


def register(sub) -> None:
    p = sub.add_parser("view", help="watch a co-simulation live in the MuJoCo viewer (keys move the cylinders)",
                       description="Run a scenario's co-simulation, pump included, in MuJoCo's interactive viewer at "
                                   "real time (or --speed x). Keys: space pause/resume; 1-5 select cylinder0-4; "
                                   "up/down nudge its stroke command by --nudge-mm; 0 clear the nudges; = / - twice "
                                   "/ half the speed. Needs a display (DISPLAY; xvfb-run works).")
    add_scenario_arguments(p, default_duration_s=60.0)
    p.add_argument("--speed", metavar="X", type=float, default=1.0,
                   help="simulated seconds per wall second (default 1: real time; 1/16..16)")
    p.add_argument("--nudge-mm", metavar="MM", type=float, default=10.0,
                   help="stroke-command step of the up/down keys, mm (default 10)")
    p.add_argument("--no-hold", action="store_true", help="close the window when the run ends (default: keep it)")
    p.set_defaults(func=_run)
