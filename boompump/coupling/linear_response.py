"""Linear prediction of the boom's steady response to pumping: frequency response × pump force spectrum.

An independent path to the co-simulation's steady state (and the sweep's fast engine):

1. the pump alone runs against the pipe path of the boom at rest in its equilibrium (no boom motion fed
   back), and its pipeline forces are mapped to generalised forces with the point Jacobians at that
   equilibrium, Q(t) = Σ_p J_pᵀ F_p(t) (in the boom's plane: on a spatial boom whose pipe crosses over, the
   crossovers' elbow couples and lateral run forces are antisymmetric about the plane and leave this in-plane
   response unchanged to first order; the sweep's linear engine has them, `pattern_generalised_forces`);
2. over whole stroke periods of the steady state, Q(t) is resolved into harmonics Q_n at n·f_stroke;
3. each harmonic drives the linearised boom M δq̈ + R δq̇ + K δq = Q (`boompump.boom.modal.linearize`, the same
   M, R, K as the modal analysis): tip acceleration A_n = −ω_n² J_tip (K − ω_n² M + i ω_n R)⁻¹ Q_n;
4. the steady tip-acceleration RMS is √(Σ_n |A_n|²/2), and the per-harmonic amplitudes are returned.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.coupling.pipe_forces import PipeCoupling
from boompump.boom.modal import linearize
from boompump.boom.physics import BoomPhysics


@dataclass(frozen=True)
class HarmonicResponse:
    stroke_frequency_hz: float
    harmonics_hz: np.ndarray  # n f, n = 1..N
    tip_acceleration: np.ndarray  # (N, 2) complex amplitudes of the (x, z) tip-5 acceleration, m/s²
    rms_m_s2: float  # of the acceleration magnitude, all harmonics
    vertical_rms_m_s2: float


def generalised_force_matrix(physics: BoomPhysics, coupling: PipeCoupling) -> np.ndarray:
    """G (nv × 2k): generalised forces from the k pipe forces (Fx, Fz interleaved) at the current state."""
    m, d = physics.model, physics.data
    mujoco.mj_forward(m, d)
    # the forces' application points for this path (an update with any concrete state computes them)
    coupling.forces.update(coupling.update_path(), 0.0, 0.0, 0.0)
    pts = coupling.force_points_world()  # (x, 0, z) on a planar boom; 3-D, with the lateral offset, on a spatial one
    ex, ez = coupling.plane_axes()  # the pipe model's x and z in the world (a spatial boom's turn with the slew)
    k = len(coupling.force_body)
    G = np.zeros((m.nv, 2 * k))
    jacp = np.zeros((3, m.nv))
    for i, b in enumerate(coupling.force_body):
        if b not in coupling.piece_bodies:
            continue
        mujoco.mj_jac(m, d, jacp, None, pts[i], int(b))
        G[:, 2 * i] = ex @ jacp
        G[:, 2 * i + 1] = ez @ jacp
    return G


def pump_force_history(physics: BoomPhysics, coupling: PipeCoupling, pump, duration_s: float, step_s: float,
                       ramp_s: float = 5.0, oil_flow_m3_s: float | None = None):
    """Run the pump alone against the boom's equilibrium pipe path; returns times, (n, 2k) forces, stroke counts."""
    coupling.update_path()
    # the force points of this path
    pump.advance(step_s, coupling.head_m())
    coupling.forces.update(coupling._groups, pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                           pump.concrete_acceleration_m_s2())
    q = pump.oil_flow_m3_s if oil_flow_m3_s is None else oil_flow_m3_s
    n = int(round(duration_s / step_s))
    out = np.zeros((n, 2 * len(coupling.force_body)))
    strokes = np.zeros(n, dtype=int)
    head = coupling.head_m()
    for i in range(n):
        t = i * step_s
        ramp = 1.0 if t >= ramp_s else 0.5 - 0.5 * np.cos(np.pi * t / ramp_s)
        pump.set_oil_flow(q * ramp)
        pump.advance(step_s, head)
        f, _, _ = coupling.forces.update(coupling._groups, pump.inlet_pressure_pa(), pump.concrete_velocity_m_s(),
                                         pump.concrete_acceleration_m_s2())
        out[i] = f.reshape(-1)
        strokes[i] = pump.stroke_count()
    return (np.arange(n) + 1) * step_s, out, strokes


