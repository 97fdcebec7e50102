"""Generate the MuJoCo model (MJCF) of a boom from its boom file, with MjSpec.

The model reads like a hand-written one: bodies ``turret``, ``link3_seg07``; main joints
``joint0``..``joint4``; elastic hinges ``link3_flex07`` in a default class per link that carries
their stiffness EI/h and stiffness-proportional damping β·EI/h (eq. 5); cylinders as tendons
``cylinder1`` between sites ``joint1_barrel`` and ``joint1_rod`` with an actuator of the same
name; sensors named after what they measure. Visual geoms are in group 1 and never collide.

Cylinder actuator (a valve-controlled, locked-oil-column servo): the control is the stroke
command u (m, within the stroke range); a first-order valve lag (``filterexact``, time
constant τ_v) gives the set-point a; the force is

    F = k_oil (L_ret + a − L) − β k_oil dL/dt,   clipped to [−F_pull, F_push]

so a locked cylinder is the oil-column spring of `boompump.boom.cylinders` (stiffness refreshed with
the stroke by `BoomPhysics`), its β term is the Rayleigh damping of that spring, and the stroke
command is the boom's input, as in the paper ("the external inputs are the strokes").
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.boom import cylinders
from boompump.boom.boomfile import Boom
from boompump.boom.structure import link_pieces

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_AXIS = [0.0, -1.0, 0.0]  # boom plane x-z; positive angles raise a link
STEEL = [0.95, 0.62, 0.10, 1.0]  # boom yellow
PIPE = [0.55, 0.55, 0.58, 1.0]
CYL = [0.25, 0.25, 0.28, 1.0]


def _xz(v) -> list[float]:
    return [float(v[0]), 0.0, float(v[1])]


def cylinder_gains(boom: Boom, angles_rad) -> np.ndarray:
    """Oil-column stiffness k_oil (N/m) of each main joint's cylinder at these joint angles (0 for clamped joints)."""
    k = np.zeros(boom.n_links)
    for j, joint in enumerate(boom.joints):
        if joint.cylinder is not None:
            k[j] = cylinders.oil_stiffness_n_per_m(joint.cylinder, cylinders.stroke_m(joint.cylinder, angles_rad[j]))
    return k


