"""Stroke-synchronous harmonic cancellation: an adaptive feedforward on top of a damping controller.

The pump's force is a pulse train: its harmonics n·f (f the stroke frequency) reach 5-6 Hz at nearly equal
strength. A damping controller lowers the resonant line at f1, but the off-resonant harmonics, which damping does
not move, then set the tip acceleration (docs/control.md, "Where 15 dB is reached, and where not"). This module
cancels them, harmonic by harmonic, at the tip of the last link. It needs two signals the machine's control unit
has: the tip accelerometer (x, z) and the pump's changeover instants (the end-of-stroke proximity sensors that
trigger the S-valve).

Method (narrow-band adaptive feedforward with a fixed secondary-path model; the "filtered-reference" LMS of active
noise control written per harmonic in complex amplitudes, e.g. Elliott, *Signal Processing for Active Control*,
2001, ch. 3):

1. **Stroke clock** (`StrokeClock`): the phase φ(t) = 2π (t − t_k) / T̄ from the last changeover t_k, with T̄ the
   mean of the last four stroke periods; locked after five changeovers, unlocked (cancellation off) when no
   changeover came for 1.5 T̄ (the pump stopped).
2. **Harmonic commands**: u_c(t) = Re Σ_h θ_h e^{i h φ(t)} for h = 1..N, N = ⌊f_max / f̂⌋; θ_h ∈ ℂ⁵ (m), one
   amplitude and phase per cylinder and harmonic, added to the damping controller's correction (which is told, as
   the loop's applied correction, so its estimator expects their effect).
3. **Secondary path**: G(ω) ∈ ℂ^{2×5}, the tip-5 acceleration (x, z) per command amplitude in the damped closed
   loop (the sampled linear boom with the damping controller, `secondary_path`), tabulated at design time on a
   frequency grid for each design pose; at each changeover the table is interpolated at h·f̂ and blended over the
   poses with the scheduled controller's weights. Its inverse P_h (`regularised_inverse`) is the least-norm one
   in commands scaled by each cylinder's rate capacity, with Tikhonov regularisation ρ = 0.1 of the largest
   singular value: the tip's horizontal acceleration is weakly controllable at low frequency, and the plain
   minimum-norm inverse turned the accelerometer noise (0.02 m/s²) into 5 m/s² of tip response (the noise gain of
   the loop, `rotating_form`; tested).
4. **Update**, every controller sample (allocation-free): with e the measured tip-5 acceleration,
   θ_h ← (1 − μ λ) θ_h − 2 μ P_h e e^{−i h φ},  μ = 2π b T. Averaged over a stroke this is
   θ ← θ − μ (P G θ + P d + λ θ): on the design plant each harmonic converges with the time constant 1/(2π b)
   (``adaptation_hz`` b, default 0.05 Hz: 3.2 s) to a cancellation of the well-controllable direction, less the
   leakage λ (``leakage``, default 0.05, about −26 dB residual per harmonic).
5. **Rate budget**: after each update a cylinder's amplitudes are scaled down when their worst-case stroke rate
   Σ_h h ω̂ |θ_hj| exceeds its budget (the valve's rated flow over the piston area), so the valves' rate limit
   cannot wind the adaptation up (without it, the what-if high-output pump in m-fold drove the valves into their
   limit in 80 % of the samples and the tip response above open loop).

Robustness: on a plant G_t ≠ G, the averaged error obeys e ← (I − μ G_t P) e, so slow adaptation is stable when
every eigenvalue of G_t(h ω) P_h has a real part above −λ (a phase error below about 90°), and then still cancels
the harmonic. `phase_margin` computes the smallest real part for a plant (1 for a strong direction of the design
plant, about 0 for a regularised weak one); the tests check it on the robustness grid of docs/control.md.
`rotating_form` gives the canceller as a linear time-invariant system (phasors rotating with the harmonics), so the
closed loop's poles and noise gain can be checked exactly.

The method is written for any command group: the commands are the base controller's (the five cylinders here; the
slew drive for `boompump.controllers.lateral_harmonic`), the tip outputs (``tip_outputs``, here the tip-5 x, z
accelerometers) and the secondary path (``path`` of `design_harmonic_canceller`) are parameters, and so are the
budgets of step 5: per command a rate budget (``rate_budget``, Σ_h h ω̂ |θ_hj|) and optionally an acceleration
budget (``acceleration_budget``, Σ_h (h ω̂)² |θ_hj|, the slew drive's).

Damping is the base controller's: with the pump stopped the clock unlocks and the canceller is silent, so the free
decay and the closed-loop poles (`closed_loop_poles`, which sees the base controller's matrices) judge the damping
controller alone.
"""

