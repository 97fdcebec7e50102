"""The `boompump control-eval` command: a controller against open loop on the same scenario; with ``--ensemble N``
also the same nominal design judged on N members of the uncertain parameters (`boompump.studies.ensemble.control`),
written beside it as ensemble.json and ensemble.png."""

from __future__ import annotations

import json
from pathlib import Path

from boompump.cli.options import add_boom_argument, add_ensemble_arguments, add_pump_argument, json_text, rank_text


def _run(args) -> int:
    from boompump.boom.boomfile import load_boom
    from boompump.errors import InputError
    from boompump.io import atomic_write_text, check_output
    from boompump.studies.control_eval import evaluate, plot

    if args.controller == "lqg-lateral":
        raise InputError("--controller lqg-lateral: control-eval judges a controller through the cylinders (the tip's "
                         "vertical response); the lateral LQG runs in CoSimulation, e.g. on the built-in slew scenario")
    out = check_output(args.out, "--out", "dir")  # before the runs: nothing computed is lost to a bad location
    boom = load_boom(args.boom) if args.boom else None
    if args.duration is not None and not (args.duration >= 20.0):
        raise InputError(f"--duration: must be at least 20 s (the steady state is the second half), got {args.duration}")
    plan = _ensemble_plan(args, boom)  # validated before the nominal run
    import warnings

    with warnings.catch_warnings():  # Riccati solvers' conditioning notes and the decay fit's trial points
        warnings.simplefilter("ignore")
        result = evaluate(args.controller, args.config, args.pump_frequency, args.resonant,
                          args.duration or 60.0, boom=boom, pipe_filled=False if args.empty else None,
                          params={"reject_harmonics": True} if args.reject_harmonics else None, pump_file=args.pump)
    rep = result["report"]
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt

    plt.close(plot(result, out / "control_eval.png"))
    ens = None
    if plan is not None:
        ens, summary = _run_ensemble(args, plan, rep, boom)
        rep = {**rep, "ensemble": summary}
    atomic_write_text(out / "control_eval.json", json.dumps(rep, indent=2) + "\n")
    status = 0
    if ens is not None and (ens["status"] != "complete" or ens["failed"]):
        status = 1
    if args.json:
        print(json_text(rep, "control-eval"))
        _ensemble_failure(ens, rep, out)
        return status
    print(f"{rep['controller']}{' + harmonic cancellation' if rep['harmonic_cancellation'] else ''} in "
          f"{rep['config']}, pumping at {rep['pump_frequency_hz']:.3f} Hz"
          + (f" (pump {Path(rep['pump_file']).stem})" if rep["pump_file"] else ""))
    print(f"  {rep['description']}")
    print(f"  first-mode damping ratio: open loop {rep['first_mode_damping_ratio_open_loop']:.3f}, closed loop "
          f"{rep['first_mode_damping_ratio']:.3f} (free-decay fit {rep['first_mode_damping_ratio_free_decay_fit']:.3f})")
    print(f"  tip acceleration RMS: {rep['tip_acceleration_rms_open_loop_m_s2']:.3f} -> "
          f"{rep['tip_acceleration_rms_m_s2']:.3f} m/s² ({rep['rms_reduction_db']:.1f} dB); below "
          f"{rep['control_band_hz']:g} Hz {rep['tip_acceleration_rms_in_band_open_loop_m_s2']:.3f} -> "
          f"{rep['tip_acceleration_rms_in_band_m_s2']:.3f} m/s² ({rep['rms_reduction_in_band_db']:.1f} dB)")
    print(f"  free-decay settling time (5 %): {rep['settling_time_open_loop_s']:.1f} -> {rep['settling_time_s']:.1f} s")
    if rep.get("tip_displacement_rms_mm") is not None:
        print(f"  tip placement: displacement RMS {rep['tip_displacement_rms_mm_open_loop']:.1f} -> "
              f"{rep['tip_displacement_rms_mm']:.1f} mm, peak to peak {rep['tip_displacement_peak_to_peak_mm_open_loop']:.0f}"
              f" -> {rep['tip_displacement_peak_to_peak_mm']:.0f} mm")
    if "fatigue" in rep:
        w = rep["worst_section_open_loop"]
        life = lambda h: "unlimited" if h is None else f"{h:,.0f} h"  # noqa: E731
        fs = rep["fatigue"][w]
        factor = rep["life_extension_factor_worst_section"]
        print(f"  fatigue life of {w} (open loop's worst): {life(fs['life_hours_open_loop'])} -> {life(fs['life_hours'])}"
              + (f" (x{factor:.1f})" if factor is not None else ""))
    lim_f, lim_q = rep["cylinder_force_limit_n"], rep["valve_flow_limit_m3_s"]
    print("  actuators: force " + ", ".join(f"{f / l:.0%}" for f, l in zip(rep["max_cylinder_force_n"], lim_f))
          + " of the limits; flow " + ", ".join(f"{q / lim_q:.0%}" for q in rep["max_cylinder_flow_m3_s"])
          + f" of the valves'; largest correction {rep['max_correction_m'] * 1e3:.2f} mm; "
            f"{rep['saturated_samples']} of {rep['controller_samples']} samples limited")
    print(f"  written: {out}/control_eval.json, {out}/control_eval.png")
    if ens is not None:
        _print_ensemble(rep["ensemble"], out)
    _ensemble_failure(ens, rep, out)
    return status


