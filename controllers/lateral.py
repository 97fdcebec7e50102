"""Lateral vibration control through the slew drive: LQGs on a spatial boom's lateral modes (issue 16).

The industrial slewing-vibration suppression: the turret's slew drive, whose command is the slew angle (the
position-servo actuator ``slew`` of a spatial boom, `boompump.coupling.linear_model.SLEW_INPUT`), gets a small
correction that damps the boom's lateral swing, from the lateral accelerometers at the tips of links 3 and 5
(``<link>_tip_acceleration_lateral_m_s2``). Both designs here are LQGs on the boom's `Linearization` at one pose,
sampled at the controller's rate (zero-order hold), on its out-of-plane part (`lateral_submodel`: the lateral and
torsion hinges and the slew; on a boom symmetric about its plane it is exactly decoupled from the in-plane states,
which the slew cannot move and the lateral accelerometers cannot see). Common to both:

* **Regulator** (discrete LQR, `dare`): Q weights the first ``n_modes`` modes by the lateral tip-5 acceleration each
  produces times (ω_1/ω_k)^(2 ``weight_power``) (`boompump.controllers.lqg.regulator_weight`), R = ρ (ω_1² r)² on
  the correction, r the slew's lever arm at the tip (`slew_arm_m`, 40 m in long-span, 3.6 m in high-reach): the
  correction is weighed by the tip acceleration it would make rigidly at ω_1, so one ``effort`` ρ fits every pose.
  The correction passes through a first-order low-pass (``rolloff_hz``, inside the controller), so its rate and
  acceleration stay within the drive's (`SlewLimits`; tests/test_lateral_control.py measures them on a slew stop).
* **Estimator** (discrete Kalman predictor, `dare`) from the lateral accelerometers (noise
  `SensorNoise.acceleration_m_s2`), process noise through the slew input (``slew_disturbance_std`` rad per sample:
  the operator's slew commands, which the controller does not know, are its largest disturbance), told the
  correction applied; the slew servo's torque acts at once, so the accelerometers' feedthrough D from the slew
  command is taken out of the innovation.

`design_lateral_lqg` (one pose: ``make_controller("lqg-lateral", boom, pose, scheduled=False)``) estimates the full
lateral model in physical joint coordinates. It is the best at its own pose, but its gains lean on the stiff local
hinge states and cancel the 3-30 Hz response between the two accelerometers: its loop gain |K P| on its own pose's
plant is <= 0.2 above 2 Hz, on the plants half-way to the other poses up to 10-180 at 3-20 Hz, and 1/8 of the way
to the next named pose it is unstable on four of the six segment ends (docs/control.md).

`design_band_limited_lqg` is the one scheduled across poses (`boompump.controllers.lateral_schedule`):

* its model is the first ``model_modes`` lateral modes (5: 0.28-9.6 Hz in long-span, below a gap to the next visible
  mode at 16-18 Hz in every pose) in real modal coordinates, the others residualised (`modal_reduction`);
* each accelerometer passes a low-pass (``sensor_hz``, ``sensor_order`` equal first-order stages, `sensor_filter`)
  inside the controller, and the sensor filters and the roll-off are in the design model, so the estimator and the
  regulator see the lag they add and the controller's own gain falls above them; its state is (sensor filters,
  estimate, roll-off);
* **the pipe's lateral forces** (a pipe beside the links, crossing over: models/boom40-crossover.toml). Designed with
  the slew as its one disturbance, the estimator read the pump's sideways forcing as slew motion: on boom40-crossover
  pumping (long-span, 0.47 Hz) its loop amplified the tip's lateral response 2.5-10 times at the 1-4 Hz harmonics (the
  linear closed loop, the disturbance inputs ``pipe_*`` of `linear_model`; the loop gain at the slew input stayed ≈
  0.5 from 0.7 to 3 Hz, its phase through −180° at 1.9 Hz), +11.0 dB below 4 Hz and +2.7 dB broadband in the
  co-simulation, the correction's acceleration 220°/s² from the 4-10 Hz response through the controller. A linear
  mechanism, not the rate limit's (5.2 of 6°/s). So the Kalman predictor's process noise also enters through the
  pipe-force inputs (``pipe_disturbance``: each scaled to the tip-5 lateral acceleration variance the slew disturbance
  makes, `_pipe_columns`), and the regulator weights modes 2-3 by their tip velocity (``pumping_mode_weight`` × the
  mode-1 scale): the second harmonic's and third's lines straddle the 1.2 Hz mode (ζ 0.025 open), which the
  estimator's term alone left at ζ 0.027 and the response +0.55 dB below 4 Hz. Where the pipe forces do not move the
  lateral model (boom40-spatial: the line on the links' axis) both terms are absent and the design is the one without
  them bit for bit. Their price on boom40-crossover: the slew-stop residual cut 10.8 / 10.3 / 11.5 dB (15.9 / 15.4 /
  16.8 without them; docs/control.md).

The controller's one output is the slew angle command correction (rad), added to the operator's slew command.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import control
import numpy as np

from boompump.boom.sensors import SensorNoise
from boompump.controllers.base import DEFAULT_SAMPLE_TIME_S, LinearController, natural_frequencies_hz
from boompump.controllers.lqg import lqg_matrices, regulator_weight
from boompump.coupling.linear_model import SLEW_INPUT, Linearization, lateral_output_name

TIP_OUTPUT = lateral_output_name("link5")


@dataclass(frozen=True)
class SlewLimits:
    """The slew drive's limits for a correction (boom file [slew]: max_rate_deg_s, max_acceleration_deg_s2), and its
    stiffness and damping, whose servo torque k (u − ψ) − c ψ̇ `slew_stop_response` reports (no torque limit is
    modelled: the closed loop's peak torque is compared with the open loop's on the same slew)."""

    max_rate_rad_s: float
    max_acceleration_rad_s2: float
    stiffness_Nm_per_rad: float
    damping_Nms_per_rad: float

    @classmethod
    def of(cls, boom) -> "SlewLimits":
        slew = boom.spatial.slew if not boom.planar else None
        if slew is None:
            raise ValueError("SlewLimits: the boom has no slew drive (a spatial boom file's [slew])")
        return cls(slew.max_rate_rad_s, slew.max_acceleration_rad_s2,
                   slew.stiffness_Nm_per_rad, slew.damping_Nms_per_rad)


def lateral_rows(lin: Linearization) -> np.ndarray:
    """Indices of the lateral accelerometers among the model's outputs (ValueError if the model has none)."""
    rows = np.array([i for i, n in enumerate(lin.output_names) if n.endswith("_tip_acceleration_lateral_m_s2")])
    if rows.size == 0 or SLEW_INPUT not in lin.input_names:
        raise ValueError("lateral control: the linear model has no slew input or lateral accelerometers "
                         "(a spatial boom with a [slew] drive has them)")
    return rows


