"""Modal analysis of the boom from the MuJoCo model itself (the paper's linearised eq. 4).

About a static equilibrium (`BoomPhysics.set_configuration`) with the cylinders locked (valve
states held), the generalised force of the MuJoCo model f(q, q̇) is differentiated by central
finite differences:

    M δq̈ + R δq̇ + K δq = 0,   K = −∂f/∂q,  R = −∂f/∂q̇ + α M

M is MuJoCo's joint-space inertia (``mj_fullM``); K holds the hinge springs EI/h, the locked oil
columns and gravity's geometric stiffness; R holds the β K terms, the joint dampers and the
explicit α M term of eq. (5) that MuJoCo does not see. Modes are the eigenvalues λ of the
first-order form: natural frequency |λ|/2π (Hz), damping ratio −Re λ/|λ|.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np
import scipy.linalg as sl

from boompump.boom.physics import BoomPhysics


@dataclass(frozen=True)
class LinearBoom:
    """Second-order linear model about an equilibrium: matrices in joint coordinates (rad, N m)."""

    M: np.ndarray
    R: np.ndarray
    K: np.ndarray
    R_beta: np.ndarray  # the part of R proportional to beta (beta K_struct), per unit beta
    R_joint: np.ndarray  # per main joint: the damper pattern per unit N m s/rad, shape (n_joints, nv, nv)


@dataclass(frozen=True)
class Modes:
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    shapes: np.ndarray  # (nv, n) real mode shapes in joint coordinates, normalised to max |component| = 1
    kinds: tuple[str, ...] = ()  # per mode: vertical, lateral, torsional or mixed (`mode_kinds`); () if not computed


#: A mode is of one kind when that kind holds more than this share of its kinetic energy (`energy_shares`).
KIND_SHARE = 0.8
KINDS = ("vertical", "lateral", "torsional")


def _force(physics: BoomPhysics) -> np.ndarray:
    d = physics.data
    mujoco.mj_forward(physics.model, d)
    return d.qfrc_passive + d.qfrc_actuator - d.qfrc_bias


def _central_difference(physics: BoomPhysics, state: np.ndarray, i: int, eps: float) -> np.ndarray:
    """d(generalised force)/d(state[i]) by a central difference; state[i] is restored."""
    x0 = state[i]
    state[i] = x0 + eps
    fp = _force(physics)
    state[i] = x0 - eps
    fm = _force(physics)
    state[i] = x0
    return (fp - fm) / (2 * eps)


def linearize(physics: BoomPhysics, eps: float = 1e-6) -> LinearBoom:
    """M, R, K of the boom about its current (equilibrium) state; the state is restored afterwards."""
    m, d = physics.model, physics.data
    nv = m.nv
    qpos0, qvel0 = d.qpos.copy(), d.qvel.copy()
    M = np.zeros((nv, nv))
    mujoco.mj_forward(m, d)
    mujoco.mj_fullM(m, d, M)
    K = np.empty((nv, nv))
    Rm = np.empty((nv, nv))
    for i in range(nv):
        K[:, i] = -_central_difference(physics, d.qpos, i, eps)
        Rm[:, i] = -_central_difference(physics, d.qvel, i, eps)
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(m, d)
    K = 0.5 * (K + K.T)  # conservative forces: symmetric up to finite-difference noise
    Rm = 0.5 * (Rm + Rm.T)

    # Damping patterns for identification: beta * K_struct (hinge springs + oil columns) and unit joint dampers.
    r_beta = np.zeros((nv, nv))
    flex = physics.flex_dofs
    r_beta[flex, flex] = m.jnt_stiffness[m.dof_jntid[flex]]
    ten_J = tendon_jacobian(physics)
    for a, t in zip(physics.actuators, physics.tendons):
        r_beta += m.actuator_gainprm[a, 0] * np.outer(ten_J[t], ten_J[t])
    r_joint = np.zeros((len(physics.main_dofs), nv, nv))
    for n, dof in enumerate(physics.main_dofs):
        r_joint[n, dof, dof] = 1.0
    R = Rm + physics.alpha_per_s * M
    return LinearBoom(M=M, R=R, K=K, R_beta=r_beta, R_joint=r_joint)


def tendon_jacobian(physics: BoomPhysics) -> np.ndarray:
    """Dense tendon Jacobian dL/dq (ntendon x nv) from the sparse ``ten_J`` (MuJoCo 4 stores it compressed, pattern in MjModel)."""
    m, d = physics.model, physics.data
    J = np.zeros((m.ntendon, m.nv))
    for t in range(m.ntendon):
        adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
        J[t, m.ten_J_colind[adr : adr + nnz]] = d.ten_J[adr : adr + nnz]
    return J


def modes_of(M: np.ndarray, R: np.ndarray, K: np.ndarray, count: int | None = None) -> Modes:
    """Damped modes of M q̈ + R q̇ + K q = 0, lowest natural frequency first (overdamped roots are skipped)."""
    nv = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [-Minv @ K, -Minv @ R]])
    lam, vec = sl.eig(A)
    keep = lam.imag > 1e-9
    lam, vec = lam[keep], vec[:nv, keep]
    order = np.argsort(np.abs(lam))
    lam, vec = lam[order], vec[:, order]
    if count is not None:
        lam, vec = lam[:count], vec[:, :count]
    wn = np.abs(lam)
    zeta = -lam.real / wn
    shapes = np.empty(vec.shape)
    for k in range(vec.shape[1]):
        v = vec[:, k]
        v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))
        shapes[:, k] = v.real / np.max(np.abs(v.real))
    return Modes(frequencies_hz=wn / (2 * np.pi), damping_ratios=zeta, shapes=shapes)


def modes(physics: BoomPhysics, count: int | None = 5) -> Modes:
    """Natural frequencies (Hz), damping ratios, shapes and kinds of the boom at its current equilibrium."""
    lin = linearize(physics)
    md = modes_of(lin.M, lin.R, lin.K, count)
    return replace(md, kinds=mode_kinds(physics, md.shapes))


def energy_shares(physics: BoomPhysics, shapes: np.ndarray) -> np.ndarray:
    """Kinetic-energy shares (n, 3) of mode shapes (nv, n) in in-plane ("vertical"), lateral and torsional velocity.

    With the joint velocities proportional to a shape, every body's kinetic energy is split by direction: its
    centre-of-mass velocity along the boom plane's normal (the turret's y axis: the plane turns with the slew) is
    lateral, the rest in-plane; its angular velocity in its principal frame (a piece's x along the link, y along the
    main joints' axis, z its vertical) about x is torsional, about y in-plane, about z lateral. Rows sum to 1. A
    planar boom has every share in-plane: (1, 0, 0).
    """
    m, d = physics.model, physics.data
    n = shapes.shape[1]
    shares = np.zeros((n, 3))
    if physics.boom.planar:
        shares[:, 0] = 1.0
        return shares
    mujoco.mj_forward(m, d)
    normal = d.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")].reshape(3, 3)[:, 1]
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for b in range(1, m.nbody):
        if m.body_mass[b] <= 0.0:
            continue
        mujoco.mj_jacBodyCom(m, d, jacp, jacr, b)
        v = jacp @ shapes  # (3, n) world velocities of the centre of mass
        w = d.ximat[b].reshape(3, 3).T @ (jacr @ shapes)  # (3, n) angular velocities, principal frame
        v_lat = normal @ v
        e_lat = m.body_mass[b] * v_lat**2 + m.body_inertia[b, 2] * w[2] ** 2
        e_in = m.body_mass[b] * (np.sum(v * v, axis=0) - v_lat**2) + m.body_inertia[b, 1] * w[1] ** 2
        shares += np.stack([e_in, e_lat, m.body_inertia[b, 0] * w[0] ** 2], axis=1)
    return shares / np.maximum(shares.sum(axis=1, keepdims=True), 1e-300)


def mode_kinds(physics: BoomPhysics, shapes: np.ndarray) -> tuple[str, ...]:
    """Each mode's kind: ``vertical``, ``lateral`` or ``torsional`` where that kind's kinetic-energy share
    (`energy_shares`) exceeds `KIND_SHARE` (80 %), else ``mixed``. Every mode of a planar boom is vertical."""
    shares = energy_shares(physics, shapes)
    return tuple(KINDS[int(np.argmax(s))] if s.max() > KIND_SHARE else "mixed" for s in shares)


def undamped_frequencies_hz(physics: BoomPhysics, count: int | None = None) -> np.ndarray:
    """Undamped natural frequencies from the symmetric eigenproblem K φ = ω² M φ, Hz."""
    lin = linearize(physics)
    w2 = sl.eigh(lin.K, lin.M, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    return f if count is None else f[:count]


def step_map(physics: BoomPhysics, eps: float = 1e-6) -> np.ndarray:
    """Jacobian of one full `BoomPhysics.step` (α M term included) w.r.t. the state (qpos, qvel, act)."""
    m, d = physics.model, physics.data
    nq, nv, na = m.nq, m.nv, m.na
    n = nq + nv + na
    x0 = np.concatenate([d.qpos, d.qvel, d.act])
    t0 = d.time
    saved_count = physics._step_count

    def run(x):
        d.qpos[:], d.qvel[:], d.act[:] = x[:nq], x[nq : nq + nv], x[nq + nv :]
        d.time = t0
        physics._step_count = 1  # do not refresh the stiffness inside the map
        mujoco.mj_forward(m, d)
        physics.step()
        return np.concatenate([d.qpos, d.qvel, d.act])

    A = np.empty((n, n))
    for i in range(n):
        h = eps * max(1.0, abs(x0[i]))
        xp = x0.copy()
        xp[i] += h
        xm = x0.copy()
        xm[i] -= h
        A[:, i] = (run(xp) - run(xm)) / (2 * h)
    d.qpos[:], d.qvel[:], d.act[:] = x0[:nq], x0[nq : nq + nv], x0[nq + nv :]
    d.time = t0
    physics._step_count = saved_count
    mujoco.mj_forward(m, d)
    return A


def spectral_radius(physics: BoomPhysics) -> float:
    """Largest |eigenvalue| of the linearised step map: below 1 means the time step is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(step_map(physics)))))