from __future__ import annotations

import numpy as np

DEFAULT_UP_TO_HZ = 6.0
DEFAULT_ADAPTATION_HZ = 0.05
DEFAULT_LEAKAGE = 0.05
DEFAULT_REGULARISATION = 0.1
TIP_OUTPUTS = ("link5_tip_acceleration_x_m_s2", "link5_tip_acceleration_z_m_s2")
_GRID_STEP_HZ = 0.005
_LOWEST_STROKE_HZ = 0.15  # below the pump's working range (docs/pump.md: 0.16 Hz at 30 % flow): fewer harmonics
_PERIODS_AVERAGED = 4


class StrokeClock:
    """The pump's stroke phase from its changeover instants (see the module doc, step 1). ``smoothing_s`` > 0: the
    phase runs on at 2π/T̄ and follows the changeovers' phase through a first-order lag of that time constant, so a
    changeover that comes early or late turns the harmonics gradually instead of stepping them (a step of s in the
    command is a second difference s/T² in a sampled one: the slew drive's acceleration limit)."""

    def __init__(self, smoothing_s: float = 0.0):
        self.smoothing_s = float(smoothing_s)
        self._t = float("nan")
        self._events = np.full(_PERIODS_AVERAGED + 1, np.nan)  # the last changeover times, newest last
        self.count = -1
        self.n_events = 0
        self.period_s = float("nan")
        self.phase_rad = 0.0
        self.locked = False
        self.new_period = False  # set when a changeover changed the period estimate (the canceller re-tabulates)

    def reset(self) -> None:
        self._events[:] = np.nan
        self.count = -1
        self.n_events = 0
        self.period_s = float("nan")
        self.phase_rad = 0.0
        self.locked = False
        self.new_period = False
        self._t = float("nan")

    def observe(self, stroke_count: int, time_s: float) -> None:
        """The pump's changeover counter at ``time_s`` (s); call once per controller sample."""
        if stroke_count != self.count:
            first = self.count < 0
            self.count = stroke_count
            if not first:  # the counter's value when first seen is no changeover instant
                self._events[:-1] = self._events[1:]
                self._events[-1] = time_s
                self.n_events += 1
                if self.n_events > _PERIODS_AVERAGED:
                    self.period_s = float((self._events[-1] - self._events[0]) / _PERIODS_AVERAGED)
                    self.new_period = True
        if self.n_events > _PERIODS_AVERAGED and self.period_s > 0.0:
            since = time_s - self._events[-1]
            was = self.locked
            self.locked = since < 1.5 * self.period_s
            target = 2.0 * np.pi * since / self.period_s
            if self.smoothing_s > 0.0 and was and self.locked:
                dt = time_s - self._t
                ahead = self.phase_rad + 2.0 * np.pi * dt / self.period_s
                error = (target - ahead + np.pi) % (2.0 * np.pi) - np.pi
                self.phase_rad = (ahead + (1.0 - np.exp(-dt / self.smoothing_s)) * error) % (2.0 * np.pi)
            else:
                self.phase_rad = target
            self._t = time_s
        else:
            self.locked = False


