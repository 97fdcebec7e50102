"""The live viewer (`boompump view`): a co-simulation in MuJoCo's interactive viewer, paced to the wall clock.

The co-simulation (`boompump.cosim.simulation.CoSimulation`) runs as usual, pump included; its ``on_frame`` hook
(called at coupling instants, the state not to be changed) is `ViewerLoop`, which per frame

1. applies the key presses queued since the last frame (``key_callback`` of ``mujoco.viewer.launch_passive``
   runs on the viewer's thread: it only appends the key code to a queue, read here on the simulation's thread;
   the queue is read again after step 3, so a key acts from the next coupling step on);
2. waits until the wall clock reaches the frame's instant at ``speed`` x real time (``speed`` 1: real time). A run
   slower than asked is re-anchored once more than ``max_lag_s`` behind rather than sprinting to catch up, as
   MuJoCo's own viewer does;
3. publishes the state to the viewer's own copy of the model and data (`Display`), which a display thread syncs
   into the window (``handle.sync()``). The viewer never sees the simulation's MjData: its side effects (``sync``
   zeroes ``xfrc_applied``, where the pipe forces live; its sliders write ``qpos``/``ctrl``; its physics panel
   ``opt``; mouse perturbations) stay in the copy, so with no key pressed the run is bit for bit the one with a
   do-nothing frame hook (tested), and ``sync`` waiting for a slow renderer (software OpenGL renders a frame in
   a few hundred ms on two busy cores) drops frames instead of slowing the simulation.

Keys (the passive viewer leaves these to the callback)
    ======================  ==================================================================================
    Space                   pause / resume (the simulation stops; the window stays live)
    1 .. 5                  select cylinder0 .. cylinder4 (the cylinder of joint0 .. joint4)
    Up / Down               nudge the selected cylinder's stroke command by +/- ``nudge_m`` (default 10 mm)
    0                       clear every nudge (back to the operator's commands)
    = / -                   run twice as fast / half as fast (1/16 .. 16x real time)
    ======================  ==================================================================================

Nudges are offsets added to the operator's stroke commands (movements and any controller correction act as
usual; the sum is clipped to each cylinder's stroke range): `ViewerSimulation` overrides
`CoSimulation.commands_at` to add them, so the co-simulation needed no hook. The overlay (top left) shows the time,
the speed asked and achieved, the selected cylinder with its command and stroke, and the nudges. The viewer's own
panels (sliders, physics options, perturbations) act on the display copy only: use the keys. The window opens on
a free camera at the clips' default view: a spatial boom's ``oblique`` camera framed for the scenario's slew, a
planar boom from the side.
"""

from __future__ import annotations

import collections
import copy
import math
import os
import sys
import threading
import time

import mujoco
import numpy as np

from boompump.cosim.simulation import CoSimulation
from boompump.errors import InputError

KEY_SPACE, KEY_ZERO, KEY_UP, KEY_DOWN, KEY_MINUS, KEY_EQUAL = 32, 48, 265, 264, 45, 61
SPEED_RANGE = (1.0 / 16.0, 16.0)
DISPLAY_FPS = 60.0
LAUNCH_TIMEOUT_S = 30.0


class ViewerClosed(Exception):
    """The viewer window was closed during the run."""