def out_of_plane_states(lin: Linearization) -> np.ndarray:
    """Indices of the states out of the boom plane: the lateral and torsion hinges, the slew and the base's roll, their
    angles and rates (the cylinders' valve states are in-plane). On a boom symmetric about its plane these are
    exactly decoupled from the in-plane states (A, and the slew input's B column, have no entries between them)."""
    names = lin.state_names[: lin.n_q]
    out = [i for i, n in enumerate(names) if n.endswith(("_lateral_rad", "_torsion_rad")) or n in OUT_OF_PLANE]
    return np.array(out + [lin.n_q + i for i in out])


OUT_OF_PLANE = ("slew_rad", "base_roll_rad")


def lateral_submodel(lin: Linearization) -> Linearization:
    """The model restricted to the out-of-plane states (`out_of_plane_states`), with the slew input alone and every
    output: what the lateral design estimates and regulates (exact where the plane is a plane of symmetry)."""
    s = out_of_plane_states(lin)
    j = lin.input_index(SLEW_INPUT)
    return replace(lin, A=lin.A[np.ix_(s, s)], B=lin.B[s][:, [j]], C=lin.C[:, s], D=lin.D[:, [j]],
                   state_names=tuple(lin.state_names[i] for i in s), input_names=(SLEW_INPUT,), x0=lin.x0[s],
                   u0=lin.u0[[j]], n_commands=1, n_q=len(s) // 2)


def slew_arm_m(lin: Linearization) -> float:
    """The slew's lever arm at the tip: the lateral tip-5 displacement per radian of slew command at low frequency
    (the tip's distance from the slew axis for a rigid boom), |C A⁻³ B| of the acceleration output (its s² term)."""
    row = lin.output_names.index(TIP_OUTPUT)
    j = lin.input_index(SLEW_INPUT)
    Ai = np.linalg.inv(lin.A)
    return float(abs(lin.C[row] @ Ai @ Ai @ Ai @ lin.B[:, j]))


def slew_plant(lin: Linearization, sample_time_s: float):
    """The boom sampled at the controller's rate (zero-order hold) with its slew input: (A, B_s, C, D_s) with B_s, D_s
    the slew command's columns."""
    sysd = control.sample_system(lin.statespace(), sample_time_s, "zoh")
    j = lin.input_index(SLEW_INPUT)
    return sysd.A, sysd.B[:, [j]], sysd.C, sysd.D[:, [j]]


def design_lateral_lqg(lin: Linearization, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, effort: float = 1.0,
                       n_modes: int = 4, noise: SensorNoise = SensorNoise(), slew_disturbance_std: float = 0.1,
                       rolloff_hz: float = 4.0, weight_power: float = 3.0,
                       name: str = "lqg-lateral") -> LinearController:
    """A lateral LQG through the slew drive on the full lateral model at ``lin``'s pose (one pose: see the module
    doc; `design_band_limited_lqg` is the one to schedule).

    Defaults from a grid over effort (0.1-1), weight power (1.5-3), slew disturbance (0.1-0.3 rad), roll-off (2-4 Hz)
    and 4 or 6 modes on boom40-spatial's three poses: the best worst-pose residual after a 30° slew stop (15.9 dB),
    with the correction's rate at most 1.8°/s and acceleration 1.0°/s² (docs/control.md)."""
    rows = lateral_rows(lin)
    sub = lateral_submodel(lin)
    A, Bs, C, Ds = slew_plant(sub, sample_time_s)
    nx, ny = A.shape[0], C.shape[0]
    a = np.exp(-2 * np.pi * rolloff_hz * sample_time_s) if rolloff_hz else 0.0
    Ar = np.block([[A, Bs], [np.zeros((1, nx)), a * np.eye(1)]])
    Br = np.vstack([np.zeros((nx, 1)), (1 - a) * np.eye(1)])
    Q = np.zeros((nx + 1,) * 2)
    Q[:nx, :nx] = regulator_weight(sub, n_modes, tip_output=TIP_OUTPUT, power=weight_power)
    arm = slew_arm_m(sub)
    w1 = 2 * np.pi * natural_frequencies_hz(sub.A, 1)[0]
    R = effort * (w1**2 * arm) ** 2 * np.eye(1)  # the correction by the tip acceleration it makes rigidly at ω_1
    X = dare(Ar, Br, Q, R)
    K = np.linalg.solve(R + Br.T @ X @ Br, Br.T @ X @ Ar)
    Kx, Kf = K[:, :nx], K[:, nx:]
    Cm, Dm = C[rows], Ds[rows]
    v_std = np.maximum(noise.std_for([lin.output_names[i] for i in rows], {}), 1e-12)
    RN = np.diag(v_std**2)
    P = dare(A.T, Cm.T, slew_disturbance_std**2 * Bs @ Bs.T, RN)
    Lm = A @ P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + RN)  # the predictor's gain, as control.dlqe's
    L = np.zeros((nx, ny))
    L[:, rows] = Lm
    Ca = np.zeros((ny, nx))
    Ca[rows] = Cm
    Ba = Bs - Lm @ Dm  # the predictor's input matrix, the slew servo's feedthrough taken out of the innovation
    Ac, By, Bc, Cc = lqg_matrices(A, Ba, Ca, L, Kx, Kf, a)
    return LinearController(
        name=name, sample_time_s=sample_time_s, A=Ac, B_y=By, B_u=Bc, C=Cc, D_y=np.zeros((1, ny)),
        y_ref=lin.y0.copy(), sensor_names=lin.output_names,
        description=f"lateral LQG through the slew drive (LQR on the lateral modes 1-{n_modes} by the lateral tip-5 "
                    f"acceleration, effort {effort:g}, roll-off {rolloff_hz:g} Hz; Kalman filter on the lateral "
                    f"accelerometers), {1 / sample_time_s:g} Hz",
        info={"effort": effort, "n_modes": n_modes, "commands": (SLEW_INPUT,),
              "regulator_poles": np.linalg.eigvals(Ar - Br @ K), "estimator_poles": np.linalg.eigvals(A - Lm @ Cm),
              "parts": {"Aa": A, "Ba": Ba, "Ca": Ca, "L": L, "Ka": Kx, "Kf": Kf, "rolloff_pole": a}},
    )


