"""The pump's side of the linear engine: the harmonics of its three force signals (friction gradient Pa/m,
dynamic inlet pressure plus momentum flux Pa, pressure gradient Pa/m) on its measured stroke rhythm (Hz), from the
pump run alone against a static head (m) (`pump_spectrum`, `PumpSpectrum`); their linear interpolation between
the nodes of a head grid ``HEAD_STEP_M`` apart (`head_nodes`, `interpolate_spectrum`); a pose's static head
(`pipe_head_m`), the pump's parameters with the boom's pipeline length (`pump_parameters`, SI); the worker task
that computes spectra; and the on-disk cache of spectra (`SpectrumCache`, one JSON file per spectrum under
`cache_dir`, keyed by every pump parameter used, the pump file's content, the frequency, the head node and the
code of the pump model).

The pump run is one compiled loop (numba, when the ``fast`` extra is installed) around the pump's own
``advance_kernel``, bit for bit the Python loop of `Pump.advance` calls it replaces (tests/test_sweep_resume.py);
the harmonics are the bins of a real FFT over the last whole strokes (equal to the direct transform to 1e-12).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.errors import InputError, SimulationDiverged

from .spec import HEAD_STEP_M, N_HARMONICS, DamagedRecord, is_number, parse_json_record

# the run behind every spectrum of a sweep (`pump_spectrum`'s defaults; part of the cache key)
PERIODS, SETTLE_S, STEP_S, RAMP_S = 8, 15.0, 0.01, 5.0
CACHE_ENV = "BOOMPUMP_CACHE_DIR"  # overrides the cache folder (default $XDG_CACHE_HOME/boompump, ~/.cache/boompump)
_FORMAT = "boompump-pump-spectrum/1"


# ------------------------------------------------------------------------------------------------ linear engine
@dataclass(frozen=True)
class PumpSpectrum:
    """Harmonics of the pump's three force signals (friction gradient, dynamic inlet pressure, gradient), Pa/m, Pa,
    Pa/m, on its measured stroke rhythm."""

    frequency_hz: float  # asked
    stroke_frequency_hz: float  # measured rhythm
    omega_rad_s: np.ndarray  # (N,) harmonic angular frequencies
    coefficients: np.ndarray  # (3, N) complex amplitudes


@functools.cache
def _signals_kernel():
    """The pump run as one loop (compiled by numba when the pump's kernel is; not cached on disk, so that it never
    outlives a change of ``advance_kernel``: compiling it takes ~0.3 s once per process)."""
    from boompump.pump._jit import JIT_ACTIVE
    from boompump.pump.model import advance_kernel

    def signals(k, state, q, head_m, step_s, n, ramp_s, rho, g, k1, k2, veps, p_in, acc, h_ad, relief, sig, strokes):
        # Pump.advance once at the full flow, then per step the ramped flow (Pump.set_oil_flow) and Pump.advance;
        # the three signals as pump_spectrum's reference loop computes them (concrete_side.friction_gradient_pa_m)
        state, p_in, acc, h_ad, relief = advance_kernel(k, state, step_s, head_m, q, p_in, acc, h_ad, relief)
        for i in range(n):
            t = i * step_s
            qi = q * (1.0 if t >= ramp_s else 0.5 - 0.5 * math.cos(math.pi * t / ramp_s))
            state, p_in, acc, h_ad, relief = advance_kernel(k, state, step_s, head_m, qi, p_in, acc, h_ad, relief)
            v = state[9]
            fr = k1 * v / math.sqrt(v * v + veps * veps) + k2 * v
            sig[i, 0] = fr
            sig[i, 1] = p_in - rho * g * head_m + rho * v * v
            sig[i, 2] = fr + rho * acc
            strokes[i] = state[16]
        return 0

    if JIT_ACTIVE:
        import numba

        return numba.njit(signals)
    return signals


def _pump_signals(pump, head_m: float, step_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The fresh pump's n steps against ``head_m``: its three signals (n, 3) and stroke counts (n,)."""
    p = pump.params
    sig = np.zeros((n, 3))
    strokes = np.zeros(n, dtype=np.int64)
    # the pump's own kernel constants and initial state, as Pump.advance passes them
    _signals_kernel()(pump._kernel_k, pump._state, float(pump.oil_flow_m3_s), float(head_m), float(step_s), int(n),
                      RAMP_S, float(p.concrete_density_kg_m3), float(p.gravity_m_s2), float(p.friction_k1_pa_m),
                      float(p.friction_k2_pa_s_m2), float(p.yield_regularisation_m_s), pump._p_in, pump._a_col,
                      pump._h_ad, pump._relief, sig, strokes)
    return sig, strokes


