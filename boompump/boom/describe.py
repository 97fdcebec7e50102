"""The complete mechanical description of the linear boom model at a configuration (what `boompump describe`
prints): links (length, EI, mass per length, absolute angle), joints (locked-cylinder rotational stiffness, lever
arm, stroke, oil stiffness, damper), lumped masses and the Rayleigh coefficients, in SI units, so that an
independent code can rebuild the linear model from it alone.
"""

from __future__ import annotations

import math

import numpy as np

from boompump.boom import cylinders
from boompump.boom.boomfile import Boom
from boompump.boom.structure import all_lumped_masses


def describe(boom: Boom, angles_rad: np.ndarray) -> dict:
    """The complete mechanical description of the linear boom model at a configuration (SI units)."""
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
    joints = []
    for j, joint in enumerate(boom.joints):
        cyl = joint.cylinder
        entry = {"name": joint.name, "index": j, "angle_rad": float(angles_rad[j]), "clamped": cyl is None}
        if cyl is not None:
            th = float(angles_rad[j])
            s = float(cylinders.stroke_m(cyl, th))
            entry.update(
                rotational_stiffness_Nm_per_rad=float(cylinders.joint_stiffness_nm_per_rad(cyl, th)),
                lever_arm_m=float(cylinders.lever_arm_m(cyl, th)),
                stroke_m=s,
                oil_stiffness_N_per_m=float(cylinders.oil_stiffness_n_per_m(cyl, s)),
                damper_Nms_per_rad=joint.damper_Nms_per_rad,
            )
        else:
            entry.update(rotational_stiffness_Nm_per_rad=math.inf)
        joints.append(entry)
    lumped = [
        {"name": m.name, "link": m.link, "position_m": m.position_m, "mass_kg": m.mass_kg, "rot_inertia_kgm2": m.rot_inertia_kgm2}
        for m in all_lumped_masses(boom)
    ]
    return {
        "boom": boom.name,
        "pipe_filled": boom.pipeline.filled,
        "base_height_m": boom.base_height_m,
        "gravity_m_s2": 9.81,
        "links": links,
        "joints": joints,
        "lumped_masses": lumped,
        "damping": {"alpha_per_s": boom.damping.alpha_per_s, "beta_s": boom.damping.beta_s},
        "notes": (
            "Links are Euler-Bernoulli beams along their chords at angle_rad from horizontal; joint j sits at the root of "
            "link j+1 and is a rotational spring (the locked cylinder's oil column k_oil * lever_arm^2); the elastic hinge "
            "chain of each link has springs EI/h at element midpoints; lumped masses sit on the link axis."
        ),
    }
