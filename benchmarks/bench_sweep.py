"""Throughput of the sweep's engines, measured in one run.

    python benchmarks/bench_sweep.py [--time-points 8] [--duration 110]

linear engine (one core, in-process, no file I/O):
  * set-up per frequency: the pump's spectrum at one head (`sweep.pump_spectrum`), s;
  * set-up per configuration: equilibrium, linearisation, modal projection (`sweep.configuration_model`), s;
  * per point after the set-up: `sweep.linear_point` over a 21-configuration x 61-frequency grid, points/s;
  * the whole `run_sweep` of that grid with 1 worker (set-up, pool-free, point files included), points/s.
time engine: `run_sweep` of --time-points points (long-span, from 0.40 Hz) with 1 and with 2 worker processes,
points/s each and the ratio (the worker scaling); and the machine's ceiling for that ratio: one point alone
against two identical points in two processes at once. The load average (1 min) is printed before and after the
time-engine part: the 2-core VM is shared, and with other work running both the ratio and the ceiling drop (e.g.
0.98x and 1.11x at a load of 2.2-3.8, against 1.40x and 1.46x on a quiet machine).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from boompump.studies import sweep
from boompump.boom.boomfile import load_boom


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--time-points", type=int, default=8)
    ap.add_argument("--duration", type=float, default=110.0)
    args = ap.parse_args()
    print(f"# {' '.join(sys.argv)}   ({os.cpu_count()} cores)")
    boom = load_boom()
    params = sweep.pump_parameters()
    spec = sweep.make_spec(family="reach:0:1:21", frequencies="0.20:0.50:0.005")
    freqs = spec.frequencies_hz
    t0 = time.perf_counter()
    spectra = [sweep.pump_spectrum(f, 20.0, pump_params=params) for f in freqs[:10]]
    t_spec = (time.perf_counter() - t0) / 10
    t0 = time.perf_counter()
    models = [sweep.configuration_model(boom, c.angles_deg) for c in spec.configurations]
    t_conf = (time.perf_counter() - t0) / len(models)
    spectra = [spectra[i % 10] for i in range(len(freqs))]
    grids = [sweep.time_grid(s) for s in spectra]
    t0 = time.perf_counter()
    for m in models:
        for s, E in zip(spectra, grids):
            sweep.linear_point(m, s, E)
    n = len(models) * len(spectra)
    rate = n / (time.perf_counter() - t0)
    print(f"linear: set-up {t_spec:.3f} s per pump spectrum (frequency x head node), {t_conf * 1e3:.1f} ms per "
          f"configuration; {rate:,.0f} points/s per point after the set-up ({n} points, one core)")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        sweep.run_sweep(spec, d, workers=1)
        wall = time.perf_counter() - t0
    print(f"linear: whole run_sweep of {spec.n_points} points, 1 worker: {wall:.1f} s = {spec.n_points / wall:,.0f} "
          f"points/s (set-up and point files included)")
    step = 0.005  # up to 0.40 + 0.005 (N - 1): 21 points stay within the default pump's 0.509 Hz
    hi = 0.40 + step * (args.time_points - 1)
    tspec = sweep.make_spec(configs="long-span", frequencies=f"0.40:{hi:.2f}:{step}", engine="time",
                            duration_s=args.duration)
    print(f"time:   load average before: {os.getloadavg()[0]:.2f} (other processes on the {os.cpu_count()} cores)")
    rates = {}
    for w in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            sweep.run_sweep(tspec, d, workers=w)
            rates[w] = tspec.n_points / (time.perf_counter() - t0)
        print(f"time:   {tspec.n_points} points of {args.duration:g} s, {w} worker(s): {rates[w]:.3f} points/s")
    print(f"time:   scaling 1 -> 2 workers: {rates[2] / rates[1]:.2f}x")
    # The machine's own ceiling: one time point alone, then two identical ones in two processes at once.
    code = ("import time; from boompump.studies import sweep; s = sweep.make_spec(configs='long-span', frequencies='0.4:0.4:0.1',"
            f" engine='time'); t = time.perf_counter(); sweep.time_point(s.boom_path, s.configurations[0], 0.4, "
            f"{args.duration!r}); print(time.perf_counter() - t)")
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    alone = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True).stdout)
    pair = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True) for _ in (0, 1)]
    both = max(float(p.communicate()[0]) for p in pair)
    print(f"time:   ceiling of this machine: one point alone {alone:.2f} s, two at once {both:.2f} s each -> "
          f"{2 * alone / both:.2f}x at most from 2 processes")
    print(f"time:   load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
