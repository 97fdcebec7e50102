"""The pump alone, against a straight pipe of the line's length: one run's summary (`simulate`) and the paper's
sensitivity analysis over oil flow and head (`sensitivity`, section IV-A). What `boompump pump` runs.
"""

from __future__ import annotations

import math

import numpy as np

from boompump.errors import InputError
from boompump.pump import oil_side
from boompump.pump.model import Pump
from boompump.pump.pipeline import PipelineForces

STEP_S = 1e-3  # the co-simulation's boom step, s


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
