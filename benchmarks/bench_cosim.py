"""Speed of the boom/pump co-simulation against bare mj_step on the same model, measured in the same run.

    taskset -c 0 python benchmarks/bench_cosim.py [--duration 30] [--repeats 5] [--coupling-step 0.01]
                                                  [--controller lqg|imsc|decentralized [--reject-harmonics]]
                                                  [--baseline-python PY] [--pump FILE|NAME] [--boom FILE] [--ceiling]

Prints bare mj_step steps/s of the co-simulation's own MjModel, the co-simulation's boom steps/s over the
default pumping scenario (long-span, 0.40 Hz), their ratio and the real-time factor. The two are measured in
turns, ``--repeats`` times (on a shared machine the load changes from second to second): each turn's ratio is
printed, then the median. With ``--controller`` the co-simulation runs that controller in the loop (designed
once, before the turns), so its cost shows in the same ratio.

``--ceiling``: also measure, in every turn, bare mj_step from the run's end state with its last pipe forces held in
``xfrc_applied`` (and the alpha M q' term in ``qfrc_applied``) and one ``mj_forwardSkip`` per coupling step, as the
co-simulation's sampling does: MuJoCo's own cost of a loaded, sampled step, and its ratio to the bare step the
highest any coupling code could reach (MuJoCo applies each loaded body's force through its Jacobian every step).

``--baseline-python PY``: also measure, in every turn, the same ratio with another boompump (an interpreter that
has an earlier revision installed, e.g. ``git worktree add /tmp/base REV && python -m venv --system-site-packages
/tmp/oldenv && /tmp/oldenv/bin/pip install --no-deps /tmp/base``), in a subprocess right after this one's turn, and
print both medians and their relative difference: a refactor's cost on the loop, measured in the same run. The
ratio of the fastest turns (fastest co-simulation over fastest bare mj_step, each side) is printed beside it: on a
shared machine noise only slows a turn down, so it is the steadier figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import time

import mujoco

try:
    from boompump.cosim.scenario import load_scenario
    from boompump.cosim.simulation import CoSimulation
except ImportError:  # a boompump from before the package layout (the --baseline-python side)
    from boompump.cosim import CoSimulation
    from boompump.scenario import load_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--coupling-step", type=float, default=None)
    ap.add_argument("--controller", default=None)
    ap.add_argument("--reject-harmonics", action="store_true")
    ap.add_argument("--pump", metavar="FILE|NAME", default=None,
                    help="pump file (e.g. one with [line] model = \"rigid\" or \"compressible\")")
    ap.add_argument("--boom", metavar="FILE", default=None, help="boom file (e.g. with a [hose] table)")
    ap.add_argument("--baseline-python", metavar="PY", help="interpreter with an earlier boompump, measured in turns")
    ap.add_argument("--ceiling", action="store_true",
                    help="also measure, in every turn, bare mj_step with the run's last pipe forces held in xfrc_applied "
                         "(and its alpha M q' term in qfrc_applied), one mj_forwardSkip per coupling step as the "
                         "sampling does: MuJoCo's own share of a coupled step, the ratio no coupling code can beat")
    ap.add_argument("--one-turn", action="store_true", help=argparse.SUPPRESS)  # the baseline side of a turn
    args = ap.parse_args()
    controller = None
    if args.controller:
        from boompump.boom.boomfile import load_boom
        from boompump.controllers import make_controller

        controller = make_controller(args.controller, load_boom(), "long-span",
                                     **({"reject_harmonics": True} if args.reject_harmonics else {}))
    print(f"# {' '.join(sys.argv)}   (mujoco {mujoco.__version__})")
    sc = dataclasses.replace(load_scenario("pumping"), duration_s=args.duration)
    if args.pump:
        from boompump.cosim.scenario import resolve_pump_file

        sc = dataclasses.replace(sc, pump_file=resolve_pump_file(args.pump, "--pump"))
    if args.boom:
        sc = dataclasses.replace(sc, boom=args.boom)
    if args.coupling_step:
        sc = dataclasses.replace(sc, coupling_step_s=args.coupling_step, sample_rate_hz=min(sc.sample_rate_hz, 1 / args.coupling_step))
    if args.one_turn:
        bare, cosim, _, _ = _turn(sc, controller, args.duration)
        print(f"{bare} {cosim}")
        return 0
    ratios, rates, base_ratios = [], [], []
    speeds, base_speeds = [], []  # (bare, co-simulation) steps/s per turn
    ceilings = []
    for rep in range(args.repeats):
        bare, cosim, res, ceiling = _turn(sc, controller, args.duration, args.ceiling)
        ratios.append(cosim / bare)
        speeds.append((bare, cosim))
        rates.append(res.real_time_factor)
        print(f"turn {rep + 1}: bare mj_step {bare:8.0f} steps/s ({1e6 / bare:5.1f} us), co-simulation {cosim:8.0f} "
              f"steps/s ({1e6 / cosim:5.1f} us, {res.real_time_factor:5.1f}x real time): ratio {cosim / bare:.3f}")
        if ceiling is not None:
            ceilings.append(ceiling / bare)
            print(f"        loaded mj_step {ceiling:8.0f} steps/s ({1e6 / ceiling:5.1f} us): ceiling {ceiling / bare:.3f}")
        if args.baseline_python:
            cmd = [args.baseline_python, __file__, "--one-turn", "--duration", str(args.duration)]
            if args.coupling_step:
                cmd += ["--coupling-step", str(args.coupling_step)]
            cmd += (["--pump", args.pump] if args.pump else []) + (["--boom", args.boom] if args.boom else [])
            if args.controller:
                cmd += ["--controller", args.controller] + (["--reject-harmonics"] if args.reject_harmonics else [])
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
            b_bare, b_cosim = float(out[-2]), float(out[-1])
            base_ratios.append(b_cosim / b_bare)
            base_speeds.append((b_bare, b_cosim))
            print(f"        baseline: bare mj_step {b_bare:8.0f} steps/s, co-simulation {b_cosim:8.0f} steps/s: "
                  f"ratio {b_cosim / b_bare:.3f}")
    m = CoSimulation(sc, controller=controller).physics.model
    print(f"model: nv = {m.nv}, timestep {m.opt.timestep * 1e3:.2f} ms; coupling step {sc.coupling_step_s * 1e3:.1f} ms, "
          f"sampling {sc.sample_rate_hz:g} Hz, {args.duration:g} s of pumping at 0.40 Hz")
    from boompump.pump._jit import JIT_ACTIVE

    print(f"numba kernels: {'active' if JIT_ACTIVE else 'off (pure Python)'}; controller: "
          f"{controller.name if controller is not None else 'none'}; pump file {sc.pump_file or 'defaults'} "
          f"(line: {CoSimulation(sc).coupling.pump_params.line_model}); boom {sc.boom or 'boom40'}")
    print(f"ratio co-simulation / bare mj_step: median {statistics.median(ratios):.2f} "
          f"(turns {', '.join(f'{r:.2f}' for r in ratios)})")
    print(f"real-time factor: median {statistics.median(rates):.1f}x on one core")
    if ceilings:
        print(f"ceiling (loaded mj_step / bare mj_step): median {statistics.median(ceilings):.2f} "
              f"(turns {', '.join(f'{r:.2f}' for r in ceilings)})")
    if base_ratios:
        new, old = statistics.median(ratios), statistics.median(base_ratios)
        print(f"baseline ({args.baseline_python}) ratio: median {old:.3f} (turns {', '.join(f'{r:.3f}' for r in base_ratios)}); "
              f"this revision {new:.3f}: {100 * (new / old - 1):+.1f} %")
        # noise on a shared machine only slows a turn down: the fastest turns of each side are the least disturbed
        best = max(c for _, c in speeds) / max(b for b, _ in speeds)
        best_old = max(c for _, c in base_speeds) / max(b for b, _ in base_speeds)
        print(f"fastest turns: this revision {best:.3f}, baseline {best_old:.3f}: {100 * (best / best_old - 1):+.1f} %")
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


def _turn(sc, controller, duration_s: float, ceiling: bool = False):
    """Bare mj_step steps/s of the co-simulation's own model from its start state, then the co-simulation's; with
    ``ceiling``, then mj_step from the run's end state with its applied forces held (`--ceiling`), else None."""
    sim = CoSimulation(sc, controller=controller)
    m = sim.physics.model
    d = mujoco.MjData(m)
    d.qpos[:], d.act[:], d.ctrl[:] = sim.physics.data.qpos, sim.physics.data.act, sim.physics.data.ctrl
    n = int(round(duration_s / m.opt.timestep))
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, n)
    bare = n / (time.perf_counter() - t0)
    res = sim.run(progress=False)
    loaded = None
    if ceiling:
        e, k = sim.physics.data, sim.steps_per_coupling
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = e.qpos, e.qvel, e.act, e.ctrl
        d.xfrc_applied[:], d.qfrc_applied[:] = e.xfrc_applied, e.qfrc_applied
        chunks = max(n // k, 1)
        vel = mujoco.mjtStage.mjSTAGE_VEL
        t0 = time.perf_counter()
        for _ in range(chunks):
            mujoco.mj_step1(m, d)
            mujoco.mj_forwardSkip(m, d, vel, 0)
            mujoco.mj_step2(m, d)
            mujoco.mj_step(m, d, k - 1)
        loaded = chunks * k / (time.perf_counter() - t0)
    return bare, res.n_steps / res.wall_time_s, res, loaded


if __name__ == "__main__":
    sys.exit(main())
