"""Speed and accuracy of the boom model together (issue 2, item 5).

Prints, for the default boom (models/boom40.toml):
  * bare mj_step: steps per second and real-time factor on one core;
  * BoomPhysics.step (adds the Rayleigh alpha*M term and the oil-stiffness refresh): the same;
  * for candidate (integrator, time step, elements): the tip displacement error over 60 s of free
    vibration against a run of the same integrator at a 10x smaller step, beside its speed.

Run on one core:  taskset -c 0 python benchmarks/bench_boom.py [--duration 60] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib

import mujoco
import numpy as np

from boompump import models
from boompump.boom import modal
from boompump.boom.boomfile import parse_boom
from boompump.errors import SimulationDiverged
from boompump.boom.physics import BoomPhysics


def boom_with(integrator: str, dt: float, elements: int | None = None):
    data = tomllib.loads(models.path("boom40.toml").read_text())
    data["simulation"] = {"integrator": integrator, "timestep_s": dt}
    if elements:
        for link in data["links"]:
            link["elements"] = elements
    return parse_boom(data)


def free_vibration(boom, duration: float, sample_dt: float = 0.01) -> tuple[np.ndarray, float]:
    """Tip-5 vertical displacement from equilibrium, sampled every sample_dt, released along the first 4 modes."""
    physics = BoomPhysics(boom, "long-span")
    z_eq = physics.tip_position_m(5)[1]
    physics.data.qpos[:] += 2e-3 * modal.modes(physics, 4).shapes.sum(axis=1)
    dt = physics.model.opt.timestep
    per = int(round(sample_dt / dt))
    out = np.empty(int(round(duration / sample_dt)))
    t0 = time.perf_counter()
    for k in range(out.size):
        physics.step(per)
        mujoco.mj_kinematics(physics.model, physics.data)
        out[k] = physics.tip_position_m(5)[1] - z_eq
    return out, time.perf_counter() - t0


def steps_per_second(boom, seconds: float = 3.0, bare: bool = True) -> float:
    physics = BoomPhysics(boom, "long-span")
    m, d = physics.model, physics.data
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if bare:
            for _ in range(1000):
                mujoco.mj_step(m, d)
        else:
            physics.step(1000)
        n += 1000
    return n / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="free-vibration length, s (default 60)")
    ap.add_argument("--quick", action="store_true", help="only the default setting")
    args = ap.parse_args()
    print(f"# {' '.join(sys.argv)}   (mujoco {mujoco.__version__}; pin to one core with taskset -c 0)")
    default = boom_with("implicitfast", 1e-3)
    m = BoomPhysics(default).model
    print(f"default model: nv = {m.nv}, nu = {m.nu}, timestep = {m.opt.timestep * 1e3:.2f} ms, integrator implicitfast")
    for bare in (True, False):
        sps = steps_per_second(default, bare=bare)
        what = "bare mj_step       " if bare else "BoomPhysics.step   "
        print(f"{what}: {sps:10.0f} steps/s, real-time factor {sps * m.opt.timestep:7.1f}x")

    candidates = [("implicitfast", 1e-3, None)]
    if not args.quick:
        candidates += [
            ("implicitfast", 2e-3, None),
            ("implicitfast", 5e-4, None),
            ("euler", 1e-3, None),
            ("rk4", 2.5e-4, None),
            ("rk4", 5e-4, None),
            ("implicitfast", 1e-3, 4),
            ("implicitfast", 5e-4, 4),
        ]
    print(f"\nfree vibration, long-span, {args.duration:g} s, tip 5 displacement vs the same integrator at dt/10")
    print(f"{'integrator':13} {'dt_ms':>6} {'elem':>4} {'RTF':>7} {'max_err_mm':>10} {'rel_err_%':>9}  stable undamped?")
    for integrator, dt, elements in candidates:
        boom = boom_with(integrator, dt, elements)
        try:
            z, wall = free_vibration(boom, args.duration)
        except SimulationDiverged as exc:
            print(f"{integrator:13} {dt * 1e3:6.2f} {elements or boom.links[0].elements:4d}   diverged at t = {exc.time_s:.4f} s "
                  "(explicit RK4 cannot take the stiff beta-damped hinge modes)")
            continue
        z_ref, _ = free_vibration(boom_with(integrator, dt / 10, elements), args.duration)
        err = np.max(np.abs(z - z_ref))
        undamped = boom.with_damping(alpha_per_s=0.0, beta_s=0.0)
        from dataclasses import replace

        undamped = replace(undamped, joints=tuple(replace(j, damper_Nms_per_rad=0.0) for j in undamped.joints))
        rho = modal.spectral_radius(BoomPhysics(undamped, "long-span"))
        print(f"{integrator:13} {dt * 1e3:6.2f} {elements or boom.links[0].elements:4d} {args.duration / wall:7.1f} "
              f"{err * 1e3:10.3f} {100 * err / np.max(np.abs(z_ref)):9.3f}  {'yes' if rho <= 1 + 1e-7 else 'no'} (rho {rho:.6f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
