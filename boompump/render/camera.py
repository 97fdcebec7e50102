"""The clip's oblique 3-D camera for a spatial boom: framed once so the whole boom stays in view through a scenario's
slew (issue 16, "clips").

A spatial boom's MJCF has the world camera ``oblique`` (`boompump.boom.mjcf.OBLIQUE_AZIMUTH_DEG` and
`OBLIQUE_ELEVATION_DEG`: behind the truck on its left and above, aimed at the unslewed boom). A clip re-frames it in
its render copy of the model before the first frame (`frame_oblique`), from the geometry only:

* what must stay in view: the corners of every geom's bounding box (MuJoCo's ``geom_aabb``, in its own frame) at the
  start pose; those of the turret and everything it carries turned about the slew axis to every slew angle the
  scenario commands (sampled at most 5 degrees apart between the lowest and the highest), each grown by an allowance
  for the boom's deflection (`DEFLECTION_ALLOWANCE` of the reach) and the truck's fixed;
* the view direction: the model camera's, turned about the vertical by the middle of the slewed range (the camera
  keeps its azimuth relative to the boom's mean heading);
* the target and the distance: the smallest distance at which every point, as a sphere of its allowance, lies within
  `FILL` of the picture's half-width and half-height (perspective, vertical field of view ``fovy`` and the clip's
  aspect), the target moved in the picture's plane until the boom's projected extent is centred (a few passes).

The camera stays fixed during the clip (the boom swings and slews in a still picture, so its vibration shows);
with a large ``magnify`` the magnified deflection may exceed the allowance and leave the picture.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

OBLIQUE = "oblique"
FILL = 0.9  # the boom's projected extent within this fraction of the picture's half-width and half-height
DEFLECTION_ALLOWANCE = 0.05  # of the reach: the boom's swing about its rigid pose that stays in view
_MAX_STEP_RAD = math.radians(5.0)


def default_camera(model: mujoco.MjModel) -> str:
    """The clip's camera when none is asked for: ``oblique`` where the model has it (a spatial boom), else ``side``."""
    return OBLIQUE if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, OBLIQUE) >= 0 else "side"


def _subtree(model: mujoco.MjModel, root: int) -> np.ndarray:
    """Whether each body is ``root`` or a descendant of it."""
    inside = np.zeros(model.nbody, dtype=bool)
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = model.body_parentid[a]
        inside[b] = a == root and root >= 0
    return inside


def geom_corners(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World corners (n_geoms x 8, 3) of every geom's bounding box (planes and zero-size geoms left out), and each
    corner's body (the geom's)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    pts, bodies = [], []
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE or model.geom_rbound[g] <= 0.0:
            continue
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        local = centre + signs * half
        pts.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
        bodies.append(np.full(8, model.geom_bodyid[g]))
    return np.vstack(pts), np.concatenate(bodies)


def slew_range_rad(sim) -> tuple[float, float]:
    """The lowest and highest slew angle command of the co-simulation's scenario (its start angle without slews)."""
    physics = sim.physics
    if physics.slew_actuator < 0:
        return 0.0, 0.0
    start = physics.slew_angle_rad()
    if sim.slews is None:
        return start, start
    t = np.linspace(0.0, sim.scenario.duration_s, max(int(sim.scenario.duration_s / 0.05), 2))
    u = np.array([sim.slews.command_at(x) for x in t])
    return float(min(start, u.min())), float(max(start, u.max()))


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def points_to_frame(model, data, slew_rad: float, slew_range: tuple[float, float], reach_m: float):
    """What `frame_oblique` keeps in view: points (n, 3) and their allowances (n,), m."""
    corners, bodies = geom_corners(model, data)
    turret = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "turret")
    moving = _subtree(model, turret)[bodies]
    fixed, carried = corners[~moving], corners[moving]
    pivot = data.xpos[turret]
    lo, hi = slew_range
    n = max(int(math.ceil((hi - lo) / _MAX_STEP_RAD)) + 1, 2 if hi > lo else 1)
    turned = [pivot + (carried - pivot) @ _rot_z(a - slew_rad).T for a in np.linspace(lo, hi, n)]
    pts = np.vstack([fixed, *turned])
    allowance = np.concatenate([np.zeros(len(fixed)), np.full(len(carried) * n, DEFLECTION_ALLOWANCE * reach_m)])
    return pts, allowance


