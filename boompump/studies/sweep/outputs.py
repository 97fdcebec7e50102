"""A sweep's results on disk: the widest contiguous safe stroke-frequency band per configuration (Hz, tip-5
acceleration RMS under a threshold in m/s²: `safe_band`), the labelled, self-describing netCDF grid (CF-1.8
through xarray: coordinates configuration, frequency, joint, mode; units and long names per variable, the inputs
as attributes: `to_dataset`, `write_netcdf`, `read_sweep`), and `write_sweep`: sweep.nc, summary.json and the maps
of `boompump.studies.sweep.maps` (resonance_map.png, life_map.png) into one folder. A spatial boom's sweep (``planar = false``) adds the lateral response (`LATERAL_QUANTITIES`) to sweep.nc and
summary.json and its map, lateral_map.png (`plot_lateral_map`); a planar sweep's files are those before it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from boompump.io import atomic_netcdf, read_netcdf

from .spec import (HEAD_STEP_M, LATERAL_QUANTITIES, N_HARMONICS, N_MODES, QUANTITIES, RUN_QUANTITIES, SECTION_QUANTITIES,
                   STEADY_WINDOW_S)
from .maps import (_hot_spots, _lateral_offset_m, _lateral_summary, fatigue_life_hours, lateral_note, plot_lateral_map,
                   plot_life_map, plot_resonance_map, safe_band)
from .spectra import pump_parameters

if TYPE_CHECKING:
    from .run import SweepResults

# ------------------------------------------------------------------------------------------------ results on disk

def forcing_of(spec, params) -> str:
    """The concrete-side forcing behind a sweep's numbers: the linear engine's pump spectra are always the rigid
    column's (eqs. 10-11); the time engine runs the co-simulation with the pump file's line.model. With the
    compressible line (the default) the time engine measured 0.7-5.6 dB above the linear engine in long-span and
    high-reach at 0.40-0.47 Hz (README, "The forcing"), the rigid column's time engine within 1 dB of it."""
    if spec.engine == "linear":
        return "rigid column (the linear engine's pump spectra)"
    return "compressible line" if params.compressible else "rigid column"