def frequency_response(A, B, C, frequencies_hz, sample_time_s: float, D=None) -> np.ndarray:
    """(len(f), n_out, n_in) complex: C (z I − A)⁻¹ B + D of a discrete system at z = e^{i ω T}, by A's
    eigendecomposition (one per table, not one solve per frequency)."""
    lam, V = np.linalg.eig(A)
    left = C @ V
    right = np.linalg.solve(V, B)
    z = np.exp(2j * np.pi * np.asarray(frequencies_hz, float) * sample_time_s)
    G = np.einsum("ik,fk,kj->fij", left, 1.0 / (z[:, None] - lam[None, :]), right)
    return G if D is None else G + D[None]


def secondary_path(lin, base, frequencies_hz, plant=None, outputs=TIP_OUTPUTS) -> np.ndarray:
    """G (len(f), len(outputs), n_u) complex: the tip-5 acceleration (x, z; ``outputs``) per unit command amplitude
    added to ``base``'s correction, in the sampled closed loop of the linear boom ``lin`` with the controller
    ``base`` (which is told of the addition, as in the loop), at the given frequencies."""
    from boompump.controllers.base import discrete_plant

    T = base.sample_time_s
    A, Bu, _, C, _, _ = plant if plant is not None else discrete_plant(lin, T)
    Ac, By, Bc, Cc, Dy = base.A, base.B_y, base.B_u, base.C, base.D_y
    Acl = np.block([[A + Bu @ Dy @ C, Bu @ Cc], [By @ C + Bc @ Dy @ C, Ac + Bc @ Cc]])
    Bv = np.vstack([Bu, Bc])
    rows = [lin.output_names.index(n) for n in outputs]
    Ccl = np.hstack([C[rows], np.zeros((len(rows), Ac.shape[0]))])
    return frequency_response(Acl, Bv, Ccl, frequencies_hz, T)


def regularised_inverse(G: np.ndarray, regularisation: float, command_scale=None) -> np.ndarray:
    """P = S G_sᴴ (G_s G_sᴴ + (ρ σ_max(G_s))² I)⁻¹, G_s = G S, for each frequency's G (n_out × n_u): the inverse of
    least weighted norm Σ (θ_j / s_j)² (S = diag(``command_scale``), e.g. each cylinder's rate capacity, so the commands
    go where the valves have headroom), with the directions weaker than ρ σ_max (ρ = ``regularisation``)
    de-emphasised (Tikhonov): a weakly controllable direction would otherwise take large commands and amplify the
    sensor noise (the tip's horizontal acceleration at low frequency)."""
    S = np.ones(G.shape[2]) if command_scale is None else np.asarray(command_scale, float)
    out = np.zeros((G.shape[0], G.shape[2], G.shape[1]), complex)
    for k, g in enumerate(G):
        gs = g * S[None, :]
        smax = np.linalg.norm(gs, 2)
        out[k] = S[:, None] * (gs.conj().T @ np.linalg.inv(gs @ gs.conj().T
                                                           + (regularisation * smax) ** 2 * np.eye(g.shape[0])))
    return out


def phase_margin(P: np.ndarray, G_true: np.ndarray) -> float:
    """min over the harmonics of min Re eig(G_true,h P_h): the averaged adaptation converges on the true plant when
    it is above −λ (module doc, "Robustness"). ``P``: (N, n_u, n_out) inverses, ``G_true``: (N, n_out, n_u)."""
    return float(min(np.linalg.eigvals(g @ p).real.min() for p, g in zip(P, G_true)))


