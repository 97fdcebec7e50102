"""The members of an ensemble: their parameters (quasi-random, seeded), their boom and pump (the nominal ones with
the registry's keys overridden), and one member's co-simulation (the worker task).

* `sample`: an (n, d) array of parameter values from a scrambled Sobol' sequence (`scipy.stats.qmc.Sobol`, seeded),
  mapped through each parameter's distribution. The same seed gives the same values bit for bit, and the first n
  members of a larger ensemble are the n-member ensemble (the sequence's prefix).
* `member_inputs`: a member's `Boom` (the boom file's dataclasses with the keys replaced, `Boom.with_structure_scaled`
  for the f1 calibration) and `PumpParameters` (`PumpParameters.replace`, which validates).
* `run_member`: the co-simulation of one member and its headline numbers (those of `summary.json`). A
  `CoSimulation` reads its pump from the scenario's ``pump_file``, so each member's pump is written to a temporary
  pump file holding every parameter (read back and checked equal before the run).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from boompump.boom.boomfile import Boom
from boompump.errors import InputError
from boompump.pump.config import PumpParameters

from .registry import BOOM_KEYS, Registry, pump_sections

#: The headline numbers of summary.json an ensemble reports: key -> (unit, label). Two are added: the pump's
#: measured stroke rhythm over the analysis window (a stiff concrete puts the pump on its relief, and it strokes
#: slower than asked) and the first natural frequency of the pose the scenario ends in (what the f1 calibration
#: holds).
OUTPUTS: dict[str, tuple[str, str]] = {
    "tip_acceleration_rms_m_s2": ("m/s²", "tip acceleration RMS"),
    "tip_acceleration_peak_m_s2": ("m/s²", "tip acceleration peak"),
    "dominant_frequency_hz": ("Hz", "dominant frequency"),
    "max_cylinder_force_n": ("N", "max cylinder force"),
    "max_inlet_pressure_pa": ("Pa", "max inlet pressure"),
    "stroke_frequency_hz": ("Hz", "measured stroke frequency"),
    "first_natural_frequency_hz": ("Hz", "first natural frequency"),
}
SPECTRUM_MAX_HZ = 12.0  # as the co-simulation's spectrum plot


def sample(registry: Registry, n: int, seed: int) -> np.ndarray:
    """Parameter values of ``n`` members, (n, d) in the registry's order: the first n points of a scrambled Sobol'
    sequence in d dimensions seeded with ``seed`` (drawn as the 2^m points of the smallest m with 2^m >= n, which
    keeps the sequence's balance), each column mapped through its parameter's distribution."""
    d = len(registry.parameters)
    from scipy.stats import qmc

    u = qmc.Sobol(d, scramble=True, rng=seed).random_base2((n - 1).bit_length())[:n]
    return np.column_stack([np.asarray(p.from_unit(u[:, j]), dtype=float)
                            for j, p in enumerate(registry.parameters)])


@dataclass(frozen=True)
class MemberInputs:
    """What one member runs with: its boom and pump, its parameter values, and the EI factor of the calibration."""

    boom: Boom
    pump: PumpParameters
    values: dict[str, float]
    ei_scale: float = 1.0


def _replace_path(obj, segments: list[str], change):
    """``obj`` with the field at ``segments`` (``joints[]``: every entry; a None entry, a clamped joint's cylinder,
    is skipped) replaced by ``change(old)``."""
    seg, rest = segments[0], segments[1:]
    if seg.endswith("[]"):
        name = seg[:-2]
        return dataclasses.replace(obj, **{name: tuple(_replace_path(x, rest, change) for x in getattr(obj, name))})
    if not rest:
        return dataclasses.replace(obj, **{seg: change(getattr(obj, seg))})
    child = getattr(obj, seg)
    return obj if child is None else dataclasses.replace(obj, **{seg: _replace_path(child, rest, change)})


def _boom_value(name: str, key: str, mode: str, value: float):
    lo, hi, lo_ok = BOOM_KEYS[key]

    def change(old: float) -> float:
        new = float(value) if mode == "value" else float(old) * float(value)
        if not (math.isfinite(new) and (new >= lo if lo_ok else new > lo) and new <= hi):
            raise InputError(f"uncertainty: {name} = {value:g} makes boom:{key} = {new:g}, outside the boom file's "
                             f"allowed {'[' if lo_ok else '('}{lo:g}, {hi:g}] (docs/boom-file.md)")
        return new

    return change


def first_frequency_hz(boom: Boom, config: str) -> float:
    """The undamped first natural frequency (Hz) of the boom with its pipe full in ``config``: the quantity the boom
    file's EI are calibrated on. On a spatial boom the first mode whose kinetic energy is mostly in the boom's
    plane (`modal.energy_shares`): the measured f1 (0.47 Hz in long-span) is the first vertical mode, while the
    spatial boom's lowest is lateral (the slew drive's, 0.28 Hz), which the links' EI hardly move."""
    import scipy.linalg as sl

    from boompump.boom import modal
    from boompump.boom.physics import BoomPhysics

    physics = BoomPhysics(boom.with_pipe(True), config)
    if boom.planar:
        return float(modal.undamped_frequencies_hz(physics, 1)[0])
    lin = modal.linearize(physics)
    w2, shapes = sl.eigh(lin.K, lin.M)
    n = min(12, len(w2))
    vertical = np.argmax(modal.energy_shares(physics, shapes[:, :n]), axis=1) == 0
    if not vertical.any():
        raise InputError(f"uncertainty: calibration: none of the first {n} modes of {config} is in the boom's plane")
    return float(np.sqrt(max(w2[int(np.argmax(vertical))], 0.0)) / (2 * np.pi))


