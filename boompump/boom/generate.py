"""The shipped MuJoCo model files: the boom's MJCF (`model_xml`) and a viewer scene that includes it (`scene_xml`).

`model_xml` prints the model that `build_spec` generates from a boom file and adds, for each named configuration,
the static equilibrium (qpos, ctrl, act) solved by `BoomPhysics` on the model exactly as the file prints it, so a
keyframe loaded in the viewer starts at rest. The file also rests on its own, without a keyframe: a model's
initial state (``mj_resetData``: qpos = qpos0, ctrl = act = 0) is made the default configuration's equilibrium by

* the cylinders' controls counted from the default configuration's trimmed strokes: in the file, ctrl (and the
  valve state act) is the stroke command *minus* that trim, m (the bias ``biasprm[0]`` carries k times the trim,
  ``ctrlrange`` is shifted by it), so ctrl = 0 holds the default pose. The keyframes are written the same way;
* the joints' ``ref`` (qpos0) set to the rest pose at ctrl = act = 0, with each jointed body turned by its angle in
  the file (so a qpos still means the same pose; ``springref`` stays 0: the elastic hinges' springs rest
  straight). The rest pose is solved on the file as printed: its 6-digit bias holds the trim to ~1e-5 m, so the
  rest pose is within ~3e-5 rad of the configuration's keyframe, and an exact equilibrium of the file.

Neither changes a simulation: the co-simulation, the dm_control tasks and `BoomPhysics` build their model with
`build_spec` (absolute stroke commands, joints at ref 0) and solve their own starting state; the MJCF files are
for MuJoCo's viewer and outside tools. `scene_xml` is models/scene.xml in the Menagerie layout: it includes the
boom's file and adds a wide floor around the site's ground, a fill light, the viewer's default view and two
cameras. `boompump generate` writes both.
"""

from __future__ import annotations

import mujoco
import numpy as np

from boompump.boom.boomfile import Boom
from boompump.boom.mjcf import build_spec
from boompump.boom.physics import BoomPhysics


def _compiled(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """The model as the file prints it (MJCF keeps about 6 significant digits)."""
    return mujoco.MjSpec.from_string(spec.to_xml()).compile()


def _rest_joints_at(spec: mujoco.MjSpec, model: mujoco.MjModel, qpos: np.ndarray) -> None:
    """qpos0 = ``qpos``: each hinge's ref is its angle, its body turned by the angle about the joint's axis."""
    for body in spec.bodies:
        for joint in body.joints:
            if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
                continue
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint.name)
            angle = float(qpos[model.jnt_qposadr[jid]])
            axis = np.asarray(joint.axis, dtype=float)
            turn = np.zeros(4)
            mujoco.mju_axisAngle2Quat(turn, axis / np.linalg.norm(axis), angle)
            quat = np.zeros(4)
            mujoco.mju_mulQuat(quat, np.asarray(body.quat, dtype=float), turn)
            # keep the joint's point where it is: p + R(q_body) (j - R(turn) j)
            jp, moved, shift = np.asarray(joint.pos, dtype=float), np.zeros(3), np.zeros(3)
            mujoco.mju_rotVecQuat(moved, jp, turn)
            mujoco.mju_rotVecQuat(shift, jp - moved, np.asarray(body.quat, dtype=float))
            body.pos = np.asarray(body.pos, dtype=float) + shift
            body.quat = quat
            joint.ref = angle


def _count_controls_from(spec: mujoco.MjSpec, printed: mujoco.MjModel, trim: np.ndarray) -> np.ndarray:
    """Cylinder controls relative to ``trim`` (m, per actuator); returns the trim exactly as the file prints it."""
    for a, act in enumerate(spec.actuators):
        act.biasprm[0] = act.biasprm[0] + act.gainprm[0] * trim[a]
    shifted = _compiled(spec)
    # the printed bias (6 digits) fixes the trim the file holds at ctrl = 0: (b0' - b0) / k, as printed
    held = (shifted.actuator_biasprm[:, 0] - printed.actuator_biasprm[:, 0]) / printed.actuator_gainprm[:, 0]
    for a, act in enumerate(spec.actuators):
        act.ctrlrange = printed.actuator_ctrlrange[a] - held[a]
    return held


def _rest_pose(model: mujoco.MjModel, qpos: np.ndarray, tol_n: float = 1e-6) -> np.ndarray:
    """The static equilibrium at ctrl = act = 0 nearest ``qpos`` (Newton on the generalised forces, central
    differences: the file's 6-digit bias holds the trim only to ~1e-5 m, which moves the pose by ~1e-5 rad)."""
    d = mujoco.MjData(model)
    q = qpos.copy()

    def force(x):
        d.qpos[:] = x
        mujoco.mj_forward(model, d)
        return d.qfrc_passive + d.qfrc_actuator - d.qfrc_bias

    for _ in range(20):
        f = force(q)
        if np.abs(f).max() < tol_n:
            break
        h = 1e-7
        K = np.array([(force(q + h * e) - force(q - h * e)) / (2 * h) for e in np.eye(model.nv)]).T
        q = q - np.linalg.solve(K, f)
    return q


