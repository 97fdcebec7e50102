"""The `boompump control-eval` command: a controller against open loop on the same scenario."""

from __future__ import annotations

import json
from pathlib import Path

from boompump.cli.options import add_boom_argument, add_pump_argument, json_text


def _run(args) -> int:
    from boompump.boom.boomfile import load_boom
    from boompump.errors import InputError
    from boompump.io import atomic_write_text, check_output
    from boompump.studies.control_eval import evaluate, plot

    out = check_output(args.out, "--out", "dir")  # before the runs: nothing computed is lost to a bad location
    boom = load_boom(args.boom) if args.boom else None
    if args.duration is not None and not (args.duration >= 20.0):
        raise InputError(f"--duration: must be at least 20 s (the steady state is the second half), got {args.duration}")
    import warnings

    with warnings.catch_warnings():  # Riccati solvers' conditioning notes and the decay fit's trial points
        warnings.simplefilter("ignore")
        result = evaluate(args.controller, args.config, args.pump_frequency, args.resonant,
                          args.duration or 60.0, boom=boom, pipe_filled=False if args.empty else None,
                          params={"reject_harmonics": True} if args.reject_harmonics else None, pump_file=args.pump)
    rep = result["report"]
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "control_eval.json", json.dumps(rep, indent=2) + "\n")
    import matplotlib.pyplot as plt

    plt.close(plot(result, out / "control_eval.png"))
    if args.json:
        print(json_text(rep, "control-eval"))
        return 0
    print(f"{rep['controller']}{' + harmonic cancellation' if rep['harmonic_cancellation'] else ''} in "
          f"{rep['config']}, pumping at {rep['pump_frequency_hz']:.3f} Hz"
          + (f" (pump {Path(rep['pump_file']).stem})" if rep["pump_file"] else ""))
    print(f"  {rep['description']}")
    print(f"  first-mode damping ratio: open loop {rep['first_mode_damping_ratio_open_loop']:.3f}, closed loop "
          f"{rep['first_mode_damping_ratio']:.3f} (free-decay fit {rep['first_mode_damping_ratio_free_decay_fit']:.3f})")
    print(f"  tip acceleration RMS: {rep['tip_acceleration_rms_open_loop_m_s2']:.3f} -> "
          f"{rep['tip_acceleration_rms_m_s2']:.3f} m/s² ({rep['rms_reduction_db']:.1f} dB)")
    print(f"  free-decay settling time (5 %): {rep['settling_time_open_loop_s']:.1f} -> {rep['settling_time_s']:.1f} s")
    lim_f, lim_q = rep["cylinder_force_limit_n"], rep["valve_flow_limit_m3_s"]
    print("  actuators: force " + ", ".join(f"{f / l:.0%}" for f, l in zip(rep["max_cylinder_force_n"], lim_f))
          + " of the limits; flow " + ", ".join(f"{q / lim_q:.0%}" for q in rep["max_cylinder_flow_m3_s"])
          + f" of the valves'; largest correction {rep['max_correction_m'] * 1e3:.2f} mm; "
            f"{rep['saturated_samples']} of {rep['controller_samples']} samples limited")
    print(f"  written: {out}/control_eval.json, {out}/control_eval.png")
    return 0


def register(sub) -> None:
    from boompump.controllers import CONTROLLERS

    p = sub.add_parser("control-eval", help="open loop vs closed loop with an active vibration controller",
                       description="Design a controller, run the same pumping scenario without and with it, and a "
                                   "free decay with each; print and plot what it achieves and what it uses.")
    p.add_argument("--controller", required=True, choices=CONTROLLERS)
    p.add_argument("--config", metavar="NAME", help="configuration (default: the boom's default, long-span)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--pump-frequency", metavar="HZ", type=float, help="stroke frequency (default 0.40)")
    g.add_argument("--resonant", action="store_true",
                   help="pump at the configuration's first natural frequency (with the high-output pump if the "
                        "default cannot stroke that fast and no --pump is given)")
    p.add_argument("--duration", metavar="S", type=float, help="simulated time of each pumping run (default 60)")
    p.add_argument("--empty", action="store_true", help="run with the pipe empty (the design too)")
    p.add_argument("--reject-harmonics", action="store_true",
                   help="add the stroke-synchronous cancellation of the pump's harmonics up to 6 Hz at the link-5 "
                        "tip (adaptive, phase from the pump's changeovers) on top of the damping controller")
    add_pump_argument(p)
    add_boom_argument(p)
    p.add_argument("--out", metavar="DIR", default="out", help="output folder (default ./out)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=_run)
