"""The boom's hydraulic cylinders: joint kinematics (the paper's Λ_act) and oil-column stiffness.

Geometry (boom plane, metres): a cylinder's proximal anchor ``a`` is fixed in the proximal
body's frame at the joint, its distal anchor ``b`` in the distal link's frame; at the joint angle
θ (rad) the pin-to-pin length is ``L(θ) = |R(θ) b − a|`` and the lever arm is ``r(θ) = dL/dθ``,
so a cylinder force F (N, positive pushing) gives the joint torque ``τ = r F`` (N m). This is
the scalar row of Λ_act in eq. (2) for one actuator on a rigid joint neighbourhood.

Oil column (a locked cylinder): with stroke s (m), piston and annulus areas A_p, A_a (m²),
full stroke S, dead volume V_0 per chamber and effective bulk modulus β (Pa), each chamber is
a spring of stiffness β A²/V (eq. 6 with no flow: dP = −β dV/V), so the axial stiffness is

    k_oil(s) = β (A_p² / (A_p s + V_0) + A_a² / (A_a (S − s) + V_0))      [N/m]

and the joint sees the rotational stiffness ``k_oil(s) r(θ)²`` (N m/rad). This is the limit of the chamber model
(`boompump.boom.chambers`, with the pressures of the pose and β(p) of oil with entrained air, which the boom uses)
for oil without air, β = β_0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cylinder:
    """A double-acting hydraulic cylinder spanning a main joint (pin to pin)."""

    proximal_anchor_m: tuple[float, float]  # in the proximal body's frame at the joint: (along, normal)
    distal_anchor_m: tuple[float, float]  # in the distal link's frame at the joint
    bore_m: float
    rod_m: float
    retracted_length_m: float  # pin-to-pin length at zero stroke
    stroke_m: float  # full stroke
    max_force_n: float  # push (piston side) force limit; pull scales with the annulus area
    bulk_modulus_pa: float  # air-free effective bulk modulus β_0 (oil in its steel barrel, tubes and hoses)
    dead_volume_m3: float  # oil volume per chamber that the piston never sweeps (ports, lines)
    valve_time_constant_s: float  # the stroke loop's small-signal time constant (a first-order lag in MuJoCo)
    mass_kg: float  # barrel + rod + oil; half lumped at each anchor
    valve_rated_flow_m3_s: float = 150e-3 / 60.0  # the proportional valve's flow at full spool and rated drop
    valve_bandwidth_hz: float = 10.0  # spool: first-order lag of corner frequency f_b (τ_s = 1/(2π f_b))
    valve_deadband: float = 0.01  # spool overlap left after the amplifier's compensation, fraction of full spool

    @property
    def piston_area_m2(self) -> float:
        return math.pi * self.bore_m**2 / 4.0

    @property
    def annulus_area_m2(self) -> float:
        return math.pi * (self.bore_m**2 - self.rod_m**2) / 4.0

    @property
    def max_pull_n(self) -> float:
        return self.max_force_n * self.annulus_area_m2 / self.piston_area_m2


@dataclass(frozen=True)
class ActuatorLimits:
    """Limits on the stroke-command corrections.

    ``max_correction_m``: magnitude of each correction; ``valve_flow_m3_s``: rated flow of each cylinder's
    proportional valve (150 l/min, a typical boom section valve), which bounds the stroke rate, and so the change of
    the correction per sample, to flow / piston area.
    """

    max_correction_m: float = 0.05
    valve_flow_m3_s: float = 150e-3 / 60.0


def _rotated_distal(cyl: Cylinder, theta):
    bx, by = cyl.distal_anchor_m
    c, s = np.cos(theta), np.sin(theta)
    return c * bx - s * by, s * bx + c * by


def pin_length_m(cyl: Cylinder, theta_rad):
    """Pin-to-pin length L(θ), m."""
    x, y = _rotated_distal(cyl, theta_rad)
    ax, ay = cyl.proximal_anchor_m
    return np.hypot(x - ax, y - ay)


def lever_arm_m(cyl: Cylinder, theta_rad):
    """Lever arm r(θ) = dL/dθ, m (positive: extending the cylinder raises the distal link)."""
    x, y = _rotated_distal(cyl, theta_rad)
    ax, ay = cyl.proximal_anchor_m
    dx, dy = x - ax, y - ay
    return (dx * -y + dy * x) / np.hypot(dx, dy)


def stroke_m(cyl: Cylinder, theta_rad):
    """Stroke (extension beyond the retracted length), m."""
    return pin_length_m(cyl, theta_rad) - cyl.retracted_length_m


def angle_for_stroke_rad(cyl: Cylinder, stroke: float, limits_rad: tuple[float, float]) -> float:
    """Inverse kinematics: the joint angle (rad) at which the cylinder has this stroke (bisection; L is monotone)."""
    lo, hi = limits_rad
    lo, hi = lo - 0.2, hi + 0.2
    target = cyl.retracted_length_m + stroke
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if pin_length_m(cyl, mid) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def chamber_volumes_m3(cyl: Cylinder, stroke):
    """Piston-side and rod-side oil volumes at a stroke, m³."""
    v_piston = cyl.piston_area_m2 * stroke + cyl.dead_volume_m3
    v_rod = cyl.annulus_area_m2 * (cyl.stroke_m - stroke) + cyl.dead_volume_m3
    return v_piston, v_rod


def oil_stiffness_n_per_m(cyl: Cylinder, stroke):
    """Axial stiffness of the locked oil column at a stroke, N/m (see module docstring)."""
    v_piston, v_rod = chamber_volumes_m3(cyl, np.clip(stroke, 0.0, cyl.stroke_m))
    return cyl.bulk_modulus_pa * (cyl.piston_area_m2**2 / v_piston + cyl.annulus_area_m2**2 / v_rod)


def joint_stiffness_nm_per_rad(cyl: Cylinder, theta_rad):
    """Rotational stiffness a locked cylinder gives its joint, k_oil r², N m/rad."""
    return oil_stiffness_n_per_m(cyl, stroke_m(cyl, theta_rad)) * lever_arm_m(cyl, theta_rad) ** 2
