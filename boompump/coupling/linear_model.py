"""Linear state-space models of the boom from the MuJoCo model itself, as python-control `StateSpace` systems.

About the static equilibrium of a configuration (`BoomPhysics.set_configuration`), the model's continuous-time
dynamics are differentiated by central finite differences of MuJoCo's own forward dynamics (``mj_forward``):

    state  x = (q, q̇, a)        joint angles (rad), their rates (rad/s), the valves' stroke set-points (m)
    ẋ = A x + B_u u + B_w w       u: cylinder stroke commands (m), w: pipe-force disturbance signals
    y = C x + D_u u + D_w w       the realistic sensors of `boompump.boom.sensors` (the same read-out the simulation uses)

* q̈ is MuJoCo's ``qacc`` with the explicit Rayleigh α M q̇ term of eq. (5) written into ``qfrc_applied`` exactly
  as `BoomPhysics.step` does (so A holds everything the simulation integrates, α, β K, joint dampers, the locked
  oil columns k_oil and gravity's geometric stiffness; the same M, R, K as `boompump.boom.modal`);
* ȧ is the valve lag ``(u − a)/τ`` of the cylinders' ``filterexact`` dynamics (MuJoCo's ``act_dot``);
* w are the three pump signals whose products with fixed geometric patterns are, exactly, the pipe forces on the
  equilibrium path (`boompump.coupling.linear_response.force_patterns`): ``pipe_friction_gradient_pa_m`` (concrete friction
  gradient f, on the segments), ``pipe_dynamic_pressure_pa`` (dynamic inlet pressure plus momentum flux p', on the
  bends) and ``pipe_pressure_gradient_pa_m`` (pressure gradient g along the line, on the bends), mapped to
  generalised forces through the point Jacobians.

The matrices are deviations about the operating point: `Linearization` keeps x0, u0, y0 with them.
`linearize` returns the `control.StateSpace` with named states, inputs and outputs, continuous or sampled (zero-
order hold at ``dt_s``), optionally reduced to its first n structural modes (`modal_truncation`).

A spatial boom (`planar = false`, issue 16) with a slew drive has one more input and two more outputs: the slew
angle command ``slew_angle_command_rad`` (rad; the control of the position-servo actuator ``slew``, after the stroke
commands and before the disturbances), and the lateral tip accelerations ``<link>_tip_acceleration_lateral_m_s2`` of
links 3 and 5 (after the sensors of the bus): the tip sites' accelerations along the boom plane's normal (the
turret's y axis at the equilibrium; gravity has no component along it, so a lateral accelerometer needs no
correction to first order). The slew servo's torque k (u − ψ) acts at once, so the outputs have a direct
feedthrough D from the slew command (the cylinders' commands pass through the valve lag and have none). A planar
boom's model is unchanged. `vertical_submodel` is a spatial model as the cylinders see it (their commands, the
bus's sensors, the in-plane states): what the vertical controllers design on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import control
import mujoco
import numpy as np

from boompump.boom.boomfile import Boom, load_boom
from boompump.boom.physics import BoomPhysics
from boompump.boom.sensors import SensorBus

DISTURBANCES = ("pipe_friction_gradient_pa_m", "pipe_dynamic_pressure_pa", "pipe_pressure_gradient_pa_m")
SLEW_INPUT = "slew_angle_command_rad"  # a spatial boom's slew drive command (the actuator ``slew``'s control)


def lateral_output_name(link: str) -> str:
    """The linear model's lateral tip-acceleration output of a link (spatial booms)."""
    return f"{link}_tip_acceleration_lateral_m_s2"


@dataclass(frozen=True)
class Linearization:
    """Continuous-time linear model about an equilibrium (deviation variables) and its operating point."""

    A: np.ndarray
    B: np.ndarray  # (nx, n_commands + n_disturbances): commands first
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray  # trimmed stroke commands, m
    y0: np.ndarray  # sensor values at the equilibrium
    n_commands: int
    n_q: int  # number of joint coordinates (states are q, q̇, then the valve states)
    force_noise_areas_m2: tuple[tuple[str, float], ...] = ()  # ("cylinder<j>", √(A_p² + A_a²)): pressure noise -> force

    def input_index(self, name: str) -> int:
        """The column of an input (e.g. `SLEW_INPUT`) in B and D."""
        if name not in self.input_names:
            raise KeyError(f"no input {name!r}; inputs: {', '.join(self.input_names)}")
        return self.input_names.index(name)

    def statespace(self, dt_s: float | None = None, commands_only: bool = False) -> control.StateSpace:
        """The python-control system (continuous, or zero-order-hold sampled at ``dt_s``)."""
        B, D, inputs = self.B, self.D, self.input_names
        if commands_only:
            B, D, inputs = B[:, : self.n_commands], D[:, : self.n_commands], inputs[: self.n_commands]
        sys = control.ss(self.A, B, self.C, D, states=list(self.state_names), inputs=list(inputs),
                         outputs=list(self.output_names), name="boom")
        return sys if dt_s is None else control.sample_system(sys, dt_s, "zoh", name="boom")


