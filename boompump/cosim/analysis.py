"""Read-outs of co-simulation results that the tests, the benchmarks and users share.

* `fit_ring_down`: frequency and damping of a free decay by a least-squares fit of two damped modes.
* `stroke_frequency_hz`: the pump's actual stroke rhythm, from the S-valve swings recorded in a run.
* `steady_rms`: RMS of the tip-5 acceleration magnitude after a start time.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import curve_fit


def _two_modes(t, a1, p1, f1, z1, a2, p2, f2, z2, c):
    w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
    return (a1 * np.exp(-z1 * w1 * t) * np.cos(w1 * np.sqrt(1 - z1 * z1) * t + p1)
            + a2 * np.exp(-z2 * w2 * t) * np.cos(w2 * np.sqrt(1 - z2 * z2) * t + p2) + c)


def fit_ring_down(t: np.ndarray, x: np.ndarray, f_guess_hz, zeta_guess) -> tuple[float, float, float, float]:
    """Fit x(t) (a free decay) with two damped modes; returns (f1 Hz, ζ1, f2 Hz, ζ2).

    The guesses (e.g. from `boompump.boom.modal.modes`) only start the fit; phases are tried at 8 values.
    """
    t = np.asarray(t) - t[0]
    x = np.asarray(x)
    best = None
    for phase in np.linspace(-np.pi, np.pi, 8, endpoint=False):
        p0 = [np.abs(x).max(), phase, f_guess_hz[0], zeta_guess[0], 0.1 * np.abs(x).max(), 0.0, f_guess_hz[1],
              zeta_guess[1], 0.0]
        try:
            popt, _ = curve_fit(_two_modes, t, x, p0=p0, maxfev=20000)
        except RuntimeError:
            continue
        err = float(np.sum((_two_modes(t, *popt) - x) ** 2))
        if best is None or err < best[0]:
            best = (err, popt)
    if best is None:
        raise RuntimeError("ring-down fit did not converge")
    p = best[1]
    return float(p[2]), float(abs(p[3])), float(p[6]), float(abs(p[7]))


def stroke_frequency_hz(results, start_s: float = 0.0) -> float:
    """Strokes per second from the S-valve swing starts recorded after start_s."""
    s, t = results.signals["pump_s_valve"], results.time_s
    swings = t[1:][(s[1:] == 2) & (s[:-1] != 2) & (t[1:] >= start_s)]
    if len(swings) < 3:
        return float("nan")
    return float(1.0 / np.mean(np.diff(swings)))


def steady_rms(results, start_s: float) -> float:
    """RMS of the tip-5 acceleration magnitude (m/s²) from start_s to the end."""
    w = results.time_s >= start_s
    a = results.signals["tip5_acceleration"][w]
    return float(np.sqrt(np.mean(np.sum(a**2, axis=1))))


def weight_moment_cylinder_forces(physics) -> np.ndarray:
    """Cylinder forces (N) that hold the boom's weight, from a moment balance about every main joint.

    An independent check of the static state: for joint j, the weight of every body carried by the joint
    (its subtree) times its horizontal lever about the joint, divided by the cylinder's lever arm at the
    current joint angle (`boompump.boom.cylinders.lever_arm_m`). Valid at rest with no other loads.
    """
    import mujoco

    from boompump.boom import cylinders

    m, d = physics.model, physics.data
    mujoco.mj_forward(m, d)
    g = -m.opt.gravity[2]
    out = np.zeros(len(physics.cylinder_joints))
    for n, j in enumerate(physics.cylinder_joints):
        root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{physics.boom.links[j].name}_seg00")
        x_joint = d.xanchor[m.body_jntadr[root]][0]
        moment = 0.0
        for b in range(m.nbody):
            a = b
            while a > 0 and a != root:
                a = m.body_parentid[a]
            if a == root:
                moment += m.body_mass[b] * g * (d.xipos[b][0] - x_joint)
        out[n] = moment / cylinders.lever_arm_m(physics.boom.joints[j].cylinder, d.qpos[physics.main_dofs[n]])
    return out


def analysis_window(results) -> np.ndarray:
    """Boolean mask of the steady part used for the summary: after the pump's ramp plus 10 s (or the second half
    of a pumping run, whichever is later); the whole run without pumping."""
    t = results.time_s
    sc = results.scenario
    if sc.pump is None:
        return np.ones_like(t, dtype=bool)
    start = max(sc.pump.start_s + sc.pump.ramp_s + 10.0, 0.5 * t[-1] if len(t) else 0.0)
    mask = t >= start
    return mask if mask.sum() >= 8 else np.ones_like(t, dtype=bool)
