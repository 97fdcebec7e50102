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

from typing import NamedTuple

import mujoco
import numpy as np

from boompump.boom import chambers, cylinders, statics
from boompump.boom.boomfile import Boom
from boompump.boom.hose import hose_layout
from boompump.boom.spatial import lateral_hinges
from boompump.boom.structure import Piece, link_pieces

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_AXIS = [0.0, -1.0, 0.0]  # boom plane x-z; positive angles raise a link
_LATERAL_AXIS = [0.0, 0.0, 1.0]  # spatial boom: a piece's vertical axis; positive turns the tip toward +y
_TORSION_AXIS = [1.0, 0.0, 0.0]  # spatial boom: the link axis
STEEL = [0.95, 0.62, 0.10, 1.0]  # boom yellow
PIPE = [0.55, 0.55, 0.58, 1.0]
HOSE = [0.08, 0.08, 0.08, 1.0]  # black rubber
CYL = [0.25, 0.25, 0.28, 1.0]


def _xz(v) -> list[float]:
    return [float(v[0]), 0.0, float(v[1])]


def cylinder_gains(boom: Boom, angles_rad) -> np.ndarray:
    """Locked oil-column stiffness k (N/m) of each main joint's cylinder at these joint angles (0 for clamped joints):
    eq. (4) of `boompump.boom.chambers`, each chamber's β(p) at the pressures that hold the pose's static cylinder
    force (`statics.cylinder_forces_n`, rigid links), at the geometric stroke."""
    k = np.zeros(boom.n_links)
    forces = statics.cylinder_forces_n(boom, angles_rad)
    for j, joint in enumerate(boom.joints):
        if joint.cylinder is not None:
            k[j] = chambers.locked_stiffness_n_per_m(joint.cylinder, boom.hydraulics,
                                                     cylinders.stroke_m(joint.cylinder, angles_rad[j]), forces[j])
    return k


def build_spec(boom: Boom, gain_angles_rad=None) -> mujoco.MjSpec:
    """The boom as an MjSpec. Cylinder stiffness is set for ``gain_angles_rad`` (default configuration if None)."""
    if gain_angles_rad is None:
        gain_angles_rad = boom.angles() if boom.configurations else np.zeros(boom.n_links)
    spec = mujoco.MjSpec()
    _set_options(spec, boom)
    classes = _add_defaults(spec, boom)
    _add_assets(spec)
    turret = _add_base(spec.worldbody, boom, classes)
    _add_links(boom, turret, classes)
    if boom.hose is not None:
        _add_hose(spec, boom, classes)
    _add_cylinders(spec, boom, cylinder_gains(boom, gain_angles_rad))
    if not boom.planar and boom.spatial.slew is not None:
        _add_slew_drive(spec, boom)
    _add_sensors(spec, boom)
    _add_cameras_and_lights(spec, boom)
    return spec


class _Classes(NamedTuple):
    """The default classes the bodies use: ``visual`` (group 1, no collision), ``pipe`` (a visual capsule) and one
    ``<link>_flex`` per link for its elastic hinges (a spatial boom's also ``<link>_flex_lateral`` and
    ``<link>_flex_torsion``)."""

    visual: mujoco.MjsDefault
    pipe: mujoco.MjsDefault
    flex: list[mujoco.MjsDefault]
    lateral: tuple = ()
    torsion: tuple = ()


def _set_options(spec: mujoco.MjSpec, boom: Boom) -> None:
    """Model name, compiler, simulation options (no contacts), offscreen size and the default view's extent."""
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


