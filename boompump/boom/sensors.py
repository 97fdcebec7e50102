"""The boom's realistic sensors as one named vector: what a controller on the machine can measure.

A truck-mounted boom carries, and a controller may read (units SI, names carry them):

* ``<link>_inclination_rad``: an inclinometer on every link (mid-span, angle of the link axis from horizontal);
* ``cylinder<j>_force_n``: each cylinder's force from its two chamber-pressure transducers (positive pushing);
* ``cylinder<j>_stroke_m``: each cylinder's stroke transducer (extension beyond retracted);
* ``<link>_tip_acceleration_{x,z}_m_s2``: accelerometers at the tips of links 3 and 5 (world frame, gravity
  removed, as the inclinometer of the same link lets the machine do).

`SensorBus.read` fills a preallocated vector from ``MjData.sensordata`` (no allocation): after ``mj_step`` the
sensor data are those computed at the start of the last step, i.e. one physics step (1 ms) old, a realistic
acquisition latency; after ``mj_forward`` they are those of the current state. The same read-out defines the
outputs of the linear models (`boompump.coupling.linear_model`), so model and simulation measure the same thing.
`SensorNoise` is the sensors' noise model (the controllers' Kalman designs and the co-simulation's control loop
share it).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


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
        out[:, gi["inclination"]] = np.arctan2(rows[:, self._iz], rows[:, self._ix])
        out[:, gi["cylinder_force"]] = rows[:, self._force]
        out[:, gi["cylinder_stroke"]] = rows[:, self._length] - self._retracted
        out[:, gi["tip_acceleration"]] = rows[:, self._acc] + self._g
        return out

    def read(self, out: np.ndarray | None = None) -> np.ndarray:
        """The sensor vector from the current ``sensordata`` (into ``out``, or an internal buffer)."""
        out = self._out if out is None else out
        sd = self.physics.data.sensordata
        gi = self.groups
        np.take(sd, self._ix, out=self._tx)
        np.take(sd, self._iz, out=self._tz)
        np.arctan2(self._tz, self._tx, out=out[gi["inclination"]])
        np.take(sd, self._force, out=out[gi["cylinder_force"]])
        s = out[gi["cylinder_stroke"]]
        np.take(sd, self._length, out=s)
        s -= self._retracted
        a = out[gi["tip_acceleration"]]
        np.take(sd, self._acc, out=a)
        a += self._g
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