def to_dataset(results: SweepResults, threshold_m_s2: float,
               written_by: str = "boompump.studies.sweep.outputs.to_dataset"):
    """The labelled grid as an `xarray.Dataset`, CF-1.8: coordinates configuration (its label; the family
    parameter beside it), frequency (Hz), joint (the boom's joint names) and mode (1 = the lowest); every quantity
    with ``units``, ``long_name`` and NaN where a point failed; the inputs as attributes (boom and pump file text
    in UTF-8), so ``ds.tip5_acceleration_rms.sel(configuration="long-span", frequency=0.4, method="nearest")``."""
    import dataclasses
    import tomllib

    import xarray as xr

    from boompump._version import __version__
    from boompump.boom.boomfile import parse_boom
    from boompump.io import history, tidy_dataset
    from boompump.pump import oil_side

    spec = results.spec
    safe, lo, hi = safe_band(results, threshold_m_s2)
    labels = [c.label for c in spec.configurations]
    n_joints = len(spec.configurations[0].angles_deg)
    joints = [j.name for j in parse_boom(tomllib.loads(spec.boom_source)).joints] if spec.boom_source else []
    if len(joints) != n_joints:
        joints = [f"joint{i}" for i in range(n_joints)]
    grid = ("configuration", "frequency")
    coords = {
        "configuration": ("configuration", labels, {"long_name": "configuration name (or family parameter=value)"}),
        "configuration_label": ("configuration", labels, {"long_name": "configuration name (or family parameter=value)"}),
        "frequency": ("frequency", np.asarray(spec.frequencies_hz, dtype="f8"),
                      {"units": "Hz", "long_name": "stroke frequency asked of the pump"}),
        "joint": ("joint", joints, {"long_name": "boom joint, from the turret out"}),
        "mode": ("mode", np.arange(1, N_MODES + 1, dtype="i4"), {"units": "1", "long_name": "mode number, lowest first"}),
    }
    if spec.family:
        coords["configuration_parameter"] = (
            "configuration", np.array([c.parameter for c in spec.configurations], dtype="f8"),
            {"units": "1" if spec.family == "reach" else "deg",
             "long_name": f"family parameter {spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else "")})
    data = {
        "joint_angle": (("configuration", "joint"), np.array([c.angles_deg for c in spec.configurations], dtype="f8"),
                        {"units": "deg", "long_name": "main joint angles of the configuration"}),
        "natural_frequency": (("configuration", "mode"), np.asarray(results.natural_frequencies_hz, dtype="f8"),
                              {"units": "Hz", "long_name": "damped natural frequencies of the configuration, lowest first"}),
    }
    lateral = {q: v for q, v in LATERAL_QUANTITIES.items() if q in results.values}  # a spatial boom's
    for q, (units, long_name) in (QUANTITIES | lateral).items():
        data[q] = (grid, np.asarray(results.values[q], dtype="f8"), {"units": units, "long_name": long_name})
    if results.section_names:
        spots = _hot_spots(spec)
        coords["section"] = ("section", list(results.section_names),
                             {"long_name": "monitored section (boom file [[hot_spots]])"})
        coords["detail_category"] = ("section", np.array([h.detail_category_mpa for h in spots], dtype="f8"),
                                     {"units": "MPa", "long_name": "EN 1993-1-9 detail category of the section"})
        for q, (units, long_name) in SECTION_QUANTITIES.items():
            data[q] = (grid + ("section",), np.asarray(results.section_values[q], dtype="f8"),
                       {"units": units, "long_name": long_name})
        data["fatigue_life"] = (grid, fatigue_life_hours(results),
                                {"units": "h", "long_name": "fatigue life at the worst section, hours of pumping at "
                                 "this point (inf: every range below the cut-off)"})
    flags = {"units": "1", "flag_values": np.array([0, 1], dtype="i1")}
    if results.run_values:
        rv = results.run_values
        for q in ("simulated_time", "strokes_simulated"):
            data[q] = (grid, np.asarray(rv[q], dtype="f8"), {"units": RUN_QUANTITIES[q][0],
                                                            "long_name": RUN_QUANTITIES[q][1]})
        conv = np.nan_to_num(np.asarray(rv["converged"], dtype="f8"), nan=-1.0).astype("i1")
        data["converged"] = (grid, conv, {"units": "1", "flag_values": np.array([-1, 0, 1], dtype="i1"),
                                          "flag_meanings": "not_checked not_converged converged",
                                          "long_name": RUN_QUANTITIES["converged"][1]})
    data["point_ok"] = (grid, np.isfinite(results.values["tip5_acceleration_rms"]).astype("i1"),
                        {**flags, "flag_meanings": "failed computed",
                         "long_name": "1: computed, 0: failed (see the failed_points attribute)"})
    data["safe"] = (grid, safe.astype("i1"), {**flags, "flag_meanings": "resonant safe",
                                              "long_name": "1: tip-5 acceleration RMS below threshold_m_s2"})
    for name, arr, what in (("safe_band_low", lo, "lower"), ("safe_band_high", hi, "upper")):
        data[name] = ("configuration", arr, {"units": "Hz",
                                             "long_name": f"{what} end of the widest contiguous safe stroke-frequency band"})
    params = pump_parameters(spec.boom_path, spec.pump_file)
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"boompump sweep: stroke frequency x configuration ({spec.engine} engine)",
        "institution": "boompump",
        "source": f"boompump {__version__}",
        "history": history(written_by),
        "engine": spec.engine,
        "forcing": forcing_of(spec, params),
        "boom_file": spec.boom_path,
        "boom_toml": spec.boom_source,
        "pump_file": spec.pump_file or "",
        "pump_toml": spec.pump_source,  # the pump file's overrides ("": pump/defaults.toml as shipped)
        "pump_parameters": json.dumps(dataclasses.asdict(params)),  # every parameter used (SI; pipeline: the boom's)
        "max_stroke_frequency_hz": float(oil_side.max_stroke_frequency_hz(params)),
        "family": spec.family or "",
        "duration_s": spec.duration_s if spec.engine == "time" else np.nan,
        "steady_window_s": (STEADY_WINDOW_S if spec.steady_tolerance is None else np.nan) if spec.engine == "time"
        else np.nan,
        # the steady runs' rule (boompump.cosim.steady; NaN: fixed-duration runs, duration_s each)
        "steady_tolerance": spec.steady_tolerance if spec.engine == "time" and spec.steady_tolerance else np.nan,
        "n_harmonics": N_HARMONICS,
        "head_step_m": HEAD_STEP_M,
        "threshold_m_s2": float(threshold_m_s2),
        "failed_points": json.dumps({f"{spec.configurations[c].label}@{spec.frequencies_hz[f]:g}": e
                                     for (c, f), e in results.errors.items()}, ensure_ascii=False),
        "conventions": "tip accelerations: magnitude of the world-frame (x, z) acceleration, gravity removed; SI units",
    }
    if lateral:
        data["slew_angle"] = ("configuration", np.array([c.slew_deg for c in spec.configurations], dtype="f8"),
                              {"units": "deg", "long_name": "slew angle of the configuration (turret about the "
                                                            "vertical axis)"})
        attrs["conventions"] = ("tip accelerations: in the boom's plane, the turret's (x, z) (x its horizontal "
                                "heading), magnitude, gravity removed; lateral: along the turret's y axis; SI units")
        attrs["lateral_offset_m"] = _lateral_offset_m(spec)
        attrs["lateral_response"] = lateral_note(results)
    ds = tidy_dataset(xr.Dataset(data, coords, attrs))
    for q in (*QUANTITIES, *lateral):
        ds[q].encoding["missing_value"] = np.nan  # as the files before xarray: the quantities' missing_value
    return ds


def write_netcdf(results: SweepResults, path, threshold_m_s2: float, engine: str | None = None) -> str:
    """sweep.nc: `to_dataset` written atomically (`boompump.io.atomic_netcdf`; netCDF-4 with zlib when h5netcdf
    or netCDF4 is installed, else netCDF-3; ``engine`` forces one). Returns the engine used."""
    return atomic_netcdf(to_dataset(results, threshold_m_s2, "boompump.studies.sweep.outputs.write_netcdf"), path,
                         engine)


def read_sweep(path) -> dict:
    """A sweep file back as {name: array, 'attrs': {...}, 'units': {...}, 'labels': [...]} (copies); the labelled
    Dataset itself: `boompump.io.open_netcdf` (or `boompump.open_results`)."""
    out = read_netcdf(path)
    out["labels"] = [str(label) for label in out["configuration"]]
    return out


def _life_summary(results: SweepResults, life, ci: int) -> dict:
    """A configuration's shortest fatigue life (hours; null: unlimited everywhere), where, and which section."""
    if life is None or not np.isfinite(results.values["max_damage_per_hour"][ci]).any():
        return {}
    row = np.where(np.isnan(life[ci]), np.inf, life[ci])
    fi = int(np.argmin(row))
    if not np.isfinite(row[fi]):
        return {"min_fatigue_life_hours": None, "governing_section": None}
    k = int(np.nanargmax(results.section_values["section_damage_per_hour"][ci, fi]))
    return {"min_fatigue_life_hours": float(row[fi]), "min_life_at_frequency_hz": results.spec.frequencies_hz[fi],
            "governing_section": results.section_names[k]}


def _run_summary(results: SweepResults) -> dict:
    """The time engine's runs in summary.json: the steady rule, the mean simulated seconds per point and, for a
    steady sweep, how many points converged and which did not (never silently)."""
    rv, spec = results.run_values, results.spec
    if not rv:
        return {}
    t = rv["simulated_time"]
    out = {"steady_tolerance": spec.steady_tolerance,
           "mean_simulated_time_s": float(np.nanmean(t)) if np.isfinite(t).any() else None}
    if spec.steady_tolerance is not None:
        c = rv["converged"]
        out["converged_points"] = int(np.count_nonzero(c == 1))
        out["unconverged_points"] = [f"{spec.configurations[ci].label}@{spec.frequencies_hz[fi]:g}"
                                     for ci, fi in zip(*np.nonzero(c == 0))]
    return out


#: on a boom symmetric about its plane: no lateral forcing at all; measured: 2e-12 at slew 0, 2e-9 slewed in the linear engine, whose finite-difference linearisation moves the
#: vertical figures by ~5e-8 between slews)
def write_sweep(results: SweepResults, out_dir, threshold_m_s2: float = 1.0) -> dict:
    """sweep.nc, summary.json and resonance_map.png into ``out_dir``; returns the summary."""
    from boompump.io import atomic_write_text

    out_dir = Path(out_dir)
    spec = results.spec
    write_netcdf(results, out_dir / "sweep.nc", threshold_m_s2)
    import matplotlib.pyplot as plt

    plt.close(plot_resonance_map(results, out_dir / "resonance_map.png", threshold_m_s2))
    files = ["sweep.nc", "resonance_map.png", "summary.json", "points/"]
    lateral = "tip5_lateral_acceleration_rms" in results.values  # a spatial boom's sweep
    if lateral:
        plt.close(plot_lateral_map(results, out_dir / "lateral_map.png", threshold_m_s2))
        files.insert(2, "lateral_map.png")
    if results.section_names:
        plt.close(plot_life_map(results, out_dir / "life_map.png"))
        files.insert(2, "life_map.png")
    life = fatigue_life_hours(results) if results.section_names else None
    safe, lo, hi = safe_band(results, threshold_m_s2)
    a = results.values["tip5_acceleration_rms"]
    summary = {
        "engine": spec.engine, "forcing": forcing_of(spec, pump_parameters(spec.boom_path, spec.pump_file)),
        "points": spec.n_points, "computed": results.computed,
        "loaded": spec.n_points - results.computed, "failed": len(results.errors),
        "wall_time_s": results.wall_time_s, "threshold_m_s2": threshold_m_s2, "pump_file": spec.pump_file,
        "frequencies_hz": [spec.frequencies_hz[0], spec.frequencies_hz[-1], len(spec.frequencies_hz)],
        "configurations": [{
            "label": c.label, "natural_frequencies_hz": [x for x in results.natural_frequencies_hz[ci].tolist()],
            "max_tip5_acceleration_rms_m_s2": float(np.nanmax(a[ci])) if np.isfinite(a[ci]).any() else None,
            "at_frequency_hz": spec.frequencies_hz[int(np.nanargmax(a[ci]))] if np.isfinite(a[ci]).any() else None,
            "safe_band_hz": [float(lo[ci]), float(hi[ci])] if np.isfinite(lo[ci]) else None,
        } | _lateral_summary(results, ci) | _life_summary(results, life, ci)
            for ci, c in enumerate(spec.configurations)],
        "errors": {f"{spec.configurations[c].label}@{spec.frequencies_hz[f]:g}": e for (c, f), e in results.errors.items()},
        **_run_summary(results),
        **({"lateral_response": lateral_note(results)} if lateral else {}),
        "files": files,
    }
    atomic_write_text(out_dir / "summary.json", json.dumps(summary, indent=2))
    return summary
