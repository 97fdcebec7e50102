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

On a boom whose pipe crosses over (`boompump.coupling.pipe_spatial`, "The crossover") each pattern's xfrc_applied
is the co-simulation's own (`linear_response.pattern_xfrc`: the up legs at the outboard offset, the pin bends'
elbows at their own sides, the runs' lateral force -A dy (u_2 - u_0)), and G its generalised forces; the sections
see them as the co-simulation's recorder does, through the pieces' xfrc_applied (a spatial boom's pipe forces are
not split at the sections: `SectionLoads.attach_pipe` is planar only), so the crossovers' couples and lateral
force reach every section outboard of them. They are antisymmetric about the boom's plane and the fibre stresses
N/A ± M/W of the in-plane moment symmetric, so to first order they leave the stresses unchanged: boom40-crossover's
linear-engine stress ranges over three poses and 0.2-0.5 Hz moved by at most 7.6e-11 (relative) with them. Other
booms' outputs are computed as before, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom.loads import SectionLoads
from boompump.coupling.linear_response import force_patterns, pattern_generalised_forces, pattern_xfrc


@dataclass(frozen=True)
class SectionOutputs:
    """Stress outputs of one pose: static stresses (2S,), state rows (2S, 2nv) on x = (δq, δq̇), feedthrough (2S, 3);
    rows are the top fibres of the S sections, then their bottom fibres, Pa."""

    names: tuple[str, ...]
    static_pa: np.ndarray
    state_rows: np.ndarray
    feedthrough: np.ndarray


def section_outputs(physics, coupling, lin, loads: SectionLoads | None = None, h: float = 1e-6) -> SectionOutputs:
    """The stress outputs of the physics's pose (at its equilibrium, MjData holding it) with the linearisation ``lin``
    (`boompump.boom.modal.linearize`: M, R, K) and the coupling's pipe path; see the module docstring."""
    m, d = physics.model, physics.data
    loads = SectionLoads(physics) if loads is None else loads  # (its pipe source is set here)
    pattern_f = np.zeros((len(coupling.force_body), 2))  # the pipe forces each sample sees (the patterns' rows)
    if physics.boom.planar:  # as the co-simulation's recorder: the split of the forces at the sections is planar
        loads.attach_pipe(coupling.pipe_layout(), pattern_f, coupling.path_points_m)
    nv = m.nv
    qpos0, qvel0 = d.qpos.copy(), d.qvel.copy()
    xfrc0 = d.xfrc_applied.copy()
    d.xfrc_applied[:] = 0.0

    # every perturbed state is one sample of a raw record; the section forces of all come from one vectorised pass
    n_rows = 1 + 5 * nv + 1 + 3  # the equilibrium, 5 per dof, the path refresh, the 3 patterns
    raw = loads._allocate(n_rows)
    row = iter(range(n_rows))

    def at(qpos=None, qvel=None, qacc=None) -> int:
        d.qpos[:] = qpos0 if qpos is None else qpos
        d.qvel[:] = qvel0 if qvel is None else qvel
        mujoco.mj_forward(m, d)
        if qacc is not None:
            d.qacc[:] = qacc
        r = next(row)
        loads.sample(r, raw)
        return r

    zero = np.zeros(nv)
    base = at(qacc=zero)
    cols = []  # (row +, row −, step) per column of S_q, S_v; (row, −, 1) per column of S_a
    for i in range(nv):
        e = np.zeros(nv)
        e[i] = h
        cols.append((at(qpos=qpos0 + e, qacc=zero), at(qpos=qpos0 - e, qacc=zero)))
        cols.append((at(qvel=qvel0 + e, qacc=zero), at(qvel=qvel0 - e, qacc=zero)))
        e[i] = 1.0
        cols.append((at(qacc=e), base))
    # the force patterns as MuJoCo would apply them: force at each point, moved to its body's centre of mass
    at(qacc=zero)  # (refreshes the path's state; this row is not used)
    G = pattern_generalised_forces(physics, coupling)
    pattern = force_patterns(coupling)  # (3, k, 2): in the pipe model's plane
    ex, ez = coupling.plane_axes()  # that plane's x and z in the world (a spatial boom's turn with the slew)
    f_rows = []
    on_piece = [i for i, b in enumerate(coupling.force_body) if b in coupling.piece_bodies]
    bodies = np.asarray(coupling.force_body)[on_piece]
    pts = coupling.force_points_world()[on_piece]  # (x, 0, z) on a planar boom; 3-D, with the pipe's offset
    with pattern_xfrc(coupling) as write:
        for j in range(3):
            d.xfrc_applied[:] = 0.0
            pattern_f[:] = pattern[j]
            if coupling._n_cross:  # the pipe crosses over: the co-simulation's own xfrc_applied (module docstring)
                write(pattern, j)
            else:
                f = pattern[j, on_piece, 0, None] * ex + pattern[j, on_piece, 1, None] * ez  # world forces, N
                r = pts - d.xipos[bodies]
                np.add.at(d.xfrc_applied[:, 0], bodies, f[:, 0])
                np.add.at(d.xfrc_applied[:, 1], bodies, f[:, 1])
                np.add.at(d.xfrc_applied[:, 2], bodies, f[:, 2])
                np.add.at(d.xfrc_applied[:, 3], bodies, r[:, 1] * f[:, 2] - r[:, 2] * f[:, 1])  # r × f about the CoM
                np.add.at(d.xfrc_applied[:, 4], bodies, r[:, 2] * f[:, 0] - r[:, 0] * f[:, 2])
                np.add.at(d.xfrc_applied[:, 5], bodies, r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0])
            mujoco.mj_forward(m, d)
            d.qacc[:] = 0.0
            f_rows.append(next(row))
            loads.sample(f_rows[-1], raw)
    sf = loads.resultants(raw)
    y = np.hstack([sf.stress_top_pa, sf.stress_bottom_pa])  # (rows, 2S)
    Sq = np.stack([(y[p] - y[q]) / (2 * h) for p, q in cols[0::3]], axis=1)
    Sv = np.stack([(y[p] - y[q]) / (2 * h) for p, q in cols[1::3]], axis=1)
    Sa = np.stack([y[p] - y[q] for p, q in cols[2::3]], axis=1)
    Sf = np.stack([y[r] - y[base] for r in f_rows], axis=1)
    static = y[base]
    d.xfrc_applied[:] = xfrc0
    d.qpos[:], d.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(m, d)
    Minv = np.linalg.inv(lin.M)
    rows = np.hstack([Sq - Sa @ Minv @ lin.K, Sv - Sa @ Minv @ lin.R])
    return SectionOutputs(loads.names, static, rows, Sf + Sa @ Minv @ G)
