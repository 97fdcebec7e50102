"""Speed of the compressible concrete line alone (`boompump.pump.line`), and the figures docs/pump.md quotes.

Reproduce (pin to one idle core; another busy process on the same core halves the figures):
    taskset -c 1 python benchmarks/bench_line.py [simulated_seconds]
    BOOMPUMP_NO_JIT=1 taskset -c 1 python benchmarks/bench_line.py 2      # pure Python
Prints whether the numba kernels are active, the load average, then:
1. `CompressibleLine.advance(1 ms)` on the co-simulation's long-span path (22 points, 43.7 m), 2 % air, under a
   stroke-like inlet velocity (0.45 Hz: 3.13 m/s for 2.04 s, a 20 ms ramp down, 0.18 s at rest for the S-valve
   swing, a 20 ms ramp up: every restart compresses the relaxed line): steps/s, real-time factor, mean
   sub-steps; best of 3 over ``simulated_seconds`` (default 20) after one stroke of warm-up. Also 10 / 20 cells
   and no air.
2. Physics at the default pump's 3.13 m/s on that path (steady state): inlet pressure, outlet velocity, the
   compression the line stores (L of concrete at atmospheric pressure), the travel time of a wave along the
   flowing line (integral of ds / c(p(s))) and the quarter-wave estimate 1 / (4 x travel time), for 0-5 % air.
3. The delivery cylinder's charge compression (`charge_compression_volume_m3`) for the default pump (87.25 L)
   and the equivalent eta (`charge_fill_efficiency`), at typical line pressures.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from boompump.pump import _jit, load_pump
from boompump.pump.line import CompressibleLine, LineProperties, charge_compression_volume_m3, charge_fill_efficiency

LONG_SPAN = np.array([  # PipeCoupling.update_path in long-span (as tests/test_line.py)
    [-2.5, 1.6], [0.0, 4.35], [1.6, 4.35], [4.803, 4.329], [8.005, 4.291], [9.607, 4.266], [11.007, 4.243],
    [13.808, 4.184], [16.609, 4.113], [18.01, 4.073], [19.343, 4.035], [22.01, 3.947], [24.676, 3.851],
    [26.01, 3.799], [27.276, 3.751], [29.808, 3.645], [32.34, 3.534], [33.606, 3.477], [34.671, 3.429],
    [36.803, 3.33], [38.934, 3.231], [40.0, 3.181]])
PATH = [LONG_SPAN[k:k + 1] for k in range(len(LONG_SPAN))]
V_PUMP = 3.13  # m/s: the default 0.45 Hz (docs/pump.md)
DELIVERY, RAMP, SWING = 2.04, 0.02, 0.18
PERIOD = DELIVERY + SWING


def stroke_velocity(t: float) -> float:
    """Inlet velocity of a stroke-like cycle (docstring), m/s."""
    x = t % PERIOD
    if x < RAMP:
        return V_PUMP * 0.5 * (1.0 - math.cos(math.pi * x / RAMP))
    if x < DELIVERY - RAMP:
        return V_PUMP
    if x < DELIVERY:
        return V_PUMP * 0.5 * (1.0 + math.cos(math.pi * (x - DELIVERY + RAMP) / RAMP))
    return 0.0


def bench(props: LineProperties, simulated_s: float, repeats: int = 3) -> tuple[float, float]:
    """Best steps/s of advance(1 ms) and the mean sub-steps per step."""
    dt = 1e-3
    n = int(simulated_s / dt)
    v = [stroke_velocity((k + 0.5) * dt) for k in range(n + int(PERIOD / dt))]
    best, subs = 0.0, 0.0
    for _ in range(repeats):
        line = CompressibleLine(PATH, load_pump(), props)
        warm = int(PERIOD / dt)
        for k in range(warm):
            line.advance(dt, v[k])
        total = 0
        t0 = time.perf_counter()
        for k in range(warm, warm + n):
            line.advance(dt, v[k])
            total += line.substeps
        rate = n / (time.perf_counter() - t0)
        best, subs = max(best, rate), total / n
    return best, subs


def steady_figures(air: float) -> dict:
    params = load_pump()
    props = LineProperties(air_fraction=air)
    line = CompressibleLine(PATH, params, props)
    rest = line.stored_mass_kg
    line.reset(V_PUMP)
    for _ in range(500):
        line.advance(1e-3, V_PUMP)
    travel = sum(line.cell_length_m / line.wave_speed_m_s(p) for p in line.cell_pressures_pa)
    return {"p_in_bar": line.inlet_pressure_pa / 1e5, "v_out": line.outlet_velocity_m_s,
            "stored_l": (line.stored_mass_kg - rest) / params.concrete_density_kg_m3 * 1e3,
            "travel_ms": travel * 1e3, "quarter_wave_hz": 1.0 / (4.0 * travel)}


def main() -> None:
    simulated = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    print(f"numba kernels: {'active' if _jit.JIT_ACTIVE else 'off (pure Python)'}; "
          f"load average {' / '.join(f'{x:.2f}' for x in os.getloadavg())} (1/5/15 min), {os.cpu_count()} cores")
    CompressibleLine(PATH, load_pump()).advance(1e-3, 1.0)  # compile / load the kernels
    print(f"\n1. advance(1 ms), long-span path {len(LONG_SPAN)} points, stroke-like inlet at {V_PUMP} m/s, "
          f"{simulated:g} s simulated, best of 3")
    for label, props in (("40 cells, 2 % air", LineProperties()), ("20 cells, 2 % air", LineProperties(cells=20)),
                         ("10 cells, 2 % air", LineProperties(cells=10)),
                         ("40 cells, no air", LineProperties(air_fraction=0.0))):
        rate, subs = bench(props, simulated)
        print(f"   {label:18s}: {rate:9.0f} steps/s = {rate * 1e-3:7.1f}x real time, {1e6 / rate:6.2f} us/step, "
              f"{subs:.2f} sub-steps/step")
    print(f"   load average after: {' / '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"\n2. steady flow at {V_PUMP} m/s on the long-span path (40 cells)")
    print("   air   p_in bar   v_out m/s   stored L   travel ms   1/(4 travel) Hz")
    for air in (0.0, 0.01, 0.02, 0.05):
        f = steady_figures(air)
        print(f"   {air * 100:3.0f} % {f['p_in_bar']:9.2f} {f['v_out']:10.3f} {f['stored_l']:10.2f} "
              f"{f['travel_ms']:10.1f} {f['quarter_wave_hz']:12.2f}")
    params = load_pump()
    volume = params.delivery_area_m2 * params.stroke_m
    print(f"\n3. charge compression of the default cylinder ({volume * 1e3:.2f} L), isothermal gas; "
          f"piston travel at A = {params.delivery_area_m2 * 1e4:.1f} cm2")
    print("   gas    p bar   V_c L   travel mm   eta")
    for air in (0.02, 0.05, 0.10):
        for p_bar in (20.0, 40.0, 56.0, 85.0):
            vc = charge_compression_volume_m3(p_bar * 1e5, volume, air)
            print(f"   {air * 100:3.0f} % {p_bar:7.0f} {vc * 1e3:7.2f} {vc / params.delivery_area_m2 * 1e3:10.1f} "
                  f"{charge_fill_efficiency(p_bar * 1e5, air):8.4f}")


if __name__ == "__main__":
    main()
