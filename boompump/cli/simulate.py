"""The `boompump simulate` command: run a co-simulation scenario and write its results."""

from __future__ import annotations

import sys

from boompump.cli.options import add_clip_arguments, add_scenario_arguments, clip_options, json_text, scenario_of


def _run(args) -> int:
    from boompump.cosim.results import write_results
    from boompump.cosim.simulation import CoSimulation
    from boompump.io import check_output

    scenario = scenario_of(args, 60.0)
    check_output(args.out, "--out", "dir")  # before the run: nothing computed is lost to a bad location
    sim = CoSimulation(scenario)
    clip = clip_options(args, args.clip) if args.clip else None
    if clip is not None:
        clip.check(sim.physics.model, "--clip")
    show = (not args.json) and sys.stderr.isatty()
    clip_info = None
    if clip is not None:
        from boompump.render.clips import run_with_clip

        results, clip_info = run_with_clip(sim, clip, progress=show)
    else:
        results = sim.run(progress=show)
    summary = write_results(results, args.out)
    if clip_info is not None:
        summary = {**summary, "clip": clip_info}
    if args.json:
        print(json_text(summary, "simulate"))
    else:
        print(f"{scenario.name}: {results.status}; {summary['simulated_time_s']:.1f} s simulated at "
              f"{summary['real_time_factor']:.1f}x real time")
        print(f"  tip acceleration RMS {summary['tip_acceleration_rms_m_s2']:.3f} m/s², peak "
              f"{summary['tip_acceleration_peak_m_s2']:.3f} m/s², dominant {summary['dominant_frequency_hz']:.3f} Hz")
        print(f"  max cylinder force {summary['max_cylinder_force_n'] / 1e3:.0f} kN; results in {args.out}/")
        if clip_info is not None:
            print(f"  clip {clip_info['clip']}: {clip_info['frames']} frames at {clip_info['fps']:g} fps")
    if results.status != "complete":
        print(f"boompump simulate: {results.status}; the results up to then are in {args.out}/", file=sys.stderr)
        return 1
    return 0


def register(sub) -> None:
    p = sub.add_parser("simulate", help="boom/pump co-simulation of a scenario",
                       description="Co-simulate the boom (MuJoCo) and the pump, writing results.nc, summary.json "
                                   "and plots into --out. Built-in scenarios: movement, pumping, moving-pumping.")
    add_scenario_arguments(p, default_duration_s=60.0)
    p.add_argument("--out", metavar="DIR", default="out", help="output folder (default ./out)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (no progress bar)")
    p.add_argument("--clip", metavar="FILE", help="also render a clip of the run (.mp4 or .gif; see `boompump render`)")
    add_clip_arguments(p)
    p.set_defaults(func=_run)
