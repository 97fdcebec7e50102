"""Speed of the boom/pump co-simulation against bare mj_step on the same model, measured in the same run.

    taskset -c 0 python benchmarks/bench_cosim.py [--duration 60] [--coupling-step 0.01]

Prints bare mj_step steps/s of the co-simulation's own MjModel, the co-simulation's boom steps/s over the
default pumping scenario (long-span, 0.40 Hz), their ratio, the real-time factor, and where the time goes.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import mujoco

from boompump.cosim import CoSimulation
from boompump.scenario import load_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--coupling-step", type=float, default=None)
    args = ap.parse_args()
    print(f"# {' '.join(sys.argv)}   (mujoco {mujoco.__version__})")
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=args.duration)
    if args.coupling_step:
        sc = dataclasses.replace(sc, coupling_step_s=args.coupling_step, sample_rate_hz=min(sc.sample_rate_hz, 1 / args.coupling_step))
    sim = CoSimulation(sc)
    m = sim.physics.model
    d = mujoco.MjData(m)
    d.qpos[:], d.act[:], d.ctrl[:] = sim.physics.data.qpos, sim.physics.data.act, sim.physics.data.ctrl
    n = int(round(args.duration / m.opt.timestep))
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, n)
    bare = n / (time.perf_counter() - t0)
    res = sim.run(progress=False)
    cosim = res.n_steps / res.wall_time_s
    print(f"model: nv = {m.nv}, timestep {m.opt.timestep * 1e3:.2f} ms; coupling step {sc.coupling_step_s * 1e3:.1f} ms, "
          f"sampling {sc.sample_rate_hz:g} Hz, {args.duration:g} s of pumping at 0.40 Hz")
    print(f"bare mj_step      : {bare:9.0f} steps/s  ({bare * m.opt.timestep:6.1f}x real time)")
    print(f"co-simulation     : {cosim:9.0f} steps/s  ({res.real_time_factor:6.1f}x real time)")
    print(f"ratio co-simulation / bare mj_step: {cosim / bare:.2f}")
    print(f"per simulated ms: bare {1e6 / bare / (m.opt.timestep * 1e3):.1f} us, co-simulation "
          f"{1e6 / cosim / (m.opt.timestep * 1e3):.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
