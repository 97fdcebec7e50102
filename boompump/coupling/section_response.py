"""The monitored sections' stresses as outputs of the linearised boom: the sweep's linear engine and the linear models.

About a pose's static equilibrium the fibre stresses of `boompump.boom.loads` (equilibrium of the outboard part)
are, to first order in the motion and the pump's forces,

    δσ = S_q δq + S_v δq̇ + S_a δq̈ + S_f u                                                     (Pa)

with u the amplitudes of the pump's three force patterns (`linear_response.force_patterns`: friction gradient,
dynamic inlet pressure, pressure gradient). S_q holds the elastic hinges' and cylinders' stiffness and the weights'
changing lever arms, S_v the β dampers and the Rayleigh α forces, S_a the outboard parts' inertia, S_f the pipe
forces' own moments about each section. With the boom's equations M δq̈ + R δq̇ + K δq = G u, δq̈ is eliminated:

    δσ = [S_q − S_a M⁻¹K, S_v − S_a M⁻¹R] x + (S_f + S_a M⁻¹G) u,        x = (δq, δq̇)

the state rows C_σ and the feedthrough D_σ of the stress outputs. Each column is a central difference (positions,
velocities) or an exact linear response (accelerations, forces: the recovery is linear in them) of the same
recovery the co-simulation records, so the two engines differ only by what linearisation leaves out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom.loads import SectionLoads
from boompump.coupling.linear_response import force_patterns, generalised_force_matrix


@dataclass(frozen=True)
class SectionOutputs:
    """Stress outputs of one pose: static stresses (2S,), state rows (2S, 2nv) on x = (δq, δq̇), feedthrough (2S, 3);
    rows are the top fibres of the S sections, then their bottom fibres, Pa."""

    names: tuple[str, ...]
    static_pa: np.ndarray
    state_rows: np.ndarray
    feedthrough: np.ndarray


def _stresses(loads: SectionLoads) -> np.ndarray:
    r = loads.now()
    return np.r_[r.stress_top_pa[0], r.stress_bottom_pa[0]]


def section_outputs(physics, coupling, lin, loads: SectionLoads | None = None, h: float = 1e-6) -> SectionOutputs:
    """The stress outputs of the physics's pose (at its equilibrium, MjData holding it) with the linearisation ``lin``
    (`boompump.boom.modal.linearize`: M, R, K) and the coupling's pipe path; see the module docstring."""
    m, d = physics.model, physics.data
    loads = SectionLoads(physics) if loads is None else loads
    nv = m.nv
    qpos0, qvel0 = d.qpos.copy(), d.qvel.copy()
    xfrc0 = d.xfrc_applied.copy()
    d.xfrc_applied[:] = 0.0

    def at(qpos=None, qvel=None, qacc=None):
        d.qpos[:] = qpos0 if qpos is None else qpos
        d.qvel[:] = qvel0 if qvel is None else qvel
        mujoco.mj_forward(m, d)
        if qacc is not None:
            d.qacc[:] = qacc
        return _stresses(loads)

    zero = np.zeros(nv)
    base = at(qacc=zero)
    Sq, Sv, Sa = (np.zeros((len(base), nv)) for _ in range(3))
    for i in range(nv):
        e = np.zeros(nv)
        e[i] = h
        Sq[:, i] = (at(qpos=qpos0 + e, qacc=zero) - at(qpos=qpos0 - e, qacc=zero)) / (2 * h)
        Sv[:, i] = (at(qvel=qvel0 + e, qacc=zero) - at(qvel=qvel0 - e, qacc=zero)) / (2 * h)
        e[i] = 1.0
        Sa[:, i] = at(qacc=e) - base
    # the force patterns as MuJoCo would apply them: force at each point, moved to its body's centre of mass
    at(qacc=zero)
    G = generalised_force_matrix(physics, coupling) @ force_patterns(coupling).reshape(3, -1).T
    pts = coupling.forces.points_m
    pattern = force_patterns(coupling)  # (3, k, 2)
    Sf = np.zeros((len(base), 3))
    for j in range(3):
        d.xfrc_applied[:] = 0.0
        for i, b in enumerate(coupling.force_body):
            if b not in coupling.piece_bodies:
                continue
            f = np.array([pattern[j, i, 0], 0.0, pattern[j, i, 1]])
            r = np.array([pts[i, 0], 0.0, pts[i, 1]]) - d.xipos[b]
            d.xfrc_applied[b, :3] += f
            d.xfrc_applied[b, 3:] += np.cross(r, f)
        mujoco.mj_forward(m, d)
        d.qacc[:] = 0.0
        Sf[:, j] = _stresses(loads) - base
    d.xfrc_applied[:] = xfrc0
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(m, d)
    Minv = np.linalg.inv(lin.M)
    rows = np.hstack([Sq - Sa @ Minv @ lin.K, Sv - Sa @ Minv @ lin.R])
    return SectionOutputs(loads.names, base, rows, Sf + Sa @ Minv @ G)