def rotating_form(canceller: "HarmonicCanceller", stroke_frequency_hz: float):
    """The canceller at a steady stroke frequency as a linear time-invariant system (A, B, C) from its tip outputs
    (the tip-5 acceleration x, z for the cylinders') to the commands: with s_h = θ_h e^{i h φ},
    s_h[n+1] = e^{i h ω T} ((1 − μλ) s_h − 2μ P_h e)
    and u = Re Σ_h s_h, written in real and imaginary parts (the budgets left out: they only scale down)."""
    c = canceller
    c.stroke_clock.period_s = 1.0 / stroke_frequency_hz
    c._retabulate()
    n, nu, T = c.n_harmonics, c.n_commands, c.sample_time_s
    A = np.zeros((2 * nu * n, 2 * nu * n))
    B = np.zeros((2 * nu * n, len(c.tip_outputs)))
    C = np.zeros((nu, 2 * nu * n))
    eye = np.eye(nu)
    for h in range(n):
        rot = np.exp(2j * np.pi * (h + 1) * stroke_frequency_hz * T)
        mu = c.mu if c._mu_h is None else c._mu_h[h]
        a, b = (1.0 - mu * c.leakage) * rot, -2.0 * mu * rot * c._P[h]
        i = 2 * nu * h
        A[i : i + nu, i : i + nu] = a.real * eye
        A[i : i + nu, i + nu : i + 2 * nu] = -a.imag * eye
        A[i + nu : i + 2 * nu, i : i + nu] = a.imag * eye
        A[i + nu : i + 2 * nu, i + nu : i + 2 * nu] = a.real * eye
        B[i : i + nu], B[i + nu : i + 2 * nu] = b.real, b.imag
        C[:, i : i + nu] = eye
    return A, B, C


