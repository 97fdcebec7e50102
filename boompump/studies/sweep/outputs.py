"""A sweep's results on disk: the widest contiguous safe stroke-frequency band per configuration (Hz, tip-5
acceleration RMS under a threshold in m/s²: `safe_band`), the labelled, self-describing netCDF grid (CF-1.8
through xarray: coordinates configuration, frequency, joint, mode; units and long names per variable, the inputs
as attributes: `to_dataset`, `write_netcdf`, `read_sweep`), the resonance map with the Campbell curves
f = f_k / n (`plot_resonance_map`), and `write_sweep`: sweep.nc, summary.json and resonance_map.png into one
folder. A spatial boom's sweep (``planar = false``) adds the lateral response (`LATERAL_QUANTITIES`) to sweep.nc and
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

def safe_band(results: SweepResults, threshold_m_s2: float,
              quantity: str = "tip5_acceleration_rms") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per configuration: the mask of frequencies whose tip-5 acceleration RMS (``quantity``: another acceleration
    of the grid) stays under the threshold, and the widest contiguous safe band (low, high Hz; NaN when no frequency
    is safe)."""
    a = results.values[quantity]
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


def plot_resonance_map(results: SweepResults, path=None, threshold_m_s2: float = 1.0,
                       quantity: str = "tip5_acceleration_rms", harmonics: int = 4, modes_drawn: int = 3, ax=None):
    """Heat map of the response over stroke frequency and configuration, with the Campbell curves: the stroke
    frequencies at which harmonic n of the pump's rhythm meets natural frequency k (f = f_k / n), and the safe
    bands beside it; returns the Figure (``ax``: the two Axes to draw into, map and bands; ``path``: also write it).
    The curves' legend sits below the map, where it covers no row."""
    from matplotlib.colors import LogNorm

    from boompump.figures import finish, panels

    spec = results.spec
    f = np.asarray(spec.frequencies_hz)
    z = results.values[quantity]
    nc_ = len(spec.configurations)
    y = np.array([c.parameter for c in spec.configurations]) if spec.family else np.arange(nc_, dtype=float)
    fig, (ax, bx) = panels(ax, 2, 1, 2, (11, 1.6 + max(3.0, 0.45 * nc_ if not spec.family else 4.5)),
                           gridspec_kw={"width_ratios": [3, 1.2]}, sharey=True)
    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size else None
    mesh = ax.pcolormesh(_edges(f), _edges(y), np.ma.masked_invalid(z), norm=norm, cmap="magma", shading="flat")
    units = (QUANTITIES | LATERAL_QUANTITIES)[quantity][0]
    fig.colorbar(mesh, ax=bx, label=f"{quantity.replace('_', ' ')} [{units.replace('m s-2', 'm/s²')}]")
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
    ax.set_xlabel("stroke frequency [Hz]")
    if spec.family:
        ax.set_ylabel(f"{spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else " [°]"))
    else:
        ax.set_yticks(y, [c.label for c in spec.configurations])
    lateral = quantity.startswith("tip5_lateral")
    ax.set_title(f"{'lateral' if lateral else 'resonance'} map ({spec.engine} engine): harmonic n of the stroke meets "
                 f"mode k at f = f_k / n", fontsize=9)
    if ax.get_legend_handles_labels()[0]:  # below the map: a legend inside would hide a row
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=6, frameon=False)
    safe, lo, hi = safe_band(results, threshold_m_s2, "tip5_lateral_acceleration_rms" if lateral else
                             "tip5_acceleration_rms")
    dy = _step(y) if len(y) > 1 else 1.0
    for ci in range(nc_):
        for fi in np.nonzero(safe[ci])[0]:
            bx.barh(y[ci], _step(f), left=f[fi] - 0.5 * _step(f), height=0.8 * dy, color="#2a9d4b", lw=0)
        if np.isfinite(lo[ci]):
            bx.plot([lo[ci], hi[ci]], [y[ci], y[ci]], color="k", lw=1.2)
    bx.set_xlim(ax.get_xlim())
    bx.set_xlabel("stroke frequency [Hz]")
    bx.set_title(f"safe: tip-5 {'lateral ' if lateral else ''}RMS < {threshold_m_s2:g} m/s²\n(green; black: widest "
                 f"band)", fontsize=9)
    fig.tight_layout()
    finish(fig, path)
    return fig


def _step(x: np.ndarray) -> float:
    return float(np.min(np.diff(x))) if len(x) > 1 else 0.02


