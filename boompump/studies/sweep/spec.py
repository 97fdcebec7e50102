"""What a sweep is: the grid of boom configurations (named poses, or a one-parameter family such as
``reach:0:1:9``, joint angles in deg) × stroke frequencies (Hz, ``START:STOP:STEP``, each within the pump's maximum),
validated from the command line's inputs into a `SweepSpec` whose `SweepSpec.point_key` hashes what defines each
point; and the sweep's constants: the linear engine's head grid (``HEAD_STEP_M``, m), the time engine's steady window
(``STEADY_WINDOW_S``, s), the harmonics and modes kept, and the reported `QUANTITIES` with their units (m s-2, N, Hz;
a spatial boom's `LATERAL_QUANTITIES` beside them, its configurations with their slew angles, deg);
and what a stored point record is (`check_point_record`; `DamagedRecord` says what is wrong with one).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from boompump.boom.boomfile import Boom, load_boom, resolve_boom_path
from boompump.boom.configurations import check_angles
from boompump.errors import InputError

HEAD_STEP_M = 10.0  # spacing of the heads at which the linear engine computes the pump spectra, m
STEADY_WINDOW_S = 40.0  # the time engine's steady window: the last 40 s
N_HARMONICS = 30
#: the band of ``tip5_acceleration_rms_lowpass``, Hz: where the cylinders act (the LQG's roll-off); since the swivel
#: crossing (issue 15) the time engine's broadband RMS also carries 8-25 Hz changeover content beyond the harmonics
BAND_HZ = 4.0
N_MODES = 5  # natural frequencies reported per configuration
QUANTITIES = {  # name -> (units, long name)
    "tip5_acceleration_rms": ("m s-2", "RMS of the tip-5 acceleration magnitude, steady state"),
    "tip5_acceleration_peak": ("m s-2", "peak of the tip-5 acceleration magnitude, steady state"),
    "tip5_acceleration_rms_lowpass": ("m s-2", f"RMS of the tip-5 acceleration magnitude below {BAND_HZ:g} Hz (the first three "
                                            "modes: a zero-phase 4th-order Butterworth, its gain on the linear "
                                            "engine's harmonics), steady state"),
    "tip3_acceleration_rms": ("m s-2", "RMS of the tip-3 acceleration magnitude, steady state"),
    "tip3_acceleration_peak": ("m s-2", "peak of the tip-3 acceleration magnitude, steady state"),
    "max_cylinder_force_amplitude": ("N", "largest cylinder force amplitude (half peak-to-peak), all cylinders"),
    "stroke_frequency_measured": ("Hz", "the pump's actual stroke rhythm at this point"),
    "max_damage_per_hour": ("h-1", "EN 1993-1-9 Miner damage per hour of pumping at the worst monitored section "
                                   "(0: every stress range below the cut-off; its inverse is the fatigue life in hours)"),
}
#: a spatial boom's lateral response (boom file ``planar = false``; absent from a planar sweep's records and files):
#: the link-5 tip's acceleration along the turret's y axis (normal to the boom's plane, turning with the slew), forced
#: by the pipe's lateral offset ([pipeline] lateral_offset_m twists the links; zero by symmetry without it)
LATERAL_QUANTITIES = {
    "tip5_lateral_acceleration_rms": ("m s-2", "RMS of the tip-5 acceleration along the turret's y axis (normal to "
                                               "the boom's plane), steady state"),
    "tip5_lateral_acceleration_rms_lowpass": ("m s-2", f"RMS of the tip-5 acceleration along the turret's y axis "
                                                       f"below {BAND_HZ:g} Hz (the filter of "
                                                       f"tip5_acceleration_rms_lowpass), steady state"),
}
#: the time engine's run per point (optional in a record: points of the fixed-duration runs before issue 18 lack
#: them; NaN / -1 in sweep.nc then)
RUN_QUANTITIES = {
    "simulated_time": ("s", "simulated time of the point's co-simulation (pump pre-run of the periodic start excluded)"),
    "strokes_simulated": ("1", "whole pump strokes simulated at the point"),
    "converged": ("1", "1: the steady window's statistics converged within steady_tolerance, 0: not within the cap "
                       "(the values are those of the capped run), -1: fixed duration (not checked) or failed"),
}
#: per monitored section (the boom file's [[hot_spots]], in its order): lists in a point's record
SECTION_QUANTITIES = {
    "section_stress_range": ("MPa", "largest normal-stress range of the section's two fibres in the steady state "
                                    "(twice the stress amplitude): per stroke period (linear engine), over the steady "
                                    "window (time engine)"),
    "section_damage_per_hour": ("h-1", "EN 1993-1-9 Miner damage per hour of pumping at this point, the more damaged "
                                       "fibre (rainflow-counted: exactly over one stroke period in the linear engine)"),
}


# ------------------------------------------------------------------------------------------------ the grid
@dataclass(frozen=True)
class Configuration:
    label: str  # "long-span", or "reach=0.250"
    angles_deg: tuple[float, ...]
    parameter: float | None = None  # the family's parameter value
    slew_deg: float = 0.0  # a spatial boom's slew angle (a named configuration's slew_deg), deg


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
    #: time engine: the convergence tolerance of a steady run (periodic start, stop when converged, at the latest
    #: at duration_s; `boompump.cosim.steady`); None: the fixed-duration run over the last STEADY_WINDOW_S
    steady_tolerance: float | None = None
    #: False: a spatial boom (``planar = false``): its records carry `LATERAL_QUANTITIES` and its points' hashes the
    #: slew angle
    planar: bool = True

    @property
    def quantities(self) -> tuple[str, ...]:
        """The quantities of a point's record: `QUANTITIES`, and `LATERAL_QUANTITIES` on a spatial boom."""
        return tuple(QUANTITIES) + (() if self.planar else tuple(LATERAL_QUANTITIES))

    @property
    def n_points(self) -> int:
        return len(self.configurations) * len(self.frequencies_hz)

    def point_key(self, ci: int, fi: int) -> str:
        """Hash of what defines point (ci, fi): the boom file, the pump file (its content), the pose, the frequency,
        the engine (and duration). Without a pump file the hash is the one of the sweeps before pump files."""
        c = self.configurations[ci]
        spec = {"boom": self._boom_hash, "angles_deg": list(c.angles_deg),
                "frequency_hz": self.frequencies_hz[fi], "engine": self.engine,
                "duration_s": self.duration_s if self.engine == "time" else None, "n_harmonics": N_HARMONICS,
                "head_step_m": HEAD_STEP_M if self.engine == "linear" else None}
        if self.pump_file is not None:
            spec["pump"] = self._pump_hash
        if self.steady_tolerance is not None and self.engine == "time":
            spec["steady_tolerance"] = self.steady_tolerance
        if not self.planar:  # (a spatial point before the lateral quantities had no slew: it is not reused)
            spec["slew_deg"] = c.slew_deg
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]

    @cached_property
    def _boom_hash(self) -> str:
        return hashlib.sha256(self.boom_source.encode()).hexdigest()

    @cached_property
    def _pump_hash(self) -> str:
        return hashlib.sha256(self.pump_source.encode()).hexdigest()