class ViewerSimulation(CoSimulation):
    """A `CoSimulation` whose operator commands carry ``command_offset`` (m, one per actuator, moved by the keys)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.command_offset = np.zeros(self.physics.model.nu)

    def commands_at(self, t: float) -> np.ndarray:
        u = super().commands_at(t)  # the preallocated operator buffer, rewritten from scratch on every call
        u += self.command_offset
        return u


class Controls:
    """What the keys change: pause, speed, the selected cylinder and the stroke-command nudges (no viewer needed)."""

    def __init__(self, sim: ViewerSimulation, speed: float = 1.0, nudge_m: float = 0.01):
        self.sim = sim
        self.actuators = sim.physics.actuators
        m = sim.physics.model
        span = m.actuator_ctrlrange[self.actuators, 1] - m.actuator_ctrlrange[self.actuators, 0]
        self._limit = span  # a nudge never exceeds a cylinder's full stroke
        self.paused = False
        self.speed = float(speed)
        self.nudge_m = float(nudge_m)
        self.selected = 0

    @property
    def nudges_m(self) -> np.ndarray:
        return self.sim.command_offset[self.actuators]

    def handle(self, key: int) -> bool:
        """Apply one key; True when the pacing must be re-anchored (pause toggled or speed changed)."""
        if key == KEY_SPACE:
            self.paused = not self.paused
            return True
        if ord("1") <= key < ord("1") + len(self.actuators):
            self.selected = key - ord("1")
        elif key in (KEY_UP, KEY_DOWN):
            a, i = self.actuators[self.selected], self.selected
            step = self.nudge_m if key == KEY_UP else -self.nudge_m
            self.sim.command_offset[a] = float(np.clip(self.sim.command_offset[a] + step, -self._limit[i],
                                                       self._limit[i]))
        elif key == KEY_ZERO:
            self.sim.command_offset[:] = 0.0
        elif key in (KEY_EQUAL, KEY_MINUS):
            lo, hi = SPEED_RANGE
            self.speed = min(max(self.speed * (2.0 if key == KEY_EQUAL else 0.5), lo), hi)
            return True
        return False


class Display:
    """The viewer's own copy of the model and data: frames are published into it, the simulation's are never shown.

    `publish` (simulation thread, allocation-free) copies the integration state (``mjSTATE_INTEGRATION``) into a
    buffer; `sync_once` (the display thread, or the same thread when not threaded) sets it into the copy, runs
    ``mj_forward`` for the kinematics and calls ``handle.sync()``, which waits for the viewer's render thread. The
    passive viewer's side effects (it zeroes ``xfrc_applied``, writes its sliders into ``qpos``/``ctrl``, its physics
    panel into ``opt``) land in the copy, never in the co-simulation.
    """

    SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model = copy.deepcopy(model)
        self.data = mujoco.MjData(self.model)
        n = mujoco.mj_stateSize(model, self.SPEC)
        self._back, self._front = np.zeros(n), np.zeros(n)
        mujoco.mj_getState(model, data, self._back, self.SPEC)
        mujoco.mj_setState(self.model, self.data, self._back, self.SPEC)
        mujoco.mj_forward(self.model, self.data)
        self._lock = threading.Lock()
        self._fresh = False
        self._texts = None
        self.syncs = 0

    def publish(self, model, data, texts) -> None:
        with self._lock:
            mujoco.mj_getState(model, data, self._back, self.SPEC)
            self._texts = texts
            self._fresh = True

    def sync_once(self, handle) -> bool:
        """Show the latest published frame; False if there was none since the last call."""
        with self._lock:
            if not self._fresh:
                return False
            self._front, self._back = self._back, self._front
            texts, self._fresh = self._texts, False
        mujoco.mj_setState(self.model, self.data, self._front, self.SPEC)
        mujoco.mj_forward(self.model, self.data)
        set_texts = getattr(handle, "set_texts", None)
        if set_texts is not None and texts is not None:
            try:
                set_texts(texts)
            except Exception:  # noqa: BLE001 - an overlay is never a reason to stop the run
                pass
        handle.sync()
        self.syncs += 1
        return True


class ViewerLoop:
    """The co-simulation's ``on_frame`` hook driving a viewer handle (``is_running()``, ``sync()``, ``lock()``).

    ``keys``: the queue that the viewer's ``key_callback`` appends to; ``clock`` / ``sleep``: the wall clock (s)
    and its sleep (replaceable in tests). ``max_lag_s``: how far behind the wall clock a run may fall before the
    pacing is re-anchored. ``threaded``: sync the viewer from a display thread (`start` / `stop`), so that a slow
    renderer (software OpenGL) drops frames instead of slowing the simulation; otherwise every frame is synced on
    the simulation's thread (deterministic: the tests).
    """

    def __init__(self, handle, controls: Controls, keys: collections.deque, display: Display,
                 clock=time.perf_counter, sleep=time.sleep, max_lag_s: float = 0.25, threaded: bool = False):
        self.handle, self.controls, self.keys, self.display = handle, controls, keys, display
        self._clock, self._sleep, self.max_lag_s = clock, sleep, float(max_lag_s)
        self.threaded = bool(threaded)
        sim = controls.sim
        self._m, self._d = sim.physics.model, sim.physics.data
        self.frame_every_s = max(sim.scenario.coupling_step_s, controls.speed / DISPLAY_FPS)
        self._t0 = self._wall0 = None
        self._t_first = self._wall_first = None
        self.paused_wall_s = 0.0
        self.reanchored = 0  # times the run fell more than max_lag_s behind
        self.frames = 0
        self.t = 0.0
        self._stop = threading.Event()
        self._thread = None

    # ------------------------------------------------------------------ the display thread
    def start(self) -> None:
        if self.threaded and self._thread is None:
            self._thread = threading.Thread(target=self._display_loop, name="boompump-view-sync", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None

    def _display_loop(self) -> None:
        while not self._stop.is_set() and self.handle.is_running():
            if not self.display.sync_once(self.handle):
                time.sleep(1.0 / (2 * DISPLAY_FPS))

    # ------------------------------------------------------------------ the hook
    def __call__(self, t: float) -> None:
        if not self.handle.is_running():
            raise ViewerClosed
        now = self._clock()
        if self._t0 is None:
            self._t0, self._wall0 = t, now
            self._t_first, self._wall_first = t, now
        self._apply_keys(t)
        self._pace(t)
        self.t = t
        self._show()
        self.frames += 1
        self._apply_keys(t)  # keys pressed while waiting or showing act from the next coupling step on

    def _apply_keys(self, t: float) -> None:
        if self._drain():
            self._anchor(t)
        if self.controls.paused:
            self._hold_paused(t)

    def _drain(self) -> bool:
        anchor = False
        while self.keys:
            anchor |= self.controls.handle(self.keys.popleft())
        return anchor

    def _anchor(self, t: float) -> None:
        self._t0, self._wall0 = t, self._clock()

    def _pace(self, t: float) -> None:
        target = self._wall0 + (t - self._t0) / self.controls.speed
        now = self._clock()
        if target > now:
            self._sleep(target - now)
        elif now - target > self.max_lag_s:  # slower than asked: carry on from here, no sprint to catch up
            self._t0, self._wall0 = t, now
            self.reanchored += 1

    def _hold_paused(self, t: float) -> None:
        start = self._clock()
        while self.controls.paused:
            self._show(paused=True)
            self._sleep(1.0 / DISPLAY_FPS)
            if not self.handle.is_running():
                raise ViewerClosed
            self._drain()
        self.paused_wall_s += self._clock() - start
        self._anchor(t)

    def _show(self, paused: bool = False) -> None:
        self.display.publish(self._m, self._d, self._overlay(paused))
        if not self.threaded:
            self.display.sync_once(self.handle)

    def _overlay(self, paused: bool) -> tuple:
        c = self.controls
        bp = c.sim.physics
        i = c.selected
        a, j = c.actuators[i], bp.cylinder_joints[i]
        state = "paused" if paused else f"{c.speed:g}x asked, {self.achieved_speed():.2f}x"
        nudges = " ".join(f"{1e3 * v:+.0f}" for v in c.nudges_m)
        left = "time\nspeed\ncylinder\nnudges\nkeys"
        right = (f"{self._d.time:.2f} s\n{state}\ncylinder{j}: command {c.sim.valves.command_m[i]:.3f} m, stroke "
                 f"{bp.cylinder_stroke_m(j):.3f} m\n{nudges} mm\nspace, 1-{len(c.actuators)}, up/down "
                 f"({1e3 * c.nudge_m:g} mm), 0, = -")
        return (None, None, left, right)

    # ------------------------------------------------------------------ read-outs
    def achieved_speed(self) -> float:
        """Simulated over wall time since the first frame, pauses excluded."""
        if self._t0 is None:
            return 0.0
        wall = self._clock() - self._wall_first - self.paused_wall_s
        return (self.t - self._t_first) / wall if wall > 0 else 0.0

    def hold(self) -> None:
        """After the run: keep the window live (keys ignored) until it is closed."""
        while self.handle.is_running():
            self.keys.clear()
            self._show(paused=True)
            self._sleep(1.0 / 30.0)


# ---------------------------------------------------------------------- launching
def _check_display() -> None:
    """One `InputError` line instead of a hang when no window can open."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError("no display: the viewer needs a window (set DISPLAY, or run it under xvfb-run)")


