"""`boompump pump`: run the pump alone against a straight pipe of the line's length; summary, plot, sensitivity."""

from __future__ import annotations

import argparse
import math

from boompump.cli.options import json_text
from boompump.errors import InputError
from boompump.pump import oil_side
from boompump.pump.config import load_pump
from boompump.pump.standalone import FRACTIONS, HEADS, sensitivity, simulate

def register(subparsers) -> None:
    parser = subparsers.add_parser("pump", help="run the concrete pump model alone (issue 3)",
                                   description=__doc__)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--pump-frequency", "--frequency", dest="frequency", type=float, metavar="HZ",
                       help="stroke frequency, strokes/s (one stroke = one delivery stroke of one piston)")
    group.add_argument("--oil-flow", type=float, metavar="M3S", help="main oil flow, m3/s")
    parser.add_argument("--head", type=float, default=0.0, metavar="M",
                        help="static head h: highest pipe point above the pump outlet, m (default 0)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="simulated time, s (default 20)")
    parser.add_argument("--replenishment", type=float, metavar="ETA", help="replenishment coefficient, (0, 1]")
    parser.add_argument("--pump", "--params", dest="params", metavar="FILE|NAME",
                        help="pump parameter file overriding the defaults, or a shipped name (high-output, "
                             "shaped-changeover)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="plot pressures, strokes, flow over a few cycles")
    parser.add_argument("--sensitivity", action="store_true",
                        help="sweep oil flow and head (the paper's globe-valve area) instead of one run")
    parser.add_argument("--fractions", metavar="F1,F2,...",
                        help="with --sensitivity: oil-flow fractions of the maximum (default 0.3,0.5,0.7,0.85,1)")
    parser.add_argument("--heads", metavar="H1,H2,...", help="with --sensitivity: heads in m (default 0,10,20,30,40)")
    parser.set_defaults(func=run)


def _finite(name: str, value: float, lo: float, lo_inclusive: bool = True) -> float:
    if not math.isfinite(value) or value < lo or (value == lo and not lo_inclusive):
        op = ">=" if lo_inclusive else ">"
        raise InputError(f"--{name} must be a finite number {op} {lo:g}, got {value}")
    return value


def _float_list(name: str, text: str, lo: float, hi: float) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--{name} must be a comma-separated list of numbers, got {text!r}") from None
    for v in values:
        if not math.isfinite(v) or not lo <= v <= hi:
            raise InputError(f"--{name} values must be in [{lo:g}, {hi:g}], got {v}")
    return values


def _fmt(value, spec: str) -> str:
    return "n/a (fewer than 3 strokes)" if value is None else format(value, spec)


def run(args: argparse.Namespace) -> int:
    from boompump.cosim.scenario import resolve_pump_file
    from boompump.io import check_output

    if args.plot:
        check_output(args.plot, "--plot", "file", (".png", ".pdf", ".svg"))
    params = load_pump(resolve_pump_file(args.params, "--pump") if args.params else None)
    if args.replenishment is not None:
        params = params.replace(replenishment=args.replenishment)
    head = _finite("head", args.head, 0.0)
    duration = _finite("duration", args.duration, 0.0, lo_inclusive=False)
    if duration > 3600.0:
        raise InputError(f"--duration must be at most 3600 s, got {duration:g}")
    if args.sensitivity:
        fractions = FRACTIONS if args.fractions is None else _float_list("fractions", args.fractions, 0.01, 1.0)
        heads = HEADS if args.heads is None else _float_list("heads", args.heads, 0.0, params.pipeline_length_m)
        result = sensitivity(params, fractions, heads)
        if args.plot:
            from boompump.render.plots import plot_pump_sensitivity, plt

            plt.close(plot_pump_sensitivity(result, args.plot))
        if args.json:
            print(json_text(result, "pump", allow_nan=False))
        else:
            print(f"{'oil L/min':>9} {'head m':>7} {'f Hz':>6} {'f kin':>6} {'out m3/h':>9} {'peak bar':>9} "
                  f"{'mean bar':>9} {'peak kN':>8} {'valve Cv m2':>11}")
            for r in result["rows"]:
                cv = "open" if r["globe_valve_cv_m2"] is None else f"{r['globe_valve_cv_m2']:.2e}"
                print(f"{r['oil_flow_m3_s'] * 60000:9.0f} {r['head_m']:7.0f} {r['stroke_frequency_hz']:6.3f} "
                      f"{r['kinematic_stroke_frequency_hz']:6.3f} {r['steady_mean_output_m3_per_h']:9.1f} "
                      f"{r['steady_peak_inlet_pressure_pa'] / 1e5:9.1f} {r['steady_mean_inlet_pressure_pa'] / 1e5:9.1f} "
                      f"{r['steady_peak_pipe_force_n'] / 1e3:8.1f} {cv:>11}")
            print("(steady strokes: from the 2nd sensor trip to the last; reproduce: boompump pump --sensitivity)")
        return 0
    if args.oil_flow is not None:
        q = oil_side.check_oil_flow(params, args.oil_flow)
    else:
        f = params.stroke_frequency_hz if args.frequency is None else args.frequency
        q = oil_side.oil_flow_for_stroke_frequency(params, f)
    s = simulate(params, q, head, duration, record=bool(args.plot))
    if args.plot:
        from boompump.render.plots import plot_pump_run, plt

        plt.close(plot_pump_run(s.pop("history"), args.plot, params,
                                f"pump alone: oil flow {q * 60000:.0f} L/min, head {head:g} m, f = {_fmt(s['stroke_frequency_hz'], '.3f')} Hz"))
    if args.json:
        print(json_text(s, "pump", allow_nan=False))
    else:
        print(f"stroke frequency     {_fmt(s['stroke_frequency_hz'], '.4f')} Hz "
              f"(kinematic {s['kinematic_stroke_frequency_hz']:.4f}; measured over whole strokes after the first)")
        print(f"oil flow             {q * 60000:.1f} L/min")
        print(f"mean concrete output {s['mean_output_m3_per_h']:.1f} m3/h ({s['strokes']} strokes, "
              f"{s['delivered_volume_m3']:.3f} m3 in {duration:g} s)")
        print(f"inlet pressure       peak {s['peak_inlet_pressure_pa'] / 1e5:.1f} bar, "
              f"mean {s['mean_inlet_pressure_pa'] / 1e5:.1f} bar")
        print(f"peak pipe force      {s['peak_pipe_force_n'] / 1e3:.1f} kN")
    return 0
