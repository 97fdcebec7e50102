"""Offscreen clips of a co-simulation (issue 5, "Clips"): H.264 MP4 or GIF, with an overlay and a deflection magnifier.

Frames are taken at the clip's rate (every 1/fps of simulated time, at the nearest coupling instant) through the
co-simulation's ``on_frame`` hook, so the physics runs at its own step and is never slowed or changed by the
rendering. Each frame is drawn from a separate render model and MjData:

* ``magnify`` K: in a display copy of qpos the elastic hinge angles (`BoomPhysics.flex_dofs`) are scaled by K, the
  main joints left as they are, and the pose is rebuilt with ``mj_fwdPosition`` (kinematics, tendons, cameras):
  the rigid motion stays true, the deflection of each link is K times larger; the clip says so. By default
  (``magnify_about="static"``) what is scaled is the deflection beyond the static sag of the start pose,
  q_flex_static + K (q_flex - q_flex_static): scaling the whole angle (``"rigid"``) also scales the gravity sag
  (about 0.3 degrees per hinge at long span), which at K = 50 curls the boom into the ground.
* ``pipe_pressure``: the pipe geoms of the render model are coloured by the concrete pressure along the line,
  P(s) = P_in - (P_in - rho g h) s / L - rho g (z_hi(s) - z_0) (linear friction drop to zero gauge pressure at
  the outlet, the static column on top).
* the overlay (PIL): simulated time, pump stroke frequency, inlet pressure, tip acceleration.

Offscreen OpenGL: ``MUJOCO_GL`` defaults to egl (set here when unset); when it is unset osmesa is tried next. If no
backend works the error is one `InputError` line saying what to install (CLI exit status 2).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from pathlib import Path

_GL_FROM_USER = bool(os.environ.get("MUJOCO_GL"))
os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco's GL context selection

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from boompump.errors import InputError  # noqa: E402
from boompump.render.camera import OBLIQUE, frame_oblique  # noqa: E402

FORMATS = (".mp4", ".gif")
PIPE_SCALE_PA = 100e5  # colour scale of --pipe-pressure: 0 .. 100 bar
_INSTALL_HINT = ("offscreen rendering needs EGL (libegl1/mesa) or OSMesa: apt-get install libegl1 libgl1-mesa-dri "
                 "(or libosmesa6), or set MUJOCO_GL to a working backend")


# ---------------------------------------------------------------------------------------------------- GL context
def _gl_context(width: int, height: int):
    """An offscreen GL context made current: MUJOCO_GL's backend, or egl then osmesa when it was not set by the user."""
    wanted = os.environ.get("MUJOCO_GL", "").lower().strip()
    backends = [wanted] if _GL_FROM_USER else ["egl", "osmesa"]
    errors = []
    for name in backends:
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            elif name == "osmesa":
                from mujoco.osmesa import GLContext
            elif name in ("glfw", "glx", "enable", "enabled", "on", "true", "1"):
                from mujoco.glfw import GLContext
            else:
                raise InputError(f"MUJOCO_GL={wanted!r}: unknown backend (use egl or osmesa)")
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx, name
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001 - ImportError, OSError, RuntimeError, EGL errors: try the next one
            errors.append(f"{name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    raise InputError(f"{_INSTALL_HINT} ({'; '.join(errors)})")


# ---------------------------------------------------------------------------------------------------- options
@dataclasses.dataclass(frozen=True)
class ClipOptions:
    """What a clip looks like. Validated once by `check`, against the render model."""

    out: Path = Path("clip.mp4")
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    camera: str | None = None  # None: `camera_name` (oblique for a spatial boom, else side)
    magnify: float = 1.0
    overlay: bool = True
    pipe_pressure: bool = False
    magnify_about: str = "static"  # or "rigid": scale the whole elastic angle, gravity sag included

    def check(self, model: mujoco.MjModel, option: str = "--out") -> None:
        """Every option against the model, the clip's location and the writer's packages, before any frame."""
        from boompump.io import check_output

        fmt = self.out.suffix.lower()
        if fmt not in FORMATS:
            raise InputError(f"{option} {str(self.out)!r}: unknown clip format {fmt or '(none)'!r} (use .mp4 or .gif)")
        check_output(self.out, option, "file")
        try:
            import imageio  # noqa: F401
            if fmt == ".mp4":
                import imageio_ffmpeg  # noqa: F401
        except ImportError as exc:
            raise InputError(f"{option}: writing {fmt} clips needs the {exc.name} package: "
                             f"pip install \"boompump[render]\"") from None
        w_max, h_max = model.vis.global_.offwidth, model.vis.global_.offheight
        for name, v, vmax in (("--width", self.width, w_max), ("--height", self.height, h_max)):
            if not (isinstance(v, (int, np.integer)) and 0 < v <= vmax):
                raise InputError(f"{name}: must be a whole number of pixels in 1..{vmax} (the offscreen framebuffer "
                                 f"is {w_max}x{h_max}), got {v}")
        if fmt == ".mp4" and (self.width % 2 or self.height % 2):
            raise InputError(f"--width/--height: H.264 needs even sizes, got {self.width}x{self.height}")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 240):
            raise InputError(f"--fps: must be a positive number of frames per second (at most 240), got {self.fps}")
        if not (math.isfinite(self.magnify) and self.magnify > 0):
            raise InputError(f"--magnify: must be a positive factor, got {self.magnify}")
        if self.magnify_about not in ("static", "rigid"):
            raise InputError(f"--magnify-about: static or rigid, got {self.magnify_about!r}")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name(model)) < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise InputError(f"--camera: no camera {self.camera!r} in the model (cameras: {', '.join(names)})")

    def camera_name(self, model: mujoco.MjModel) -> str:
        """The model camera the clip uses: ``camera``, or by default ``oblique`` where the model has it (a spatial
        boom: `boompump.render.camera`), else ``side``."""
        from boompump.render.camera import default_camera

        return default_camera(model) if self.camera is None else self.camera


