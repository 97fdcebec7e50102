"""The `boompump sweep` command: stroke frequency × configuration grids, resonance maps and safe bands; with
``--ensemble N`` also the map's band over N members of the uncertain parameters (`boompump.studies.ensemble.sweep`),
written beside it as ensemble.nc, ensemble.json and ensemble_map.png."""

from __future__ import annotations

import sys

from boompump.cli.options import add_ensemble_arguments, json_text, rank_text


def _run(args) -> int:
    from boompump.errors import InputError
    from boompump.io import check_output
    from boompump.studies.sweep import make_spec, run_sweep, write_sweep

    spec = make_spec(args.boom, args.configs, args.family, args.frequencies, args.engine, args.duration, args.pump,
                     args.steady)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: must be at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers/--scheduler: give one of them")
    if not (args.threshold > 0):
        raise InputError(f"--threshold: must be a positive acceleration in m/s², got {args.threshold}")
    check_output(args.out, "--out", "dir")  # before any point: nothing computed is lost to a bad location
    plan = _ensemble_plan(args, spec)  # validated before any point too
    show = (not args.json) and sys.stderr.isatty()
    results = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=show)
    summary = write_sweep(results, args.out, args.threshold)
    ens = None
    if plan is not None:
        import json
        from pathlib import Path

        from boompump.io import atomic_write_text
        from boompump.studies.ensemble.sweep import sweep_ensemble
        from boompump.studies.ensemble.sweep_outputs import FILES, write_sweep_ensemble

        ens = sweep_ensemble(plan, results, args.threshold, workers=args.workers, scheduler=args.scheduler,
                             progress=show)
        summary = {**summary, "files": summary["files"] + FILES, "ensemble": write_sweep_ensemble(ens, args.out)}
        atomic_write_text(Path(args.out) / "summary.json", json.dumps(summary, indent=2))
    if args.json:
        print(json_text(summary, "sweep"))
    else:
        print(f"sweep ({spec.engine}): {spec.n_points} points, {results.computed} computed, "
              f"{spec.n_points - results.computed} loaded, {len(results.errors)} failed, {results.wall_time_s:.1f} s")
        print(f"  forcing: {summary['forcing']}")
        if summary.get("steady_tolerance") is not None:
            bad = summary["unconverged_points"]
            print(f"  steady runs (tolerance {summary['steady_tolerance']:g}): {summary['converged_points']} converged, "
                  f"{len(bad)} not within the cap of {spec.duration_s:g} s"
                  + (f" ({', '.join(bad[:5])}{', ...' if len(bad) > 5 else ''})" if bad else "")
                  + f"; {summary['mean_simulated_time_s']:.1f} s simulated per point on average")
        for c in summary["configurations"]:
            band = c["safe_band_hz"]
            band_s = f"{band[0]:.3f}-{band[1]:.3f} Hz" if band else "none"
            peak = c["max_tip5_acceleration_rms_m_s2"]
            peak_s = f"{peak:.2f} m/s² at {c['at_frequency_hz']:.3f} Hz" if peak is not None else "-"
            f1 = c["natural_frequencies_hz"][0]
            print(f"  {c['label']:<16} f1 {f1:.3f} Hz  max tip RMS {peak_s}  safe (< {args.threshold:g} m/s²) {band_s}")
            if "max_tip5_lateral_acceleration_rms_m_s2" in c:  # a spatial boom
                lat = c["max_tip5_lateral_acceleration_rms_m_s2"]
                lat_s = f"{lat:.3g} m/s² at {c['lateral_at_frequency_hz']:.3f} Hz" if lat is not None else "-"
                print(f"  {'':<16} slew {c['slew_deg']:g} deg  max lateral tip RMS {lat_s}")
        if "lateral_response" in summary:
            print(f"  lateral response: {summary['lateral_response']}")
        lateral_map = ", lateral_map.png" if "lateral_response" in summary else ""
        print(f"  results in {args.out}/ (sweep.nc, resonance_map.png{lateral_map}, summary.json)")
        if ens is not None:
            _print_ensemble(summary["ensemble"], args.out)
    if ens is not None and (ens.status != "complete" or ens.failed):
        e = summary["ensemble"]
        what = ens.status if ens.status != "complete" else (
            f"{e['failed']} of {e['members']} members did not complete (their status is in ensemble.json)")
        print(f"boompump sweep: ensemble {what}; the members finished are in {args.out}/ensemble.nc",
              file=sys.stderr)
        return 1
    return 1 if results.errors else 0


def _ensemble_plan(args, spec):
    """The validated ensemble of --ensemble/--seed/--uncertainty (None without --ensemble); nothing is run."""
    from boompump.cli.options import ensemble_size_and_seed
    from boompump.errors import InputError

    size = ensemble_size_and_seed(args, with_workers=False)  # the sweep's --workers serve its points too
    if size is None:
        return None
    from boompump.pump.config import load_pump
    from boompump.studies.ensemble.run import plan_members
    from boompump.studies.sweep.run import _boom_of

    n, seed = size
    if spec.engine != "linear":
        raise InputError("--ensemble: a sweep ensemble runs on the linear engine only (--engine linear); "
                         "`simulate --ensemble N` runs co-simulation members")
    return plan_members(_boom_of(spec), load_pump(spec.pump_file), n, seed, args.uncertainty)


