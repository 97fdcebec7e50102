"""The plots of a co-simulation's `Results` that `simulate` writes beside results.nc: the tip accelerations, their
spectrum with the stroke harmonics, the pump's signals and the envelope of the boom's motion.

Each returns its Figure, draws into given Axes (``ax``) or a new figure, and with ``path`` writes it atomically
(`boompump.figures`); units "quantity [unit]".
"""

from __future__ import annotations

import numpy as np

from typing import TYPE_CHECKING

from boompump.cosim.analysis import analysis_window
from boompump.figures import finish, panels

if TYPE_CHECKING:
    from boompump.cosim.results import Results

SPECTRUM_MAX_HZ = 12.0


def plot_tip_acceleration(results: Results, path=None, ax=None):
    """Vertical and horizontal acceleration of the tips of links 5 and 3 over time (two panels)."""
    t, sig = results.time_s, results.signals
    fig, ax = panels(ax, 2, 2, 1, (10, 6), sharex=True)
    for k, (name, label) in enumerate((("tip5_acceleration", "tip of link 5"), ("tip3_acceleration", "tip of link 3"))):
        ax[k].plot(t, sig[name][:, 1], lw=0.8, label="vertical")
        ax[k].plot(t, sig[name][:, 0], lw=0.6, alpha=0.7, label="horizontal")
        ax[k].set_ylabel("acceleration [m/s²]")
        ax[k].set_title(label, fontsize=10)
        ax[k].grid(alpha=0.3)
        ax[k].legend(loc="upper right", fontsize=8)
    ax[1].set_xlabel("time [s]")
    fig.suptitle(f"{results.scenario.name}: tip accelerations ({results.status})")
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_spectrum(results: Results, path=None, ax=None):
    """Amplitude spectrum of the tips' vertical acceleration over the analysis window, with the stroke frequency
    and its harmonics n·f marked (the point of the figure) and the natural frequencies dashed, labelled above the
    panel so the labels stay off the peaks."""
    t, sig = results.time_s, results.signals
    fig, (ax,) = panels(ax, 1, 1, 1, (10, 4.5))
    w = analysis_window(results)
    for name, label in (("tip5_acceleration", "link 5 tip"), ("tip3_acceleration", "link 3 tip")):
        x = sig[name][w, 1]
        if len(x) >= 8:
            x = (x - x.mean()) * np.hanning(len(x))
            spec = 2 * np.abs(np.fft.rfft(x)) / np.hanning(len(x)).sum()
            f = np.fft.rfftfreq(len(x), t[1] - t[0])
            ax.semilogy(f, spec + 1e-12, lw=1.0, label=label)
    sched = results.scenario.pump
    if sched is not None and sched.stroke_frequency_hz:
        f_s = sched.stroke_frequency_hz
        for n in range(1, int(SPECTRUM_MAX_HZ / f_s) + 1):
            ax.axvline(n * f_s, color="C3", lw=1.2 if n == 1 else 0.6, alpha=0.7 if n == 1 else 0.35,
                       label="stroke frequency f and harmonics n·f" if n == 1 else None)
    fns = [fk for fk in results.natural_frequencies_hz[:5] if fk < SPECTRUM_MAX_HZ]
    for fk in fns:
        ax.axvline(fk, color="k", ls="--", lw=0.8, alpha=0.6)
    top = ax.secondary_xaxis("top")
    top.set_xticks(fns, [f"f{k + 1}" for k in range(len(fns))], fontsize=8)
    ax.set_xlim(0, SPECTRUM_MAX_HZ)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("vertical acceleration amplitude [m/s²]")
    window = f"t = {t[w][0]:.0f}-{t[w][-1]:.0f} s" if len(t[w]) else "no samples"
    ax.set_title(f"spectrum, {window}; natural frequencies dashed"
                 + "".join(f", f{k + 1} = {fk:.3f} Hz" for k, fk in enumerate(fns[:3])), fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_pump(results: Results, path=None, ax=None):
    """The pump's inlet pressure and concrete flow, and the resultant pipe force on the boom (three panels)."""
    t, sig = results.time_s, results.signals
    fig, ax = panels(ax, 3, 3, 1, (10, 7), sharex=True)
    ax[0].plot(t, sig["pump_inlet_pressure"] / 1e5, lw=0.8)
    ax[0].set_ylabel("inlet pressure [bar]")
    ax[1].plot(t, sig["pump_concrete_flow"] * 3600, lw=0.8)
    ax[1].set_ylabel("concrete flow [m³/h]")
    ax[2].plot(t, sig["pipe_force_on_link"][:, :, 0].sum(1) / 1e3, lw=0.8, label="x")
    ax[2].plot(t, sig["pipe_force_on_link"][:, :, 1].sum(1) / 1e3, lw=0.8, label="z")
    ax[2].set_ylabel("pipe force on boom [kN]")
    ax[2].legend(fontsize=8)
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"{results.scenario.name}: pump")
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_envelope(results: Results, path=None, ax=None):
    """The boom's pose with its motion magnified (the pipe at the instants of the tip's highest and lowest point
    and the tip's trace, about the mean pose, scaled so the largest excursion is 4 % of the span), and the true
    envelope of the motion along the pipe in mm (two panels)."""
    sig = results.signals
    fig, ax = panels(ax, 2, 2, 1, (10, 7), gridspec_kw={"height_ratios": [1.2, 1]})
    path_xz = sig["pipe_path"]
    if len(path_xz):
        mean = path_xz.mean(axis=0)
        tip = sig["tip5_position"]
        span = float(np.ptp(mean, axis=0).max())
        excursion = float(np.abs(path_xz - mean[None]).max())
        k = 0.04 * span / excursion if excursion > 0 else 1.0
        ax[0].plot(mean[:, 0], mean[:, 1], color="k", lw=1.5, label="mean pose")
        for i, label, color in ((int(np.argmax(tip[:, 1])), "tip highest", "C0"),
                                (int(np.argmin(tip[:, 1])), "tip lowest", "C1")):
            pts = mean + k * (path_xz[i] - mean)
            ax[0].plot(pts[:, 0], pts[:, 1], color=color, lw=1.0, label=label)
        tip_mean = tip.mean(axis=0)
        trace = tip_mean + k * (tip - tip_mean)
        ax[0].plot(trace[:, 0], trace[:, 1], color="C3", lw=0.6, alpha=0.8, label="tip 5 trace")
        ax[0].set_aspect("equal", adjustable="datalim")
        ax[0].set_xlabel("x [m]")
        ax[0].set_ylabel("z [m]")
        ax[0].legend(fontsize=8, loc="best")
        ax[0].set_title(f"boom pose, motion about the mean magnified x{k:.0f} (largest excursion "
                        f"{excursion * 1e3:.0f} mm)", fontsize=10)
        s_along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(mean, axis=0).T))]
        dz = (path_xz[:, :, 1] - mean[None, :, 1]) * 1e3
        dx = (path_xz[:, :, 0] - mean[None, :, 0]) * 1e3
        ax[1].fill_between(s_along, dz.min(axis=0), dz.max(axis=0), color="C0", alpha=0.35, label="vertical")
        ax[1].fill_between(s_along, dx.min(axis=0), dx.max(axis=0), color="C1", alpha=0.35, label="horizontal")
        ax[1].set_xlabel("position along the pipe from the pump [m]")
        ax[1].set_ylabel("motion about the mean pose [mm]")
        ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"{results.scenario.name}: envelope of motion (min/max over the run)")
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_section_stress(results: Results, path=None, ax=None):
    """The worst monitored section (shortest fatigue life, `analysis.section_fatigue`): its fibre stresses over time
    with the analysis window shaded, and the rainflow histogram of the governing fibre over the window (cycles per
    hour against the stress range, with the detail's cut-off ΔσL/γMf marked)."""
    from boompump import fatigue
    from boompump.cosim.analysis import section_fatigue

    t, sig = results.time_s, results.signals
    w = analysis_window(results)
    fat = section_fatigue(results, w)
    spots = results.boom.sections.hot_spots
    k = [s.name for s in spots].index(fat["worst_section"])
    spot, fibre = spots[k], fat["fatigue"][fat["worst_section"]]["fibre"]
    fig, ax = panels(ax, 2, 1, 2, (12, 4.5), gridspec_kw={"width_ratios": [2.2, 1]})
    for f in ("top", "bottom"):
        ax[0].plot(t, sig[f"section_stress_{f}"][:, k], lw=0.7, label=f"{f} fibre")
    ax[0].axvspan(t[w][0], t[w][-1], color="0.9", zorder=0, label="analysis window")
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("normal stress [MPa]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].grid(alpha=0.3)
    duration = float(t[w][-1] - t[w][0]) + float(t[1] - t[0])
    r = fatigue.assess(sig[f"section_stress_{fibre}"][w, k], duration, spot.detail_category_mpa, spot.gamma_mf)
    edges, counts = r.histogram_edges_mpa, r.histogram_cycles_per_hour
    ax[1].bar(edges[:-1], counts, width=np.diff(edges), align="edge", color="C0", edgecolor="white")
    cutoff = spot.detail_category_mpa * fatigue.D_RATIO * fatigue.L_RATIO / spot.gamma_mf
    ax[1].axvline(cutoff, color="C3", lw=1.2, label=f"cut-off ΔσL/γMf = {cutoff:.1f} MPa")
    ax[1].set_xlabel("stress range [MPa]")
    ax[1].set_ylabel("cycles per hour")
    ax[1].set_yscale("log")
    ax[1].legend(loc="upper right", fontsize=8)
    ax[1].grid(alpha=0.3)
    life = r.life_hours
    fig.suptitle(f"{results.scenario.name}: worst section {spot.name} (detail {spot.detail_category_mpa:g}, {fibre} "
                 f"fibre): life {'unlimited' if not np.isfinite(life) else f'{life:,.0f} h'}")
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_section_life(results: Results, path=None, ax=None):
    """Fatigue life (hours of pumping at this condition, log scale) of every monitored section; sections whose every
    range lies below the cut-off (no damage) are drawn hatched at the top of the axis."""
    from boompump.cosim.analysis import section_fatigue

    fat = section_fatigue(results, analysis_window(results))["fatigue"]
    names = list(fat)
    life = np.array([np.inf if fat[n]["life_hours"] is None else fat[n]["life_hours"] for n in names])
    fig, (ax,) = panels(ax, 1, 1, 1, (10, 4.5))
    finite = life[np.isfinite(life)]
    top = 10 ** np.ceil(np.log10(max(finite.max() * 10, 1e5))) if len(finite) else 1e8
    bars = ax.bar(names, np.where(np.isfinite(life), life, top), color=["C0" if np.isfinite(v) else "0.85" for v in life])
    for b, v in zip(bars, life):
        if not np.isfinite(v):
            b.set_hatch("//")
    ax.set_yscale("log")
    ax.set_ylim(top=top)
    ax.axhline(1e4, color="C3", lw=1.0, ls="--", label="10,000 h")
    ax.set_ylabel("fatigue life [h of pumping]")
    ax.tick_params(axis="x", rotation=60, labelsize=8)
    ax.legend(loc="upper center", fontsize=8, title="hatched: no range above the cut-off", title_fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{results.scenario.name}: EN 1993-1-9 fatigue life per monitored section")
    fig.tight_layout()
    finish(fig, path)
    return fig