def _add_defaults(spec: mujoco.MjSpec, boom: Boom) -> _Classes:
    """The default classes; a link's ``_flex`` class carries its hinges' stiffness EI/h and damping β·EI/h."""
    visual = spec.add_default("visual", spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = 1
    visual.geom.rgba = STEEL
    pipe = spec.add_default("pipe", visual)
    pipe.geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
    pipe.geom.rgba = PIPE
    beta = boom.damping.beta_s
    flex = []
    for i, link in enumerate(boom.links):
        cls = spec.add_default(f"{link.name}_flex", spec.default)
        k = link_pieces(boom, i)[1].hinge_stiffness_Nm_per_rad  # EI/h, one value per link (structure.link_pieces)
        cls.joint.type = mujoco.mjtJoint.mjJNT_HINGE
        cls.joint.axis = _AXIS
        cls.joint.stiffness = [k, 0.0, 0.0]
        cls.joint.damping = [beta * k, 0.0, 0.0]
        flex.append(cls)
    if boom.planar:
        return _Classes(visual, pipe, flex)
    lateral, torsion = [], []
    for i, link in enumerate(boom.links):
        piece = link_pieces(boom, i)[1]
        for kind, axis, k, out in (("lateral", _LATERAL_AXIS, piece.lateral_stiffness_Nm_per_rad, lateral),
                                   ("torsion", _TORSION_AXIS, piece.torsion_stiffness_Nm_per_rad, torsion)):
            cls = spec.add_default(f"{link.name}_flex_{kind}", spec.default)
            cls.joint.type = mujoco.mjtJoint.mjJNT_HINGE
            cls.joint.axis = axis
            cls.joint.stiffness = [k, 0.0, 0.0]
            cls.joint.damping = [beta * k, 0.0, 0.0]
            out.append(cls)
    return _Classes(visual, pipe, flex, tuple(lateral), tuple(torsion))


def _add_assets(spec: mujoco.MjSpec) -> None:
    """The sky box and the checkered ground's texture and material."""
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=256, height=256)
    spec.add_texture(name="ground", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.42, 0.45, 0.40], rgb2=[0.38, 0.41, 0.36], width=256, height=256)
    ground_mat = spec.add_material(name="ground", texrepeat=[16.0, 6.0])
    ground_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground"


def _add_base(world: mujoco.MjsBody, boom: Boom, classes: _Classes) -> mujoco.MjsBody:
    """Ground, truck and turret (visual only); returns the turret, whose top is the boom's fixed base.

    A spatial boom with ``[base]``: the truck is the body ``base`` on the hinges ``base_roll`` (about x) and
    ``base_pitch`` (about y) at ground level under the slew axis, springs of the file's stiffness with damping
    β·k (eq. 5, like the elastic hinges); with ``[slew]`` the turret turns on the hinge ``slew`` about the vertical
    axis (its drive: `_add_slew_drive`)."""
    visual = classes.visual
    world.add_geom(name="ground", default=visual, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[80.0, 30.0, 0.1],
                   material="ground", rgba=[1.0, 1.0, 1.0, 1.0])
    h = boom.base_height_m
    if not boom.planar:
        world = _add_chassis(world, boom)
    world.add_geom(name="truck_chassis", default=visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[5.0, 1.25, 0.35], pos=[-1.5, 0.0, 1.3], rgba=[0.85, 0.85, 0.85, 1.0])
    world.add_geom(name="truck_cab", default=visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[1.0, 1.25, 1.1], pos=[-5.6, 0.0, 2.6], rgba=[0.8, 0.1, 0.1, 1.0])
    for n, x in enumerate((-5.2, -1.0, 0.6, 2.2)):
        world.add_geom(name=f"wheel{n}", default=visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[0.55, 1.3, 0.0], pos=[x, 0.0, 0.55], quat=[0.7071068, 0.7071068, 0.0, 0.0],
                       rgba=[0.1, 0.1, 0.1, 1.0])
    turret = world.add_body(name="turret", pos=[0.0, 0.0, h])
    if not boom.planar and boom.spatial.slew is not None:
        slew = boom.spatial.slew
        turret.explicitinertial = True
        turret.ipos = [0.0, 0.0, 0.0]  # set explicitly, or MjSpec.to_xml leaves the <inertial> out (MuJoCo 4.0.1)
        turret.mass = TURRET_MASS_KG
        turret.inertia = [0.5 * slew.turret_inertia_kgm2, 0.5 * slew.turret_inertia_kgm2, slew.turret_inertia_kgm2]
        turret.add_joint(name="slew", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0],
                         range=list(slew.angle_limits_rad), limited=mujoco.mjtLimited.mjLIMITED_TRUE)
    turret.add_geom(name="turret_column", default=visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                    size=[0.7, max(0.5 * (h - 1.65), 0.05), 0.0], pos=[0.0, 0.0, -0.5 * (h - 1.65)])
    return turret


#: The turret's and the tilting chassis's own mass (kg) and the chassis's inertia (kg m²) are not modelled: the
#: turret's centre is on the slew axis (its mass adds nothing to the slew mode, its J_z is the file's), and the
#: base modes are the boom's (its inertia about the ground is 1e6-1e7 kg m²). MuJoCo needs a positive mass.
TURRET_MASS_KG = 1.0
CHASSIS_INERTIA_KGM2 = 1.0


