"""The `boompump simulate` command: run a co-simulation scenario and write its results; with ``--ensemble N`` also
N members over the uncertain parameters (`boompump.studies.ensemble`), written beside it as ensemble.json and
ensemble.png."""

from __future__ import annotations

import sys

from boompump.cli.options import (add_clip_arguments, add_ensemble_arguments, add_scenario_arguments, clip_options, json_text, rank_text,
                                  scenario_of)


def _run(args) -> int:
    from boompump.cosim.results import write_results
    from boompump.cosim.simulation import CoSimulation
    from boompump.io import check_output

    scenario = scenario_of(args, 60.0)
    steady = _steady_stop(args, scenario)
    check_output(args.out, "--out", "dir")  # before the run: nothing computed is lost to a bad location
    plan = _ensemble_plan(args, scenario, steady)  # validated before the nominal run too
    if scenario.tip_moves or scenario.tip_velocity:  # planned into stroke commands (targets checked) before the run
        from boompump.motion.simulate import TrajectorySimulation, plan_tip_moves

        sim = TrajectorySimulation(scenario, plan_tip_moves(scenario))
    else:
        sim = CoSimulation(scenario)
    clip = clip_options(args, args.clip) if args.clip else None
    if clip is not None:
        clip.check(sim.physics.model, "--clip")
    show = (not args.json) and sys.stderr.isatty()
    clip_info = None
    if clip is not None:
        from boompump.render.clips import run_with_clip

        results, clip_info = run_with_clip(sim, clip, progress=show)
    elif steady is not None:
        results = sim.run(progress=show, steady=steady, periodic=True)
    else:
        results = sim.run(progress=show)
    summary = write_results(results, args.out)
    if steady is not None:
        summary = {**summary, "steady": results.steady, "periodic_start": results.periodic_start}
        _add_to_summary_file(args.out, summary["steady"], "steady")
        _add_to_summary_file(args.out, summary["periodic_start"], "periodic_start")
    if clip_info is not None:
        summary = {**summary, "clip": clip_info}
    ensemble = None
    if plan is not None and results.status == "complete":
        from boompump.studies.ensemble import run_ensemble, write_ensemble

        ensemble = run_ensemble(plan, results, workers=args.workers, progress=show)
        summary = {**summary, "ensemble": write_ensemble(ensemble, args.out)}
        _add_to_summary_file(args.out, summary["ensemble"])
    if args.json:
        print(json_text(summary, "simulate"))
    else:
        print(f"{scenario.name}: {results.status}; {summary['simulated_time_s']:.1f} s simulated at "
              f"{summary['real_time_factor']:.1f}x real time")
        print(f"  tip acceleration RMS {summary['tip_acceleration_rms_m_s2']:.3f} m/s², peak "
              f"{summary['tip_acceleration_peak_m_s2']:.3f} m/s², dominant {summary['dominant_frequency_hz']:.3f} Hz")
        print(f"  max cylinder force {summary['max_cylinder_force_n'] / 1e3:.0f} kN; results in {args.out}/")
        if steady is not None:
            st = summary["steady"]
            print(f"  steady: {st['strokes_simulated']} strokes from the periodic start, "
                  + ("converged" if st["converged"] else
                     f"NOT converged within the cap of {st['max_duration_s']:g} s")
                  + f" (tolerance {st['tolerance']:g}); window from {st['window_start_s']:.1f} s")
        if clip_info is not None:
            print(f"  clip {clip_info['clip']}: {clip_info['frames']} frames at {clip_info['fps']:g} fps")
        if ensemble is not None:
            _print_ensemble(summary["ensemble"], args.out)
    if results.status != "complete":
        print(f"boompump simulate: {results.status}; the results up to then are in {args.out}/", file=sys.stderr)
        return 1
    if plan is not None and results.status == "complete" and (ensemble.status != "complete" or ensemble.failed):
        e = summary["ensemble"]
        what = ensemble.status if ensemble.status != "complete" else (
            f"{e['failed']} of {e['members']} members did not complete (their status is in ensemble.json)")
        print(f"boompump simulate: ensemble {what}; the members finished are in {args.out}/ensemble.json",
              file=sys.stderr)
        return 1
    return 0


