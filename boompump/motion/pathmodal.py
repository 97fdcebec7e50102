"""The boom's modes along a solved tip path, and the move's modal residual on that time-varying model.

A move drives the boom through its quasi-static rests q_s(σ) (the static equilibrium of every degree of freedom,
elastic hinges included, at the path's pose σ: `BoomPhysics.set_configuration`, the linearisation the scheduled
linear models use). With x = q − q_s(σ(t)) the deviation from that moving rest, the linearised equations about
the pose at σ are

    M x'' + R x' + K x = −M q_s'' − R q_s',   q_s' = q_s,σ σ',   q_s'' = q_s,σ σ'' + q_s,σσ σ'²

(M mass, R damping, K tangent stiffness with the stroke set-points held; `boompump.boom.modal.linearize`). On the
pose's mass-normalised modes φ_k (K φ = ω² M φ), x ≈ Σ φ_k η_k and

    η_k'' + 2 ζ_k ω_k η_k' + ω_k² η_k = g1_k(σ) σ'' + g2_k(σ) σ'² + g0_k(σ) σ'                     (1)

with g1 = −φᵀ M q_s,σ (the path's slope: the only term a model frozen at one pose with a straight path keeps),
g2 = −φᵀ M q_s,σσ (the path's curvature in joint space: the tip line is straight, its joints are not),
g0 = −φᵀ R q_s,σ, and ω_k(σ), ζ_k(σ) (ζ = φᵀ R φ / 2ω) the pose's own: they change as the boom moves. The modes are
tracked along the path by their mass-weighted shapes (the largest |φ_iᵀ M φ_j| from point to point, signs kept
continuous), and every coefficient is a cubic spline in σ over the path's points. After the move (σ = 1 held) the
tip rings as Σ c_k η_k, c_k = J_tip φ_k (m per unit η) at the end pose, so the residual of a time law is the modal
state (η_k, η_k') at its end. `modal_end_state` integrates (1) for a sampled σ(t), each step exact for its
frozen coefficients (2 × 2 matrix exponentials), with every ω_k scaled by (1 + ε) for a sensitivity study.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg as sl
from scipy.interpolate import CubicSpline

from boompump.boom.modal import linearize


@dataclass(frozen=True)
class PathModes:
    """The coefficients of (1) (module doc) at the path's points ``sigma`` (n,): ``omega_rad_s``, ``zeta``,
    ``g1``, ``g2``, ``g0`` (n, m) (g in modal units per unit σ-derivative), and the end pose's tip participation
    ``tip_m`` (m, 2): the tip's (x, z) displacement in m per unit modal coordinate."""

    sigma: np.ndarray
    omega_rad_s: np.ndarray
    zeta: np.ndarray
    g1: np.ndarray
    g2: np.ndarray
    g0: np.ndarray
    tip_m: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.omega_rad_s.shape[1]

    @property
    def frequencies_hz(self) -> np.ndarray:
        """(n, m) natural frequencies along the path, Hz."""
        return self.omega_rad_s / (2.0 * math.pi)

    def along(self, sigma) -> tuple[np.ndarray, ...]:
        """(ω, ζ, g1, g2, g0), each (len(sigma), m), at path coordinates ``sigma`` (cubic splines over the points)."""
        s = np.clip(np.asarray(sigma, dtype=float), 0.0, 1.0)
        return tuple(CubicSpline(self.sigma, a, axis=0)(s) for a in
                     (self.omega_rad_s, self.zeta, self.g1, self.g2, self.g0))


