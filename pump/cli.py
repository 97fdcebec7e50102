"""`boompump pump`: run the pump alone against a straight pipe of the line's length; summary, plot, sensitivity."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from boompump.errors import InputError
from boompump.pump import oil_side
from boompump.pump.config import load_pump
from boompump.pump.model import Pump
from boompump.pump.pipeline import PipelineForces

STEP_S = 1e-3  # co-simulation step


def register(subparsers) -> None:
    parser = subparsers.add_parser("pump", help="run the concrete pump model alone (issue 3)",
                                   description=__doc__)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--frequency", type=float, metavar="HZ",
                       help="stroke frequency, strokes/s (one stroke = one delivery stroke of one piston)")
    group.add_argument("--oil-flow", type=float, metavar="M3S", help="main oil flow, m3/s")
    parser.add_argument("--head", type=float, default=0.0, metavar="M",
                        help="static head h: highest pipe point above the pump outlet, m (default 0)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="simulated time, s (default 20)")
    parser.add_argument("--replenishment", type=float, metavar="ETA", help="replenishment coefficient, (0, 1]")
    parser.add_argument("--params", metavar="FILE.toml", help="pump parameter file overriding the defaults")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--plot", metavar="FILE.png", help="plot pressures, strokes, flow over a few cycles")
    parser.add_argument("--sensitivity", action="store_true",
                        help="sweep oil flow and head (the paper's globe-valve area) instead of one run")
    parser.set_defaults(func=run)


def _finite(name: str, value: float, lo: float, lo_inclusive: bool = True) -> float:
    if not math.isfinite(value) or value < lo or (value == lo and not lo_inclusive):
        op = ">=" if lo_inclusive else ">"
        raise InputError(f"--{name} must be a finite number {op} {lo:g}, got {value}")
    return value


def straight_path(params, head_m: float) -> list[np.ndarray]:
    """A straight pipe of the line's length rising head_m, as one link (pump outlet at the origin)."""
    L = params.pipeline_length_m
    if head_m > L:
        raise InputError(f"--head must not exceed the pipeline length {L:g} m for a straight pipe, got {head_m:g}")
    return [np.array([[0.0, 0.0], [math.sqrt(L * L - head_m * head_m), head_m]])]


def simulate(params, oil_flow_m3_s: float, head_m: float, duration_s: float, record: bool = False) -> dict:
    """Run the pump for duration_s at the 1 ms step; summary (and time histories if record)."""
    pump = Pump(params, oil_flow_m3_s=oil_flow_m3_s)
    path = straight_path(params, head_m)
    forces = PipelineForces([len(p) for p in path], params)
    n = int(round(duration_s / STEP_S))
    hist = np.zeros((n, 9)) if record else None
    trips = []
    peak_p = -math.inf
    sum_p = 0.0
    peak_force = 0.0
    last = 0
    for k in range(n):
        pump.advance(STEP_S, head_m)
        p_in = pump.inlet_pressure_pa()
        peak_p = max(peak_p, p_in)
        sum_p += p_in
        f, _, _ = forces.update(path, p_in, pump.concrete_velocity_m_s(), pump.concrete_acceleration_m_s2())
        peak_force = max(peak_force, float(np.hypot(f[:, 0], f[:, 1]).max()))
        if pump.stroke_count() != last:
            last = pump.stroke_count()
            trips.append(pump.time_s())
        if record:
            p1, p2, p3, p4 = pump.chamber_pressures_pa()
            y1, y2 = pump.piston_positions_m()
            hist[k] = (pump.time_s(), p1, p2, p4, y1, y2, pump.concrete_flow_m3_s(), p_in, pump.s_valve_state())
    if len(trips) >= 3:
        f_hz = (len(trips) - 2) / (trips[-1] - trips[1])  # skip the start-up stroke
    else:
        f_hz = oil_side.stroke_frequency_for_oil_flow(params, oil_flow_m3_s)
    summary = {
        "oil_flow_m3_s": oil_flow_m3_s,
        "head_m": head_m,
        "duration_s": duration_s,
        "stroke_frequency_hz": f_hz,
        "kinematic_stroke_frequency_hz": oil_side.stroke_frequency_for_oil_flow(params, oil_flow_m3_s),
        "strokes": pump.stroke_count(),
        "delivered_volume_m3": pump.delivered_volume_m3(),
        "mean_output_m3_per_h": pump.delivered_volume_m3() / duration_s * 3600.0,
        "peak_inlet_pressure_pa": peak_p,
        "mean_inlet_pressure_pa": sum_p / max(n, 1),
        "peak_pipe_force_n": peak_force,
    }
    if record:
        summary["history"] = hist
    return summary


