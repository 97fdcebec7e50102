"""Throughput of the sweep's engines, measured in one run.

    python benchmarks/bench_sweep.py [--repeat 3] [--time-points 8] [--duration 110] [--members 16] [--no-linear]
                                     [--no-time] [--no-cli] [--no-ensemble] [--maps small,large]
    python benchmarks/bench_sweep.py --exact-map [--repeat 3] [--map-poses 4] [--map-frequencies 6] [--duration 110]

linear engine, on the 21-configuration x 61-frequency grid (reach:0:1:21 x 0.20:0.50:0.005, 1281 points), one
core:
  * set-up per frequency and head node (`sweep.pump_spectrum`), per configuration (`sweep.configuration_model`);
    per point after the set-up, one point at a time (`sweep.linear_point`) and a configuration's row at once (what
    `run_sweep` does);
  * the whole `run_sweep` with 1 worker: cold (empty output folder, empty spectra cache), warm (spectra cached,
    empty output folder) and a rerun (every point loaded from its file), points/s, the median of --repeat runs,
    in this process (imports done, numba kernels loaded and compiled: the set-up figures above do that);
  * cold and warm through the command line in a fresh process (`boompump sweep`, default workers: a sweep this
    size runs in-process), interpreter start, imports and kernel loading included.
  The spectra cache is a temporary folder (BOOMPUMP_CACHE_DIR), never the user's.
ensemble (the banded map, `sweep --ensemble N` on the linear engine, --maps): `sweep_ensemble` of --members members
(N = 16 by default, seed 0; the rejected ones cost their f1 calibration only) over a small named map (long-span,
high-reach, m-fold x 0.20:0.50:0.01, 93 points) and a large family map (reach:0:1:30 x 0.20:0.50:0.003, 3030
points), with 1 and 2 workers, the median of --repeat runs, the nominal sweep not included (its time is printed),
the reduction to bands and ranks included (and printed). A point of the banded map is one (configuration,
frequency) with all N of its members: the rate is banded-map points/s (points / wall time; the floor of issue 14 is
>= 1000 of these), with member evaluations/s beside it (N x points / wall time). And one member's cost split into
its parts (f1 calibration, the configurations' modal models, the pump spectra, the points), medians over 4
members on one core, with a rejected member's cost: what a banded map cannot go below.
time engine: `run_sweep` of --time-points points (long-span from 0.40 Hz, 0.005 Hz apart) with 1 worker, with 2
workers (a pool started by the run: its start is in the time), and as two independent processes at once, each
running half of the points with 1 worker and timed around its `run_sweep` (after its imports and a warm-up, as this
process is warmed before its 1-worker run): points/s, the median of --repeat rounds, and the ratio of the 2-worker
rate to the two processes' (target: at least 0.90). The load average (1 min) is printed before and after each part:
the 2-core VM is shared, and other work running lowers every parallel figure.
exact map (issue 18, --exact-map, only this part): the time engine on the 3030-point map reach:0:1:30 x
0.20:0.50:0.003 with steady points (`sweep --steady`) beside the fixed --duration runs, on an evenly spread subset
(`exact_map_part`), 2 workers: points/s, simulated seconds per point, unconverged points, the whole map's time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from boompump.boom.boomfile import load_boom
from boompump.studies import sweep
from boompump.studies.sweep import linear_engine

GRID = dict(family="reach:0:1:21", frequencies="0.20:0.50:0.005")
_INDEPENDENT = """
import sys, tempfile, time
from boompump.studies import sweep
from boompump.studies.sweep import time_engine
s = sweep.make_spec(configs="long-span", frequencies=sys.argv[1], engine="time", duration_s=float(sys.argv[2]))
time_engine.warm_up()
with tempfile.TemporaryDirectory() as d:
    t = time.perf_counter()
    sweep.run_sweep(s, d, workers=1)
    print(time.perf_counter() - t)
