"""Cost of the pump and of the pipe forces at the co-simulation's coupling step, one core, in one run.

Reproduce (pin to one idle core; another busy process on the same core halves the figures):
    taskset -c 1 python benchmarks/bench_pump.py [seconds]
1. `Pump.advance(0.01)` at the default flow against 20 m of head (adaptive internal steps, event refinement
   included), average wall time per call over `seconds` of simulated steady pumping, best of 3.
   Goal: <= 20 us (2 us per simulated ms).
2. `PipelineForces.update` for 22 points given as (1, 2) views of one buffer (as boompump/coupling.py does),
   hydrostatic=False, best of 3. Goal: <= 20 us per call.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from boompump.pump import PipelineForces, Pump, load_pump


def bench_advance(params, simulated_s: float, repeats: int = 3) -> list[float]:
    dt = 0.01
    n = int(simulated_s / dt)
    out = []
    for _ in range(repeats):
        pump = Pump(params)
        for _ in range(300):  # warm-up: 3 s, past the start from rest
            pump.advance(dt, 20.0)
        t0 = time.perf_counter()
        for _ in range(n):
            pump.advance(dt, 20.0)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return out


def bench_pipeline(params, n_points: int = 22, calls: int = 20000, repeats: int = 3) -> list[float]:
    pts = np.zeros((n_points, 2))
    pts[:, 0] = np.linspace(0.0, 40.0, n_points)
    pts[:, 1] = 5.0 * np.sin(pts[:, 0] / 7.0)
    groups = [pts[k:k + 1] for k in range(n_points)]
    forces = PipelineForces([1] * n_points, params, hydrostatic=False)
    out = []
    for _ in range(repeats):
        for _ in range(100):
            forces.update(groups, 60e5, 3.0, 2.0)
        t0 = time.perf_counter()
        for _ in range(calls):
            forces.update(groups, 60e5, 3.0, 2.0)
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return out


def main(simulated_s: float = 60.0) -> None:
    params = load_pump()
    adv = bench_advance(params, simulated_s)
    pipe = bench_pipeline(params)
    print(f"Pump.advance(0.01), default flow, head 20 m, internal step {params.internal_step_s * 1e3:g} ms "
          f"adaptive up to {params.max_internal_step_s * 1e3:g} ms (1/{params.event_refinement_factor:g} for "
          f"{params.event_refinement_s * 1e3:g} ms after each changeover event), {simulated_s:g} s simulated: "
          f"best {min(adv):.2f} us per call ({min(adv) / 10:.2f} us per simulated ms; goal <= 20 us); all runs: "
          + ", ".join(f"{x:.1f}" for x in adv))
    print(f"PipelineForces.update, 22 points, hydrostatic=False: best {min(pipe):.2f} us per call (goal <= 20 us); "
          "all runs: " + ", ".join(f"{x:.1f}" for x in pipe))
    print(f"reproduce: taskset -c 1 python benchmarks/bench_pump.py {simulated_s:g}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
