"""Pump-side control (the paper's conclusions: "new controls for pump flow"): pick a stroke frequency that keeps the
boom out of resonance.

`select_stroke_frequency` predicts, for the configuration, the steady tip-5 acceleration RMS over the pump's
reachable stroke frequencies with the sweep's linear engine (`boompump.studies.sweep`: the linearised boom from MuJoCo
times the pump's measured force harmonics at each frequency, the same engine whose agreement with the full
co-simulation is tested to 15 %), and returns the reachable frequency nearest the one asked for whose predicted
response stays under the threshold (the asked one itself if it is already safe). The machine's control unit knows
its pose (the stroke transducers) and can run this once per pose change: a few seconds here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from boompump.errors import InputError


@dataclass(frozen=True)
class FrequencyChoice:
    asked_hz: float
    chosen_hz: float
    threshold_m_s2: float
    frequencies_hz: np.ndarray
    tip_acceleration_rms_m_s2: np.ndarray  # predicted, per frequency

    @property
    def predicted_rms_m_s2(self) -> float:
        return float(np.interp(self.chosen_hz, self.frequencies_hz, self.tip_acceleration_rms_m_s2))


def select_stroke_frequency(boom, config: str, asked_hz: float, threshold_m_s2: float = 1.0,
                            step_hz: float = 0.01, low_hz: float = 0.2, pump_file: str | None = None) -> FrequencyChoice:
    """The stroke frequency nearest ``asked_hz`` whose predicted tip acceleration RMS is under ``threshold_m_s2``."""
    from boompump.pump import oil_side
    from boompump.pump.config import load_pump
    from boompump.studies.sweep import configuration_model, linear_point, pump_parameters, pump_spectrum

    f_max = oil_side.max_stroke_frequency_hz(load_pump(pump_file))
    if not (low_hz <= asked_hz <= f_max):
        raise InputError(f"stroke frequency: must be within {low_hz:g}-{f_max:.3f} Hz for this pump, got {asked_hz:g}")
    params = pump_parameters(pump_file=pump_file)
    model = configuration_model(boom, np.degrees(boom.angles(config)), params)
    freqs = np.unique(np.r_[np.arange(low_hz, f_max + 1e-9, step_hz), asked_hz])
    rms = np.array([linear_point(model, pump_spectrum(f, model.head_m, pump_params=params))["tip5_acceleration_rms"]
                    for f in freqs])
    ok = rms <= threshold_m_s2
    if not ok.any():
        chosen = float(freqs[np.argmin(rms)])  # nothing is safe: the least bad
    else:
        cand = freqs[ok]
        chosen = float(cand[np.argmin(np.abs(cand - asked_hz))])
    return FrequencyChoice(float(asked_hz), chosen, float(threshold_m_s2), freqs, rms)


@dataclass(frozen=True)
class ChangeoverStudy:
    stroke_frequency_hz: float
    swing_times_s: np.ndarray
    closing_times_s: np.ndarray
    tip_acceleration_rms_m_s2: np.ndarray  # (n_swing, n_closing), predicted steady tip-5 RMS
    pipe_pressure_pulse_pa: np.ndarray  # (n_swing, n_closing), peak-to-peak dynamic inlet pressure over a stroke

    def best(self) -> tuple[float, float, float]:
        """(swing time s, closing time s, predicted RMS m/s²) of the lowest predicted response."""
        i, j = np.unravel_index(np.argmin(self.tip_acceleration_rms_m_s2), self.tip_acceleration_rms_m_s2.shape)
        return float(self.swing_times_s[i]), float(self.closing_times_s[j]), float(self.tip_acceleration_rms_m_s2[i, j])


def changeover_shaping(boom, config: str, stroke_frequency_hz: float, swing_times_s=(0.12, 0.18, 0.25, 0.3),
                       closing_times_s=(0.0, 0.05, 0.1), pump_file: str | None = None) -> ChangeoverStudy:
    """Changeover shaping: the predicted steady response (the sweep's linear engine) for S-valve swing times and
    direction-valve closing ramps (a softer changeover: the supply shut off over a ramp instead of at once), at one
    stroke frequency and pose. The pump keeps the same stroke frequency (its oil flow is set for it each time)."""
    from boompump.studies.sweep import configuration_model, linear_point, pump_parameters, pump_spectrum

    base = pump_parameters(pump_file=pump_file)
    model = configuration_model(boom, np.degrees(boom.angles(config)), base)
    swing = np.asarray(swing_times_s, float)
    closing = np.asarray(closing_times_s, float)
    rms = np.zeros((len(swing), len(closing)))
    pulse = np.zeros_like(rms)
    for i, ts in enumerate(swing):
        for j, tc in enumerate(closing):
            params = base.replace(swing_time_s=float(ts), valve_closing_time_s=float(tc))
            spec = pump_spectrum(stroke_frequency_hz, model.head_m, pump_params=params)
            rms[i, j] = linear_point(model, spec)["tip5_acceleration_rms"]
            t = np.linspace(0.0, 2 * np.pi / spec.omega_rad_s[0], 256, endpoint=False)
            p = (spec.coefficients[1][:, None] * np.exp(1j * np.outer(spec.omega_rad_s, t))).real.sum(axis=0)
            pulse[i, j] = p.max() - p.min()
    return ChangeoverStudy(float(stroke_frequency_hz), swing, closing, rms, pulse)