def linearize_physics(physics: BoomPhysics, eps: float = 1e-6, pump_params=None) -> Linearization:
    """Linearise the boom about the current state of ``physics`` (a static equilibrium); the state is restored.
    ``pump_params``: the pump whose pipe (bore, concrete density) scales the disturbance inputs (default: defaults)."""
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.pump.config import load_pump
    from boompump.coupling.linear_response import pattern_generalised_forces

    m, d = physics.model, physics.data
    if m.nq != m.nv:
        raise ValueError("linearize: the boom model must have hinge joints only (nq == nv)")
    nv, na, nu = m.nv, m.na, m.nu
    bus = SensorBus(physics)
    lateral = _lateral_readout(physics, bus)
    saved = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(), d.qfrc_applied.copy(),
             d.xfrc_applied.copy())
    d.xfrc_applied[:] = 0.0
    coupling = PipeCoupling(physics, pump_params if pump_params is not None else load_pump())
    G = pattern_generalised_forces(physics, coupling)  # (nv, 3)
    alpha = physics.alpha_per_s
    mv = np.zeros(nv)

    def evaluate(w: np.ndarray):
        mujoco.mj_forward(m, d)
        mujoco.mj_mulM(m, d, mv, d.qvel)
        d.qfrc_applied[:] = -alpha * mv + G @ w
        mujoco.mj_forward(m, d)
        y = bus.read().copy()
        if lateral is not None:
            y = np.concatenate([y, lateral[1] @ d.sensordata[lateral[0]]])
        return np.concatenate([d.qvel, d.qacc, d.act_dot]), y

    x0 = np.concatenate([saved[0], saved[1], saved[2]])
    u0 = saved[3].copy()
    nx = 2 * nv + na
    w0 = np.zeros(3)

    def set_state(x, u):
        d.qpos[:], d.qvel[:], d.act[:] = x[:nv], x[nv : 2 * nv], x[2 * nv :]
        d.ctrl[:] = u

    set_state(x0, u0)
    f0, y0 = evaluate(w0)
    ny = len(y0)
    A = np.zeros((nx, nx))
    C = np.zeros((ny, nx))
    for i in range(nx):
        h = eps * (1e-1 if i >= 2 * nv else 1.0)  # valve states are metres of stroke: a smaller step
        cols = []
        for sgn in (1.0, -1.0):
            x = x0.copy()
            x[i] += sgn * h
            set_state(x, u0)
            cols.append(evaluate(w0))
        A[:, i] = (cols[0][0] - cols[1][0]) / (2 * h)
        C[:, i] = (cols[0][1] - cols[1][1]) / (2 * h)
    B = np.zeros((nx, nu + 3))
    D = np.zeros((ny, nu + 3))
    for i in range(nu + 3):
        cols = []
        for sgn in (1.0, -1.0):
            u, w = u0.copy(), w0.copy()
            if i < nu:
                h = 1e-7
                u[i] += sgn * h
            else:
                h = 1.0  # the disturbance enters linearly (exact for any step)
                w[i - nu] = sgn * h
            set_state(x0, u)
            cols.append(evaluate(w))
        B[:, i] = (cols[0][0] - cols[1][0]) / (2 * h)
        D[:, i] = (cols[0][1] - cols[1][1]) / (2 * h)
    A[:nv] = 0.0  # q̇ = q̇ exactly (the finite difference of an identity)
    A[:nv, nv : 2 * nv] = np.eye(nv)
    (d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:], d.qfrc_applied[:], d.xfrc_applied[:]) = saved
    mujoco.mj_forward(m, d)
    joint_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.dof_jntid[i]) or f"dof{i}" for i in range(nv)]
    act_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}" for a in range(nu)]
    states = ([f"{n}_rad" for n in joint_names] + [f"{n}_rate_rad_s" for n in joint_names]
              + [f"{n}_setpoint_m" for n in act_names[:na]])
    inputs = [SLEW_INPUT if a == physics.slew_actuator else f"{n}_command_m" for a, n in enumerate(act_names)]
    inputs += list(DISTURBANCES)
    outputs = bus.names + (lateral[2] if lateral is not None else ())
    from boompump.boom.sensors import force_noise_areas

    areas = tuple(force_noise_areas(physics.boom, physics.cylinder_joints).items())
    return Linearization(A, B, C, D, tuple(states), tuple(inputs), outputs, x0, u0, y0, nu, nv, areas)


