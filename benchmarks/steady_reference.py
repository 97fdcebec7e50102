"""The steady run (issue 18: periodic start, stop when converged) against the fixed 110 s run from rest, at 12
points: long-span, high-reach and m-fold at three stroke frequencies each with the default pump, and at its own f1
(m-fold's f1 lies beyond the default pump's 0.509 Hz: that point runs with the what-if `high-output` pump).

    python benchmarks/steady_reference.py [--workers 2] [--tolerance 0.005] [--duration 110] [--poses ...]

Per point: tip-5 and tip-3 acceleration RMS and peak (m/s^2), the largest section stress range (MPa), for the fixed
run (the last 40 s of 110 s, today's time engine) and the steady run (its window), their relative differences, the
simulated seconds of each and whether the steady run converged; then per pose the mean simulated seconds per point,
before and after. The fixed runs' own spread is printed beside them: the same fixed run's figures over the 40 s
window 20 s earlier (50-90 s), since this model's steady state is not exactly periodic (per-stroke RMS and peak
vary from stroke to stroke), so two 40 s windows of one run differ too; and with --long S (default 250; 0: none) a
settled reference, the last 40 s of a fixed run of S s from rest (the 1.5 %-damped f1 transient of the start
decays as exp(-t / 23 s) at long-span's f1: 110 s leave ~5 % of it, 250 s ~0.1 %). Everything runs through
`boompump.studies.sweep.time_engine` (the sweep's own point code), one process per point on a pool of --workers.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import time
from dataclasses import replace

from boompump.cosim.steady import SteadyStop

POSES = {"long-span": (0.30, 0.40, 0.435), "high-reach": (0.30, 0.35, 0.47), "m-fold": (0.30, 0.40, 0.50)}
KEYS = ("tip5_acceleration_rms", "tip5_acceleration_peak", "tip3_acceleration_rms", "tip3_acceleration_peak",
        "max_stress_range")


def _f1(pose: str) -> float:
    from boompump.boom.boomfile import load_boom
    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics

    return round(float(modes(BoomPhysics(load_boom(), pose), 1).frequencies_hz[0]), 3)


def _point(job):
    """One point: (pose, frequency, pump, mode) -> its record (time_engine.point_record) and wall time."""
    pose, f, pump, mode, tol, duration, window = job
    if mode == "long":
        mode, duration = "fixed", tol
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from boompump.cosim.scenario import pumping_scenario, resolve_pump_file
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.steady import SteadyStop
    from boompump.studies.sweep.time_engine import point_record

    pf = resolve_pump_file(pump, "--pump") if pump else None
    sc = replace(pumping_scenario(pose, f, duration), pump_file=pf)
    t0 = time.perf_counter()
    if mode == "fixed":
        res = CoSimulation(sc).run(progress=False)
    else:
        res = CoSimulation(sc).run(progress=False, steady=SteadyStop(tolerance=tol, max_duration_s=duration,
                                                                     window_strokes=window), periodic=True)
    wall = time.perf_counter() - t0
    if res.status != "complete":
        return job, {"error": res.status}, wall, None
    rec = point_record(res)
    rec["max_stress_range"] = max(rec["section_stress_range"], default=float("nan"))
    early = None
    if mode == "fixed" and job[3] == "fixed":  # the same run's figures over the 40 s window 20 s earlier: the reference's own spread
        end = res.time_s[-1] - 20.0
        cut = res.time_s <= end + 1e-9
        sub = replace(res, time_s=res.time_s[cut], signals={k: v[cut] for k, v in res.signals.items()})
        early = point_record(sub)
        early["max_stress_range"] = max(early["section_stress_range"], default=float("nan"))
    return job, rec, wall, early


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tolerance", type=float, default=0.005)
    ap.add_argument("--duration", type=float, default=110.0, help="fixed run's duration and steady run's cap, s")
    ap.add_argument("--poses", default=",".join(POSES))
    ap.add_argument("--window-strokes", type=int, default=SteadyStop.window_strokes,
                    help=f"steady runs: the window's least strokes (default {SteadyStop.window_strokes})")
    ap.add_argument("--long", type=float, default=250.0, help="settled reference: fixed run of this many s (0: none)")
    ap.add_argument("--pump", default=None,
                    help="pump file or shipped name for every point, e.g. rigid-column (default: the shipped pump, "
                         "compressible line; a point beyond its maximum stroke frequency is then left out)")
    args = ap.parse_args()
    from boompump.pump.config import load_pump
    from boompump.pump.oil_side import max_stroke_frequency_hz

    from boompump.cosim.scenario import resolve_pump_file

    f_max = max_stroke_frequency_hz(load_pump(resolve_pump_file(args.pump, "--pump") if args.pump else None))
    jobs = []
    for pose in args.poses.split(","):
        f1 = _f1(pose)
        for f in sorted(POSES[pose] + (f1,)):
            pump = args.pump if f <= f_max else ("high-output" if args.pump is None else "")
            if pump == "":
                print(f"{pose} at {f:g} Hz: beyond the {args.pump} pump's {f_max:.3f} Hz, left out")
                continue
            for mode in ("fixed", "steady") + (("long",) if args.long > 0 else ()):
                jobs.append((pose, f, pump, mode, args.long if mode == "long" else args.tolerance, args.duration,
                             args.window_strokes))
    print(f"load average before: {os.getloadavg()}", flush=True)
    t0 = time.perf_counter()
    jobs.sort(key=lambda j: j[3] != "long")  # the longest first
    with mp.get_context("fork").Pool(args.workers) as pool:
        out = {(j[0], j[1], j[3]): (r, w, e) for j, r, w, e in pool.imap_unordered(_point, jobs)}
    print(f"{len(jobs)} runs in {time.perf_counter() - t0:.1f} s on {args.workers} workers; load average after: "
          f"{os.getloadavg()}")
    worst = {k: 0.0 for k in KEYS}
    worst_long = {k: [0.0, 0.0] for k in KEYS}  # |steady - long|, |fixed - long|
    sim = {}
    nan = float("nan")
    print(f"{'pose':<11}{'f Hz':>7} {'quantity':<24}{'fixed':>9}{'50-90 s':>9}{'steady':>9}{'diff %':>8}"
          f"{'spread %':>9}{'long':>9}{'st-long%':>9}{'fx-long%':>9}")
    for pose in args.poses.split(","):
        for f in sorted({k[1] for k in out if k[0] == pose}):
            (a, wa, e), (b, wb, _) = out[pose, f, "fixed"], out[pose, f, "steady"]
            c = out.get((pose, f, "long"), ({k: nan for k in KEYS}, 0.0, None))[0]
            if "error" in a or "error" in b or "error" in c:
                print(f"{pose:<11}{f:7.3f} error: {a.get('error')} / {b.get('error')} / {c.get('error')}")
                continue
            sim.setdefault(pose, []).append((a["simulated_time"], b["simulated_time"], wa, wb))
            pump = " (high-output pump)" if f > f_max else ""
            for k in KEYS:
                d = 100 * (b[k] / a[k] - 1)
                sp = 100 * (e[k] / a[k] - 1)
                dl, fl = 100 * (b[k] / c[k] - 1), 100 * (a[k] / c[k] - 1)
                worst[k] = max(worst[k], abs(d))
                if dl == dl:
                    worst_long[k] = [max(worst_long[k][0], abs(dl)), max(worst_long[k][1], abs(fl))]
                print(f"{pose:<11}{f:7.3f} {k:<24}{a[k]:9.4f}{e[k]:9.4f}{b[k]:9.4f}{d:8.2f}{sp:9.2f}{c[k]:9.4f}"
                      f"{dl:9.2f}{fl:9.2f}")
            print(f"{'':<19}steady: {b['strokes_simulated']} strokes, {b['simulated_time']:.1f} s, converged "
                  f"{bool(b['converged'])}; wall {wa:.2f} s fixed, {wb:.2f} s steady{pump}")
    print("largest |difference| steady vs fixed 110 s, %: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))
    if args.long > 0:
        print(f"largest |difference| vs the {args.long:g} s run (steady, fixed 110 s), %: "
              + ", ".join(f"{k} {v[0]:.2f} / {v[1]:.2f}" for k, v in worst_long.items()))
    print("simulated seconds per point (mean), fixed -> steady; wall s per point (mean):")
    for pose, rows in sim.items():
        print(f"  {pose:<11} {statistics.mean(r[0] for r in rows):6.1f} -> {statistics.mean(r[1] for r in rows):6.1f} s"
              f"   wall {statistics.mean(r[2] for r in rows):5.2f} -> {statistics.mean(r[3] for r in rows):5.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
