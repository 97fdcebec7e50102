"""The live viewer (boompump.render.viewer, `boompump view`): pacing, keys and pause with a fake viewer handle (no
display needed), the physics untouched by the viewer, bad input; and, when Xvfb is installed, a real window."""

import contextlib
import dataclasses
import os
import shutil
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from boompump.cli import main
from boompump.cosim.scenario import scenario_from_options
from boompump.cosim.simulation import CoSimulation
from boompump.render import viewer as viewer_mod
from boompump.render.viewer import KEY_DOWN, KEY_EQUAL, KEY_SPACE, KEY_UP, KEY_ZERO, ViewerSimulation, view

DURATION_S = 2.0


@pytest.fixture(scope="module")
def scenario():
    return scenario_from_options(None, "long-span", 0.40, DURATION_S)


@pytest.fixture(scope="module")
def plain(scenario):
    """The run with a do-nothing frame hook every coupling step (the hook's own mj_forward at frame instants moves
    the run by round-off, ~1e-12 relative, from one without a hook: `CoSimulation.run`)."""
    return CoSimulation(scenario).run(progress=False, on_frame=lambda t: None,
                                      frame_every_s=scenario.coupling_step_s)


class FakeClock:
    """A wall clock that only moves when slept on (plus ``cost_s`` per sync: a slow display)."""

    def __init__(self):
        self.now = 100.0
        self.sleeps = []

    def clock(self):
        return self.now

    def sleep(self, s):
        assert s >= 0
        self.sleeps.append(s)
        self.now += s


class FakeHandle:
    """What the loop needs of ``mujoco.viewer.Handle``; ``sync`` zeroes xfrc_applied as MuJoCo's passive viewer does
    and presses the keys scripted for that sync (``script``: sync number -> key codes)."""

    def __init__(self, model, data, key_callback, clock, script=None, close_after=None, sync_cost_s=0.0):
        self.m, self.d, self.key_callback, self.clock = model, data, key_callback, clock
        self.script, self.close_after, self.sync_cost_s = script or {}, close_after, sync_cost_s
        self.syncs, self.running, self.closed = 0, True, False
        self.cam = mujoco.MjvCamera()
        self.texts = None
        self.times = []

    def is_running(self):
        return self.running

    def lock(self):
        return contextlib.nullcontext()

    def set_texts(self, texts):
        self.texts = texts

    def sync(self):
        self.syncs += 1
        self.times.append(float(self.d.time))
        self.d.xfrc_applied[:] = 0.0
        self.clock.now += self.sync_cost_s
        for key in self.script.get(self.syncs, ()):
            self.key_callback(key)
        if self.close_after is not None and self.syncs >= self.close_after:
            self.running = False

    def close(self):
        self.closed = True
        self.running = False


def _view(scenario, speed=1.0, **fake):
    """`view` with a fake handle and the fake clock, synced on the simulation's thread (deterministic)."""
    clock = FakeClock()
    handles = []

    def launch(m, d, key_callback):
        handles.append(FakeHandle(m, d, key_callback, clock, **fake))
        return handles[0]

    captured = {}
    orig_run = ViewerSimulation.run

    def run(self, *a, **k):  # keep the Results of the viewed run for the assertions
        captured["results"] = orig_run(self, *a, **k)
        return captured["results"]

    ViewerSimulation.run = run
    try:
        summary = view(scenario, speed=speed, hold=False, launch=launch, clock=clock.clock, sleep=clock.sleep,
                       threaded=False, out=None)
    finally:
        ViewerSimulation.run = orig_run
    return summary, captured.get("results"), handles[0], clock


def test_real_time_pacing_and_the_physics_untouched(scenario, plain):
    summary, res, handle, clock = _view(scenario, speed=1.0)
    assert summary["status"] == "complete" and handle.closed
    # one frame per coupling step (50 Hz), the wall clock advanced by the simulated time
    assert handle.syncs == summary["frames"] == int(round(DURATION_S / scenario.coupling_step_s)) + 1
    assert clock.now - 100.0 == pytest.approx(DURATION_S, abs=1e-9)
    assert summary["achieved_speed"] == pytest.approx(1.0, rel=1e-6)
    # although the fake viewer zeroes xfrc_applied at every sync, the run is bit for bit the plain one
    for k in plain.signals:
        np.testing.assert_array_equal(res.signals[k], plain.signals[k], err_msg=k)
    assert "cylinder0" in handle.texts[3]