class CalibrationImpossible(InputError):
    """No EI factor within the calibration's range gives a member the nominal first frequency: the member's other
    parameters contradict the measured f1 whatever its steel (it is rejected, not failed)."""


EI_RANGE = (0.25, 4.0)  # the calibration's EI factors: beyond them the box sections would not be the boom's


def _hold_first_frequency(boom: Boom, config: str, target_hz: float) -> tuple[Boom, float]:
    """The boom with every link's EI scaled by one factor s so that `first_frequency_hz` is ``target_hz`` to 1e-8
    (secant steps on log s from s = 1, 4-6 modal analyses, kept within `EI_RANGE`; Brent's method there should they
    not converge); returns it and s. `CalibrationImpossible` when no s in `EI_RANGE` gives it (the cylinders' oil
    columns alone can hold f1 below the target: their stiffness does not scale with EI)."""
    lo, hi = math.log(EI_RANGE[0]), math.log(EI_RANGE[1])

    def gap(log_s: float) -> float:
        f = first_frequency_hz(boom.with_structure_scaled(stiffness=math.exp(log_s)), config)
        return math.log(f / target_hz) if math.isfinite(f) and f > 0 else float("nan")

    def inside(x: float) -> float:
        return min(max(x, lo), hi)

    x0, g0 = 0.0, gap(0.0)
    x1 = inside(-g0 / 0.4) if math.isfinite(g0) else 0.0  # f1 grew about as EI^0.4 with one linear oil spring
    for _ in range(10):
        if abs(g0) < 1e-8 or x1 == x0:
            break
        g1 = gap(x1)
        if g1 == g0 or not math.isfinite(g1):
            break
        x0, g0, x1 = x1, g1, inside(x1 - g1 * (x1 - x0) / (g1 - g0))
    if not abs(g0) < 1e-8:
        from scipy.optimize import brentq

        g_lo, g_hi = gap(lo), gap(hi)
        if not (math.isfinite(g_lo) and math.isfinite(g_hi)) or g_lo * g_hi > 0:
            raise CalibrationImpossible(
                f"uncertainty: calibration: no EI factor in [{EI_RANGE[0]:g}, {EI_RANGE[1]:g}] gives f1 = "
                f"{target_hz:.4f} Hz in {config} (f1 spans {target_hz * math.exp(g_lo):.4f}-"
                f"{target_hz * math.exp(g_hi):.4f} Hz)")
        x0 = brentq(gap, lo, hi, xtol=1e-9)
    s = math.exp(x0)
    return boom.with_structure_scaled(stiffness=s), s


