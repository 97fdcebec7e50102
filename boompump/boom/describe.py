"""The complete mechanical description of the linear boom model at a configuration (what `boompump describe`
prints): links (length, EI, mass per length, absolute angle), joints (locked-cylinder rotational stiffness, lever
arm, the cylinder's anchors, stroke, oil stiffness, damper, and the chamber pressures behind the stiffness), lumped
masses and the Rayleigh coefficients, in SI units, so that an independent code can rebuild the linear model from it
alone. The anchors (``proximal_anchor_m``, ``distal_anchor_m``: the boom file's, [along, normal] in the proximal
body's and the distal link's frame at the joint) give the lever arm's rate dr/dθ, whose product with the static
cylinder force is the preload's part of the joint stiffness about the equilibrium under gravity (−F dr/dθ).

The cylinders' chamber pressures are those of the pose's static equilibrium under gravity (the cylinder forces
MuJoCo reports at `BoomPhysics.set_configuration`'s equilibrium, eq. 2 of `boompump.boom.chambers`); each chamber's
β(p) (eq. 3) and stiffness β A²/V at the geometric stroke give the locked stiffness (eq. 4) and k r².
"""

from __future__ import annotations

import math

import numpy as np

from boompump.boom import chambers, cylinders
from boompump.boom.boomfile import Boom
from boompump.boom.spatial import link_torsional_inertia_kgm
from boompump.boom.structure import all_lumped_masses


def describe(boom: Boom, angles_rad: np.ndarray, slew_rad: float = 0.0) -> dict:
    """The complete mechanical description of the linear boom model at a configuration (SI units); ``slew_rad``:
    a spatial boom's slew angle (a named configuration's, `Boom.slew_rad`), reported as slew.angle_rad."""
    links = []
    absolute = 0.0
    for i, link in enumerate(boom.links):
        absolute += float(angles_rad[i])
        links.append(
            {
                "name": link.name,
                "length_m": link.length_m,
                "EI_Nm2": link.EI_Nm2,
                "mass_per_length_kg_m": boom.link_mass_per_length_kg_m(i),
                "elements": link.elements,
                "angle_rad": absolute,
            }
        )
        if not boom.planar:
            links[-1].update(EI_lateral_Nm2=boom.spatial.links[i].EI_lateral_Nm2, GJ_Nm2=boom.spatial.links[i].GJ_Nm2,
                             torsional_inertia_per_length_kgm=link_torsional_inertia_kgm(boom, i),
                             pipe_lateral_offset_m=boom.spatial.link_lateral_offset_m(i))
    joints = []
    hyd = boom.hydraulics
    statics = _static_state(boom, angles_rad)
    for j, joint in enumerate(boom.joints):
        cyl = joint.cylinder
        entry = {"name": joint.name, "index": j, "angle_rad": float(angles_rad[j]), "clamped": cyl is None}
        if cyl is not None:
            th = float(angles_rad[j])
            s = float(cylinders.stroke_m(cyl, th))
            force, p_p, p_r = statics[j]
            k_p, k_r = chambers.chamber_stiffness_n_per_m(cyl, hyd, s, p_p, p_r)
            k = float(k_p + k_r)
            r = float(cylinders.lever_arm_m(cyl, th))
            entry.update(
                rotational_stiffness_Nm_per_rad=k * r * r,
                lever_arm_m=r,
                proximal_anchor_m=[float(v) for v in cyl.proximal_anchor_m],
                distal_anchor_m=[float(v) for v in cyl.distal_anchor_m],
                stroke_m=s,
                oil_stiffness_N_per_m=k,
                piston_chamber_stiffness_N_per_m=float(k_p),
                rod_chamber_stiffness_N_per_m=float(k_r),
                static_force_n=force,
                piston_pressure_pa=p_p,
                rod_pressure_pa=p_r,
                piston_pressure_gauge_pa=p_p - chambers.P_ATM_PA,
                rod_pressure_gauge_pa=p_r - chambers.P_ATM_PA,
                piston_bulk_modulus_pa=float(chambers.effective_bulk_modulus_pa(cyl.bulk_modulus_pa, hyd.air_content, p_p)),
                rod_bulk_modulus_pa=float(chambers.effective_bulk_modulus_pa(cyl.bulk_modulus_pa, hyd.air_content, p_r)),
                damper_Nms_per_rad=joint.damper_Nms_per_rad,
            )
        else:
            entry.update(rotational_stiffness_Nm_per_rad=math.inf)
        joints.append(entry)
    lumped = [
        {"name": m.name, "link": m.link, "position_m": m.position_m, "mass_kg": m.mass_kg, "rot_inertia_kgm2": m.rot_inertia_kgm2}
        for m in all_lumped_masses(boom)
    ]
    if not boom.planar:
        for entry in lumped:
            entry["rot_inertia_lateral_kgm2"], entry["rot_inertia_torsion_kgm2"] = boom.spatial.lumped_inertias(entry["name"])
    return {
        "boom": boom.name,
        "planar": boom.planar,
        "pipe_filled": boom.pipeline.filled,
        "base_height_m": boom.base_height_m,
        "gravity_m_s2": 9.81,
        "links": links,
        "joints": joints,
        "lumped_masses": lumped,
        **_spatial(boom, slew_rad),
        "damping": {"alpha_per_s": boom.damping.alpha_per_s, "beta_s": boom.damping.beta_s},
        "hydraulics": {"air_content": hyd.air_content, "rod_back_pressure_pa": hyd.rod_back_pressure_pa,
                       "vapour_pressure_pa": hyd.vapour_pressure_pa, "atmospheric_pressure_pa": chambers.P_ATM_PA},
        "notes": (
            "Links are Euler-Bernoulli beams along their chords at angle_rad from horizontal; joint j sits at the root of "
            "link j+1 and is a rotational spring (the locked cylinder's oil column k_oil * lever_arm^2, k_oil the sum of its "
            "chambers' beta(p) A^2/V at the pressures that hold the pose's static cylinder force); the elastic hinge "
            "chain of each link has springs EI/h at element midpoints; lumped masses sit on the link axis. A spatial boom "
            "(planar false) adds per link EI_lateral_Nm2 (bending about the link's vertical axis), GJ_Nm2 and "
            "torsional_inertia_per_length_kgm (structure plus pipe, as the model uses it), hinges EI_lateral/h and GJ/h "
            "at the same points, the lumped masses' inertias about the link's vertical axis and the link axis, the "
            "turret on the slew axis (world z through the joint-0 pivot) with the drive's stiffness slew."
            "stiffness_Nm_per_rad (the turret's own inertia turret_inertia_kgm2 about z, no mass), and the chassis's "
            "roll/pitch springs about world x/y at ground level (base.pivot_height_m; null: rigid). A planar boom has "
            "none of the spatial link and lumped-mass keys, slew null and base null/null."
        ),
    }