# ------------------------------------------------------------------------------------------------ point records
class DamagedRecord(ValueError):
    """A stored record (point file, row file, spectrum cache entry) that cannot be used; the message says why."""


def is_number(x) -> bool:
    """A JSON number (int or float, not a boolean)."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


_JSON_KINDS = {dict: "object", list: "array", str: "string", int: "number", float: "number", bool: "boolean",
               type(None): "null"}


def parse_json_record(raw: bytes) -> dict:
    """Bytes of a stored record as a JSON object, or `DamagedRecord` (not UTF-8, truncated, not an object)."""
    try:
        rec = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DamagedRecord("not UTF-8") from None
    except ValueError:
        raise DamagedRecord("truncated or not JSON" if raw.strip() else "empty") from None
    if not isinstance(rec, dict):
        raise DamagedRecord(f"a JSON {_JSON_KINDS.get(type(rec), 'value')}, not an object")
    return rec


def check_point_record(rec: dict, key: str, quantities=tuple(QUANTITIES)) -> dict:
    """``rec`` if it is the record of the point ``key``: its key, then either an error (a string) or every
    quantity of ``quantities`` (numbers; default `QUANTITIES`, a spatial sweep's `SweepSpec.quantities`), the
    natural frequencies and the `SECTION_QUANTITIES` (lists of numbers); else `DamagedRecord`."""
    if not isinstance(rec, dict):
        raise DamagedRecord(f"a JSON {_JSON_KINDS.get(type(rec), 'value')}, not an object")
    if "key" not in rec:
        raise DamagedRecord("no 'key'")
    if rec["key"] != key:
        raise DamagedRecord("another point's key")
    if "error" in rec:
        if not isinstance(rec["error"], str):
            raise DamagedRecord("'error' is not a string")
        return rec
    for q in (*quantities, "natural_frequencies_hz"):
        if q not in rec:
            raise DamagedRecord(f"no {q!r}")
    for q in quantities:
        if not is_number(rec[q]):
            raise DamagedRecord(f"{q!r} is a {_JSON_KINDS.get(type(rec[q]), 'value')}, not a number")
    nat = rec["natural_frequencies_hz"]
    if not (isinstance(nat, list) and all(is_number(x) for x in nat)):
        raise DamagedRecord("'natural_frequencies_hz' is not a list of numbers")
    for q in SECTION_QUANTITIES:
        v = rec.get(q)
        if not (isinstance(v, list) and all(is_number(x) for x in v)):
            raise DamagedRecord(f"{q!r} is not a list of numbers")
    return rec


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
        out.append(Configuration(name, tuple(float(a) for a in np.degrees(boom.configurations[name])),
                                 slew_deg=_slew_deg(boom, name)))
    if len(set(names)) != len(names):
        raise InputError("--configs: a configuration is listed twice")
    return tuple(out)


def _slew_deg(boom: Boom, name: str | None) -> float:
    """A named configuration's slew angle in degrees as the file gives it (the round trip through radians
    rounded off: 30, not 29.999999999999996)."""
    return round(math.degrees(boom.slew_rad(name)), 9) + 0.0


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
            out.append(Configuration(f"{name}={v:.4g}", tuple(float(a) for a in q), float(v),
                                     _slew_deg(boom, None)))
    else:
        raise InputError(f"--family: unknown parameter {name!r}; use reach or a joint name ({', '.join(joints)})")
    for c in out:
        check_angles(boom, np.radians(c.angles_deg), f"--family {c.label}")
    return name, tuple(out)


def make_spec(boom_path=None, configs: str | None = None, family: str | None = None, frequencies: str = "0.2:0.5:0.01",
              engine: str = "linear", duration_s: float | None = None, pump_file: str | None = None,
              steady_tolerance: float | None = None) -> SweepSpec:
    """Validate a sweep's inputs (the command line's), one `InputError` line per problem. ``pump_file`` (--pump):
    a pump parameter file or a shipped name (high-output); its maximum stroke frequency bounds the frequencies.
    ``steady_tolerance`` (--steady): time engine only, a fraction in (0, 0.2]; ``duration_s`` is then the cap."""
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
    if steady_tolerance is not None:
        if engine != "time":
            raise InputError("--steady: needs --engine time (the linear engine is steady by construction)")
        if not (math.isfinite(steady_tolerance) and 0.0 < steady_tolerance <= 0.2):
            raise InputError(f"--steady: must be a tolerance in (0, 0.2] (a fraction: 0.005 is 0.5 %), got "
                             f"{steady_tolerance:g}")
        steady_tolerance = float(steady_tolerance)
    if duration_s is None:
        duration_s = 110.0
    if steady_tolerance is not None:
        if not (math.isfinite(duration_s) and 10.0 <= duration_s <= 3600.0):
            raise InputError(f"--duration: the cap of a steady point must be from 10 to 3600 s, got {duration_s:g}")
    elif not (math.isfinite(duration_s) and STEADY_WINDOW_S + 20.0 <= duration_s <= 3600.0):
        raise InputError(f"--duration: must be from {STEADY_WINDOW_S + 20:g} to 3600 s (the steady window is the last "
                         f"{STEADY_WINDOW_S:g} s), got {duration_s:g}")
    return SweepSpec(str(path), confs, freqs, engine, float(duration_s), fam, boom.source, pump_file, pump_source,
                     steady_tolerance, boom.planar)
