"""The plot of `boompump motion-eval`: the tip path and the residual, strategy by strategy."""

from __future__ import annotations

import numpy as np

from boompump.figures import finish, panels


def plot_report(rep: dict, path=None, ax=None):
    """Left: the tip's path (x, z relative to the start, m) of every strategy; right: the tip's displacement from
    the target (mm) against time from the move's start, the ±20 mm band shaded. Returns the Figure."""
    fig, (a_path, a_res) = panels(ax, 2, 1, 2, (12, 4.8))
    target = np.asarray(rep["target_tip_m"]) - np.asarray(rep["start_tip_m"])
    for r in rep["strategies"]:
        if "_trace" not in r:
            continue
        t, pos, end = r["_trace"]
        label = f"{r['shaper']}" + ("" if r["controller"] == "none" else f" + {r['controller']}")
        a_path.plot(pos[:, 0], pos[:, 1], lw=1, label=label)
        err = np.hypot(*(pos - target).T) * 1e3
        a_res.plot(t, err, lw=1, label=f"{label} ({r['residual_tip_rms_mm']:.0f} mm RMS, +{r['added_move_time_s']:.1f} s)")
    a_path.plot([0, target[0]], [0, target[1]], "k--", lw=0.8, label="straight line")
    a_path.set_xlabel("tip x from start [m]")
    a_path.set_ylabel("tip z from start [m]")
    a_path.set_title(f"{rep['config']}: tip path")
    a_path.legend(fontsize=7)
    a_res.axhspan(0, 20, color="0.9")
    a_res.set_yscale("log")
    a_res.set_xlabel("time from the move's start [s]")
    a_res.set_ylabel("tip distance from target [mm]")
    a_res.set_title("residual (10 s after each move's end measured)")
    a_res.legend(fontsize=7)
    fig.tight_layout()
    finish(fig, path)
    return fig
