"""The time engine (ground truth): one sweep point by the full nonlinear co-simulation of steady pumping for
``duration_s`` (s), its tip accelerations (m/s², RMS and peak of the world-frame (x, z) magnitude) and cylinder
force amplitude (N) over the last ``STEADY_WINDOW_S`` seconds, the monitored sections' stress ranges (MPa) and
fatigue damage per hour (`section_record`), the measured stroke rhythm (Hz) and the natural
frequencies (Hz); the worker task that wraps it, and a worker's start (`warm_up`: imports and compiled kernels).

A spatial boom (``planar = false``) runs at its configuration's slew angle (the turret and the drive's command
turned before the run: `linear_engine.set_slew`); its tip accelerations are the recorder's, in the boom's plane
(the sensors' (x, z), x along the turret's heading), and its record adds `LATERAL_QUANTITIES` from the recorded
``tip5_lateral_acceleration`` (normal to the commanded boom plane).
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from boompump.errors import InputError, SimulationDiverged

from .spec import BAND_HZ, STEADY_WINDOW_S, Configuration

# ------------------------------------------------------------------------------------------------ time engine
def time_point(boom_path: str, conf: Configuration, frequency_hz: float, duration_s: float,
               pump_file: str | None = None, steady_tolerance: float | None = None) -> dict:
    """Worker task of the time engine: the full co-simulation of steady pumping at one point (with the pump of
    ``pump_file``, None: the defaults). ``steady_tolerance`` None: from rest for ``duration_s`` (s), the values over
    the last ``STEADY_WINDOW_S``; else a steady run (`boompump.cosim.steady`): on the predicted periodic steady
    state from t = 0, stopped when the window's statistics converged within the tolerance (``duration_s``: the
    cap), the values over that window (every whole stroke after the first). The record says how long it ran
    (`RUN_QUANTITIES`: simulated_time, strokes_simulated, converged)."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import pumping_scenario

    try:
        sc = replace(pumping_scenario(None, frequency_hz, duration_s), config=None, angles_deg=tuple(conf.angles_deg),
                     boom=boom_path, pump_file=pump_file)
        sim = CoSimulation(sc)
        if not sim.boom.planar:
            from .linear_engine import set_slew

            set_slew(sim.physics, math.radians(conf.slew_deg))
        if steady_tolerance is None:
            res = sim.run(progress=False)
        else:
            from boompump.cosim.steady import SteadyStop

            stop = SteadyStop(tolerance=steady_tolerance, max_duration_s=duration_s)
            res = sim.run(progress=False, steady=stop, periodic=True)
    except (InputError, SimulationDiverged) as exc:
        return {"error": str(exc)}
    if res.status == "interrupted":  # Ctrl-C: not a result of the point; never persist it as one
        raise KeyboardInterrupt
    if res.status != "complete":
        return {"error": res.status}
    return point_record(res)


def _band_rms(res, window, signal: str = "tip5_acceleration") -> float:
    """RMS of the tip-5 acceleration magnitude below ``BAND_HZ`` over the window (zero-phase 4th-order Butterworth
    over the whole run first), m/s²; ``signal``: another recorded acceleration through the same filter (the
    lateral one)."""
    from boompump.cosim.analysis import lowpass_tip_acceleration

    fs = 1.0 / float(res.time_s[1] - res.time_s[0])
    if signal != "tip5_acceleration":  # the one filter of `lowpass_tip_acceleration`, on that signal
        res = SimpleNamespace(time_s=res.time_s, signals={"tip5_acceleration": res.signals[signal]})
    a = lowpass_tip_acceleration(res, min(BAND_HZ, 0.45 * fs))[window]
    a = a.reshape(len(a), -1)
    return float(np.sqrt(np.mean(np.sum(a * a, axis=1))))