"""


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def _timed_run(spec, workers, cache: Path | None = None, out: Path | None = None) -> float:
    if cache is not None:
        shutil.rmtree(cache, ignore_errors=True)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        sweep.run_sweep(spec, out or d, workers=workers)
        return time.perf_counter() - t0


def linear(args, cache: Path) -> None:
    boom = load_boom()
    params = sweep.pump_parameters()
    spec = sweep.make_spec(**GRID)
    freqs = spec.frequencies_hz
    sweep.pump_spectrum(freqs[0], 20.0, pump_params=params)  # compiles the pump run (once per process)
    t0 = time.perf_counter()
    spectra = [sweep.pump_spectrum(f, 20.0, pump_params=params) for f in freqs[:10]]
    t_spec = (time.perf_counter() - t0) / 10
    t0 = time.perf_counter()
    models = [sweep.configuration_model(boom, c.angles_deg) for c in spec.configurations]
    t_conf = (time.perf_counter() - t0) / len(models)
    spectra = [spectra[i % 10] for i in range(len(freqs))]
    n = len(models) * len(spectra)
    t0 = time.perf_counter()
    for m in models:
        for s in spectra:
            sweep.linear_point(m, s)
    one = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for m in models:
        linear_engine._points_task(m, [dict.fromkeys(sweep.head_nodes(m.head_m), s) for s in spectra])
    row = n / (time.perf_counter() - t0)
    print(f"linear: set-up {t_spec * 1e3:.1f} ms per pump spectrum (frequency x head node), {t_conf * 1e3:.1f} ms per "
          f"configuration; after the set-up {one:,.0f} points/s one at a time, {row:,.0f} points/s a row at once "
          f"({n} points, one core)")
    print(f"linear: load average before the whole runs: {_load()}")
    cold, warm, rerun = [], [], []
    for _ in range(args.repeat):
        cold.append(_timed_run(spec, 1, cache=cache))
        warm.append(_timed_run(spec, 1))
        with tempfile.TemporaryDirectory() as d:
            _timed_run(spec, 1, out=Path(d))
            rerun.append(_timed_run(spec, 1, out=Path(d)))
    for name, times in (("cold (empty output folder, empty spectra cache)", cold),
                        ("warm (spectra cached, empty output folder)", warm), ("rerun (every point loaded)", rerun)):
        med = statistics.median(times)
        print(f"linear: run_sweep of {spec.n_points} points, 1 worker, {name}: {med:.3f} s = "
              f"{spec.n_points / med:,.0f} points/s (median of {len(times)}: "
              f"{', '.join(f'{spec.n_points / t:,.0f}' for t in times)})")
    print(f"linear: load average after: {_load()}")
    if args.no_cli:
        return
    argv = [sys.executable, "-m", "boompump", "sweep", "--family", GRID["family"], "--frequencies",
            GRID["frequencies"], "--json"]
    env = {**os.environ, "BOOMPUMP_CACHE_DIR": str(cache)}
    walls = {}
    for _ in range(args.repeat):
        shutil.rmtree(cache, ignore_errors=True)
        for name in ("cold", "warm"):
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                out = subprocess.run([*argv, "--out", d], env=env, capture_output=True, text=True, check=True)
                walls.setdefault(name, []).append(time.perf_counter() - t0)
                assert json.loads(out.stdout)["computed"] == spec.n_points
    print(f"linear: `boompump sweep --family {GRID['family']} --frequencies {GRID['frequencies']}` in a fresh process: "
          + ", ".join(f"{name} {statistics.median(t):.2f} s ({spec.n_points / statistics.median(t):,.0f} points/s)"
                      for name, t in walls.items())
          + " (medians; interpreter start, imports, kernels and the output files included)")


ENSEMBLE_MAPS = {  # name -> (make_spec arguments, label)
    "small": (dict(configs="long-span,high-reach,m-fold", frequencies="0.20:0.50:0.01"),
              "long-span,high-reach,m-fold x 0.20:0.50:0.01"),
    "large": (dict(family="reach:0:1:30", frequencies="0.20:0.50:0.003"), "reach:0:1:30 x 0.20:0.50:0.003"),
}


def _member_parts(plan, spec) -> tuple[dict, int, float]:
    """One member's cost split into the member task's steps, timed one by one on one core (medians over the first
    4 members the calibration does not reject), the number of pump spectra, and the median cost of a rejected
    member (its calibration: the secant steps, then Brent's bracket that fails; NaN when none is rejected)."""
    from boompump.studies.ensemble import members as mb
    from boompump.studies.sweep.spectra import _spectra_task, head_nodes

    try:
        from boompump.studies.ensemble.sweep import _member_spectra
    except ImportError:  # (an older tree, to compare with: every member computes its spectra)
        def _member_spectra(jobs, freqs, params, shared):
            return dict(zip(jobs, _spectra_task([(freqs[fi], h) for fi, h in jobs], params)))

    parts = {"calibration": [], "modal models": [], "pump spectra": [], "points": [], "of which section fatigue": []}
    nominal_params = linear_engine.pump_parameters_for(plan.boom, spec.pump_file)
    shared = (nominal_params, spec.pump_source if spec.pump_file is not None else "")
    n_spectra, rejected = 0, []
    for i in range(plan.n):
        if len(parts["points"]) == 4 and rejected:
            break
        t0 = time.perf_counter()
        try:
            inp = mb.member_inputs(plan.boom, plan.pump, plan.registry, plan.samples[i], plan.f1_target_hz)
        except mb.CalibrationImpossible:
            rejected.append(time.perf_counter() - t0)
            continue
        if len(parts["points"]) == 4:
            continue
        params = inp.pump.replace(pipeline_length_m=nominal_params.pipeline_length_m)
        t1 = time.perf_counter()
        models = linear_engine._model_task(inp.boom, list(spec.configurations), params)
        t2 = time.perf_counter()
        nodes = sorted({h for m in models for h in head_nodes(m.head_m)})
        jobs = [(fi, h) for fi in range(len(spec.frequencies_hz)) for h in nodes]
        table = _member_spectra(jobs, spec.frequencies_hz, params, shared)
        n_spectra = len(jobs)
        t3 = time.perf_counter()
        for m in models:
            linear_engine._points_task(m, [{h: table[fi, h] for h in head_nodes(m.head_m)}
                                           for fi in range(len(spec.frequencies_hz))])
        t4 = time.perf_counter()
        for m in models:  # the same points without the monitored sections' stresses and rainflow counting
            linear_engine._points_task(dataclasses.replace(m, stress_outputs=None),
                                       [{h: table[fi, h] for h in head_nodes(m.head_m)}
                                        for fi in range(len(spec.frequencies_hz))])
        t5 = time.perf_counter()
        for key, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, (t4 - t3) - (t5 - t4))):
            parts[key].append(dt)
    return ({k: statistics.median(v) for k, v in parts.items()}, n_spectra,
            statistics.median(rejected) if rejected else float("nan"))


