"""LQG: LQR state feedback with a Kalman-filter state estimator, designed with python-control on the linear model.

Design (`design_lqg`), on the boom's `Linearization` at one configuration (`boompump.coupling.linear_model`), sampled at the
controller's rate with a zero-order hold (x[n+1] = A x + B_u u + B_w w, y = C x + v):

1. **Regulator** (`control.dlqr`): minimise Σ xᵀQx + uᵀRu with Q weighting the first ``n_modes`` structural modes by
   the tip-5 acceleration (x and z) each produces (each mode's pair of real modal coordinates, scaled by it, m/s²;
   ``weight_power`` > 0 tilts the weights towards the low modes by (ω_1/ω_k)^(2 power)), and R = ρ I / (1 mm)², ρ
   the tuning knob (``effort``): the modes are penalised by what the report measures, the commands by stroke.
   The plant is augmented with a first-order low-pass on every command (``rolloff_hz``, inside the controller), so
   the controller's gain falls off above it.
2. **Estimator** (`control.dlqe`): the state is augmented with one random-walk bias per inclinometer, force and
   stroke sensor (b[n+1] = b[n] + η), so static offsets (the pose, the pump's mean load, a mass error) are absorbed
   by the biases and never reach the regulator; the biases are always observable when the plant has no pole at
   z = 1. Process noise: the three pump disturbance signals (through B_w, standard deviations ``disturbance_std``)
   and the bias walks (``bias_bandwidth_hz``: about the estimator's corner for the offsets, well below f1);
   measurement noise: the sensors' (`SensorNoise`).
3. **Controller**: x̂[n+1] = A x̂ + B_u u_applied + L (y − y_ref − C x̂) (predictor form of `dlqe`), and the
   commands through the roll-off, f[n+1] = a f − (1 − a)(K_x x̂ + K_f f), u = f (`lqg_matrices`); the correction at
   sample n uses the measurements up to n − 1, which leaves the sample period for computing it.
"""

from __future__ import annotations

import control
import numpy as np

from boompump.coupling.linear_model import Linearization, modal_basis, vertical_submodel
from boompump.boom.sensors import SensorNoise
from boompump.controllers.base import DEFAULT_SAMPLE_TIME_S, LinearController, discrete_plant, natural_frequencies_hz

# Per-sample standard deviations of the pump's disturbance signals (friction gradient Pa/m, dynamic pressure Pa,
# pressure gradient Pa/m) in the estimator: tuning intensities of a white-noise model. The friction gradient's is the
# size of its stroke-to-stroke swings in `boompump.pump` at the default flow (2e3 Pa/m). The other two were that
# too (5e5 Pa, 2e3 Pa/m) while the pipe crossed the joints on a chord; through the swivels (issue 15) they load
# the elbow pairs at every joint, whose generalised forces on the straight boom are 600-850 times the chord's, mostly
# in local modes far above the controllers' band, and at those intensities the estimator chased them: the IMSC and
# the LQG blended between poses went unstable. A scan of 1, 0.1, 0.03 and 0.01 times (tests/test_control.py's
# linear-model checks: every pose, half-way between, +-30 % mass and stiffness, the empty pipe) kept 0.03, the
# largest that passes them all; it also makes the m-fold IMSC stable.
DEFAULT_DISTURBANCE_STD = (2.0e3, 1.5e4, 60.0)
BIASED_GROUPS = ("inclination", "cylinder_force", "cylinder_stroke")


def _bias_selection(lin: Linearization) -> np.ndarray:
    """Indices of the sensors that get a bias state (all but the accelerometers)."""
    return np.array([i for i, n in enumerate(lin.output_names) if "acceleration" not in n])


def regulator_weight(lin: Linearization, n_modes: int, tip_output: str = "link5_tip_acceleration",
                     power: float = 1.0) -> np.ndarray:
    """State weight Q of the first ``n_modes`` modes by their tip acceleration (see the module doc), times
    (ω_1/ω_k)^(2 power): power 1 weighs the tip velocity, 2 the tip displacement, 0 the acceleration."""
    T, _ = modal_basis(lin.A, n_modes)
    wk = 2 * np.pi * natural_frequencies_hz(lin.A, n_modes)
    Ti = np.linalg.inv(T)
    c_tip = lin.C[[i for i, n in enumerate(lin.output_names) if n.startswith(tip_output)]]
    Q = np.zeros((lin.A.shape[0],) * 2)
    for k in range(n_modes):
        rows = Ti[2 * k : 2 * k + 2]
        scale = np.linalg.norm(c_tip @ T[:, 2 * k : 2 * k + 2]) * (wk[0] / wk[k]) ** power
        Q += scale**2 * rows.T @ rows
    return 0.5 * (Q + Q.T)


