"""Plots a user looks at first: the boom and its mode shapes, the pump alone (one run, and its sensitivity).

The conventions (Figure returned, ``ax`` accepted, ``path`` written atomically, "quantity [unit]") are those of
`boompump.figures`.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from boompump.figures import finish, panels  # noqa: E402


def boom_polyline(physics, qpos: np.ndarray) -> np.ndarray:
    """World (x, z) of the turret pivot, every piece origin and the tip, for joint positions qpos."""
    m = physics.model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    pts = [d.xpos[b][[0, 2]] for b in range(1, m.nbody)]
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{physics.boom.links[-1].name}_tip")
    pts.append(d.site_xpos[tip][[0, 2]])
    return np.array(pts)


def plot_modes(physics, modes, path=None, title: str = "", count: int = 4, ax=None):
    """Draw the boom at its equilibrium and its first ``count`` mode shapes (scaled for visibility), one panel
    each; returns the Figure."""
    q0 = physics.data.qpos.copy()
    base = boom_polyline(physics, q0)
    n = min(count, len(modes.frequencies_hz))
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = panels(ax, n, rows, cols, (6.0 * cols, 3.6 * rows))
    span = np.ptp(base, axis=0).max()
    for k, ax in enumerate(axes):
        shape = modes.shapes[:, k]
        disp = boom_polyline(physics, q0 + 1e-3 * shape) - base
        scale = 0.08 * span / max(np.abs(disp).max(), 1e-12)
        ax.plot(base[:, 0], base[:, 1], color="0.6", lw=3, label="equilibrium")
        for sign, style in ((1, "-"), (-1, "--")):
            pts = base + sign * scale * disp
            ax.plot(pts[:, 0], pts[:, 1], style, color="C0" if sign > 0 else "C1", lw=1.6)
        ax.set_title(f"mode {k + 1}: {modes.frequencies_hz[k]:.3f} Hz, ζ = {100 * modes.damping_ratios[k]:.2f} %", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_ylabel("z [m]")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title} — mode shapes (exaggerated)")
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_pump_run(hist: np.ndarray, path, params, title: str, ax=None):
    """Oil pressures, strokes, concrete flow and inlet pressure over the last cycles of a `boompump.pump.standalone.simulate` history (written to ``path``)."""
    t = hist[:, 0]
    keep = t >= max(t[-1] - 3.0 / max(params.stroke_frequency_hz, 0.1) * 2.0, 0.0)
    t = t[keep]
    h = hist[keep]
    fig, ax = panels(ax, 4, 4, 1, (9, 10), sharex=True)
    ax[0].plot(t, h[:, 1] / 1e5, label="P1 (C1, piston side 1)")
    ax[0].plot(t, h[:, 3] / 1e5, label="P4 (C4, piston side 2)")
    ax[0].plot(t, h[:, 2] / 1e5, label="P2 = P3 (slave)")
    ax[0].set_ylabel("oil pressure [bar]")
    ax[1].plot(t, h[:, 4], label="piston 1")
    ax[1].plot(t, h[:, 5], label="piston 2")
    ax[1].set_ylabel("stroke y [m]")
    ax[2].plot(t, h[:, 6] * 3600.0, color="k")
    ax[2].set_ylabel("concrete flow [m³/h]")
    ax[3].plot(t, h[:, 7] / 1e5, color="C3")
    ax[3].set_ylabel("inlet pressure [bar]")
    ax[3].set_xlabel("time [s]")
    swing = h[:, 8] == 2
    for a in ax:
        a.grid(True, alpha=0.3)
        a.fill_between(t, 0, 1, where=swing, transform=a.get_xaxis_transform(), color="0.85", zorder=0,
                       label="S-valve swinging" if a is ax[2] else None)
    for a in ax[:3]:
        a.legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    finish(fig, path)
    return fig


def plot_pump_sensitivity(result: dict, path=None, ax=None):
    """The four panels of `boompump.pump.standalone.sensitivity` over oil flow and head; returns the Figure."""
    fig, ax = panels(ax, 4, 2, 2, (11, 8))
    for i, head in enumerate(result["heads"]):
        rows = [r for r in result["rows"] if r["head_m"] == head]
        q = [r["oil_flow_m3_s"] * 60000 for r in rows]
        col = f"C{i}"
        ax[0].plot(q, [r["stroke_frequency_hz"] for r in rows], "o", color=col, label=f"h = {head:g} m")
        ax[1].plot(q, [r["steady_mean_output_m3_per_h"] for r in rows], "o-", color=col)
        ax[2].plot(q, [r["steady_mean_inlet_pressure_pa"] / 1e5 for r in rows], "o-", color=col,
                   label="mean" if i == 0 else None)
        ax[2].plot(q, [r["steady_peak_inlet_pressure_pa"] / 1e5 for r in rows], "s--", color=col, mfc="none",
                   label="peak" if i == 0 else None)
        ax[3].plot(q, [r["steady_peak_pipe_force_n"] / 1e3 for r in rows], "o-", color=col)
    rows = [r for r in result["rows"] if r["head_m"] == result["heads"][0]]
    ax[0].plot([r["oil_flow_m3_s"] * 60000 for r in rows], [r["kinematic_stroke_frequency_hz"] for r in rows], "k-",
               lw=0.8, label="kinematic A_p L / Q + t_swing")
    ax[0].set_ylabel("stroke frequency [Hz]")
    ax[1].set_ylabel("mean concrete output [m³/h]")
    ax[2].set_ylabel("inlet pressure, steady strokes [bar]")
    ax[3].set_ylabel("peak wall force on the straight line [kN]")
    for a in ax:
        a.set_xlabel("oil flow [L/min]")
        a.grid(True, alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[2].legend(fontsize=8)
    fig.suptitle("pump sensitivity: oil flow x head (globe valve), steady strokes")
    fig.tight_layout()
    finish(fig, path)
    return fig