def member_inputs(boom: Boom, pump: PumpParameters, registry: Registry, values, f1_target_hz: float | None = None
                  ) -> MemberInputs:
    """A member's boom and pump: ``boom`` and ``pump`` (the nominal ones) with every key of every parameter
    overridden by its value in ``values`` (in the registry's order), each result checked against the file's allowed
    range (one `InputError` line); then, if the registry holds the first frequency and ``f1_target_hz`` is given, the
    links' EI scaled to give it (`first_frequency_hz`)."""
    named = {p.name: float(v) for p, v in zip(registry.parameters, values)}
    changes: dict[str, float] = {}
    for p in registry.parameters:
        v = named[p.name]
        for key in p.boom_keys:
            boom = _replace_path(boom, key.split("."), _boom_value(p.name, key, p.mode, v))
        for key in p.pump_keys:
            changes[key] = v if p.mode == "value" else getattr(pump, key) * v
    if changes:
        try:
            pump = pump.replace(**changes)
        except InputError as exc:
            raise InputError(f"uncertainty: {', '.join(f'{k} = {v:g}' for k, v in changes.items())}: {exc}") from None
    scale = 1.0
    if registry.hold_first_frequency and f1_target_hz is not None:
        boom, scale = _hold_first_frequency(boom, registry.calibration_config, f1_target_hz)
    # the file's text no longer describes this boom: dropped, so that nothing keyed on it (a compiled-model cache)
    # takes the member for the nominal
    return MemberInputs(dataclasses.replace(boom, source=""), pump, named, scale)


def input_status(exc: InputError) -> str:
    """A member's status when its inputs are not run: "rejected: ..." when it contradicts the measured f1 (its
    calibration is impossible: left out as the measurement conditions it away, not a failure), else
    "refused: ..."."""
    return f"{'rejected' if isinstance(exc, CalibrationImpossible) else 'refused'}: {exc}"


def is_rejected(status: str) -> bool:
    return status.startswith("rejected: ")


class MemberStatuses:
    """The members' split by status, for an ensemble whose ``members`` is a list of records (or None where not run):
    `complete`, `failed` (did not complete, the rejected aside) and `rejected` (parameters that contradict the
    measured f1, `CalibrationImpossible`: left out of the statistics, as conditioning on the measurement does, and
    not a failure)."""

    members: list

    @property
    def complete(self) -> list[int]:
        return [i for i, m in enumerate(self.members) if m is not None and m["status"] == "complete"]

    @property
    def failed(self) -> list[int]:
        return [i for i, m in enumerate(self.members) if m is not None and m["status"] != "complete"
                and not is_rejected(m["status"])]

    @property
    def rejected(self) -> list[int]:
        return [i for i, m in enumerate(self.members) if m is not None and is_rejected(m["status"])]


def pump_file_text(params: PumpParameters) -> str:
    """A pump parameter file (TOML) holding every parameter of ``params`` under its defaults.toml section; floats
    are written with ``repr`` and words (such as ``[line] model``) quoted, so the file reads back to ``params``
    exactly."""
    import json

    from boompump.pump import config as pump_config

    sections = pump_sections()
    words = getattr(pump_config, "_CHOICES", {})  # keys whose value is a word: key -> (section, TOML key, allowed)
    tables: dict[str, list[str]] = {}
    for key, value in dataclasses.asdict(params).items():
        if key in words:
            section, name, _ = words[key]
            tables.setdefault(section, []).append(f"{name} = {json.dumps(value)}")
        else:
            tables.setdefault(sections[key], []).append(f"{key} = {float(value)!r}")
    return "\n".join(f"[{s}]\n" + "\n".join(lines) + "\n" for s, lines in tables.items())


