"""Stroke-synchronous harmonic cancellation (controllers/harmonic.py, issue 7): the stroke clock, the inverse, the
loop as a linear system (poles, noise gain), the averaged robustness condition on the model-error grid, a linear
time-domain run, and the nonlinear co-simulation at resonance."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sl

from boompump.controllers import make_controller
from boompump.boom.sensors import SensorNoise
from boompump.controllers.base import closed_loop_poles, discrete_plant, first_mode_damping, natural_frequencies_hz
from boompump.controllers.harmonic import (TIP_OUTPUTS, StrokeClock, phase_margin, regularised_inverse,
                                           rotating_form, secondary_path)
from boompump.coupling.linear_model import linear_model

warnings.filterwarnings("ignore", category=UserWarning)
POSES = ("long-span", "high-reach", "m-fold")


@pytest.fixture(scope="module")
def canceller(boom40):
    return make_controller("lqg", boom40, reject_harmonics=True)


def test_stroke_clock_locks_tracks_and_unlocks():
    clock = StrokeClock()
    period, t = 2.2, 0.0
    for k in range(400):  # the first 4 s: fewer than five changeovers, not locked
        t = k * 0.01
        clock.observe(int(t / period) + 7, t)  # (any starting count)
    assert not clock.locked
    for k in range(400, 2000):
        t = k * 0.01
        clock.observe(int(t / period) + 7, t)
    assert clock.locked and clock.period_s == pytest.approx(period, abs=0.011)
    assert clock.phase_rad == pytest.approx(2 * np.pi * (t % period) / clock.period_s, abs=0.05)
    # the pump stops: no changeover for 1.5 periods unlocks it
    count = clock.count
    for k in range(2000, 2000 + int(1.6 * period / 0.01) + 1):
        clock.observe(count, k * 0.01)
    assert not clock.locked


def test_regularised_inverse():
    rng = np.random.default_rng(1)
    G = rng.standard_normal((3, 2, 5)) + 1j * rng.standard_normal((3, 2, 5))
    np.testing.assert_allclose(regularised_inverse(G, 0.0), np.linalg.pinv(G), atol=1e-12)  # ρ = 0: minimum norm
    S = np.array([1.0, 0.5, 0.2, 0.2, 0.1])
    P = regularised_inverse(G, 0.0, S)
    for g, p in zip(G, P):
        np.testing.assert_allclose(g @ p, np.eye(2), atol=1e-12)  # still an exact inverse ...
        # ... of least weighted norm: any other solution p + n (G n = 0) has a larger Σ |θ_j / s_j|²
        n = sl.null_space(g)[:, 0]
        assert np.linalg.norm(p[:, 0] / S) < np.linalg.norm((p[:, 0] + 0.1 * n) / S)
    # regularisation shrinks the weak direction's gain, not the strong one's
    g = np.array([[1.0, 0, 0, 0, 0], [0, 1e-3, 0, 0, 0]], complex)[None]
    p = regularised_inverse(g, 0.1)[0]
    assert abs(p[0, 0]) == pytest.approx(1 / 1.01, rel=1e-9) and abs(p[1, 1]) < 0.2


def closed_loop(lin, canceller, stroke_frequency_hz):
    """The sampled boom ``lin`` with the damping LQG and the canceller in its rotating (LTI) form, at a steady
    stroke frequency: the state matrix on (boom, LQG, canceller) and its parts."""
    A, Bu, _, C, _, _ = discrete_plant(lin, canceller.sample_time_s)
    canceller.reset(lin.y0)
    base = canceller.base
    Ah, Bh, Ch = rotating_form(canceller, stroke_frequency_hz)
    rows = [lin.output_names.index(n) for n in TIP_OUTPUTS]
    nh, nc = Ah.shape[0], base.A.shape[0]
    M = np.block([[A, Bu @ base.C, Bu @ Ch],
                  [base.B_y @ C, base.A + base.B_u @ base.C, base.B_u @ Ch],
                  [Bh @ C[rows], np.zeros((nh, nc)), Ah]])
    return M, A, C, rows, base, Bh


@pytest.mark.parametrize("config", POSES)
def test_loop_is_stable_and_does_not_amplify_noise(boom40, canceller, config):
    """The closed loop at the pose's f1: stable, and the tip accelerometer's noise reaches the tip acceleration with
    less than the noise itself. The plain minimum-norm inverse (regularisation 0) fails this: 5 m/s² from
    0.02 m/s² of noise in high-reach."""
    lin = linear_model(config, boom=boom40)
    M, A, C, rows, base, Bh = closed_loop(lin, canceller, float(natural_frequencies_hz(lin.A)[0]))
    assert np.abs(np.linalg.eigvals(M)).max() < 1.0
    nx = A.shape[0]
    sigma = SensorNoise().acceleration_m_s2
    Bn = np.vstack([np.zeros((nx, 2)), base.B_y[:, rows] * sigma, Bh * sigma])
    X = sl.solve_discrete_lyapunov(M, Bn @ Bn.T)
    Cout = np.hstack([C[rows], np.zeros((2, M.shape[0] - nx))])
    assert np.sqrt(np.trace(Cout @ X @ Cout.T)) < sigma


@pytest.mark.parametrize("case", ["empty", "mass+30", "mass-30", "stiffness+30", "stiffness-30",
                                  "mass+30 stiffness-30", "mass-30 stiffness+30"])
def test_averaged_adaptation_converges_on_wrong_plants(boom40, canceller, case):
    """Designed for the full pipe and the nominal structure; on each plant error, pumping at that plant's own f1,
    every eigenvalue of G_true P has a real part above −λ at every cancelled harmonic (the averaged condition of the
    module doc, "Robustness"), and the exact linear closed loop is stable. (The exact test also catches a too fast
    adaptation: at 0.1 Hz instead of 0.05 Hz the nominal m-fold loop has |z| = 1.0035, and its co-simulation ends
    above open loop.)"""
    mass = 1.3 if "mass+30" in case else 0.7 if "mass-30" in case else 1.0
    stiff = 1.3 if "stiffness+30" in case else 0.7 if "stiffness-30" in case else 1.0
    plant_boom = boom40.with_pipe(False) if case == "empty" else boom40.with_structure_scaled(mass, stiff)
    for config in POSES:
        lin = linear_model(config, boom=plant_boom)
        f1 = float(natural_frequencies_hz(lin.A)[0])
        canceller.reset(lin.y0)
        canceller.stroke_clock.period_s = 1.0 / f1
        canceller._retabulate()
        n = canceller.n_harmonics
        G_true = secondary_path(lin, canceller.base, f1 * np.arange(1, n + 1))
        assert phase_margin(canceller._P[:n], G_true) > -canceller.leakage, config
        # and the exact condition: the wrong plant with the LQG and the canceller (rotating form) is stable
        assert np.abs(np.linalg.eigvals(closed_loop(lin, canceller, f1)[0])).max() < 1.0, config


def test_linear_run_cancels_and_the_pump_stop_silences_it(boom40, canceller):
    """The canceller in a time-domain run of the sampled linear boom (sensor noise on, the stroke clock fed with
    changeovers at the pump's rhythm), high-reach pumping at f1 with the pump's measured force harmonics: more
    than 15 dB below open loop once adapted; when the changeovers stop it hands back to the damping controller."""
    from boompump.studies import sweep
    from boompump.coupling.pipe_forces import PipeCoupling
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump

    config = "high-reach"
    lin = linear_model(config, boom=boom40)
    A, Bu, Bw, C, _, Dw = discrete_plant(lin, 0.01)
    f1 = float(natural_frequencies_hz(lin.A)[0])
    cp = PipeCoupling(BoomPhysics(boom40, config), load_pump())
    cp.update_path()
    spec = sweep.pump_spectrum(f1, cp.head_m(), pump_params=sweep.pump_parameters(), n_harmonics=30)
    f0 = spec.stroke_frequency_hz
    rows = [lin.output_names.index(n) for n in TIP_OUTPUTS]
    std = SensorNoise().std_for(lin.output_names, dict(lin.force_noise_areas_m2))
    rng = np.random.default_rng(0)

    def run(controller, n=6000, stop_at=None):
        controller.reset(lin.y0)
        x = np.zeros(A.shape[0])
        acc = np.zeros((n, 2))
        handed_back = []
        for k in range(n):
            t = k * 0.01
            w = (spec.coefficients * np.exp(1j * spec.omega_rad_s * t)).real.sum(axis=1)
            y = C @ x + Dw @ w + lin.y0 + rng.standard_normal(len(std)) * std
            acc[k] = (C @ x + Dw @ w)[rows]
            if hasattr(controller, "stroke_clock"):
                strokes = int(min(t, stop_at or t) * f0)
                controller.stroke_clock.observe(strokes, t)
            u = controller.output(y).copy()
            if stop_at is not None and t > stop_at + 2.0 / f0:
                handed_back.append(np.array_equal(u, controller.base._u))
            controller.advance(u)
            x = A @ x + Bu @ u + Bw @ w
        return acc, handed_back

    rms = lambda a: np.sqrt((a[3000:] ** 2).sum(1).mean())  # noqa: E731 (30-60 s)
    open_loop = np.zeros((6000, 2))
    x = np.zeros(A.shape[0])
    for k in range(6000):
        w = (spec.coefficients * np.exp(1j * spec.omega_rad_s * k * 0.01)).real.sum(axis=1)
        open_loop[k] = (C @ x + Dw @ w)[rows]
        x = A @ x + Bw @ w
    damped, _ = run(canceller.base)
    cancelled, _ = run(canceller)
    assert 20 * np.log10(rms(open_loop) / rms(cancelled)) >= 15.0
    assert rms(cancelled) < 0.5 * rms(damped)  # beyond what damping alone gives
    _, handed_back = run(canceller, n=4000, stop_at=25.0)
    assert handed_back and all(handed_back)
    assert not canceller.stroke_clock.locked and not canceller.theta.any()


def _modal_decay(eta: np.ndarray, dt: float) -> complex:
    """The continuous pole s of a sampled modal coordinate η_k ∝ e^{s k dt}, measured: least-squares slopes of
    ln|η| (decay rate) and of its unwrapped phase (damped frequency)."""
    t = np.arange(len(eta)) * dt
    return complex(np.polyfit(t, np.log(np.abs(eta)), 1)[0], np.polyfit(t, np.unwrap(np.angle(eta)), 1)[0])


def test_free_decay_and_poles_see_the_damping_controller(boom40, canceller):
    """With the pump stopped (no changeover) the canceller in the loop is the damping controller: a free decay of
    the sampled long-span boom (released along its first open-loop mode) with the canceller on is, sample for
    sample, the decay with its LQG alone (canceller off), and the decay measured on each closed-loop mode of the
    first-mode band (a modal filter, the mode's left eigenvector of the loop's state matrix, applied to the
    simulated boom and controller states) is the pole `closed_loop_poles` gives. The band holds two pole pairs:
    the regulated first mode (ζ 95.2 % at 0.79 Hz) and the estimator's (ζ 28.9 % at 0.56 Hz, the lower, which
    `first_mode_damping` reports; by the separation principle it does not see the command; 65.5 % at 0.68 Hz before
    the estimator's intensities were retuned for the swivel crossing, controllers/lqg.py). Measured to 3e-11 and
    6e-9, checked to 1e-6; the open-loop decay, measured the same way on the plant's first mode, is the boom's
    1.48 %."""
    lin = linear_model("long-span", boom=boom40)
    T = canceller.sample_time_s
    A, Bu, _, C, _, _ = discrete_plant(lin, T)
    canceller.reset(lin.y0)
    base = canceller.base
    poles = closed_loop_poles(lin, canceller)
    np.testing.assert_array_equal(poles, closed_loop_poles(lin, base))
    f1, f2 = natural_frequencies_hz(lin.A, 2)
    # the closed loop's state matrix on (boom, controller), as closed_loop_poles forms it, and its left eigenvectors
    M = np.block([[A + Bu @ base.D_y @ C, Bu @ base.C],
                  [base.B_y @ C + base.B_u @ base.D_y @ C, base.A + base.B_u @ base.C]])
    lam, left = sl.eig(M, left=True, right=False)
    s_cl = np.log(lam.astype(complex)) / T
    np.testing.assert_allclose(np.sort_complex(s_cl), np.sort_complex(poles), rtol=1e-9, atol=1e-9)
    wn = np.abs(s_cl)
    band = np.flatnonzero((wn > 2 * np.pi * 0.3 * f1) & (wn < 2 * np.pi * 0.5 * (f1 + f2)) & (s_cl.imag >= 0))
    zeta1 = first_mode_damping(poles, f1, f2)
    assert len(band) == 2 and zeta1 >= 0.15  # the designs' first-mode target
    assert min(-s_cl[band].real / wn[band]) == pytest.approx(zeta1, rel=1e-9)
    lam_ol, left_ol, right_ol = sl.eig(A, left=True, right=True)
    s_ol = np.log(lam_ol.astype(complex)) / T
    k_ol = np.argmin(np.abs(s_ol - 2j * np.pi * f1))
    x0 = right_ol[:, k_ol].real
    tip = lin.output_names.index("link5_tip_acceleration_z_m_s2")
    x0 *= 0.1 / abs(C[tip] @ x0)  # 0.1 m/s² at the tip: the schedule's weights stay at the pose's design

    def decay(controller, n=300):
        """Boom and controller states over n samples (3 s) of a free decay, the controller run as in a loop."""
        nx, nc = A.shape[0], base.A.shape[0]
        states = np.zeros((n, nx + nc))
        x = x0.copy()
        if controller is not None:
            controller.reset(lin.y0)
        for k in range(n):
            y = C @ x + lin.y0
            states[k, :nx] = x
            u = np.zeros(Bu.shape[1])
            if controller is not None:
                states[k, nx:] = base.x
                if hasattr(controller, "stroke_clock"):
                    controller.stroke_clock.observe(0, k * T)  # the pump stopped: no changeover ever
                u = controller.output(y).copy()
                controller.advance(u)
            x = A @ x + Bu @ u
        return states

    open_loop = _modal_decay(decay(None)[:, :A.shape[0]] @ left_ol[:, k_ol].conj(), T)
    assert open_loop == pytest.approx(s_ol[k_ol], rel=1e-6)
    assert -open_loop.real / abs(open_loop) == pytest.approx(0.0142, abs=5e-4)  # the boom's own 1.42 % (README)
    on = decay(canceller)
    off = decay(base)
    for states, label in ((on, "canceller on"), (off, "canceller off")):
        for i in band:
            measured = _modal_decay(states @ left[:, i].conj(), T)
            assert measured == pytest.approx(s_cl[i], rel=1e-6), (label, measured, s_cl[i])
            assert -measured.real / abs(measured) == pytest.approx(-s_cl[i].real / wn[i], rel=1e-6), label
    np.testing.assert_array_equal(on, off)
    assert not canceller.stroke_clock.locked and not canceller.theta.any()


def test_parameters_are_validated(boom40):
    for bad, match in (({"reject_harmonics": "yes"}, "reject_harmonics"), ({"harmonics_up_to_hz": 0.0}, "up_to"),
                       ({"harmonic_leakage": 1.5}, "leakage"), ({"harmonic_adaptation_hz": -1}, "adaptation"),
                       ({"harmonic_rate_share": 0}, "rate_share")):
        with pytest.raises(Exception, match=match):
            make_controller("lqg", boom40, **bad)


@pytest.mark.slow
@pytest.mark.parametrize("config, floor_db", [("long-span", 20.0), ("high-reach", 18.0), ("m-fold", 20.0)])
def test_cancellation_at_resonance_in_the_cosimulation(config, floor_db):
    """Pumping at f1 in the nonlinear co-simulation (sensor noise and actuator limits in the loop): the scheduled
    LQG with harmonic cancellation against open loop, through the design's actuator (the ideal stroke servo; the
    proportional valves' deadband leaves 4.5 / 10.3 / -5.8 dB of it, docs/control.md). Judged below 4 Hz
    (`rms_reduction_in_band_db`): measured 25.9 / 20.3 / 25.7 dB (broadband 9.2 / 6.9 / 21.3, floored by the swivels'
    8-25 Hz changeover content, which no cylinder reaches; on the first rounds' chord path 27.4 / 23.5 / 13.9 dB
    broadband)."""
    from boompump.boom.boomfile import load_boom
    from boompump.studies.control_eval import evaluate
    from test_control import servo

    rep = evaluate("lqg", config, resonant=True, duration_s=60.0, boom=servo(load_boom()),
                   params={"reject_harmonics": True})["report"]
    assert rep["harmonic_cancellation"]
    assert rep["closed_loop_stable"] and rep["first_mode_damping_ratio"] >= 0.15
    assert rep["rms_reduction_in_band_db"] >= floor_db, rep["rms_reduction_in_band_db"]
    assert all(f < l for f, l in zip(rep["max_cylinder_force_n"], rep["cylinder_force_limit_n"]))
    assert max(rep["max_cylinder_flow_m3_s"]) <= rep["valve_flow_limit_m3_s"] * (1 + 1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("config, case, pump", [
    ("high-reach", "mass+30 stiffness-30", None),
    # with the compressible line: 14.8 dB since the line's rest reference lost the air's pole (4468c5c; 6.1 dB before,
    # a strict xfail then: in this stiffer plant's pose the column's reference had crossed the pole)
    ("m-fold", "mass-30 stiffness+30", None),
    ("m-fold", "mass-30 stiffness+30", "rigid-column"),
    ("m-fold", "empty", None)])
def test_cancellation_robust_in_the_cosimulation(boom40, config, case, pump, tmp_path):
    """The worst plant errors of the damping-only table (docs/control.md), pumping at the plant's own f1: ≥ 10 dB
    below 4 Hz (measured 20.0 / 21.0 / 19.9 dB in the first three cases) through the design's actuator (the ideal
    stroke servo). ``pump`` "rigid-column": the high-output pump (the
    stiffer m-fold plant's f1, 0.645 Hz, is beyond the default pump's 0.509 Hz) on the rigid column."""
    from pathlib import Path

    from boompump.cosim.scenario import resolve_pump_file
    from boompump.studies.control_eval import evaluate
    from test_control import servo

    errors = {"mass+30 stiffness-30": (1.3, 0.7), "mass-30 stiffness+30": (0.7, 1.3)}
    plant = servo(boom40.with_pipe(False) if case == "empty" else boom40.with_structure_scaled(*errors[case]))
    kw = {}
    if pump == "rigid-column":
        f = tmp_path / "high-output-rigid.toml"
        f.write_text(Path(resolve_pump_file("high-output", "--pump")).read_text(encoding="utf-8")
                     + '\n[line]\nmodel = "rigid"\n', encoding="utf-8")
        kw["pump_file"] = str(f)
    rep = evaluate("lqg", config, resonant=True, duration_s=60.0, boom=plant, design_boom=boom40,
                   params={"reject_harmonics": True}, **kw)["report"]
    assert rep["closed_loop_stable"] and rep["rms_reduction_in_band_db"] >= 10.0, rep["rms_reduction_in_band_db"]


def test_scenario_file_turns_the_cancellation_on(tmp_path):
    """A scenario's [controller] table names the cancellation; in the co-simulation the stroke clock locks on the
    pump's changeovers and the amplitudes adapt."""
    from boompump.controllers.harmonic import HarmonicCanceller
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import load_scenario

    f = tmp_path / "cancel.toml"
    f.write_text('name = "cancel"\nconfig = "long-span"\nduration_s = 25.0\n[pump]\nstroke_frequency_hz = 0.45\n'
                 '[controller]\nname = "lqg"\nreject_harmonics = true\nharmonics_up_to_hz = 3.0\n')
    sim = CoSimulation(load_scenario(f))
    assert isinstance(sim.controller, HarmonicCanceller) and sim.controller.up_to_hz == 3.0
    res = sim.run(progress=False)
    clock = sim.controller.stroke_clock
    assert res.status == "complete" and clock.locked
    assert clock.period_s == pytest.approx(1 / 0.45, rel=0.02)
    assert sim.controller.n_harmonics == 6 and np.abs(sim.controller.theta[:6]).max() > 0
    f.write_text('name = "x"\nduration_s = 4.0\n[controller]\nname = "lqg"\nharmonic_leakage = 2.0\n')
    with pytest.raises(Exception, match="controller.harmonic_leakage"):
        load_scenario(f)