# ---------------------------------------------------------------------------------------------------- writers
class _Writer:
    """Frames into a temporary file beside ``out``; ``close()`` renames it into place (atomic), ``abort()`` drops it."""

    def __init__(self, out: Path, fps: float):
        self.out = out
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=f".part{out.suffix.lower()}", dir=out.parent)
        except OSError as exc:
            raise InputError(f"--out {str(out)!r}: cannot write ({exc.strerror})") from None
        os.close(fd)
        self.tmp = Path(tmp)
        self.fps = fps
        self.n = 0
        self.gif = out.suffix.lower() == ".gif"
        if self.gif:
            self._frames = []  # palette images (1 byte per pixel); Pillow writes the GIF at the end
        else:
            import imageio.v2 as iio

            self._w = iio.get_writer(self.tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8,
                                     macro_block_size=1, pixelformat="yuv420p", ffmpeg_log_level="error")

    def append(self, rgb: np.ndarray) -> None:
        if self.gif:
            from PIL import Image

            self._frames.append(Image.fromarray(rgb).quantize(colors=128, method=Image.Quantize.MEDIANCUT))
        else:
            self._w.append_data(rgb)
        self.n += 1

    def close(self) -> Path:
        try:
            if self.gif:
                if not self._frames:
                    raise InputError("no frames to write")
                first = self._frames[0]
                first.save(self.tmp, format="GIF", save_all=True, append_images=self._frames[1:], loop=0,
                           duration=round(1000.0 / self.fps), optimize=False)
                self._frames = []
            else:
                self._w.close()
            os.chmod(self.tmp, 0o644)
            os.replace(self.tmp, self.out)
        finally:
            self.tmp.unlink(missing_ok=True)
        return self.out

    def abort(self) -> None:
        try:
            if not self.gif:
                self._w.close()
        except Exception:  # noqa: BLE001 - the partial file is dropped anyway
            pass
        self.tmp.unlink(missing_ok=True)