def pump_spectrum(frequency_hz: float, head_m: float, periods: int = PERIODS, settle_s: float = SETTLE_S,
                  step_s: float = STEP_S, n_harmonics: int = N_HARMONICS, pump_params=None) -> PumpSpectrum:
    """Run the pump alone against ``head_m`` (ramp as in `linear_response.pump_force_history`) and resolve its
    force signals into harmonics over its last ``periods`` whole strokes."""
    from boompump.pump.model import Pump

    params = pump_params if pump_params is not None else pump_parameters()
    pump = Pump(params, stroke_frequency_hz=frequency_hz)
    n = int(round((settle_s + (periods + 3) / frequency_hz) / step_s))
    sig, strokes = _pump_signals(pump, head_m, step_s, n)
    t = (np.arange(n) + 1) * step_s
    ticks = np.nonzero(np.diff(strokes) > 0)[0] + 1
    if len(ticks) < periods + 1:
        raise SimulationDiverged(t[-1], f"the pump made only {len(ticks)} strokes at {frequency_hz:g} Hz", "")
    i0, i1 = ticks[-1 - periods], ticks[-1]
    T = (i1 - i0) * step_s
    w = 2 * np.pi * np.arange(1, n_harmonics + 1) * periods / T
    return PumpSpectrum(float(frequency_hz), periods / T, w, _harmonics(sig[i0:i1], i0 + 1, periods, n_harmonics))


def _harmonics(x: np.ndarray, start: int, periods: int, n_harmonics: int) -> np.ndarray:
    """(3, n_harmonics) complex amplitudes 2/M sum_m x_m exp(-1j w_k t_m) of M samples x (M, 3) at t_m = (start + m)
    steps over ``periods`` whole strokes (w_k = 2 pi k periods / (M steps)): bins k periods of the M-point real FFT,
    each shifted to the window's start by exp(-2 pi i k periods start / M) with its phase reduced modulo M in exact
    integers (the direct sum over M samples of exp(-1j w_k t), its phase w_k t up to ~1e4 rad, agrees to 1e-12)."""
    m = len(x)
    bins = periods * np.arange(1, n_harmonics + 1)
    if bins[-1] > m // 2:  # (a harmonic above the samples' Nyquist frequency: the direct sum)
        ph = np.exp(-2j * np.pi * np.outer(bins, start + np.arange(m)) / m)
        return 2.0 / m * (x.T @ ph.T)
    shift = np.exp(-2j * np.pi * ((bins * start) % m) / m)
    return 2.0 / m * (np.fft.rfft(x, axis=0)[bins].T * shift)


def interpolate_spectrum(table: dict[float, PumpSpectrum], head_m: float) -> PumpSpectrum:
    """The spectrum at ``head_m`` from spectra at the neighbouring nodes of the head grid: each harmonic's magnitude
    and phase linear in head (its phase turns with the head as the stroke's timing moves; interpolating the complex
    amplitudes themselves shortened them between the nodes: high-reach at 0.40 Hz, on its f1, read 2.3 % low
    through the swivels' elbows, 0.4 % so)."""
    lo = math.floor(head_m / HEAD_STEP_M) * HEAD_STEP_M
    a, b = table[lo], table[lo + HEAD_STEP_M]
    u = (head_m - lo) / HEAD_STEP_M
    ca, cb = a.coefficients, b.coefficients
    turn = np.angle(cb * np.conj(ca))  # the shorter way from a's phase to b's
    c = ((1 - u) * np.abs(ca) + u * np.abs(cb)) * np.exp(1j * (np.angle(ca) + u * turn))
    return PumpSpectrum(a.frequency_hz, (1 - u) * a.stroke_frequency_hz + u * b.stroke_frequency_hz,
                        (1 - u) * a.omega_rad_s + u * b.omega_rad_s, c)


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


def _spectra_task(jobs: list[tuple[float, float]], params) -> list:
    """Worker task: the spectra of (frequency, head) jobs, each a `PumpSpectrum` or its error (one line)."""
    out = []
    for f, h in jobs:
        try:
            out.append(pump_spectrum(f, h, pump_params=params))
        except (InputError, SimulationDiverged) as exc:
            out.append(str(exc))
    return out


# ------------------------------------------------------------------------------------------------ the cache
def cache_dir() -> Path:
    """boompump's cache folder: ``$BOOMPUMP_CACHE_DIR``, else ``$XDG_CACHE_HOME/boompump``, else
    ``~/.cache/boompump``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "boompump"


@functools.cache
def _code_hash() -> str:
    """Hash of the pump model's code and of this module (a spectrum computed by other code is another entry)."""
    from boompump import pump

    h = hashlib.sha256()
    root = Path(pump.__file__).parent
    for f in sorted(root.rglob("*.py")) + [Path(__file__)]:
        h.update(str(f.relative_to(root) if f.is_relative_to(root) else f.name).encode() + b"\0" + f.read_bytes()
                 + b"\0")
    return h.hexdigest()


