"""Offscreen clips (issue 5, "Clips"): decoded with real decoders; frame count, rate, size, content, magnifier, CLI."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import json
import subprocess
import sys

import imageio.v2 as iio
import imageio.v3 as iio3
import numpy as np
import pytest

from boompump.cosim.simulation import CoSimulation
from boompump.render.clips import ClipOptions, FrameRenderer, render
from boompump.cosim.scenario import pumping_scenario

W, H = 320, 180


def _decode_mp4(path):
    r = iio.get_reader(path, format="FFMPEG")
    meta = r.get_meta_data()
    frames = [f for f in r]
    r.close()
    return meta, frames


def _yellow_fraction(frame):
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return float(((r > 170) & (g > 90) & (g < 200) & (b < 90) & (r - b > 120)).mean())


@pytest.fixture(scope="module")
def mp4(tmp_path_factory):
    out = tmp_path_factory.mktemp("clips") / "pump.mp4"
    # 12 s of pumping at 0.40 Hz: the ramp ends at 5 s; 5 fps keeps the test short
    path = render(pump_frequency_hz=0.40, duration_s=12.0, out=out, width=W, height=H, fps=5, magnify=50,
                  progress=False)
    return path


def test_mp4_frames_rate_size_and_boom_in_picture(mp4):
    meta, frames = _decode_mp4(mp4)
    assert abs(len(frames) - 12 * 5) <= 1
    assert meta["fps"] == pytest.approx(5.0)
    assert meta["codec"] == "h264"
    assert frames[0].shape == (H, W, 3)
    for f in (frames[0], frames[-1]):
        assert f.std() > 10 and f.mean() > 30  # neither blank nor black
        assert _yellow_fraction(f) > 0.0015, _yellow_fraction(f)  # the boom (yellow, ~0.3 %) is in the side view
    assert not any(p.name.endswith(".part.mp4") for p in mp4.parent.iterdir())  # atomic write: no leftovers


def test_frames_change_over_time_under_pumping(mp4):
    _, frames = _decode_mp4(mp4)
    late = np.array(frames[35:], dtype=float)  # steady pumping, deflection x 50
    diffs = [np.abs(a - b).mean() for a, b in zip(late[:-1], late[1:])]
    assert max(diffs) > 0.5, max(diffs)


def test_magnify_changes_the_deflection_not_the_rigid_pose():
    sim = CoSimulation(pumping_scenario(None, 0.40, 1.0))
    d = sim.physics.data
    r1 = FrameRenderer(sim, ClipOptions(width=W, height=H, overlay=False))
    r50 = FrameRenderer(sim, ClipOptions(width=W, height=H, overlay=False, magnify=50.0))
    rr = FrameRenderer(sim, ClipOptions(width=W, height=H, overlay=False, magnify=50.0, magnify_about="rigid"))
    try:
        f1 = r1.render(0.0).astype(float)
        f50 = r50.render(0.0).astype(float)
        # at the start (static equilibrium) the default magnifier (about the static sag) changes nothing
        assert np.abs(f1 - f50).mean() < 0.05
        frr = rr.render(0.0).astype(float)
        assert np.abs(f1 - frr).mean() > 0.5  # the whole elastic angle x 50: the sag is magnified
        main = sim.physics.main_dofs
        np.testing.assert_allclose(rr.data.qpos[main], d.qpos[main])  # rigid pose unchanged
        # a deflection beyond the sag: K times larger in the display pose, main joints untouched
        flex = sim.physics.flex_dofs
        q0 = d.qpos.copy()
        d.qpos[flex] += 1e-3
        r1.render(0.0), r50.render(0.0)
        np.testing.assert_allclose(r50.data.qpos[flex] - q0[flex], 50e-3, rtol=1e-9)
        np.testing.assert_allclose(r1.data.qpos[flex] - q0[flex], 1e-3, rtol=1e-9)
        np.testing.assert_allclose(r50.data.qpos[main], d.qpos[main])
        assert np.abs(r1.render(0.0).astype(float) - r50.render(0.0).astype(float)).mean() > 0.5
        d.qpos[:] = q0
    finally:
        r1.close(), r50.close(), rr.close()


def test_gif_frames_and_size(tmp_path):
    out = render(pump_frequency_hz=0.40, duration_s=1.0, out=tmp_path / "c.gif", width=160, height=90, fps=10,
                 camera="tip", pipe_pressure=True, progress=False)
    frames = iio3.imread(out, index=None)
    assert abs(frames.shape[0] - 10) <= 1
    assert frames.shape[1:3] == (90, 160)
    assert iio3.immeta(out, index=0)["duration"] == pytest.approx(100, abs=10)
    assert frames[0][..., :3].std() > 5


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "boompump", *args], capture_output=True, text=True,
                          env={**os.environ, "MUJOCO_GL": "egl"}, timeout=120)


@pytest.mark.parametrize("args", [
    ["--camera", "nope"], ["--width", "2000"], ["--height", "0"], ["--fps", "0"], ["--out", "clip.avi"],
    ["--magnify", "-1"], ["--duration", "-1"], ["--width", "321"],
])
def test_bad_input_is_one_line_exit_2(args, tmp_path):
    if "--out" not in args:
        args = [*args, "--out", str(tmp_path / "c.mp4")]
    p = _cli("render", "--duration", "0.2", *args) if "--duration" not in args else _cli("render", *args)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not list(tmp_path.iterdir())


def test_render_cli_json(tmp_path):
    out = tmp_path / "c.mp4"
    p = _cli("render", "--duration", "0.5", "--fps", "10", "--width", "160", "--height", "96", "--out", str(out),
             "--json")
    assert p.returncode == 0, p.stderr
    info = json.loads(p.stdout)
    assert info["frames"] == 5 and info["gl_backend"] == "egl"
    meta, frames = _decode_mp4(out)
    assert len(frames) == 5 and frames[0].shape == (96, 160, 3)


def test_simulate_clip(tmp_path):
    out = tmp_path / "sim.mp4"
    p = _cli("simulate", "--duration", "1", "--out", str(tmp_path / "res"), "--clip", str(out), "--fps", "8",
             "--width", "160", "--height", "96", "--json")
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["clip"]["frames"] == 8
    assert (tmp_path / "res" / "summary.json").exists()
    _, frames = _decode_mp4(out)
    assert len(frames) == 8