def modal_reduction(sub: Linearization, n_modes: int) -> Linearization:
    """``sub`` in real modal coordinates of its first ``n_modes`` oscillatory modes (lowest |λ| first; each mode's
    pair 2 Re q, −2 Im q of its complex coordinate q = w x, w the left eigenvector), the others residualised: D gets
    their static response C (A⁻¹ − T A_r⁻¹ T⁺) B, so the reduced model's steady-state gain is the full one's."""
    lam, V = np.linalg.eig(sub.A)
    keep = [i for i in np.argsort(np.abs(lam)) if lam[i].imag > 1e-9][:n_modes]
    Vi = np.linalg.inv(V)
    T = np.column_stack([c for i in keep for c in (V[:, i].real, V[:, i].imag)])
    Tl = np.vstack([r for i in keep for r in (2 * Vi[i].real, -2 * Vi[i].imag)])
    Ar = Tl @ sub.A @ T
    D = sub.D - sub.C @ (np.linalg.inv(sub.A) - T @ np.linalg.inv(Ar) @ Tl) @ sub.B
    return replace(sub, A=Ar, B=Tl @ sub.B, C=sub.C @ T, D=D, x0=np.zeros(2 * n_modes), n_q=n_modes,
                   state_names=tuple(f"lateral_mode{k // 2 + 1}_{'re' if k % 2 == 0 else 'im'}"
                                     for k in range(2 * n_modes)))


