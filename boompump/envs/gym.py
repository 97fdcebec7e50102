"""Gymnasium environments of the boom tasks: a native ``gymnasium.Env`` over the dm_control environment.

Importing this module registers (Gymnasium >= 1.0 has no plugin entry points, so registration is on import)::

    boompump/DampLongSpan-v0     the dm_control task ``damp_long_span`` (`boompump.envs.boom.DampLongSpan`)
    boompump/MoveAndSettle-v0    the dm_control task ``move_and_settle`` (`boompump.envs.boom.MoveAndSettle`)
    boompump/PlaceTip-v0         the dm_control task ``place_tip`` (`boompump.envs.place_tip.PlaceTip`; action
                                 bound 0.25 m, and the observation ends with ``tip_position_x/z`` and
                                 ``target_x/z``, m, scale 40 m: 23 entries)
    boompump/DampSlew-v0         the dm_control task ``damp_slew`` on boom40-spatial (`boompump.envs.damp_slew`;
                                 in `SPATIAL_IDS`): action ``Box(-2°, 2°, (1,))``, the slew correction in rad; the
                                 observation ends with ``slew_angle``, ``operator_slew_command`` (rad, scale 1),
                                 ``tip3_lateral_acceleration``, ``tip5_lateral_acceleration`` (m/s², scale 1) and
                                 ``tip5_lateral_position`` (m, scale 1 m, the reward's margin): 24 entries

>>> import gymnasium as gym
>>> env = gym.make("boompump.envs.gym:boompump/DampLongSpan-v0", normalize_observations=True)  # imports, then makes
>>> obs, info = env.reset(seed=0)

(or ``import boompump.envs.gym`` first and ``gym.make("boompump/DampLongSpan-v0")``). Keyword arguments of
``gym.make`` other than those of `BoomEnv` (``time_limit``, ``control_timestep``, ``pump_frequency_hz``,
``action_bound_m``, ``boom``, ...) go to the task's factory (`boompump.envs.load`).

Spaces (of the planar tasks in `IDS`; `SPATIAL_IDS` lists those on a spatial boom, with their own action)
    * Action: ``Box(-action_bound_m, +action_bound_m, (n_cylinders,), float64)``, the dm_control action spec
      (``stroke_correction`` per cylinder, m, default bound 0.02 m), added to the operator's stroke commands.
    * Observation: ``Box(-inf, inf, (19,), float64)`` (five links, five cylinders), the dm_control observation
      dict flattened in its order; entry names in ``env.observation_names``, units in ``env.observation_units``:
      ``link1_inclination`` .. ``link5_inclination`` (rad, from horizontal), ``tip3_acceleration_x``,
      ``tip3_acceleration_z``, ``tip5_acceleration_x``, ``tip5_acceleration_z`` (m/s², in the boom's plane: world
      x-z on a planar boom; gravity removed),
      ``cylinder0_stroke`` .. ``cylinder4_stroke`` (m), ``cylinder0_force`` .. ``cylinder4_force`` (N, pushing +).
      The bounds are infinite because accelerations (and strokes pushed past the joint limits) have none.

Observation scales (``normalize_observations=True``: each entry divided by its scale, ``env.observation_scales``)
    The raw signals span six decades: a link vibrates by ~1e-3 rad, the tips accelerate by tenths of m/s², the
    cylinders stroke by up to 1.5 m and push with up to 2.8e6 N. The scales are physical, fixed per environment
    (never fitted to data, so every run and every seed sees the same transform):

    ==========================  ===============================  ==============================================
    signal                      scale                            normalised values
    ==========================  ===============================  ==============================================
    ``linkN_inclination``       1 rad                            within ±π; -0.06..0 at long span, 1.48 at
                                                                 high reach
    ``tipN_acceleration_x/z``   1 m/s² (the reward's margin)     0.1-3 pumping near resonance; tens under white-
                                                                 noise corrections (the accelerometers see the
                                                                 high modes that 50 Hz steps excite)
    ``cylinderJ_stroke``        the cylinder's full stroke, m    0 (retracted) .. 1 (extended)
    ``cylinderJ_force``         the cylinder's push limit        -(annulus/piston area) .. 1; 0.4-0.75 holding
                                ``max_force_n``, N (350 bar)     the long span
    ==========================  ===============================  ==============================================

    Scaling keeps offsets: an inclination stays the absolute angle (0-1.5 rad), whose vibration part is ~1e-3 rad;
    a policy that needs the deviation should subtract the episode's first observation (the static equilibrium).

Episodes, seeds, rendering
    ``reset(seed=s)`` reseeds the environment's ``np_random``, from which each episode draws the seed of the
    dm_control task's RandomState (the random initial velocity of the elastic hinges): the same seed gives the
    same first observation and, for the same actions, the same trajectory; ``reset()`` without a seed continues
    the sequence. An episode ends ``truncated`` at the dm_control time limit (``time_limit``, default 30 s =
    1500 steps of 0.02 s; no ``TimeLimit`` wrapper is registered) and ``terminated`` only when the physics
    diverges (``info["diverged"]`` says why; the observation is then the last finite one). Rewards are the
    dm_control task's, in [0, 1]. ``render_mode="rgb_array"``: ``render()`` returns a ``(height, width, 3)`` uint8
    frame of the model camera ``camera`` through an offscreen GL context (EGL, then OSMesa, as
    `boompump.render.clips`), 640x480 by default. The default camera is the clips': ``oblique`` on a spatial boom
    (framed, at the first frame, to keep the whole boom in view over the task's slew, as a clip frames it:
    `boompump.render.viewer.oblique_free_camera`), else ``side``.
"""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
from dm_control.rl import control
from gymnasium import spaces

