"""Scenarios of the co-simulation: what the operator and the pump do, as data (TOML), validated at the edge.

A scenario file::

    name = "pumping"
    boom = "boom40"            # boom file or a name in models/ (default boom40)
    config = "long-span"       # starting configuration (or angles_deg = [...])
    duration_s = 60.0
    pipe_filled = true         # optional: override the boom file
    coupling_step_s = 0.02     # pump/boom exchange interval (a multiple of the boom's time step)
    sample_rate_hz = 50.0      # output sampling (its interval a multiple of the coupling step)
    pump_file = "high-output"  # optional: pump parameter file (TOML overrides of pump/defaults.toml; a relative
                               # path is relative to this file) or a shipped name (high-output); default: defaults

    [pump]                     # omit for no pumping (line full, pump stopped)
    stroke_frequency_hz = 0.40 # or oil_flow_m3_s = ..., or profile = [[t_s, f_hz], ...]
    start_s = 0.0
    ramp_s = 5.0               # smooth start: the oil flow rises over ramp_s (raised cosine)

    [[movements]]              # stroke command profiles, in order; each moves to a target pose and stops
    start_s = 1.0
    duration_s = 2.0
    delta_deg = [4.0, 0, 0, 0, 0]   # change of the joint angles, or to_config = "high-reach", or angles_deg = [...]

    [[tip_moves]]              # moves of the tip (end-hose outlet, or link-5 tip) along straight lines, in order
    start_s = 1.0              # (boompump.motion: inverse kinematics with limits and sag compensation; run by
    duration_s = 3.0           #  boompump.motion.simulate, e.g. `boompump motion-eval`)
    by_m = [-5.0, 0.0]         # or to_m = [x, z] (world, m)
    posture = "minimum-motion" # or "near:<config>", "link1-still" (how the five joints share the move)

    tip_velocity = [[0.0, 0.0, 0.0], [1.0, -0.5, 0.0], [5.0, -0.5, 0.0], [6.0, 0.0, 0.0]]  # joystick: [t_s, vx, vz]

    [[slews]]                  # slew angle commands of a spatial boom (boompump.cosim.slew), in order
    start_s = 1.0
    duration_s = 7.0
    to_deg = 30.0              # or by_deg = ... (relative to the previous target)
    profile = "trapezoidal"    # or "minimum-jerk" (default); checked against the boom file's [slew] limits

Movements are realised as minimum-jerk profiles of the stroke commands between the trimmed commands that
hold the start and target poses in static equilibrium (so a movement ends at rest in its target pose).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from boompump import models
from boompump.errors import InputError
from boompump.io import read_toml
from boompump.cosim.slew import SlewMove, parse_slews
from boompump.tables import Table


@dataclass(frozen=True)
class Movement:
    start_s: float
    duration_s: float
    delta_deg: tuple[float, ...] | None = None
    to_config: str | None = None
    angles_deg: tuple[float, ...] | None = None


@dataclass(frozen=True)
class TipMove:
    """A straight-line move of the tip (``[[tip_moves]]``): to ``to_m`` or by ``by_m`` (x, z, m) over ``duration_s``."""

    start_s: float
    duration_s: float
    to_m: tuple[float, ...] | None = None
    by_m: tuple[float, ...] | None = None
    posture: str = "minimum-motion"


@dataclass(frozen=True)
class PumpSchedule:
    stroke_frequency_hz: float | None = None
    oil_flow_m3_s: float | None = None
    profile: tuple[tuple[float, float], ...] | None = None  # (t_s, stroke frequency Hz)
    start_s: float = 0.0
    ramp_s: float = 5.0

    def frequency_at(self, t: float, f_nominal: float) -> float:
        """Stroke frequency target at time t (before the ramp factor), Hz."""
        if self.profile:
            ts, fs = zip(*self.profile)
            return float(np.interp(t, ts, fs))
        return f_nominal

    def ramp(self, t: float) -> float:
        """Raised-cosine start factor 0..1 on the oil flow."""
        if t < self.start_s:
            return 0.0
        if self.ramp_s <= 0.0 or t >= self.start_s + self.ramp_s:
            return 1.0
        return 0.5 - 0.5 * math.cos(math.pi * (t - self.start_s) / self.ramp_s)


@dataclass(frozen=True)
class Scenario:
    name: str
    boom: str | None
    config: str | None
    angles_deg: tuple[float, ...] | None
    duration_s: float
    pipe_filled: bool | None
    coupling_step_s: float
    sample_rate_hz: float
    pump: PumpSchedule | None
    movements: tuple[Movement, ...] = field(default_factory=tuple)
    source: str = ""
    pump_file: str | None = None  # pump parameter file (TOML overrides of the defaults); None: the defaults
    controller: tuple[str, tuple[tuple[str, object], ...]] | None = None  # (name, parameters) of [controller]
    slews: tuple[SlewMove, ...] = ()  # [[slews]]: the slew angle commands (a spatial boom's; boompump.cosim.slew)
    tip_moves: tuple[TipMove, ...] = ()  # [[tip_moves]]: straight tip moves (boompump.motion)
    tip_velocity: tuple[tuple[float, float, float], ...] | None = None  # joystick profile (t_s, vx, vz), m/s
    force_step_s: float = 0.005  # the pipe forces' hold interval within a coupling step (`LineCoupling.hold_block`)

    @property
    def pumping(self) -> bool:
        return self.pump is not None


def builtin_pumps() -> dict[str, Path]:
    """Pump parameter files shipped in pump/ (besides the defaults): name -> path."""
    from importlib import resources

    root = Path(str(resources.files("boompump.pump")))
    return {p.stem: p for p in sorted(root.glob("*.toml")) if p.name != "defaults.toml"}


def resolve_pump_file(value, option: str, base_dir=None) -> str:
    """A pump parameter file given as a path (relative to ``base_dir`` if given) or a shipped name (high-output),
    loaded and validated here: its absolute path, or one `InputError` line naming ``option``."""
    from boompump.pump.config import load_pump

    if not isinstance(value, (str, Path)) or not str(value).strip():
        raise InputError(f"{option}: must be a pump parameter file (TOML) or a shipped name, got {value!r}")
    p = Path(value).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    shipped = builtin_pumps()
    if not p.exists() and not Path(value).suffix and str(value) in shipped:
        p = shipped[str(value)]
    if not p.is_file():
        raise InputError(f"{option}: no such pump parameter file {str(value)!r}"
                         + (f" (shipped: {', '.join(shipped)})" if shipped else ""))
    try:
        load_pump(p)
    except InputError as exc:
        raise InputError(f"{option}: {exc}") from None
    return str(p.resolve())


def parse_scenario(data: dict, name: str = "scenario", source: str = "", base_dir=None) -> Scenario:
    """A validated `Scenario` from a scenario file's data; ``base_dir`` is the file's folder (relative pump_file
    paths are resolved against it; default: the working directory)."""
    top = Table(data, "", docs="docs/scenario-file.md")
    name = top.string("name", name)
    boom = top.string("boom", "") or None
    config = top.string("config", "") or None
    angles = top.raw("angles_deg", None)
    if angles is not None:
        if config:
            raise InputError("angles_deg: give either config or angles_deg, not both")
        angles = Table({"angles_deg": angles}, "").vector("angles_deg", len(angles) if isinstance(angles, list) else 0)
    duration = top.number("duration_s", positive=True)
    if duration > 24 * 3600:
        raise InputError(f"duration_s: must be at most 86400 s, got {duration:g}")
    filled = top.raw("pipe_filled", None)
    if filled is not None and not isinstance(filled, bool):
        raise InputError(f"pipe_filled: must be true or false, got {filled!r}")
    coupling = top.number("coupling_step_s", 0.02, positive=True)
    force_step = top.number("force_step_s", min(0.005, coupling), positive=True)
    blocks = coupling / force_step
    if force_step > coupling or abs(blocks - round(blocks)) > 1e-6:
        raise InputError(f"force_step_s: must divide coupling_step_s ({coupling:g} s), got {force_step:g}")
    rate = top.number("sample_rate_hz", 50.0, positive=True)
    pump_file = top.raw("pump_file", None)
    if pump_file is not None:
        pump_file = resolve_pump_file(pump_file, "pump_file", base_dir)
    pump = None
    pt = top.table("pump", None)
    if pt is not None:
        f = pt.number("stroke_frequency_hz", None, positive=True) if pt.has("stroke_frequency_hz") else None
        q = pt.number("oil_flow_m3_s", None, positive=True) if pt.has("oil_flow_m3_s") else None
        prof = pt.raw("profile", None)
        if prof is not None:
            ok = isinstance(prof, list) and len(prof) >= 1 and all(
                isinstance(r, list) and len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            and math.isfinite(x) for x in r) for r in prof)
            if not ok or any(r[1] <= 0 for r in prof) or any(b[0] <= a[0] for a, b in zip(prof, prof[1:])):
                raise InputError("pump.profile: must be [[t_s, stroke_frequency_hz], ...] with increasing times and "
                                 "positive frequencies")
            prof = tuple((float(a), float(b)) for a, b in prof)
        start, ramp = pt.number("start_s", 0.0, nonneg=True), pt.number("ramp_s", 5.0, nonneg=True)
        pt.done()  # a misspelt key is named before the one-of check below could hide it
        if sum(x is not None for x in (f, q, prof)) != 1:
            raise InputError("pump: give exactly one of stroke_frequency_hz, oil_flow_m3_s, profile")
        pump = PumpSchedule(f, q, prof, start, ramp)
    movements = []
    for t in top.array("movements", []):
        targets = [k for k in ("delta_deg", "to_config", "angles_deg") if t.has(k)]
        if len(targets) != 1:
            raise InputError(f"{t.path}: give exactly one of delta_deg, to_config, angles_deg")
        kind = targets[0]
        raw = t.raw(kind)
        if kind == "to_config":
            value = t.string("to_config")
            mv = Movement(t.number("start_s", nonneg=True), t.number("duration_s", positive=True), to_config=value)
        else:
            n = len(raw) if isinstance(raw, list) else 0
            vec = t.vector(kind, max(n, 1))
            mv = Movement(t.number("start_s", nonneg=True), t.number("duration_s", positive=True), **{kind: vec})
        t.done()
        movements.append(mv)
    _check_in_order(movements, "movements: movement")
    slews = parse_slews(top)
    tip_moves, tip_velocity = _parse_tip_moves(top, movements)
    controller = None
    ct = top.table("controller", None)
    if ct is not None:
        from boompump.controllers import CONTROLLERS

        cname = ct.string("name")
        if cname not in CONTROLLERS:
            raise InputError(f"controller.name: must be one of {', '.join(CONTROLLERS)}, got {cname!r}")
        params = {}
        for key in list(ct.data):
            if key == "name":
                continue
            value = ct.raw(key)
            if not isinstance(value, (int, float)):  # (bool is an int)
                raise InputError(f"controller.{key}: must be a number or true/false, got {value!r}")
            if not isinstance(value, bool) and not math.isfinite(value):
                raise InputError(f"controller.{key}: must be finite, got {value!r}")
            params[key] = value
        ct.done()
        from boompump.controllers import check_parameters

        check_parameters(cname, params)
        controller = (cname, tuple(sorted(params.items())))
    top.done()
    return Scenario(name, boom, config, angles, duration, filled, coupling, rate, pump, tuple(movements), source,
                    pump_file, controller, slews, tip_moves, tip_velocity, force_step)


def _finite_list(value, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)


def _check_in_order(moves, what: str) -> None:
    """Each move starts after the previous one ends (one line naming the first that does not)."""
    for a, b in zip(moves, moves[1:]):
        if b.start_s < a.start_s + a.duration_s:
            raise InputError(f"{what} starting at {b.start_s:g} s overlaps the previous one "
                             f"(ends at {a.start_s + a.duration_s:g} s)")


def _parse_tip_moves(top: Table, movements) -> tuple[tuple[TipMove, ...], tuple | None]:
    """``[[tip_moves]]`` and ``tip_velocity`` (module doc), checked here for form; targets, limits and speeds are
    checked by `boompump.motion` before the run."""
    moves = []
    for t in top.array("tip_moves", []):
        targets = [k for k in ("to_m", "by_m") if t.has(k)]
        if len(targets) != 1:
            raise InputError(f"{t.path}: give exactly one of to_m, by_m")
        kind = targets[0]
        raw = t.raw(kind)
        if not _finite_list(raw, 2):
            raise InputError(f"{t.path}.{kind}: must be [x, z] in metres (two finite numbers; a planar boom), got {raw!r}")
        posture = t.string("posture", "minimum-motion")
        mv = TipMove(t.number("start_s", nonneg=True), t.number("duration_s", positive=True),
                     **{kind: tuple(float(x) for x in raw)}, posture=posture)
        t.done()
        moves.append(mv)
    _check_in_order(moves, "tip_moves: the move")
    prof = top.raw("tip_velocity", None)
    if prof is not None:
        if not (isinstance(prof, list) and len(prof) >= 2 and all(_finite_list(r, 3) for r in prof)) or any(
                b[0] <= a[0] for a, b in zip(prof, prof[1:])) or prof[0][0] < 0:
            raise InputError("tip_velocity: must be [[t_s, vx_m_s, vz_m_s], ...] (at least two rows, increasing "
                             "times from 0 s, finite numbers)")
        if any(math.hypot(r[1], r[2]) > 2.0 for r in prof):
            raise InputError("tip_velocity: a tip speed above 2 m/s (an operator's joystick gives at most about 1 m/s)")
        prof = tuple((float(a), float(b), float(c)) for a, b, c in prof)
        if moves and prof[0][0] < moves[-1].start_s + moves[-1].duration_s:
            raise InputError("tip_velocity: must start after the last of the tip_moves ends")
    if (moves or prof) and movements:
        raise InputError("tip_moves: give either joint-space [[movements]] or tip moves ([[tip_moves]], "
                         "tip_velocity), not both")
    return tuple(moves), prof


def builtin_scenarios() -> dict[str, Path]:
    """Scenario files shipped in models/: name -> path."""
    root = models.path("")
    return {p.name[: -len(".scenario.toml")]: p for p in sorted(Path(root).glob("*.scenario.toml"))}


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario file, or a built-in one by name (movement, pumping, moving-pumping, slew)."""
    builtins = builtin_scenarios()
    p = builtins.get(str(path_or_name), Path(path_or_name))
    text, data = read_toml(p, "--scenario", "scenario file", f" (built-in: {', '.join(builtins)})")
    try:
        return parse_scenario(data, name=p.name.split(".")[0], source=text, base_dir=p.parent)
    except InputError as exc:
        raise InputError(f"{p.name}: {exc}") from None