def _spatial(boom: Boom, slew_rad: float = 0.0) -> dict:
    """``slew`` and ``base`` (docs/boom-file.md, "describe --json"): null slew where the turret is fixed (a planar
    boom, or a spatial one without [slew]); base stiffnesses null where rigid; the pipe's lateral offset."""
    sp = boom.spatial
    slew = None
    if not boom.planar and sp.slew is not None:
        slew = {"stiffness_Nm_per_rad": sp.slew.stiffness_Nm_per_rad, "damping_Nms_per_rad": sp.slew.damping_Nms_per_rad,
                "turret_inertia_kgm2": sp.slew.turret_inertia_kgm2, "angle_rad": float(slew_rad),
                "angle_limits_rad": list(sp.slew.angle_limits_rad)}
    base = sp.base if not boom.planar else None
    return {
        "slew": slew,
        "base": {"roll_stiffness_Nm_per_rad": base.roll_stiffness_Nm_per_rad if base else None,
                 "pitch_stiffness_Nm_per_rad": base.pitch_stiffness_Nm_per_rad if base else None,
                 "pivot_height_m": 0.0},
        # the offset common to every link; null where they differ (a crossover: links[].pipe_lateral_offset_m)
        "pipeline_lateral_offset_m": 0.0 if boom.planar else sp.lateral_offset_m,
    }


def _static_state(boom: Boom, angles_rad) -> dict[int, tuple[float, float, float]]:
    """Per cylinder-driven joint: (static force N, piston and rod chamber pressures Pa absolute) at the pose's
    equilibrium under gravity (`BoomPhysics.set_configuration`)."""
    from boompump.boom.physics import BoomPhysics

    physics = BoomPhysics(boom, angles_deg=list(np.degrees(np.asarray(angles_rad, dtype=float))))
    forces = physics.data.actuator_force[physics.actuators]
    ch = physics.chambers
    return {j: (float(forces[n]), float(ch.piston0_pa[n]), float(ch.rod0_pa[n]))
            for n, j in enumerate(physics.cylinder_joints)}
