"""Plots a user looks at first: the boom and its mode shapes (side and top views for a spatial boom), the pump alone (one run, and its sensitivity).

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


def boom_points(physics, qpos: np.ndarray, marker_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y, z) of the turret pivot, every piece origin and the tip for joint positions qpos, and the same
    points moved ``marker_m`` along each body's own z axis (a piece's vertical: a twist of the link swings them
    sideways while its axis stays put). Shapes (n, 3) each."""
    m = physics.model
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{physics.boom.links[-1].name}_tip")
    axis = np.vstack([d.xpos[1:], d.site_xpos[tip]])
    up = np.vstack([d.xmat[1:].reshape(-1, 3, 3)[:, :, 2], d.site_xmat[tip].reshape(3, 3)[:, 2]])
    return axis, axis + marker_m * up


def _mode_title(modes, k: int) -> str:
    kind = f", {modes.kinds[k]}" if modes.kinds else ""
    return f"mode {k + 1}: {modes.frequencies_hz[k]:.3f} Hz, ζ = {100 * modes.damping_ratios[k]:.2f} %{kind}"


def plot_modes(physics, modes, path=None, title: str = "", count: int = 4, ax=None, select=None):
    """Draw the boom at its equilibrium and its first ``count`` mode shapes (or the modes of the 0-based indices
    ``select``), scaled for visibility; returns the Figure.

    A planar boom: one side view (x-z) per mode. A spatial boom: a side view (x-z) and a top view (x-y) per mode,
    side by side (``ax``: two Axes per mode); the top view also draws each section's vertical as a tick
    (`boom_points`), so that a torsional mode, which leaves the link axis in place, shows as the ticks swinging
    sideways."""
    q0 = physics.data.qpos.copy()
    which = list(range(min(count, len(modes.frequencies_hz)))) if select is None else [int(k) for k in select]
    if not physics.boom.planar:
        return _plot_modes_spatial(physics, modes, which, path, title, ax)
    base = boom_polyline(physics, q0)
    n = len(which)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = panels(ax, n, rows, cols, (6.0 * cols, 3.6 * rows))
    span = np.ptp(base, axis=0).max()
    for k, ax in zip(which, axes):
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


def _plot_modes_spatial(physics, modes, which, path, title, ax):
    """`plot_modes` of a spatial boom: per mode a row of two panels, the side view (x-z) and the top view (x-y)."""
    q0 = physics.data.qpos.copy()
    axis0, _ = boom_points(physics, q0)
    span = np.ptp(axis0, axis=0).max()
    marker = 0.04 * span
    axis0, up0 = boom_points(physics, q0, marker)
    n = len(which)
    fig, axes = panels(ax, 2 * n, n, 2, (12.0, 3.3 * n))
    for row, k in enumerate(which):
        side, top = axes[2 * row], axes[2 * row + 1]
        axis1, up1 = boom_points(physics, q0 + 1e-3 * modes.shapes[:, k], marker)
        d_axis, d_up = axis1 - axis0, up1 - up0
        scale = 0.08 * span / max(np.abs(d_axis).max(), np.abs(d_up).max(), 1e-12)
        for a, (i, j), name in ((side, (0, 2), "z"), (top, (0, 1), "y")):
            a.plot(axis0[:, i], axis0[:, j], color="0.6", lw=3, label="equilibrium")
            for sign, style, colour in ((1, "-", "C0"), (-1, "--", "C1")):
                pts = axis0 + sign * scale * d_axis
                a.plot(pts[:, i], pts[:, j], style, color=colour, lw=1.6)
                if a is top:  # each section's vertical: a twist swings these ticks sideways
                    ends = up0 + sign * scale * d_up
                    segs = np.stack([pts[:, [i, j]], ends[:, [i, j]]], axis=1)
                    for seg in segs:
                        a.plot(seg[:, 0], seg[:, 1], "-", color=colour, lw=0.8, alpha=0.8)
            a.set_xlabel("x [m]")
            a.set_ylabel(f"{name} [m]")
            a.set_aspect("equal", adjustable="datalim")
            a.grid(alpha=0.3)
        side.set_title(f"{_mode_title(modes, k)} — side view (x-z)", fontsize=10)
        top.set_title("top view (x-y), ticks: the sections' vertical", fontsize=10)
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
