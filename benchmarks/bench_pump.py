"""Cost of the pump and of the pipe coupling at the co-simulation's coupling step, one core, in one run.

Reproduce (pin to one idle core; another busy process on the same core halves the figures):
    taskset -c 1 python benchmarks/bench_pump.py [seconds]
    BOOMPUMP_NO_JIT=1 taskset -c 1 python benchmarks/bench_pump.py [seconds]   # pure Python / numpy
Prints whether the numba kernels are active (boompump/pump/_jit.py), then, best of 5 (mean per call in each):
1. `Pump.advance(dt)` at the default flow against 20 m of head (adaptive internal steps, event refinement
   included), dt = 0.01 s and the co-simulation's 0.02 s, over `seconds` of simulated steady pumping.
2. `PipelineForces.update` for 22 points given as (1, 2) views of one buffer, hydrostatic=False (the numpy
   reference the coupling kernel reproduces).
3. `PipeCoupling` on the default boom (long-span equilibrium, pump state after 3 s): `update_path`, `head_m`,
   `compute`, `write_xfrc` (what the co-simulation loop calls), their sum, and the fused `exchange`.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from boompump.pump import PipelineForces, Pump, _jit, load_pump

REPEATS = 5


def _best(fn, calls: int, repeats: int = REPEATS) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return out


def bench_advance(params, simulated_s: float, dt: float, repeats: int = REPEATS) -> list[float]:
    n = int(simulated_s / dt)
    out = []
    for _ in range(repeats):
        pump = Pump(params)
        for _ in range(int(3.0 / dt)):  # warm-up: 3 s, past the start from rest
            pump.advance(dt, 20.0)
        t0 = time.perf_counter()
        for _ in range(n):
            pump.advance(dt, 20.0)
        out.append((time.perf_counter() - t0) / n * 1e6)
    return out


def bench_pipeline(params, n_points: int = 22, calls: int = 20000) -> list[float]:
    pts = np.zeros((n_points, 2))
    pts[:, 0] = np.linspace(0.0, 40.0, n_points)
    pts[:, 1] = 5.0 * np.sin(pts[:, 0] / 7.0)
    groups = [pts[k:k + 1] for k in range(n_points)]
    forces = PipelineForces([1] * n_points, params, hydrostatic=False)
    for _ in range(100):
        forces.update(groups, 60e5, 3.0, 2.0)
    return _best(lambda: forces.update(groups, 60e5, 3.0, 2.0), calls)


def bench_coupling(params, calls: int = 20000) -> dict[str, list[float]]:
    from boompump.boom.boomfile import load_boom
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics

    physics = BoomPhysics(load_boom(), "long-span")
    c = PipeCoupling(physics, params)
    pump = Pump(c.pump_params)
    c.update_path()
    for _ in range(150):
        pump.advance(0.02, c.head_m())
    c.exchange(pump)

    def loop_calls():  # as boompump/cosim.py's loop calls them once per coupling step
        c.update_path()
        c.head_m()
        c.compute(pump)
        c.write_xfrc()

    return {"update_path": _best(c.update_path, calls), "head_m": _best(c.head_m, calls),
            "compute": _best(lambda: c.compute(pump), calls), "write_xfrc": _best(c.write_xfrc, calls),
            "the four": _best(loop_calls, calls), "exchange": _best(lambda: c.exchange(pump), calls)}


def _fmt(xs: list[float]) -> str:
    return f"best {min(xs):6.2f} us per call (runs: " + ", ".join(f"{x:.1f}" for x in xs) + ")"


def main(simulated_s: float = 60.0) -> None:
    params = load_pump()
    t0 = time.perf_counter()
    Pump(params)  # the first Pump of a process compiles (or loads from numba's cache) the advance kernel
    first = time.perf_counter() - t0
    print(f"numba JIT active: {_jit.JIT_ACTIVE} (BOOMPUMP_NO_JIT=1 for pure Python); first Pump() {first:.2f} s "
          "(kernel compile, ~4-6 s on a cold cache, or numba's cache load)")
    for dt in (0.01, 0.02):
        adv = bench_advance(params, simulated_s, dt)
        print(f"Pump.advance({dt:g}), default flow, head 20 m, internal step {params.internal_step_s * 1e3:g} ms "
              f"adaptive up to {params.max_internal_step_s * 1e3:g} ms, {simulated_s:g} s simulated: {_fmt(adv)}; "
              f"{min(adv) / (dt * 1e3):.2f} us per simulated ms")
    print(f"PipelineForces.update, 22 points, hydrostatic=False (numpy): {_fmt(bench_pipeline(params))}")
    for name, xs in bench_coupling(params).items():
        print(f"PipeCoupling.{name:11s}: {_fmt(xs)}")
    print(f"reproduce: taskset -c 1 python benchmarks/bench_pump.py {simulated_s:g}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
