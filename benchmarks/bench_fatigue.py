"""Cost of the fatigue arithmetic on the sweep's signals: one stroke period of a section's steady stress.

Reproduce (one idle core; another busy process on the same core halves the figures):
    taskset -c 1 python benchmarks/bench_fatigue.py [n_samples]

The signal: one period of n_samples (default 96; the sweep's are 64-128) of a two-harmonic stress (fundamental
and a third harmonic, a sub-cycle in each period), scaled per row so that the ranges straddle the curve's slopes.
Prints, best of 5, with the 1-minute load average before and after:
1. `periodic_cycles` (one signal per call): calls/s;
2. `assess_periodic` (counting, Miner, Δσ_E,2e6 and the histogram, one signal per call): calls/s;
3. `assess_periodic_many` on 1281 x 20 rows at once (the sweep's reach grid times ~20 sections): rows/s;
against the need of the linear engine's floor: >= 1000 points/s with ~20 sections a point, i.e. >= 20,000
signals/s for fatigue alone, and more to leave time for the rest of the engine (1,730 points/s cold without fatigue).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from boompump import fatigue

REPEATS = 5


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def _rate(fn, calls: int) -> float:
    """Best of REPEATS of ``calls`` calls of ``fn``: calls per second."""
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, time.perf_counter() - t0)
    return calls / best


def main(n_samples: int = 96) -> None:
    t = np.arange(n_samples) / n_samples
    base = 40.0 * np.sin(2 * np.pi * t) + 12.0 * np.sin(6 * np.pi * t + 0.4)
    rows = 1281 * 20
    scale = np.random.default_rng(0).uniform(0.3, 3.0, (rows, 1))
    signals = base[None, :] * scale
    print(f"fatigue: one period of {n_samples} samples; load average before: {_load()}")
    one = signals[7]
    r1 = _rate(lambda: fatigue.periodic_cycles(one), 20000)
    print(f"  periodic_cycles:      {r1:,.0f} calls/s ({1e6 / r1:.1f} us a call)")
    r2 = _rate(lambda: fatigue.assess_periodic(one, 2.5, 71, 1.15), 5000)
    print(f"  assess_periodic:      {r2:,.0f} calls/s ({1e6 / r2:.1f} us a call)")
    best = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fatigue.assess_periodic_many(signals, 2.5, 71, 1.15)
        best = min(best, time.perf_counter() - t0)
    print(f"  assess_periodic_many: {rows / best:,.0f} rows/s ({rows} rows in {best:.3f} s, "
          f"{1e6 * best / rows:.1f} us a row)")
    print(f"fatigue: load average after: {_load()}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 96)