def _add_chassis(world: mujoco.MjsBody, boom: Boom) -> mujoco.MjsBody:
    """The body ``base`` on its roll and pitch hinges if the boom file has ``[base]`` (else the world itself)."""
    base = boom.spatial.base
    if base is None or (base.roll_stiffness_Nm_per_rad is None and base.pitch_stiffness_Nm_per_rad is None):
        return world
    body = world.add_body(name="base", pos=[0.0, 0.0, 0.0])
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, 0.0]  # as the turret's: else MjSpec.to_xml leaves the <inertial> out
    body.mass = TURRET_MASS_KG
    body.inertia = [CHASSIS_INERTIA_KGM2] * 3
    beta = boom.damping.beta_s
    for name, axis, k in (("base_roll", [1.0, 0.0, 0.0], base.roll_stiffness_Nm_per_rad),
                          ("base_pitch", [0.0, 1.0, 0.0], base.pitch_stiffness_Nm_per_rad)):
        if k is not None:
            body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, stiffness=[k, 0.0, 0.0],
                           damping=[beta * k, 0.0, 0.0])
    return body


def _add_links(boom: Boom, turret: mujoco.MjsBody, classes: _Classes) -> None:
    """The links as chains of pieces, each piece a child of the one before; link i+1 hangs off link i's tip."""
    parent = turret
    parent_joint_x = 0.0  # x of the next main joint in the parent's frame
    for i in range(boom.n_links):
        pieces = link_pieces(boom, i)
        for piece in pieces:
            pos = [parent_joint_x, 0.0, 0.0] if piece.index == 0 else [pieces[piece.index - 1].length_m, 0.0, 0.0]
            parent = _add_piece(boom, i, piece, parent, pos, classes)
            _add_piece_sites(boom, i, piece, len(pieces), parent)
        parent_joint_x = pieces[-1].length_m
        _add_crossover(boom, i, pieces[-1].length_m, parent, classes)
        joint = boom.joints[i]
        if i == 0 and joint.cylinder is not None:
            turret.add_site(name=f"{joint.name}_barrel", pos=_xz(joint.cylinder.proximal_anchor_m), size=[0.1, 0, 0])


def _add_piece(boom: Boom, i: int, piece: Piece, parent: mujoco.MjsBody, pos: list[float],
               classes: _Classes) -> mujoco.MjsBody:
    """One piece of link i: its body and inertia, its hinge (the main joint on a link's first piece, an elastic
    hinge on the others) and its visual box and pipe."""
    link, joint = boom.links[i], boom.joints[i]
    body = parent.add_body(name=piece.name, pos=pos)
    body.explicitinertial = True
    body.mass = piece.mass_kg
    body.ipos = [piece.com_m - piece.start_m, 0.0, 0.0]
    if boom.planar:
        # Only the inertia about the hinge axis (y) matters in the plane; the others just need to be valid.
        body.inertia = [0.5 * piece.rot_inertia_kgm2, piece.rot_inertia_kgm2, piece.rot_inertia_kgm2]
    else:
        body.inertia = [piece.rot_inertia_torsion_kgm2, piece.rot_inertia_kgm2, piece.rot_inertia_lateral_kgm2]
    if piece.index == 0:
        if joint.cylinder is not None:
            lo, hi = joint.limits_rad
            body.add_joint(name=joint.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_AXIS,
                           range=[lo, hi], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                           damping=[joint.damper_Nms_per_rad, 0.0, 0.0])
    else:
        body.add_joint(name=f"{link.name}_flex{piece.index:02d}", default=classes.flex[i])
        if not boom.planar:  # the lateral bending and torsion hinges (link 1's first lateral ones: `lateral_hinges`)
            lateral = body.add_joint(name=f"{link.name}_flex{piece.index:02d}_lateral", default=classes.lateral[i])
            x, k = lateral_hinges(boom, i)[piece.index - 1]
            if not np.allclose([x, k], [piece.start_m, piece.lateral_stiffness_Nm_per_rad], rtol=1e-12, atol=0.0):
                lateral.pos = [x - piece.start_m, 0.0, 0.0]
                lateral.stiffness = [k, 0.0, 0.0]
                lateral.damping = [boom.damping.beta_s * k, 0.0, 0.0]
            body.add_joint(name=f"{link.name}_flex{piece.index:02d}_torsion", default=classes.torsion[i])
    y = 0.0 if boom.planar else boom.spatial.link_lateral_offset_m(i)
    sh, sw = link.section_height_m, link.section_width_m
    body.add_geom(name=f"{piece.name}_box", default=classes.visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[0.5 * piece.length_m, 0.5 * sw, 0.5 * sh], pos=[0.5 * piece.length_m, 0.0, 0.0])
    body.add_geom(name=f"{piece.name}_pipe", default=classes.pipe, size=[0.08, 0.0, 0.0],
                  fromto=[0.0, y, boom.pipeline.offset_m, piece.length_m, y, boom.pipeline.offset_m])
    return body