def _edges(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if len(x) == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.r_[x[0] - (mid[0] - x[0]), mid, x[-1] + (x[-1] - mid[-1])]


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


def _hot_spots(spec):
    from .run import _boom_of

    return _boom_of(spec).sections.hot_spots


def fatigue_life_hours(results: SweepResults) -> np.ndarray:
    """(n_config, n_freq) life in hours of pumping at the worst section: 1 / its damage per hour (inf where no range
    passes the cut-off, NaN where the point failed)."""
    d = np.asarray(results.values["max_damage_per_hour"], dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), np.where(np.isfinite(d), np.inf, np.nan))


LIFE_THRESHOLD_H = 1.0e4  # the life map's threshold band: "less than 10,000 h of pumping"
LIFE_CAP_H = 1.0e7  # lives beyond (or unlimited) are drawn at the top of the scale


def plot_life_map(results: SweepResults, path=None, threshold_h: float = LIFE_THRESHOLD_H, ax=None):
    """The life map: fatigue life at the worst section (hours of pumping at each configuration and stroke frequency,
    log colour scale, lives past `LIFE_CAP_H` or unlimited at its top), the ``threshold_h`` contour outlined, and
    beside it which section governs each point (coloured by section); returns the Figure."""
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm

    from boompump.figures import finish, panels

    spec = results.spec
    f = np.asarray(spec.frequencies_hz)
    nc_ = len(spec.configurations)
    y = np.array([c.parameter for c in spec.configurations]) if spec.family else np.arange(nc_, dtype=float)
    life = fatigue_life_hours(results)
    shown = np.clip(np.where(np.isinf(life), LIFE_CAP_H, life), None, LIFE_CAP_H)
    fig, (ax, bx) = panels(ax, 2, 1, 2, (12, 1.6 + max(3.0, 0.45 * nc_ if not spec.family else 4.5)), sharey=True)
    finite = shown[np.isfinite(shown)]
    lo = min(float(finite.min()), threshold_h / 10) if finite.size else 1.0
    mesh = ax.pcolormesh(_edges(f), _edges(y), np.ma.masked_invalid(shown), norm=LogNorm(lo, LIFE_CAP_H),
                         cmap="viridis", shading="flat")
    fig.colorbar(mesh, ax=ax, label=f"fatigue life [h of pumping] (top: ≥ {LIFE_CAP_H:.0e} or unlimited)")
    if spec.family and nc_ > 1 and len(f) > 1 and np.isfinite(shown).any():  # (categorical rows: hatching only)
        ax.contour(f, y, np.where(np.isfinite(shown), shown, LIFE_CAP_H), levels=[threshold_h], colors="w",
                   linewidths=1.6)
    short = np.isfinite(life) & (life < threshold_h)
    for ci, fi in zip(*np.nonzero(short)):  # the threshold band, hatched cell by cell (also for a single row)
        ax.add_patch(_cell(f, y, fi, ci))
    damage = results.section_values["section_damage_per_hour"]
    worst = np.where(np.nanmax(np.nan_to_num(damage, nan=-1.0), axis=-1) > 0,
                     np.nanargmax(np.nan_to_num(damage, nan=-1.0), axis=-1), -1).astype(float)
    worst[~np.isfinite(results.values["max_damage_per_hour"])] = np.nan
    names = list(results.section_names)
    used = sorted({int(w) for w in worst[np.isfinite(worst)] if w >= 0})
    colours = ListedColormap(["0.85"] + [f"C{k % 10}" for k in range(len(used))])
    index = np.full(worst.shape, np.nan)
    index[worst == -1] = 0
    for k, w in enumerate(used):
        index[worst == w] = k + 1
    bx.pcolormesh(_edges(f), _edges(y), np.ma.masked_invalid(index), cmap=colours,
                  norm=BoundaryNorm(np.arange(len(used) + 2) - 0.5, len(used) + 1), shading="flat")
    from matplotlib.patches import Patch

    bx.legend(handles=[Patch(color="0.85", label="no damage")] + [Patch(color=f"C{k % 10}", label=names[w])
                                                                   for k, w in enumerate(used)],
              fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, frameon=False)
    for a, title in ((ax, f"fatigue life at the worst section ({spec.engine} engine); hatched: < {threshold_h:,.0f} h"),
                     (bx, "the section that governs")):
        a.set_xlabel("stroke frequency [Hz]")
        a.set_title(title, fontsize=9)
    if spec.family:
        ax.set_ylabel(f"{spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else " [°]"))
    else:
        ax.set_yticks(y, [c.label for c in spec.configurations])
    fig.tight_layout()
    finish(fig, path)
    return fig


def _cell(f, y, fi, ci):
    from matplotlib.patches import Rectangle

    ex, ey = _edges(f), _edges(y)
    return Rectangle((ex[fi], ey[ci]), ex[fi + 1] - ex[fi], ey[ci + 1] - ey[ci], fill=False, hatch="///",
                     edgecolor="w", lw=0)


def _lateral_summary(results: SweepResults, ci: int) -> dict:
    """A spatial sweep's configuration: its slew angle and largest lateral tip RMS (nothing on a planar boom)."""
    if "tip5_lateral_acceleration_rms" not in results.values:
        return {}
    lat = results.values["tip5_lateral_acceleration_rms"][ci]
    ok = np.isfinite(lat).any()
    return {"slew_deg": results.spec.configurations[ci].slew_deg,
            "max_tip5_lateral_acceleration_rms_m_s2": float(np.nanmax(lat)) if ok else None,
            "lateral_at_frequency_hz": results.spec.frequencies_hz[int(np.nanargmax(lat))] if ok else None}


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


#: a lateral map whose largest RMS is below this fraction of the vertical map's is zero to round-off (a centred pipe
#: on a boom symmetric about its plane: no lateral forcing at all; measured: 2e-12 at slew 0, 2e-9 slewed in the linear engine, whose finite-difference linearisation moves the
#: vertical figures by ~5e-8 between slews)
LATERAL_ZERO_RATIO = 1e-6


def _lateral_offset_m(spec) -> float:
    from .run import _boom_of

    return float(_boom_of(spec).spatial.lateral_offset_m)


def lateral_is_zero(results: SweepResults) -> bool:
    """Whether a spatial sweep's lateral response is zero to round-off (`LATERAL_ZERO_RATIO` of the vertical)."""
    lat = results.values["tip5_lateral_acceleration_rms"]
    ver = results.values["tip5_acceleration_rms"]
    if not np.isfinite(lat).any():
        return False
    return bool(np.nanmax(lat) <= LATERAL_ZERO_RATIO * np.nanmax(ver))


def lateral_note(results: SweepResults) -> str:
    """One line on a spatial sweep's lateral response: zero by symmetry, or where it is largest."""
    lat = results.values["tip5_lateral_acceleration_rms"]
    if not np.isfinite(lat).any():
        return "no point computed"
    offset = _lateral_offset_m(results.spec)
    peak = float(np.nanmax(lat))
    if lateral_is_zero(results):
        return (f"zero to round-off (largest {peak:.1e} m/s2): [pipeline] lateral_offset_m = {offset:g} m puts the pipe "
                f"forces in the boom's plane and the boom is symmetric about it, so nothing forces it laterally")
    ci, fi = np.unravel_index(int(np.nanargmax(lat)), lat.shape)
    spec = results.spec
    return (f"largest RMS {peak:.3g} m/s2 at {spec.configurations[ci].label} {spec.frequencies_hz[fi]:g} Hz "
            f"(the pipe {offset:g} m beside the link axis twists the links)")


def plot_lateral_map(results: SweepResults, path=None, threshold_m_s2: float = 1.0, ax=None):
    """A spatial sweep's lateral map: `plot_resonance_map` of ``tip5_lateral_acceleration_rms`` (the tip's
    acceleration along the turret's y axis), its safe bands judged on it; a response zero to round-off
    (`lateral_is_zero`) is drawn as zero, with the reason written on the map, not as a colour scale of round-off."""
    import dataclasses

    q = "tip5_lateral_acceleration_rms"
    shown = results
    zero = lateral_is_zero(results)
    if zero:
        shown = dataclasses.replace(results, values={**results.values, q: np.where(np.isfinite(results.values[q]),
                                                                                   0.0, np.nan)})
    fig = plot_resonance_map(shown, None, threshold_m_s2, quantity=q, ax=ax)
    if zero:
        import textwrap

        ax0 = fig.axes[0]
        ax0.collections[0].set_clim(0.0, threshold_m_s2)  # zero at the scale's foot, the threshold at its top
        why = textwrap.fill(lateral_note(results).split(": ", 1)[1], 70)
        ax0.text(0.5, 0.5, f"lateral response zero to round-off\n(largest {np.nanmax(results.values[q]):.1e} m/s²):\n"
                           f"{why}", transform=ax0.transAxes, ha="center", va="center", fontsize=8,
                 bbox={"facecolor": "white", "alpha": 0.85, "lw": 0})
    from boompump.figures import finish

    finish(fig, path)
    return fig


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
