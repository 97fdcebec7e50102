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