def _add_crossover(boom: Boom, i: int, x: float, body: mujoco.MjsBody, classes: _Classes) -> None:
    """Where the pipe crosses over at the joint after link i (its offset differs from link i+1's; swivels only), the
    swivel's legs and the run along the pin, drawn on link i's last piece (visual: the pieces' inertia is explicit)."""
    if boom.planar or i + 1 >= boom.n_links:
        return
    y0, y1 = boom.spatial.link_lateral_offset_m(i), boom.spatial.link_lateral_offset_m(i + 1)
    if y0 == y1:
        return
    z = boom.pipeline.offset_m
    for k, (a, b) in enumerate((([x, y0, z], [x, y0, 0.0]), ([x, y0, 0.0], [x, y1, 0.0]), ([x, y1, 0.0], [x, y1, z]))):
        body.add_geom(name=f"{boom.links[i].name}_crossover{k}", default=classes.pipe, size=[0.08, 0.0, 0.0],
                      fromto=a + b)


def _add_piece_sites(boom: Boom, i: int, piece: Piece, n_pieces: int, body: mujoco.MjsBody) -> None:
    """A piece's sites: the cylinder rod's anchor (first piece), the inclinometer (middle piece), and on the last
    piece the tip, the pipe outlet and the next joint's cylinder barrel anchor."""
    link, joint = boom.links[i], boom.joints[i]
    if piece.index == 0 and joint.cylinder is not None:
        body.add_site(name=f"{joint.name}_rod", pos=_xz(joint.cylinder.distal_anchor_m), size=[0.08, 0, 0])
    if piece.index == n_pieces // 2:
        body.add_site(name=f"{link.name}_imu", pos=[0.0, 0.0, 0.0], size=[0.1, 0, 0])
    if piece.index == n_pieces - 1:
        body.add_site(name=f"{link.name}_tip", pos=[piece.length_m, 0.0, 0.0], size=[0.12, 0, 0])
        y = 0.0 if boom.planar else boom.spatial.link_lateral_offset_m(i)
        body.add_site(name=f"{link.name}_pipe_out", pos=[piece.length_m, y, boom.pipeline.offset_m],
                      size=[0.05, 0, 0])
        if i + 1 < boom.n_links and boom.joints[i + 1].cylinder is not None:
            a = boom.joints[i + 1].cylinder.proximal_anchor_m
            body.add_site(name=f"{boom.joints[i + 1].name}_barrel",
                          pos=[piece.length_m + a[0], 0.0, a[1]], size=[0.08, 0, 0])