def design_band_limited_lqg(lin: Linearization, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, effort: float = 1.0,
                            n_modes: int = 4, model_modes: int = 5, noise: SensorNoise = SensorNoise(),
                            slew_disturbance_std: float = 0.3, rolloff_hz: float = 3.5, sensor_hz: float = 6.0,
                            weight_power: float = 4.0, sensor_order: int = 1, pipe_disturbance: float = 1.0,
                            pumping_mode_weight: float = 0.3, name: str = "lqg-lateral") -> LinearController:
    """The band-limited lateral LQG for the spatial boom at ``lin``'s pose, the one scheduled across poses (see the
    module doc).

    Defaults from grids over effort (0.5-2), weight power (2-5), slew disturbance (0.03-1 rad), roll-off (1.5-3.5 Hz),
    sensor low-pass (2-6 Hz, first and second order) and 3-10 model modes on boom40-spatial's three poses and, with
    `lateral_schedule`'s grid, the plants between them: the best worst-pose slew-stop residual among the designs
    whose schedule stays stable between the poses (docs/control.md). ``pipe_disturbance`` 1 and
    ``pumping_mode_weight`` 0.3 from a grid on boom40-crossover pumping (0.1-10, 0-10; the co-simulation, long-span,
    0.47 Hz): the smallest that keep the lateral response below the open loop's below 4 Hz with a margin
    (−0.68 dB; 0.1 gave −0.17 dB and a 12.3 dB slew-stop cut); they act only on a boom whose pipe pushes it
    sideways.
    ``sensor_order`` 2 did not help there (unlimited correction acceleration 11.3 against 13.1°/s²) and made
    boom40-spatial's high-reach design unstable (+0.14 1/s at 6 Hz, +0.71 at 3 Hz)."""
    rows = lateral_rows(lin)
    sub = lateral_submodel(lin)
    red = modal_reduction(sub, model_modes)
    A, B, C, D = slew_plant(red, sample_time_s)
    nx, m, ny = A.shape[0], len(rows), len(lin.output_names)
    Cm, Dm = C[rows], D[rows]
    F, G, H = sensor_filter(m, sensor_hz, sensor_order, sample_time_s)
    nf = F.shape[0]
    a = np.exp(-2 * np.pi * rolloff_hz * sample_time_s)  # the roll-off: u+ = a u + (1 - a) v
    # the design plant (modes, filtered sensors) and its measurement, the filters' last stages
    ns = nx + nf
    As = np.block([[A, np.zeros((nx, nf))], [G @ Cm, F]])
    Bs = np.vstack([B, G @ Dm])
    Cs = np.hstack([np.zeros((m, nx)), H])
    Ar = np.block([[As, Bs], [np.zeros((1, ns)), a * np.eye(1)]])
    Br = np.vstack([np.zeros((ns, 1)), (1 - a) * np.eye(1)])
    Q = np.zeros((ns + 1,) * 2)
    Q[:nx, :nx] = regulator_weight(red, n_modes, tip_output=TIP_OUTPUT, power=weight_power)
    Bp = _pipe_columns(lin, model_modes, sample_time_s, G, nx) if pipe_disturbance else None
    if Bp is not None and pumping_mode_weight:  # modes 2-3 by their tip velocity (module doc)
        Q[:nx, :nx] += pumping_mode_weight * (regulator_weight(red, 3, tip_output=TIP_OUTPUT, power=1.0)
                                             - regulator_weight(red, 1, tip_output=TIP_OUTPUT, power=1.0))
    w1 = 2 * np.pi * natural_frequencies_hz(sub.A, 1)[0]
    arm = slew_arm_m(sub)
    R = effort * (w1**2 * arm) ** 2 * np.eye(1)  # the correction by the tip acceleration it makes at ω_1
    X = dare(Ar, Br, Q, R)
    K = np.linalg.solve(R + Br.T @ X @ Br, Br.T @ X @ Ar)
    Ks, Kf = K[:, :ns], K[:, ns:]
    v_std = np.maximum(noise.std_for([lin.output_names[i] for i in rows], {}), 1e-12)
    QN = slew_disturbance_std**2 * Bs @ Bs.T + 1e-14 * np.eye(ns)  # (a floor: the filters' states are not driven)
    if Bp is not None:  # the pump's lateral forces, each as strong at the tip as the slew disturbance (module doc)
        Bp = Bp * slew_disturbance_std * np.sqrt(_tip_variance(A, B[:, 0], C[lin.output_names.index(TIP_OUTPUT)]))
        QN = QN + pipe_disturbance**2 * Bp @ Bp.T
    P = dare(As.T, Cs.T, QN, np.diag(v_std**2))
    Lm = As @ P @ Cs.T @ np.linalg.inv(Cs @ P @ Cs.T + np.diag(v_std**2))  # the predictor's gain, as control.dlqe's
    # the controller's state (z: the sensor filters, ŝ: the estimate, u: the roll-off), e = y − y_ref:
    # z+ = F z + G e_rows,  ŝ+ = (A_s − L C_s) ŝ + L H z + B_s u_applied,  u+ = (a − (1 − a) K_f) u − (1 − a) K_s ŝ
    n = nf + ns + 1
    Ac = np.zeros((n, n))
    Ac[:nf, :nf] = F
    Ac[nf:nf + ns, :nf] = Lm @ H
    Ac[nf:nf + ns, nf:nf + ns] = As - Lm @ Cs
    Ac[-1:, nf:nf + ns] = -(1 - a) * Ks
    Ac[-1, -1] = a - (1 - a) * Kf[0, 0]
    By = np.zeros((n, ny))
    By[:nf, rows] = G
    Bu = np.zeros((n, 1))
    Bu[nf:nf + ns] = Bs
    Cc = np.zeros((1, n))
    Cc[0, -1] = 1.0
    return LinearController(
        name=name, sample_time_s=sample_time_s, A=Ac, B_y=By, B_u=Bu, C=Cc, D_y=np.zeros((1, ny)),
        y_ref=lin.y0.copy(), sensor_names=lin.output_names,
        description=f"lateral LQG through the slew drive (LQR on the lateral modes 1-{n_modes} of a {model_modes}-mode "
                    f"model by the lateral tip-5 acceleration, effort {effort:g}; sensors low-passed at {sensor_hz:g} "
                    f"Hz, roll-off {rolloff_hz:g} Hz; Kalman filter on the lateral accelerometers), "
                    f"{1 / sample_time_s:g} Hz",
        info={"effort": effort, "n_modes": n_modes, "model_modes": model_modes, "commands": (SLEW_INPUT,),
              "slew_arm_m": arm, "regulator_poles": np.linalg.eigvals(Ar - Br @ K),
              "estimator_poles": np.linalg.eigvals(As - Lm @ Cs)},
    )


