"""Real-time factor of the pump alone at the 1 ms co-simulation step, one core.

Reproduce: python benchmarks/bench_pump.py [seconds]
"""

from __future__ import annotations

import sys
import time

from boompump.pump import Pump, load_pump


def main(simulated_s: float = 60.0) -> None:
    params = load_pump()
    pump = Pump(params)
    dt = 1e-3
    n = int(simulated_s / dt)
    for _ in range(2000):  # warm-up
        pump.advance(dt, 20.0)
    t0 = time.perf_counter()
    for _ in range(n):
        pump.advance(dt, 20.0)
    wall = time.perf_counter() - t0
    print(f"pump alone, default parameters, head 20 m, co-simulation step {dt * 1e3:g} ms, "
          f"internal step {params.internal_step_s * 1e3:g} ms")
    print(f"simulated {simulated_s:g} s in {wall:.2f} s wall: {wall / n * 1e6:.1f} us per advance(1 ms), "
          f"real-time factor {simulated_s / wall:.1f}x (goal >= 100x)")
    print(f"reproduce: python benchmarks/bench_pump.py {simulated_s:g}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