def point_record(res, window_start_s: float | None = None) -> dict:
    """A point's record from a completed run: the steady values over its window, from ``window_start_s`` (s;
    None: a steady run's window, else the last ``STEADY_WINDOW_S``) to the end, and how long it ran."""
    from boompump.cosim.analysis import stroke_frequency_hz

    steady = getattr(res, "steady", None)
    t0 = window_start_s
    if t0 is None:
        t0 = res.time_s[-1] - STEADY_WINDOW_S if steady is None else steady["window_start_s"]
    w = res.time_s >= t0 - 1e-9
    out = {}
    for which in ("tip5", "tip3"):
        a = res.signals[f"{which}_acceleration"][w]
        mag = np.hypot(a[:, 0], a[:, 1])
        out[f"{which}_acceleration_rms"] = float(np.sqrt(np.mean(mag**2)))
        out[f"{which}_acceleration_peak"] = float(mag.max())
    f = res.signals["cylinder_force"][w]
    band = _band_rms(res, w)
    out = {"tip5_acceleration_rms": out["tip5_acceleration_rms"], "tip5_acceleration_peak": out["tip5_acceleration_peak"],
           "tip5_acceleration_rms_lowpass": band,
           "tip3_acceleration_rms": out["tip3_acceleration_rms"], "tip3_acceleration_peak": out["tip3_acceleration_peak"],
           "max_cylinder_force_amplitude": float((0.5 * (f.max(axis=0) - f.min(axis=0))).max()),
           "stroke_frequency_measured": stroke_frequency_hz(res, float(t0)),
           "natural_frequencies_hz": list(res.natural_frequencies_hz),
           "simulated_time": float(res.time_s[-1]),
           "strokes_simulated": int(steady["strokes_simulated"]) if steady else _strokes(res),
           "converged": (1 if steady["converged"] else 0) if steady else -1}
    if "tip5_lateral_acceleration" in res.signals:  # a spatial boom
        lat = res.signals["tip5_lateral_acceleration"][w]
        out["tip5_lateral_acceleration_rms"] = float(np.sqrt(np.mean(lat**2)))
        out["tip5_lateral_acceleration_rms_lowpass"] = _band_rms(res, w, "tip5_lateral_acceleration")
    return out | section_record(res, w)


def section_record(res, window) -> dict:
    """The monitored sections' `SECTION_QUANTITIES` and the worst damage of a run over ``window`` (a time mask):
    fatigue per `boompump.cosim.analysis.section_fatigue` (the more damaged fibre), the range of both fibres'."""
    from boompump.cosim.analysis import section_fatigue

    fat = section_fatigue(res, window).get("fatigue", {})
    sig = res.signals
    ranges = [max(float(np.ptp(sig[f"section_stress_{f}"][window, k])) for f in ("top", "bottom"))
              for k in range(len(fat))]
    damage = [float(v["damage_per_hour"]) for v in fat.values()]
    return {"section_stress_range": ranges, "section_damage_per_hour": damage,
            "max_damage_per_hour": max(damage, default=0.0)}


def _strokes(res) -> int:
    """Whole strokes of a run: the S-valve's swings begun (one per stroke)."""
    sv = res.signals["pump_s_valve"]
    return max(int(np.count_nonzero((sv[1:] == 2) & (sv[:-1] != 2))) - 1, 0)


def _time_task(boom_path, conf, frequency_hz, duration_s, pump_file=None, steady_tolerance=None):
    return [time_point(boom_path, conf, frequency_hz, duration_s, pump_file, steady_tolerance)]


def warm_up() -> None:
    """A time-engine worker's start, once per process: the co-simulation's imports and the compiled kernels of the
    pump and the pipe coupling (loaded from numba's cache), so that no point pays them."""
    import boompump.cosim.analysis  # noqa: F401
    import boompump.cosim.scenario  # noqa: F401
    import boompump.cosim.simulation  # noqa: F401
    from boompump.coupling import pipe_forces
    from boompump.pump.config import load_pump
    from boompump.pump.model import Pump

    pipe_forces._warm_up()
    Pump(load_pump())