class HarmonicCanceller:
    """A damping controller plus stroke-synchronous harmonic cancellation (see the module doc).

    It has the controller interface of `boompump.controllers.base` (``output``, ``advance``, ``reset``, the
    sample time and sensor names) and a `StrokeClock` the loop feeds with the pump's changeovers; its ``A``,
    ``B_y``, ``B_u``, ``C``, ``D_y`` are the base controller's (the LTI feedback, for `closed_loop_poles`)."""

    def __init__(self, base, table: np.ndarray, grid_hz: np.ndarray, up_to_hz: float = DEFAULT_UP_TO_HZ,
                 adaptation_hz: float = DEFAULT_ADAPTATION_HZ, leakage: float = DEFAULT_LEAKAGE,
                 rate_budget_m_s=None, tip_outputs=TIP_OUTPUTS, acceleration_budget=None,
                 where: str = "at the link-5 tip", mu_table=None, clock_smoothing_s: float = 0.0):
        """``table``: (n_poses, len(grid_hz), n_u, n_out) complex inverses of the secondary path
        (`regularised_inverse`) at each design pose (in the order of ``base.designs`` for a scheduled base), n_out
        the ``tip_outputs`` (sensor names the canceller drives to zero). ``rate_budget_m_s``: per command, the rate
        the cancellation may use at most (m/s for a stroke, rad/s for the slew; None: no bound); the amplitudes are
        scaled down whenever their worst-case rate Σ_h h ω̂ |θ_hj| exceeds it, so the actuator's rate limit never
        winds the adaptation up. ``acceleration_budget``: the same for the worst-case acceleration Σ_h (h ω̂)² |θ_hj|
        (per command, m/s² or rad/s²; None: none). ``where``: the description's words for the tip outputs.
        ``mu_table``: (n_poses, len(grid_hz)) the adaptation step μ per frequency, interpolated and blended like the
        inverses (`stable_adaptation`; None: the one μ of ``adaptation_hz`` for every harmonic).
        ``clock_smoothing_s``: the `StrokeClock`'s phase smoothing (0: the changeovers' phase as it is)."""
        self.base = base
        self.name = f"{base.name} + harmonic cancellation"
        self.sample_time_s = base.sample_time_s
        self.sensor_names = base.sensor_names
        self.description = (f"{base.description}; stroke-synchronous cancellation of the pump's harmonics up to "
                            f"{up_to_hz:g} Hz {where} (adaptation {adaptation_hz:g} Hz, leakage "
                            f"{leakage:g})")
        self.info = dict(base.info, harmonics_up_to_hz=up_to_hz, adaptation_hz=adaptation_hz, leakage=leakage)
        self.up_to_hz, self.leakage = float(up_to_hz), float(leakage)
        self.mu = 2.0 * np.pi * adaptation_hz * self.sample_time_s
        self._table, self._grid0, self._grid_step = table, float(grid_hz[0]), float(grid_hz[1] - grid_hz[0])
        self._mu_table = mu_table
        self._grid_n = len(grid_hz)
        nu = table.shape[2]
        self.n_harmonics_max = int(np.floor(up_to_hz / _LOWEST_STROKE_HZ))
        H = self.n_harmonics_max
        self.stroke_clock = StrokeClock(clock_smoothing_s)
        self.tip_outputs = tuple(tip_outputs)
        no = len(self.tip_outputs)
        if table.shape[3] != no:
            raise ValueError("HarmonicCanceller: the table's inverses must have one column per tip output")
        self._tip = np.array([list(self.sensor_names).index(n) for n in self.tip_outputs])
        self.n_harmonics = 0
        self.theta = np.zeros((H, nu), complex)
        self._P = np.zeros((H, nu, no), complex)  # the current inverses at h·f̂, blended over the poses
        self._h = np.arange(1, H + 1, dtype=float)
        self._ang = np.zeros(H)
        self._r = np.zeros(H, complex)  # e^{i h φ}, zero above n_harmonics
        self._eps = np.zeros((H, no), complex)
        self._step = np.zeros((H, nu, 1), complex)
        # fixed views of the buffers (the per-sample update makes none)
        self._r_re, self._r_im, self._r_col = self._r.real, self._r.imag, self._r[:, None]
        self._eps_col, self._step_2d = self._eps[:, :, None], self._step[:, :, 0]
        self._e = np.zeros(no)
        self._e_ref = np.zeros(no)
        self._uc = np.zeros(nu, complex)
        self._out = np.zeros(nu)
        self._rate_budget = (np.full(nu, np.inf) if rate_budget_m_s is None
                             else np.asarray(rate_budget_m_s, float).copy())
        self._accel_budget = None if acceleration_budget is None else np.asarray(acceleration_budget, float).copy()
        self._omega = np.zeros(H)  # h ω̂ for the active harmonics, 0 above
        self._omega2 = np.zeros(H)  # (h ω̂)²
        self._accel = np.zeros(nu)
        self._active_h = np.zeros(H)  # 1 for the active harmonics, 0 above
        self._rate = np.zeros(nu)
        self._abs = np.zeros((H, nu))
        self._mu_h = None if mu_table is None else np.zeros(H)  # μ per harmonic (from ``mu_table``)
        self._mu_col = None if mu_table is None else np.zeros((H, 1, 1))
        self._decay = None if mu_table is None else np.zeros((H, 1))
        self._weights = np.zeros(table.shape[0])
        self._weights[0] = 1.0
        self._active = False

    # the LTI part is the base controller's
    A = property(lambda self: self.base.A)
    B_y = property(lambda self: self.base.B_y)
    B_u = property(lambda self: self.base.B_u)
    C = property(lambda self: self.base.C)
    D_y = property(lambda self: self.base.D_y)
    y_ref = property(lambda self: self.base.y_ref)

    @property
    def n_commands(self) -> int:
        return self.base.n_commands

    def reset(self, y=None) -> None:
        self.base.reset(y)
        self.stroke_clock.reset()
        self.theta[:] = 0.0
        self.n_harmonics = 0
        self._active = False

    def _retabulate(self) -> None:
        """P_h at h·f̂ for the clock's period estimate, blended with the base's schedule weights: once per
        changeover, not per sample (it allocates small temporaries, like a scheduled controller's re-blend)."""
        clock = self.stroke_clock
        clock.new_period = False
        f = 1.0 / clock.period_s
        H = self.n_harmonics_max
        n = min(H, int(np.floor(self.up_to_hz / f)))
        w = getattr(self.base, "weights", self._weights)
        self._P[:] = 0.0
        if self._mu_h is not None:
            self._mu_h[:] = 0.0
        for h in range(n):
            x = ((h + 1) * f - self._grid0) / self._grid_step
            i = min(max(int(x), 0), self._grid_n - 2)
            a = min(max(x - i, 0.0), 1.0)
            for k in range(len(w)):
                if w[k]:
                    self._P[h] += w[k] * ((1.0 - a) * self._table[k, i] + a * self._table[k, i + 1])
                    if self._mu_h is not None:
                        self._mu_h[h] += w[k] * ((1.0 - a) * self._mu_table[k, i] + a * self._mu_table[k, i + 1])
        if self._mu_h is not None:
            self._mu_col[:, 0, 0] = 2.0 * self._mu_h
            self._decay[:, 0] = 1.0 - self._mu_h * self.leakage
        if n < self.n_harmonics:
            self.theta[n:] = 0.0
        self.n_harmonics = n
        self._active_h[:] = self._h <= n
        self._omega[:] = 2.0 * np.pi * f * self._h * self._active_h
        np.multiply(self._omega, self._omega, out=self._omega2)

    def output(self, y: np.ndarray) -> np.ndarray:
        u = self.base.output(y)
        clock = self.stroke_clock
        self._active = clock.locked
        if not clock.locked:
            if self.n_harmonics:
                self.theta[:] = 0.0  # the pump stopped: start again when it runs
                self.n_harmonics = 0
            self._out[:] = u
            return self._out
        if clock.new_period:
            self._retabulate()
        np.multiply(self._h, clock.phase_rad, out=self._ang)
        np.cos(self._ang, out=self._r_re)
        np.sin(self._ang, out=self._r_im)
        np.multiply(self._r, self._active_h, out=self._r)  # (zero above n_harmonics)
        np.dot(self._r, self.theta, out=self._uc)  # Σ_h θ_h e^{i h φ}
        np.add(u, self._uc.real, out=self._out)
        np.take(y, self._tip, out=self._e)
        np.take(self.base.y_ref, self._tip, out=self._e_ref)
        self._e -= self._e_ref
        return self._out

    def advance(self, u_applied: np.ndarray) -> None:
        self.base.advance(u_applied)
        if not self._active:
            return
        # θ_h ← (1 − μλ) θ_h − 2μ P_h (e e^{−i h φ})
        np.conjugate(self._r, out=self._r)  # (recomputed at the next output)
        np.multiply(self._r_col, self._e, out=self._eps)
        np.matmul(self._P, self._eps_col, out=self._step)
        if self._mu_h is None:
            self.theta *= 1.0 - self.mu * self.leakage
            self._step *= 2.0 * self.mu
        else:  # μ per harmonic
            self.theta *= self._decay
            self._step *= self._mu_col
        self.theta -= self._step_2d
        # rate budget: scale a command's amplitudes down if their worst-case rate exceeds its share
        np.abs(self.theta, out=self._abs)
        np.dot(self._omega, self._abs, out=self._rate)
        np.divide(self._rate_budget, np.maximum(self._rate, 1e-300, out=self._rate), out=self._rate)
        np.minimum(self._rate, 1.0, out=self._rate)
        if self._accel_budget is not None:  # and the acceleration budget (the same scaling, the smaller factor)
            np.dot(self._omega2, self._abs, out=self._accel)
            np.divide(self._accel_budget, np.maximum(self._accel, 1e-300, out=self._accel), out=self._accel)
            np.minimum(self._rate, self._accel, out=self._rate)
        self.theta *= self._rate