class _PassiveViewer:
    """``mujoco.viewer.Handle`` plus the viewer's thread, joined on `close` (else the interpreter's exit, running
    ``glfw.terminate`` at exit, races the thread tearing the window down: a segmentation fault)."""

    def __init__(self, handle, threads):
        self._handle, self._threads = handle, threads
        self.cam = handle.cam

    def is_running(self) -> bool:
        return self._handle.is_running()

    def lock(self):
        return self._handle.lock()

    def sync(self) -> None:
        self._handle.sync()

    def set_texts(self, texts) -> None:
        self._handle.set_texts(texts)

    def close(self) -> None:
        self._handle.close()
        for thread in self._threads:
            thread.join(5.0)


def _launch_passive(model, data, key_callback):
    """``mujoco.viewer.launch_passive`` with a timeout: if the viewer thread fails (no GLX, no GLFW) it never
    returns its handle."""
    import mujoco.viewer

    box = {}

    def target():
        try:
            before = set(threading.enumerate())
            handle = mujoco.viewer.launch_passive(model, data, key_callback=key_callback, show_left_ui=False)
            box["handle"] = _PassiveViewer(handle, [t for t in threading.enumerate() if t not in before])
        except Exception as exc:  # noqa: BLE001 - reported as one line below
            box["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(LAUNCH_TIMEOUT_S)
    if "handle" in box:
        return box["handle"]
    why = str(box["error"]).splitlines()[0] if "error" in box else f"no window within {LAUNCH_TIMEOUT_S:g} s"
    raise InputError(f"the MuJoCo viewer could not open ({why}); it needs a display with OpenGL (GLX)")


VIEW_ASPECT = 4.0 / 3.0  # the window's aspect assumed in framing the oblique view (a wider window fits it too)


def oblique_free_camera(model, data, slew_range: tuple[float, float], reach_m: float, aspect: float = VIEW_ASPECT):
    """``(lookat (3,), distance, azimuth_deg, elevation_deg)`` of a free camera at the pose of the model camera
    ``oblique`` framed for the slew angles ``slew_range`` (rad) as a clip frames it (`boompump.render.camera`), its
    look-at point at the depth of the framed points' centre (the mouse orbits about the boom)."""
    from boompump.render.camera import OBLIQUE, fit_view, points_to_frame

    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, OBLIQUE)
    slew = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "slew")
    psi = float(data.qpos[model.jnt_qposadr[slew]]) if slew >= 0 else 0.0
    pts, radii = points_to_frame(model, data, psi, slew_range, reach_m)
    rot0 = np.zeros(9)
    mujoco.mju_quat2Mat(rot0, model.cam_quat[cam])
    f0, mid = -rot0.reshape(3, 3)[:, 2], 0.5 * (slew_range[0] + slew_range[1])  # the camera looks along its -z
    c, s = math.cos(mid), math.sin(mid)
    pos, rot = fit_view(pts, radii, [c * f0[0] - s * f0[1], s * f0[0] + c * f0[1], f0[2]],
                        float(model.cam_fovy[cam]), aspect)
    f = -rot[:, 2]
    distance = float((0.5 * (pts.min(axis=0) + pts.max(axis=0)) - pos) @ f)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(f[2])))))
    return pos + distance * f, distance, math.degrees(math.atan2(f[1], f[0])), elevation