def design_lqg(lin: Linearization, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, effort: float = 0.1,
               n_modes: int = 5, noise: SensorNoise = SensorNoise(), disturbance_std=DEFAULT_DISTURBANCE_STD,
               bias_bandwidth_hz: float = 0.03, accelerometer_weight: float = 0.01, rolloff_hz: float = 4.0,
               weight_power: float = 0.0, name: str = "lqg") -> LinearController:
    """An LQG controller for the boom at ``lin``'s configuration (see the module doc for the method).

    The defaults are the robust choice of the design study in docs/control.md: they keep every named configuration
    stable, with the pipe empty and with ±30 % mass and stiffness errors, at ζ1 ≥ 15 %.

    On a spatial boom (issue 16) the design model is `vertical_submodel(lin)`: the LQG acts through the cylinders
    alone, on the sensors of the co-simulation's bus, with the in-plane states (the slew drive and the lateral
    accelerometers are the lateral LQG's, `boompump.controllers.lateral`); a planar boom's model is that already.
    """
    lin = vertical_submodel(lin)  # a spatial boom: the cylinders, the bus's sensors, the in-plane states
    A, Bu, Bw, C, _, _ = discrete_plant(lin, sample_time_s)
    nx, nu = Bu.shape
    # roll-off: a first-order low-pass on every command (inside the controller), so its gain falls above rolloff_hz
    a = np.exp(-2 * np.pi * rolloff_hz * sample_time_s) if rolloff_hz else 0.0
    Ar = np.block([[A, Bu], [np.zeros((nu, nx)), a * np.eye(nu)]])
    Br = np.vstack([np.zeros((nx, nu)), (1 - a) * np.eye(nu)])
    Q = np.zeros((nx + nu,) * 2)
    Q[:nx, :nx] = regulator_weight(lin, n_modes, power=weight_power)
    R = effort * np.eye(nu) / 1e-3**2
    K, _, _ = control.dlqr(Ar, Br, Q, R)
    Kx, Kf = K[:, :nx], K[:, nx:]
    Aa, Ba, Ca, L = bias_kalman(lin, A, Bu, Bw, C, sample_time_s, noise, disturbance_std, bias_bandwidth_hz,
                                accelerometer_weight)
    ne, ny = Aa.shape[0], C.shape[0]
    Ka = np.hstack([Kx, np.zeros((nu, ne - nx))])
    Ac, By, Bc, Cc = lqg_matrices(Aa, Ba, Ca, L, Ka, Kf, a)
    return LinearController(
        name=name, sample_time_s=sample_time_s, A=Ac, B_y=By, B_u=Bc, C=Cc, D_y=np.zeros((nu, ny)),
        y_ref=lin.y0.copy(), sensor_names=lin.output_names,
        description=f"LQG (LQR on modes 1-{n_modes} by tip acceleration, effort {effort:g}, roll-off "
                    f"{rolloff_hz:g} Hz; Kalman filter with sensor biases), {1 / sample_time_s:g} Hz",
        info={"effort": effort, "n_modes": n_modes, "regulator_poles": np.linalg.eigvals(Ar - Br @ K),
              "estimator_poles": np.linalg.eigvals(Aa - L @ Ca),
              "parts": {"Aa": Aa, "Ba": Ba, "Ca": Ca, "L": L, "Ka": Ka, "Kf": Kf, "rolloff_pole": a}},
    )


def lqg_matrices(Aa, Ba, Ca, L, Ka, Kf, a):
    """The controller's (A_c, B_y, B_u, C) from its parts: state (estimate x̂, filtered command f),
    x̂+ = (A_a − L C_a) x̂ + B_a u_applied + L e,  f+ = a f − (1 − a)(K_a x̂ + K_f f),  u = f."""
    ne, nu, ny = Aa.shape[0], Ba.shape[1], Ca.shape[0]
    Ac = np.block([[Aa - L @ Ca, np.zeros((ne, nu))], [-(1 - a) * Ka, a * np.eye(nu) - (1 - a) * Kf]])
    By = np.vstack([L, np.zeros((nu, ny))])
    Bc = np.vstack([Ba, np.zeros((nu, nu))])
    Cc = np.hstack([np.zeros((nu, ne)), np.eye(nu)])
    return Ac, By, Bc, Cc


def bias_kalman(lin: Linearization, A, Bu, Bw, C, sample_time_s: float, noise: SensorNoise, disturbance_std,
                bias_bandwidth_hz: float, accelerometer_weight: float):
    """Steady Kalman predictor (`control.dlqe`) of the model (A, B_u, B_w, C) augmented with one random-walk bias per
    inclinometer, force and stroke sensor; returns (A_a, B_a, C_a, L). ``accelerometer_weight`` < 1 trusts the
    accelerometers less than their noise says (they see the high modes the model is least sure of)."""
    nx, nu = Bu.shape
    sel = _bias_selection(lin)
    ny, nb = C.shape[0], len(sel)
    Aa = np.block([[A, np.zeros((nx, nb))], [np.zeros((nb, nx)), np.eye(nb)]])
    E = np.zeros((ny, nb))
    E[sel, np.arange(nb)] = 1.0
    Ca = np.hstack([C, E])
    v_std = _noise_std(lin, noise)
    # a random walk seen through white noise of std σ_v has the Kalman corner ω ≈ σ_b / (σ_v T): σ_b from it
    b_std = v_std[sel] * 2 * np.pi * bias_bandwidth_hz * sample_time_s
    nw = Bw.shape[1]
    G = np.block([[Bw, np.zeros((nx, nb))], [np.zeros((nb, nw)), np.eye(nb)]])
    QN = np.diag(np.r_[np.asarray(disturbance_std, float) ** 2, b_std**2])
    acc = np.array(["acceleration" in n for n in lin.output_names])
    RN = np.diag(np.where(acc, v_std**2 / max(accelerometer_weight, 1e-12) ** 2, v_std**2))
    Ba = np.vstack([Bu, np.zeros((nb, nu))])
    L, _, _ = control.dlqe(Aa, G, Ca, QN, RN)
    return Aa, Ba, Ca, L


def _noise_std(lin: Linearization, noise: SensorNoise) -> np.ndarray:
    """Per-sensor noise standard deviations of the linear model's outputs (floored, so R stays invertible)."""
    return np.maximum(noise.std_for(lin.output_names, dict(lin.force_noise_areas_m2)), 1e-12)
