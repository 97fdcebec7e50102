"""A sweep's results on disk: the widest contiguous safe stroke-frequency band per configuration (Hz, tip-5
acceleration RMS under a threshold in m/s²: `safe_band`), the labelled, self-describing netCDF grid (units and
long names per variable, the inputs as attributes: `write_netcdf`, `read_sweep`), the resonance map with the
Campbell curves f = f_k / n (`plot_resonance_map`), and `write_sweep`: sweep.nc, summary.json and
resonance_map.png into one folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from boompump.io import atomic_netcdf, read_netcdf

from .spec import HEAD_STEP_M, N_HARMONICS, N_MODES, QUANTITIES, STEADY_WINDOW_S
from .spectra import pump_parameters

if TYPE_CHECKING:
    from .run import SweepResults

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
        params = pump_parameters(spec.boom_path, spec.pump_file)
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
