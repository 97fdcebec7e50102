"""The `boompump render` command: co-simulate a scenario offscreen and write a clip (MP4 or GIF)."""

from __future__ import annotations

import sys
import time

from boompump.cli.options import add_clip_arguments, add_scenario_arguments, clip_options, json_text, scenario_of


def _run(args) -> int:
    from boompump.cosim.simulation import CoSimulation
    from boompump.render.clips import run_with_clip

    scenario = scenario_of(args, 10.0)
    options = clip_options(args, args.out)
    sim = CoSimulation(scenario)
    options.check(sim.physics.model)  # before the run: bad input fails fast
    show = (not args.json) and sys.stderr.isatty()
    t0 = time.perf_counter()
    results, info = run_with_clip(sim, options, progress=show)
    info.update(scenario=scenario.name, status=results.status, simulated_time_s=round(float(results.time_s[-1]), 3),
                wall_time_s=round(time.perf_counter() - t0, 3))
    if args.json:
        print(json_text(info, "render"))
    else:
        print(f"{info['clip']}: {info['frames']} frames {options.width}x{options.height} at {options.fps:g} fps "
              f"({info['camera']} camera{f', deflection x {options.magnify:g}' if options.magnify != 1 else ''}); "
              f"rendered at {info['render_frames_per_s']} frames/s of wall time")
    if results.status != "complete":
        print(f"boompump render: {results.status}; the clip up to then is in {info['clip']}", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("render", help="offscreen clip (MP4/GIF) of a co-simulation",
                       description="Co-simulate a scenario and render it offscreen (MUJOCO_GL=egl by default, osmesa "
                                   "as a fallback) into an H.264 MP4 or a GIF, with an overlay of time, pump stroke "
                                   "frequency, inlet pressure and tip acceleration.")
    add_scenario_arguments(p, default_duration_s=10.0)
    p.add_argument("--out", metavar="FILE", default="clip.mp4", help="clip.mp4 (H.264) or clip.gif (default clip.mp4)")
    add_clip_arguments(p)
    p.add_argument("--json", action="store_true", help="print what was written as JSON (no progress bar)")
    p.set_defaults(func=_run)