def path_modes(kin, plan, n_modes: int = 2) -> PathModes:
    """The modal model (1) along ``plan`` (an `ik.PathPlan`), on ``kin``'s scratch physics (`ik.BoomKinematics`):
    at each path point the pose's static rest, its linearisation and its lowest ``n_modes`` modes (module doc)."""
    p = kin.physics
    m, d = p.model, p.data
    n = len(plan.sigma)
    qs, Ms, Rs, phis, omegas = [], [], [], [], []
    for q in plan.angles_rad:
        p.set_configuration(angles_rad=q)
        mujoco.mj_forward(m, d)
        qs.append(d.qpos.copy())
        lin = linearize(p)
        w2, vec = sl.eigh(lin.K, lin.M)
        keep = np.argsort(w2)[: n_modes + 2]  # a margin for mode tracking
        Ms.append(lin.M)
        Rs.append(lin.R)
        phis.append(vec[:, keep])
        omegas.append(np.sqrt(np.maximum(w2[keep], 0.0)))
    qs = np.array(qs)
    spline = CubicSpline(plan.sigma, qs, axis=0)
    dq, ddq = spline(plan.sigma, 1), spline(plan.sigma, 2)
    # track the modes: the first point's lowest n_modes, then at each point the best-matching shape
    order = [np.arange(n_modes)]
    for i in range(1, n):
        prev = phis[i - 1][:, order[-1]]
        mac = np.abs(prev.T @ Ms[i] @ phis[i])
        order.append(np.argmax(mac, axis=1))
    omega, zeta, g1, g2, g0 = (np.zeros((n, n_modes)) for _ in range(5))
    sign_prev = None
    for i in range(n):
        phi = phis[i][:, order[i]]
        if sign_prev is not None:
            phi = phi * np.sign(np.sum(sign_prev * (Ms[i] @ phi), axis=0))
        sign_prev = phi
        omega[i] = omegas[i][order[i]]
        zeta[i] = np.einsum("ik,ij,jk->k", phi, Rs[i], phi) / (2.0 * omega[i])
        g1[i] = -phi.T @ Ms[i] @ dq[i]
        g2[i] = -phi.T @ Ms[i] @ ddq[i]
        g0[i] = -phi.T @ Rs[i] @ dq[i]
    jac = np.zeros((3, m.nv))
    p.set_configuration(angles_rad=plan.angles_rad[-1])
    mujoco.mj_forward(m, d)
    mujoco.mj_jacSite(m, d, jac, None, kin._tip)
    tip = (jac[[0, 2]] @ sign_prev).T
    return PathModes(np.asarray(plan.sigma, dtype=float), omega, zeta, g1, g2, g0, tip)