def harmonic_response(physics: BoomPhysics, coupling: PipeCoupling, pump, stroke_frequency_hz: float,
                      periods: int = 8, settle_s: float = 15.0, step_s: float = 0.01, n_harmonics: int = 30,
                      tip_link: int | None = None) -> HarmonicResponse:
    """Steady tip-5 acceleration under pumping predicted by the linearised boom (see module docstring)."""
    m, d = physics.model, physics.data
    boom = physics.boom
    tip_link = tip_link or boom.n_links
    lin = linearize(physics)
    G = generalised_force_matrix(physics, coupling)
    period = 1.0 / stroke_frequency_hz
    t, forces, strokes = pump_force_history(physics, coupling, pump, settle_s + (periods + 3) * period, step_s)
    Q = forces @ G.T  # (n, nv)
    # The pump's actual stroke period differs slightly from 1/f (braking, sensors): the window is the last
    # `periods` whole strokes, from one stroke-counter increment to another, and the harmonics are of that rhythm.
    ticks = np.nonzero(np.diff(strokes) > 0)[0] + 1
    i0, i1 = ticks[-1 - periods], ticks[-1]
    Qw = Q[i0:i1]
    tw = t[i0:i1]
    n_win = i1 - i0
    T = n_win * step_s
    stroke_frequency_hz = periods / T
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{boom.links[tip_link - 1].name}_tip")
    jacp = np.zeros((3, m.nv))
    mujoco.mj_forward(m, d)
    mujoco.mj_jacSite(m, d, jacp, None, site)
    J = jacp[[0, 2]]
    harmonics, amps = [], []
    for n in range(1, n_harmonics + 1):
        # Fourier coefficient at n / T_window * periods: the n-th harmonic of the stroke frequency
        w = 2 * np.pi * n * periods / T
        Qn = 2.0 / n_win * (Qw * np.exp(-1j * w * tw)[:, None]).sum(axis=0)
        X = np.linalg.solve(lin.K - w * w * lin.M + 1j * w * lin.R, Qn)
        amps.append(-w * w * (J @ X))
        harmonics.append(w / (2 * np.pi))
    amps = np.array(amps)
    rms = float(np.sqrt(0.5 * np.sum(np.abs(amps) ** 2)))
    vrms = float(np.sqrt(0.5 * np.sum(np.abs(amps[:, 1]) ** 2)))
    return HarmonicResponse(stroke_frequency_hz, np.array(harmonics), amps, rms, vrms)


def force_patterns(coupling) -> np.ndarray:
    """(3, k, 2) world pipe forces per unit friction gradient, dynamic inlet pressure and pressure gradient, on the
    coupling's current path (in the order and at the points of `PipelineForces.forces_n`)."""
    f = coupling.forces
    pts = np.vstack(coupling.update_path())
    area = f._area
    d = np.diff(pts, axis=0)  # segments
    length = np.hypot(d[:, 0], d[:, 1])
    tang = d / length[:, None]
    s = np.r_[0.0, np.cumsum(length)]
    bend = tang[:-1] - tang[1:]  # at interior points 1..n-2
    m = len(d)
    out = np.zeros((3, m + len(bend), 2))
    out[0, :m] = area * d
    out[1, m:] = area * bend
    out[2, m:] = -area * s[1:-1, None] * bend
    return out


def pattern_generalised_forces(physics, coupling) -> np.ndarray:
    """(nv, 3) generalised forces of the three force patterns (`force_patterns`) through the point Jacobians at the
    current state: the pump signals' input matrix of the linearised boom (in `boompump.coupling.linear_model` and the
    sweep's linear engine). On a boom whose pipe crosses over (`boompump.coupling.pipe_spatial`, "The crossover"):
    those of the co-simulation's own xfrc_applied for each pattern (`write_pattern_xfrc`), through MuJoCo's
    `mj_applyFT` at each body's centre of mass, as MuJoCo applies xfrc_applied."""
    if not coupling._n_cross:
        return generalised_force_matrix(physics, coupling) @ force_patterns(coupling).reshape(3, -1).T
    m, d = physics.model, physics.data
    mujoco.mj_forward(m, d)
    pattern = force_patterns(coupling)  # (its update_path: the path, and on a spatial boom its world points)
    out = np.zeros((3, m.nv))
    with pattern_xfrc(coupling) as write:
        for j in range(3):
            write(pattern, j)
            for b in np.nonzero(np.any(d.xfrc_applied != 0.0, axis=1))[0]:
                x = d.xfrc_applied[b]
                mujoco.mj_applyFT(m, d, x[:3].copy(), x[3:].copy(), d.xipos[b].copy(), int(b), out[j])
    return out.T


#: the three pump signals' weights in rho a, a the rigid column's acceleration (m/s2): the pressure gradient is the
#: friction gradient plus rho a (`boompump.studies.sweep.spectra`; eqs. 10-11), so rho a = u_2 - u_0
ACCELERATION_WEIGHTS = (-1.0, 0.0, 1.0)


@contextlib.contextmanager
def pattern_xfrc(coupling):
    """A writer ``write(pattern, j)`` of force pattern j's xfrc_applied (pattern: `force_patterns`) as the
    co-simulation writes its pipe forces, by the coupling's own `write_xfrc` (its kernels or numpy) on its last path:
    the planar forces at the pipe's 3-D points and, at every crossover, the up leg at the outboard offset, the pin
    bend's two elbows at their own sides and the run's lateral force -rho A dy a, whose acceleration per unit signal
    is rho a = `ACCELERATION_WEIGHTS` . u (the sweep's rigid column: F_y = -A dy (u_2 - u_0), harmonic by harmonic).
    The coupling's force buffers and MjData.xfrc_applied are restored on exit."""
    d = coupling.physics.data
    bufs = (coupling._f_out, coupling._cross_acc, coupling.applied_forces_n, coupling.applied_path_m,
            d.xfrc_applied)
    saved = [b.copy() for b in bufs]
    rho = coupling.pump_params.concrete_density_kg_m3

    def write(pattern: np.ndarray, j: int) -> None:
        coupling._f_out[:] = pattern[j]
        coupling._cross_acc.fill(ACCELERATION_WEIGHTS[j] / rho)
        coupling.write_xfrc()

    try:
        yield write
    finally:
        for b, s in zip(bufs, saved):
            b[:] = s
