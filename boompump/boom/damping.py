"""Identification of the boom's damping parameters (paper section III-A, eq. 5 and the joint dampers).

The damping matrix of the linearised boom at configuration j is

    R_j(x) = α M_j + β K_struct,j + Σ_i c_i E_i

with K_struct the elastic hinge springs plus the locked oil columns (what MuJoCo damps as β·k on
every hinge and on every cylinder), and E_i the unit damper pattern of main joint i. Like the
paper, α, β and the concentrated dampers c_i are found by minimising the mismatch between the
model's modal damping ratios and target ratios over several configurations: a bounded
(non-negative) least-squares fit of the relative errors (ζ_model − ζ_target)/ζ_target.
M_j and K_j do not depend on the damping, so each configuration is linearised once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from boompump.boom.boomfile import Boom
from boompump.boom.modal import linearize, modes_of
from boompump.boom.physics import BoomPhysics

_SCALE = np.array([0.1, 1e-3])  # alpha ~ 0.1 1/s, beta ~ 1 ms
_JOINT_SCALE = 1e6  # N m s/rad


@dataclass(frozen=True)
class DampingFit:
    alpha_per_s: float
    beta_s: float
    joint_dampers_Nms_per_rad: dict[str, float]
    rows: list[dict]  # per target: config, mode, frequency_hz, target, achieved
    rms_relative_error: float

    def apply(self, boom: Boom) -> Boom:
        joints = tuple(
            replace(j, damper_Nms_per_rad=self.joint_dampers_Nms_per_rad.get(j.name, j.damper_Nms_per_rad)) for j in boom.joints
        )
        return replace(boom, joints=joints).with_damping(alpha_per_s=self.alpha_per_s, beta_s=self.beta_s)


def identify_damping(boom: Boom, fit_joints: bool = True) -> DampingFit:
    """Fit α, β (and the joint dampers) to the boom file's damping targets."""
    targets = boom.damping.targets
    if not targets:
        from boompump.errors import InputError

        raise InputError("damping.targets: no targets in the boom file; add [[damping.targets]] entries")
    undamped = replace(boom, joints=tuple(replace(j, damper_Nms_per_rad=0.0) for j in boom.joints)).with_damping(
        alpha_per_s=0.0, beta_s=0.0
    )
    # beta's pattern needs the cylinders' stiffness, which the undamped model still has (only damping was zeroed).
    lin = {}
    physics = BoomPhysics(undamped)
    for cfg in sorted({t.config for t in targets}):
        physics.set_configuration(cfg)
        lin[cfg] = linearize(physics)
    joint_names = [boom.joints[j].name for j in physics.cylinder_joints]
    n_joint = len(joint_names) if fit_joints else 0
    max_mode = max(t.mode for t in targets)

    def unpack(x):
        alpha, beta = x[:2] * _SCALE
        c = x[2:] * _JOINT_SCALE if n_joint else np.zeros(len(joint_names))
        return alpha, beta, c

    def damping_ratios(x):
        alpha, beta, c = unpack(x)
        out = {}
        for cfg, L in lin.items():
            R = L.R + alpha * L.M + beta * L.R_beta + np.tensordot(c, L.R_joint, axes=1)
            out[cfg] = modes_of(L.M, R, L.K, max_mode)
        return out

    def residual(x):
        md = damping_ratios(x)
        return np.array([(md[t.config].damping_ratios[t.mode - 1] - t.ratio) / t.ratio for t in targets])

    x0 = np.r_[0.5, 0.5, np.full(n_joint, 0.1)]
    sol = least_squares(residual, x0, bounds=(0.0, np.inf), x_scale=1.0, xtol=1e-10, ftol=1e-12)
    alpha, beta, c = unpack(sol.x)
    md = damping_ratios(sol.x)
    rows = [
        {
            "config": t.config,
            "mode": t.mode,
            "frequency_hz": float(md[t.config].frequencies_hz[t.mode - 1]),
            "target": t.ratio,
            "achieved": float(md[t.config].damping_ratios[t.mode - 1]),
        }
        for t in targets
    ]
    dampers = {name: float(v) for name, v in zip(joint_names, c)} if n_joint else {}
    return DampingFit(
        alpha_per_s=float(alpha),
        beta_s=float(beta),
        joint_dampers_Nms_per_rad=dampers,
        rows=rows,
        rms_relative_error=float(np.sqrt(np.mean(sol.fun**2))),
    )
