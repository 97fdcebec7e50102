"""The boom's realistic sensors as one named vector: what a controller on the machine can measure.

A truck-mounted boom carries, and a controller may read (units SI, names carry them):

* ``<link>_inclination_rad``: an inclinometer on every link (mid-span, angle of the link axis from horizontal in
  the boom's plane, `in_plane_inclination_rad`);
* ``cylinder<j>_force_n``: each cylinder's force from its two chamber-pressure transducers (positive pushing);
* ``cylinder<j>_stroke_m``: each cylinder's stroke transducer (extension beyond retracted);
* ``<link>_tip_acceleration_{x,z}_m_s2``: accelerometers at the tips of links 3 and 5 (in the boom's plane: z up,
  x the horizontal heading of the boom plane; gravity removed, as the inclinometer of the same link lets the
  machine do).

The boom's plane is the world x-z plane of a planar boom and, on a spatial boom with a slew drive (issue 16), the
turret's vertical plane: x is the turret's heading h = (cos ψ, sin ψ, 0), ψ the slew angle (the sensor
``slew_angle``, read from the same ``sensordata`` row as the others, so a recorded row converts as the live one).
An inclinometer then reads atan2(a_z, a_x cos ψ + a_y sin ψ) of its frame's x axis a, a horizontal accelerometer
axis a_x cos ψ + a_y sin ψ: every in-plane reading of a boom slewed by ψ is the unslewed boom's (rotation about the
vertical commutes with gravity), so the vertical controllers, designed on the linear model at any slew, see the same
signals at every slew. On a planar boom (and at ψ = 0 exactly) the formulas are atan2(a_z, a_x) and a_x bit for bit.
A link pointing back past the vertical (a_x cos ψ + a_y sin ψ < 0, m-fold's last link under sag) keeps its angle
beyond ±90°, which atan2(a_z, hypot(a_x, a_y)) would fold back.

Why the turret's plane and not the angle of a from the horizontal plane, asin(a_z): the two differ only by the link's
out-of-plane angle β (lateral bending, twist), by about β² tan(θ)/2 (6e-6 rad at β = 1 mrad in high-reach, θ = 85°;
the sensor noise is 1.75e-4 rad); the in-plane one is what the spatial boom's inclinometer rows always measured at
slew 0 (its linear model and the vertical designs on it are unchanged) and is blind to the turret's heading at
every slew, so a design at one slew holds at all. A tilting chassis ([base]) turns the turret's horizontal heading off
(cos ψ, sin ψ) by a second-order angle (roll x pitch), neglected.

`SensorBus.read` fills a preallocated vector from ``MjData.sensordata`` (no allocation): after ``mj_step`` the
sensor data are those computed at the start of the last step, i.e. one physics step (1 ms) old, a realistic
acquisition latency; after ``mj_forward`` they are those of the current state. The same read-out defines the
outputs of the linear models (`boompump.coupling.linear_model`), so model and simulation measure the same thing.
`SensorNoise` is the sensors' noise model (the controllers' Kalman designs and the co-simulation's control loop
share it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


def in_plane_inclination_rad(axis, slew_rad: float | None = None) -> float:
    """An inclinometer's reading (rad, from horizontal) of its frame's world x axis ``axis`` (3,): atan2(a_z, a_x) on a
    planar boom (``slew_rad`` None), atan2(a_z, a_x cos ψ + a_y sin ψ) in the plane of a turret slewed by ψ (rad)
    (the module doc)."""
    if slew_rad is None:
        return math.atan2(axis[2], axis[0])
    return math.atan2(axis[2], axis[0] * math.cos(slew_rad) + axis[1] * math.sin(slew_rad))


def in_plane_horizontal(vector, slew_rad: float | None = None) -> float:
    """The horizontal component of a world vector (3,) in the boom's plane: v_x on a planar boom (``slew_rad`` None),
    v_x cos ψ + v_y sin ψ on a turret slewed by ψ (rad) (the module doc)."""
    if slew_rad is None:
        return float(vector[0])
    return float(vector[0] * math.cos(slew_rad) + vector[1] * math.sin(slew_rad))


class SensorBus:
    """Named realistic sensor vector of a `BoomPhysics` (see the module doc for the signals)."""

    def __init__(self, physics):
        m = physics.model
        boom = physics.boom
        self.physics = physics

        def adr(name):
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            return int(m.sensor_adr[sid])

        names, units = [], []
        self._incl = np.array([adr(f"{link.name}_inclinometer") for link in boom.links])
        names += [f"{link.name}_inclination_rad" for link in boom.links]
        units += ["rad"] * boom.n_links
        joints = physics.cylinder_joints
        self._force = np.array([adr(f"cylinder{j}_force") for j in joints])
        names += [f"cylinder{j}_force_n" for j in joints]
        units += ["N"] * len(joints)
        self._length = np.array([adr(f"cylinder{j}_length") for j in joints])
        self._retracted = np.array([boom.joints[j].cylinder.retracted_length_m for j in joints])
        names += [f"cylinder{j}_stroke_m" for j in joints]
        units += ["m"] * len(joints)
        tips = sorted({min(2, boom.n_links - 1), boom.n_links - 1})
        acc = []
        for i in tips:
            a = adr(f"{boom.links[i].name}_tip_linacc")
            acc += [a, a + 2]
            names += [f"{boom.links[i].name}_tip_acceleration_x_m_s2", f"{boom.links[i].name}_tip_acceleration_z_m_s2"]
            units += ["m s-2", "m s-2"]
        self._acc = np.array(acc)
        g = m.opt.gravity
        self._g = np.tile([g[0], g[2]], len(tips))
        # a slewing turret: the slew angle's sensordata address (-1: the boom's plane is the world x-z plane)
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "slew_angle")
        self._slew = int(m.sensor_adr[sid]) if (not boom.planar and sid >= 0) else -1
        self._iy = self._incl + 1  # y components of each inclinometer axis
        self._ax_at = np.arange(0, len(acc), 2)  # the x accelerometers' places in the acceleration group
        self._ax_rows = self._acc[self._ax_at]
        self._ay_rows = self._ax_rows + 1
        self._gxy = (float(g[0]), float(g[1]))
        self._ty = np.zeros(boom.n_links)
        self._ax = np.zeros(len(tips))
        self._ay = np.zeros(len(tips))
        self.names = tuple(names)
        self.units = tuple(units)
        self.n = len(names)
        n_l, n_c = boom.n_links, len(joints)
        self.groups = {  # signal group -> slice of the vector
            "inclination": slice(0, n_l),
            "cylinder_force": slice(n_l, n_l + n_c),
            "cylinder_stroke": slice(n_l + n_c, n_l + 2 * n_c),
            "tip_acceleration": slice(n_l + 2 * n_c, self.n),
        }
        self._ix = self._incl  # x-axis components (x, z) of each inclinometer frame
        self._iz = self._incl + 2
        self._tx = np.zeros(n_l)
        self._tz = np.zeros(n_l)
        self._out = np.zeros(self.n)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown sensor {name!r}; known: {', '.join(self.names)}") from None

    def from_sensordata(self, rows: np.ndarray) -> np.ndarray:
        """The sensor vectors of many recorded ``sensordata`` rows at once, (n, self.n) (post-processing; allocates)."""
        rows = np.atleast_2d(rows)
        out = np.empty((rows.shape[0], self.n))
        gi = self.groups
        acc = rows[:, self._acc] + self._g
        if self._slew < 0:
            out[:, gi["inclination"]] = np.arctan2(rows[:, self._iz], rows[:, self._ix])
        else:  # the boom's plane turns with the slew (the module doc)
            c, s = np.cos(rows[:, self._slew])[:, None], np.sin(rows[:, self._slew])[:, None]
            out[:, gi["inclination"]] = np.arctan2(rows[:, self._iz], rows[:, self._ix] * c + rows[:, self._iy] * s)
            gx, gy = self._gxy
            acc[:, self._ax_at] = (rows[:, self._ax_rows] * c + rows[:, self._ay_rows] * s) + (gx * c + gy * s)
        out[:, gi["cylinder_force"]] = rows[:, self._force]
        out[:, gi["cylinder_stroke"]] = rows[:, self._length] - self._retracted
        out[:, gi["tip_acceleration"]] = acc
        return out

    def read(self, out: np.ndarray | None = None) -> np.ndarray:
        """The sensor vector from the current ``sensordata`` (into ``out``, or an internal buffer)."""
        out = self._out if out is None else out
        sd = self.physics.data.sensordata
        gi = self.groups
        np.take(sd, self._ix, out=self._tx)
        np.take(sd, self._iz, out=self._tz)
        if self._slew >= 0:  # the boom's plane turns with the slew (the module doc)
            psi = sd[self._slew]
            cos_psi, sin_psi = math.cos(psi), math.sin(psi)
            np.take(sd, self._iy, out=self._ty)
            self._tx *= cos_psi
            self._ty *= sin_psi
            self._tx += self._ty
        np.arctan2(self._tz, self._tx, out=out[gi["inclination"]])
        np.take(sd, self._force, out=out[gi["cylinder_force"]])
        s = out[gi["cylinder_stroke"]]
        np.take(sd, self._length, out=s)
        s -= self._retracted
        a = out[gi["tip_acceleration"]]
        np.take(sd, self._acc, out=a)
        a += self._g
        if self._slew >= 0:
            np.take(sd, self._ax_rows, out=self._ax)
            np.take(sd, self._ay_rows, out=self._ay)
            self._ax *= cos_psi
            self._ay *= sin_psi
            self._ax += self._ay
            self._ax += self._gxy[0] * cos_psi + self._gxy[1] * sin_psi
            a[self._ax_at] = self._ax
        return out


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian noise on each sensor group (standard deviations per sample, SI units).

    Defaults are of industrial sensors: MEMS inclinometers ±0.01°; pressure transducers 0.1 % of 400 bar on each
    chamber, independent, so the force F = p_piston A_piston − p_rod A_annulus has the noise σ_p √(A_piston² +
    A_annulus²) (about 4 kN on the main cylinder); magnetostrictive stroke transducers 0.1 mm; MEMS accelerometers
    0.02 m/s².
    """

    inclination_rad: float = 1.75e-4
    pressure_pa: float = 4.0e4
    stroke_m: float = 1.0e-4
    acceleration_m_s2: float = 0.02
    seed: int = 0

    def std_for(self, names, force_areas_m2: dict[str, float]) -> np.ndarray:
        """Per-sensor standard deviations for sensor names of `boompump.boom.sensors` (``force_areas_m2``: for each
        ``cylinder<j>``, √(A_piston² + A_annulus²), which turns the chambers' pressure noise into force noise)."""
        s = np.zeros(len(names))
        for i, n in enumerate(names):
            if n.endswith("_inclination_rad"):
                s[i] = self.inclination_rad
            elif n.endswith("_force_n"):
                s[i] = self.pressure_pa * force_areas_m2[n.split("_")[0]]
            elif n.endswith("_stroke_m"):
                s[i] = self.stroke_m
            elif n.endswith("_m_s2"):
                s[i] = self.acceleration_m_s2
            else:
                raise KeyError(f"no noise model for sensor {n!r}")
        return s

    def scaled(self, factor: float) -> "SensorNoise":
        return SensorNoise(self.inclination_rad * factor, self.pressure_pa * factor, self.stroke_m * factor,
                           self.acceleration_m_s2 * factor, self.seed)


def force_noise_areas(boom, cylinder_joints) -> dict[str, float]:
    """For each ``cylinder<j>``: √(A_piston² + A_annulus²), m² (see `SensorNoise`)."""
    return {f"cylinder{j}": float(np.hypot(boom.joints[j].cylinder.piston_area_m2, boom.joints[j].cylinder.annulus_area_m2))
            for j in cylinder_joints}
