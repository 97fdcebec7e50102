"""An ensemble on the sweep's linear engine: each member's steady response at one pose and stroke frequency by
modal superposition (`boompump.studies.sweep.linear_engine.linear_point`, which the sweep tests hold to the
co-simulation within 15 %; the README quotes -2.1 / -0.8 % for the steady tip RMS), on the same registry, the same
members (`members.sample`, `members.member_inputs`) and the same statistics (`run.band_of`) as the co-simulation
ensemble.

A member costs about 0.1 s (its f1 calibration, its linear model, its pump run alone against the pose's static
head), against 1-2 s for a 60 s co-simulation, and it has no start-up transient, so this is where large ensembles
and the convergence of a band with the number of members can be afforded; it is the building block of sweep
ensembles (a band on the resonance map). Outputs: the link-5 tip acceleration RMS and peak (m/s²), the largest
cylinder force amplitude (N), the pump's measured stroke rhythm (Hz), the first two natural frequencies (Hz).
"""

from __future__ import annotations

import os

import numpy as np

from . import members as mb
from .run import Plan, band_of, check_workers, member_records

#: output -> (the linear engine's key, unit)
OUTPUTS: dict[str, tuple[str, str]] = {
    "tip_acceleration_rms_m_s2": ("tip5_acceleration_rms", "m/s²"),
    "tip_acceleration_peak_m_s2": ("tip5_acceleration_peak", "m/s²"),
    "max_cylinder_force_amplitude_n": ("max_cylinder_force_amplitude", "N"),
    "stroke_frequency_hz": ("stroke_frequency_measured", "Hz"),
    "first_natural_frequency_hz": (None, "Hz"),
    "second_natural_frequency_hz": (None, "Hz"),
}


def linear_response(boom, pump, angles_deg, frequency_hz: float) -> dict[str, float]:
    """The steady `OUTPUTS` of one boom and pump at a pose (degrees) and stroke frequency (Hz), on the linear
    engine (the pump's pipeline length is the boom's path, as in the co-simulation)."""
    from boompump.boom.physics import BoomPhysics
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.studies.sweep.linear_engine import configuration_model, linear_point
    from boompump.studies.sweep.spectra import pump_spectrum

    params = PipeCoupling(BoomPhysics(boom, angles_deg=list(angles_deg)), pump).pump_params
    model = configuration_model(boom, angles_deg, params)
    r = linear_point(model, pump_spectrum(frequency_hz, model.head_m, pump_params=params))
    f_n = model.natural_frequencies_hz
    out = {k: float(r[key]) for k, (key, _) in OUTPUTS.items() if key is not None}
    out["first_natural_frequency_hz"], out["second_natural_frequency_hz"] = float(f_n[0]), float(f_n[1])
    return out


def linear_member(index: int, boom, pump, registry, values, f1_target_hz, angles_deg, frequency_hz: float) -> dict:
    """One member on the linear engine (a worker task): {"member", "status", "results" (`OUTPUTS`; NaN for a member
    rejected by the f1 calibration, `members.CalibrationImpossible`), "ei_scale"}."""
    try:
        inputs = mb.member_inputs(boom, pump, registry, values, f1_target_hz)
    except mb.CalibrationImpossible as exc:
        return {"member": index, "status": mb.input_status(exc), "results": dict.fromkeys(OUTPUTS, float("nan")),
                "ei_scale": float("nan")}
    return {"member": index, "status": "complete",
            "results": linear_response(inputs.boom, inputs.pump, angles_deg, frequency_hz), "ei_scale": inputs.ei_scale}


def linear_ensemble(plan: Plan, frequency_hz: float, config: str | None = None, workers: int | None = None,
                    count: int | None = None) -> dict:
    """The plan's first ``count`` members (default: all) on the linear engine at ``config`` (default: the plan's
    scenario's, else the boom's default) and ``frequency_hz``, with the nominal: {"nominal": outputs,
    "values": (n, k) array in `OUTPUTS` order (NaN: rejected), "results": {output: `band_of`}}."""
    n = plan.n if count is None else min(int(count), plan.n)
    config = config or getattr(plan.scenario, "config", None) or plan.boom.default_config
    angles = np.degrees(plan.boom.angles(config)).tolist()
    nominal = linear_response(plan.boom, plan.pump, angles, frequency_hz)
    tasks = [(i, plan.boom, plan.pump, plan.registry, plan.samples[i], plan.f1_target_hz, angles, frequency_hz)
             for i in range(n)]
    workers = min(check_workers(workers) or os.cpu_count() or 1, max(n, 1))
    records = sorted(member_records(linear_member, tasks, workers), key=lambda r: r["member"])
    values = np.array([[r["results"][k] for k in OUTPUTS] for r in records], dtype=float).reshape(n, len(OUTPUTS))
    x = plan.samples[:n]
    results = {k: {"unit": OUTPUTS[k][1], **band_of(x, values[:, j], plan.registry.names, nominal[k])}
               for j, k in enumerate(OUTPUTS)}
    return {"nominal": nominal, "values": values, "ei_scale": [r["ei_scale"] for r in records], "results": results}