def fit_view(points: np.ndarray, radii: np.ndarray, forward: np.ndarray, fovy_deg: float, aspect: float,
             fill: float = FILL, passes: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) and rotation matrix (3, 3; columns the camera's x, y, z: right, up, backwards) of a camera
    looking along ``forward`` (world z up) that keeps every sphere (``points``, ``radii``) within ``fill`` of the
    picture's half-extents, its projection centred."""
    f = np.asarray(forward, dtype=float) / np.linalg.norm(forward)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    ty = math.tan(math.radians(fovy_deg) / 2.0)
    tx = ty * aspect
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    for _ in range(passes):
        rel = points - target
        u, v, w = rel @ x, rel @ y, rel @ f
        distance = float(np.max(np.maximum((np.abs(u) + radii) / (fill * tx), (np.abs(v) + radii) / (fill * ty))
                                - w + radii))
        depth = distance + w
        pu, pv = u / depth, v / depth  # tangents of the angles off the picture's centre
        du = 0.5 * (np.max(pu + radii / depth) + np.min(pu - radii / depth))
        dv = 0.5 * (np.max(pv + radii / depth) + np.min(pv - radii / depth))
        target = target + distance * (du * x + dv * y)
    rel = points - target
    u, v, w = rel @ x, rel @ y, rel @ f
    distance = float(np.max(np.maximum((np.abs(u) + radii) / (fill * tx), (np.abs(v) + radii) / (fill * ty))
                            - w + radii))
    return target - distance * f, np.column_stack([x, y, -f])


def frame_oblique(model: mujoco.MjModel, data: mujoco.MjData, sim, aspect: float) -> None:
    """Re-aim ``model``'s ``oblique`` camera (a render copy's; ``data`` at the start pose, kinematics done) so the
    whole boom stays in view through ``sim``'s scenario (the module doc)."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, OBLIQUE)
    lo, hi = slew_range_rad(sim)
    reach = sum(link.length_m for link in sim.boom.links)
    pts, radii = points_to_frame(model, data, sim.physics.slew_angle_rad(), (lo, hi), reach)
    rot0 = np.zeros(9)
    mujoco.mju_quat2Mat(rot0, model.cam_quat[cam])
    forward = _rot_z(0.5 * (lo + hi)) @ -rot0.reshape(3, 3)[:, 2]  # the model camera looks along its -z
    pos, rot = fit_view(pts, radii, forward, float(model.cam_fovy[cam]), aspect)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    model.cam_pos[cam] = pos
    model.cam_quat[cam] = quat


def project(model: mujoco.MjModel, data: mujoco.MjData, camera: int, points: np.ndarray, width: int,
            height: int) -> np.ndarray:
    """Pixel coordinates (n, 2: column from the left, row from the top) of world points in a fixed camera's picture
    (after the kinematics: ``data.cam_xpos``, ``cam_xmat``)."""
    rot = data.cam_xmat[camera].reshape(3, 3)
    rel = (points - data.cam_xpos[camera]) @ rot  # camera frame: x right, y up, z backwards
    ty = math.tan(math.radians(model.cam_fovy[camera]) / 2.0)
    tx = ty * width / height
    depth = -rel[:, 2]
    col = 0.5 * width * (1.0 + rel[:, 0] / (depth * tx))
    row = 0.5 * height * (1.0 - rel[:, 1] / (depth * ty))
    return np.column_stack([col, row])