def step_maps(omega, zeta, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Each step's exact state map of η'' + 2ζω η' + ω² η = f with f constant over the step h (s): A (..., 2, 2) and
    the forcing's column B (..., 2), for arrays ``omega`` (rad/s) and ``zeta`` of one shape (underdamped)."""
    w, z = np.asarray(omega, dtype=float), np.asarray(zeta, dtype=float)
    wd = w * np.sqrt(1.0 - z * z)
    a = z * w
    e = np.exp(-a * h)
    c, s = np.cos(wd * h), np.sin(wd * h)
    A = np.empty(w.shape + (2, 2))
    A[..., 0, 0] = e * (c + a / wd * s)
    A[..., 0, 1] = e * s / wd
    A[..., 1, 0] = -e * (w * w) / wd * s
    A[..., 1, 1] = e * (c - a / wd * s)
    B = np.empty(w.shape + (2,))
    B[..., 0] = (1.0 - A[..., 0, 0]) / (w * w)
    B[..., 1] = A[..., 0, 1]
    return A, B


def forcing(pm: PathModes, sigma, dsigma, ddsigma) -> tuple[np.ndarray, ...]:
    """The right side of (1) (len, m) for samples of σ, σ', σ'' (and the frozen coefficients it used)."""
    omega, zeta, g1, g2, g0 = pm.along(sigma)
    f = g1 * ddsigma[:, None] + g2 * (dsigma**2)[:, None] + g0 * dsigma[:, None]
    return f, omega, zeta, g1, g2, g0


def derivatives(law) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """σ, σ', σ'' at the midpoints of a sampled `trajectory.TimeLaw`'s steps (central differences)."""
    s, h = np.asarray(law.sigma, dtype=float), law.dt_s
    pad = np.concatenate([[s[0]], s, [s[-1]]])
    v = np.diff(pad) / h  # velocity on the step midpoints, padded at rest on both sides
    acc = np.diff(v) / h  # acceleration at the samples
    mid = 0.5 * (s[1:] + s[:-1])
    return mid, v[1:-1], 0.5 * (acc[1:] + acc[:-1])


def modal_end_state(pm: PathModes, law, frequency_scale: float = 1.0) -> np.ndarray:
    """(m, 2) each mode's (η, η') at the end of the sampled time law ``law`` (from rest), on (1) with every ω
    scaled by ``frequency_scale``."""
    sig, v, acc = derivatives(law)
    f, omega, zeta, *_ = forcing(pm, sig, v, acc)
    A, B = step_maps(omega * frequency_scale, zeta, law.dt_s)
    x = np.zeros((pm.n_modes, 2))
    for i in range(len(f)):
        x = np.einsum("kij,kj->ki", A[i], x) + B[i] * f[i][:, None]
    return x


def residual_tip_m(pm: PathModes, x_end: np.ndarray) -> float:
    """The tip's residual amplitude (m) from the modal end state: Σ_k |c_k| √(η_k² + (η_k'/ω_k)²) at the end pose
    (an upper bound of the free vibration's first peak)."""
    w = pm.omega_rad_s[-1]
    amp = np.hypot(x_end[:, 0], x_end[:, 1] / w)
    return float(np.sum(np.linalg.norm(pm.tip_m, axis=1) * amp))


def _jerk_basis(duration_s: float, n: int, dt_s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """σ at the samples t = 0, dt, ... T (rows) per unit jerk on each of n equal intervals (columns), the interval
    midpoints and the interval h (s): σ(t) = Σ_j j_j ((t − t_j)₊³ − (t − t_j − h)₊³) / 6."""
    h = duration_s / n
    m = int(round(duration_s / dt_s))
    t = np.arange(m + 1)[:, None] * dt_s
    left = np.arange(n)[None, :] * h
    P = (np.maximum(t - left, 0.0) ** 3 - np.maximum(t - left - h, 0.0) ** 3) / 6.0
    return P, (np.arange(n) + 0.5) * h, h


class _Law:
    def __init__(self, dt_s, sigma):
        self.dt_s, self.sigma = dt_s, sigma


def _influence(pm: PathModes, omega, zeta, dt_s: float, scale: float) -> np.ndarray:
    """W (steps, m, 2): the modal end state per unit forcing over each step, for frozen coefficients along a law."""
    A, B = step_maps(omega * scale, zeta, dt_s)
    W = np.empty_like(B)
    phi = np.broadcast_to(np.eye(2), (pm.n_modes, 2, 2)).copy()  # transition from the step's end to T
    for i in range(len(B) - 1, -1, -1):
        W[i] = np.einsum("kij,kj->ki", phi, B[i])
        phi = np.einsum("kij,kjl->kil", phi, A[i])
    return W


MAX_INTERVALS = 300  # the jerk grid's intervals at most (a long move's grid is coarser than ``grid_s``)
MAX_DESIGN_STEPS = 3000  # the design's integration steps at most (a multiple of the law's; 6 s at 2 ms)


def zero_residual_law(pm: PathModes, duration_s: float, dt_s: float, robust: bool = True, grid_s: float = 0.02,
                      frequency_scale: float = 1.0, iterations: int = 30, tol: float = 1e-10) -> np.ndarray:
    """σ (samples every ``dt_s`` over ``duration_s``) of least ∫ jerk² dt that goes 0 → 1 at rest (σ' = σ'' = 0 at
    both ends), with piecewise-constant jerk on a ``grid_s`` grid, and leaves every mode of the path's modal model
    (1) at rest at its end: (η_k, η_k')(T) = 0; ``robust``: also ∂(η_k, η_k')(T)/∂ε = 0 for ω_k → (1 + ε) ω_k
    (zero sensitivity to a frequency error, as ZVD's derivative constraint is for a shaper). ``frequency_scale``:
    design on the path's frequencies times that (a deliberately mis-tuned model).

    (1) is quadratic in σ' and its coefficients depend on σ, so the constraints are nonlinear in the jerk: each
    pass freezes the coefficients along the previous pass's σ(t) and linearises σ'² about its σ', then solves the
    least-norm problem in closed form (j = Cᵀ (C Cᵀ)⁻¹ d), until the law changes by less than ``tol``."""
    n = min(max(8, int(round(duration_s / grid_s))), MAX_INTERVALS)
    final_dt = dt_s
    dt_s = dt_s * math.ceil(duration_s / dt_s / MAX_DESIGN_STEPS - 1e-9)  # a long move's design step is coarser
    P, tc, h = _jerk_basis(duration_s, n, dt_s)
    # σ', σ'' at the step midpoints, as `derivatives` takes them from the samples (linear in the jerk)
    pad = np.vstack([P[:1], P, P[-1:]])
    V = np.diff(pad, axis=0) / dt_s
    Acc = np.diff(V, axis=0) / dt_s
    S0 = 0.5 * (P[1:] + P[:-1])
    S1 = V[1:-1]
    S2 = 0.5 * (Acc[1:] + Acc[:-1])
    T = duration_s
    ends = np.array([np.full(n, h), h * (T - tc), 0.5 * h * (T - tc) ** 2 + h**3 / 24.0])  # σ''(T), σ'(T), σ(T)
    ends_rhs = np.array([0.0, 0.0, 1.0])
    sigma_bar = P @ (ends.T @ np.linalg.solve(ends @ ends.T, ends_rhs))  # the least-jerk 0 → 1 law to start from
    jerk = None
    for _ in range(iterations):
        s_mid = 0.5 * (sigma_bar[1:] + sigma_bar[:-1])
        v_bar = np.diff(np.concatenate([[sigma_bar[0]], sigma_bar, [sigma_bar[-1]]]))[1:-1] / dt_s
        omega, zeta, g1, g2, g0 = pm.along(s_mid)
        rows, rhs = [ends], [ends_rhs]
        scales = (frequency_scale,) if not robust else (frequency_scale, frequency_scale * 1.01,
                                                         frequency_scale * 0.99)
        Ws = [_influence(pm, omega, zeta, dt_s, s) for s in scales]
        if robust:
            Ws = [Ws[0], (Ws[1] - Ws[2]) / 0.02]
        for W in Ws:
            for k in range(pm.n_modes):
                for c in range(2):
                    w = W[:, k, c]
                    row = (w * g1[:, k]) @ S2 + (w * (2.0 * g2[:, k] * v_bar + g0[:, k])) @ S1
                    norm = np.abs(row).max()
                    rows.append(row[None, :] / norm)
                    rhs.append(np.array([np.sum(w * g2[:, k] * v_bar**2) / norm]))
        C, d = np.vstack(rows), np.concatenate(rhs)
        new = C.T @ np.linalg.solve(C @ C.T, d)
        if jerk is not None and np.max(np.abs(P @ new - sigma_bar)) < tol:
            jerk = new
            break
        jerk = new
        sigma_bar = P @ jerk
    sigma = _jerk_basis(duration_s, n, final_dt)[0] @ jerk
    sigma[-1] = 1.0 if abs(sigma[-1] - 1.0) < 1e-9 else sigma[-1]
    return sigma


ROBUST_TOLERANCE = 0.05  # the frequency error (share) the robust law is checked at
ROBUST_SHARE = 0.10  # the residual it may leave there, against the unshaped line's on the model (-20 dB)
CONVERGED_SHARE = 1e-6  # the design's own residual, against the unshaped line's, for its iteration to count as converged


def robust_path_law(pm: PathModes, nominal, feasible=None, frequency_scale: float = 1.0,
                    tolerance: float = ROBUST_TOLERANCE, share: float = ROBUST_SHARE, step_s: float = 0.1,
                    max_added_s: float = 10.0):
    """The model-based law ``path-optimal``: `zero_residual_law` (robust) of the shortest duration ≥ the unshaped
    law ``nominal``'s (a `trajectory.TimeLaw`; on a ``step_s`` grid, or 2 % of the move if coarser) that is monotone in 0..1, passes ``feasible``
    (a predicate on the law: the valves' flow), whose design converged (its own modal residual at most
    `CONVERGED_SHARE` of the unshaped law's: high-reach's does not below 4.5 s), and whose modal residual with every
    frequency off by
    ± ``tolerance`` is at most ``share`` of the unshaped law's at the true frequencies (on the path's model); if
    none within ``max_added_s`` meets that, the monotone feasible one that comes closest.
    Designed on the frequencies times ``frequency_scale`` (a mis-tuned design); checked on the model as designed."""
    from boompump.errors import InputError
    from boompump.motion.trajectory import TimeLaw

    floor = share * residual_tip_m(pm, modal_end_state(pm, nominal, frequency_scale))
    step_s = max(step_s, 0.02 * nominal.nominal_s)  # a long move searches in 2 % steps
    added, best = 0.0, None
    while added <= max_added_s + 1e-9:
        T = nominal.nominal_s + added
        law = TimeLaw(nominal.dt_s, zero_residual_law(pm, T, nominal.dt_s, True, frequency_scale=frequency_scale),
                      nominal.nominal_s, "path-optimal")
        s = law.sigma
        converged = residual_tip_m(pm, modal_end_state(pm, law, frequency_scale)) <= CONVERGED_SHARE * floor / share
        if (converged and np.all(np.diff(s) >= -1e-9) and s.min() >= -1e-6 and s.max() <= 1.0 + 1e-6
                and (feasible is None or feasible(law))):
            worst = max(residual_tip_m(pm, modal_end_state(pm, law, frequency_scale * (1.0 + e)))
                        for e in (-tolerance, tolerance))
            if worst <= floor:
                return law
            if best is None or worst < best[0]:
                best = (worst, law)
        added = round(added + step_s, 9)
    if best is not None:  # none met the criterion: the most robust of those tried
        return best[1]
    raise InputError(f"--shaper path-optimal: no monotone zero-residual law within {max_added_s:g} s more than the "
                     f"move")
