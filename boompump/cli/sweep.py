"""The `boompump sweep` command: stroke frequency × configuration grids, resonance maps and safe bands."""

from __future__ import annotations

import sys

from boompump.cli.options import json_text


def _run(args) -> int:
    from boompump.errors import InputError
    from boompump.io import check_output
    from boompump.studies.sweep import make_spec, run_sweep, write_sweep

    spec = make_spec(args.boom, args.configs, args.family, args.frequencies, args.engine, args.duration, args.pump)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: must be at least 1, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers/--scheduler: give one of them")
    if not (args.threshold > 0):
        raise InputError(f"--threshold: must be a positive acceleration in m/s², got {args.threshold}")
    check_output(args.out, "--out", "dir")  # before any point: nothing computed is lost to a bad location
    show = (not args.json) and sys.stderr.isatty()
    results = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=show)
    summary = write_sweep(results, args.out, args.threshold)
    if args.json:
        print(json_text(summary, "sweep"))
    else:
        print(f"sweep ({spec.engine}): {spec.n_points} points, {results.computed} computed, "
              f"{spec.n_points - results.computed} loaded, {len(results.errors)} failed, {results.wall_time_s:.1f} s")
        for c in summary["configurations"]:
            band = c["safe_band_hz"]
            band_s = f"{band[0]:.3f}-{band[1]:.3f} Hz" if band else "none"
            peak = c["max_tip5_acceleration_rms_m_s2"]
            peak_s = f"{peak:.2f} m/s² at {c['at_frequency_hz']:.3f} Hz" if peak is not None else "-"
            f1 = c["natural_frequencies_hz"][0]
            print(f"  {c['label']:<16} f1 {f1:.3f} Hz  max tip RMS {peak_s}  safe (< {args.threshold:g} m/s²) {band_s}")
        print(f"  results in {args.out}/ (sweep.nc, resonance_map.png, summary.json)")
    return 1 if results.errors else 0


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
    p.add_argument("--out", metavar="DIR", default="sweep", help="output folder (default ./sweep)")
    p.add_argument("--workers", metavar="N", type=int,
                   help="worker processes, started once per sweep (default: all cores; a linear sweep of a few "
                        "seconds' work runs in this process, which is faster than starting workers)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--threshold", metavar="M_S2", type=float, default=1.0,
                   help="tip-5 acceleration RMS under which a stroke frequency is safe (default 1.0 m/s²)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    p.set_defaults(func=_run)
