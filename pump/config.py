"""Pump parameters: one dataclass, loaded from TOML and validated once at the edge.

`load_pump(path=None)` reads ``pump/defaults.toml`` (or a user file whose keys override the defaults) and returns a
`PumpParameters`. Every bad value raises `boompump.errors.InputError` with one line naming the key.
Pressures are gauge, Pa; lengths m; flows m3/s.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from boompump.errors import InputError
from boompump.io import read_text

DEFAULTS_FILE = "defaults.toml"

# key -> (section, lower, upper, lower_inclusive); upper is inclusive.
_RULES: dict[str, tuple[str, float, float, bool]] = {
    "delivery_bore_m": ("delivery", 0.0, 1.0, False),
    "stroke_m": ("delivery", 0.0, 10.0, False),
    "replenishment": ("delivery", 0.0, 1.0, False),
    "max_output_m3_per_h": ("delivery", 0.0, 1000.0, False),
    "max_concrete_pressure_pa": ("delivery", 0.0, 1.0e8, False),
    "piston_mass_kg": ("delivery", 0.0, 1.0e4, False),
    "inclination_deg": ("delivery", -45.0, 45.0, True),
    "cylinder_bore_m": ("hydraulics", 0.0, 1.0, False),
    "rod_diameter_m": ("hydraulics", 0.0, 1.0, False),
    "bulk_modulus_pa": ("hydraulics", 1.0e7, 1.0e10, True),
    "oil_density_kg_m3": ("hydraulics", 0.0, 2000.0, False),
    "dead_volume_m3": ("hydraulics", 0.0, 1.0, False),
    "tank_pressure_pa": ("hydraulics", 0.0, 2.0e6, True),
    "valve_cv_m2": ("hydraulics", 0.0, 1.0, False),
    "duct_cv_m2": ("hydraulics", 0.0, 1.0, True),
    "duct_port_m": ("hydraulics", 0.0, 1.0, True),
    "slave_leak_m3_s_pa": ("hydraulics", 0.0, 1.0e-8, True),
    "relief_override_pa": ("hydraulics", 0.0, 1.0e8, False),
    "slave_relief_pressure_pa": ("hydraulics", 0.0, 1.0e8, False),
    "slave_relief_override_pa": ("hydraulics", 0.0, 1.0e8, False),
    "efflux_regularisation_pa": ("hydraulics", 0.0, 1.0e7, False),
    "end_clearance_m": ("hydraulics", 0.0, 1.0, False),
    "cushion_stiffness_n_m": ("hydraulics", 0.0, 1.0e10, False),
    "cushion_damping_n_s_m": ("hydraulics", 0.0, 1.0e9, True),
    "cushion_length_m": ("hydraulics", 0.0, 0.5, True),
    "impact_duration_s": ("concrete", 0.0, 0.1, False),
    "cushion_leak_damping_n_s_m": ("hydraulics", 0.0, 1.0e8, True),
    "cushion_throttle_n_s2_m2": ("hydraulics", 0.0, 1.0e8, True),
    "coulomb_n": ("friction", 0.0, 1.0e6, True),
    "static_n": ("friction", 0.0, 1.0e6, True),
    "stribeck_velocity_m_s": ("friction", 0.0, 10.0, False),
    "sigma0_n_m": ("friction", 0.0, 1.0e10, False),
    "sigma1_n_s_m": ("friction", 0.0, 1.0e8, True),
    "sigma2_n_s_m": ("friction", 0.0, 1.0e8, True),
    "swing_time_s": ("changeover", 0.0, 2.0, False),
    "valve_closing_time_s": ("changeover", 0.0, 1.0, True),
    "sensor_offset_m": ("changeover", 0.0, 1.0, True),
    "concrete_density_kg_m3": ("concrete", 0.0, 5000.0, False),
    "pipe_diameter_m": ("concrete", 0.0, 1.0, False),
    "pipeline_length_m": ("concrete", 0.0, 2000.0, False),
    "friction_k1_pa_m": ("concrete", 0.0, 1.0e7, True),
    "friction_k2_pa_s_m2": ("concrete", 0.0, 1.0e8, True),
    "yield_regularisation_m_s": ("concrete", 0.0, 1.0, False),
    "stroke_frequency_hz": ("operation", 0.0, 10.0, False),
    "internal_step_s": ("operation", 0.0, 0.01, False),
    "event_refinement_s": ("operation", 0.0, 1.0, True),
    "event_refinement_factor": ("operation", 1.0, 64.0, True),
    "max_internal_step_s": ("operation", 0.0, 0.1, False),
    "adaptive_pressure_change_pa": ("operation", 0.0, 1.0e7, False),
    "adaptive_velocity_change_m_s": ("operation", 0.0, 10.0, False),
    "gravity_m_s2": ("operation", 0.0, 100.0, True),
    "atmospheric_pressure_pa": ("operation", 0.0, 2.0e5, False),
    # [line]: the compressible concrete line (boompump.pump.line; used when line.model = "compressible")
    "air_fraction": ("line", 0.0, 0.5, True),
    "fill_void_fraction": ("line", 0.0, 0.5, True),
    "matrix_bulk_modulus_pa": ("line", 1.0e6, 1.0e12, True),
    "wall_modulus_pa": ("line", 1.0e8, 1.0e13, True),
    "wall_thickness_m": ("line", 0.0, 0.1, False),
    "cells": ("line", 4.0, 2000.0, True),
    "static_yield_stress_pa": ("line", 0.0, 1.0e4, True),
    "exchange_step_s": ("line", 0.0, 0.02, False),
}

# Keys whose value is one of a few words: key -> (section, TOML key, allowed).
_CHOICES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "line_model": ("line", "model", ("rigid", "compressible")),
}
LINE_MODELS = _CHOICES["line_model"][2]


@dataclass(frozen=True)
class PumpParameters:
    """All parameters of the pump model (see pump/defaults.toml for sources). Gauge pressures, SI units."""

    delivery_bore_m: float
    stroke_m: float
    replenishment: float
    max_output_m3_per_h: float
    max_concrete_pressure_pa: float
    piston_mass_kg: float
    inclination_deg: float
    cylinder_bore_m: float
    rod_diameter_m: float
    bulk_modulus_pa: float
    oil_density_kg_m3: float
    dead_volume_m3: float
    tank_pressure_pa: float
    valve_cv_m2: float
    duct_cv_m2: float
    duct_port_m: float
    slave_leak_m3_s_pa: float
    relief_override_pa: float
    slave_relief_pressure_pa: float
    slave_relief_override_pa: float
    efflux_regularisation_pa: float
    end_clearance_m: float
    cushion_stiffness_n_m: float
    cushion_damping_n_s_m: float
    cushion_length_m: float
    impact_duration_s: float
    cushion_leak_damping_n_s_m: float
    cushion_throttle_n_s2_m2: float
    coulomb_n: float
    static_n: float
    stribeck_velocity_m_s: float
    sigma0_n_m: float
    sigma1_n_s_m: float
    sigma2_n_s_m: float
    swing_time_s: float
    valve_closing_time_s: float
    sensor_offset_m: float
    concrete_density_kg_m3: float
    pipe_diameter_m: float
    pipeline_length_m: float
    friction_k1_pa_m: float
    friction_k2_pa_s_m2: float
    yield_regularisation_m_s: float
    stroke_frequency_hz: float
    internal_step_s: float
    event_refinement_s: float
    event_refinement_factor: float
    max_internal_step_s: float
    adaptive_pressure_change_pa: float
    adaptive_velocity_change_m_s: float
    gravity_m_s2: float
    atmospheric_pressure_pa: float
    air_fraction: float
    fill_void_fraction: float
    matrix_bulk_modulus_pa: float
    wall_modulus_pa: float
    wall_thickness_m: float
    cells: float
    static_yield_stress_pa: float
    exchange_step_s: float
    line_model: str = "rigid"

    @property
    def compressible(self) -> bool:
        """True when the concrete line is the compressible, distributed one (line.model = "compressible")."""
        return self.line_model == "compressible"

    # Derived areas, m2.
    @property
    def delivery_area_m2(self) -> float:
        return math.pi / 4.0 * self.delivery_bore_m**2

    @property
    def piston_area_m2(self) -> float:
        """Piston-side (full bore) area of a drive cylinder, m2."""
        return math.pi / 4.0 * self.cylinder_bore_m**2

    @property
    def annulus_area_m2(self) -> float:
        """Rod-side (annulus) area of a drive cylinder, m2."""
        return math.pi / 4.0 * (self.cylinder_bore_m**2 - self.rod_diameter_m**2)

    @property
    def pipe_area_m2(self) -> float:
        return math.pi / 4.0 * self.pipe_diameter_m**2

    @property
    def relief_pressure_pa(self) -> float:
        """Main relief setting on the oil side that caps the concrete pressure at max_concrete_pressure_pa."""
        return self.max_concrete_pressure_pa * self.delivery_area_m2 / self.piston_area_m2

    def replace(self, **changes: float) -> "PumpParameters":
        """A validated copy with some values changed (keys as in the TOML file)."""
        values = dataclasses.asdict(self)
        for key in changes:
            if key not in values:
                raise InputError(f"unknown pump parameter {key!r}")
        values.update(changes)
        return _build(values)


def _check(key: str, value: object) -> float:
    section, lo, hi, lo_inclusive = _RULES[key]
    name = f"{section}.{key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be finite, got {value}")
    ok_lo = value >= lo if lo_inclusive else value > lo
    if not ok_lo or value > hi:
        bracket = "[" if lo_inclusive else "("
        raise InputError(f"{name} must be in {bracket}{lo:g}, {hi:g}], got {value:g}")
    return value


def _choice(key: str, value: object) -> str:
    section, toml_key, allowed = _CHOICES[key]
    if value not in allowed:
        raise InputError(f"{section}.{toml_key} must be one of {', '.join(repr(a) for a in allowed)}, got {value!r}")
    return str(value)


def _build(values: dict[str, object]) -> PumpParameters:
    checked: dict[str, object] = {key: _check(key, values[key]) for key in _RULES}
    checked.update({key: _choice(key, values.get(key, "rigid")) for key in _CHOICES})
    if checked["cells"] != int(checked["cells"]):
        raise InputError(f"line.cells must be a whole number, got {checked['cells']:g}")
    params = PumpParameters(**checked)
    if params.rod_diameter_m >= params.cylinder_bore_m:
        raise InputError("hydraulics.rod_diameter_m must be smaller than hydraulics.cylinder_bore_m")
    if params.static_n < params.coulomb_n:
        raise InputError("friction.static_n must be at least friction.coulomb_n")
    if params.dead_volume_m3 <= params.piston_area_m2 * params.end_clearance_m:
        raise InputError("hydraulics.dead_volume_m3 must exceed piston area x end_clearance_m (chamber volume > 0)")
    if params.valve_closing_time_s > params.swing_time_s:
        raise InputError("changeover.valve_closing_time_s must not exceed changeover.swing_time_s")
    if params.cushion_length_m >= params.stroke_m / 2.0:
        raise InputError("hydraulics.cushion_length_m must be less than half of delivery.stroke_m")
    if params.sensor_offset_m >= params.stroke_m / 2.0:
        raise InputError("changeover.sensor_offset_m must be less than half of delivery.stroke_m")
    return params


def _read(path: Path) -> dict:
    """A pump parameter file's tables (missing, a folder, not UTF-8 text, malformed: one `InputError` line)."""
    text = read_text(Path(path), "pump parameters", "pump parameter file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"pump parameter file {str(path)!r}: {exc}") from None


def _flatten(data: dict, source: str) -> dict[str, object]:
    flat: dict[str, object] = {}
    for section, table in data.items():
        if not isinstance(table, dict):
            raise InputError(f"{source}: top-level key {section!r} must be a [section]")
        for key, value in table.items():
            choice = next((k for k, (sec, tk, _) in _CHOICES.items() if sec == section and tk == key), None)
            if choice is not None:
                flat[choice] = value
                continue
            rule = _RULES.get(key)
            if rule is None or rule[0] != section:
                raise InputError(f"{source}: unknown pump parameter {section}.{key}")
            flat[key] = value
    return flat


def load_pump(path: str | Path | None = None) -> PumpParameters:
    """Load pump parameters: the defaults, overridden by the keys of the TOML file at ``path`` if given."""
    with resources.as_file(resources.files("boompump.pump") / DEFAULTS_FILE) as default_path:
        values = _flatten(_read(default_path), DEFAULTS_FILE)
    missing = set(_RULES) - set(values)
    if missing:
        raise InputError(f"{DEFAULTS_FILE} lacks {sorted(missing)[0]}")
    if path is not None:
        values.update(_flatten(_read(Path(path)), str(path)))
    return _build(values)