def design_harmonic_canceller(base, lins, up_to_hz: float = DEFAULT_UP_TO_HZ,
                              adaptation_hz: float = DEFAULT_ADAPTATION_HZ,
                              leakage: float = DEFAULT_LEAKAGE,
                              regularisation: float = DEFAULT_REGULARISATION,
                              command_scale=None, rate_budget_m_s=None, path=None,
                              tip_outputs=TIP_OUTPUTS, stability_factor=None, **canceller) -> HarmonicCanceller:
    """The canceller on ``base`` (a `LinearController`, or a scheduled one whose ``designs`` match ``lins``, the
    linear models of its design poses): secondary-path inverses tabulated from 0.05 Hz to ``up_to_hz`` + 0.5 Hz.
    ``path(lin, design, frequencies_hz)``: the secondary path (None: `secondary_path`, the cylinders' damped loop;
    `boompump.controllers.lateral_harmonic` passes the slew drive's) to the ``tip_outputs``;
    ``stability_factor``: None (one μ), or κ of `stable_adaptation` (μ per frequency);
    ``canceller``: `HarmonicCanceller`'s ``acceleration_budget``, ``where``.
    ``command_scale``: per cylinder, the command size it can afford (`regularised_inverse`; `make_controller` passes
    the stroke rate the valve's rated flow gives, flow / piston area); ``rate_budget_m_s``: see `HarmonicCanceller`
    (`make_controller`: ``harmonic_rate_share`` of that rate, default 1: the cancellation alone never exceeds a
    valve's rate; the loop limits the sum with the damping)."""
    designs = getattr(base, "designs", [base])
    if len(designs) != len(lins):
        raise ValueError("design_harmonic_canceller: one linear model per design pose")
    grid = np.arange(0.05, up_to_hz + 0.5 + _GRID_STEP_HZ, _GRID_STEP_HZ)
    if path is None:
        def path(lin, d, f):
            return secondary_path(lin, d, f, outputs=tip_outputs)
    paths = [path(lin, d, grid) for lin, d in zip(lins, designs)]
    table = np.stack([regularised_inverse(G, regularisation, command_scale) for G in paths])
    if stability_factor is not None:
        T = base.sample_time_s
        canceller["mu_table"] = np.stack([2.0 * np.pi * T * stable_adaptation(G, P, grid, adaptation_hz,
                                                                               stability_factor)
                                          for G, P in zip(paths, table)])
    return HarmonicCanceller(base, table, grid, up_to_hz, adaptation_hz, leakage, rate_budget_m_s,
                             tip_outputs=tip_outputs, **canceller)


