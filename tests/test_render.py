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
from boompump.errors import InputError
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


# ----------------------------------------------------------------------------------------
# The spatial boom (issue 16): the oblique camera keeps the whole boom in view through a slew


def _boom_box_px(renderer):
    """The projected bounding box (col_min, row_min, col_max, row_max) of every corner of the boom's geoms (the turret
    and what it carries) in the renderer's camera, and whether every corner is in front of it."""
    import mujoco

    from boompump.render.camera import _subtree, geom_corners, project

    m, d = renderer.model, renderer.data
    corners, bodies = geom_corners(m, d)
    boom = corners[_subtree(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret"))[bodies]]
    cam = renderer._cam.fixedcamid
    in_front = bool(np.all((boom - d.cam_xpos[cam]) @ d.cam_xmat[cam].reshape(3, 3)[:, 2] < 0))
    px = project(m, d, cam, boom, renderer.opt.width, renderer.opt.height)
    return (*px.min(axis=0), *px.max(axis=0)), in_front


def _yellow_box(frame):
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    rows, cols = np.nonzero((r > 170) & (g > 90) & (g < 200) & (b < 90) & (r - b > 120))
    return cols.min(), rows.min(), cols.max(), rows.max()


@pytest.fixture(scope="module")
def slew_frames():
    """The built-in slew scenario (30 deg from 1 to 8 s) to 9 s, drawn by the default camera at its start and end."""
    import dataclasses

    from boompump.cosim.scenario import load_scenario

    sim = CoSimulation(dataclasses.replace(load_scenario("slew"), duration_s=9.0))
    rend = FrameRenderer(sim, ClipOptions(width=W, height=H, overlay=False))
    tip = FrameRenderer(sim, ClipOptions(width=W, height=H, overlay=False, camera="tip"))
    out = {}

    def grab(t):
        if t < 1e-9 or t > 9.0 - 0.3:
            frame = rend.render(t)
            out[t] = (frame, *_boom_box_px(rend), sim.physics.slew_angle_rad())
            tip.render(t)
            out[t] += _boom_box_px(tip)

    try:
        sim.run(progress=False, on_frame=grab, frame_every_s=0.5)
    finally:
        rend.close(), tip.close()
    return rend.camera, out


def test_spatial_clip_uses_the_oblique_camera_and_keeps_the_whole_boom_in_view(slew_frames):
    camera, frames = slew_frames
    assert camera == "oblique"
    (t0, start), (t1, end) = min(frames.items()), max(frames.items())
    assert t0 == 0.0 and t1 >= 8.5
    assert start[3] == pytest.approx(0.0, abs=1e-6) and np.degrees(end[3]) == pytest.approx(30.0, abs=0.5)
    for frame, box, in_front, _, tip_box, tip_front in (start, end):
        c0, r0, c1, r1 = box
        assert in_front and 0 <= c0 < c1 <= W and 0 <= r0 < r1 <= H, box  # the whole boom in the picture
        # the projection is the picture's: the boom's yellow pixels lie inside the projected box (2 px slack)
        x0, y0, x1, y1 = _yellow_box(frame)
        assert c0 - 2 <= x0 and x1 <= c1 + 2 and r0 - 2 <= y0 and y1 <= r1 + 2, (box, (x0, y0, x1, y1))
        # the check can fail: the tip camera (22 m from the tip) does not hold the 40 m boom
        tc0, tr0, tc1, tr1 = tip_box
        assert not (tip_front and 0 <= tc0 and tc1 <= W and 0 <= tr0 and tr1 <= H), tip_box
    # framed tightly: over the slew the boom spans most of the picture's width or height, not a speck in it
    boxes = np.array([start[1], end[1]])
    assert boxes[:, 2].max() - boxes[:, 0].min() > 0.6 * W or boxes[:, 3].max() - boxes[:, 1].min() > 0.6 * H, boxes
    # the boom slewed in a still picture: its projected box moved
    assert np.abs(np.subtract(start[1], end[1])).max() > 0.05 * W


def test_planar_clip_camera_stays_side_and_oblique_is_spatial_only():
    from boompump.render.camera import default_camera

    planar = CoSimulation(pumping_scenario(None, 0.40, 1.0))
    assert default_camera(planar.physics.model) == "side"
    with pytest.raises(InputError, match=r"^--camera: no camera 'oblique' in the model \(cameras: side, tip\)$"):
        ClipOptions(camera="oblique").check(planar.physics.model)


def test_fit_view_keeps_points_inside_and_fills_the_frame():
    """fit_view on random points: every sphere inside FILL of the picture, one of them on the edge (tight)."""
    from boompump.render.camera import FILL, fit_view

    rng = np.random.default_rng(3)
    pts = rng.uniform([-5, -20, 0], [40, 20, 15], size=(200, 3))
    radii = rng.uniform(0, 1.0, 200)
    fwd = np.array([0.6, 0.5, -0.4])
    pos, rot = fit_view(pts, radii, fwd, 45.0, 16 / 9)
    rel = (pts - pos) @ rot
    depth = -rel[:, 2]
    ty = np.tan(np.radians(22.5))
    u = (np.abs(rel[:, 0]) + radii) / (depth - radii) / (ty * 16 / 9)
    v = (np.abs(rel[:, 1]) + radii) / (depth - radii) / ty
    assert depth.min() > radii.max()
    assert max(u.max(), v.max()) <= FILL + 1e-9
    assert max(u.max(), v.max()) > 0.9 * FILL  # not framed loosely
    np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(-rot[:, 2], fwd / np.linalg.norm(fwd), atol=1e-12)


# ----------------------------------------------------------------------------------------
# Mode-shape plots: the side and the top view for a spatial boom, the side view for a planar one


def _lines(ax):
    return [np.column_stack(line.get_data()) for line in ax.get_lines()]


def _normalised_shape(ax):
    """The mode's displaced line (the first after the equilibrium) minus the equilibrium, scaled to max |.| = 1."""
    lines = _lines(ax)
    disp = lines[1] - lines[0]
    return disp / np.abs(disp).max()


def test_mode_plots_spatial_side_and_top_view_planar_side_only(boom40):
    import matplotlib.pyplot as plt

    from boompump.boom.boomfile import load_boom
    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics
    from boompump.render.plots import plot_modes

    sp = BoomPhysics(load_boom("boom40-spatial"), "long-span")
    md = modes(sp, 12)
    kinds = list(md.kinds)
    lat, vert, tors = kinds.index("lateral"), kinds.index("vertical"), kinds.index("torsional")
    fig = plot_modes(sp, md, select=[lat, vert, tors])
    axes = [a for a in fig.axes if a.get_visible()]
    assert len(axes) == 6
    assert [a.get_ylabel() for a in axes] == ["z [m]", "y [m]"] * 3 and {a.get_xlabel() for a in axes} == {"x [m]"}
    (lat_side, lat_top), (vert_side, vert_top), (tors_side, tors_top) = zip(axes[::2], axes[1::2])
    span = 40.0

    def moved(ax):  # the largest displacement of the mode's (+) line off the boom's axis in the view (z or y), m
        lines = _lines(ax)
        return np.abs(lines[1][:, 1] - lines[0][:, 1]).max()

    # a lateral mode moves the boom in the top view, hardly in the side view; a vertical mode the other way round
    assert moved(lat_top) > 0.05 * span and moved(lat_side) < 0.1 * moved(lat_top)
    assert moved(vert_side) > 0.05 * span and moved(vert_top) < 1e-6 * span
    # a torsional mode leaves the axis nearly in place: the sections' ticks in the top view swing sideways
    ticks = _lines(tors_top)[2:]
    tick_sideways = max(np.abs(t[:, 1]).max() for t in ticks)
    assert tick_sideways > 0.05 * span and moved(tors_top) < 0.3 * tick_sideways
    assert "torsional" in tors_side.get_title() and "lateral" in lat_side.get_title()
    # the spatial vertical mode's side view is the planar model's first mode's (unchanged in-plane modes)
    pl = BoomPhysics(boom40, "long-span")
    fig_pl = plot_modes(pl, modes(pl, 4))
    axes_pl = [a for a in fig_pl.axes if a.get_visible()]
    assert len(axes_pl) == 4 and {a.get_ylabel() for a in axes_pl} == {"z [m]"}
    assert all(len(a.get_lines()) == 3 for a in axes_pl)
    a, b = _normalised_shape(axes_pl[0]), _normalised_shape(vert_side)
    assert min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-4
    plt.close(fig), plt.close(fig_pl)


def test_render_cli_defaults_to_the_oblique_camera_on_a_spatial_boom(tmp_path):
    out = tmp_path / "slew.mp4"
    p = _cli("render", "--scenario", "slew", "--duration", "0.5", "--fps", "4", "--width", "160", "--height", "96",
             "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["camera"] == "oblique"
    p = _cli("render", "--scenario", "slew", "--duration", "0.5", "--fps", "4", "--width", "160", "--height", "96",
             "--out", str(tmp_path / "side.mp4"), "--camera", "side", "--json")
    assert p.returncode == 0 and json.loads(p.stdout)["camera"] == "side", p.stderr
    _, frames = _decode_mp4(out)
    assert len(frames) == 2 and frames[0].std() > 10