def _ensemble_plan(args, boom):
    """The validated ensemble of --ensemble/--seed/--workers/--uncertainty (None without --ensemble): around the
    boom and the pump the nominal evaluation starts from; nothing is run."""
    from boompump.cli.options import ensemble_size_and_seed

    size = ensemble_size_and_seed(args)
    if size is None:
        return None
    from boompump.boom.boomfile import load_boom
    from boompump.cosim.scenario import resolve_pump_file
    from boompump.pump.config import load_pump
    from boompump.studies.ensemble.run import plan_members

    pump = load_pump(resolve_pump_file(args.pump, "--pump") if args.pump else None)
    return plan_members(boom or load_boom(), pump, *size, args.uncertainty)


def _run_ensemble(args, plan, rep: dict, boom):
    """The members with the nominal design: the nominal's stroke frequency and pump file (``--resonant`` may have
    chosen the high-output pump), the design on the nominal boom (pipe as the nominal's)."""
    import sys

    from boompump.boom.boomfile import load_boom
    from boompump.pump.config import load_pump
    from boompump.studies.ensemble.control import control_ensemble, write_control_ensemble
    from boompump.studies.ensemble.run import plan_members

    if rep["pump_file"] is not None and load_pump(rep["pump_file"]) != plan.pump:
        plan = plan_members(plan.boom, load_pump(rep["pump_file"]), plan.n, plan.seed, plan.registry)
    nominal_boom = boom or load_boom()
    design = nominal_boom.with_pipe(False) if args.empty else nominal_boom
    options = {"controller_name": args.controller, "config": rep["config"], "pump_frequency_hz": rep["pump_frequency_hz"],
               "duration_s": args.duration or 60.0, "params": {"reject_harmonics": True} if args.reject_harmonics else None,
               "pipe_filled": False if args.empty else None}
    show = (not args.json) and sys.stderr.isatty()
    ens = control_ensemble(plan, rep, options, design, workers=args.workers, progress=show)
    return ens, write_control_ensemble(plan, ens, args.out)


def _ensemble_failure(ens, rep: dict, out) -> None:
    import sys

    if ens is None or (ens["status"] == "complete" and not ens["failed"]):
        return
    e = rep["ensemble"]
    what = ens["status"] if ens["status"] != "complete" else (
        f"{e['failed']} of {e['members']} members did not complete (their status is in ensemble.json)")
    print(f"boompump control-eval: ensemble {what}; the members finished are in {out}/ensemble.json",
          file=sys.stderr)


def _print_ensemble(e: dict, out) -> None:
    print(f"  ensemble: {e['complete']} of {e['members']} members complete{_rejected(e)}, "
          f"{e['closed_loop_stable_members']} closed-loop stable (seed {e['seed']}, {e['workers']} workers, "
          f"{e['wall_time_s']:.1f} s); controller designed on the nominal model")
    print("  5 / 50 / 95 %, nominal, most influential (Spearman rho, partial rank correlation):")
    for r in e["results"].values():
        vals = " / ".join("-" if v is None else f"{v:.4g}" for v in (r["p5"], r["p50"], r["p95"]))
        top = r["ranks"][0] if r["ranks"] and r["ranks"][0]["spearman_rho"] is not None else None
        lead = rank_text(top) if top else "-"
        nominal = "-" if r["nominal"] is None else f"{r['nominal']:.4g}"
        print(f"    {r['label']:<54} {vals} {r['unit']}, nominal {nominal}; {lead}")
    print(f"  ensemble results in {out}/ (ensemble.json, ensemble.png)")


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
    add_ensemble_arguments(p, "ensemble (robustness of the nominal design: docs/uncertainty.md)",
                           "also judge the controller, designed on the nominal model, on N members (2-4096) over the "
                           "uncertain parameters of the registry (scrambled Sobol'), and write ensemble.json "
                           "(5/50/95 %% of every headline number with the nominal, Spearman ranks) and ensemble.png "
                           "into --out")
    p.set_defaults(func=_run)


def _rejected(e: dict) -> str:
    """", k rejected (...)" when members contradict the measured f1 (docs/uncertainty.md), else ""."""
    k = e.get("rejected", 0)
    return f", {k} rejected (no EI factor gives them the measured f1)" if k else ""