def _add_hose(spec: mujoco.MjSpec, boom: Boom, classes: _Classes) -> None:
    """The end hose (`boompump.boom.hose`): the rigid bend ``hose_bend`` welded at the last link's pipe outlet, then
    the segments ``hose_seg00``.. on hinges ``hose_flex00``.. (the pivot at the bend first), and ``hose_outlet``."""
    layout = hose_layout(boom)
    last = link_pieces(boom, boom.n_links - 1)[-1]
    bend = spec.body(last.name).add_body(name="hose_bend", pos=[last.length_m, 0.0, boom.pipeline.offset_m])
    if layout.bend_mass_kg > 0.0:
        i = layout.bend_rot_inertia_kgm2
        bend.explicitinertial = True
        bend.mass = layout.bend_mass_kg
        bend.ipos = _xz(layout.bend_com_m)
        bend.inertia = [max(0.5 * i, 1e-9), max(i, 1e-9), max(i, 1e-9)]
    start = (0.0, 0.0)
    for k, p in enumerate(layout.bend_points_m):
        bend.add_geom(name=f"hose_bend_pipe{k}", default=classes.pipe, size=[0.08, 0.0, 0.0],
                      fromto=[start[0], 0.0, start[1], p[0], 0.0, p[1]])
        start = p
    beta = boom.hose.bend_angle_rad
    parent, pos, quat = bend, _xz(start), [np.cos(0.5 * beta), 0.0, np.sin(0.5 * beta), 0.0]  # turned down by beta
    h = layout.segment_length_m
    for seg in layout.segments:
        body = parent.add_body(name=seg.name, pos=pos, quat=quat)
        body.explicitinertial = True
        body.mass = seg.mass_kg
        body.ipos = [0.5 * h, 0.0, 0.0]
        body.inertia = [0.5 * seg.rot_inertia_kgm2, seg.rot_inertia_kgm2, seg.rot_inertia_kgm2]
        body.add_joint(name=seg.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=_AXIS,
                       stiffness=[seg.stiffness_Nm_per_rad, 0.0, 0.0], damping=[seg.damping_Nms_per_rad, 0.0, 0.0])
        body.add_geom(name=f"{seg.name}_hose", default=classes.pipe, size=[layout.outer_radius_m, 0.0, 0.0],
                      fromto=[0.0, 0.0, 0.0, h, 0.0, 0.0], rgba=HOSE)
        parent, pos, quat = body, [h, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    parent.add_site(name="hose_outlet", pos=[h, 0.0, 0.0], size=[0.06, 0, 0])


def _add_cylinders(spec: mujoco.MjSpec, boom: Boom, gains: np.ndarray) -> None:
    """Each main joint's cylinder: a tendon from barrel to rod site and its servo actuator (the module docstring's
    force law) with oil-column stiffness ``gains[j]``."""
    beta = boom.damping.beta_s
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


def _add_slew_drive(spec: mujoco.MjSpec, boom: Boom) -> None:
    """The slew drive as a position servo on the hinge ``slew``: the actuator ``slew`` whose control is the slew angle
    command u (rad, within the slew range) and whose torque is k (u − ψ) − c ψ̇, k and c the drive's stiffness and
    damping at the turret (the hydraulic motors' oil columns through the gear train, held by their valves); sensors
    ``slew_angle`` and ``slew_torque``."""
    slew = boom.spatial.slew
    k, c = slew.stiffness_Nm_per_rad, slew.damping_Nms_per_rad
    act = spec.add_actuator(name="slew", target="slew", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.gainprm[0] = k
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.biasprm[0] = 0.0
    act.biasprm[1] = -k
    act.biasprm[2] = -c
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = list(slew.angle_limits_rad)
    spec.add_sensor(name="slew_angle", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                    objname="slew")
    spec.add_sensor(name="slew_torque", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                    objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname="slew")


def _add_sensors(spec: mujoco.MjSpec, boom: Boom) -> None:
    """An inclinometer per link, tip accelerometers on link 2 (or the last below three) and the last link, and
    each cylinder's length and force."""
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


#: The spatial boom's ``oblique`` camera: from behind the truck on its left (azimuth from the boom's heading, +x at
#: slew 0) and above, so that the boom's lateral swing (across the picture) and its vertical motion both show.
OBLIQUE_AZIMUTH_DEG = -130.0
OBLIQUE_ELEVATION_DEG = 28.0


def _look_at_xyaxes(pos, target) -> list[float]:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target`` with the world z up."""
    forward = np.asarray(target, dtype=float) - np.asarray(pos, dtype=float)
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return [*x.tolist(), *np.cross(x, forward).tolist()]


def _add_cameras_and_lights(spec: mujoco.MjSpec, boom: Boom) -> None:
    """The sun, the fixed side camera and the camera tracking the last link's tip (on its last piece); a spatial boom
    also gets the world camera ``oblique`` (`OBLIQUE_AZIMUTH_DEG`, `OBLIQUE_ELEVATION_DEG`), aimed at the unslewed
    boom's middle from 1.25 reaches away (clips re-frame it for the scenario's slew: `boompump.render.camera`)."""
    world = spec.worldbody
    world.add_light(name="sun", pos=[15.0, -30.0, 60.0], dir=[0.0, 0.5, -1.0],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    world.add_camera(name="side", pos=[18.0, -50.0, 12.0], xyaxes=[1.0, 0.0, 0.0, 0.0, 0.05, 1.0], fovy=45.0)
    last_piece = link_pieces(boom, boom.n_links - 1)[-1]
    spec.body(last_piece.name).add_camera(name="tip", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACK,
                                          pos=[0.0, -22.0, 3.0], xyaxes=[1.0, 0.0, 0.0, 0.0, 0.13, 1.0])
    if not boom.planar:
        reach = sum(link.length_m for link in boom.links)
        target = np.array([0.45 * reach, 0.0, boom.base_height_m + 0.15 * reach])
        az, el = np.radians(OBLIQUE_AZIMUTH_DEG), np.radians(OBLIQUE_ELEVATION_DEG)
        pos = target + 1.25 * reach * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
        world.add_camera(name="oblique", pos=pos.tolist(), xyaxes=_look_at_xyaxes(pos, target), fovy=45.0)


def build_model(boom: Boom, gain_angles_rad=None) -> mujoco.MjModel:
    return build_spec(boom, gain_angles_rad).compile()