@pytest.mark.parametrize("speed", [0.5, 4.0])
def test_speed_factor(scenario, speed):
    summary, _, handle, clock = _view(scenario, speed=speed)
    assert clock.now - 100.0 == pytest.approx(DURATION_S / speed, rel=0.02)
    assert summary["achieved_speed"] == pytest.approx(speed, rel=0.02)
    assert handle.syncs == summary["frames"] <= int(round(DURATION_S / scenario.coupling_step_s)) + 1


def test_keys_select_and_nudge_a_cylinder(scenario, plain):
    """'3' selects cylinder2, up x3 and down x1 nudge it by +2 steps at frame 20; '0' clears at frame 60."""
    summary, res, handle, _ = _view(scenario, script={20: [ord("3"), KEY_UP, KEY_UP, KEY_UP, KEY_DOWN],
                                                      60: [KEY_ZERO]})
    assert summary["status"] == "complete" and summary["nudges_m"] == [0.0] * 5
    u, u0 = res.signals["cylinder_stroke_command"], plain.signals["cylinder_stroke_command"]
    d = u - u0
    np.testing.assert_allclose(d[:, [0, 1, 3, 4]], 0.0, atol=1e-15)
    rows = res.time_s
    # keys pressed during frame 20's sync act from the next coupling step on (commands are written per step)
    on = (rows > handle.times[19] + 1e-9) & (rows <= handle.times[59] + 1e-9)
    np.testing.assert_allclose(d[on, 2], 0.02, atol=1e-12)
    np.testing.assert_allclose(d[~on, 2], 0.0, atol=1e-12)
    # the cylinder follows its command (valve lag 0.05 s): 0.5 s later it has extended by about 2 cm
    s, s0 = res.signals["cylinder_stroke"][:, 2], plain.signals["cylinder_stroke"][:, 2]
    later = np.searchsorted(rows, handle.times[59]) - 1
    assert 0.015 < s[later] - s0[later] < 0.025


def test_pause_stops_the_simulation_not_the_window(scenario, plain):
    """Space at frame 10 pauses: the window keeps syncing (the same simulated time) until space again at sync 40;
    the pause adds wall time, and the run is the plain one."""
    summary, res, handle, clock = _view(scenario, script={10: [KEY_SPACE], 40: [KEY_SPACE]})
    paused_syncs = 40 - 10
    assert handle.syncs == summary["frames"] + paused_syncs
    assert len(set(handle.times[9:40])) == 1 < handle.times[40] / handle.times[9]  # paused at frame 10's instant
    assert clock.now - 100.0 == pytest.approx(DURATION_S + paused_syncs / viewer_mod.DISPLAY_FPS, abs=1e-9)
    assert summary["achieved_speed"] == pytest.approx(1.0, rel=1e-6)  # pauses excluded
    np.testing.assert_array_equal(res.signals["tip5_acceleration"], plain.signals["tip5_acceleration"])


def test_speed_keys_and_closing_the_window(scenario):
    summary, res, handle, clock = _view(scenario, script={5: [KEY_EQUAL, KEY_EQUAL]}, close_after=50)
    assert summary["status"] == "closed" and res is None and handle.closed
    assert summary["frames"] == 50  # the 50th sync closed the window; the next frame stops the run
    t_close = handle.times[-1]
    # 4 frames at real time, then 4x: wall = 5 frames + (t_close - 5 frames) / 4
    Tc = scenario.coupling_step_s
    assert clock.now - 100.0 == pytest.approx(4 * Tc + (t_close - 4 * Tc) / 4.0, abs=Tc / 4 + 1e-9)


def test_a_slow_display_is_reanchored_not_chased(scenario):
    """Each sync costing 3 coupling steps of wall time (a slow display): the run goes at a third of real time and
    never sleeps to catch up."""
    summary, _, handle, clock = _view(scenario, sync_cost_s=3 * scenario.coupling_step_s)
    assert summary["reanchored"] > 0
    assert max(clock.sleeps, default=0.0) < scenario.coupling_step_s
    assert summary["achieved_speed"] == pytest.approx(1 / 3, rel=0.05)