def ensemble_part(args) -> None:
    from boompump.pump.config import load_pump
    from boompump.studies.ensemble import sweep as ens_sweep
    from boompump.studies.ensemble.registry import load_registry
    from boompump.studies.ensemble.run import plan_members
    from boompump.studies.sweep.run import _boom_of

    linear_engine.warm_up()
    for name in args.maps.split(","):
        kwargs, label = ENSEMBLE_MAPS[name]
        spec = sweep.make_spec(**kwargs)
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            nominal = sweep.run_sweep(spec, d, workers=1)
            t_nominal = time.perf_counter() - t0
        registry = load_registry(args.uncertainty)
        if args.boom_only:  # the parameters that override no pump key: every member's pump is the nominal's
            registry = dataclasses.replace(registry, parameters=tuple(p for p in registry.parameters if not p.pump_keys))
        plan = plan_members(_boom_of(spec), load_pump(spec.pump_file), args.members, 0, registry)
        if args.boom_only:
            print(f"ensemble: --boom-only: sampling {', '.join(registry.names)} (the pump spectra are the nominal "
                  f"sweep's, from its cache)")
        med, n_spectra, t_rej = _member_parts(plan, spec)
        total = sum(v for k, v in med.items() if not k.startswith("of which"))
        print(f"ensemble: {label} ({spec.n_points} points): one member {total:.3f} s on one core = "
              + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in med.items())
              + f" ({len(spec.configurations)} models: {med['modal models'] / len(spec.configurations) * 1e3:.1f} ms "
              f"each; {n_spectra} pump spectra: {med['pump spectra'] / n_spectra * 1e3:.2f} ms each; points "
              f"{med['points'] / spec.n_points * 1e6:.1f} us each; medians of 4 members); a rejected member "
              f"{t_rej * 1e3:.0f} ms; the nominal sweep (not in the figures below) {t_nominal:.2f} s")
        for workers in map(int, args.ensemble_workers.split(",")):
            walls, reduces, loads = [], [], [_load()]
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                ens = ens_sweep.sweep_ensemble(plan, nominal, workers=workers)
                walls.append(time.perf_counter() - t0)
                reduces.append(walls[-1] - ens.wall_time_s)
                assert not ens.failed
            loads.append(_load())
            w, done = statistics.median(walls), len(ens.complete)  # (a rejected member costs its calibration only)
            print(f"ensemble: {label}, {plan.n} members ({done} run, {len(ens.rejected)} rejected), {workers} "
                  f"worker{'s' if workers > 1 else ''}: {w:.2f} s = {spec.n_points / w:,.0f} banded-map points/s "
                  f"(a point with all {done} members; floor 1000), {done * spec.n_points / w:,.0f} member "
                  f"evaluations/s (median of {len(walls)}: " + ", ".join(f"{t:.2f} s" for t in walls)
                  + f"; the reduction to bands and ranks {statistics.median(reduces):.2f} s of it; load average "
                  f"{loads[0]} before, {loads[1]} after)")


