"""The industrial baseline: decentralised cylinder-pressure feedback, each cylinder on its own force signal.

Each cylinder's valve yields to the dynamic part of its own load (the pressure feedback of boom makers'
"active damping" options): the correction is

    u_j = −g_j · H(s) · (F_j − F_j,ref),   H(s) = s / (s + ω_hp) · ω_lp / (s + ω_lp)

a band-pass on the measured force (N → m): the washout ω_hp removes the static load (whatever the pose or the
pump's mean pressure), the low-pass ω_lp keeps the loop away from the high modes. With g_j of the order of the oil
column's compliance 1/k_oil the cylinder becomes a spring in series with a damper, which dissipates the first
modes' energy. Design (`design_decentralized`): ω_hp = 2π · 0.05 Hz, ω_lp = 2π · ``lowpass_hz``, and the five
gains g_j by a Nelder-Mead search (scipy) maximising the closed-loop first-mode damping ratio on the linear model
(`closed_loop_poles`), each gain searched in log scale about 1/k_oil,j. Discretised with Tustin at the sample rate.
"""

from __future__ import annotations

import control
import numpy as np
from scipy.optimize import minimize

from boompump.controllers.base import (DEFAULT_SAMPLE_TIME_S, LinearController, closed_loop_poles, discrete_plant,
                                       first_mode_damping, natural_frequencies_hz)
from boompump.coupling.linear_model import Linearization


def _build(lin: Linearization, gains: np.ndarray, sample_time_s: float, hp_hz: float, lp_hz: float,
           name: str) -> LinearController:
    wh, wl = 2 * np.pi * hp_hz, 2 * np.pi * lp_hz
    band = control.sample_system(control.ss(control.tf([wl, 0.0], [1.0, wh + wl, wh * wl])), sample_time_s, "tustin")
    force = [i for i, n in enumerate(lin.output_names) if n.endswith("_force_n")]
    nu, ny = len(force), len(lin.output_names)
    n1 = band.nstates
    A = np.kron(np.eye(nu), band.A)
    By = np.zeros((nu * n1, ny))
    C = np.zeros((nu, nu * n1))
    Dy = np.zeros((nu, ny))
    for j, i in enumerate(force):
        By[j * n1 : (j + 1) * n1, i] = band.B[:, 0]
        C[j, j * n1 : (j + 1) * n1] = -gains[j] * band.C[0]
        Dy[j, i] = -gains[j] * band.D[0, 0]
    return LinearController(name=name, sample_time_s=sample_time_s, A=A, B_y=By, B_u=np.zeros((nu * n1, nu)), C=C,
                            D_y=Dy, y_ref=lin.y0.copy(), sensor_names=lin.output_names,
                            description=f"decentralised cylinder-pressure feedback, band-pass {hp_hz:g}-{lp_hz:g} Hz, "
                                        f"gains {', '.join(f'{g:.3g}' for g in gains)} m/N",
                            info={"gains_m_per_n": gains.copy(), "highpass_hz": hp_hz, "lowpass_hz": lp_hz})


def design_decentralized(lin: Linearization, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, lowpass_hz: float = 1.0,
                         highpass_hz: float = 0.05, name: str = "decentralized") -> LinearController:
    """Pressure-feedback gains maximising the closed-loop first-mode damping (see the module doc)."""
    f = natural_frequencies_hz(lin.A)
    plant = discrete_plant(lin, sample_time_s)  # sampled once for the whole search
    # oil-column compliance of each cylinder: the force per metre of valve set-point, from the linear model's C
    force = [i for i, n in enumerate(lin.output_names) if n.endswith("_force_n")]
    nv = lin.n_q
    k_oil = np.abs(np.diag(lin.C[force][:, 2 * nv :]))
    g0 = 1.0 / k_oil

    def cost(x):
        c = _build(lin, g0 * np.exp(x), sample_time_s, highpass_hz, lowpass_hz, name)
        p = closed_loop_poles(lin, c, plant)
        if p.real.max() >= 0:
            return 1.0 + p.real.max()
        return -first_mode_damping(p, f[0], f[1])

    n = len(g0)
    simplex = np.vstack([np.zeros(n), 1.5 * np.eye(n)])  # steps of e^1.5 in each gain
    best = minimize(cost, np.zeros(n), method="Nelder-Mead",
                    options={"maxiter": 300, "xatol": 1e-2, "fatol": 1e-4, "initial_simplex": simplex})
    return _build(lin, g0 * np.exp(best.x), sample_time_s, highpass_hz, lowpass_hz, name)