from boompump.envs import load

IDS = {"boompump/DampLongSpan-v0": "damp_long_span", "boompump/MoveAndSettle-v0": "move_and_settle",
       "boompump/PlaceTip-v0": "place_tip"}  # the planar boom40's tasks (stroke corrections)
SPATIAL_IDS = {"boompump/DampSlew-v0": "damp_slew"}  # the spatial boom's (their own action)
REACH_SCALE_M = 40.0  # tip and target positions (place_tip), m: the boom's reach
ACCELERATION_SCALE_M_S2 = 1.0
INCLINATION_SCALE_RAD = 1.0
SLEW_SCALE_RAD = 1.0
LATERAL_POSITION_SCALE_M = 1.0  # the damp_slew reward's margin
#: a task's further entries (after the shared sensors): key -> (axes, unit, scale); no axes: one entry
EXTRA_ENTRIES = {"tip_position": (("x", "z"), "m", REACH_SCALE_M), "target": (("x", "z"), "m", REACH_SCALE_M),
                 "slew_angle": ((), "rad", SLEW_SCALE_RAD), "operator_slew_command": ((), "rad", SLEW_SCALE_RAD),
                 "tip3_lateral_acceleration": ((), "m/s2", ACCELERATION_SCALE_M_S2),
                 "tip5_lateral_acceleration": ((), "m/s2", ACCELERATION_SCALE_M_S2),
                 "tip5_lateral_position": ((), "m", LATERAL_POSITION_SCALE_M)}

__all__ = ["BoomEnv", "IDS", "SPATIAL_IDS", "observation_layout"]


def observation_layout(physics, extra=()) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    """Names, units and normalisation scales of the flattened observation of a boom `Physics` (module doc);
    ``extra``: the keys of a task's further entries (`EXTRA_ENTRIES`: ``place_tip``'s, ``damp_slew``'s)."""
    boom, bp = physics.boom, physics.boom_physics
    cyls = [boom.joints[j].cylinder for j in bp.cylinder_joints]
    rows = [(f"link{i + 1}_inclination", "rad", INCLINATION_SCALE_RAD) for i in range(boom.n_links)]
    rows += [(f"{tip}_acceleration_{axis}", "m/s2", ACCELERATION_SCALE_M_S2)
             for tip in ("tip3", "tip5") for axis in ("x", "z")]
    rows += [(f"cylinder{j}_stroke", "m", c.stroke_m) for j, c in zip(bp.cylinder_joints, cyls)]
    rows += [(f"cylinder{j}_force", "N", c.max_force_n) for j, c in zip(bp.cylinder_joints, cyls)]
    for key in extra:
        axes, unit, scale = EXTRA_ENTRIES[key]
        rows += [(f"{key}_{axis}", unit, scale) for axis in axes] if axes else [(key, unit, scale)]
    names, units, scales = zip(*rows)
    return tuple(names), tuple(units), np.array(scales, dtype=np.float64)


