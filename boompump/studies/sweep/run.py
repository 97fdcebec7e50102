"""Sweeps of the pump's stroke frequency against the boom's configuration: where does pumping drive the boom into
resonance, and how hard?

The grid is configurations (named poses, or a one-parameter family such as ``reach:0:1:9``, m-fold → long-span)
× stroke frequencies (``START:STOP:STEP``, each reachable by the pump). Every point gives the tip acceleration RMS
and peak of links 3 and 5 (m/s², magnitude of the world-frame (x, z) acceleration, the steady state only), the
largest cylinder force amplitude (N, half the peak-to-peak of the dynamic force, over all cylinders) and the
configuration's natural frequencies. Two engines:

``linear`` (fast)
    The linear engine of `boompump.coupling.linear_response`, factored for a grid. With ``hydrostatic=False`` the pipe forces
    on a fixed path are, exactly, a sum of three pump signals times three geometric force patterns
    (`boompump.pump.pipeline`): segment j carries A f(t) d_j, bend i carries A (t_i-1 − t_i)(p'(t) − g(t) s_i), with
    f the friction gradient, p' = P_in − ρ g h + ρ v² the dynamic inlet pressure plus momentum flux, g = f + ρ a the
    pressure gradient, d_j the segment vectors, t the unit tangents and s_i the arc length. So:

    * per frequency (once): the pump runs alone against a head; the harmonics of (f, p', g) on its measured stroke
      rhythm are `PumpSpectrum`;
    * per configuration (once): equilibrium, M R K (`boompump.boom.modal.linearize`), the three patterns mapped to
      generalised forces through the point Jacobians, the tip Jacobians and the cylinder-force sensitivities,
      all projected on the (complete) modal basis of the first-order system: `ConfigurationModel`;
    * per point: a modal superposition over all modes for all harmonics at once (a few small matrix products).

    Approximation (the only one beyond `harmonic_response`'s): the pump's dynamic signals depend on the static head
    it pumps against (by ~10 % between 3 m and 42 m), so per frequency the spectra are computed on a grid of heads
    ``HEAD_STEP_M`` apart (only the nodes that bracket a configuration's head) and interpolated linearly in head;
    with 10 m nodes this stays within 2 % of the spectrum at the exact head (tests/test_sweep.py).

``time`` (ground truth)
    The full nonlinear co-simulation (`boompump.cosim.simulation`) of steady pumping for ``duration_s`` (default 110 s: the
    start transient has decayed), with the steady values over the last ``STEADY_WINDOW_S`` seconds.

`run_sweep` runs the points on a process pool (or a Dask cluster), persists every finished point at once in
``DIR/points/`` (one JSON file each, written atomically, named by a hash of what defines the point), so a rerun
with the same arguments recomputes none of the finished points; a failed point is recorded with its error.
`write_sweep` writes the labelled grid (netCDF) and the plots.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from boompump.boom.boomfile import Boom, check_angles, load_boom, resolve_boom_path
from boompump.coupling.linear_response import pattern_generalised_forces
from boompump.errors import InputError, SimulationDiverged
from boompump.io import atomic_netcdf, read_netcdf
from boompump.progress import ProgressBar

HEAD_STEP_M = 10.0  # spacing of the heads at which the linear engine computes the pump spectra, m
STEADY_WINDOW_S = 40.0  # the time engine's steady window: the last 40 s
N_HARMONICS = 30
N_MODES = 5  # natural frequencies reported per configuration
QUANTITIES = {  # name -> (units, long name)
    "tip5_acceleration_rms": ("m s-2", "RMS of the tip-5 acceleration magnitude, steady state"),
    "tip5_acceleration_peak": ("m s-2", "peak of the tip-5 acceleration magnitude, steady state"),
    "tip3_acceleration_rms": ("m s-2", "RMS of the tip-3 acceleration magnitude, steady state"),
    "tip3_acceleration_peak": ("m s-2", "peak of the tip-3 acceleration magnitude, steady state"),
    "max_cylinder_force_amplitude": ("N", "largest cylinder force amplitude (half peak-to-peak), all cylinders"),
    "stroke_frequency_measured": ("Hz", "the pump's actual stroke rhythm at this point"),
}


# ------------------------------------------------------------------------------------------------ the grid
@dataclass(frozen=True)
class Configuration:
    label: str  # "long-span", or "reach=0.250"
    angles_deg: tuple[float, ...]
    parameter: float | None = None  # the family's parameter value


@dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep's results (validated)."""

    boom_path: str
    configurations: tuple[Configuration, ...]
    frequencies_hz: tuple[float, ...]
    engine: str = "linear"
    duration_s: float = 110.0
    family: str | None = None  # "reach" or a joint name, when the configurations are a family
    boom_source: str = field(default="", repr=False)
    pump_file: str | None = None  # pump parameter file (absolute path); None: pump/defaults.toml
    pump_source: str = field(default="", repr=False)  # its text (part of every point's hash)

    @property
    def n_points(self) -> int:
        return len(self.configurations) * len(self.frequencies_hz)

    def point_key(self, ci: int, fi: int) -> str:
        """Hash of what defines point (ci, fi): the boom file, the pump file (its content), the pose, the frequency,
        the engine (and duration). Without a pump file the hash is the one of the sweeps before pump files."""
        c = self.configurations[ci]
        spec = {"boom": hashlib.sha256(self.boom_source.encode()).hexdigest(), "angles_deg": list(c.angles_deg),
                "frequency_hz": self.frequencies_hz[fi], "engine": self.engine,
                "duration_s": self.duration_s if self.engine == "time" else None, "n_harmonics": N_HARMONICS,
                "head_step_m": HEAD_STEP_M if self.engine == "linear" else None}
        if self.pump_file is not None:
            spec["pump"] = hashlib.sha256(self.pump_source.encode()).hexdigest()
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def _numbers(text: str, option: str, n: int, form: str) -> list[float]:
    parts = text.split(":")
    if len(parts) != n:
        raise InputError(f"{option}: expected {form}, got {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{option}: expected {form} (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"{option}: numbers must be finite, got {text!r}")
    return vals


def parse_frequencies(text: str, max_hz: float, hint: str = "") -> tuple[float, ...]:
    """``START:STOP:STEP`` (Hz, STOP included) -> frequencies, each positive and at most the pump's maximum."""
    start, stop, step = _numbers(text, "--frequencies", 3, "START:STOP:STEP in Hz")
    if start <= 0 or stop < start or step <= 0:
        raise InputError(f"--frequencies: need 0 < START <= STOP and STEP > 0, got {text!r}")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > 100_000:
        raise InputError(f"--frequencies: {n} frequencies is too many (at most 100000)")
    f = tuple(round(start + i * step, 9) for i in range(n))
    if f[-1] > max_hz * (1 + 1e-12):
        raise InputError(f"--frequencies: {f[-1]:g} Hz is beyond the pump's maximum stroke frequency {max_hz:.3f} Hz"
                         + hint)
    return f


def named_configurations(boom: Boom, text: str) -> tuple[Configuration, ...]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise InputError("--configs: give at least one configuration name")
    out = []
    for name in names:
        if name not in boom.configurations:
            raise InputError(f"--configs: unknown configuration {name!r}; known: {', '.join(sorted(boom.configurations))}")
        out.append(Configuration(name, tuple(float(a) for a in np.degrees(boom.configurations[name]))))
    if len(set(names)) != len(names):
        raise InputError("--configs: a configuration is listed twice")
    return tuple(out)


def family_configurations(boom: Boom, text: str) -> tuple[str, tuple[Configuration, ...]]:
    """``NAME:START:STOP:N``: ``reach`` (0 = m-fold .. 1 = long-span, joint angles interpolated) or a joint name
    (``joint0``; that joint from START to STOP deg within its limits, the others as in the default configuration)."""
    name, _, rest = text.partition(":")
    start, stop, n = _numbers(rest, "--family", 3, "NAME:START:STOP:N")
    if n != int(n) or not 2 <= n <= 10_000:
        raise InputError(f"--family: N must be an integer from 2 to 10000, got {n:g}")
    values = np.linspace(start, stop, int(n))
    joints = [j.name for j in boom.joints]
    out = []
    if name == "reach":
        if "m-fold" not in boom.configurations or "long-span" not in boom.configurations:
            raise InputError("--family reach: the boom needs configurations m-fold and long-span")
        if not (0.0 <= min(start, stop) and max(start, stop) <= 1.0):
            raise InputError(f"--family reach: START and STOP must be within [0, 1] (m-fold to long-span), got {rest!r}")
        q0, q1 = np.asarray(boom.configurations["m-fold"]), np.asarray(boom.configurations["long-span"])
        for v in values:
            q = q0 + v * (q1 - q0)
            out.append(Configuration(f"reach={v:.4g}", tuple(float(a) for a in np.degrees(q)), float(v)))
    elif name in joints:
        j = joints.index(name)
        joint = boom.joints[j]
        if joint.cylinder is None:
            raise InputError(f"--family {name}: this joint is clamped (no cylinder); vary a joint with a cylinder")
        lo, hi = np.degrees(joint.limits_rad)
        if min(start, stop) < lo - 1e-9 or max(start, stop) > hi + 1e-9:
            raise InputError(f"--family {name}: {start:g}..{stop:g} deg is outside its limits [{lo:.1f}, {hi:.1f}] deg")
        base = np.degrees(boom.angles())
        for v in values:
            q = base.copy()
            q[j] = v
            out.append(Configuration(f"{name}={v:.4g}", tuple(float(a) for a in q), float(v)))
    else:
        raise InputError(f"--family: unknown parameter {name!r}; use reach or a joint name ({', '.join(joints)})")
    for c in out:
        check_angles(boom, np.radians(c.angles_deg), f"--family {c.label}")
    return name, tuple(out)


def make_spec(boom_path=None, configs: str | None = None, family: str | None = None, frequencies: str = "0.2:0.5:0.01",
              engine: str = "linear", duration_s: float | None = None, pump_file: str | None = None) -> SweepSpec:
    """Validate a sweep's inputs (the command line's), one `InputError` line per problem. ``pump_file`` (--pump):
    a pump parameter file or a shipped name (high-output); its maximum stroke frequency bounds the frequencies."""
    from boompump.pump import config as pump_config
    from boompump.pump import oil_side
    from boompump.cosim.scenario import resolve_pump_file

    if engine not in ("linear", "time"):
        raise InputError(f"--engine: must be linear or time, got {engine!r}")
    if (configs is None) == (family is None):
        raise InputError("--configs/--family: give exactly one of them")
    path = resolve_boom_path(boom_path)
    boom = load_boom(path)
    if configs is not None:
        fam, confs = None, named_configurations(boom, configs)
    else:
        fam, confs = family_configurations(boom, family)
    pump_source = ""
    if pump_file is not None:
        pump_file = resolve_pump_file(pump_file, "--pump")
        pump_source = Path(pump_file).read_text(encoding="utf-8")
    hint = " (--pump FILE: a pump with a higher rating, e.g. --pump high-output)" if pump_file is None else ""
    freqs = parse_frequencies(frequencies, oil_side.max_stroke_frequency_hz(pump_config.load_pump(pump_file)), hint)
    if duration_s is None:
        duration_s = 110.0
    if not (math.isfinite(duration_s) and STEADY_WINDOW_S + 20.0 <= duration_s <= 3600.0):
        raise InputError(f"--duration: must be from {STEADY_WINDOW_S + 20:g} to 3600 s (the steady window is the last "
                         f"{STEADY_WINDOW_S:g} s), got {duration_s:g}")
    return SweepSpec(str(path), confs, freqs, engine, float(duration_s), fam, boom.source, pump_file, pump_source)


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

    params = pump_params if pump_params is not None else _pump_params()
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


def _pump_params(boom_path=None, pump_file: str | None = None):
    """The pump's parameters (pump/defaults.toml, or the pump file's overrides of them) with the pipeline length of
    the boom's path (the same for every pose)."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    return PipeCoupling(BoomPhysics(load_boom(boom_path)), load_pump(pump_file)).pump_params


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
        mujoco.mj_jacSite(m, d, jacp, None, physics._tip_sites[li])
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


def _time_grid(spectrum: PumpSpectrum, samples: int = 256) -> np.ndarray:
    t = np.arange(samples) * (2 * np.pi / spectrum.omega_rad_s[0]) / samples
    return np.exp(1j * np.outer(spectrum.omega_rad_s, t))  # (N, samples)


def linear_point(model: ConfigurationModel, spectrum: PumpSpectrum, E: np.ndarray | None = None) -> dict:
    """The steady response at one (configuration, frequency): modal superposition over all harmonics."""
    w = spectrum.omega_rad_s
    Z = (model.inputs @ spectrum.coefficients) / (1j * w[None, :] - model.eigenvalues[:, None])  # (2nv, N)
    acc = (model.acceleration_outputs @ Z) * (1j * w)  # (4, N) complex amplitudes
    frc = model.force_outputs @ Z
    if E is None:
        E = _time_grid(spectrum)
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


# ------------------------------------------------------------------------------------------------ time engine
def time_point(boom_path: str, conf: Configuration, frequency_hz: float, duration_s: float,
               pump_file: str | None = None) -> dict:
    """Worker task of the time engine: the full co-simulation of steady pumping at one point (with the pump of
    ``pump_file``, None: the defaults)."""
    from boompump.cosim.analysis import stroke_frequency_hz
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import pumping_scenario

    try:
        sc = replace(pumping_scenario(None, frequency_hz, duration_s), config=None, angles_deg=tuple(conf.angles_deg),
                     boom=boom_path, pump_file=pump_file)
        res = CoSimulation(sc).run(progress=False)
    except (InputError, SimulationDiverged) as exc:
        return {"error": str(exc)}
    if res.status == "interrupted":  # Ctrl-C: not a result of the point; never persist it as one
        raise KeyboardInterrupt
    if res.status != "complete":
        return {"error": res.status}
    w = res.time_s >= res.time_s[-1] - STEADY_WINDOW_S
    out = {}
    for which in ("tip5", "tip3"):
        a = res.signals[f"{which}_acceleration"][w]
        mag = np.hypot(a[:, 0], a[:, 1])
        out[f"{which}_acceleration_rms"] = float(np.sqrt(np.mean(mag**2)))
        out[f"{which}_acceleration_peak"] = float(mag.max())
    f = res.signals["cylinder_force"][w]
    out = {"tip5_acceleration_rms": out["tip5_acceleration_rms"], "tip5_acceleration_peak": out["tip5_acceleration_peak"],
           "tip3_acceleration_rms": out["tip3_acceleration_rms"], "tip3_acceleration_peak": out["tip3_acceleration_peak"],
           "max_cylinder_force_amplitude": float((0.5 * (f.max(axis=0) - f.min(axis=0))).max()),
           "stroke_frequency_measured": stroke_frequency_hz(res, float(res.time_s[-1] - STEADY_WINDOW_S)),
           "natural_frequencies_hz": list(res.natural_frequencies_hz)}
    return out


def _time_task(boom_path, conf, frequency_hz, duration_s, pump_file=None):
    return [time_point(boom_path, conf, frequency_hz, duration_s, pump_file)]


def _spectrum_task(boom_path: str, frequency_hz: float, head_m: float, pump_file: str | None = None) -> PumpSpectrum:
    return pump_spectrum(frequency_hz, head_m, pump_params=_pump_params(boom_path, pump_file))


# ------------------------------------------------------------------------------------------------ running
def _point_path(out_dir: Path, spec: SweepSpec, ci: int, fi: int) -> Path:
    return out_dir / "points" / f"c{ci:04d}-f{fi:05d}-{spec.point_key(ci, fi)}.json"


def _load_point(path: Path, key: str) -> dict | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("key") == key else None


@dataclass
class SweepResults:
    spec: SweepSpec
    values: dict[str, np.ndarray]  # quantity -> (n_config, n_freq), NaN where a point failed
    natural_frequencies_hz: np.ndarray  # (n_config, N_MODES)
    errors: dict[tuple[int, int], str]
    computed: int  # points computed in this run (the others were loaded)
    wall_time_s: float


def run_sweep(spec: SweepSpec, out_dir, workers: int | None = None, scheduler: str | None = None,
              progress: bool = False) -> SweepResults:
    """Compute the missing points of ``spec`` (persisting each in ``out_dir/points/``) and assemble the grid from
    the point files: a rerun with the same spec recomputes nothing and returns the same grid."""
    from boompump.io import atomic_write_text

    out_dir = Path(out_dir)
    (out_dir / "points").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    nc, nf = len(spec.configurations), len(spec.frequencies_hz)
    records: dict[tuple[int, int], dict] = {}
    missing: dict[int, list[int]] = {}
    for ci in range(nc):
        for fi in range(nf):
            rec = _load_point(_point_path(out_dir, spec, ci, fi), spec.point_key(ci, fi))
            if rec is None:
                missing.setdefault(ci, []).append(fi)
            else:
                records[ci, fi] = rec
    total = spec.n_points
    bar = ProgressBar(total, progress, lambda done, rate, eta: f"{int(done)}/{total} points  {rate:7.1f} points/s  "
                                                               f"ETA {eta:6.1f} s", start=len(records))
    computed = 0

    def store(ci: int, fis: list[int], recs: list[dict]) -> None:
        nonlocal computed
        for fi, r in zip(fis, recs):
            r = {"key": spec.point_key(ci, fi), "configuration": spec.configurations[ci].label,
                 "frequency_hz": spec.frequencies_hz[fi], "engine": spec.engine, **r}
            atomic_write_text(_point_path(out_dir, spec, ci, fi), json.dumps(r, indent=1))
            records[ci, fi] = json.loads(json.dumps(r))  # exactly what a rerun reads back
            computed += 1
        bar.update(bar.done + len(fis))

    tasks = []  # (ci, fis, function, args)
    if missing and spec.engine == "linear":
        boom = load_boom(spec.boom_path)
        nodes = sorted({n for ci in missing
                        for n in head_nodes(pipe_head_m(boom, spec.configurations[ci].angles_deg, spec.pump_file))})
        freq_needed = sorted({fi for fis in missing.values() for fi in fis})
        jobs = [(fi, h) for fi in freq_needed for h in nodes]
        got = _map(_spectrum_task, [(spec.boom_path, spec.frequencies_hz[fi], h, spec.pump_file) for fi, h in jobs],
                   workers, scheduler)
        tables: dict[int, dict[float, PumpSpectrum]] = {}
        for (fi, h), sp in zip(jobs, got):
            tables.setdefault(fi, {})[h] = sp
        for ci, fis in missing.items():
            tasks.append((ci, fis, _linear_row, (spec.boom_path, spec.configurations[ci], [tables[f] for f in fis], fis,
                                                  spec.pump_file)))
    else:
        for ci, fis in missing.items():
            for fi in fis:
                tasks.append((ci, [fi], _time_task, (spec.boom_path, spec.configurations[ci], spec.frequencies_hz[fi],
                                                      spec.duration_s, spec.pump_file)))
    try:
        for (ci, fis, _, _), recs in _imap(tasks, workers, scheduler):
            store(ci, fis, recs)
    finally:
        bar.close()
    values = {q: np.full((nc, nf), np.nan) for q in QUANTITIES}
    fn = np.full((nc, N_MODES), np.nan)
    errors = {}
    for (ci, fi), r in sorted(records.items()):
        if "error" in r:
            errors[ci, fi] = r["error"]
            continue
        for q in QUANTITIES:
            values[q][ci, fi] = r[q]
        nat = r.get("natural_frequencies_hz") or []
        if nat and np.isnan(fn[ci]).all():
            fn[ci, : min(len(nat), N_MODES)] = nat[:N_MODES]
    return SweepResults(spec, values, fn, errors, computed, time.perf_counter() - t0)


def _workers(workers: int | None) -> int:
    return max(1, int(workers)) if workers else (os.cpu_count() or 1)


def _map(fn, arg_list, workers, scheduler) -> list:
    tasks = [(i, [i], fn, args) for i, args in enumerate(arg_list)]
    out = {}
    for (i, _, _, _), r in _imap(tasks, workers, scheduler):
        out[i] = r
    return [out[i] for i in range(len(arg_list))]


_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _imap(tasks, workers, scheduler):
    """Yield (task, result) as tasks finish: inline (one worker), a process pool, or a Dask cluster."""
    if not tasks:
        return
    if scheduler is not None:
        yield from _imap_dask(tasks, scheduler)
        return
    n = min(_workers(workers), len(tasks))
    if n == 1:
        for task in tasks:
            yield task, task[2](*task[3])
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # One BLAS thread per worker: with the default (a thread per core) two workers on two cores oversubscribe
    # and the time engine scaled 1.3x instead of 1.8x from 1 to 2 workers. The variables are read when a fresh
    # interpreter loads OpenBLAS, hence spawned (not forked) workers; the parent's environment is restored.
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    os.environ.update({k: "1" for k in _BLAS_THREADS})
    try:
        pool = ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"))
        futures = {pool.submit(t[2], *t[3]): t for t in tasks}
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with pool:
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _imap_dask(tasks, scheduler):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler: dask.distributed is not installed (pip install 'boompump[cluster]')") from None
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler: cannot connect to {scheduler!r}: {exc}") from None
    try:
        futures = {client.submit(t[2], *t[3], pure=False): t for t in tasks}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()


# ------------------------------------------------------------------------------------------------ results on disk
def safe_band(results: SweepResults, threshold_m_s2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per configuration: the mask of frequencies whose tip-5 acceleration RMS stays under the threshold, and the
    widest contiguous safe band (low, high Hz; NaN when no frequency is safe)."""
    a = results.values["tip5_acceleration_rms"]
    safe = np.isfinite(a) & (a < threshold_m_s2)
    f = np.asarray(results.spec.frequencies_hz)
    lo, hi = np.full(len(a), np.nan), np.full(len(a), np.nan)
    for ci, row in enumerate(safe):
        best, start = (0, None), None
        for fi, ok in enumerate(list(row) + [False]):
            if ok and start is None:
                start = fi
            elif not ok and start is not None:
                if fi - start > best[0]:
                    best = (fi - start, start)
                start = None
        if best[1] is not None:
            lo[ci], hi[ci] = f[best[1]], f[best[1] + best[0] - 1]
    return safe, lo, hi


def write_netcdf(results: SweepResults, path, threshold_m_s2: float) -> None:
    """The labelled grid (configuration × frequency), self-describing: units, long names, the inputs as attributes."""
    import dataclasses

    from boompump._version import __version__
    from boompump.pump import oil_side

    spec = results.spec
    nc_, nf = len(spec.configurations), len(spec.frequencies_hz)
    safe, lo, hi = safe_band(results, threshold_m_s2)
    with atomic_netcdf(path) as nc:
        nc.title = f"boompump sweep: stroke frequency x configuration ({spec.engine} engine)"
        nc.source = f"boompump {__version__}"
        nc.engine = spec.engine
        nc.boom_file = spec.boom_path
        nc.boom_toml = spec.boom_source
        params = _pump_params(spec.boom_path, spec.pump_file)
        nc.pump_file = spec.pump_file or ""
        # the pump file's overrides ("": pump/defaults.toml as shipped); classic netCDF text is ASCII: other
        # characters as \\u escapes
        nc.pump_toml = spec.pump_source.encode("ascii", "backslashreplace").decode("ascii")
        nc.pump_parameters = json.dumps(dataclasses.asdict(params))  # every parameter used (SI; pipeline: the boom's)
        nc.max_stroke_frequency_hz = np.float64(oil_side.max_stroke_frequency_hz(params))
        nc.family = spec.family or ""
        nc.duration_s = spec.duration_s if spec.engine == "time" else np.nan
        nc.steady_window_s = STEADY_WINDOW_S if spec.engine == "time" else np.nan
        nc.n_harmonics = N_HARMONICS
        nc.head_step_m = HEAD_STEP_M
        nc.threshold_m_s2 = float(threshold_m_s2)
        nc.failed_points = json.dumps({f"{spec.configurations[c].label}@{spec.frequencies_hz[f]:g}": e
                                       for (c, f), e in results.errors.items()})
        nc.conventions = "tip accelerations: magnitude of the world-frame (x, z) acceleration, gravity removed; SI units"
        width = max(len(c.label) for c in spec.configurations)
        nc.createDimension("configuration", nc_)
        nc.createDimension("frequency", nf)
        nc.createDimension("joint", len(spec.configurations[0].angles_deg))
        nc.createDimension("mode", N_MODES)
        nc.createDimension("label_length", width)
        v = nc.createVariable("frequency", "f8", ("frequency",))
        v[:] = spec.frequencies_hz
        v.units, v.long_name = "Hz", "stroke frequency asked of the pump"
        v = nc.createVariable("configuration_label", "c", ("configuration", "label_length"))
        v[:] = np.array([list(c.label.ljust(width)) for c in spec.configurations], dtype="S1")
        v.long_name = "configuration name (or family parameter=value)"
        if spec.family:
            v = nc.createVariable("configuration_parameter", "f8", ("configuration",))
            v[:] = [c.parameter for c in spec.configurations]
            v.units = "1" if spec.family == "reach" else "deg"
            v.long_name = f"family parameter {spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else "")
        v = nc.createVariable("joint_angle", "f8", ("configuration", "joint"))
        v[:] = [c.angles_deg for c in spec.configurations]
        v.units, v.long_name = "deg", "main joint angles of the configuration"
        v = nc.createVariable("natural_frequency", "f8", ("configuration", "mode"))
        v[:] = results.natural_frequencies_hz
        v.units, v.long_name = "Hz", "damped natural frequencies of the configuration, lowest first"
        for q, (units, long_name) in QUANTITIES.items():
            v = nc.createVariable(q, "f8", ("configuration", "frequency"))
            v[:] = results.values[q]
            v.units, v.long_name = units, long_name
            v.missing_value = np.nan
        v = nc.createVariable("point_ok", "i1", ("configuration", "frequency"))
        v[:] = np.isfinite(results.values["tip5_acceleration_rms"]).astype("i1")
        v.long_name = "1: computed, 0: failed (see the failed_points attribute)"
        v = nc.createVariable("safe", "i1", ("configuration", "frequency"))
        v[:] = safe.astype("i1")
        v.long_name = "1: tip-5 acceleration RMS below threshold_m_s2"
        for name, arr, what in (("safe_band_low", lo, "lower"), ("safe_band_high", hi, "upper")):
            v = nc.createVariable(name, "f8", ("configuration",))
            v[:] = arr
            v.units, v.long_name = "Hz", f"{what} end of the widest contiguous safe stroke-frequency band"


def read_sweep(path) -> dict:
    """A sweep file back as {name: array, 'attrs': {...}, 'units': {...}, 'labels': [...]} (copies)."""
    out = read_netcdf(path)
    out["labels"] = [b"".join(row).decode().strip() for row in out.pop("configuration_label")]
    return out


def plot_resonance_map(results: SweepResults, path, threshold_m_s2: float, quantity: str = "tip5_acceleration_rms",
                       harmonics: int = 4, modes_drawn: int = 3) -> None:
    """Heat map of the response over stroke frequency and configuration, with the Campbell curves: the stroke
    frequencies at which harmonic n of the pump's rhythm meets natural frequency k (f = f_k / n)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from boompump.io import atomic_save_figure

    spec = results.spec
    f = np.asarray(spec.frequencies_hz)
    z = results.values[quantity]
    nc_ = len(spec.configurations)
    y = np.array([c.parameter for c in spec.configurations]) if spec.family else np.arange(nc_, dtype=float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 0.9 + max(3.0, 0.45 * nc_ if not spec.family else 4.5)),
                                 gridspec_kw={"width_ratios": [3, 1.2]}, sharey=True)
    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size else None
    mesh = ax.pcolormesh(_edges(f), _edges(y), np.ma.masked_invalid(z), norm=norm, cmap="magma", shading="flat")
    fig.colorbar(mesh, ax=bx, label=f"{quantity.replace('_', ' ')} ({QUANTITIES[quantity][0].replace('m s-2', 'm/s²')})")
    colours = ["#3fd0ff", "#7dff7a", "#ffffff"]
    styles = ["-", (0, (5, 2)), (0, (2, 2)), (0, (1, 2))]
    for k in range(min(modes_drawn, N_MODES)):
        fk = results.natural_frequencies_hz[:, k]
        for n in range(1, harmonics + 1):
            fs = fk / n
            if not ((fs >= f[0]) & (fs <= f[-1])).any():
                continue
            label = f"f{k + 1}" if n == 1 else f"f{k + 1}/{n}"
            kw = dict(color=colours[k % 3], lw=1.8 if n == 1 else 1.1, ls=styles[min(n, 4) - 1])
            if spec.family:
                ax.plot(fs, y, label=label, **kw)
            else:  # categorical rows: a mark across each row
                for ci in range(nc_):
                    ax.plot([fs[ci], fs[ci]], [y[ci] - 0.45, y[ci] + 0.45], label=label if ci == 0 else None, **kw)
    ax.set_xlim(f[0] - 0.5 * _step(f), f[-1] + 0.5 * _step(f))
    ax.set_xlabel("stroke frequency (Hz)")
    if spec.family:
        ax.set_ylabel(f"{spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else " (deg)"))
    else:
        ax.set_yticks(y, [c.label for c in spec.configurations])
    ax.set_title(f"resonance map ({spec.engine} engine): harmonic n of the stroke meets mode k at f = f_k / n",
                 fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", ncol=3, framealpha=0.6)
    safe, lo, hi = safe_band(results, threshold_m_s2)
    dy = _step(y) if len(y) > 1 else 1.0
    for ci in range(nc_):
        for fi in np.nonzero(safe[ci])[0]:
            bx.barh(y[ci], _step(f), left=f[fi] - 0.5 * _step(f), height=0.8 * dy, color="#2a9d4b", lw=0)
        if np.isfinite(lo[ci]):
            bx.plot([lo[ci], hi[ci]], [y[ci], y[ci]], color="k", lw=1.2)
    bx.set_xlim(ax.get_xlim())
    bx.set_xlabel("stroke frequency (Hz)")
    bx.set_title(f"safe: tip-5 RMS < {threshold_m_s2:g} m/s²\n(green; black: widest band)", fontsize=9)
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


def _step(x: np.ndarray) -> float:
    return float(np.min(np.diff(x))) if len(x) > 1 else 0.02


def _edges(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if len(x) == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.r_[x[0] - (mid[0] - x[0]), mid, x[-1] + (x[-1] - mid[-1])]


def write_sweep(results: SweepResults, out_dir, threshold_m_s2: float = 1.0) -> dict:
    """sweep.nc, summary.json and resonance_map.png into ``out_dir``; returns the summary."""
    from boompump.io import atomic_write_text

    out_dir = Path(out_dir)
    spec = results.spec
    write_netcdf(results, out_dir / "sweep.nc", threshold_m_s2)
    plot_resonance_map(results, out_dir / "resonance_map.png", threshold_m_s2)
    safe, lo, hi = safe_band(results, threshold_m_s2)
    a = results.values["tip5_acceleration_rms"]
    summary = {
        "engine": spec.engine, "points": spec.n_points, "computed": results.computed,
        "loaded": spec.n_points - results.computed, "failed": len(results.errors),
        "wall_time_s": results.wall_time_s, "threshold_m_s2": threshold_m_s2, "pump_file": spec.pump_file,
        "frequencies_hz": [spec.frequencies_hz[0], spec.frequencies_hz[-1], len(spec.frequencies_hz)],
        "configurations": [{
            "label": c.label, "natural_frequencies_hz": [x for x in results.natural_frequencies_hz[ci].tolist()],
            "max_tip5_acceleration_rms_m_s2": float(np.nanmax(a[ci])) if np.isfinite(a[ci]).any() else None,
            "at_frequency_hz": spec.frequencies_hz[int(np.nanargmax(a[ci]))] if np.isfinite(a[ci]).any() else None,
            "safe_band_hz": [float(lo[ci]), float(hi[ci])] if np.isfinite(lo[ci]) else None,
        } for ci, c in enumerate(spec.configurations)],
        "errors": {f"{spec.configurations[c].label}@{spec.frequencies_hz[f]:g}": e for (c, f), e in results.errors.items()},
        "files": ["sweep.nc", "resonance_map.png", "summary.json", "points/"],
    }
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2))
    return summary
