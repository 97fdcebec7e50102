"""Vibration-aware time laws: input shapers on the pose's own modes, and a model-based (optimal-control) law.

Input shapers (Singer & Seering 1990; Singhose, Seering & Singer 1994) convolve the unshaped time law with a few
impulses placed so that each shaped mode's residual vibration cancels. For a mode of natural frequency f (Hz) and
damping ratio ζ, with damped period T_d = 1/(f √(1−ζ²)) and K = exp(−ζπ/√(1−ζ²)):

* ZV: amplitudes (1, K)/(1+K) at (0, T_d/2): zero residual at f, adds T_d/2;
* ZVD: (1, 2K, K²)/(1+K)² at (0, T_d/2, T_d): also zero slope of the residual in f (robust), adds T_d;
* EI (extra-insensitive, tolerance V = 5 %): ((1+V)/4, (1−V)/2 K, (1+V)/4 K²)/Σ at (0, T_d/2, T_d): the residual is
  V at f and zero at two frequencies either side, so it stays small over about ±20 % of f; adds T_d.

Several modes: the shapers of each are convolved (their added times add). The modes are those of the pose the move
ends in (`boompump.boom.modal.modes`, the same linearisation the scheduled linear models and controllers use): the
residual rings there. `residual_share(shaper, f, ζ)` gives a shaper's residual vibration (the share left of an
impulse's) at any frequency, the textbook V(ω).

Model-based (``optimal``): the minimum-jerk time law under the linear modal model's zero-residual constraints: σ has
piecewise-constant jerk on a 10 ms grid, starts and ends at rest (σ = 0 → 1, σ' = σ'' = 0 at both ends), and for
each shaped mode ∫₀ᵀ σ''(t) e^{(ζω + iω_d) t} dt = 0 (a base-excited mode x'' + 2ζω x' + ω² x ∝ σ'' is then at rest
at T). Minimising ∫ jerk² under these linear constraints is a least-norm problem solved in closed form. Its
duration is the shortest (on a 0.1 s grid, from the nominal one) whose σ stays monotone in 0..1. Measured, it does
not work on the boom (m-fold +5 m / 3 s: −0.2 dB against the joint-space move): the model it is designed on, one
mode frozen at the end pose driven by σ'' alone, is not the boom's. On the path's own modal model
(`boompump.motion.pathmodal`, eq. 1 there) the same law leaves 170 mm of tip amplitude where the unshaped line
leaves 234: the forcing's gain g1 doubles along that path (51 → 97 on the first mode), the joints' curvature
(σ'² g2) and the damping term (σ' g0) add forcing the frozen model has not, and f1 falls 0.574 → 0.531 Hz.

Model-based on the path (``path-optimal``, `pathmodal.robust_path_law`): minimum jerk with zero residual *and*
zero sensitivity to the frequencies (∂/∂ε of the end state for ω → (1+ε) ω, ZVD's robustness as a constraint) on
the path's time-varying modal model, the shortest duration whose residual at ±5 % frequency error stays within
-20 dB of the unshaped line's (on that model) and whose flows the valves pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from boompump.errors import InputError
from boompump.motion.trajectory import TimeLaw

SHAPERS = ("none", "zv", "zvd", "ei", "optimal", "path-optimal")
EI_TOLERANCE = 0.05


@dataclass(frozen=True)
class Shaper:
    """Impulses: times (s, first 0) and amplitudes (sum 1)."""

    times_s: np.ndarray
    amplitudes: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def convolve(self, other: "Shaper") -> "Shaper":
        t = (self.times_s[:, None] + other.times_s[None, :]).ravel()
        a = (self.amplitudes[:, None] * other.amplitudes[None, :]).ravel()
        order = np.argsort(t, kind="stable")
        return Shaper(t[order], a[order])


def shaper(kind: str, f_hz: float, zeta: float) -> Shaper:
    """One mode's shaper (module doc): ``kind`` zv, zvd or ei."""
    root = math.sqrt(1.0 - zeta * zeta)
    td = 1.0 / (f_hz * root)
    K = math.exp(-zeta * math.pi / root)
    if kind == "zv":
        a, t = np.array([1.0, K]), np.array([0.0, 0.5 * td])
    elif kind == "zvd":
        a, t = np.array([1.0, 2.0 * K, K * K]), np.array([0.0, 0.5 * td, td])
    elif kind == "ei":
        V = EI_TOLERANCE
        a, t = np.array([(1.0 + V) / 4.0, (1.0 - V) / 2.0 * K, (1.0 + V) / 4.0 * K * K]), np.array([0.0, 0.5 * td, td])
    else:
        raise InputError(f"--shaper: must be one of {', '.join(SHAPERS)}, got {kind!r}")
    return Shaper(t, a / a.sum())


def multi_mode_shaper(kind: str, frequencies_hz, damping_ratios) -> Shaper:
    out = Shaper(np.zeros(1), np.ones(1))
    for f, z in zip(frequencies_hz, damping_ratios):
        out = out.convolve(shaper(kind, float(f), float(z)))
    return out


def residual_share(s: Shaper, f_hz: float, zeta: float) -> float:
    """The shaper's residual vibration at a mode (f Hz, ζ) as a share of a unit impulse's (V(ω))."""
    w = 2.0 * math.pi * f_hz
    wd = w * math.sqrt(1.0 - zeta * zeta)
    e = s.amplitudes * np.exp(zeta * w * (s.times_s - s.times_s[-1]))
    return float(math.hypot(np.dot(e, np.cos(wd * s.times_s)), np.dot(e, np.sin(wd * s.times_s))))