def stable_adaptation(G: np.ndarray, P: np.ndarray, grid_hz: np.ndarray, adaptation_hz: float,
                      factor: float, neighbourhood_hz: float = 0.1) -> np.ndarray:
    """The adaptation rate b(f_i) (Hz) per grid frequency f_i for a lightly damped single-input single-output
    secondary path (the slew drive's). As a linear filter from the error to the command, a harmonic's canceller at
    f_i is a real resonator K(f) ≈ −b (P_i / (i (f − f_i)) + P̄_i / (i (f + f_i))) (from u = Re s and
    s[n+1] = e^{i ω_i T} (s − 2μ P_i e), μ = 2π b T), so its loop through the plant is G(f) K(f). Near f_i it is the
    averaged picture of the module doc (G P_i ≈ 1: an integrator); away from it a lightly damped mode between two
    harmonics, where |G| is many times |G(f_i)|, can close the loop (measured: one harmonic at 0.47 Hz with b =
    0.05 Hz destabilised the 1.2 Hz lateral mode of boom40-crossover's damped loop). The bound keeps that loop's gain
    below κ = ``factor`` beyond ``neighbourhood_hz``: b_i ≤ κ / max_j |G_j| (|P_i| / |f_j − f_i| + |P_i| / (f_j + f_i)).
    Returns min(``adaptation_hz``, the bound) on the grid; the harmonics' loops add, so `rotating_form` checks the
    result exactly. G (n_f, 1, 1), P (n_f, 1, 1)."""
    if G.shape[1:] != (1, 1):
        raise ValueError("stable_adaptation: a single-input single-output secondary path")
    f = np.asarray(grid_hz, float)
    gap = np.abs(f[None, :] - f[:, None])  # [i, j]: |f_j − f_i|
    far = gap > neighbourhood_hz
    gain = np.abs(G[:, 0, 0])[None, :] * np.abs(P[:, 0, 0])[:, None] * (
        1.0 / np.where(far, gap, np.inf) + 1.0 / (f[None, :] + f[:, None]))
    bound = factor / np.maximum(np.where(far, gain, 0.0).max(axis=1), 1e-300)
    return np.minimum(adaptation_hz, bound)