def build_spec(boom: Boom, gain_angles_rad=None) -> mujoco.MjSpec:
    """The boom as an MjSpec. Cylinder stiffness is set for ``gain_angles_rad`` (default configuration if None)."""
    if gain_angles_rad is None:
        gain_angles_rad = boom.angles() if boom.configurations else np.zeros(boom.n_links)
    gains = cylinder_gains(boom, gain_angles_rad)
    beta = boom.damping.beta_s

    spec = mujoco.MjSpec()
    spec.modelname = boom.name
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = boom.simulation.timestep_s
    spec.option.integrator = _INTEGRATORS[boom.simulation.integrator]
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.stat.extent = 25.0
    spec.stat.center = [15.0, 0.0, 10.0]

    visual = spec.add_default("visual", spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 1
    visual.geom.rgba = STEEL
    pipe_cls = spec.add_default("pipe", visual)
    pipe_cls.geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    pipe_cls.geom.rgba = PIPE
    link_classes = []
    for i, link in enumerate(boom.links):
        cls = spec.add_default(f"{link.name}_flex", spec.default)
        k = link.EI_Nm2 / (link.length_m / link.elements)
        cls.joint.type = mujoco.mjtJoint.mjJNT_HINGE
        cls.joint.axis = _AXIS
        cls.joint.stiffness = [k, 0.0, 0.0]
        cls.joint.damping = [beta * k, 0.0, 0.0]
        link_classes.append(cls)

    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=256, height=256)
    spec.add_texture(name="ground", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.42, 0.45, 0.40], rgb2=[0.38, 0.41, 0.36], width=256, height=256)
    ground_mat = spec.add_material(name="ground", texrepeat=[16.0, 6.0])
    ground_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground"

    world = spec.worldbody
    world.add_light(name="sun", pos=[15.0, -30.0, 60.0], dir=[0.0, 0.5, -1.0],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    world.add_geom(name="ground", default=visual, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[80.0, 30.0, 0.1],
                   material="ground", rgba=[1.0, 1.0, 1.0, 1.0])
    world.add_camera(name="side", pos=[18.0, -50.0, 12.0], xyaxes=[1.0, 0.0, 0.0, 0.0, 0.05, 1.0], fovy=45.0)
    # Truck and turret (visual only; the turret top is the boom's fixed base).
    h = boom.base_height_m
    world.add_geom(name="truck_chassis", default=visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[5.0, 1.25, 0.35], pos=[-1.5, 0.0, 1.3], rgba=[0.85, 0.85, 0.85, 1.0])
    world.add_geom(name="truck_cab", default=visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[1.0, 1.25, 1.1], pos=[-5.6, 0.0, 2.6], rgba=[0.8, 0.1, 0.1, 1.0])
    for n, x in enumerate((-5.2, -1.0, 0.6, 2.2)):
        world.add_geom(name=f"wheel{n}", default=visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[0.55, 1.3, 0.0], pos=[x, 0.0, 0.55], quat=[0.7071068, 0.7071068, 0.0, 0.0],
                       rgba=[0.1, 0.1, 0.1, 1.0])
    turret = world.add_body(name="turret", pos=[0.0, 0.0, h])
    turret.add_geom(name="turret_column", default=visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.7, max(0.5 * (h - 1.65), 0.05), 0.0], pos=[0.0, 0.0, -0.5 * (h - 1.65)])

    parent = turret
    parent_joint_x = 0.0  # x of the next main joint in the parent's frame
    for i, link in enumerate(boom.links):
        joint = boom.joints[i]
        pieces = link_pieces(boom, i)
        for piece in pieces:
            pos = [parent_joint_x, 0.0, 0.0] if piece.index == 0 else [pieces[piece.index - 1].length_m, 0.0, 0.0]
            body = parent.add_body(name=piece.name, pos=pos)
            body.explicitinertial = True
            body.mass = piece.mass_kg
            body.ipos = [piece.com_m - piece.start_m, 0.0, 0.0]
            # Only the inertia about the hinge axis (y) matters in the plane; the others just need to be valid.
            body.inertia = [0.5 * piece.rot_inertia_kgm2, piece.rot_inertia_kgm2, piece.rot_inertia_kgm2]
            if piece.index == 0:
                if joint.cylinder is not None:
                    lo, hi = joint.limits_rad
                    body.add_joint(name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_AXIS,
                                   range=[lo, hi], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                                   damping=[joint.damper_Nms_per_rad, 0.0, 0.0])
            else:
                body.add_joint(name=f"{link.name}_flex{piece.index:02d}", default=link_classes[i])
            sh, sw = link.section_height_m, link.section_width_m
            body.add_geom(name=f"{piece.name}_box", default=visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                          size=[0.5 * piece.length_m, 0.5 * sw, 0.5 * sh], pos=[0.5 * piece.length_m, 0.0, 0.0])
            body.add_geom(name=f"{piece.name}_pipe", default=pipe_cls, size=[0.08, 0.0, 0.0],
                          fromto=[0.0, 0.0, boom.pipeline.offset_m, piece.length_m, 0.0, boom.pipeline.offset_m])
            if piece.index == 0 and joint.cylinder is not None:
                body.add_site(name=f"{joint.name}_rod", pos=_xz(joint.cylinder.distal_anchor_m), size=[0.08, 0, 0])
            if piece.index == len(pieces) // 2:
                body.add_site(name=f"{link.name}_imu", pos=[0.0, 0.0, 0.0], size=[0.1, 0, 0])
            if piece.index == len(pieces) - 1:
                body.add_site(name=f"{link.name}_tip", pos=[piece.length_m, 0.0, 0.0], size=[0.12, 0, 0])
                body.add_site(name=f"{link.name}_pipe_out", pos=[piece.length_m, 0.0, boom.pipeline.offset_m],
                              size=[0.05, 0, 0])
                if i == boom.n_links - 1:
                    body.add_camera(name="tip", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACK,
                                    pos=[0.0, -22.0, 3.0], xyaxes=[1.0, 0.0, 0.0, 0.0, 0.13, 1.0])
                if i + 1 < boom.n_links and boom.joints[i + 1].cylinder is not None:
                    a = boom.joints[i + 1].cylinder.proximal_anchor_m
                    body.add_site(name=f"{boom.joints[i + 1].name}_barrel",
                                  pos=[piece.length_m + a[0], 0.0, a[1]], size=[0.08, 0, 0])
            parent = body
        parent_joint_x = pieces[-1].length_m
        if i == 0 and joint.cylinder is not None:
            turret.add_site(name=f"{joint.name}_barrel", pos=_xz(joint.cylinder.proximal_anchor_m), size=[0.1, 0, 0])

    for j, joint in enumerate(boom.joints):
        cyl = joint.cylinder
        if cyl is None:
            continue
        tendon = spec.add_tendon(name=f"cylinder{j}", width=0.45 * cyl.bore_m + 0.03, rgba=CYL)
        tendon.wrap_site(f"{joint.name}_barrel")
        tendon.wrap_site(f"{joint.name}_rod")
        k = float(gains[j])
        act = spec.add_actuator(name=f"cylinder{j}", target=f"cylinder{j}",
                                trntype=mujoco.mjtTrn.mjTRN_TENDON)
        act.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
        act.dynprm[0] = cyl.valve_time_constant_s
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = k
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[0] = k * cyl.retracted_length_m
        act.biasprm[1] = -k
        act.biasprm[2] = -beta * k
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [0.0, cyl.stroke_m]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-cyl.max_pull_n, cyl.max_force_n]

    for link in boom.links:
        spec.add_sensor(name=f"{link.name}_inclinometer", type=mujoco.mjtSensor.mjSENS_FRAMEXAXIS,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{link.name}_imu")
    for i in sorted({min(2, boom.n_links - 1), boom.n_links - 1}):
        name = boom.links[i].name
        spec.add_sensor(name=f"{name}_tip_accelerometer", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{name}_tip")
        spec.add_sensor(name=f"{name}_tip_linacc", type=mujoco.mjtSensor.mjSENS_FRAMELINACC,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{name}_tip")
    for j, joint in enumerate(boom.joints):
        if joint.cylinder is None:
            continue
        spec.add_sensor(name=f"cylinder{j}_length", type=mujoco.mjtSensor.mjSENS_TENDONPOS,
                        objtype=mujoco.mjtObj.mjOBJ_TENDON, objname=f"cylinder{j}")
        spec.add_sensor(name=f"cylinder{j}_force", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=f"cylinder{j}")
    return spec


def build_model(boom: Boom, gain_angles_rad=None) -> mujoco.MjModel:
    return build_spec(boom, gain_angles_rad).compile()
