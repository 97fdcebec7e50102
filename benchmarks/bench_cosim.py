"""Speed of the boom/pump co-simulation against bare mj_step on the same model, measured in the same run.

    taskset -c 0 python benchmarks/bench_cosim.py [--duration 30] [--repeats 5] [--coupling-step 0.01]
                                                  [--controller lqg|imsc|decentralized [--reject-harmonics]]

Prints bare mj_step steps/s of the co-simulation's own MjModel, the co-simulation's boom steps/s over the
default pumping scenario (long-span, 0.40 Hz), their ratio and the real-time factor. The two are measured in
turns, ``--repeats`` times (on a shared machine the load changes from second to second): each turn's ratio is
printed, then the median. With ``--controller`` the co-simulation runs that controller in the loop (designed
once, before the turns), so its cost shows in the same ratio.
"""

from __future__ import annotations

import argparse
import statistics
import dataclasses
import sys
import time

import mujoco

from boompump.cosim.simulation import CoSimulation
from boompump.cosim.scenario import load_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--coupling-step", type=float, default=None)
    ap.add_argument("--controller", default=None)
    ap.add_argument("--reject-harmonics", action="store_true")
    args = ap.parse_args()
    controller = None
    if args.controller:
        from boompump.boom.boomfile import load_boom
        from boompump.controllers import make_controller

        controller = make_controller(args.controller, load_boom(), "long-span",
                                     **({"reject_harmonics": True} if args.reject_harmonics else {}))
    print(f"# {' '.join(sys.argv)}   (mujoco {mujoco.__version__})")
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=args.duration)
    if args.coupling_step:
        sc = dataclasses.replace(sc, coupling_step_s=args.coupling_step, sample_rate_hz=min(sc.sample_rate_hz, 1 / args.coupling_step))
    ratios, rates = [], []
    for rep in range(args.repeats):
        sim = CoSimulation(sc, controller=controller)
        m = sim.physics.model
        d = mujoco.MjData(m)
        d.qpos[:], d.act[:], d.ctrl[:] = sim.physics.data.qpos, sim.physics.data.act, sim.physics.data.ctrl
        n = int(round(args.duration / m.opt.timestep))
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, n)
        bare = n / (time.perf_counter() - t0)
        res = sim.run(progress=False)
        cosim = res.n_steps / res.wall_time_s
        ratios.append(cosim / bare)
        rates.append(res.real_time_factor)
        print(f"turn {rep + 1}: bare mj_step {bare:8.0f} steps/s ({1e6 / bare:5.1f} us), co-simulation {cosim:8.0f} "
              f"steps/s ({1e6 / cosim:5.1f} us, {res.real_time_factor:5.1f}x real time): ratio {cosim / bare:.2f}")
    print(f"model: nv = {m.nv}, timestep {m.opt.timestep * 1e3:.2f} ms; coupling step {sc.coupling_step_s * 1e3:.1f} ms, "
          f"sampling {sc.sample_rate_hz:g} Hz, {args.duration:g} s of pumping at 0.40 Hz")
    from boompump.pump._jit import JIT_ACTIVE

    print(f"numba kernels: {'active' if JIT_ACTIVE else 'off (pure Python)'}; controller: "
          f"{controller.name if controller is not None else 'none'}")
    print(f"ratio co-simulation / bare mj_step: median {statistics.median(ratios):.2f} "
          f"(turns {', '.join(f'{r:.2f}' for r in ratios)})")
    print(f"real-time factor: median {statistics.median(rates):.1f}x on one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
