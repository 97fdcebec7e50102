"""The linear engine's boom side and its points: a configuration's linear model (equilibrium, M R K, the
pump's three force patterns as generalised forces, tip Jacobians and cylinder-force sensitivities, projected on
the complete modal basis of the first-order system: `ConfigurationModel`, natural frequencies in Hz, static head
in m), and the steady response at one point by modal superposition over all harmonics (`linear_point`: tip
acceleration RMS and peak in m/s², largest cylinder force amplitude in N, the measured stroke rhythm in Hz); with
the worker tasks that set up configurations and compute a configuration's points.

The boom's MuJoCo model is compiled once per process and boom and copied for each pose (compiling it was three
quarters of a pose's set-up; a copy of the compiled model is the same model, bit for bit).
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom.boomfile import Boom
from boompump.coupling.linear_response import pattern_generalised_forces
from boompump.errors import InputError, SimulationDiverged

from .spec import BAND_HZ, HEAD_STEP_M, N_MODES, Configuration
from .spectra import PumpSpectrum, head_nodes

_COMPILED: list = []  # [(boom, its compiled model)], the last boom's (this process)


def _model_for(boom: Boom) -> mujoco.MjModel:
    """A copy of the boom's compiled model: the boom is compiled once per process (compiling was three quarters of
    a pose's set-up) and each pose gets a pristine copy, the same model bit for bit. The boom is compared by value
    (a variant such as `Boom.with_structure_scaled` keeps the file's text but is another model)."""
    if not (_COMPILED and (_COMPILED[0][0] is boom or _COMPILED[0][0] == boom)):
        from boompump.boom.mjcf import build_model

        _COMPILED[:] = [(boom, build_model(boom))]
    return copy.copy(_COMPILED[0][1])


@dataclass(frozen=True)
class ConfigurationModel:
    """A configuration's linear model in the modal basis of its first-order form (all 2 nv modes: exact FRF)."""

    natural_frequencies_hz: np.ndarray
    head_m: float
    eigenvalues: np.ndarray  # (2nv,) λ
    inputs: np.ndarray  # (2nv, 3) modal participation of the three force patterns
    acceleration_outputs: np.ndarray  # (4, 2nv) tip-3 (x, z), tip-5 (x, z) velocity rows (× iω: acceleration)
    force_outputs: np.ndarray  # (ncyl, 2nv) cylinder force rows
    #: the monitored sections' fibre stresses (`boompump.coupling.section_response`), MPa: modal rows (2S, 2nv), the
    #: force patterns' feedthrough (2S, 3), top fibres then bottom; each row's detail category and γMf (2S,)
    stress_outputs: np.ndarray | None = None
    stress_feedthrough: np.ndarray | None = None
    stress_category_mpa: np.ndarray | None = None
    stress_gamma_mf: np.ndarray | None = None
    #: a spatial boom's tip-5 lateral velocity row (1, 2nv), along the turret's y axis (× iω: acceleration); None
    #: on a planar boom
    lateral_outputs: np.ndarray | None = None

    @functools.cached_property
    def outputs(self) -> np.ndarray:
        """The acceleration rows above the force rows, (4 + ncyl, 2nv)."""
        return np.vstack([self.acceleration_outputs, self.force_outputs])



def set_slew(physics, slew_rad: float) -> None:
    """Turn a spatial boom at rest in its equilibrium to the slew angle ``slew_rad`` (rad): `BoomPhysics.set_slew`."""
    physics.set_slew(slew_rad)


def configuration_model(boom: Boom, angles_deg, pump_params=None, slew_deg: float = 0.0) -> ConfigurationModel:
    """Equilibrium, linearisation and modal projection of one pose (the per-configuration set-up); a spatial
    boom's at the slew angle ``slew_deg`` (deg), its tip accelerations in the turret's frame: (x, z) in the boom's
    plane and, beside them, the lateral row along the turret's y axis."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.modal import linearize
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    physics = BoomPhysics(boom, angles_deg=list(angles_deg), model=_model_for(boom))
    if not boom.planar:
        set_slew(physics, math.radians(slew_deg))
    m, d = physics.model, physics.data
    nv = m.nv
    lin = linearize(physics)
    coupling = PipeCoupling(physics, pump_params if pump_params is not None else load_pump())
    g = pattern_generalised_forces(physics, coupling)  # (nv, 3)
    mujoco.mj_forward(m, d)
    jacp = np.zeros((3, nv))
    J = []
    lateral = None
    if boom.planar:
        for li in (min(2, boom.n_links - 1), boom.n_links - 1):
            mujoco.mj_jacSite(m, d, jacp, None, physics.tip_site(li + 1))
            J.append(jacp[[0, 2]].copy())
    else:  # the turret's heading h = (cos psi, sin psi, 0) and normal n = (-sin psi, cos psi, 0), as the sensors
        psi = physics.slew_angle_rad()
        c, s = math.cos(psi), math.sin(psi)
        for li in (min(2, boom.n_links - 1), boom.n_links - 1):
            mujoco.mj_jacSite(m, d, jacp, None, physics.tip_site(li + 1))
            J.append(np.vstack([c * jacp[0] + s * jacp[1], jacp[2]]))
        lateral = (-s * jacp[0] + c * jacp[1])[None]  # the last: tip 5
    J = np.vstack(J)
    # cylinder-force sensitivities to position and velocity, by central differences of the force sensors
    adr = [m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"cylinder{j}_force")]
           for j in physics.cylinder_joints]
    Fq, Fv = np.zeros((len(adr), nv)), np.zeros((len(adr), nv))
    for state, out in ((d.qpos, Fq), (d.qvel, Fv)):
        # (a velocity changes nothing of the position stage: it is kept, the same numbers as a full mj_forward)
        step = ((lambda: mujoco.mj_forward(m, d)) if state is d.qpos else
                (lambda: mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_POS, 0)))
        mujoco.mj_forward(m, d)
        for i in range(nv):
            x0 = state[i]
            h = 1e-6
            state[i] = x0 + h
            step()
            fp = d.sensordata[adr].copy()
            state[i] = x0 - h
            step()
            fm = d.sensordata[adr].copy()
            state[i] = x0
            out[:, i] = (fp - fm) / (2 * h)
    mujoco.mj_forward(m, d)
    Minv = np.linalg.inv(lin.M)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [-Minv @ lin.K, -Minv @ lin.R]])
    lam, V = np.linalg.eig(A)
    B = np.vstack([np.zeros((nv, 3)), Minv @ g])
    inputs = np.linalg.solve(V, B)
    # the damped natural frequencies as `boompump.boom.modal.modes_of` defines them (overdamped roots skipped,
    # lowest first), from these eigenvalues of the same matrix
    osc = lam[lam.imag > 1e-9]
    f_n = np.abs(osc[np.argsort(np.abs(osc))][:N_MODES]) / (2 * np.pi)
    stress = {}
    spots = boom.sections.hot_spots
    if spots:
        from boompump.coupling.section_response import section_outputs

        so = section_outputs(physics, coupling, lin)
        stress = {"stress_outputs": so.state_rows @ V / 1e6, "stress_feedthrough": so.feedthrough / 1e6,
                  "stress_category_mpa": np.tile([h.detail_category_mpa for h in spots], 2).astype(float),
                  "stress_gamma_mf": np.tile([h.gamma_mf for h in spots], 2).astype(float)}
    if lateral is not None:
        stress["lateral_outputs"] = lateral @ V[nv:]
    return ConfigurationModel(f_n, coupling.head_m(), lam, inputs, J @ V[nv:], Fq @ V[:nv] + Fv @ V[nv:], **stress)


def time_grid(spectrum: PumpSpectrum, samples: int = 256) -> np.ndarray:
    """exp(1j ω_n t_s) over one stroke period, (N, samples): with ω_n = n ω_1 and t_s = s T / samples, exactly
    exp(2πi n s / samples), whatever the rhythm (one shared, read-only array per N and samples)."""
    return _harmonic_grid(len(spectrum.omega_rad_s), samples)


@functools.cache
def _harmonic_grid(n: int, samples: int) -> np.ndarray:
    ns = np.outer(np.arange(1, n + 1), np.arange(samples)) % samples  # exact integers: no phase rounding
    E = np.exp(2j * np.pi * ns / samples)
    E.setflags(write=False)
    return E


def linear_point(model: ConfigurationModel, spectrum: PumpSpectrum, E: np.ndarray | None = None) -> dict:
    """The steady response at one (configuration, frequency): modal superposition over all harmonics."""
    return _responses(model, spectrum.omega_rad_s[None], spectrum.coefficients[None],
                      np.array([spectrum.stroke_frequency_hz]), E)[0]


def _responses(model: ConfigurationModel, W: np.ndarray, C: np.ndarray, rhythm: np.ndarray,
               E: np.ndarray | None = None) -> list[dict]:
    """The steady responses to F spectra at once: harmonics W (F, N) rad/s, coefficients C (F, 3, N), stroke
    rhythms (F,) Hz. Each point's arithmetic is that of the point alone (elementwise operations, one matrix
    product per point, reductions along the last axis only), so its numbers do not depend on the points computed
    with it."""
    jw = 1j * W[:, None, :]  # (F, 1, N)
    Z = (model.inputs @ C) / (jw - model.eigenvalues[:, None])  # (F, 2nv, N) modal amplitudes
    Y = model.outputs @ Z  # (F, 4 + ncyl, N): tip velocities, cylinder forces
    Y[:, :4] *= jw  # tip accelerations
    if E is None:
        E = _harmonic_grid(W.shape[1], 256)
    # over one stroke period: Re(Y E) = [Re Y, Im Y] [Re E; -Im E], one real product per point
    y_t = np.concatenate((Y.real, Y.imag), axis=-1) @ _stacked_grid(E)  # (F, 4 + ncyl, samples)
    p = np.abs(Y[:, :4]) ** 2
    n = len(W)
    rms3 = np.sqrt(0.5 * p[:, :2].reshape(n, -1).sum(axis=-1))
    rms5 = np.sqrt(0.5 * p[:, 2:].reshape(n, -1).sum(axis=-1))
    gain = 1.0 / (1.0 + (W / (2 * np.pi * BAND_HZ)) ** 8)  # the zero-phase Butterworth's |H|^2 (time_engine)
    band5 = np.sqrt(0.5 * (p[:, 2:] * (gain * gain)[:, None, :]).reshape(n, -1).sum(axis=-1))
    x = y_t[:, :4] * y_t[:, :4]
    peak3 = np.sqrt((x[:, 0] + x[:, 1]).max(axis=-1))
    peak5 = np.sqrt((x[:, 2] + x[:, 3]).max(axis=-1))
    f_t = y_t[:, 4:]
    force = (0.5 * (f_t.max(axis=-1) - f_t.min(axis=-1))).max(axis=-1)
    out = [{"tip5_acceleration_rms": a, "tip5_acceleration_peak": b, "tip5_acceleration_rms_lowpass": g,
            "tip3_acceleration_rms": c, "tip3_acceleration_peak": d, "max_cylinder_force_amplitude": e,
            "stroke_frequency_measured": f}
           for a, b, g, c, d, e, f in zip(rms5.tolist(), peak5.tolist(), band5.tolist(), rms3.tolist(), peak3.tolist(),
                                          force.tolist(), np.asarray(rhythm, dtype=float).tolist())]
    for r, extra in zip(out, _section_fatigue(model, Z, C, rhythm)):
        r.update(extra)
    if model.lateral_outputs is not None:  # a spatial boom: the tip's lateral acceleration, the same filter
        pl = np.abs(jw[:, 0] * (model.lateral_outputs @ Z)[:, 0]) ** 2  # (F, N)
        lat = np.sqrt(0.5 * pl.sum(axis=-1))
        lat_band = np.sqrt(0.5 * (pl * (gain * gain)).sum(axis=-1))
        for r, a, b in zip(out, lat.tolist(), lat_band.tolist()):
            r["tip5_lateral_acceleration_rms"] = a
            r["tip5_lateral_acceleration_rms_lowpass"] = b
    return out


STRESS_SAMPLES = 128  # samples of a stroke period for the sections' rainflow counting (30 harmonics: 4 per shortest)


def _section_fatigue(model: ConfigurationModel, Z: np.ndarray, C: np.ndarray, rhythm) -> list[dict]:
    """Per point: the sections' stress ranges and damage per hour from their periodic stress over one stroke period
    (the harmonics superposed on ``STRESS_SAMPLES`` instants, counted exactly by `boompump.fatigue.assess_periodic_many`;
    the more damaged of each section's two fibres). A fibre whose whole range (peak to peak over the period, which
    bounds every counted cycle's range) times γMf lies below its curve's cut-off (L_RATIO D_RATIO ΔσC, where
    `assess_periodic_many` gives a cycle infinite endurance) has no damage: it is not counted (the same numbers: its
    damage is 0 either way, the others' sums are their own), which leaves ~1 fibre in 8 to the rainflow counting."""
    n = Z.shape[0]
    if model.stress_outputs is None:
        return [{"section_stress_range": [], "section_damage_per_hour": [], "max_damage_per_hour": 0.0}] * n
    from boompump.fatigue import D_RATIO, L_RATIO, assess_periodic_many

    Ys = model.stress_outputs @ Z + model.stress_feedthrough @ C  # (F, 2S, N) harmonic amplitudes, MPa
    E = _stacked_harmonic_grid(Ys.shape[-1], STRESS_SAMPLES)
    s_t = np.concatenate((Ys.real, Ys.imag), axis=-1) @ E  # (F, 2S, samples): the dynamic stress over a period
    rows = s_t.shape[1]
    flat = s_t.reshape(n * rows, -1)
    period = np.repeat(1.0 / np.asarray(rhythm, dtype=float), rows)
    cat, gam = np.tile(model.stress_category_mpa, n), np.tile(model.stress_gamma_mf, n)
    ptp = np.ptp(flat, axis=-1)
    live = ~(gam * ptp < L_RATIO * (D_RATIO * cat))  # (a NaN row is counted: the check there says what is wrong)
    damage = np.zeros(n * rows)
    if live.any():
        damage[live] = assess_periodic_many(flat[live], period[live], cat[live], gam[live]).damage_per_hour
    half = rows // 2
    dmg = damage.reshape(n, 2, half).max(axis=1)
    rng = ptp.reshape(n, 2, half).max(axis=1)
    return [{"section_stress_range": r.tolist(), "section_damage_per_hour": d.tolist(),
             "max_damage_per_hour": float(d.max())} for r, d in zip(rng, dmg)]


def _stacked_grid(E: np.ndarray) -> np.ndarray:
    """[Re E; -Im E], (2N, samples) (cached for the shared harmonic grid)."""
    if E is _harmonic_grid(E.shape[0], E.shape[1]):
        return _stacked_harmonic_grid(E.shape[0], E.shape[1])
    return np.vstack([E.real, -E.imag])


@functools.cache
def _stacked_harmonic_grid(n: int, samples: int) -> np.ndarray:
    E = _harmonic_grid(n, samples)
    S = np.ascontiguousarray(np.vstack([E.real, -E.imag]))
    S.setflags(write=False)
    return S


def pump_parameters_for(boom: Boom, pump_file: str | None = None):
    """`spectra.pump_parameters` of this boom, on the shared compiled model (the same numbers)."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    return PipeCoupling(BoomPhysics(boom, model=_model_for(boom)), load_pump(pump_file)).pump_params


def _model_task(boom: Boom, confs: list[Configuration], pump_params) -> list:
    """Worker task: the linear models of configurations, each a `ConfigurationModel` or its error (one line)."""
    out = []
    for conf in confs:
        try:
            out.append(configuration_model(boom, conf.angles_deg, pump_params, conf.slew_deg))
        except (InputError, SimulationDiverged) as exc:
            out.append(str(exc))
    return out


def _points_task(model: ConfigurationModel, tables: list) -> list[dict]:
    """Worker task: one configuration's points, one per spectrum table (head node -> `PumpSpectrum`; a string: the
    error of that frequency's pump run), all at once; each interpolated to the pose's head as
    `interpolate_spectrum` does (elementwise: the same numbers)."""
    out: list[dict | None] = [{"error": t} if isinstance(t, str) else None for t in tables]
    good = [t for t in tables if not isinstance(t, str)]
    if good:
        lo, hi = head_nodes(model.head_m)
        u = (model.head_m - lo) / HEAD_STEP_M
        a, b = [t[lo] for t in good], [t[hi] for t in good]
        W = (1 - u) * np.array([s.omega_rad_s for s in a]) + u * np.array([s.omega_rad_s for s in b])
        C = (1 - u) * np.array([s.coefficients for s in a]) + u * np.array([s.coefficients for s in b])
        rhythm = (1 - u) * np.array([s.stroke_frequency_hz for s in a]) + u * np.array([s.stroke_frequency_hz
                                                                                       for s in b])
        nat = model.natural_frequencies_hz.tolist()
        done = iter(_responses(model, W, C, rhythm))
        for i, r in enumerate(out):
            if r is None:
                r = next(done)
                r["natural_frequencies_hz"] = list(nat)
                out[i] = r
    return out


def warm_up() -> None:
    """A linear-engine worker's start, once per process: the imports and the compiled kernels (the pipe coupling's
    and the pump's from numba's cache, the pump-run loop compiled); nothing left to do in a warm (forked) one."""
    from boompump.coupling import pipe_forces
    from boompump.pump.config import load_pump
    from boompump.pump.model import Pump

    from .spectra import _pump_signals

    pipe_forces._warm_up()
    _pump_signals(Pump(load_pump()), 0.0, 0.01, 0)
