"""The pump's side of the linear engine: the harmonics of its three force signals (friction gradient Pa/m,
dynamic inlet pressure plus momentum flux Pa, pressure gradient Pa/m) on its measured stroke rhythm (Hz), from the
pump run alone against a static head (m) (`pump_spectrum`, `PumpSpectrum`); their linear interpolation between
the nodes of a head grid ``HEAD_STEP_M`` apart (`head_nodes`, `interpolate_spectrum`); a pose's static head
(`pipe_head_m`), the pump's parameters with the boom's pipeline length (`pump_parameters`, SI), and the worker task
that computes one spectrum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.errors import SimulationDiverged

from .spec import HEAD_STEP_M, N_HARMONICS

# ------------------------------------------------------------------------------------------------ linear engine
@dataclass(frozen=True)
class PumpSpectrum:
    """Harmonics of the pump's three force signals (friction gradient, dynamic inlet pressure, gradient), Pa/m, Pa,
    Pa/m, on its measured stroke rhythm."""

    frequency_hz: float  # asked
    stroke_frequency_hz: float  # measured rhythm
    omega_rad_s: np.ndarray  # (N,) harmonic angular frequencies
    coefficients: np.ndarray  # (3, N) complex amplitudes


def pump_spectrum(frequency_hz: float, head_m: float, periods: int = 8, settle_s: float = 15.0,
                  step_s: float = 0.01, n_harmonics: int = N_HARMONICS, pump_params=None) -> PumpSpectrum:
    """Run the pump alone against ``head_m`` (ramp as in `linear_response.pump_force_history`) and resolve its
    force signals into harmonics over its last ``periods`` whole strokes."""
    from boompump.pump import concrete_side
    from boompump.pump.model import Pump

    params = pump_params if pump_params is not None else pump_parameters()
    pump = Pump(params, stroke_frequency_hz=frequency_hz)
    q = pump.oil_flow_m3_s
    rho, g = params.concrete_density_kg_m3, params.gravity_m_s2
    k1, k2, veps = params.friction_k1_pa_m, params.friction_k2_pa_s_m2, params.yield_regularisation_m_s
    n = int(round((settle_s + (periods + 3) / frequency_hz) / step_s))
    sig = np.zeros((n, 3))
    strokes = np.zeros(n, dtype=int)
    pump.advance(step_s, head_m)
    ramp_s = 5.0
    for i in range(n):
        t = i * step_s
        pump.set_oil_flow(q * (1.0 if t >= ramp_s else 0.5 - 0.5 * math.cos(math.pi * t / ramp_s)))
        pump.advance(step_s, head_m)
        v, a = pump.concrete_velocity_m_s(), pump.concrete_acceleration_m_s2()
        fr = concrete_side.friction_gradient_pa_m(v, k1, k2, veps)
        sig[i] = (fr, pump.inlet_pressure_pa() - rho * g * head_m + rho * v * v, fr + rho * a)
        strokes[i] = pump.stroke_count()
    t = (np.arange(n) + 1) * step_s
    ticks = np.nonzero(np.diff(strokes) > 0)[0] + 1
    if len(ticks) < periods + 1:
        raise SimulationDiverged(t[-1], f"the pump made only {len(ticks)} strokes at {frequency_hz:g} Hz", "")
    i0, i1 = ticks[-1 - periods], ticks[-1]
    T = (i1 - i0) * step_s
    w = 2 * np.pi * np.arange(1, n_harmonics + 1) * periods / T
    E = np.exp(-1j * np.outer(t[i0:i1], w))  # (n_win, N)
    coef = 2.0 / (i1 - i0) * (sig[i0:i1].T @ E)
    return PumpSpectrum(float(frequency_hz), periods / T, w, coef)


def interpolate_spectrum(table: dict[float, PumpSpectrum], head_m: float) -> PumpSpectrum:
    """The spectrum at ``head_m`` from spectra at the neighbouring nodes of the head grid (linear in head)."""
    lo = math.floor(head_m / HEAD_STEP_M) * HEAD_STEP_M
    a, b = table[lo], table[lo + HEAD_STEP_M]
    u = (head_m - lo) / HEAD_STEP_M
    return PumpSpectrum(a.frequency_hz, (1 - u) * a.stroke_frequency_hz + u * b.stroke_frequency_hz,
                        (1 - u) * a.omega_rad_s + u * b.omega_rad_s, (1 - u) * a.coefficients + u * b.coefficients)


def head_nodes(head_m: float) -> tuple[float, float]:
    lo = math.floor(head_m / HEAD_STEP_M) * HEAD_STEP_M
    return lo, lo + HEAD_STEP_M


def pipe_head_m(boom: Boom, angles_deg, pump_file: str | None = None) -> float:
    """Static head of the pipe path at a pose's equilibrium, m."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    c = PipeCoupling(BoomPhysics(boom, angles_deg=list(angles_deg)), load_pump(pump_file))
    c.update_path()
    return c.head_m()


def pump_parameters(boom_path=None, pump_file: str | None = None):
    """The pump's parameters (pump/defaults.toml, or the pump file's overrides of them) with the pipeline length of
    the boom's path (the same for every pose)."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    return PipeCoupling(BoomPhysics(load_boom(boom_path)), load_pump(pump_file)).pump_params


def _spectrum_task(boom_path: str, frequency_hz: float, head_m: float, pump_file: str | None = None) -> PumpSpectrum:
    return pump_spectrum(frequency_hz, head_m, pump_params=pump_parameters(boom_path, pump_file))
