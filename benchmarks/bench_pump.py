"""Real-time factor of the pump alone at the 1 ms co-simulation step, one core.

Reproduce (pin to one idle core; another busy process on the same core halves the figure):
    taskset -c 0 python benchmarks/bench_pump.py [seconds]
The pump runs at the default flow against 20 m of head; the figure is wall time per advance(1 ms), internal
steps and event refinement included. Goal (issue 3): >= 100x real time, i.e. <= 10 us per advance(1 ms).
"""

from __future__ import annotations

import sys
import time

from boompump.pump import Pump, load_pump


def main(simulated_s: float = 60.0, repeats: int = 3) -> None:
    params = load_pump()
    dt = 1e-3
    n = int(simulated_s / dt)
    walls = []
    for _ in range(repeats):
        pump = Pump(params)
        for _ in range(2000):  # warm-up
            pump.advance(dt, 20.0)
        t0 = time.perf_counter()
        for _ in range(n):
            pump.advance(dt, 20.0)
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    print(f"pump alone, default parameters, head 20 m, co-simulation step {dt * 1e3:g} ms, "
          f"internal step {params.internal_step_s * 1e3:g} ms (1/{params.event_refinement_factor:g} of it for "
          f"{params.event_refinement_s * 1e3:g} ms after each changeover event)")
    print(f"simulated {simulated_s:g} s, best of {repeats}: {wall:.2f} s wall: {wall / n * 1e6:.2f} us per "
          f"advance(1 ms), real-time factor {simulated_s / wall:.1f}x (goal >= 100x); all runs: "
          + ", ".join(f"{simulated_s / w:.0f}x" for w in walls))
    print(f"reproduce: taskset -c 0 python benchmarks/bench_pump.py {simulated_s:g}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