def _lateral_readout(physics: BoomPhysics, bus: SensorBus):
    """A spatial boom's lateral accelerometers: (sensordata indices (3 per tip), (n_tips, 3 n_tips) projection on
    the turret's y axis at the current state, names); None for a planar boom or one without a slew drive."""
    if physics.boom.planar or getattr(physics, "slew_dof", -1) < 0:
        return None
    m, d = physics.model, physics.data
    mujoco.mj_forward(m, d)
    normal = d.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "turret")].reshape(3, 3)[:, 1].copy()
    links = [n[: -len("_tip_acceleration_x_m_s2")] for n in bus.names if n.endswith("_tip_acceleration_x_m_s2")]
    idx, names = [], []
    for link in links:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{link}_tip_linacc")
        idx += list(range(int(m.sensor_adr[sid]), int(m.sensor_adr[sid]) + 3))
        names.append(lateral_output_name(link))
    P = np.kron(np.eye(len(links)), normal[None, :])
    return np.array(idx), P, tuple(names)


OUT_OF_PLANE_JOINTS = ("slew", "base_roll")  # a spatial boom's joints out of its plane besides the links' hinges


def out_of_plane(state_name: str) -> bool:
    """Whether a joint state (``<joint>_rad`` or ``<joint>_rate_rad_s``) moves the boom out of its plane: the links'
    lateral and torsion hinges, the slew and the base's roll."""
    joint = state_name.removesuffix("_rate_rad_s").removesuffix("_rad")
    return joint.endswith(("_lateral", "_torsion")) or joint in OUT_OF_PLANE_JOINTS


def vertical_submodel(lin: Linearization, tolerance: float = 1e-12) -> Linearization:
    """A spatial boom's model as the cylinders see it (issue 16): the stroke commands and the disturbances as its
    inputs (no slew command), the sensors of `boompump.boom.sensors` as its outputs (no lateral accelerometers), and
    the in-plane states (the joints but the lateral and torsion hinges, the slew and the base's roll, their rates,
    the valves) where the loop through the cylinders cannot reach the others: A has no entry between the two sets,
    the cylinders' columns of B none into the out-of-plane states, the sensors' rows of C none from them (a boom
    symmetric about its plane: boom40-spatial, exactly zero in every pose), so the restriction is exact for the
    closed loop. The disturbances' columns may drive the out-of-plane states (a pipe beside the links' axis twists
    them: boom40-spatial with it 0.35 m aside) without reaching the sensors. A model that couples them keeps every
    state. What the vertical controllers (`boompump.controllers`: lqg, imsc, decentralized, the
    harmonic cancellation) design on, on the sensors the co-simulation's `SensorBus` gives; the slew drive is the
    lateral controller's (`boompump.controllers.lateral`). A planar boom's model is returned as it is."""
    nq = lin.n_q
    out = np.array([out_of_plane(n) for n in lin.state_names[: 2 * nq]] + [False] * (len(lin.state_names) - 2 * nq))
    lateral = np.array([n.endswith("_tip_acceleration_lateral_m_s2") for n in lin.output_names])
    cols = [i for i, n in enumerate(lin.input_names) if n != SLEW_INPUT]
    if not out.any() and not lateral.any() and len(cols) == len(lin.input_names):
        return lin
    rows = np.flatnonzero(~lateral)
    n_commands = sum(1 for i in cols if i < lin.n_commands)
    s, o = np.flatnonzero(~out), np.flatnonzero(out)
    scale = lambda M: max(np.abs(M).max(), 1.0)  # noqa: E731
    commands = [i for i in cols if i < lin.n_commands]
    coupled = (np.abs(lin.A[np.ix_(s, o)]).max(initial=0.0) > tolerance * scale(lin.A)
               or np.abs(lin.A[np.ix_(o, s)]).max(initial=0.0) > tolerance * scale(lin.A)
               or np.abs(lin.B[np.ix_(o, commands)]).max(initial=0.0) > tolerance * scale(lin.B[:, commands])
               or np.abs(lin.C[np.ix_(rows, o)]).max(initial=0.0) > tolerance * scale(lin.C[rows]))
    if coupled:
        s = np.arange(len(lin.state_names))
    n_q = int(np.count_nonzero(s < nq))
    return replace(lin, A=lin.A[np.ix_(s, s)], B=lin.B[np.ix_(s, cols)], C=lin.C[np.ix_(rows, s)],
                   D=lin.D[np.ix_(rows, cols)], state_names=tuple(lin.state_names[i] for i in s),
                   input_names=tuple(lin.input_names[i] for i in cols),
                   output_names=tuple(lin.output_names[i] for i in rows), x0=lin.x0[s],
                   u0=lin.u0[[i for i in cols if i < lin.n_commands]], y0=lin.y0[rows], n_commands=n_commands,
                   n_q=n_q)


