"""The `boompump motion-eval` command: one tip move run with each motion strategy (`boompump.motion.evaluate`)."""

from __future__ import annotations

import json
import math

from boompump.cli.options import add_boom_argument, json_text


def _pair(text: str, option: str) -> list[float]:
    from boompump.errors import InputError

    try:
        vals = [float(x) for x in str(text).split(",")]
    except ValueError:
        vals = []
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{option}: must be DX,DZ in metres (two numbers), got {text!r}")
    return vals


def _run(args) -> int:
    from boompump.boom.boomfile import load_boom
    from boompump.errors import InputError
    from boompump.io import check_output
    from boompump.motion import shaping
    from boompump.motion.evaluate import evaluate

    by = _pair(args.by_m, "--by-m")
    out = check_output(args.out, "--out", "dir") if args.out else None
    boom = load_boom(args.boom) if args.boom else None
    shapers = [args.shaper] if args.shaper else [s for s in shaping.SHAPERS]
    controllers = ["none"] if not args.controller else [c for c in args.controller.split(",")]
    from boompump.controllers import CONTROLLERS

    for c in controllers:
        if c != "none" and c not in CONTROLLERS:
            raise InputError(f"--controller: must be none or one of {', '.join(CONTROLLERS)} (comma-separated), "
                             f"got {c!r}")
    if not (-0.5 < args.frequency_error < 0.5):
        raise InputError(f"--frequency-error: must be a share between -0.5 and 0.5, got {args.frequency_error}")
    rep = evaluate(args.config, by, args.duration, shapers, controllers, boom=boom, posture=args.posture,
                   n_modes=args.modes, frequency_error=args.frequency_error)
    if out is not None:
        from boompump.io import atomic_write_text
        from boompump.motion.plots import plot_report

        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "motion_eval.json", json.dumps(_jsonable(rep), indent=2) + "\n")
        plot_report(rep, out / "motion_eval.png")
    if args.json:
        print(json_text(_jsonable(rep), "motion-eval"))
        return 0
    print(f"{rep['config']}: {rep['tip']} by ({rep['by_m'][0]:+.2f}, {rep['by_m'][1]:+.2f}) m in "
          f"{rep['duration_s']:g} s, posture {rep['posture']}, no pumping; shaped modes "
          + ", ".join(f"{f:.3f} Hz" for f in rep["shaped_modes_hz"])
          + (f" (designed {100 * rep['frequency_error']:+.0f} % off)" if rep["frequency_error"] else ""))
    print(f"  {'shaper':12s} {'controller':10s} {'error':>7s} {'resid RMS':>10s} {'peak':>8s} {'vs joint':>9s} "
          f"{'settle':>7s} {'added':>6s} {'force':>6s} {'flow':>5s}")
    for r in rep["strategies"]:
        flow = "" if r["max_flow_share"] is None else f"{100 * r['max_flow_share']:.0f}%"
        print(f"  {r['shaper']:12s} {r['controller']:10s} {r['final_tip_error_mm']:5.1f}mm {r['residual_tip_rms_mm']:8.1f}mm"
              f" {r['residual_tip_peak_mm']:6.0f}mm {r['reduction_db']:7.1f}dB {r['settling_time_s']:6.1f}s "
              f"{r['added_move_time_s']:5.2f}s {100 * r['max_cylinder_force_share']:5.0f}% {flow:>5s}")
    return 0


def _jsonable(rep: dict) -> dict:
    def fix(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items() if not k.startswith("_")}
        if isinstance(v, list):
            return [fix(x) for x in v]
        return v

    return fix(rep)


def register(sub) -> None:
    p = sub.add_parser("motion-eval", help="one tip move with each motion strategy: residual vibration, settling, "
                                           "added time, forces and flows against their limits",
                       description="Runs the same tip move (from a named configuration, by DX,DZ metres in "
                                   "DURATION seconds, without pumping) as the unshaped joint-space move (the "
                                   "reference) and along the straight tip line with each shaper (none, zv, zvd, ei, "
                                   "optimal, path-optimal), open loop or with feedback controllers; reports the final tip error, "
                                   "the residual tip vibration over the 10 s after the move (RMS and peak), the "
                                   "settling time to ±20 mm, the added move time, and the peak cylinder forces and "
                                   "flows against their limits (docs/motion.md).")
    p.add_argument("--config", default="high-reach", help="start configuration (default high-reach)")
    p.add_argument("--by-m", required=True, metavar="DX,DZ", help="the tip's move, metres (world x, z)")
    p.add_argument("--duration", type=float, required=True, metavar="S", help="the unshaped move's duration, s")
    p.add_argument("--shaper", choices=["none", "zv", "zvd", "ei", "optimal", "path-optimal"], default=None,
                   help="one shaper (default: every one)")
    p.add_argument("--controller", default=None, metavar="NAME[,NAME]",
                   help="feedback controllers in the loop: none, lqg, decentralized, imsc (comma-separated; "
                        "default none)")
    p.add_argument("--posture", default=None, help="near:<config> (default near:<start config>), minimum-motion, "
                                                   "link1-still")
    p.add_argument("--modes", type=int, default=2, help="how many of the end pose's modes to shape (default 2)")
    p.add_argument("--frequency-error", type=float, default=0.0, metavar="SHARE",
                   help="design the shapers on modal frequencies off by this share (robustness; e.g. 0.2)")
    p.add_argument("--out", default=None, metavar="DIR", help="write motion_eval.json and motion_eval.png here")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    add_boom_argument(p)
    p.set_defaults(func=_run)