def test_a_slow_renderer_drops_frames_instead_of_slowing_the_run(scenario):
    """Threaded display (as with the real viewer): a sync that blocks 60 ms (a software renderer) is skipped
    over, and the run keeps real time on the real clock."""
    import time

    class SlowHandle(FakeHandle):
        def sync(self):
            time.sleep(0.06)
            super().sync()

    handles = []

    def launch(m, d, key_callback):
        handles.append(SlowHandle(m, d, key_callback, FakeClock()))
        return handles[0]

    sc = dataclasses.replace(scenario, duration_s=1.0)
    summary = view(sc, speed=1.0, hold=False, launch=launch, threaded=True, out=None)
    assert summary["status"] == "complete"
    assert summary["achieved_speed"] > 0.8
    assert 3 <= handles[0].syncs < summary["frames"] / 2


def _free_camera_pose(model, data, cam):
    """World position and view direction of a viewer camera (``MjvCamera``), through MuJoCo's own scene update."""
    scene = mujoco.MjvScene(model, maxgeom=4000)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scene)
    eyes = [np.array(scene.camera[i].pos, dtype=float) for i in range(2)]
    return 0.5 * (eyes[0] + eyes[1]), np.array(scene.camera[0].forward, dtype=float)


def test_a_spatial_boom_opens_on_the_framed_oblique_view(scenario):
    """On a spatial boom the window opens on a free camera at the pose of its clips' default camera, ``oblique`` framed
    for the scenario's slew (`boompump.render.camera.frame_oblique`, the built-in slew's 0-30 deg); a planar boom
    from the side, as before. And `view` does it (a short spatial run with the fake handle)."""
    import copy

    from boompump.cosim.scenario import load_scenario
    from boompump.render.camera import frame_oblique

    sim = ViewerSimulation(load_scenario("slew"))
    display = viewer_mod.Display(sim.physics.model, sim.physics.data)
    handle = FakeHandle(display.model, display.data, None, FakeClock())
    viewer_mod._initial_camera(handle, display.model, display.data, sim)
    assert handle.cam.type == mujoco.mjtCamera.mjCAMERA_FREE
    m = copy.deepcopy(display.model)  # the clip's framing of the fixed camera, in another copy
    d = mujoco.MjData(m)
    d.qpos[:] = display.data.qpos
    mujoco.mj_forward(m, d)
    frame_oblique(m, d, sim, viewer_mod.VIEW_ASPECT)
    mujoco.mj_forward(m, d)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "oblique")
    pos, forward = _free_camera_pose(display.model, display.data, handle.cam)
    np.testing.assert_allclose(pos, d.cam_xpos[cam], atol=1e-4)  # float32 in the scene
    np.testing.assert_allclose(forward, -d.cam_xmat[cam].reshape(3, 3)[:, 2], atol=1e-6)
    assert handle.cam.elevation == pytest.approx(-28.0)  # the oblique camera's (boompump.boom.mjcf)
    planar = ViewerSimulation(scenario)
    handle = FakeHandle(planar.physics.model, planar.physics.data, None, FakeClock())
    viewer_mod._initial_camera(handle, planar.physics.model, planar.physics.data, planar)
    assert (handle.cam.azimuth, handle.cam.elevation) == (90.0, -12.0)
    summary, _, handle, _ = _view(dataclasses.replace(load_scenario("slew"), duration_s=0.1))
    assert summary["status"] == "complete" and handle.cam.elevation == pytest.approx(-28.0)


def test_bad_input_is_one_line_and_status_2(capsys, monkeypatch):
    assert main(["view", "--speed", "0", "--duration", "1"]) == 2
    assert main(["view", "--speed", "nan", "--duration", "1"]) == 2
    assert main(["view", "--nudge-mm", "-1", "--duration", "1"]) == 2
    assert main(["view", "--scenario", "no-such-scenario"]) == 2
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        assert main(["view", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("boompump view: error:") for line in err), err
    assert any("--speed" in line for line in err) and any("display" in line for line in err[-1:])


@pytest.mark.skipif(not shutil.which("Xvfb"), reason="Xvfb is not installed (apt-get install -y xvfb)")
def test_real_viewer_window_under_xvfb(tmp_path):
    """`boompump view` in a real MuJoCo viewer window on a virtual X display, 1 s at 4x real time."""
    display = ":97"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        env = dict(os.environ, DISPLAY=display)
        env.pop("MUJOCO_GL", None)
        proc = subprocess.run([sys.executable, "-m", "boompump", "view", "--duration", "1", "--speed", "4",
                               "--no-hold"], env=env, capture_output=True, text=True, timeout=240)
    finally:
        xvfb.terminate()
        xvfb.wait(10)
    assert proc.returncode == 0, proc.stderr
    assert "boompump view: complete at t = 1.00 s" in proc.stderr
