"""Plots a user looks at first: the boom and its mode shapes."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from boompump.io import atomic_save_figure  # noqa: E402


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


def plot_modes(physics, modes, path, title: str = "", count: int = 4) -> None:
    """Draw the boom at its equilibrium and its first mode shapes (scaled for visibility)."""
    q0 = physics.data.qpos.copy()
    base = boom_polyline(physics, q0)
    n = min(count, len(modes.frequencies_hz))
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.0 * cols, 3.6 * rows), squeeze=False)
    span = np.ptp(base, axis=0).max()
    for k, ax in enumerate(axes.flat[:n]):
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
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{title} — mode shapes (exaggerated)")
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)
