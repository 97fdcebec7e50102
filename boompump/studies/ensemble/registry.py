"""The registry of uncertain parameters (``models/uncertainty.toml``, documented in docs/uncertainty.md): data,
validated once when loaded.

Each parameter has a nominal (today's value in the boom or pump file, or 1 for a scale factor), a range
[low, high] holding the nominal, a distribution ("uniform", or "log-uniform": the logarithm uniform), a source, and
the file keys it overrides (``applies_to``): boom-file keys ``boom:<table>.<key>`` (``[]`` for every entry of an
array of tables: ``boom:joints[].cylinder.bulk_modulus_pa``) or pump-file keys ``pump:<section>.<key>``; with
``mode = "value"`` the sample replaces each key's value, with ``mode = "scale"`` it multiplies it. ``[[planned]]``
entries name the parameters the new physics will add (listed, not sampled). ``[calibration]`` says whether each
member's EI is rescaled to hold the nominal first natural frequency. Every problem is one `InputError` line naming
the field, e.g. ``uncertainty.toml: parameters[2].low: must be below high (0.95), got 0.97``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from boompump import models
from boompump.boom.boomfile import RANGES, range_of
from boompump.errors import InputError
from boompump.io import read_toml
from boompump.tables import Table

DOCS = "docs/uncertainty.md"
REGISTRY_FILE = "uncertainty.toml"
DISTRIBUTIONS = ("uniform", "log-uniform")
MODES = ("value", "scale")

#: Boom-file keys a parameter may override, with the range the boom file allows for them (`boomfile.RANGES`, one
#: source): key -> (lowest, highest, lowest allowed itself).
BOOM_KEYS: dict[str, tuple[float, float, bool]] = {key: range_of(key) for key in RANGES}


@lru_cache(maxsize=1)
def pump_sections() -> dict[str, str]:
    """Pump parameter -> its section in pump/defaults.toml (the pump file's keys are ``[section] key``)."""
    with resources.as_file(resources.files("boompump.pump") / "defaults.toml") as p:
        data = tomllib.loads(Path(p).read_text(encoding="utf-8"))
    return {key: section for section, table in data.items() for key in table}


@dataclass(frozen=True)
class Parameter:
    """One uncertain parameter: its range, distribution, source and the file keys it overrides."""

    name: str
    description: str
    unit: str
    nominal: float
    low: float
    high: float
    distribution: str  # "uniform" | "log-uniform"
    mode: str  # "value": the sample replaces each key's value; "scale": it multiplies it
    applies_to: tuple[str, ...]  # "boom:<path>" | "pump:<section>.<key>"
    source: str

    def from_unit(self, u):
        """The parameter's value at the quantile ``u`` in [0, 1) of its distribution (scalar or array)."""
        if self.distribution == "uniform":
            return self.low + u * (self.high - self.low)
        lo, hi = math.log(self.low), math.log(self.high)
        return np.exp(lo + u * (hi - lo))

    @property
    def boom_keys(self) -> tuple[str, ...]:
        return tuple(t[len("boom:"):] for t in self.applies_to if t.startswith("boom:"))

    @property
    def pump_keys(self) -> tuple[str, ...]:
        """Pump parameter names (the key without its section)."""
        return tuple(t.rpartition(".")[2] for t in self.applies_to if t.startswith("pump:"))


@dataclass(frozen=True)
class Planned:
    """A parameter the new physics will add: documented and reported, not sampled."""

    name: str
    unit: str
    low: float
    high: float
    needs: str
    source: str


@dataclass(frozen=True)
class Registry:
    """The validated registry: the sampled parameters in file order, the planned ones, the calibration rule."""

    parameters: tuple[Parameter, ...]
    planned: tuple[Planned, ...]
    hold_first_frequency: bool
    calibration_config: str
    path: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise InputError(f"uncertainty: no parameter {name!r}; known: {', '.join(self.names)}")


_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def _check_target(target, where: str, mode: str, low: float, high: float) -> str:
    if not isinstance(target, str) or ":" not in target:
        raise InputError(f"{where}: must be 'boom:<table>.<key>' or 'pump:<section>.<key>', got {target!r}")
    kind, _, key = target.partition(":")
    if kind == "boom":
        if key not in BOOM_KEYS:
            raise InputError(f"{where}: {target!r} is not a boom-file key a parameter can override; known: "
                             + ", ".join(f"boom:{k}" for k in BOOM_KEYS))
        lo, hi, lo_ok = BOOM_KEYS[key]
        if mode == "value" and (low < lo or (low == lo and not lo_ok) or high > hi):
            raise InputError(f"{where}: the range [{low:g}, {high:g}] leaves the boom file's allowed range of "
                             f"{key} ({'[' if lo_ok else '('}{lo:g}, {hi:g}], docs/boom-file.md)")
        return target
    if kind == "pump":
        section, _, name = key.partition(".")
        sections = pump_sections()
        if name not in sections or sections[name] != section:
            hint = f" (it is pump:{sections[name]}.{name})" if name in sections else ""
            raise InputError(f"{where}: {target!r} is not a pump-file key{hint}; see pump/defaults.toml")
        if mode == "value":
            from boompump.pump.config import load_pump

            base = load_pump()
            for v in (low, high):
                try:
                    base.replace(**{name: v})
                except InputError as exc:
                    raise InputError(f"{where}: the range [{low:g}, {high:g}] is not a valid pump file value: "
                                     f"{exc}") from None
        return target
    raise InputError(f"{where}: must start with 'boom:' or 'pump:', got {target!r}")


def _parameter(t: Table) -> Parameter:
    name = t.string("name")
    if not _NAME.match(name):
        raise InputError(f"{t.path}.name: must be a lower-case identifier (letters, digits, _), got {name!r}")
    description, unit = t.string("description"), t.string("unit")
    nominal, low, high = t.number("nominal"), t.number("low"), t.number("high")
    distribution = t.string("distribution")
    if distribution not in DISTRIBUTIONS:
        raise InputError(f"{t.path}.distribution: must be one of {', '.join(DISTRIBUTIONS)}, got {distribution!r}")
    mode = t.string("mode", "value")
    if mode not in MODES:
        raise InputError(f"{t.path}.mode: must be one of {', '.join(MODES)}, got {mode!r}")
    if not low < high:
        raise InputError(f"{t.path}.low: must be below high ({high:g}), got {low:g}")
    if not low <= nominal <= high:
        raise InputError(f"{t.path}.nominal: must lie in [low, high] = [{low:g}, {high:g}], got {nominal:g}")
    if distribution == "log-uniform" and low <= 0:
        raise InputError(f"{t.path}.low: a log-uniform range must be positive, got {low:g}")
    if mode == "scale" and nominal != 1.0:
        raise InputError(f"{t.path}.nominal: a scale factor's nominal is 1, got {nominal:g}")
    if mode == "scale" and low < 0:
        raise InputError(f"{t.path}.low: a scale factor must be non-negative, got {low:g}")
    targets = t.raw("applies_to", kind="a list of file keys")
    if not isinstance(targets, list) or not targets:
        raise InputError(f"{t.path}.applies_to: must be a non-empty list of 'boom:...' or 'pump:...' keys, "
                         f"got {targets!r}")
    applies = tuple(_check_target(x, f"{t.path}.applies_to[{i}]", mode, low, high) for i, x in enumerate(targets))
    if len(set(applies)) != len(applies):
        raise InputError(f"{t.path}.applies_to: a key is listed twice")
    source = t.string("source")
    if len(source.strip()) < 10:
        raise InputError(f"{t.path}.source: must say where the range comes from (at least a sentence)")
    t.done()
    return Parameter(name, description, unit, nominal, low, high, distribution, mode, applies, source)


def _planned(t: Table) -> Planned:
    name = t.string("name")
    unit = t.string("unit")
    low, high = t.number("low"), t.number("high")
    if not low < high:
        raise InputError(f"{t.path}.low: must be below high ({high:g}), got {low:g}")
    out = Planned(name, unit, low, high, t.string("needs"), t.string("source"))
    t.done()
    return out


def parse_registry(data: dict, path: str = "") -> Registry:
    """A validated `Registry` from a registry file's data (``path`` names the file in ``Registry.path``)."""
    top = Table(data, "", docs=DOCS)
    cal = top.table("calibration", {})
    hold = cal.boolean("hold_first_frequency", True)
    config = cal.string("config", "long-span")
    cal.done()
    params = tuple(_parameter(t) for t in top.array("parameters"))
    if not params:
        raise InputError("parameters: at least one [[parameters]] entry is required")
    names = [p.name for p in params]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise InputError(f"parameters[{i}].name: {n!r} is used twice")
    seen: dict[str, str] = {}
    for p in params:
        for target in p.applies_to:
            if target in seen:
                raise InputError(f"parameters: {target!r} is overridden by both {seen[target]!r} and {p.name!r}")
            seen[target] = p.name
    planned = tuple(_planned(t) for t in top.array("planned", []))
    clash = set(names) & {p.name for p in planned}
    if clash:
        raise InputError(f"planned: {sorted(clash)[0]!r} is also a sampled parameter")
    top.done()
    return Registry(params, planned, hold, config, path)


def load_registry(path: str | Path | None = None) -> Registry:
    """Load and validate a registry file (default: the shipped ``models/uncertainty.toml``)."""
    p = Path(path) if path is not None else models.path(REGISTRY_FILE)
    _, data = read_toml(p, "--uncertainty", "uncertainty registry")
    try:
        return parse_registry(data, str(p))
    except InputError as exc:
        raise InputError(f"{p.name}: {exc}") from None
