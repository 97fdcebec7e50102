"""What the monitored sections cost a co-simulation: stress recovery in the loop and the fatigue read-outs after it.

    taskset -c 0 python benchmarks/bench_sections.py [--duration 30] [--repeats 5]

Runs the default pumping scenario (long-span, 0.40 Hz, the compressible line) in turns on the default boom (its 15
hot spots: `boompump.boom.loads` sampled with the sensors, the section forces derived after the run) and on the
same boom with no hot spots, and times each run (`CoSimulation.run`, which derives the section forces of all samples at its end) plus, for the first, the
fatigue read-outs of the summary (`boompump.cosim.analysis.section_fatigue`: rainflow counting and Miner over the
analysis window of both fibres of every section). Prints each turn, the medians, their ratio (issue 15's floor: at
most +10 %) and the load average before and after; the same for the process's CPU time (`time.process_time`), which
another process sharing the core disturbs less than the wall clock; and the fastest turns' ratio and the median of
the turns' ratios (each turn runs both, so a slow spell of the machine cancels).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

from boompump.boom.boomfile import load_boom
from boompump.boom.sections import Sections
from boompump.cosim.analysis import analysis_window, section_fatigue
from boompump.cosim.scenario import load_scenario
from boompump.cosim.simulation import CoSimulation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    boom = load_boom()
    bare = dataclasses.replace(boom, sections=Sections(boom.sections.links))
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=args.duration)
    CoSimulation(sc, boom=boom).run(progress=False)  # warm: imports, numba caches
    with_s, without_s, with_cpu, without_cpu = [], [], [], []
    for turn in range(args.repeats):
        sim = CoSimulation(sc, boom=bare)
        t0, c0 = time.perf_counter(), time.process_time()
        sim.run(progress=False)
        without_s.append(time.perf_counter() - t0)
        without_cpu.append(time.process_time() - c0)
        sim = CoSimulation(sc, boom=boom)
        t0, c0 = time.perf_counter(), time.process_time()
        res = sim.run(progress=False)  # (the section forces of all samples are derived at its end)
        fat = section_fatigue(res, analysis_window(res))
        with_s.append(time.perf_counter() - t0)
        with_cpu.append(time.process_time() - c0)
        assert len(fat["fatigue"]) == len(boom.sections.hot_spots)
        print(f"turn {turn + 1}: without sections {without_s[-1]:.3f} s, with {len(boom.sections.hot_spots)} sections "
              f"and their fatigue {with_s[-1]:.3f} s: +{100 * (with_s[-1] / without_s[-1] - 1):.1f} %")
    a, b = statistics.median(without_s), statistics.median(with_s)
    print(f"{args.duration:g} s of pumping: median {a:.3f} s without, {b:.3f} s with ({args.duration / b:.1f}x real "
          f"time): +{100 * (b / a - 1):.1f} % (floor: +10 %)")
    a, b = statistics.median(without_cpu), statistics.median(with_cpu)
    print(f"CPU time: median {a:.3f} s without, {b:.3f} s with: +{100 * (b / a - 1):.1f} %")
    # noise on a shared machine only slows a turn down: the fastest turns of each side are the least disturbed
    a, b = min(without_s), min(with_s)
    print(f"fastest turns: {a:.3f} s without, {b:.3f} s with: +{100 * (b / a - 1):.1f} %; median of the turns' "
          f"ratios: +{100 * (statistics.median(w / o for w, o in zip(with_s, without_s)) - 1):.1f} %")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
