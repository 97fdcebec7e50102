"""The linear engine's boom side and its points: a configuration's linear model (equilibrium, M R K, the
pump's three force patterns as generalised forces, tip Jacobians and cylinder-force sensitivities, projected on
the complete modal basis of the first-order system: `ConfigurationModel`, natural frequencies in Hz, static head
in m), and the steady response at one point by modal superposition over all harmonics (`linear_point`: tip
acceleration RMS and peak in m/s², largest cylinder force amplitude in N, the measured stroke rhythm in Hz); with
the worker task that sets up one configuration and computes its missing frequencies.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.coupling.linear_response import pattern_generalised_forces
from boompump.errors import InputError, SimulationDiverged

from .spec import N_MODES, Configuration
from .spectra import PumpSpectrum, interpolate_spectrum

@dataclass(frozen=True)
class ConfigurationModel:
    """A configuration's linear model in the modal basis of its first-order form (all 2 nv modes: exact FRF)."""

    natural_frequencies_hz: np.ndarray
    head_m: float
    eigenvalues: np.ndarray  # (2nv,) λ
    inputs: np.ndarray  # (2nv, 3) modal participation of the three force patterns
    acceleration_outputs: np.ndarray  # (4, 2nv) tip-3 (x, z), tip-5 (x, z) velocity rows (× iω: acceleration)
    force_outputs: np.ndarray  # (ncyl, 2nv) cylinder force rows


def configuration_model(boom: Boom, angles_deg, pump_params=None) -> ConfigurationModel:
    """Equilibrium, linearisation and modal projection of one pose (the per-configuration set-up)."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.modal import linearize, modes_of
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    physics = BoomPhysics(boom, angles_deg=list(angles_deg))
    m, d = physics.model, physics.data
    nv = m.nv
    lin = linearize(physics)
    coupling = PipeCoupling(physics, pump_params if pump_params is not None else load_pump())
    g = pattern_generalised_forces(physics, coupling)  # (nv, 3)
    mujoco.mj_forward(m, d)
    jacp = np.zeros((3, nv))
    J = []
    for li in (min(2, boom.n_links - 1), boom.n_links - 1):
        mujoco.mj_jacSite(m, d, jacp, None, physics.tip_site(li + 1))
        J.append(jacp[[0, 2]].copy())
    J = np.vstack(J)
    # cylinder-force sensitivities to position and velocity, by central differences of the force sensors
    adr = [m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"cylinder{j}_force")]
           for j in physics.cylinder_joints]
    Fq, Fv = np.zeros((len(adr), nv)), np.zeros((len(adr), nv))
    for state, out in ((d.qpos, Fq), (d.qvel, Fv)):
        for i in range(nv):
            x0 = state[i]
            h = 1e-6
            state[i] = x0 + h
            mujoco.mj_forward(m, d)
            fp = d.sensordata[adr].copy()
            state[i] = x0 - h
            mujoco.mj_forward(m, d)
            fm = d.sensordata[adr].copy()
            state[i] = x0
            out[:, i] = (fp - fm) / (2 * h)
    mujoco.mj_forward(m, d)
    Minv = np.linalg.inv(lin.M)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [-Minv @ lin.K, -Minv @ lin.R]])
    lam, V = np.linalg.eig(A)
    B = np.vstack([np.zeros((nv, 3)), Minv @ g])
    inputs = np.linalg.solve(V, B)
    f_n = modes_of(lin.M, lin.R, lin.K, N_MODES).frequencies_hz
    return ConfigurationModel(f_n, coupling.head_m(), lam, inputs, J @ V[nv:], Fq @ V[:nv] + Fv @ V[nv:])


def time_grid(spectrum: PumpSpectrum, samples: int = 256) -> np.ndarray:
    t = np.arange(samples) * (2 * np.pi / spectrum.omega_rad_s[0]) / samples
    return np.exp(1j * np.outer(spectrum.omega_rad_s, t))  # (N, samples)


def linear_point(model: ConfigurationModel, spectrum: PumpSpectrum, E: np.ndarray | None = None) -> dict:
    """The steady response at one (configuration, frequency): modal superposition over all harmonics."""
    w = spectrum.omega_rad_s
    Z = (model.inputs @ spectrum.coefficients) / (1j * w[None, :] - model.eigenvalues[:, None])  # (2nv, N)
    acc = (model.acceleration_outputs @ Z) * (1j * w)  # (4, N) complex amplitudes
    frc = model.force_outputs @ Z
    if E is None:
        E = time_grid(spectrum)
    a_t = (acc @ E).real  # (4, samples) one stroke period
    f_t = (frc @ E).real
    mag3, mag5 = np.hypot(a_t[0], a_t[1]), np.hypot(a_t[2], a_t[3])
    p = np.abs(acc) ** 2
    return {
        "tip5_acceleration_rms": float(np.sqrt(0.5 * p[2:].sum())),
        "tip5_acceleration_peak": float(mag5.max()),
        "tip3_acceleration_rms": float(np.sqrt(0.5 * p[:2].sum())),
        "tip3_acceleration_peak": float(mag3.max()),
        "max_cylinder_force_amplitude": float((0.5 * (f_t.max(axis=1) - f_t.min(axis=1))).max()),
        "stroke_frequency_measured": spectrum.stroke_frequency_hz,
    }


def _linear_row(boom_path: str, conf: Configuration, spectra: list[dict], indices: list[int],
                pump_file: str | None = None) -> list[dict]:
    """Worker task of the linear engine: one configuration's set-up, then its missing frequencies."""
    from boompump.pump.config import load_pump

    boom = load_boom(boom_path)
    try:
        model = configuration_model(boom, conf.angles_deg, load_pump(pump_file))
    except (InputError, SimulationDiverged) as exc:
        return [{"error": str(exc)} for _ in indices]
    out = []
    for fi, table in zip(indices, spectra):
        r = linear_point(model, interpolate_spectrum(table, model.head_m))
        r["natural_frequencies_hz"] = model.natural_frequencies_hz.tolist()
        out.append(r)
    return out