def _pipe_columns(lin: Linearization, model_modes: int, sample_time_s: float, G: np.ndarray, nx: int):
    """The pipe forces' inputs (``pipe_*``) of the band-limited design model (modes, then sensor filters), sampled
    (zero-order hold), each scaled to unit steady-state variance of the lateral tip-5 acceleration under unit white
    noise per sample; None if none of them moves the lateral model (a pipe on the links' axis: boom40-spatial)."""
    cols = [i for i, n in enumerate(lin.input_names) if n.startswith("pipe_")]
    so = out_of_plane_states(lin)
    if not cols or not np.abs(lin.B[so][:, cols]).any():
        return None
    sub = replace(lateral_submodel(lin), B=lin.B[so][:, cols], D=lin.D[:, cols], n_commands=len(cols),
                  input_names=tuple(lin.input_names[i] for i in cols), u0=np.zeros(len(cols)))
    sysd = control.sample_system(modal_reduction(sub, model_modes).statespace(), sample_time_s, "zoh")
    c_tip = sysd.C[lin.output_names.index(TIP_OUTPUT)]
    Bp = np.vstack([sysd.B, G @ sysd.D[lateral_rows(lin)]])
    return np.column_stack([b / np.sqrt(v) for b in Bp.T if (v := _tip_variance(sysd.A, b[:nx], c_tip)) > 0])


