"""Inverse kinematics of the deflected planar boom: the five main joint angles that put the tip on a target.

The tip is the end hose's outlet (site ``hose_outlet``) when the boom file has a ``[hose]``, else the link-5 tip
(site ``link5_tip``). World coordinates (x horizontal from the turret axis, z up from the ground), metres.

Redundancy (two task coordinates, five joints) is resolved by a posture preference, an explicit quadratic cost
``½ Σ w_i (q_i − r_i)²`` minimised under the tip equality and the limits (`Posture`):

* ``near:<config>`` (e.g. ``near:long-span``): r = the named configuration's angles, w = 1;
* ``minimum-motion``: r = the previous pose (the start of a move, or the previous point of a path), w = 1;
* ``link1-still``: joint 0 held at the previous pose's angle (a hard bound), the rest as minimum-motion;
* ``flow-weighted``: r = the previous pose, w_i = 1/θ̇_max,i² (rad/s): minimum motion measured in each joint's own
  top speed, θ̇_max = the cylinder's stroke-rate limit at full usable flow (the slower direction, at the pose's
  pressures: `stroke_rate_limits_m_s`) over dstroke/dθ, at the previous pose; the slow base cylinder
  (long-span: 2.8 deg/s against link 5's 130) then moves least.

Limits (`MotionLimits`): each joint within its boom-file range less a margin, each cylinder's geometric stroke
within 0..stroke less a margin (the stroke is monotone in the joint angle, so both are bounds on the angle), every
link tip and the tip itself at least ``min_clearance_m`` above the ground in the *deflected* pose, and the static
holding force within the cylinder's push/pull limits (`BoomPhysics.set_configuration` refuses otherwise). The
cylinder speed (valve flow) limit belongs to a move's time law: `trajectory.check_speed`.

Sag compensation: the rigid problem (links straight, elastic hinges at zero; MuJoCo's kinematics of the same
model) is solved for the target minus the tip's static deflection; the deflection is then taken from the MuJoCo
static equilibrium under gravity at that pose (`BoomPhysics.set_configuration`: elastic hinges, oil columns and
trimmed stroke commands) and the rigid problem is solved again, until the deflected tip is within ``tol_m`` of the
target (the deflection, 1.2 m at the long-span tip, varies slowly with the pose: 2-4 passes).

Unreachable targets raise one `InputError` line saying why (out of reach, below the clearance, or no pose within
the limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from boompump.boom import cylinders
from boompump.boom.boomfile import Boom
from boompump.boom.physics import BoomPhysics
from boompump.errors import InputError

POSTURE_KINDS = ("near", "minimum-motion", "link1-still", "flow-weighted")


@dataclass(frozen=True)
class Posture:
    """How the redundancy is resolved (module doc): ``kind`` in `POSTURE_KINDS`, ``config`` for ``near``."""

    kind: str = "minimum-motion"
    config: str | None = None

    def __str__(self) -> str:
        return f"near:{self.config}" if self.kind == "near" else self.kind


def parse_posture(text: str, boom: Boom, option: str = "--posture") -> Posture:
    """``near:<config>``, ``minimum-motion``, ``link1-still`` or ``flow-weighted``; one `InputError` line otherwise."""
    text = str(text).strip()
    if text.startswith("near:"):
        name = text[5:]
        if name not in boom.configurations:
            raise InputError(f"{option}: unknown configuration {name!r} in near:<config>; known: "
                             f"{', '.join(sorted(boom.configurations))}")
        return Posture("near", name)
    if text in ("minimum-motion", "link1-still", "flow-weighted"):
        return Posture(text)
    raise InputError(f"{option}: must be near:<configuration> (e.g. near:long-span), minimum-motion, link1-still or "
                     f"flow-weighted, "
                     f"got {text!r}")


@dataclass(frozen=True)
class MotionLimits:
    """Limits a move must respect.

    ``angle_margin_rad``: kept inside each joint's range (rad); ``stroke_margin_m``: kept inside each cylinder's
    stroke (m, geometric; the trimmed command adds the oil's compression, a few mm); ``min_clearance_m``: every link
    tip and the tip above the ground (m, deflected); ``valve_flow_m3_s``: the flow a cylinder's valve may pass
    (m³/s; None: each cylinder's rated flow, ``valve_rated_flow_m3_s``, 150 l/min at its rated 35 bar drop: a
    conservative bound, the valve passes more at the 100+ bar drops of a loaded boom).
    """

    angle_margin_rad: float = math.radians(0.5)
    stroke_margin_m: float = 0.01
    min_clearance_m: float = 1.0
    valve_flow_m3_s: float | None = None
    usable_flow_share: float = 0.8


@dataclass(frozen=True)
class Pose:
    """A solved pose: joint angles (rad), trimmed stroke commands (m), the deflected tip and the rigid tip (m)."""

    angles_rad: np.ndarray
    commands_m: np.ndarray
    tip_m: np.ndarray
    rigid_tip_m: np.ndarray
    points_m: np.ndarray  # deflected (x, z) of every link tip and the tip, m

    @property
    def deflection_m(self) -> np.ndarray:
        return self.tip_m - self.rigid_tip_m


class BoomKinematics:
    """Rigid and deflected kinematics of a planar boom, its limits as angle bounds, and the IK (module doc)."""

    def __init__(self, boom: Boom, limits: MotionLimits = MotionLimits()):
        if not boom.planar:
            raise InputError("tip moves: only on a planar boom so far (the spatial boom's slew is not in the IK)")
        self.boom, self.limits = boom, limits
        self.physics = BoomPhysics(boom)  # the scratch model of the static equilibria
        m = self.physics.model
        self._m, self._d = m, mujoco.MjData(m)
        self._main_qpos = np.array([m.jnt_qposadr[m.dof_jntid[d]] for d in self.physics.main_dofs])
        hose_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "hose_outlet")
        self.tip_name = "hose_outlet" if hose_site >= 0 else f"{boom.links[-1].name}_tip"
        self._tip = hose_site if hose_site >= 0 else self.physics.tip_site(boom.n_links)
        self._sites = [self.physics.tip_site(i + 1) for i in range(boom.n_links)] + [self._tip]
        self._hose_qpos = None
        if boom.hose is not None:
            first = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "hose_flex00")
            self._hose_qpos = m.jnt_qposadr[first] + np.arange(boom.hose.n_links)
        self.cylinder_joints = self.physics.cylinder_joints
        self.bounds_rad = self._bounds()
        self._pivot = None

    # -------------------------------------------------------------------------------- limits
    def _bounds(self) -> np.ndarray:
        """(n, 2) angle bounds (rad): the joint range less the margin, intersected with the stroke range's."""
        lim = self.limits
        out = np.zeros((self.boom.n_links, 2))
        for j, joint in enumerate(self.boom.joints):
            lo, hi = joint.limits_rad
            lo, hi = lo + lim.angle_margin_rad, hi - lim.angle_margin_rad
            cyl = joint.cylinder
            if cyl is not None:
                a = sorted(cylinders.angle_for_stroke_rad(cyl, s, joint.limits_rad)
                           for s in (lim.stroke_margin_m, cyl.stroke_m - lim.stroke_margin_m))
                lo, hi = max(lo, a[0]), min(hi, a[1])
            out[j] = lo, hi
        return out

    def check_pose(self, pose: Pose, label: str) -> None:
        """One `InputError` line if a solved pose breaks a limit (angles, strokes, deflected clearance)."""
        q = pose.angles_rad
        for j, (lo, hi) in enumerate(self.bounds_rad):
            if not lo - 1e-9 <= q[j] <= hi + 1e-9:
                raise InputError(f"{label}: joint{j} would need {math.degrees(q[j]):.1f} deg, outside its usable "
                                 f"range {math.degrees(lo):.1f}..{math.degrees(hi):.1f} deg (joint and stroke limits)")
        low = float(pose.points_m[:, 1].min())
        if low < self.limits.min_clearance_m - 1e-3:
            raise InputError(f"{label}: the boom would come {low:.2f} m above the ground, below the minimum "
                             f"clearance {self.limits.min_clearance_m:g} m")

    # -------------------------------------------------------------------------------- kinematics
    def rigid_points(self, q) -> np.ndarray:
        """World (x, z) of every link tip and the tip with the links straight at joint angles ``q`` (rad), m."""
        d = self._d
        d.qpos[:] = 0.0
        d.qpos[self._main_qpos] = q
        if self._hose_qpos is not None:
            from boompump.boom.hose import hanging_hinge_angles

            d.qpos[self._hose_qpos] = hanging_hinge_angles(self.boom, q)
        mujoco.mj_kinematics(self._m, d)
        return d.site_xpos[self._sites][:, [0, 2]].copy()

    def rigid_tip(self, q) -> np.ndarray:
        return self.rigid_points(q)[-1]

    def deflected(self, q) -> Pose:
        """The static equilibrium at joint angles ``q`` (rad): `Pose` (raises `InputError` if it cannot be held)."""
        p = self.physics
        p.set_configuration(angles_rad=np.asarray(q, dtype=float))
        pts = p.data.site_xpos[self._sites][:, [0, 2]].copy()
        return Pose(np.asarray(q, dtype=float).copy(), p.data.ctrl[p.actuators].copy(), pts[-1].copy(),
                    self.rigid_tip(q), pts)

    @property
    def pivot_m(self) -> np.ndarray:
        """World (x, z) of the joint-0 pivot, m."""
        if self._pivot is None:
            m, d = self._m, self._d
            d.qpos[:] = 0.0
            mujoco.mj_kinematics(m, d)
            body = m.jnt_bodyid[m.dof_jntid[self.physics.main_dofs[0]]]
            self._pivot = (d.xpos[body] + d.xmat[body].reshape(3, 3) @ m.jnt_pos[m.dof_jntid[self.physics.main_dofs[0]]])[[0, 2]]
        return self._pivot

    # -------------------------------------------------------------------------------- IK
    def _rigid_solve(self, aim, dz_points, ref, weights, bounds, q0):
        """Minimise the posture cost with the rigid tip on ``aim`` (m) and the deflected clearance: (q, ok)."""
        from scipy.optimize import minimize

        clearance = self.limits.min_clearance_m

        def cost(q):
            e = q - ref
            return 0.5 * float(np.dot(weights * e, e))

        def grad(q):
            return weights * (q - ref)

        cons = ({"type": "eq", "fun": lambda q: (self.rigid_tip(q) - aim)},
                {"type": "ineq", "fun": lambda q: self.rigid_points(q)[:, 1] + dz_points - clearance})
        q0 = np.clip(q0, bounds[:, 0], bounds[:, 1])
        res = minimize(cost, q0, jac=grad, bounds=bounds, constraints=cons, method="SLSQP",
                       options={"maxiter": 200, "ftol": 1e-12})
        q = np.clip(res.x, bounds[:, 0], bounds[:, 1])
        ok = (np.max(np.abs(self.rigid_tip(q) - aim)) < 1e-5
              and (self.rigid_points(q)[:, 1] + dz_points - clearance).min() > -1e-6)
        return q, ok

    def _preference(self, posture: Posture, previous):
        n = self.boom.n_links
        bounds = self.bounds_rad.copy()
        if posture.kind == "near":
            ref = np.asarray(self.boom.configurations[posture.config], dtype=float)
        else:
            ref = np.asarray(previous, dtype=float)
        if posture.kind == "link1-still":
            bounds[0] = previous[0], previous[0]
        if posture.kind == "flow-weighted":
            rate = self.joint_rate_limits_rad_s(previous)
            return ref, 1.0 / rate**2 / np.mean(1.0 / rate**2), bounds
        return ref, np.ones(n), bounds

    def joint_rate_limits_rad_s(self, q) -> np.ndarray:
        """Each main joint's top speed at the pose ``q`` (rad/s): its cylinder's stroke-rate limit at the usable flow
        (the slower of extending and retracting, `trajectory.stroke_rate_limits_m_s`) over |dstroke/dθ|."""
        q = np.asarray(q, dtype=float)
        ext, ret = stroke_rate_limits_m_s(self.boom, self.limits, q[None, :])
        out = np.zeros(len(q))
        for k, j in enumerate(self.cylinder_joints):
            cyl = self.boom.joints[j].cylinder
            ds = (float(cylinders.stroke_m(cyl, q[j] + 1e-6)) - float(cylinders.stroke_m(cyl, q[j] - 1e-6))) / 2e-6
            out[j] = min(ext[0, k], ret[0, k]) / max(abs(ds), 1e-9)
        return out

    def solve(self, target_m, posture: Posture, previous_rad, label: str = "to_m", tol_m: float = 2e-3,
              starts=None, deflection=None, best_of_starts: bool = False) -> Pose:
        """The deflected pose whose tip is within ``tol_m`` of ``target_m`` (x, z, m), by the posture preference
        (``previous_rad``: the pose the move starts from, rad). ``starts``: initial guesses (default: the previous
        pose, the preference's reference and the named configurations). ``deflection``: a starting guess of the
        (tip, points-z) deflection, m. ``best_of_starts``: with ``starts`` given, the least-cost solution over all of
        them rather than the first that solves (a path's continuity). Raises one `InputError` line (named ``label``)
        if no pose reaches it."""
        target = np.asarray(target_m, dtype=float)
        previous = np.asarray(previous_rad, dtype=float)
        ref, w, bounds = self._preference(posture, previous)
        self._check_reach(target, label)
        path = starts is not None and not best_of_starts
        bend = np.array([1.0] + [-1.0] * (len(previous) - 1))
        nudged = [previous + s * 0.01 * bend for s in (1, -1)]  # off a straight boom's singularity
        if starts is None:
            # the boom stretched towards the target, bent a little either way (a far target lies near that)
            aim = np.zeros(len(previous))
            aim[0] = math.atan2(target[1] - self.pivot_m[1], target[0] - self.pivot_m[0])
            starts = [previous, ref] + nudged + [np.asarray(v, dtype=float) for v in self.boom.configurations.values()] \
                + [aim + s * 0.05 * bend for s in (1, -1)]
        if deflection is None:
            base = self.deflected(previous)
            d_tip, dz = base.deflection_m, base.points_m[:, 1] - self.rigid_points(previous)[:, 1]
        else:
            d_tip, dz = deflection
        best = self._best(target - d_tip, dz, ref, w, bounds, starts, previous, path)
        if best is None and path:  # e.g. a warm start on the straight boom's singularity: nudge it, then widen
            best = self._best(target - d_tip, dz, ref, w, bounds, nudged + [ref] + [
                np.asarray(v, dtype=float) for v in self.boom.configurations.values()], previous, path)
        if best is None:
            raise InputError(f"{label}: no pose within the joint and stroke limits and the {self.limits.min_clearance_m:g} m "
                             f"ground clearance puts the {self.tip_name} at ({target[0]:.2f}, {target[1]:.2f}) m")
        q = best[0]
        for _ in range(8):
            try:
                pose = self.deflected(q)
            except InputError as exc:
                raise InputError(f"{label}: the pose reaching ({target[0]:.2f}, {target[1]:.2f}) m cannot be held: "
                                 f"{exc}") from None
            if np.max(np.abs(pose.tip_m - target)) < tol_m and pose.points_m[:, 1].min() >= self.limits.min_clearance_m - 1e-3:
                return pose
            d_tip = pose.deflection_m
            dz = pose.points_m[:, 1] - self.rigid_points(q)[:, 1]
            q, ok = self._rigid_solve(target - d_tip, dz, ref, w, bounds, q)
            if not ok:
                break
        raise InputError(f"{label}: no pose within the limits holds the deflected {self.tip_name} at "
                         f"({target[0]:.2f}, {target[1]:.2f}) m (sag compensation did not converge)")

    def _best(self, aim, dz, ref, w, bounds, starts, previous, path: bool):
        """The best rigid solution over the initial guesses: least posture cost, or on a path (continuity) the
        first guess that solves it."""
        best = None
        for q0 in starts:
            q, ok = self._rigid_solve(aim, dz, ref, w, bounds, q0)
            if not ok:
                continue
            c = float(np.dot(w * (q - ref), q - ref))
            if best is None or c < best[1] - 1e-12:
                best = (q, c)
            if path:
                break
        return best

    def _check_reach(self, target, label: str) -> None:
        clearance = self.limits.min_clearance_m
        if not np.isfinite(target).all():
            raise InputError(f"{label}: must be finite metres, got {target.tolist()}")
        if target[1] < clearance:
            raise InputError(f"{label}: z = {target[1]:.2f} m is below the minimum ground clearance {clearance:g} m")
        reach = sum(l.length_m for l in self.boom.links) + (0.0 if self.boom.hose is None else
                                                            self.boom.hose.length_m + 1.0)
        r = float(np.hypot(*(target - self.pivot_m)))
        if r > reach:
            raise InputError(f"{label}: ({target[0]:.2f}, {target[1]:.2f}) m is {r:.2f} m from the joint-0 pivot, "
                             f"beyond the boom's reach ({reach:.2f} m)")


def stroke_rate_limits_m_s(boom, limits: MotionLimits, angles_rad) -> tuple[np.ndarray, np.ndarray]:
    """(extend, retract) stroke-rate limits (m/s, (len(angles), n_cyl)) of each cylinder at the poses ``angles_rad``:
    the flow the valve passes at full spool into the filling chamber, Q_r √((p_s − p_in)/Δp_r) (the law of
    `boompump.boom.valves`), times ``limits.usable_flow_share``, over the piston (extend) or annulus (retract) area.
    p_in is the piston chamber's static pressure (the holding force plus the rod side's back pressure over the
    piston area; `statics.cylinder_forces_n`) when extending, the rod side's back pressure when retracting. With
    ``limits.valve_flow_m3_s`` set, that flow instead, at any pressure."""
    from boompump.boom.statics import cylinder_forces_n

    joints = [j for j, jt in enumerate(boom.joints) if jt.cylinder is not None]
    cyls = [boom.joints[j].cylinder for j in joints]
    ap = np.array([c.piston_area_m2 for c in cyls])
    aa = np.array([c.annulus_area_m2 for c in cyls])
    qr = np.array([c.valve_rated_flow_m3_s for c in cyls])
    angles = np.atleast_2d(angles_rad)
    if limits.valve_flow_m3_s is not None:
        q = np.full((len(angles), len(cyls)), limits.valve_flow_m3_s)
        return q / ap, q / aa
    hyd = boom.hydraulics
    back = hyd.rod_back_pressure_pa
    force = np.array([cylinder_forces_n(boom, a)[joints] for a in angles])
    p_piston = np.maximum((force + back * aa) / ap, back)
    dp_ext = np.maximum(hyd.supply_pressure_pa - p_piston, 0.05 * hyd.valve_rated_pressure_drop_pa)
    dp_ret = max(hyd.supply_pressure_pa - back, 0.05 * hyd.valve_rated_pressure_drop_pa)
    share = limits.usable_flow_share
    ext = share * qr * np.sqrt(dp_ext / hyd.valve_rated_pressure_drop_pa) / ap
    ret = share * qr * np.sqrt(dp_ret / hyd.valve_rated_pressure_drop_pa) / aa * np.ones_like(ext)
    return ext, ret


@dataclass(frozen=True)
class PathPlan:
    """A straight tip line solved at ``sigma`` (0..1 along it): joint angles (n, 5) rad, trimmed commands (n, 5) m,
    deflected tips (n, 2) m, and every point's deflected lowest height (n,) m."""

    sigma: np.ndarray
    angles_rad: np.ndarray
    commands_m: np.ndarray
    tips_m: np.ndarray
    lowest_m: np.ndarray
    start_m: np.ndarray
    end_m: np.ndarray
    posture: Posture


STRETCHED_RATIO = 0.02  # the tip Jacobian's singular values this far apart: the stretched, singular boom


def stretched(kin: "BoomKinematics", q) -> bool:
    """Whether the pose ``q`` (rad) is the stretched boom: every link in line, its rigid tip Jacobian (2 × 5) of rank
    one (the smaller singular value under `STRETCHED_RATIO` of the larger; long-span and high-reach): the tip cannot
    move along the boom there, and a line leaving it bends the joints as the square root of the way along it."""
    q = np.asarray(q, dtype=float)
    J = np.array([(kin.rigid_tip(q + 1e-6 * e) - kin.rigid_tip(q - 1e-6 * e)) / 2e-6 for e in np.eye(len(q))]).T
    sv = np.linalg.svd(J, compute_uv=False)
    return bool(sv[1] < STRETCHED_RATIO * sv[0])


def plan_line(kin: BoomKinematics, start_rad, end_m, posture: Posture, points: int = 31,
              label: str = "to_m") -> PathPlan:
    """Solve the straight tip line from the deflected tip of the pose ``start_rad`` (rad) to ``end_m`` (x, z, m) at
    ``points`` equally spaced points, each warm-started from the previous one (the same branch all along: no joint
    jump). The end is checked first, so an unreachable target is refused before any path work."""
    start_rad = np.asarray(start_rad, dtype=float)
    first = kin.deflected(start_rad)
    end = np.asarray(end_m, dtype=float)
    kin.solve(end, posture, start_rad, label)  # refuses an unreachable target with its reason
    sigma = np.linspace(0.0, 1.0, points)
    q = np.zeros((points, kin.boom.n_links))
    u = np.zeros((points, len(kin.cylinder_joints)))
    tips = np.zeros((points, 2))
    low = np.zeros(points)
    q[0], u[0], tips[0], low[0] = first.angles_rad, first.commands_m, first.tip_m, first.points_m[:, 1].min()
    prev, prev_pose = start_rad, first
    # Off the stretched boom (`stretched`: a singular start) a warm start on it leaves SLSQP a rank-one constraint
    # gradient, and the first point's solution then depended on round-off (high-reach -5 m: 0.59 deg on joint 1
    # between one and two BLAS threads, a kink in the path): there the first point takes the least-cost solution
    # from the start nudged both ways as well (`BoomKinematics.solve`, best_of_starts).
    singular = stretched(kin, start_rad)
    bend = np.array([1.0] + [-1.0] * (len(start_rad) - 1))
    for i in range(1, points):
        target = first.tip_m + sigma[i] * (end - first.tip_m)
        defl = (prev_pose.deflection_m, prev_pose.points_m[:, 1] - kin.rigid_points(prev)[:, 1])
        starts = [prev] + ([prev + s * 0.01 * bend for s in (1, -1)] if singular and i == 1 else [])
        pose = kin.solve(target, posture, prev if posture.kind != "near" else start_rad, f"{label} (path at "
                         f"{100 * sigma[i]:.0f} %)", starts=starts, deflection=defl, best_of_starts=len(starts) > 1)
        if posture.kind == "link1-still":
            pass  # joint 0 fixed at the start pose by the bound (prev carries it)
        q[i], u[i], tips[i], low[i] = pose.angles_rad, pose.commands_m, pose.tip_m, pose.points_m[:, 1].min()
        prev, prev_pose = pose.angles_rad, pose
    return PathPlan(sigma, q, u, tips, low, first.tip_m.copy(), end, posture)