# ---------------------------------------------------------------------------------------------------- frames
def _pressure_rgba(p_pa: np.ndarray, out: np.ndarray) -> None:
    """Blue (0) -> yellow -> red (PIPE_SCALE_PA and above), written into out (n, 4)."""
    u = np.clip(p_pa / PIPE_SCALE_PA, 0.0, 1.0)
    out[:, 0] = np.clip(2.0 * u, 0.15, 1.0)
    out[:, 1] = np.where(u < 0.5, 0.3 + 1.2 * u, 1.8 - 1.6 * u)
    out[:, 2] = np.clip(1.0 - 2.0 * u, 0.0, 1.0)
    out[:, 3] = 1.0


class FrameRenderer:
    """Draws the state of a `CoSimulation` into RGB frames (a render copy of the model, its own MjData)."""

    def __init__(self, sim, options: ClipOptions):
        self.sim, self.opt = sim, options
        physics = sim.physics
        m = physics.model
        options.check(m)
        self.model = m.__copy__()  # geom colours of the pipe are changed here only
        # llvmpipe (EGL on a CPU) spends most of a frame on shadows and 4x multisampling: 1280x720 goes from
        # 425 ms to 115 ms a frame without shadows at 2x (the ground shadow adds nothing to a side view).
        self.model.vis.quality.offsamples = 2
        self.data = mujoco.MjData(self.model)
        w, h = options.width, options.height
        self._gl, self.backend = _gl_context(w, h)
        self._ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._scene = mujoco.MjvScene(self.model, maxgeom=2000)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._vopt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera = options.camera_name(m)
        self._cam.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, self.camera)
        if self.camera == OBLIQUE:  # framed once for the scenario's slew, in the render copy only
            np.copyto(self.data.qpos, physics.data.qpos)
            mujoco.mj_fwdPosition(self.model, self.data)
            frame_oblique(self.model, self.data, sim, w / h)
        self._viewport = mujoco.MjrRect(0, 0, w, h)
        self._rgb = np.zeros((h, w, 3), dtype=np.uint8)
        self._qpos = np.zeros(m.nq)
        self._flex_qadr = np.array([m.jnt_qposadr[m.dof_jntid[v]] for v in physics.flex_dofs], dtype=int)
        # the static sag of the start pose (the co-simulation starts in its trimmed equilibrium)
        self._flex_static = physics.data.qpos[self._flex_qadr].copy() if options.magnify_about == "static" \
            else np.zeros(len(self._flex_qadr))
        self._flex = np.zeros(len(self._flex_qadr))
        # pipe geoms in flow order (one per piece, as the coupling's pipe points 2..)
        self._pipe_geoms = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)}_pipe")
                                     for b in sim.coupling.piece_bodies], dtype=int)
        self._pipe_rgba = np.zeros((len(self._pipe_geoms), 4))
        self._rho_g = sim.coupling.pump_params.concrete_density_kg_m3 * 9.81
        sched = sim.scenario.pump
        self._f_nominal = 0.0
        if sched is not None and sched.stroke_frequency_hz is not None:
            self._f_nominal = sched.stroke_frequency_hz
        elif sched is not None:  # an oil-flow schedule: the flow is proportional to the stroke frequency
            q_ref = sim.oil_flow_for(0.1)
            self._f_nominal = 0.1 * sim.nominal_oil_flow_m3_s / q_ref if q_ref > 0 else 0.0
        self._font = None
        self.render_wall_s = 0.0

    def close(self) -> None:
        if self._gl is not None:
            self._ctx.free()
            self._gl.free()
            self._gl = None

    # ------------------------------------------------------------------ read-outs for the overlay and colours
    def stroke_frequency_hz(self, t: float) -> float:
        sched = self.sim.scenario.pump
        if sched is None:
            return 0.0
        return sched.frequency_at(t, self._f_nominal) * sched.ramp(t)

    def pipe_pressures_pa(self) -> np.ndarray:
        """Concrete pressure at each piece's pipe point (gauge), Pa."""
        pts = self.sim.coupling.path_points_m
        seg = np.hypot(*np.diff(pts, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        z0 = pts[0, 1]
        zhi = np.maximum.accumulate(pts[:, 1])
        head = zhi[-1] - z0
        p_in = self.sim.pump.inlet_pressure_pa()
        p = p_in - (p_in - self._rho_g * head) * s / max(s[-1], 1e-9) - self._rho_g * (zhi - z0)
        return np.maximum(p[self.sim.coupling.piece_point_index], 0.0)  # the links' pieces' distal points

    # ------------------------------------------------------------------ one frame
    def render(self, t: float) -> np.ndarray:
        t0 = time.perf_counter()
        m, d = self.model, self.data
        src = self.sim.physics.data
        q = self._qpos
        np.copyto(q, src.qpos)
        if self.opt.magnify != 1.0:  # q_static + K (q - q_static)
            f = self._flex
            np.take(q, self._flex_qadr, out=f)
            f -= self._flex_static
            f *= self.opt.magnify
            f += self._flex_static
            q[self._flex_qadr] = f
        np.copyto(d.qpos, q)
        d.time = src.time
        mujoco.mj_fwdPosition(m, d)
        if self.opt.pipe_pressure:
            _pressure_rgba(self.pipe_pressures_pa(), self._pipe_rgba)
            m.geom_rgba[self._pipe_geoms] = self._pipe_rgba
        mujoco.mjv_updateScene(m, d, self._vopt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._viewport, self._scene, self._ctx)
        mujoco.mjr_readPixels(self._rgb, None, self._viewport, self._ctx)
        frame = np.flipud(self._rgb)
        if self.opt.overlay:
            frame = self._overlay(frame, t)
        self.render_wall_s += time.perf_counter() - t0
        return np.ascontiguousarray(frame)

    def overlay_lines(self, t: float) -> list[str]:
        sim = self.sim
        nl = sim.boom.n_links
        a = sim.physics.tip_acceleration_m_s2(nl)
        lines = [
            f"t = {t:6.2f} s",
            f"pump {self.stroke_frequency_hz(t):.2f} strokes/s",
            f"inlet {sim.pump.inlet_pressure_pa() / 1e5:5.1f} bar",
            f"tip accel {math.hypot(a[0], a[1]):5.2f} m/s^2",
        ]
        if sim.physics.slew_actuator >= 0:
            lines.append(f"slew {math.degrees(sim.physics.slew_angle_rad()):6.1f} deg")
        if self.opt.magnify != 1.0:
            lines.append(f"deflection x {self.opt.magnify:g}")
        if self.opt.pipe_pressure:
            lines.append(f"pipe: blue 0 .. red {PIPE_SCALE_PA / 1e5:.0f} bar")
        return lines

    def _overlay(self, frame: np.ndarray, t: float) -> np.ndarray:
        from PIL import Image, ImageDraw, ImageFont

        h = self.opt.height
        size = max(10, round(h / 30))
        if self._font is None:
            try:
                self._font = ImageFont.load_default(size=size)
            except TypeError:  # Pillow < 10.1
                self._font = ImageFont.load_default()
        img = Image.fromarray(frame)
        draw = ImageDraw.Draw(img, "RGBA")
        lines = self.overlay_lines(t)
        pad = max(4, size // 3)
        line_h = round(size * 1.25)
        box_w = max(draw.textlength(s, font=self._font) for s in lines) + 2 * pad
        draw.rectangle([pad, pad, pad + box_w, pad + 2 * pad + line_h * len(lines)], fill=(0, 0, 0, 140))
        for i, s in enumerate(lines):
            colour = (255, 210, 90) if s.startswith("deflection") else (255, 255, 255)
            draw.text((2 * pad, 2 * pad + i * line_h), s, fill=colour, font=self._font)
        return np.asarray(img)


class ClipRecorder:
    """The co-simulation's ``on_frame`` hook: renders and writes ``n_frames`` frames, one every 1/fps s."""

    def __init__(self, sim, options: ClipOptions, duration_s: float):
        self.options = options
        self.n_frames = max(int(round(duration_s * options.fps)), 1)
        self.frame_every_s = 1.0 / options.fps
        self.renderer = FrameRenderer(sim, options)
        try:
            self.writer = _Writer(options.out, options.fps)
        except BaseException:
            self.renderer.close()
            raise

    def __call__(self, t: float) -> None:
        if self.writer.n < self.n_frames:
            self.writer.append(self.renderer.render(t))

    def close(self) -> Path:
        try:
            return self.writer.close()
        finally:
            self.renderer.close()

    def abort(self) -> None:
        self.writer.abort()
        self.renderer.close()

    def info(self) -> dict:
        o = self.options
        r = self.renderer
        return {"clip": str(o.out), "frames": self.writer.n, "fps": o.fps, "width": o.width, "height": o.height,
                "camera": r.camera, "magnify": o.magnify, "gl_backend": r.backend,
                "render_wall_time_s": round(r.render_wall_s, 3),
                "render_frames_per_s": round(self.writer.n / r.render_wall_s, 2) if r.render_wall_s > 0 else None}


def run_with_clip(sim, options: ClipOptions, progress=None):
    """Run a `CoSimulation` while recording a clip: (Results, clip info dict). The clip is written atomically."""
    rec = ClipRecorder(sim, options, sim.scenario.duration_s)
    try:
        results = sim.run(progress, on_frame=rec, frame_every_s=rec.frame_every_s)
        rec.close()
    except BaseException:
        rec.abort()
        raise
    return results, rec.info()


def render(scenario=None, *, config: str | None = None, pump_frequency_hz: float | None = None,
           duration_s: float | None = None, out="clip.mp4", width: int = 1280, height: int = 720, fps: float = 30.0,
           camera: str | None = None, magnify: float = 1.0, overlay: bool = True, pipe_pressure: bool = False,
           magnify_about: str = "static", progress: bool | None = None) -> Path:
    """Co-simulate a scenario and write a clip of it; returns the clip's path.

    Parameters
    ----------
    scenario : Scenario, str or Path, optional
        A `Scenario`, a scenario file or a built-in name; default steady pumping in ``config`` at
        ``pump_frequency_hz`` (default 0.40 Hz).
    duration_s : float, optional
        Simulated time, s (default the scenario's, or 10 s for steady pumping).
    out : str or Path
        ``.mp4`` (H.264) or ``.gif``.
    width, height : int
        Pixels, at most the model's offscreen framebuffer (1280 x 720).
    fps : float
        Frames per simulated second (and playback rate).
    camera : str, optional
        A camera of the model: ``side`` (whole boom, side view), ``tip`` (tracks the tip) or, on a spatial boom,
        ``oblique`` (a 3-D view framed to keep the whole boom in view through the scenario's slew,
        `boompump.render.camera`); default ``oblique`` on a spatial boom, else ``side``.
    magnify : float
        Factor on the elastic deflection of each link (the rigid motion stays true); ``magnify_about`` "static"
        (default) scales the deflection beyond the start pose's static sag, "rigid" the whole elastic angle.
    pipe_pressure : bool
        Colour the pipe by concrete pressure (blue 0 .. red 100 bar).
    """
    from boompump.cosim.simulation import CoSimulation

    sc = _scenario(scenario, config, pump_frequency_hz, duration_s)
    options = ClipOptions(Path(out), width, height, fps, camera, float(magnify), overlay, pipe_pressure, magnify_about)
    sim = CoSimulation(sc)
    _, info = run_with_clip(sim, options, progress)
    return Path(info["clip"])


def _scenario(scenario, config, pump_frequency_hz, duration_s, pump_file=None):
    from boompump.cosim.scenario import scenario_from_options

    return scenario_from_options(scenario, config, pump_frequency_hz, duration_s, default_duration_s=10.0,
                                 pump_file=pump_file)