def time_engine_part(args) -> None:
    step = 0.005  # up to 0.40 + 0.005 (N - 1): 21 points stay within the default pump's 0.509 Hz
    n = args.time_points
    f = [round(0.40 + step * i, 3) for i in range(n)]
    tspec = sweep.make_spec(configs="long-span", frequencies=f"0.40:{f[-1]}:{step}", engine="time",
                            duration_s=args.duration)
    halves = (f"{f[0]}:{f[n // 2 - 1]}:{step}", f"{f[n // 2]}:{f[-1]}:{step}")
    sweep.time_engine.warm_up()  # this process as warm as the independent processes below
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    print(f"time:   load average before: {_load()} (other processes on the {os.cpu_count()} cores)")
    rates = {"1 worker": [], "2 workers": [], "2 independent processes": []}
    for rnd in range(args.repeat):
        rates["1 worker"].append(n / _timed_run(tspec, 1))
        rates["2 workers"].append(n / _timed_run(tspec, 2))
        procs = [subprocess.Popen([sys.executable, "-c", _INDEPENDENT, h, repr(args.duration)], env=env,
                                  stdout=subprocess.PIPE, text=True) for h in halves]
        both = max(float(p.communicate()[0]) for p in procs)
        rates["2 independent processes"].append(n / both)
        print(f"time:   round {rnd + 1}: " + ", ".join(f"{k} {v[-1]:.3f}" for k, v in rates.items())
              + f" points/s (load {_load()})")
    med = {k: statistics.median(v) for k, v in rates.items()}
    for k, v in med.items():
        print(f"time:   {n} points of {args.duration:g} s, {k}: {v:.3f} points/s (median of {len(rates[k])})")
    per_round = statistics.median(a / b for a, b in zip(rates["2 workers"], rates["2 independent processes"]))
    print(f"time:   1 -> 2 workers: {med['2 workers'] / med['1 worker']:.2f}x; two independent processes: "
          f"{med['2 independent processes'] / med['1 worker']:.2f}x; 2 workers / 2 independent processes: "
          f"{med['2 workers'] / med['2 independent processes']:.2f} (medians; median of the rounds' ratios "
          f"{per_round:.2f}; target >= 0.90)")
    print(f"time:   load average after: {_load()}")


EXACT_MAP = dict(family="reach:0:1:30", frequencies="0.20:0.50:0.003")  # issue 18's map: 30 x 101 = 3030 points