def _initial_camera(handle, model, data=None, sim=None) -> None:
    """A free camera: on a spatial boom (a model with the camera ``oblique``) the oblique view framed for the
    scenario's slew, as its clips open (`oblique_free_camera`); else looking at the boom from the side."""
    from boompump.render.camera import OBLIQUE, default_camera, slew_range_rad

    cam = getattr(handle, "cam", None)
    if cam is None:
        return
    if data is not None and sim is not None and default_camera(model) == OBLIQUE:
        reach = sum(link.length_m for link in sim.boom.links)
        pose = oblique_free_camera(model, data, slew_range_rad(sim), reach)
    else:  # (the viewer's own default frames the whole ground plane)
        pose = (model.stat.center, 2.2 * model.stat.extent, 90.0, -12.0)
    with handle.lock():
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:], cam.distance = pose[0], pose[1]
        cam.azimuth, cam.elevation = pose[2], pose[3]


def view(scenario, speed: float = 1.0, nudge_m: float = 0.01, hold: bool = True, launch=None,
         clock=time.perf_counter, sleep=time.sleep, threaded: bool | None = None, out=sys.stderr) -> dict:
    """Run ``scenario`` in the live viewer and return a summary: ``status`` ("complete", "closed",
    "interrupted", "diverged: ..."), ``simulated_s``, ``achieved_speed``, ``asked_speed``, ``frames``,
    ``reanchored``, ``nudges_m``.

    ``launch(model, data, key_callback)`` returns the viewer handle for the display copy (`Display`) of the model
    and data (default: ``mujoco.viewer.launch_passive``, after checking for a display); ``hold``: keep the window
    open after the run until it is closed; ``threaded``: sync from a display thread (default: with the real viewer).
    """
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and SPEED_RANGE[0] <= speed <= SPEED_RANGE[1]):
        raise InputError(f"--speed: must be a factor of real time in {SPEED_RANGE[0]:g}..{SPEED_RANGE[1]:g}, "
                         f"got {speed}")
    if not (math.isfinite(nudge_m) and 0 < nudge_m <= 0.2):
        raise InputError(f"--nudge-mm: must be a positive stroke step of at most 200 mm, got {1e3 * nudge_m:g}")
    if launch is None:
        _check_display()
        launch = _launch_passive
    sim = ViewerSimulation(scenario)
    keys = collections.deque()
    display = Display(sim.physics.model, sim.physics.data)
    handle = launch(display.model, display.data, keys.append)
    _initial_camera(handle, display.model, display.data, sim)
    controls = Controls(sim, speed, nudge_m)
    loop = ViewerLoop(handle, controls, keys, display, clock=clock, sleep=sleep,
                      threaded=threaded if threaded is not None else launch is _launch_passive)
    if out is not None:
        print("boompump view: space pause, 1-5 select a cylinder, up/down nudge its stroke command, 0 clear, "
              "= / - speed; close the window to stop", file=out)
    loop.start()
    try:
        try:
            status = sim.run(progress=False, on_frame=loop, frame_every_s=loop.frame_every_s).status
        except ViewerClosed:
            status = "closed"
        if hold and status not in ("closed", "interrupted"):
            loop.hold()
    finally:
        loop.stop()
        close = getattr(handle, "close", None)
        if close is not None:
            close()
    return {"status": status, "simulated_s": round(loop.t, 3), "asked_speed": float(speed),
            "achieved_speed": round(loop.achieved_speed(), 3), "frames": loop.frames, "reanchored": loop.reanchored,
            "nudges_m": [round(float(v), 6) for v in controls.nudges_m]}
