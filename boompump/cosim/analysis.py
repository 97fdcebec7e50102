"""Read-outs of co-simulation results that the tests, the benchmarks and users share.

* `fit_ring_down`: frequency and damping of a free decay by a least-squares fit of two damped modes.
* `stroke_frequency_hz`: the pump's actual stroke rhythm, from the S-valve swings recorded in a run.
* `steady_rms`: RMS of the tip-5 acceleration magnitude after a start time.
* `section_fatigue`: EN 1993-1-9 fatigue of every monitored section over the analysis window (`boompump.fatigue`).
* `tip_placement`: how far the tip wanders about its mean pose (mm), what the operator sees.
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


def lowpass_tip_acceleration(results, band_hz: float) -> np.ndarray:
    """The (x, z) tip-5 acceleration of a whole run below ``band_hz`` (m/s²): zero-phase 4th-order Butterworth
    (`scipy.signal.sosfiltfilt`), the filter of control-eval's and the sweeps' in-band RMS."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(results.time_s[1] - results.time_s[0])
    return sosfiltfilt(butter(4, band_hz, fs=fs, output="sos"), results.signals["tip5_acceleration"], axis=0)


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
    of a pumping run, whichever is later); the whole run without pumping; a steady run's window (the results'
    ``steady``, `boompump.cosim.steady`)."""
    t = results.time_s
    sc = results.scenario
    steady = getattr(results, "steady", None)  # a steady run (boompump.cosim.steady): its converged window
    if steady is not None and (t >= steady["window_start_s"] - 1e-9).sum() >= 8:
        return t >= steady["window_start_s"] - 1e-9
    if sc.pump is None:
        return np.ones_like(t, dtype=bool)
    start = max(sc.pump.start_s + sc.pump.ramp_s + 10.0, 0.5 * t[-1] if len(t) else 0.0)
    mask = t >= start
    return mask if mask.sum() >= 8 else np.ones_like(t, dtype=bool)


def section_fatigue(results, window) -> dict:
    """Per monitored section over the analysis window: the fatigue read-outs of `boompump.fatigue.assess` (damage
    per hour of this condition, life in hours of pumping, the equivalent range at 2e6 cycles, the largest range, the
    detail category) of the fibre (top or bottom) that takes the more damage, and the static utilisation (the
    largest stress of the window over the steel's yield strength); ``worst_section`` is the one of shortest life.
    Empty when the boom file has no hot spots."""
    from boompump.fatigue import assess

    sig = results.signals
    if "section_stress_top" not in sig:
        return {}
    t = results.time_s[window]
    duration = float(t[-1] - t[0]) + (float(t[1] - t[0]) if len(t) > 1 else 0.0)
    spots = results.boom.sections.hot_spots
    fatigue, worst, worst_key = {}, None, None
    for k, spot in enumerate(spots):
        best = None
        for fibre in ("top", "bottom"):
            stress = sig[f"section_stress_{fibre}"][window, k]
            r = assess(stress, duration, spot.detail_category_mpa, spot.gamma_mf)
            if best is None or r.damage_per_hour > best[1].damage_per_hour:
                best = (fibre, r, stress)
        fibre, r, _ = best
        sec = results.boom.sections.turret if spot.link == 0 else results.boom.sections.links[spot.link - 1]
        peak = max(float(np.abs(sig[f"section_stress_{f}"][window, k]).max()) for f in ("top", "bottom"))
        fatigue[spot.name] = r.to_dict() | {"fibre": fibre, "static_utilisation": peak * 1e6 / sec.yield_strength_pa}
        # shortest life first; among unlimited lives, the section whose largest factored range comes nearest its
        # detail category
        key = (r.life_hours, -r.max_stress_range_mpa * spot.gamma_mf / spot.detail_category_mpa)
        if worst is None or key < worst_key:
            worst, worst_key = spot.name, key
    return {"fatigue": fatigue, "worst_section": worst}


def tip_placement(results, window) -> dict:
    """The tip's displacement about its mean pose over the analysis window (the end hose's outlet when the run
    records it, else the link-5 tip), mm: RMS and peak to peak, horizontal and vertical; the headline RMS is that of
    the displacement vector (√(rms_x² + rms_z²)), the headline peak to peak the larger of the two directions."""
    sig = results.signals
    pos = sig["hose_outlet_position"] if "hose_outlet_position" in sig else sig["tip5_position"]
    p = pos[window]
    if len(p) == 0:
        return {}
    dev = (p - p.mean(axis=0)) * 1e3
    rms = np.sqrt(np.mean(dev**2, axis=0))
    ptp = np.ptp(p, axis=0) * 1e3
    return {"tip_displacement_rms_mm": float(np.hypot(*rms)), "tip_displacement_peak_to_peak_mm": float(ptp.max()),
            "tip_displacement_mm": {"horizontal_rms": float(rms[0]), "vertical_rms": float(rms[1]),
                                    "horizontal_peak_to_peak": float(ptp[0]), "vertical_peak_to_peak": float(ptp[1])}}
