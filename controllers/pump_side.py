"""Pump-side control (the paper's conclusions: "new controls for pump flow"): pick a stroke frequency that keeps the
boom out of resonance.

`select_stroke_frequency` predicts, for the configuration, the steady tip-5 acceleration RMS over the pump's
reachable stroke frequencies with the sweep's linear engine (`boompump.sweep`: the linearised boom from MuJoCo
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
    from boompump.sweep import configuration_model, pump_spectrum, _pump_params, linear_point

    f_max = oil_side.max_stroke_frequency_hz(load_pump(pump_file))
    if not (low_hz <= asked_hz <= f_max):
        raise InputError(f"stroke frequency: must be within {low_hz:g}-{f_max:.3f} Hz for this pump, got {asked_hz:g}")
    params = _pump_params(pump_file=pump_file)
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