def _add_to_summary_file(out, ensemble: dict, key: str = "ensemble") -> None:
    """summary.json with ``ensemble`` added under ``key`` (the ensemble's summary, bands and ranks; a steady run's
    stop) (rewritten atomically)."""
    import json
    from pathlib import Path

    from boompump.io import atomic_write_text

    path = Path(out) / "summary.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    data[key] = ensemble
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")  # (as write_results: NaN allowed)


def _steady_stop(args, scenario):
    """The `SteadyStop` of --steady [TOL] (None without it): the scenario must be steady pumping; --duration (default
    110 s) is the cap."""
    if args.steady is None:
        return None
    from boompump.cosim.steady import SteadyStop, check_steady_scenario
    from boompump.errors import InputError

    if args.clip:
        raise InputError("--steady: not with --clip (a clip's length is its scenario's duration)")
    check_steady_scenario(scenario)
    if not (args.steady == args.steady and 0.0 < args.steady <= 0.2):
        raise InputError(f"--steady: must be a tolerance in (0, 0.2] (a fraction: 0.005 is 0.5 %), got {args.steady:g}")
    cap = args.duration if args.duration is not None else 110.0
    return SteadyStop(tolerance=args.steady, max_duration_s=cap).check("--steady")


def _ensemble_plan(args, scenario, steady=None):
    """The validated ensemble of --ensemble/--seed/--uncertainty (None without --ensemble); nothing is run."""
    from boompump.cli.options import ensemble_size_and_seed

    size = ensemble_size_and_seed(args)
    if size is None:
        return None
    from boompump.studies.ensemble import plan_ensemble

    return plan_ensemble(scenario, *size, args.uncertainty, steady=steady)


def _print_ensemble(e: dict, out) -> None:
    print(f"  ensemble: {e['complete']} of {e['members']} members complete{_rejected(e)} (seed {e['seed']}, "
          f"{e['workers']} workers, {e['wall_time_s']:.1f} s); 5 / 50 / 95 %, nominal, most influential (Spearman "
          f"rho, partial rank correlation):")
    scale = {"m/s²": (1.0, "m/s²"), "Hz": (1.0, "Hz"), "N": (1e-3, "kN"), "Pa": (1e-5, "bar")}
    for r in e["results"].values():
        k, unit = scale.get(r["unit"], (1.0, r["unit"]))
        vals = " / ".join("-" if v is None else f"{v * k:.4g}" for v in (r["p5"], r["p50"], r["p95"]))
        top = r["ranks"][0] if r["ranks"] and r["ranks"][0]["spearman_rho"] is not None else None
        lead = rank_text(top) if top else "-"
        nominal = "-" if r["nominal"] is None else f"{r['nominal'] * k:.4g}"
        print(f"    {r['label']:<26} {vals} {unit}, nominal {nominal}; {lead}")
    print(f"  ensemble results in {out}/ (ensemble.json, ensemble.png)")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="boom/pump co-simulation of a scenario",
                       description="Co-simulate the boom (MuJoCo) and the pump, writing results.nc, summary.json "
                                   "and plots into --out. Built-in scenarios: movement, pumping, moving-pumping, slew (on boom40-spatial).")
    add_scenario_arguments(p, default_duration_s=60.0)
    p.add_argument("--out", metavar="DIR", default="out", help="output folder (default ./out)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    p.add_argument("--clip", metavar="FILE", help="also render a clip of the run (.mp4 or .gif; see `boompump render`)")
    p.add_argument("--steady", metavar="TOL", type=float, nargs="?", const=0.005, default=None,
                   help="steady pumping: start on the predicted periodic steady state and stop when the per-stroke "
                        "statistics converged within TOL (a fraction, default 0.005); --duration is the cap "
                        "(default 110 s); summary.json says strokes_simulated and converged")
    add_clip_arguments(p)
    add_ensemble_arguments(p, "ensemble (uncertainty of the result: docs/uncertainty.md)",
                           "also run N members (2-4096) over the uncertain parameters of the registry, quasi-random "
                           "(scrambled Sobol'), and write ensemble.json (5/50/95 %% of every headline number with "
                           "the nominal, Spearman ranks of the parameters) and ensemble.png into --out")
    p.set_defaults(func=_run)


def _rejected(e: dict) -> str:
    """", k rejected (...)" when members contradict the measured f1 (docs/uncertainty.md), else ""."""
    k = e.get("rejected", 0)
    return f", {k} rejected (no EI factor gives them the measured f1)" if k else ""