def _print_ensemble(e: dict, out) -> None:
    m = e["map"]
    width = "-" if m["band_width_db_median"] is None else f"{m['band_width_db_median']:.1f} dB"
    print(f"  ensemble: {e['complete']} of {e['members']} members complete{_rejected(e)} (seed {e['seed']}, {e['workers']} "
          f"workers, {e['wall_time_s']:.1f} s, {e['member_evaluations_per_s'] or 0:,.0f} member-points/s); "
          f"nominal inside the 5-95 % tip-RMS band at {m['nominal_inside_band']} of {m['points_banded']} points; "
          f"median band width {width}")
    print("  per configuration, 5 / 50 / 95 % (nominal), most influential (Spearman rho, partial rank correlation):")
    for c in e["configurations"]:
        for key, scale, unit in (("peak_tip5_acceleration_rms", 1.0, "m/s²"), ("peak_frequency", 1.0, "Hz"),
                                 ("first_natural_frequency", 1.0, "Hz")):
            r = c["results"][key]
            vals = " / ".join("-" if v is None else f"{v * scale:.4g}" for v in (r["p5"], r["p50"], r["p95"]))
            ranks = [x for x in r["ranks"][:2] if x["spearman_rho"] is not None]
            lead = ", ".join(rank_text(x) for x in ranks) or "-"
            nominal = "-" if r["nominal"] is None else f"{r['nominal'] * scale:.4g}"
            name = {"peak_tip5_acceleration_rms": "peak tip RMS", "peak_frequency": "at",
                    "first_natural_frequency": "f1"}[key]
            print(f"    {c['label']:<16} {name:<13} {vals} {unit} ({nominal}); {lead}")
    print(f"  ensemble results in {out}/ (ensemble.nc, ensemble.json, ensemble_map.png)")


def register(sub) -> None:
    p = sub.add_parser("sweep", help="stroke frequency x configuration sweep: resonance map and safe bands",
                       description="Sweep the pump's stroke frequency against the boom's configuration. Writes "
                                   "sweep.nc (the labelled grid), resonance_map.png and summary.json into --out; "
                                   "each finished point is kept in --out/points/, so a rerun resumes (a damaged "
                                   "point file is recomputed). The linear engine's pump spectra are cached in "
                                   "$BOOMPUMP_CACHE_DIR (default $XDG_CACHE_HOME/boompump or ~/.cache/boompump).")
    p.add_argument("--boom", metavar="FILE", help="boom file (default boom40)")
    p.add_argument("--pump", metavar="FILE|NAME",
                   help="pump parameter file (TOML overrides of pump/defaults.toml) or a shipped name: high-output "
                        "(a what-if rating up to 0.828 Hz); default: the defaults (up to 0.509 Hz)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--configs", metavar="A,B,...", help="named configurations, e.g. long-span,high-reach,m-fold")
    g.add_argument("--family", metavar="NAME:START:STOP:N",
                   help="one-parameter family: reach:0:1:9 (m-fold to long-span) or joint0:0:85:10 (deg)")
    p.add_argument("--frequencies", metavar="START:STOP:STEP", default="0.2:0.5:0.01",
                   help="stroke frequencies, Hz (default 0.2:0.5:0.01; at most the pump's maximum stroke frequency)")
    p.add_argument("--engine", choices=("linear", "time"), default="linear",
                   help="linear: linearised boom x pump spectrum (fast); time: full co-simulation (default linear)")
    p.add_argument("--duration", metavar="S", type=float, help="time engine: simulated time per point (default 110 s)")
    p.add_argument("--steady", metavar="TOL", type=float, nargs="?", const=0.005, default=None,
                   help="time engine: start each point on its predicted periodic steady state and stop when its "
                        "statistics converged within TOL (a fraction, default 0.005); --duration is then the cap")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (default ./sweep)")
    p.add_argument("--workers", metavar="N", type=int,
                   help="worker processes, started once per sweep (default: all cores; a linear sweep of a few "
                        "seconds' work runs in this process, which is faster than starting workers)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--threshold", metavar="M_S2", type=float, default=1.0,
                   help="tip-5 acceleration RMS under which a stroke frequency is safe (default 1.0 m/s²)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    add_ensemble_arguments(p, "ensemble (the map's uncertainty band: docs/uncertainty.md)",
                           "also compute the grid for N members (2-4096) over the uncertain parameters of the "
                           "registry (scrambled Sobol', linear engine, on the same workers or --scheduler) and write "
                           "ensemble.nc (5/50/95 %% per point, Spearman ranks), ensemble.json and ensemble_map.png "
                           "into --out", with_workers=False)
    p.set_defaults(func=_run)


def _rejected(e: dict) -> str:
    """", k rejected (...)" when members contradict the measured f1 (docs/uncertainty.md), else ""."""
    k = e.get("rejected", 0)
    return f", {k} rejected (no EI factor gives them the measured f1)" if k else ""