def _plot(hist: np.ndarray, path: str, params, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = hist[:, 0]
    keep = t >= max(t[-1] - 3.0 / max(params.stroke_frequency_hz, 0.1) * 2.0, 0.0)
    t = t[keep]
    h = hist[keep]
    fig, ax = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    ax[0].plot(t, h[:, 1] / 1e5, label="P1 (C1, piston side 1)")
    ax[0].plot(t, h[:, 3] / 1e5, label="P4 (C4, piston side 2)")
    ax[0].plot(t, h[:, 2] / 1e5, label="P2 = P3 (slave)")
    ax[0].set_ylabel("oil pressure, bar")
    ax[1].plot(t, h[:, 4], label="piston 1")
    ax[1].plot(t, h[:, 5], label="piston 2")
    ax[1].set_ylabel("stroke y, m")
    ax[2].plot(t, h[:, 6] * 3600.0, color="k")
    ax[2].set_ylabel("concrete flow, m3/h")
    ax[3].plot(t, h[:, 7] / 1e5, color="C3")
    ax[3].set_ylabel("inlet pressure, bar")
    ax[3].set_xlabel("time, s")
    swing = h[:, 8] == 2
    for a in ax:
        a.grid(True, alpha=0.3)
        a.fill_between(t, 0, 1, where=swing, transform=a.get_xaxis_transform(), color="0.85", zorder=0,
                       label="S-valve swinging" if a is ax[2] else None)
    for a in ax[:3]:
        a.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sensitivity(params, duration_s: float = 12.0) -> dict:
    """Sweep the oil flow (fractions of maximum) and the head; the head stands for the paper's globe valve:
    a valve with efflux area Cv = Q / sqrt(2 rho g h / rho) = Q / sqrt(2 g h) loads the pump like head h."""
    q_max = oil_side.max_oil_flow_m3_s(params)
    fractions = [0.3, 0.5, 0.7, 0.85, 1.0]
    heads = [0.0, 10.0, 20.0, 30.0, 40.0]
    rows = []
    for frac in fractions:
        for head in heads:
            s = simulate(params, frac * q_max, head, duration_s)
            q_mean = s["mean_output_m3_per_h"] / 3600.0
            cv = q_mean / math.sqrt(2.0 * params.gravity_m_s2 * head) if head > 0 else math.inf
            rows.append({k: s[k] for k in ("oil_flow_m3_s", "head_m", "stroke_frequency_hz",
                                           "mean_output_m3_per_h", "peak_inlet_pressure_pa",
                                           "mean_inlet_pressure_pa", "peak_pipe_force_n")}
                        | {"globe_valve_cv_m2": cv})
    return {"fractions": fractions, "heads": heads, "rows": rows}


def _plot_sensitivity(result: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for head in result["heads"]:
        rows = [r for r in result["rows"] if r["head_m"] == head]
        q = [r["oil_flow_m3_s"] * 60000 for r in rows]
        ax[0].plot(q, [r["stroke_frequency_hz"] for r in rows], "o-", label=f"h = {head:g} m")
        ax[1].plot(q, [r["peak_inlet_pressure_pa"] / 1e5 for r in rows], "o-")
        ax[2].plot(q, [r["peak_pipe_force_n"] / 1e3 for r in rows], "o-")
    ax[0].set_ylabel("stroke frequency, Hz")
    ax[1].set_ylabel("peak inlet pressure, bar")
    ax[2].set_ylabel("peak pipe force, kN")
    for a in ax:
        a.set_xlabel("oil flow, L/min")
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    params = load_pump(args.params)
    if args.replenishment is not None:
        params = params.replace(replenishment=args.replenishment)
    head = _finite("head", args.head, 0.0)
    duration = _finite("duration", args.duration, 0.0, lo_inclusive=False)
    if duration > 3600.0:
        raise InputError(f"--duration must be at most 3600 s, got {duration:g}")
    if args.sensitivity:
        result = sensitivity(params)
        if args.plot:
            _plot_sensitivity(result, args.plot)
        if args.json:
            print(json.dumps(result, indent=2, default=float))
        else:
            print(f"{'oil L/min':>9} {'head m':>7} {'f Hz':>6} {'out m3/h':>9} {'peak bar':>9} {'mean bar':>9}"
                  f" {'peak kN':>8} {'valve Cv m2':>11}")
            for r in result["rows"]:
                print(f"{r['oil_flow_m3_s'] * 60000:9.0f} {r['head_m']:7.0f} {r['stroke_frequency_hz']:6.3f} "
                      f"{r['mean_output_m3_per_h']:9.1f} {r['peak_inlet_pressure_pa'] / 1e5:9.1f} "
                      f"{r['mean_inlet_pressure_pa'] / 1e5:9.1f} {r['peak_pipe_force_n'] / 1e3:8.1f} "
                      f"{r['globe_valve_cv_m2']:11.2e}")
        return 0
    if args.oil_flow is not None:
        q = oil_side.check_oil_flow(params, args.oil_flow)
    else:
        f = params.stroke_frequency_hz if args.frequency is None else args.frequency
        q = oil_side.oil_flow_for_stroke_frequency(params, f)
    s = simulate(params, q, head, duration, record=bool(args.plot))
    if args.plot:
        _plot(s.pop("history"), args.plot, params,
              f"pump alone: oil flow {q * 60000:.0f} L/min, head {head:g} m, f = {s['stroke_frequency_hz']:.3f} Hz")
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(f"stroke frequency     {s['stroke_frequency_hz']:.4f} Hz (kinematic {s['kinematic_stroke_frequency_hz']:.4f})")
        print(f"oil flow             {q * 60000:.1f} L/min")
        print(f"mean concrete output {s['mean_output_m3_per_h']:.1f} m3/h ({s['strokes']} strokes, "
              f"{s['delivered_volume_m3']:.3f} m3 in {duration:g} s)")
        print(f"inlet pressure       peak {s['peak_inlet_pressure_pa'] / 1e5:.1f} bar, "
              f"mean {s['mean_inlet_pressure_pa'] / 1e5:.1f} bar")
        print(f"peak pipe force      {s['peak_pipe_force_n'] / 1e3:.1f} kN")
    return 0
