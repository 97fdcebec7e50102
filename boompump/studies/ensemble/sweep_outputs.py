"""A sweep ensemble on disk, beside the nominal sweep's files: ensemble.nc (the members' grids, the bands and the
ranks, labelled and CF-1.8 like sweep.nc: `to_dataset`), ensemble.json (`sweep.to_json`) and ensemble_map.png
(`plot_map`: the median map, the band width, the nominal inside its band per configuration, the ranks of the
peak tip response); `write_sweep_ensemble` writes all three atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from boompump.figures import finish, panels
from boompump.studies.sweep.maps import cell_edges

from .run import PERCENTILES
from .sweep import HEADLINES, SweepEnsemble, _quantities, map_summary, nominal_grid, to_json

FILES = ["ensemble.nc", "ensemble.json", "ensemble_map.png"]


def to_dataset(ens: SweepEnsemble, written_by: str = "boompump.studies.ensemble.sweep_outputs.to_dataset"):
    """The ensemble as an `xarray.Dataset`: coordinates member, configuration, frequency (Hz), percentile (5, 50,
    95), parameter, mode; per quantity of the sweep ``Q`` (member, configuration, frequency), ``Q_nominal``,
    ``Q_band`` (percentile, ...) and ``Q_rank_correlation`` (parameter, ...: Spearman's ρ); per headline of
    `HEADLINES` the same over (configuration); the natural frequencies likewise over (configuration, mode); the
    members' parameter values and EI factors; the registry as text in the attributes. So
    ``ds.tip5_acceleration_rms_band.sel(percentile=95, configuration="long-span", frequency=0.4,
    method="nearest")``."""
    import xarray as xr

    from boompump._version import __version__
    from boompump.io import history, tidy_dataset
    from boompump.studies.sweep.spec import N_MODES, QUANTITIES

    spec, plan = ens.nominal.spec, ens.plan
    reg = plan.registry
    nom_values, nom_nat = nominal_grid(ens.nominal)
    grid, band_dims, rank_dims = ("configuration", "frequency"), ("percentile",), ("parameter",)
    coords = {
        "member": ("member", np.arange(plan.n, dtype="i4"), {"long_name": "ensemble member"}),
        "configuration": ("configuration", [c.label for c in spec.configurations],
                          {"long_name": "configuration name (or family parameter=value)"}),
        "frequency": ("frequency", np.asarray(spec.frequencies_hz, dtype="f8"),
                      {"units": "Hz", "long_name": "stroke frequency asked of the pump"}),
        "percentile": ("percentile", np.asarray(PERCENTILES, dtype="f8"),
                       {"units": "percent", "long_name": "percentile over the complete members"}),
        "parameter": ("parameter", list(reg.names), {"long_name": "uncertain parameter (the registry's)"}),
        "parameter_unit": ("parameter", [p.unit for p in reg.parameters], {"long_name": "unit of the parameter"}),
        "mode": ("mode", np.arange(1, N_MODES + 1, dtype="i4"), {"units": "1", "long_name": "mode number, lowest first"}),
    }
    rho = {"units": "1", "long_name": "Spearman rank correlation of the parameter with {} over the members"}
    data = {
        "parameter_value": (("member", "parameter"), np.asarray(plan.samples, dtype="f8"),
                            {"long_name": "the member's parameter value (units: parameter_unit)"}),
        "ei_scale": ("member", np.array([np.nan if m is None else m["ei_scale"] for m in ens.members], dtype="f8"),
                     {"units": "1", "long_name": "factor on every link's EI that holds the nominal first frequency"}),
        "member_ok": ("member", np.isin(np.arange(plan.n), ens.complete).astype("i1"),
                      {"units": "1", "flag_values": np.array([0, 1], dtype="i1"), "flag_meanings": "failed complete",
                       "long_name": "1: the member completed (a failed point of it is NaN)"}),
    }
    for j, (q, (units, long_name)) in enumerate(QUANTITIES.items()):
        data[q] = (("member", *grid), ens.values[..., j], {"units": units, "long_name": f"{long_name}, per member"})
        data[f"{q}_nominal"] = (grid, nom_values[..., j], {"units": units, "long_name": f"{long_name}, nominal"})
        data[f"{q}_band"] = ((*band_dims, *grid), ens.band[q], {"units": units, "long_name": f"{long_name}, "
                                                                 "percentiles over the members"})
        data[f"{q}_rank_correlation"] = ((*rank_dims, *grid), ens.point_ranks[q],
                                         {**rho, "long_name": rho["long_name"].format(q.replace("_", " "))})
    ok = ens.complete
    nat = ens.natural_frequencies_hz
    with np.errstate(all="ignore"):
        nat_band = (np.nanpercentile(nat[ok], PERCENTILES, axis=0) if ok else
                    np.full((len(PERCENTILES),) + nat.shape[1:], np.nan))
    data["natural_frequency"] = (("member", "configuration", "mode"), nat,
                                 {"units": "Hz", "long_name": "damped natural frequencies, per member"})
    data["natural_frequency_nominal"] = (("configuration", "mode"), nom_nat,
                                         {"units": "Hz", "long_name": "damped natural frequencies, nominal"})
    data["natural_frequency_band"] = (("percentile", "configuration", "mode"), nat_band,
                                      {"units": "Hz", "long_name": "damped natural frequencies, percentiles"})
    for k, (h, (units, long_name)) in enumerate(HEADLINES.items()):
        res = [ens.results[c.label][h] for c in spec.configurations]
        band = np.array([[np.nan if r[f"p{p:g}"] is None else r[f"p{p:g}"] for r in res] for p in PERCENTILES])
        def by_parameter(key: str) -> np.ndarray:
            return np.array([[next((np.nan if x[key] is None else x[key]) for x in r["ranks"]
                                   if x["parameter"] == name) for r in res] for name in reg.names])

        ranks, partial = by_parameter("spearman_rho"), by_parameter("partial_rho")
        data[h] = (("member", "configuration"), ens.headlines[..., k], {"units": units, "long_name": long_name})
        data[f"{h}_nominal"] = ("configuration", ens.nominal_headlines[:, k],
                                {"units": units, "long_name": f"{long_name}, nominal"})
        data[f"{h}_band"] = (("percentile", "configuration"), band,
                             {"units": units, "long_name": f"{long_name}, percentiles over the members"})
        data[f"{h}_rank_correlation"] = (("parameter", "configuration"), ranks,
                                         {**rho, "long_name": rho["long_name"].format(long_name)})
        data[f"{h}_partial_rank_correlation"] = (
            ("parameter", "configuration"), partial,
            {"units": "1", "long_name": f"partial rank correlation of the parameter with {long_name} (the other "
                                        "parameters' ranks regressed out)"})
    b, nom = ens.band["tip5_acceleration_rms"], data["tip5_acceleration_rms_nominal"][1]
    data["nominal_inside_band"] = (grid, ((b[0] <= nom) & (nom <= b[2])).astype("i1"),
                                   {"units": "1", "flag_values": np.array([0, 1], dtype="i1"),
                                    "flag_meanings": "outside inside",
                                    "long_name": "1: the nominal tip-5 acceleration RMS lies in the 5-95 % band"})
    registry_text = Path(reg.path).read_text(encoding="utf-8") if reg.path and Path(reg.path).is_file() else ""
    attrs = {
        "Conventions": "CF-1.8",
        "title": f"boompump sweep ensemble: {plan.n} members on the linear engine",
        "institution": "boompump",
        "source": f"boompump {__version__}",
        "history": history(written_by),
        "status": ens.status,
        "members": plan.n,
        "members_complete": len(ok),
        "seed": str(plan.seed),  # (up to 2^63 - 1: text, as netCDF-3 has no 64-bit integer attribute)
        "sampler": "scrambled Sobol' sequence (scipy.stats.qmc.Sobol), first N points of 2^ceil(log2 N)",
        "registry_file": reg.path,
        "registry_toml": registry_text,
        "hold_first_frequency": int(reg.hold_first_frequency),
        "calibration_config": reg.calibration_config,
        "first_frequency_target_hz": np.nan if plan.f1_target_hz is None else float(plan.f1_target_hz),
        "threshold_m_s2": ens.threshold_m_s2,
        "boom_file": spec.boom_path,
        "pump_file": spec.pump_file or "",
        "map": json.dumps(map_summary(ens)),
        "conventions": "percentiles: numpy.percentile (linear), NaN members left out per point; ranks: Spearman's "
                       "rho over the complete members; SI units",
    }
    ds = tidy_dataset(xr.Dataset(data, coords, attrs))
    return ds


def _rows_drawn(n: int) -> list[int]:
    return list(range(n)) if n <= 4 else sorted({0, n // 3, (2 * n) // 3, n - 1})


def plot_map(ens: SweepEnsemble, path=None, ax=None):
    """Four panels: the members' median tip-5 acceleration RMS over (stroke frequency, configuration); the 5-95 %
    band width in dB (20 log10 p95/p5); the band with its median and the nominal against frequency for up to four
    configurations; Spearman's ρ of each parameter with each configuration's peak tip RMS. Returns the Figure."""
    from matplotlib.colors import LogNorm

    spec = ens.nominal.spec
    f = np.asarray(spec.frequencies_hz)
    nc = len(spec.configurations)
    y = np.array([c.parameter for c in spec.configurations]) if spec.family else np.arange(nc, dtype=float)
    fig, (a_med, a_wid, a_row, a_rank) = panels(ax, 4, 2, 2, (13, 9.5))
    band = ens.band["tip5_acceleration_rms"]
    fin = band[1][np.isfinite(band[1]) & (band[1] > 0)]
    norm = LogNorm(fin.min(), fin.max()) if fin.size else None
    m = a_med.pcolormesh(cell_edges(f), cell_edges(y), np.ma.masked_invalid(band[1]), norm=norm, cmap="magma", shading="flat")
    fig.colorbar(m, ax=a_med, label="median tip-5 acceleration RMS [m/s²]")
    with np.errstate(all="ignore"):
        width = 20 * np.log10(band[2] / band[0])
    w = a_wid.pcolormesh(cell_edges(f), cell_edges(y), np.ma.masked_invalid(width), cmap="viridis", shading="flat")
    fig.colorbar(w, ax=a_wid, label="5-95 % band width [dB]")
    for a, title in ((a_med, f"median of {len(ens.complete)} members"), (a_wid, "band width 20 log10(p95 / p5)")):
        a.set_xlabel("stroke frequency [Hz]")
        a.set_title(f"tip-5 acceleration RMS: {title}", fontsize=10)
        if spec.family:
            a.set_ylabel(f"{spec.family}" + (" (0 m-fold .. 1 long-span)" if spec.family == "reach" else " [°]"))
        else:
            a.set_yticks(y, [c.label for c in spec.configurations])
    nom = nominal_grid(ens.nominal)[0][..., _quantities().index("tip5_acceleration_rms")]
    for k, ci in enumerate(_rows_drawn(nc)):
        c = f"C{k}"
        label = spec.configurations[ci].label
        a_row.fill_between(f, band[0][ci], band[2][ci], color=c, alpha=0.22, lw=0)
        a_row.semilogy(f, band[1][ci], color=c, lw=1.0, ls="--")
        a_row.semilogy(f, nom[ci], color=c, lw=1.6, label=f"{label}: nominal (line), 5-95 % (band), median (dashed)")
    a_row.set(xlabel="stroke frequency [Hz]", ylabel="tip-5 acceleration RMS [m/s²]")
    a_row.set_title("the nominal inside its band", fontsize=10)
    a_row.grid(alpha=0.3, which="both")
    a_row.legend(fontsize=7, loc="lower right")
    names = list(ens.plan.registry.names)
    rho = np.full((len(names), nc), np.nan)
    for ci, c in enumerate(spec.configurations):
        for r in ens.results[c.label]["peak_tip5_acceleration_rms"]["ranks"]:
            if r["spearman_rho"] is not None:
                rho[names.index(r["parameter"]), ci] = r["spearman_rho"]
    im = a_rank.imshow(rho, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    if nc <= 8:
        for (i, k), v in np.ndenumerate(rho):
            if np.isfinite(v):
                a_rank.text(k, i, f"{v:+.2f}", ha="center", va="center", fontsize=7,
                            color="w" if abs(v) > 0.6 else "k")
    a_rank.set_yticks(range(len(names)), names, fontsize=8)
    step = max(1, nc // 8)
    a_rank.set_xticks(range(0, nc, step), [spec.configurations[i].label for i in range(0, nc, step)], fontsize=7,
                      rotation=20, ha="right")
    fig.colorbar(im, ax=a_rank, label="Spearman rank correlation [1]")
    a_rank.set_title("rank correlation with the peak tip-5 RMS of each configuration", fontsize=10)
    fig.suptitle(f"banded resonance map: {ens.plan.n} members (seed {ens.plan.seed}), linear engine", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    finish(fig, path)
    return fig


def write_sweep_ensemble(ens: SweepEnsemble, out_dir) -> dict:
    """ensemble.nc, ensemble.json and ensemble_map.png into ``out_dir`` (each atomically); returns the summary
    (`sweep.summary_of`)."""
    import matplotlib.pyplot as plt

    from boompump.io import atomic_netcdf, atomic_write_text

    from .sweep import summary_of

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_netcdf(to_dataset(ens, "boompump.studies.ensemble.sweep_outputs.write_sweep_ensemble"), out / "ensemble.nc")
    plt.close(plot_map(ens, out / "ensemble_map.png"))
    data = to_json(ens)
    data["files"] = list(FILES)
    atomic_write_text(out / "ensemble.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
    return summary_of(ens)
