"""What every controller shares: the interface (`LinearController`), the sampled plant and the closed loop.

A controller is a discrete-time linear system (the designs in this package all are) that sees only the sensor
vector of `boompump.boom.sensors` (no simulator state), at its own sample time, and returns stroke-command
corrections (m) added to the operator's commands:

    x_c[n+1] = A_c x_c[n] + B_y (y[n] − y_ref) + B_u u_applied[n]
    u[n]     = C_c x_c[n] + D_y (y[n] − y_ref)

``u_applied`` is the correction actually applied after the loop's saturation (an estimator-based design uses it,
so a saturated actuator does not wind its estimate up; designs without an estimator have B_u = 0). Linear
designs share this form, so they share one runtime (`LinearController`), one closed-loop analysis
(`closed_loop_poles`) and one interpolation (`boompump.controllers.scheduling`).

In the co-simulation a controller runs inside `boompump.cosim.control_loop.ControlLoop`: sensor noise
(`boompump.boom.sensors.SensorNoise`) on the measurement, the correction limited
(`boompump.boom.cylinders.ActuatorLimits`) and held until the next sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_SAMPLE_TIME_S = 0.01  # 100 Hz


@dataclass
class LinearController:
    """A linear discrete-time controller in the form of the module doc (the runtime of every design here)."""

    name: str
    sample_time_s: float
    A: np.ndarray
    B_y: np.ndarray
    B_u: np.ndarray
    C: np.ndarray
    D_y: np.ndarray
    y_ref: np.ndarray
    sensor_names: tuple[str, ...]
    description: str = ""
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.x = np.zeros(self.A.shape[0])
        self._e = np.zeros(len(self.y_ref))
        self._u = np.zeros(self.C.shape[0])
        self._u2 = np.zeros(self.C.shape[0])
        self._tmp = np.zeros(self.A.shape[0])
        self._tmp2 = np.zeros(self.A.shape[0])

    @property
    def n_commands(self) -> int:
        return self.C.shape[0]

    def reset(self, y: np.ndarray | None = None) -> None:
        """Start at rest, or in the steady state that holding the measurement ``y`` would give (a bumpless start)."""
        self.x[:] = 0.0
        if y is None:
            return
        e = np.asarray(y) - self.y_ref
        M = np.eye(len(self.x)) - self.A - self.B_u @ self.C
        self.x[:] = np.linalg.solve(M, (self.B_y + self.B_u @ self.D_y) @ e)

    def output(self, y: np.ndarray) -> np.ndarray:
        """The correction for the measurement ``y`` (before limits); call `advance` with what was applied."""
        np.subtract(y, self.y_ref, out=self._e)
        np.dot(self.C, self.x, out=self._u)
        np.dot(self.D_y, self._e, out=self._u2)
        self._u += self._u2
        return self._u

    def advance(self, u_applied: np.ndarray) -> None:
        """The controller's state update with the last measurement and the correction actually applied."""
        np.dot(self.A, self.x, out=self._tmp)
        np.dot(self.B_y, self._e, out=self._tmp2)
        self._tmp += self._tmp2
        np.dot(self.B_u, u_applied, out=self._tmp2)
        self._tmp += self._tmp2
        self.x[:] = self._tmp


def natural_frequencies_hz(A: np.ndarray, count: int = 2) -> np.ndarray:
    """The lowest ``count`` natural frequencies |λ|/2π of a continuous system matrix's oscillatory poles, Hz."""
    lam = np.linalg.eigvals(A)
    return np.sort(np.abs(lam[lam.imag > 1e-9]))[:count] / (2 * np.pi)


def discrete_plant(lin, sample_time_s: float):
    """The boom's `Linearization` sampled at the controller's rate (zero-order hold): (A, B_u, B_w, C, D_u, D_w)."""
    import control

    sysd = control.sample_system(lin.statespace(), sample_time_s, "zoh")
    nu = lin.n_commands
    return sysd.A, sysd.B[:, :nu], sysd.B[:, nu:], sysd.C, sysd.D[:, :nu], sysd.D[:, nu:]


def closed_loop_poles(lin, controller: LinearController, plant=None) -> np.ndarray:
    """Continuous-equivalent poles s = ln(z)/T of the sampled boom with the controller (no noise, no limits);
    ``plant``: `discrete_plant(lin, T)` if already computed."""
    T = controller.sample_time_s
    A, Bu, _, C, Du, _ = plant if plant is not None else discrete_plant(lin, T)
    if np.abs(Du).max() > 1e-9 * max(np.abs(C).max(), 1.0):
        raise ValueError("closed_loop_poles: the plant has a direct feedthrough from the commands")
    Ac, By, Bc, Cc, Dy = controller.A, controller.B_y, controller.B_u, controller.C, controller.D_y
    top = np.hstack([A + Bu @ Dy @ C, Bu @ Cc])
    bottom = np.hstack([By @ C + Bc @ Dy @ C, Ac + Bc @ Cc])
    z = np.linalg.eigvals(np.vstack([top, bottom]))
    return np.log(z.astype(complex)) / T


def first_mode_damping(poles: np.ndarray, f1_hz: float, f2_hz: float) -> float:
    """Lowest damping ratio among the closed-loop poles whose natural frequency lies between 0.3 f1 and the midpoint
    of f1 and f2 (the open-loop first two natural frequencies): the first mode's damping, whatever the controller
    made of it (a real pole counts as ζ = 1)."""
    wn = np.abs(poles)
    band = (wn > 2 * np.pi * 0.3 * f1_hz) & (wn < 2 * np.pi * 0.5 * (f1_hz + f2_hz))
    if not band.any():
        return 1.0
    z = -poles[band].real / wn[band]
    return float(z.min())