def pumping_scenario(config: str | None, frequency_hz: float, duration_s: float) -> Scenario:
    """Steady pumping in a configuration (the command line's --config/--pump-frequency)."""
    text = (f'name = "pumping"\nconfig = "{config or ""}"\nduration_s = {duration_s!r}\n'
            f"[pump]\nstroke_frequency_hz = {frequency_hz!r}\nramp_s = 5.0\n")
    return parse_scenario(tomllib.loads(text), source=text)


def scenario_from_options(scenario=None, config: str | None = None, pump_frequency_hz: float | None = None,
                          duration_s: float | None = None, default_duration_s: float = 60.0,
                          pump_file: str | None = None) -> Scenario:
    """The scenario a command line asks for: a file or built-in name, or steady pumping in a configuration;
    ``pump_file`` (--pump: a pump parameter file or a shipped name) replaces the scenario's."""
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"--duration: must be a positive number of seconds, got {duration_s}")
    if pump_file is not None:
        pump_file = resolve_pump_file(pump_file, "--pump")
    if scenario is not None:
        if config is not None or pump_frequency_hz is not None:
            raise InputError("--scenario: give either --scenario or --config/--pump-frequency, not both")
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if duration_s is not None:
            sc = dataclasses.replace(sc, duration_s=duration_s)
        return dataclasses.replace(sc, pump_file=pump_file) if pump_file is not None else sc
    f = 0.40 if pump_frequency_hz is None else pump_frequency_hz
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"--pump-frequency: must be a positive number of Hz, got {f}")
    from boompump.pump.config import load_pump
    from boompump.pump.oil_side import max_stroke_frequency_hz

    f_max = max_stroke_frequency_hz(load_pump(pump_file))
    if f > f_max * (1.0 + 1e-12):
        raise InputError(f"--pump-frequency: {f:g} Hz is beyond the pump's maximum stroke frequency {f_max:.3f} Hz"
                         + (" (--pump FILE: a pump with a higher rating, e.g. --pump high-output)"
                            if pump_file is None else ""))
    sc = pumping_scenario(config, f, duration_s or default_duration_s)
    return dataclasses.replace(sc, pump_file=pump_file) if pump_file is not None else sc
