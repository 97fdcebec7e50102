"""The ensemble's figure, drawn from what ensemble.json holds (so a saved ensemble can be redrawn): the tip
spectrum's 5-95 % band with the median and the nominal run, a tornado of the rank correlations with the tip
acceleration RMS, and the rank correlations of every headline number with every parameter.

Follows `boompump.figures`: returns the Figure, draws into the Axes given (``ax``: three) or a new figure, writes it
atomically with ``path``; units "quantity [unit]".
"""

from __future__ import annotations

import numpy as np

from boompump.figures import finish, panels


def _nums(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_ensemble(data: dict, path=None, ax=None):
    """Three panels from an ensemble.json dict (`boompump.studies.ensemble.run.to_json`): the spectrum band, the
    tornado of the tip-RMS rank correlations, and the correlation matrix parameters x headline numbers."""
    fig, (a_spec, a_tor, a_mat) = panels(ax, 3, 3, 1, (10, 12.5), gridspec_kw={"height_ratios": [1.3, 1, 1]})
    spec = data["spectrum"]
    f = _nums(spec["frequency_hz"])
    if len(f) and spec["members"]:
        lo, mid, hi = _nums(spec["p5"]), _nums(spec["p50"]), _nums(spec["p95"])
        a_spec.fill_between(f, lo + 1e-12, hi + 1e-12, color="C0", alpha=0.3, lw=0,
                            label=f"members 5-95 % ({spec['members']} runs)")
        a_spec.semilogy(f, mid + 1e-12, color="C0", lw=0.9, ls="--", label="members median")
    if len(f):
        nominal = _nums(spec["nominal"])
        a_spec.semilogy(f, nominal + 1e-12, color="k", lw=1.0, label="nominal run")
        a_spec.set_xlim(0, float(f[-1]))
        top = np.nanmax(np.r_[nominal, _nums(spec.get("p95") or [np.nan])])
        if np.isfinite(top) and top > 0:
            a_spec.set_ylim(1e-4 * top, 2.0 * top)  # four decades: the harmonics, not the floor between them
    a_spec.set_xlabel("frequency [Hz]")
    a_spec.set_ylabel("vertical acceleration amplitude [m/s²]")
    a_spec.set_title(f"{data.get('scenario', '')}: link-5 tip spectrum, {data['members']} members "
                     f"(seed {data['seed']}), bin by bin", fontsize=10)
    a_spec.grid(alpha=0.3, which="both")
    a_spec.legend(fontsize=8)

    results = data["results"]
    key = "tip_acceleration_rms_m_s2"
    ranks = [r for r in results[key]["ranks"] if r["spearman_rho"] is not None][::-1]
    rho = [r["spearman_rho"] for r in ranks]
    y = np.arange(len(ranks))
    a_tor.barh(y, rho, color=["C3" if v > 0 else "C0" for v in rho])
    a_tor.set_yticks(y, [r["parameter"] for r in ranks], fontsize=8)
    for yi, v in zip(y, rho):
        a_tor.text(v + (0.02 if v >= 0 else -0.02), yi, f"{v:+.2f}", va="center", ha="left" if v >= 0 else "right",
                   fontsize=8)
    a_tor.axvline(0, color="k", lw=0.8)
    a_tor.set_xlim(-1.15, 1.15)
    a_tor.set_xlabel("Spearman rank correlation with the tip acceleration RMS [1]")
    r = results[key]
    band = "" if r["p5"] is None else (f": 5 / 50 / 95 % = {r['p5']:.3g} / {r['p50']:.3g} / {r['p95']:.3g} m/s², "
                                       f"nominal {r['nominal']:.3g} m/s²")
    a_tor.set_title(f"tip acceleration RMS{band}", fontsize=10)
    a_tor.grid(alpha=0.3, axis="x")

    names = list(data["parameters"])
    outputs = list(results)
    m = np.full((len(names), len(outputs)), np.nan)
    for k, out in enumerate(outputs):
        for rr in results[out]["ranks"]:
            if rr["spearman_rho"] is not None:
                m[names.index(rr["parameter"]), k] = rr["spearman_rho"]
    im = a_mat.imshow(m, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for (i, k), v in np.ndenumerate(m):
        if np.isfinite(v):
            a_mat.text(k, i, f"{v:+.2f}", ha="center", va="center", fontsize=7, color="w" if abs(v) > 0.6 else "k")
    a_mat.set_yticks(range(len(names)), names, fontsize=8)
    a_mat.set_xticks(range(len(outputs)), [f"{results[o]['label']} [{results[o]['unit']}]" for o in outputs],
                     fontsize=7, rotation=20, ha="right")
    fig.colorbar(im, ax=a_mat, label="Spearman rank correlation [1]")
    a_mat.set_title("rank correlation of each headline number with each parameter", fontsize=10)
    fig.tight_layout()
    finish(fig, path)
    return fig