def linear_model(config: str | None = None, *, boom: Boom | None = None, angles_deg=None,
                 pipe_filled: bool | None = None) -> Linearization:
    """`Linearization` of a configuration of a boom (default: the default boom in its default configuration)."""
    boom = boom or load_boom()
    if pipe_filled is not None:
        boom = boom.with_pipe(pipe_filled)
    physics = BoomPhysics(boom, config, angles_deg=angles_deg)
    return linearize_physics(physics)


def linearize(config: str | None = None, *, boom: Boom | None = None, angles_deg: Sequence[float] | None = None,
              pipe_filled: bool | None = None, dt_s: float | None = None, n_modes: int | None = None
              ) -> control.StateSpace:
    """The boom about its static equilibrium in ``config`` as a python-control `StateSpace`.

    States: joint angles (rad), their rates (rad/s) and the valves' stroke set-points (m). Inputs: the stroke
    commands ``cylinder<j>_command_m`` (m), then the pipe-force disturbances (`DISTURBANCES`: Pa/m, Pa, Pa/m);
    outputs: the sensors of `boompump.boom.sensors` (rad, N, m, m/s²); all as deviations from the equilibrium.
    ``boom``: default boom40; ``angles_deg``: main joint angles (degrees) instead of a named configuration;
    ``pipe_filled``: override the boom file's pipe state; ``dt_s``: sampled with a zero-order hold at that step
    (s); ``n_modes``: reduced to the first n structural modes (`modal_truncation`).
    """
    lin = linear_model(config, boom=boom, angles_deg=angles_deg, pipe_filled=pipe_filled)
    sys = lin.statespace()
    if n_modes is not None:
        sys = modal_truncation(sys, n_modes)
    return sys if dt_s is None else control.sample_system(sys, dt_s, "zoh", name=sys.name)


def modal_basis(A: np.ndarray, n_modes: int, max_real_rate: float = 200.0):
    """Real modal basis of A: the first ``n_modes`` oscillatory pairs (lowest |λ|, as (Re v, Im v) columns) and the
    real poles slower than ``max_real_rate`` 1/s (the valve lags) first, the rest after; returns (T, n_keep)."""
    lam, V = np.linalg.eig(A)
    osc = [i for i in np.argsort(np.abs(lam)) if lam[i].imag > 1e-9]
    real = [i for i in np.argsort(np.abs(lam)) if abs(lam[i].imag) <= 1e-9]
    keep_osc, rest_osc = osc[:n_modes], osc[n_modes:]
    keep_real = [i for i in real if abs(lam[i].real) < max_real_rate]
    rest_real = [i for i in real if abs(lam[i].real) >= max_real_rate]
    cols = []
    for i in keep_osc:
        cols += [V[:, i].real, V[:, i].imag]
    cols += [V[:, i].real for i in keep_real]
    n_keep = len(cols)
    for i in rest_osc:
        cols += [V[:, i].real, V[:, i].imag]
    cols += [V[:, i].real for i in rest_real]
    return np.column_stack(cols), n_keep


def modal_truncation(sys: control.StateSpace, n_modes: int, method: str = "matchdc") -> control.StateSpace:
    """Reduce a continuous boom model to its first ``n_modes`` structural modes plus the valve lags.

    The system is put in a real modal basis (`modal_basis`); the other modes are eliminated by python-control's
    `model_reduction`: ``"matchdc"`` (default) residualises them, so the static gain stays exact; ``"truncate"``
    drops them.
    """
    if sys.isdtime():
        raise ValueError("modal_truncation: reduce the continuous model, then sample it")
    T, n_keep = modal_basis(sys.A, n_modes)
    Ti = np.linalg.inv(T)
    names = [f"mode{k // 2 + 1}_{'re' if k % 2 == 0 else 'im'}" for k in range(2 * n_modes)]
    names += [f"valve{k}" for k in range(n_keep - 2 * n_modes)] + [f"eliminated{k}" for k in range(sys.nstates - n_keep)]
    z = control.ss(Ti @ sys.A @ T, Ti @ sys.B, sys.C @ T, sys.D, states=names, inputs=sys.input_labels,
                   outputs=sys.output_labels, name=sys.name)
    r = control.model_reduction(z, elim_states=list(range(n_keep, sys.nstates)), method=method)
    # python-control's reduction renames the signals x[i], u[i], y[i]: give them back their names
    return control.ss(r.A, r.B, r.C, r.D, states=names[:n_keep], inputs=sys.input_labels,
                      outputs=sys.output_labels, name=sys.name)