def tip_spectrum(results, max_hz: float = SPECTRUM_MAX_HZ) -> tuple[np.ndarray, np.ndarray]:
    """Frequency (Hz) and amplitude spectrum (m/s²) of the link-5 tip's vertical acceleration over the summary's
    analysis window, up to ``max_hz``: Hann window, mean removed, amplitude-corrected (as `plot_spectrum`)."""
    from boompump.cosim.analysis import analysis_window

    w = analysis_window(results)
    x, t = results.signals["tip5_acceleration"][w, 1], results.time_s[w]
    if len(x) < 8:
        return np.zeros(0), np.zeros(0)
    h = np.hanning(len(x))
    amp = 2 * np.abs(np.fft.rfft((x - x.mean()) * h)) / h.sum()
    f = np.fft.rfftfreq(len(x), t[1] - t[0])
    keep = f <= max_hz
    return f[keep], amp[keep]


def headline(results) -> dict[str, float]:
    """The `OUTPUTS` of a run, from `boompump.cosim.results.summary`."""
    from boompump.cosim.results import summary

    from boompump.cosim.analysis import stroke_frequency_hz

    s = summary(results)
    f_n = s["natural_frequencies_hz"]
    s["first_natural_frequency_hz"] = float(f_n[0]) if f_n else float("nan")
    window = s["analysis_window_s"]
    s["stroke_frequency_hz"] = stroke_frequency_hz(results, window[0]) if window else float("nan")
    return {k: float(s[k]) for k in OUTPUTS}


def run_member(index: int, scenario, boom: Boom, pump: PumpParameters, registry: Registry, values,
               f1_target_hz: float | None, steady=None) -> dict:
    """One member's co-simulation (a worker task): {"member", "status", "results" (`headline`), "spectrum" (the
    `tip_spectrum` amplitudes), "ei_scale", "wall_time_s"}. A member whose inputs are refused or whose run stops
    early says so in "status" (its numbers are then those up to the stop, or NaN). ``steady``: a
    `boompump.cosim.steady.SteadyStop`: the member starts on its periodic steady state and stops when converged;
    its record then adds "strokes_simulated", "converged", "simulated_time_s" and "spectrum_frequency_hz"."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.pump.config import load_pump

    t0 = time.perf_counter()
    nan = {k: float("nan") for k in OUTPUTS}
    try:
        inputs = member_inputs(boom, pump, registry, values, f1_target_hz)
    except InputError as exc:
        return {"member": index, "status": input_status(exc), "results": nan, "spectrum": np.zeros(0),
                "ei_scale": float("nan"), "wall_time_s": time.perf_counter() - t0}
    with tempfile.TemporaryDirectory(prefix="boompump-member-") as tmp:
        path = Path(tmp) / f"member{index}.pump.toml"
        path.write_text(pump_file_text(inputs.pump), encoding="utf-8")
        if load_pump(path) != inputs.pump:  # the file must be the member's pump, exactly
            raise RuntimeError(f"member {index}: its pump file does not read back to its parameters")
        sim = CoSimulation(dataclasses.replace(scenario, pump_file=str(path)), boom=inputs.boom)
        results = sim.run(progress=False) if steady is None else sim.run(progress=False, steady=steady, periodic=True)
    f, amp = tip_spectrum(results)
    rec = {"member": index, "status": results.status, "results": headline(results), "spectrum": amp,
           "ei_scale": inputs.ei_scale, "wall_time_s": time.perf_counter() - t0}
    if steady is not None:
        st = results.steady
        rec.update(strokes_simulated=st["strokes_simulated"], converged=st["converged"],
                   simulated_time_s=float(results.time_s[-1]) if len(results.time_s) else 0.0,
                   spectrum_frequency_hz=f)
    return rec