def write_atomic(folder: Path, name: str, data: bytes, durable: bool = False, dir_fd: int | None = None) -> None:
    """Write ``folder/name`` under a temporary name and rename it into place (the file is complete or absent);
    ``durable`` also fsyncs it first (survives a power cut, ~2 ms); ``dir_fd``: an open descriptor of ``folder``
    (names resolved against it: ~3x cheaper than paths for many small files). A directory in the way is removed."""
    tmp = f".{name}.{os.getpid()}.part"
    if dir_fd is None:
        tmp, target = str(folder / tmp), str(folder / name)
    else:
        target = name
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644, dir_fd=dir_fd)
        try:
            os.write(fd, data)
            if durable:
                os.fsync(fd)
        finally:
            os.close(fd)
        try:
            os.replace(tmp, target, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
        except OSError:
            if not (folder / name).is_dir() or (folder / name).is_symlink():
                raise
            import shutil

            shutil.rmtree(folder / name)
            os.replace(tmp, target, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)
    except BaseException:
        try:
            os.unlink(tmp, dir_fd=dir_fd)
        except OSError:
            pass
        raise


class SpectrumCache:
    """Pump spectra on disk, one JSON file per (pump, frequency, head node) under ``cache_dir()/spectra``.

    The key hashes every pump parameter used (the pump file's overrides of pump/defaults.toml and the boom's
    pipeline length), the pump file's text, the frequency, the head, the run's settings and the pump model's code.
    Writes are atomic (not fsynced: a lost or damaged entry is only recomputed); an unwritable folder disables the
    writes, not the sweep."""

    def __init__(self, params, pump_source: str = "", root: Path | None = None):
        self.folder = (cache_dir() if root is None else Path(root)) / "spectra"
        base = {"format": _FORMAT, "code": _code_hash(), "pump_parameters": dataclasses.asdict(params),
                "pump_file": hashlib.sha256(pump_source.encode()).hexdigest(), "periods": PERIODS,
                "settle_s": SETTLE_S, "step_s": STEP_S, "ramp_s": RAMP_S, "n_harmonics": N_HARMONICS}
        self._base = hashlib.sha256(json.dumps(base, sort_keys=True).encode()).hexdigest()
        self.writable = True

    def key(self, frequency_hz: float, head_m: float) -> str:
        return hashlib.sha256(f"{self._base} {frequency_hz!r} {head_m!r}".encode()).hexdigest()[:32]

    def path(self, frequency_hz: float, head_m: float) -> Path:
        return self.folder / f"{self.key(frequency_hz, head_m)}.json"

    def load(self, frequency_hz: float, head_m: float) -> PumpSpectrum | None:
        """The cached spectrum, None if there is none; `DamagedRecord` (what is wrong) if the entry is unreadable."""
        path = self.path(frequency_hz, head_m)
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            return None
        except IsADirectoryError:
            raise DamagedRecord("a directory") from None
        except OSError as exc:
            raise DamagedRecord(f"unreadable: {exc.strerror}") from None
        return _spectrum_from_json(raw, self.key(frequency_hz, head_m), frequency_hz)

    def store(self, frequency_hz: float, head_m: float, s: PumpSpectrum) -> None:
        if not self.writable:
            return
        rec = {"format": _FORMAT, "key": self.key(frequency_hz, head_m), "frequency_hz": frequency_hz,
               "head_m": head_m, "stroke_frequency_hz": s.stroke_frequency_hz, "omega_rad_s": s.omega_rad_s.tolist(),
               "coefficients_real": s.coefficients.real.tolist(), "coefficients_imag": s.coefficients.imag.tolist()}
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            write_atomic(self.folder, self.path(frequency_hz, head_m).name, json.dumps(rec).encode())
        except OSError:
            self.writable = False


_NUMBER_TYPES = {int, float}


def _numbers(rec: dict, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``rec[name]`` as an array of ``shape`` finite floats (nested lists of JSON numbers), or `DamagedRecord`."""
    v = rec[name]
    rows = v if len(shape) == 2 else [v]
    ok = (isinstance(v, list) and len(rows) == (shape[0] if len(shape) == 2 else 1)
          and all(isinstance(r, list) and len(r) == shape[-1] and set(map(type, r)) <= _NUMBER_TYPES for r in rows))
    a = np.array(v, dtype=float) if ok else None
    if a is None or not np.isfinite(a).all():
        raise DamagedRecord(f"{name!r} is not {' x '.join(map(str, shape))} finite numbers")
    return a


def _spectrum_from_json(raw: bytes, key: str, frequency_hz: float) -> PumpSpectrum:
    rec = parse_json_record(raw)
    for name in ("format", "key", "stroke_frequency_hz", "omega_rad_s", "coefficients_real", "coefficients_imag"):
        if name not in rec:
            raise DamagedRecord(f"no {name!r}")
    if rec["format"] != _FORMAT or rec["key"] != key:
        raise DamagedRecord("another entry's key")
    fs = rec["stroke_frequency_hz"]
    if not (is_number(fs) and math.isfinite(fs)):
        raise DamagedRecord("'stroke_frequency_hz' is not a finite number")
    w = _numbers(rec, "omega_rad_s", (N_HARMONICS,))
    c = np.empty((3, N_HARMONICS), dtype=complex)
    c.real = _numbers(rec, "coefficients_real", (3, N_HARMONICS))
    c.imag = _numbers(rec, "coefficients_imag", (3, N_HARMONICS))
    return PumpSpectrum(float(frequency_hz), float(fs), w, c)