class BoomEnv(gymnasium.Env):
    """A boom task of `boompump.envs` as a Gymnasium environment (module doc: spaces, scales, seeding).

    Parameters
    ----------
    task : str
        The dm_control task: ``"damp_long_span"``, ``"move_and_settle"`` or ``"place_tip"``.
    render_mode : None or "rgb_array"
    normalize_observations : bool
        Divide each observation entry by its scale (``observation_scales``) so that all are O(1).
    width, height : int
        Frame size of ``render()``, pixels (at most the model's offscreen buffer, 1280x720).
    camera : str, optional
        Model camera of ``render()``: "side", "tip" or, on a spatial boom, "oblique" (framed over the task's slew);
        default "oblique" on a spatial boom, else "side".
    **options
        The task's options (`boompump.envs.load`): ``time_limit``, ``control_timestep``, ``pump_frequency_hz``, ...
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "damp_long_span", render_mode: str | None = None,
                 normalize_observations: bool = False, width: int = 640, height: int = 480, camera: str | None = None,
                 **options):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.normalize_observations = bool(normalize_observations)
        self._env = load(task, task_kwargs={"random": 0}, **options)
        physics = self._env.physics
        a = self._env.action_spec()
        self.action_space = spaces.Box(np.asarray(a.minimum, np.float64), np.asarray(a.maximum, np.float64),
                                       shape=a.shape, dtype=np.float64)
        shared = ("inclinations", "tip3_acceleration", "tip5_acceleration", "cylinder_strokes", "cylinder_forces")
        names, units, scales = observation_layout(physics, [k for k in self._env.observation_spec() if k not in shared])
        self.observation_names, self.observation_units = names, units
        self.observation_scales = scales
        n = sum(int(np.prod(s.shape)) for s in self._env.observation_spec().values())
        if n != len(names):  # the layout above follows BoomTask.get_observation
            raise RuntimeError(f"observation layout: {len(names)} names for {n} entries")
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self.metadata = dict(self.metadata, render_fps=1.0 / self._env.control_timestep())
        self.task_name = task
        if camera is None:
            from boompump.render.camera import default_camera

            camera = default_camera(physics.model.ptr)
        self._width, self._height, self._camera = int(width), int(height), camera
        self._renderer = None
        self._last_obs = np.zeros(n)
        self._needs_reset = True

    # ------------------------------------------------------------------ helpers
    @property
    def dm_env(self) -> control.Environment:
        """The wrapped dm_control environment (its ``physics`` and ``task``)."""
        return self._env

    def _flatten(self, observation) -> np.ndarray:
        obs = np.concatenate([np.ravel(v) for v in observation.values()]).astype(np.float64)
        if self.normalize_observations:
            obs /= self.observation_scales
        return obs

    def _info(self) -> dict:
        return {"time_s": float(self._env.physics.data.time)}

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        task_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._env.task._random = np.random.RandomState(task_seed)  # dm_control keeps the task's RandomState here
        ts = self._env.reset()
        self._needs_reset = False
        obs = self._flatten(ts.observation)
        self._last_obs = obs
        return obs.copy(), self._info()

    def step(self, action):
        if self._needs_reset:
            raise gymnasium.error.ResetNeeded("call reset() before step() (and after an episode ends)")
        action = np.asarray(action, dtype=np.float64)
        try:
            ts = self._env.step(action)
        except control.PhysicsError as exc:
            self._needs_reset = True
            return self._last_obs.copy(), 0.0, True, False, dict(self._info(), diverged=str(exc))
        obs = self._flatten(ts.observation)
        if not np.isfinite(obs).all():
            self._needs_reset = True
            return self._last_obs.copy(), 0.0, True, False, dict(self._info(), diverged="non-finite observation")
        self._last_obs = obs
        reward = float(ts.reward) if ts.reward is not None else 0.0
        terminated = truncated = False
        if ts.last():
            self._needs_reset = True
            terminated, truncated = ts.discount == 0.0, ts.discount != 0.0
        return obs.copy(), reward, bool(terminated), bool(truncated), self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            physics, task = self._env.physics, self._env.task
            psi = physics.slew_angle()
            slew_range = getattr(task, "slew_range_rad", (psi, psi))  # the task's operator slew (damp_slew), if any
            self._renderer = _Renderer(physics, self._width, self._height, self._camera, slew_range)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class _Renderer:
    """Offscreen frames of the physics' own MjModel/MjData (the GL context of `boompump.render.clips`)."""

    def __init__(self, physics, width: int, height: int, camera: str, slew_range=(0.0, 0.0)):
        from boompump.errors import InputError
        from boompump.render.camera import OBLIQUE
        from boompump.render.clips import _gl_context
        from boompump.render.viewer import oblique_free_camera

        m = physics.model.ptr
        w_max, h_max = m.vis.global_.offwidth, m.vis.global_.offheight
        if not (0 < width <= w_max and 0 < height <= h_max):
            raise InputError(f"width/height: at most {w_max}x{h_max} (the offscreen framebuffer), got {width}x{height}")
        cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            raise InputError(f"camera: no camera {camera!r} in the model")
        self._m, self._d = m, physics.data.ptr
        self._gl, _ = _gl_context(width, height)
        self._ctx = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(m, maxgeom=2000)
        self._cam = mujoco.MjvCamera()
        self._cam.type, self._cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cam_id
        if camera == OBLIQUE:  # a free camera at the oblique camera's pose framed as a clip frames it
            reach = sum(link.length_m for link in physics.boom.links)
            pose = oblique_free_camera(m, physics.data.ptr, tuple(slew_range), reach, width / height)
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._cam.lookat[:], self._cam.distance, self._cam.azimuth, self._cam.elevation = pose
        self._opt = mujoco.MjvOption()
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def render(self) -> np.ndarray:
        self._gl.make_current()
        mujoco.mjv_updateScene(self._m, self._d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, None, self._viewport, self._ctx)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        self._ctx.free()
        self._gl.free()


def _register() -> None:
    for env_id, task in {**IDS, **SPATIAL_IDS}.items():
        if env_id not in gymnasium.envs.registry:
            gymnasium.register(id=env_id, entry_point=f"{__name__}:BoomEnv", kwargs={"task": task})


_register()