def model_xml(boom: Boom) -> str:
    """The MJCF text checked in as models/<name>.xml, with a keyframe per named configuration (static equilibrium),
    at rest in the default configuration without one (module doc: joint refs, controls counted from the trim)."""
    spec = build_spec(boom)
    # Equilibria of the model as the file prints it (6 significant digits), so each keyframe is exact for the file.
    printed = _compiled(spec)
    gains, biases = printed.actuator_gainprm.copy(), printed.actuator_biasprm.copy()
    physics = BoomPhysics(boom, model=printed)
    printed.actuator_gainprm[:], printed.actuator_biasprm[:] = gains, biases
    states = {}
    for name in boom.configurations:
        physics.set_configuration(name, pose_stiffness=False)  # keep the file's (default configuration's) gains
        d = physics.data
        states[name] = (d.qpos.copy(), d.ctrl.copy(), d.act.copy())
    header = (
        f"<!-- Generated by `boompump generate` from {boom.name}.toml: do not edit by hand; edit the boom file and\n"
        f"     regenerate. Keyframes are the static equilibria of the named configurations (load one in the viewer). -->\n"
    )
    if boom.default_config not in states:
        for name, (qpos, ctrl, act) in states.items():
            spec.add_key(name=name, qpos=qpos.tolist(), ctrl=ctrl.tolist(), act=act.tolist())
        return header + spec.to_xml()
    qpos_default, trim, _ = states[boom.default_config]
    held = _count_controls_from(spec, printed, trim)
    qpos0 = _rest_pose(_compiled(spec), qpos_default)
    _rest_joints_at(spec, printed, qpos0)
    stateful = printed.actuator_actnum > 0  # the cylinders' valve states (a spatial boom's slew servo has none)
    for name, (qpos, ctrl, act) in states.items():
        spec.add_key(name=name, qpos=qpos.tolist(), ctrl=(ctrl - held).tolist(), act=(act - held[stateful]).tolist())
    header += (
        f"<!-- At rest without a keyframe: the cylinders' ctrl/act are stroke commands minus the\n"
        f"     {boom.default_config} trim ({', '.join(f'{s:.6g}' for s in held)} m), so ctrl = 0 holds that pose,\n"
        f"     and qpos0 (the joints' ref) is its rest pose. The simulations build their own model (absolute\n"
        f"     strokes). -->\n"
    )
    return header + spec.to_xml()


def _look_at(pos, target) -> str:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target`` with the world z up."""
    forward = np.asarray(target, dtype=float) - np.asarray(pos, dtype=float)
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return " ".join(f"{v:.4g}" for v in (*x, *y))


def scene_xml(boom: Boom, model_file: str | None = None) -> str:
    """models/scene.xml: includes the boom's MJCF (``model_file``, default ``<name>.xml``) and adds the viewer's
    surroundings: a wide floor just under the site's ground, a fill light, the default view and two cameras."""
    model_file = model_file or f"{boom.name}.xml"
    reach = sum(link.length_m for link in boom.links)
    h = boom.base_height_m
    mid = (0.45 * reach, 0.0, h + 0.15 * reach)
    overview = (0.45 * reach, -1.5 * reach, h + 0.5 * reach)
    operator = (-0.3 * reach, -0.45 * reach, 1.8)  # a person standing in front of the truck
    pos = lambda p: " ".join(f"{v:.4g}" for v in p)  # noqa: E731
    return f"""<!-- Generated by `boompump generate` beside {model_file}: do not edit by hand. The viewer scene of the
     {boom.name} boom (MuJoCo Menagerie layout): python -m mujoco.viewer --mjcf=models/scene.xml
     It opens at rest in the {boom.default_config or "default"} configuration (see {model_file}); keyframes load the
     configurations' equilibria. -->
<mujoco model="{boom.name} scene">
  <include file="{model_file}"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <rgba haze="0.75 0.82 0.9 1"/>
    <global azimuth="100" elevation="-12"/>
    <map znear="0.05" zfar="400"/>
  </visual>

  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.46 0.5 0.42" rgb2="0.43 0.47 0.4" width="512"
             height="512" mark="edge" markrgb="0.5 0.54 0.46"/>
    <material name="floor" texture="floor" texrepeat="40 40" reflectance="0"/>
  </asset>

  <worldbody>
    <geom name="floor" class="visual" type="plane" size="0 0 0.05" pos="0 0 -0.02" material="floor" rgba="1 1 1 1"/>
    <light name="fill" type="directional" pos="{pos((mid[0], 40.0, 50.0))}" dir="0 -0.6 -0.8"
           diffuse="0.25 0.25 0.25" specular="0 0 0" castshadow="false"/>
    <camera name="overview" pos="{pos(overview)}" xyaxes="{_look_at(overview, mid)}" fovy="45"/>
    <camera name="operator" pos="{pos(operator)}" xyaxes="{_look_at(operator, mid)}" fovy="60"/>
  </worldbody>
</mujoco>
"""