def _tip_variance(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """c P cᵀ with P = A P Aᵀ + b bᵀ: the steady-state variance of c x under unit white noise through b (per
    sample)."""
    import scipy.linalg

    return float(c @ scipy.linalg.solve_discrete_lyapunov(A, np.outer(b, b)) @ c)


def sensor_filter(m: int, corner_hz: float, order: int, sample_time_s: float):
    """The accelerometers' low-pass, sampled: ``order`` equal first-order stages z_k+ = s z_k + (1 − s) z_(k−1)
    (z_0 the sensor, s = exp(−2π f_c T)) per sensor, the last one measured: (F, G, H) with z+ = F z + G y, y_f = H z.
    Order 2 is the critically damped second-order low-pass (−40 dB/decade above f_c, −6 dB at f_c)."""
    if order < 1:
        raise ValueError("sensor_filter: order >= 1")
    s = np.exp(-2 * np.pi * corner_hz * sample_time_s)
    n = m * order
    F = s * np.eye(n)
    G = np.zeros((n, m))
    G[:m] = (1 - s) * np.eye(m)
    for k in range(1, order):
        F[k * m:(k + 1) * m, (k - 1) * m:k * m] = (1 - s) * np.eye(m)
    H = np.zeros((m, n))
    H[:, (order - 1) * m:] = np.eye(m)
    return F, G, H


def dare(A, B, Q, R, tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
    """The stabilising solution X of X = AᵀXA − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q by the structure-preserving doubling
    algorithm (Chu et al. 2004). scipy's QZ-based solver (behind control.dlqr/dlqe) fails on this model: the stiff
    torsion chain's sampled poles sit at |z| ~ 1e-12 and its ordering of the pencil is too ill-conditioned."""
    n = A.shape[0]
    Ak, Gk, Hk = A.copy(), B @ np.linalg.solve(R, B.T), 0.5 * (Q + Q.T)
    eye = np.eye(n)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        WA, WG = np.linalg.solve(W, Ak), np.linalg.solve(W, Gk)
        H_new = Hk + Ak.T @ Hk @ WA
        Gk, Ak = Gk + Ak @ WG @ Ak.T, Ak @ WA
        Gk = 0.5 * (Gk + Gk.T)
        H_new = 0.5 * (H_new + H_new.T)
        done = np.abs(H_new - Hk).max() <= tol * max(np.abs(H_new).max(), 1e-300)
        Hk = H_new
        if done:
            return Hk
    raise RuntimeError("dare: the doubling iteration did not converge")


def closed_loop(lin: Linearization, controller: LinearController, plant=None):
    """The sampled boom with the slew controller as one discrete system: (A_cl, B_cl, C_cl) with state (plant,
    controller), input the slew command added to the correction (the operator's), outputs the model's sensors. The
    plant's slew feedthrough D is kept (y = C x + D u); the controller must have none (D_y = 0)."""
    A, Bs, C, Ds = plant if plant is not None else slew_plant(lin, controller.sample_time_s)
    if np.abs(controller.D_y).max() > 0:
        raise ValueError("closed_loop: a controller with a direct feedthrough")
    Ac, By, Bc, Cc = controller.A, controller.B_y, controller.B_u, controller.C
    top = np.hstack([A, Bs @ Cc])
    bottom = np.hstack([By @ C, Ac + (By @ Ds + Bc) @ Cc])
    A_cl = np.vstack([top, bottom])
    B_cl = np.vstack([Bs, By @ Ds])
    C_cl = np.hstack([C, Ds @ Cc])
    return A_cl, B_cl, C_cl


def closed_loop_poles(lin: Linearization, controller: LinearController, plant=None) -> np.ndarray:
    """Continuous-equivalent poles s = ln(z)/T of the sampled boom with the slew controller (`closed_loop`)."""
    z = np.linalg.eigvals(closed_loop(lin, controller, plant)[0])
    return np.log(z.astype(complex)) / controller.sample_time_s


def lateral_modes(lin: Linearization, count: int = 8):
    """The model's first ``count`` oscillatory poles (lowest |λ| first) and whether each is lateral (its lateral
    tip-5 acceleration larger than its in-plane one): (poles, is_lateral)."""
    lam, V = np.linalg.eig(lin.A)
    keep = np.argsort(np.abs(lam))
    keep = [i for i in keep if lam[i].imag > 1e-9][:count]
    lat = lin.C[lin.output_names.index(TIP_OUTPUT)]
    vert = lin.C[[lin.output_names.index(f"link5_tip_acceleration_{c}_m_s2") for c in "xz"]]
    is_lat = np.array([abs(lat @ V[:, i]) > np.linalg.norm(vert @ V[:, i]) for i in keep])
    return lam[keep], is_lat


def minimum_jerk(angle_rad: float, duration_s: float, t: np.ndarray) -> np.ndarray:
    """A minimum-jerk slew of ``angle_rad`` over ``duration_s`` (peak rate 1.875 θ/T, acceleration 5.77 θ/T²)."""
    s = np.clip(t / duration_s, 0.0, 1.0)
    return angle_rad * (10 * s**3 - 15 * s**4 + 6 * s**5)


def slew_stop_response(lin: Linearization, controller: LinearController | None, limits: SlewLimits,
                       angle_deg: float = 30.0, after_s: float = 10.0, plant=None) -> dict:
    """The linear model's response to a minimum-jerk slew of ``angle_deg`` at the drive's rate limit, stopping, with
    the controller (or open loop: None). Returns the lateral tip-5 acceleration's RMS over ``after_s`` after the
    stop (m/s²) and its record, the correction's peak angle (rad), rate (rad/s) and acceleration (rad/s²), and the
    drive's peak servo torque k (u − ψ) − c ψ̇ over the run (N m; u the operator's command plus the correction)."""
    T = controller.sample_time_s if controller is not None else 0.01
    A, Bs, C, Ds = plant if plant is not None else slew_plant(lin, T)
    duration = 1.875 * np.radians(angle_deg) / limits.max_rate_rad_s
    n = int(round((duration + after_s) / T)) + 1
    t = np.arange(n) * T
    u_op = minimum_jerk(np.radians(angle_deg), duration, t)
    row = lin.output_names.index(TIP_OUTPUT)
    if controller is None:
        A_cl, B_cl, C_cl = A, Bs, C
        n_c = 0
    else:
        A_cl, B_cl, C_cl = closed_loop(lin, controller, (A, Bs, C, Ds))
        n_c = controller.A.shape[0]
    x = np.zeros(A_cl.shape[0])
    y = np.empty(n)
    corr = np.zeros(n)
    torque = np.empty(n)
    i_psi, i_rate = lin.state_names.index("slew_rad"), lin.state_names.index("slew_rate_rad_s")
    for k in range(n):
        if n_c:
            corr[k] = (controller.C @ x[-n_c:])[0]
        y[k] = C_cl[row] @ x + Ds[row, 0] * u_op[k]
        torque[k] = (limits.stiffness_Nm_per_rad * (u_op[k] + corr[k] - x[i_psi])
                     - limits.damping_Nms_per_rad * x[i_rate])
        x = A_cl @ x + B_cl[:, 0] * u_op[k]
    after = t >= duration
    rate = np.diff(corr) / T
    return {"rms_after_m_s2": float(np.sqrt(np.mean(y[after] ** 2))), "t_s": t, "tip_lateral_m_s2": y,
            "correction_rad": corr, "stop_s": duration, "peak_correction_rad": float(np.abs(corr).max()),
            "peak_rate_rad_s": float(np.abs(rate).max(initial=0.0)),
            "peak_acceleration_rad_s2": float(np.abs(np.diff(rate) / T).max(initial=0.0)),
            "operator_peak_rate_rad_s": float(np.abs(np.diff(u_op) / T).max()),
            "peak_torque_nm": float(np.abs(torque).max())}
