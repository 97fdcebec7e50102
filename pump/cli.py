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
    parser.add_argument("--fractions", metavar="F1,F2,...",
                        help="with --sensitivity: oil-flow fractions of the maximum (default 0.3,0.5,0.7,0.85,1)")
    parser.add_argument("--heads", metavar="H1,H2,...", help="with --sensitivity: heads in m (default 0,10,20,30,40)")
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
    """Run the pump for duration_s at the 1 ms step; summary (and time histories if record).

    Whole-run figures (``peak_inlet_pressure_pa``, ``mean_inlet_pressure_pa``, ``mean_output_m3_per_h``) include
    the start from rest; the ``steady_*`` figures and the stroke frequency are taken over whole strokes from the
    second sensor trip to the last one (None when the run has fewer than three trips: no figure is invented).
    """
    pump = Pump(params, oil_flow_m3_s=oil_flow_m3_s)
    path = straight_path(params, head_m)
    forces = PipelineForces([len(p) for p in path], params)
    n = int(round(duration_s / STEP_S))
    hist = np.zeros((n, 9)) if record else None
    p_hist = np.zeros(n)
    f_hist = np.zeros(n)
    trips = []  # (step index, time, delivered volume)
    last = 0
    for k in range(n):
        pump.advance(STEP_S, head_m)
        p_in = pump.inlet_pressure_pa()
        p_hist[k] = p_in
        f, _, _ = forces.update(path, p_in, pump.concrete_velocity_m_s(), pump.concrete_acceleration_m_s2())
        f_hist[k] = math.sqrt(float(np.einsum("ij,ij->i", f, f).max()))
        if pump.stroke_count() != last:
            last = pump.stroke_count()
            trips.append((k, pump.time_s(), pump.delivered_volume_m3()))
        if record:
            p1, p2, p3, p4 = pump.chamber_pressures_pa()
            y1, y2 = pump.piston_positions_m()
            hist[k] = (pump.time_s(), p1, p2, p4, y1, y2, pump.concrete_flow_m3_s(), p_in, pump.s_valve_state())
    steady = len(trips) >= 3
    if steady:
        (k0, t0, v0), (k1, t1, v1) = trips[1], trips[-1]
        f_hz = (len(trips) - 2) / (t1 - t0)  # skip the start-up stroke
        window = slice(k0 + 1, k1 + 1)
    summary = {
        "oil_flow_m3_s": oil_flow_m3_s,
        "head_m": head_m,
        "duration_s": duration_s,
        "stroke_frequency_hz": f_hz if steady else None,
        "kinematic_stroke_frequency_hz": oil_side.stroke_frequency_for_oil_flow(params, oil_flow_m3_s),
        "strokes": pump.stroke_count(),
        "delivered_volume_m3": pump.delivered_volume_m3(),
        "mean_output_m3_per_h": pump.delivered_volume_m3() / duration_s * 3600.0,
        "peak_inlet_pressure_pa": float(p_hist.max()) if n else None,
        "mean_inlet_pressure_pa": float(p_hist.mean()) if n else None,
        "peak_pipe_force_n": float(f_hist.max()) if n else None,
        "steady_mean_output_m3_per_h": (v1 - v0) / (t1 - t0) * 3600.0 if steady else None,
        "steady_peak_inlet_pressure_pa": float(p_hist[window].max()) if steady else None,
        "steady_mean_inlet_pressure_pa": float(p_hist[window].mean()) if steady else None,
        "steady_peak_pipe_force_n": float(f_hist[window].max()) if steady else None,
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


FRACTIONS = (0.3, 0.5, 0.7, 0.85, 1.0)
HEADS = (0.0, 10.0, 20.0, 30.0, 40.0)


def sensitivity(params, fractions=FRACTIONS, heads=HEADS, min_duration_s: float = 12.0, strokes: int = 6) -> dict:
    """The paper's sensitivity analysis (section IV-A): sweep the oil flow (fractions of the maximum) and the
    globe-valve area that stands for the head h. A valve with efflux area Cv passing the mean flow Q loads the
    pump like h when rho g h = rho/2 (Q/Cv)^2 (eq. 7), i.e. Cv = Q / sqrt(2 g h) (m2; None at h = 0: valve open).

    Each run lasts at least ``strokes`` + 1 kinematic stroke periods (and ``min_duration_s``), so every figure is
    a steady-state one over whole strokes (the start-up stroke is skipped).
    """
    q_max = oil_side.max_oil_flow_m3_s(params)
    rows = []
    for frac in fractions:
        q = frac * q_max
        duration = max(min_duration_s, (strokes + 1.5) / oil_side.stroke_frequency_for_oil_flow(params, q))
        for head in heads:
            s = simulate(params, q, head, duration)
            q_mean = s["steady_mean_output_m3_per_h"] / 3600.0
            cv = q_mean / math.sqrt(2.0 * params.gravity_m_s2 * head) if head > 0 else None
            rows.append({k: s[k] for k in ("oil_flow_m3_s", "head_m", "duration_s", "stroke_frequency_hz",
                                           "kinematic_stroke_frequency_hz", "steady_mean_output_m3_per_h",
                                           "steady_peak_inlet_pressure_pa", "steady_mean_inlet_pressure_pa",
                                           "steady_peak_pipe_force_n", "peak_inlet_pressure_pa")}
                        | {"oil_flow_fraction": frac, "globe_valve_cv_m2": cv})
    return {"fractions": list(fractions), "heads": list(heads), "rows": rows}


def _plot_sensitivity(result: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax = ax.ravel()
    for i, head in enumerate(result["heads"]):
        rows = [r for r in result["rows"] if r["head_m"] == head]
        q = [r["oil_flow_m3_s"] * 60000 for r in rows]
        col = f"C{i}"
        ax[0].plot(q, [r["stroke_frequency_hz"] for r in rows], "o", color=col, label=f"h = {head:g} m")
        ax[1].plot(q, [r["steady_mean_output_m3_per_h"] for r in rows], "o-", color=col)
        ax[2].plot(q, [r["steady_mean_inlet_pressure_pa"] / 1e5 for r in rows], "o-", color=col,
                   label="mean" if i == 0 else None)
        ax[2].plot(q, [r["steady_peak_inlet_pressure_pa"] / 1e5 for r in rows], "s--", color=col, mfc="none",
                   label="peak" if i == 0 else None)
        ax[3].plot(q, [r["steady_peak_pipe_force_n"] / 1e3 for r in rows], "o-", color=col)
    rows = [r for r in result["rows"] if r["head_m"] == result["heads"][0]]
    ax[0].plot([r["oil_flow_m3_s"] * 60000 for r in rows], [r["kinematic_stroke_frequency_hz"] for r in rows], "k-",
               lw=0.8, label="kinematic A_p L / Q + t_swing")
    ax[0].set_ylabel("stroke frequency, Hz")
    ax[1].set_ylabel("mean concrete output, m3/h")
    ax[2].set_ylabel("inlet pressure, bar (steady strokes)")
    ax[3].set_ylabel("peak wall force on the straight line, kN")
    for a in ax:
        a.set_xlabel("oil flow, L/min")
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[2].legend(fontsize=8)
    fig.suptitle("pump sensitivity: oil flow x head (globe valve), steady strokes")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    params = load_pump(args.params)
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
            _plot_sensitivity(result, args.plot)
        if args.json:
            print(json.dumps(result, indent=2, allow_nan=False))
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
        _plot(s.pop("history"), args.plot, params,
              f"pump alone: oil flow {q * 60000:.0f} L/min, head {head:g} m, f = {_fmt(s['stroke_frequency_hz'], '.3f')} Hz")
    if args.json:
        print(json.dumps(s, indent=2, allow_nan=False))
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