def shape_law(law: TimeLaw, s: Shaper, name: str) -> TimeLaw:
    """The time law convolved with the shaper's impulses (on the law's own sample grid)."""
    dt = law.dt_s
    shifts = np.rint(s.times_s / dt).astype(int)
    n = len(law.sigma) + int(shifts[-1])
    out = np.zeros(n)
    for k, a in zip(shifts, s.amplitudes):
        seg = np.ones(n)
        seg[k:k + len(law.sigma)] = law.sigma
        seg[:k] = 0.0
        out += a * seg
    return TimeLaw(dt, out, law.nominal_s, name)


def optimal_law(duration_s: float, frequencies_hz, damping_ratios, dt_s: float, grid_s: float = 0.01,
                nominal_s: float | None = None) -> TimeLaw:
    """The minimum-jerk time law with zero residual on the given modes, over ``duration_s`` (module doc)."""
    n = int(round(duration_s / grid_s))
    h = duration_s / n
    tc = (np.arange(n) + 0.5) * h  # interval midpoints
    # σ'' at the end of interval k is h Σ_{i<=k} j_i; σ' and σ by exact integration of piecewise-constant jerk
    rows, rhs = [], []
    rows.append(np.full(n, h))  # σ''(T) = 0
    rhs.append(0.0)
    rows.append(h * (duration_s - tc))  # σ'(T) = Σ j_i h (T - t_i)
    rhs.append(0.0)
    rows.append(0.5 * h * (duration_s - tc) ** 2 + h**3 / 24.0)  # σ(T) = 1
    rhs.append(1.0)
    # ∫ σ''(t) g(t) dt with σ''(t) = Σ_i j_i h [t > t_i]: = Σ_i j_i h ∫_{t_i}^T g
    for f, z in zip(frequencies_hz, damping_ratios):
        w = 2.0 * math.pi * float(f)
        lam = complex(z * w, w * math.sqrt(1.0 - z * z))
        G = (np.exp(lam * duration_s) - np.exp(lam * tc)) / lam
        scale = abs(np.exp(lam * duration_s))
        rows.append(h * G.real / scale)
        rhs.append(0.0)
        rows.append(h * G.imag / scale)
        rhs.append(0.0)
    M, c = np.array(rows), np.array(rhs)
    jerk = M.T @ np.linalg.solve(M @ M.T, c)
    # sample σ on dt_s
    m = int(round(duration_s / dt_s))
    t = np.arange(m + 1) * dt_s
    k = np.minimum((t / h).astype(int), n - 1)
    acc_edges = np.concatenate([[0.0], np.cumsum(jerk) * h])
    vel_edges = np.concatenate([[0.0], np.cumsum(acc_edges[:-1] * h + 0.5 * jerk * h * h)])
    pos_edges = np.concatenate([[0.0], np.cumsum(vel_edges[:-1] * h + 0.5 * acc_edges[:-1] * h * h
                                                 + jerk * h**3 / 6.0)])
    tau = t - k * h
    sigma = pos_edges[k] + vel_edges[k] * tau + 0.5 * acc_edges[k] * tau**2 + jerk[k] * tau**3 / 6.0
    sigma[-1] = pos_edges[-1]
    return TimeLaw(dt_s, sigma, duration_s if nominal_s is None else nominal_s, "optimal")


def shortest_monotone_optimal(nominal_s: float, frequencies_hz, damping_ratios, dt_s: float,
                              step_s: float = 0.1, max_added_s: float = 10.0) -> TimeLaw:
    """`optimal_law` of the shortest duration ≥ ``nominal_s`` whose σ is monotone within 0..1 (module doc)."""
    added = 0.0
    while added <= max_added_s + 1e-9:
        law = optimal_law(nominal_s + added, frequencies_hz, damping_ratios, dt_s, nominal_s=nominal_s)
        if np.all(np.diff(law.sigma) >= -1e-9) and law.sigma.min() >= -1e-6 and law.sigma.max() <= 1.0 + 1e-6:
            return law
        added += step_s
    raise InputError(f"--shaper optimal: no monotone zero-residual law within {max_added_s:g} s more than the move")


def shaped_law(kind: str, law: TimeLaw, frequencies_hz, damping_ratios, path_modes=None, feasible=None,
               frequency_scale: float = 1.0) -> TimeLaw:
    """The unshaped law ``law`` with ``kind`` applied on the given modes (``none``: unchanged); ``path-optimal``
    on ``path_modes`` (`pathmodal.PathModes`, its frequencies times ``frequency_scale``; ``feasible``: a predicate
    on the law, the valves' flow; `pathmodal.robust_path_law`)."""
    if kind == "none":
        return law
    if kind == "path-optimal":
        from boompump.motion.pathmodal import robust_path_law

        if path_modes is None:
            raise InputError("--shaper path-optimal: needs the path's modal model (pathmodal.path_modes)")
        return robust_path_law(path_modes, law, feasible, frequency_scale)
    if kind == "optimal":
        return shortest_monotone_optimal(law.nominal_s, frequencies_hz, damping_ratios, law.dt_s)
    return shape_law(law, multi_mode_shaper(kind, frequencies_hz, damping_ratios), kind)
