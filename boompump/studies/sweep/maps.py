"""A sweep's maps (`boompump.studies.sweep.outputs` writes them): the resonance map of a response over configuration x
stroke frequency with the Campbell curves f = f_k / n and the safe bands (`plot_resonance_map`), the fatigue life map
(hours of pumping, log scale, the "less than 10,000 h" band and the section that governs each cell:
`plot_life_map`, from `fatigue_life_hours`), and a spatial boom's lateral map (`plot_lateral_map`; a response zero
to round-off, `lateral_is_zero`, drawn as zero with its reason, `lateral_note`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .spec import LATERAL_QUANTITIES, N_MODES, QUANTITIES

if TYPE_CHECKING:
    from .run import SweepResults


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
    mesh = ax.pcolormesh(cell_edges(f), cell_edges(y), np.ma.masked_invalid(z), norm=norm, cmap="magma", shading="flat")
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


def cell_edges(x: np.ndarray) -> np.ndarray:
    """The cell edges of a map's axis of cell centres ``x`` (midpoints; the end cells as wide as their neighbours)."""
    x = np.asarray(x, dtype=float)
    if len(x) == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.r_[x[0] - (mid[0] - x[0]), mid, x[-1] + (x[-1] - mid[-1])]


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
    mesh = ax.pcolormesh(cell_edges(f), cell_edges(y), np.ma.masked_invalid(shown), norm=LogNorm(lo, LIFE_CAP_H),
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
    bx.pcolormesh(cell_edges(f), cell_edges(y), np.ma.masked_invalid(index), cmap=colours,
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

    ex, ey = cell_edges(f), cell_edges(y)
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


#: a lateral map whose largest RMS is below this fraction of the vertical map's is zero to round-off (a centred pipe


LATERAL_ZERO_RATIO = 1e-6


def _lateral_offsets_m(spec) -> tuple[float, ...]:
    """The pipe's lateral offset on each link of the sweep's boom, m."""
    from .run import _boom_of

    boom = _boom_of(spec)
    return tuple(boom.spatial.link_lateral_offset_m(i) for i in range(boom.n_links))


def _lateral_offset_m(spec) -> float | list[float]:
    """The pipe's lateral offset for sweep.nc's attributes, m: the links' common value, or the list of one per link
    where the line crosses over."""
    offsets = _lateral_offsets_m(spec)
    return float(offsets[0]) if len(set(offsets)) == 1 else [float(y) for y in offsets]


def _offset_text(spec) -> str:
    """`lateral_note`'s words for the offsets: "lateral_offset_m = 0.35 m" or the per-link list."""
    y = _lateral_offset_m(spec)
    return f"lateral_offset_m = {y:g} m" if isinstance(y, float) else (
        "lateral_offset_m = [" + ", ".join(f"{v:g}" for v in y) + "] m")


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
    peak = float(np.nanmax(lat))
    offsets = _lateral_offsets_m(results.spec)
    text = _offset_text(results.spec)
    if lateral_is_zero(results):
        why = ("puts the pipe forces in the boom's plane and the boom is symmetric about it, so nothing forces it "
               "laterally") if not any(offsets) else ("yet the response is zero to round-off")
        return f"zero to round-off (largest {peak:.1e} m/s2): [pipeline] {text} {why}"
    ci, fi = np.unravel_index(int(np.nanargmax(lat)), lat.shape)
    spec = results.spec
    # both engines have the crossovers' elbows split and the runs' lateral force (pipe_spatial, "The crossover")
    cause = (f"the pipe {offsets[0]:g} m beside the link axis twists the links" if len(set(offsets)) == 1 else
             f"the pipe beside the link axes, [pipeline] {text}, twists the links and its crossovers push the pins "
             "sideways")
    return (f"largest RMS {peak:.3g} m/s2 at {spec.configurations[ci].label} {spec.frequencies_hz[fi]:g} Hz "
            f"({cause})")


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