def exact_map_part(args) -> None:
    """Issue 18: the time engine's exact map (EXACT_MAP) with steady points (`sweep --steady`: periodic start, stop
    when converged within 0.5 %, cap --duration) beside today's fixed --duration runs, on a subset of the map spread
    over it (--map-poses poses x --map-frequencies frequencies, evenly spaced indices of the grid; the whole map
    with --map-poses 30 --map-frequencies 101), 2 workers, in the same run: points/s (medians of --repeat rounds),
    the mean simulated seconds per point, the points that did not converge, and the whole map's time at that rate
    (an extrapolation from the subset unless it is the whole map)."""
    full = sweep.make_spec(engine="time", duration_s=args.duration, **EXACT_MAP)
    ci = np.unique(np.round(np.linspace(0, len(full.configurations) - 1, args.map_poses)).astype(int))
    fi = np.unique(np.round(np.linspace(0, len(full.frequencies_hz) - 1, args.map_frequencies)).astype(int))
    sub = dataclasses.replace(full, configurations=tuple(full.configurations[i] for i in ci),
                              frequencies_hz=tuple(full.frequencies_hz[i] for i in fi))
    n = sub.n_points
    specs = {"fixed": sub, "steady": dataclasses.replace(sub, steady_tolerance=0.005)}
    print(f"map:    {full.n_points}-point map ({EXACT_MAP['family']} x {EXACT_MAP['frequencies']}), measured on "
          f"{len(ci)} x {len(fi)} = {n} points (reach {', '.join(c.label.split('=')[1] for c in sub.configurations)};"
          f" {sub.frequencies_hz[0]:g}-{sub.frequencies_hz[-1]:g} Hz), 2 workers; load average before: {_load()}")
    rates = {k: [] for k in specs}
    last = {}
    for rnd in range(args.repeat):
        for k, spec in specs.items():
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                res = sweep.run_sweep(spec, d, workers=2)
                rates[k].append(n / (time.perf_counter() - t0))
                last[k] = res
        print(f"map:    round {rnd + 1}: " + ", ".join(f"{k} {v[-1]:.3f}" for k, v in rates.items())
              + f" points/s (load {_load()})")
    for k in specs:
        rv = last[k].run_values
        med = statistics.median(rates[k])
        unconv = int(np.count_nonzero(rv["converged"] == 0))
        print(f"map:    {k}: {med:.3f} points/s (median of {len(rates[k])}); {np.nanmean(rv['simulated_time']):.1f} s "
              f"simulated per point on average (median {np.nanmedian(rv['simulated_time']):.1f})"
              + (f", {unconv} of {n} points not converged within the {args.duration:g} s cap" if k == "steady" else "")
              + f"; the {full.n_points}-point map at this rate: {full.n_points / med / 60:.1f} min"
              + ("" if n == full.n_points else " (extrapolated)"))
        if k == "steady":
            for c, conf in enumerate(sub.configurations):
                print(f"map:      {conf.label}: simulated s per point " + " ".join(
                    f"{x:.0f}" for x in rv["simulated_time"][c]) + "; converged " + "".join(
                    {1.0: "y", 0.0: "n"}.get(x, "?") for x in rv["converged"][c]))
    a, b = last["fixed"].values["tip5_acceleration_rms"], last["steady"].values["tip5_acceleration_rms"]
    pa, pb = last["fixed"].values["tip5_acceleration_peak"], last["steady"].values["tip5_acceleration_peak"]
    d, dp = np.abs(b / a - 1) * 100, np.abs(pb / pa - 1) * 100
    print(f"map:    steady vs fixed, tip-5 RMS |difference| median {np.nanmedian(d):.2f} %, max {np.nanmax(d):.2f} %, "
          f"within 2 % at {np.count_nonzero(d <= 2)} of {n}; peak median {np.nanmedian(dp):.2f} %, max "
          f"{np.nanmax(dp):.2f} %, within 2 % at {np.count_nonzero(dp <= 2)} of {n}")
    print(f"map:    load average after: {_load()}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs (rounds) per figure; medians are printed (default 3)")
    ap.add_argument("--time-points", type=int, default=8, help="time-engine points, even (default 8)")
    ap.add_argument("--duration", type=float, default=110.0, help="time engine: simulated s per point (default 110)")
    ap.add_argument("--no-linear", action="store_true", help="skip the linear engine")
    ap.add_argument("--no-time", action="store_true", help="skip the time engine")
    ap.add_argument("--no-cli", action="store_true", help="skip the fresh-process runs of the command line")
    ap.add_argument("--no-ensemble", action="store_true", help="skip the banded map (sweep ensembles)")
    ap.add_argument("--exact-map", action="store_true",
                    help="only issue 18's exact map: steady vs fixed time-engine points (skips the other parts)")
    ap.add_argument("--map-poses", type=int, default=4, help="exact map: poses of the subset (default 4; 30: all)")
    ap.add_argument("--map-frequencies", type=int, default=6,
                    help="exact map: frequencies of the subset (default 6; 101: all)")
    ap.add_argument("--members", type=int, default=16, help="ensemble: members (default 16)")
    ap.add_argument("--maps", default="small,large",
                    help="ensemble: the banded maps to run, of " + ", ".join(f"{k} ({v[1]})" for k, v in
                                                                       ENSEMBLE_MAPS.items()) + " (default both)")
    ap.add_argument("--ensemble-workers", default="1,2", help="ensemble: the worker counts to run (default 1,2)")
    ap.add_argument("--uncertainty", default=None, help="ensemble: the registry file (default models/uncertainty.toml)")
    ap.add_argument("--boom-only", action="store_true",
                    help="ensemble: sample only the registry's parameters that touch no pump key (the members' pump "
                         "spectra are then the nominal sweep's, read from its spectra cache)")
    args = ap.parse_args()
    if args.time_points < 2 or args.time_points % 2:
        ap.error("--time-points: an even number, at least 2")
    print(f"# {' '.join(sys.argv)}   ({os.cpu_count()} cores, load average {_load()})")
    if args.exact_map:
        exact_map_part(args)
        return 0
    with tempfile.TemporaryDirectory() as d:
        cache = Path(d) / "cache"
        os.environ["BOOMPUMP_CACHE_DIR"] = str(cache)
        if not args.no_linear:
            linear(args, cache)
        if not args.no_ensemble:
            ensemble_part(args)
    if not args.no_time:
        time_engine_part(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
