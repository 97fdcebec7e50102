"""Independent modal space control (IMSC, Meirovitch; the method of the paper's group, Resta, Ripamonti et al.)
with a modal observer, on the first modes.

Design (`design_imsc`), at one configuration:

1. **Modal model**: the linear model (`boompump.coupling.linear_model`) in its real modal basis, reduced to the first
   ``n_modes`` modes and the valve lags (`modal_truncation`, residualised so the static gain stays exact), sampled
   at the controller's rate.
2. **Modal observer**: a Kalman predictor on that reduced model, with the same sensor-bias states as the LQG
   (`boompump.controllers.lqg.bias_kalman`): it estimates the modal coordinates from the realistic sensors only.
3. **Independent modal laws**: each mode k is controlled on its own, as a single-degree-of-freedom oscillator in
   its modal coordinate η_k = ψ_k q (ψ_k the left eigenvector of M⁻¹K, ψ_k φ_k = 1): the modal acceleration
   f_k = −2 Δζ_k ω_k η̇_k adds ``added_damping`` Δζ_k to its damping ratio without touching its frequency. η̇ is
   read from the observed modal state.
4. **Actuator allocation**: the valve set-points drive the modes through Ψ ∂q̈/∂a (1/s² per m); the commands are
   the least-squares (minimum-norm) u = (Ψ ∂q̈/∂a)⁺ f, the valve lag (τ = 0.05 s) neglected in the allocation and
   left to the closed-loop check, which uses the full model.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg as sl

from boompump.boom.sensors import SensorNoise
from boompump.controllers.base import DEFAULT_SAMPLE_TIME_S, LinearController
from boompump.controllers.lqg import DEFAULT_DISTURBANCE_STD, bias_kalman
from boompump.coupling.linear_model import Linearization, modal_basis, modal_truncation


def design_imsc(lin: Linearization, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, n_modes: int = 2,
                added_damping: float = 0.3, noise: SensorNoise = SensorNoise(),
                disturbance_std=DEFAULT_DISTURBANCE_STD, bias_bandwidth_hz: float = 0.03,
                accelerometer_weight: float = 0.01, name: str = "imsc") -> LinearController:
    """An IMSC controller with a modal observer (see the module doc)."""
    nv = lin.n_q
    nu = lin.n_commands
    reduced = modal_truncation(lin.statespace(), n_modes)
    rd = control.sample_system(reduced, sample_time_s, "zoh")
    A, Bu, Bw, C = rd.A, rd.B[:, :nu], rd.B[:, nu:], rd.C
    Aa, Ba, Ca, L = bias_kalman(lin, A, Bu, Bw, C, sample_time_s, noise, disturbance_std, bias_bandwidth_hz,
                                accelerometer_weight)
    # undamped modes of the full model, from its q̈ rows (q̈ = −M⁻¹K q − ...): right eigenvectors φ_k of M⁻¹K and
    # left ones ψ_k scaled so that ψ_k φ_k = 1, so η_k = ψ_k q is the k-th modal coordinate (ψ_k ∝ φ_kᵀ M)
    w2, left, right = sl.eig(-lin.A[nv : 2 * nv, :nv], left=True)
    order = np.argsort(w2.real)[:n_modes]
    w = np.sqrt(np.abs(w2.real[order]))
    Phi, Psi = right[:, order].real, left[:, order].real.T
    Psi /= np.einsum("ij,ji->i", Psi, Phi)[:, None]
    # modal velocity from the observed modal state: q̇ ≈ T_v z (the kept columns of the real modal basis)
    T, n_keep = modal_basis(lin.A, n_modes)
    Sv = Psi @ T[nv : 2 * nv, :n_keep]  # η̇ from z
    Ba_modal = Psi @ lin.A[nv : 2 * nv, 2 * nv :]  # η̈ per unit valve set-point, 1/s² per m
    Ga = np.diag(2.0 * added_damping * w)  # f_k = −2 Δζ ω η̇  (η̈ units)
    Kz = np.linalg.pinv(Ba_modal) @ Ga @ Sv  # u = −Kz ẑ
    ne, ny = Aa.shape[0], C.shape[0]
    Ka = np.hstack([Kz, np.zeros((nu, ne - A.shape[0]))])
    return LinearController(
        name=name, sample_time_s=sample_time_s, A=Aa - L @ Ca, B_y=L, B_u=Ba, C=-Ka, D_y=np.zeros((nu, ny)),
        y_ref=lin.y0.copy(), sensor_names=lin.output_names,
        description=f"IMSC on modes 1-{n_modes} (added damping {added_damping:g} each) with a modal Kalman observer, "
                    f"{1 / sample_time_s:g} Hz",
        info={"n_modes": n_modes, "added_damping": added_damping, "modal_frequencies_hz": w / (2 * np.pi)},
    )
