"""The harmonic cancellation through the slew drive (controllers/lateral_harmonic.py, issue 16): its secondary path
against the co-simulation, the loop as a linear system (the exact rotating form's poles), the averaged condition
between the poses, the drive's budgets, the wiring (make_controller, a scenario's [controller] table, LateralLoop's
stroke clock) and boom40-crossover pumping sideways in the co-simulation, alone and with the vertical loop."""

from __future__ import annotations

import math
import tomllib
import warnings

import numpy as np
import pytest

from boompump import models
from boompump.boom.boomfile import load_boom
from boompump.controllers import make_controller
from boompump.controllers.base import LinearController
from boompump.controllers.harmonic import HarmonicCanceller, phase_margin, rotating_form
from boompump.controllers.lateral import TIP_OUTPUT, SlewLimits, closed_loop, slew_plant
from boompump.controllers.lateral_harmonic import design_lateral_canceller, lateral_secondary_path
from boompump.coupling.linear_model import linear_model

warnings.filterwarnings("ignore", category=UserWarning)
POSES = ("long-span", "high-reach", "m-fold")
STROKE_HZ = 0.47  # long-span's first vertical mode, the top of the crossover's lateral response (module doc of the test below)


@pytest.fixture(scope="module")
def crossover():
    return load_boom(models.path("boom40-crossover.toml"))


@pytest.fixture(scope="module")
def canceller(crossover):
    return make_controller("lqg-lateral", crossover, reject_harmonics=True)


def zero_base(lin) -> LinearController:
    """A lateral 'controller' that does nothing: the canceller on it sees the open loop."""
    ny = len(lin.output_names)
    return LinearController(name="none", sample_time_s=0.01, A=np.zeros((1, 1)), B_y=np.zeros((1, ny)),
                            B_u=np.zeros((1, 1)), C=np.zeros((1, 1)), D_y=np.zeros((1, ny)), y_ref=lin.y0.copy(),
                            sensor_names=lin.output_names)


def rotating_loop(lin, canceller, f_hz):
    """The sampled boom with the (blended) lateral LQG and the canceller's rotating form at a steady stroke
    frequency: the state matrix on (boom, LQG, canceller); the canceller's commands enter as LateralLoop adds them."""
    base = canceller.base
    A, Bs, C, Ds = slew_plant(lin, base.sample_time_s)
    A_cl, _, C_cl = closed_loop(lin, base, (A, Bs, C, Ds))
    row = lin.output_names.index(TIP_OUTPUT)
    Bv = np.vstack([Bs, base.B_y @ Ds + base.B_u])
    Ah, Bh, Ch = rotating_form(canceller, f_hz)
    return np.block([[A_cl, Bv @ Ch], [Bh @ C_cl[[row]], Ah + Bh @ Ds[[row]] @ Ch]])


def max_growth(M, T=0.01) -> float:
    return float(np.log(np.abs(np.linalg.eigvals(M)).max()) / T)  # 1/s


def at_pose(canceller, i):
    canceller.reset(None)
    canceller.base.set_weights(np.eye(len(canceller.base.designs))[i])


@pytest.mark.parametrize("config, f_hz", [(c, f) for c in POSES for f in (0.2, 0.3, 0.4, 0.47, 0.5)])
def test_the_loop_is_stable_at_the_design_poses(crossover, canceller, config, f_hz):
    """The exact linear closed loop (boom, scheduled lateral LQG at the pose, canceller up to 4 Hz in its rotating
    form) has every pole inside the unit circle, over the pump's stroke frequencies. Measured: the slowest pole at
    −0.0028 1/s everywhere (the LQG's correction drift, which LateralLoop's washout takes out). m-fold at 0.2 Hz was a
    gap (+0.057 1/s) with the lateral LQG before its estimator modelled the pipe's lateral forces."""
    at_pose(canceller, POSES.index(config))
    assert max_growth(rotating_loop(linear_model(config, boom=crossover), canceller, f_hz)) < 0.0


def test_the_one_adaptation_rate_was_unstable(crossover):
    """Why the rate is per harmonic (module doc, "Adaptation"): the cylinders' one 0.05 Hz rate on the lateral loop,
    long-span at 0.47 Hz, destabilises the 1.2 Hz lateral mode (measured +0.81 1/s)."""
    base = make_controller("lqg-lateral", crossover, "long-span", scheduled=False)
    lin = linear_model("long-span", boom=crossover)
    c = design_lateral_canceller(base, crossover, [lin], up_to_hz=6.0, stability_factor=None)
    c.reset(None)
    M = rotating_loop(lin, c, STROKE_HZ)
    assert max_growth(M) > 0.5
    c = design_lateral_canceller(base, crossover, [lin], up_to_hz=6.0)
    c.reset(None)
    assert max_growth(rotating_loop(lin, c, STROKE_HZ)) < 0.0


PAIRS = (("long-span", "high-reach"), ("long-span", "m-fold"), ("high-reach", "m-fold"))


@pytest.mark.parametrize("pair, fraction", [(p, f) for p in PAIRS for f in (0.0, 0.125, 0.375, 0.625, 0.875)])
def test_averaged_adaptation_converges_between_the_poses(crossover, canceller, pair, fraction):
    """At the named poses (fraction 0) and 1/8, 3/8, 5/8, 7/8 of the way between two (between the schedule's grid
    poses: the blended inverse against the plant there, with the blended LQG), pumping at 0.47 Hz: every eigenvalue
    of G_true P has a real part above −λ at every cancelled harmonic (harmonic.py's module doc, "Robustness").
    Measured: at least 0.73 (1/8 of the way from high-reach to m-fold, where it was −0.227 at the 3rd harmonic, a
    gap, with the lateral LQG before its estimator modelled the pipe's lateral forces). The blend's magnitude is off
    by up to 14x (7/8 of the way from long-span to high-reach, 3rd harmonic), which speeds that harmonic's
    adaptation as much."""
    qa, qb = (np.asarray(crossover.configurations[p], float) for p in pair)
    angles = np.degrees((1 - fraction) * qa + fraction * qb)
    lin = linear_model(boom=crossover, angles_deg=list(angles))
    canceller.reset(None)
    canceller.base.schedule(lin.y0)
    canceller.stroke_clock.period_s = 1.0 / STROKE_HZ
    canceller._retabulate()
    n = canceller.n_harmonics
    G_true = lateral_secondary_path(lin, canceller.base, STROKE_HZ * np.arange(1, n + 1))
    margin = phase_margin(canceller._P[:n], G_true)
    assert margin > -canceller.leakage, margin
    if fraction == 0.0:
        assert margin == pytest.approx(1 / 1.01, rel=1e-6)  # the design plant: G P = 1/(1 + ρ²) exactly


def test_secondary_path_matches_the_cosimulation(crossover):
    """The secondary path on the open loop (a zero base) against the nonlinear co-simulation: a 2e-4 rad slew
    correction sinusoid at 0.47 / 1.41 / 3.29 Hz, pump off, noiseless, long-span; the lateral tip-5 acceleration per
    applied correction (single-bin DFT over whole periods after 15 s). Measured within 0.7 % and 0.5°."""
    import boompump.cosim.simulation as cs
    from boompump.cosim.scenario import parse_scenario

    lin = linear_model("long-span", boom=crossover)
    zero = zero_base(lin)

    class Sine:
        sample_time_s, name, n_commands = 0.01, "sine", 1

        def __init__(self, f):
            self.f, self.n, self.sensor_names = f, 0, lin.output_names

        def reset(self, y=None):
            self.n = 0

        def output(self, y):
            self.n += 1
            return np.array([2e-4 * math.sin(2 * math.pi * self.f * self.n * 0.01)])

        def advance(self, u):
            pass

    text = 'name = "x"\nconfig = "long-span"\nduration_s = 30.0\n'
    for f in (0.47, 1.41, 3.29):
        sim = cs.CoSimulation(parse_scenario(tomllib.loads(text), source=text), boom=crossover, controller=Sine(f),
                              noise=None)
        hist, loop = [], sim.control_loop
        update = loop.update

        def record(u_op, update=update):
            c = update(u_op)
            hist.append((sim.physics.data.time, c[0]))
            return c

        loop.update = record
        res = sim.run(progress=False)
        t, lat, h = res.time_s, np.asarray(res.signals["tip5_lateral_acceleration"]), np.array(hist)
        t0 = 30.0 - int(15.0 * f) / f
        y = np.mean(lat[t >= t0] * np.exp(-2j * np.pi * f * t[t >= t0]))
        u = np.mean(h[h[:, 0] >= t0, 1] * np.exp(-2j * np.pi * f * h[h[:, 0] >= t0, 0]))
        G = lateral_secondary_path(lin, zero, [f])[0, 0, 0]
        assert abs(y / u) == pytest.approx(abs(G), rel=0.03), f
        assert abs(np.degrees(np.angle(y / u / G))) < 3.0, f


def test_the_budgets_bound_the_slew_correction(crossover, canceller):
    """Driven by a large error at every harmonic, the canceller's worst-case rate Σ h ω |θ_h| and acceleration
    Σ (h ω)² |θ_h| stay within the budgets, half the drive's [slew] limits (the scaling is what bounds them)."""
    limits = SlewLimits.of(crossover)
    c = canceller
    c.reset(None)
    c.base.set_weights(np.eye(len(c.base.designs))[0])
    y = np.array(c.base.y_ref, float)
    row = list(c.sensor_names).index(TIP_OUTPUT)
    period = 1.0 / STROKE_HZ
    grew = 0.0
    for k in range(6000):
        t = k * 0.01
        c.stroke_clock.observe(int(t / period), t)
        y[row] = c.base.y_ref[row] + 50.0 * sum(math.sin(2 * math.pi * h * STROKE_HZ * t) for h in range(1, 9))
        u = c.output(y)
        c.advance(u)
        if c.n_harmonics:
            w = 2 * np.pi / c.stroke_clock.period_s * np.arange(1, c.n_harmonics + 1)
            a = np.abs(c.theta[: c.n_harmonics, 0])
            assert w @ a <= 0.5 * limits.max_rate_rad_s * (1 + 1e-9)
            assert (w**2) @ a <= 0.5 * limits.max_acceleration_rad_s2 * (1 + 1e-9)
            grew = max(grew, (w**2) @ a)
    assert c.stroke_clock.locked and grew > 0.9 * 0.5 * limits.max_acceleration_rad_s2  # the budget was reached


def test_the_smoothed_stroke_clock_turns_without_steps():
    """StrokeClock(smoothing_s=0.5) against the plain clock on changeovers with ±3 % jitter: both lock, the plain
    phase steps at each changeover (by up to 2π·6 %), the smoothed one advances by 2π T/T̄ plus at most 2 % of the
    step per 10 ms sample, and it follows the plain phase (median distance below 0.3 rad)."""
    from boompump.controllers.harmonic import StrokeClock

    rng = np.random.default_rng(3)
    events = np.cumsum(2.0 * (1 + 0.03 * rng.uniform(-1, 1, 40)))
    plain, smooth = StrokeClock(), StrokeClock(0.5)
    jumps, devs, lag = [], [], []
    last = None
    for k in range(7000):
        t = k * 0.01
        n = int(np.searchsorted(events, t))
        plain.observe(n, t)
        smooth.observe(n, t)
        if smooth.locked and last is not None and last[0]:
            step = (smooth.phase_rad - last[1] - 2 * np.pi * 0.01 / smooth.period_s + np.pi) % (2 * np.pi) - np.pi
            jump = (plain.phase_rad - last[2] - 2 * np.pi * 0.01 / plain.period_s + np.pi) % (2 * np.pi) - np.pi
            devs.append(abs(step))
            jumps.append(abs(jump))
            lag.append(abs((plain.phase_rad - smooth.phase_rad + np.pi) % (2 * np.pi) - np.pi))
        last = (smooth.locked, smooth.phase_rad, plain.phase_rad)
    assert plain.locked and smooth.locked
    assert max(jumps) > 0.1  # the plain clock steps
    assert max(devs) <= 0.02 * max(jumps) + 1e-9
    assert np.percentile(lag, 50) < 0.3


def test_make_controller_and_a_scenario_table_turn_it_on(tmp_path):
    """``make_controller("lqg-lateral", boom, reject_harmonics=True)`` and a scenario's [controller] table build the
    slew drive's canceller; in the co-simulation LateralLoop feeds its stroke clock, which locks on the pump."""
    from boompump.cosim.scenario import load_scenario
    from boompump.cosim.simulation import CoSimulation

    f = tmp_path / "lateral-cancel.toml"
    f.write_text(f'name = "c"\nboom = "{models.path("boom40-crossover.toml")}"\nconfig = "long-span"\nduration_s = 25.0\n'
                 '[pump]\nstroke_frequency_hz = 0.45\n[controller]\nname = "lqg-lateral"\nreject_harmonics = true\n',
                 encoding="utf-8")
    sim = CoSimulation(load_scenario(f))
    c = sim.controller
    assert isinstance(c, HarmonicCanceller) and c.tip_outputs == (TIP_OUTPUT,) and c.n_commands == 1
    assert c.up_to_hz == 4.0 and "slew drive" in c.description
    res = sim.run(progress=False)
    assert res.status == "complete" and c.stroke_clock.locked
    assert c.stroke_clock.period_s == pytest.approx(1 / 0.45, rel=0.02)
    assert c.n_harmonics == 8 and np.abs(c.theta[:8]).max() > 0


# ---------------------------------------------------------------- the co-simulation: boom40-crossover pumping sideways

def _pumping(boom, controller, duration_s=60.0):
    """Long-span pumping at STROKE_HZ: lateral and in-plane tip-5 acceleration RMS over the last 20 s, broadband and
    below 4 Hz, and the slew correction at every controller sample (rad)."""
    from scipy.signal import butter, sosfiltfilt

    from boompump.cosim.scenario import parse_scenario
    from boompump.cosim.simulation import CoSimulation

    text = (f'name = "x"\nconfig = "long-span"\nduration_s = {duration_s}\n[pump]\nstroke_frequency_hz = {STROKE_HZ}\n'
            'ramp_s = 5.0\n')
    sim = CoSimulation(parse_scenario(tomllib.loads(text), source=text), boom=boom, controller=controller)
    loop = sim.lateral_loop or (sim.control_loop if isinstance(controller, (HarmonicCanceller, LinearController))
                                and CoSimulation.lateral_control(controller) else None)
    hist = []
    if loop is not None:
        update = loop.update

        def record(u_op):
            c = update(u_op)
            hist.append((sim.physics.data.time, c[0]))
            return c

        loop.update = record
    res = sim.run(progress=False)
    assert res.status == "complete"
    t = res.time_s
    keep = t >= duration_s - 20.0
    sos = butter(4, 4.0, fs=1.0 / (t[1] - t[0]), output="sos")
    lat, v = np.asarray(res.signals["tip5_lateral_acceleration"]), np.asarray(res.signals["tip5_acceleration"])
    out = {"lateral": np.sqrt(np.mean(lat[keep] ** 2)), "lateral_4hz": np.sqrt(np.mean(sosfiltfilt(sos, lat)[keep] ** 2)),
           "vertical": np.sqrt((v[keep] ** 2).sum(1).mean()),
           "vertical_4hz": np.sqrt((sosfiltfilt(sos, v, axis=0)[keep] ** 2).sum(1).mean()),
           "lateral_std_m": float(np.std(np.asarray(res.signals["tip5_lateral_position"])[keep])), "sim": sim}
    if hist:
        h = np.array(hist)
        rate = np.diff(h[:, 1]) / np.diff(h[:, 0])
        out["peak_rate"] = np.abs(rate).max()
        out["peak_acceleration"] = np.abs(np.diff(rate) / np.diff(h[1:, 0])).max()
    return out


def _db(a, b):
    return 20 * math.log10(a / b)


@pytest.fixture(scope="module")
def crossover_runs(crossover):
    lin = linear_model("long-span", boom=crossover)
    return {"open": _pumping(crossover, None),
            "lqg": _pumping(crossover, make_controller("lqg-lateral", crossover)),
            "lqg+cancel": _pumping(crossover, make_controller("lqg-lateral", crossover, reject_harmonics=True)),
            "cancel alone": _pumping(crossover, design_lateral_canceller(zero_base(lin), crossover, [lin]))}


@pytest.mark.slow
def test_the_cancellation_through_the_slew_drive_in_the_cosimulation(crossover, crossover_runs):
    """boom40-crossover, long-span, pumping at 0.47 Hz for 60 s (default noise), lateral tip-5 acceleration RMS over
    the last 20 s. Measured: open 1.925 m/s² (0.271 below 4 Hz: 93 % of the power is at 4-10 Hz, the 13th-19th
    harmonics); lqg-lateral 1.873 (0.251); lqg-lateral + cancellation 1.847 (0.178): −0.12 dB broadband, −3.0 dB
    below 4 Hz against lqg-lateral; the cancellation alone (on a zero base) −0.07 / −2.55 dB against the open loop,
    its correction's peak rate 0.10°/s and acceleration 2.6°/s² (drive: 6°/s, 5°/s²; 15.1°/s² before the stroke
    clock's phase smoothing: the changeovers' phase steps). The floors (−2.0 dB below 4 Hz on lqg-lateral, −1.5 dB
    alone, broadband at most +0.3 dB) sit under the measured figures by 1.0 and 1.05 dB: the drive's 5°/s² allows
    little (controllers/lateral_harmonic.py, "What the drive can do"). With the lateral LQG before its estimator
    modelled the pipe's lateral forces (2.633 / 0.963 alone) the cancellation took −1.1 dB below 4 Hz off it."""
    r = crossover_runs
    for k in ("lqg", "lqg+cancel", "cancel alone"):
        print(f"{k}: lateral RMS {r[k]['lateral']:.3f} m/s2 ({_db(r[k]['lateral'], r['open']['lateral']):+.2f} dB), "
              f"below 4 Hz {r[k]['lateral_4hz']:.3f} ({_db(r[k]['lateral_4hz'], r['open']['lateral_4hz']):+.2f} dB); "
              f"correction peak rate {np.degrees(r[k]['peak_rate']):.2f} deg/s, acceleration "
              f"{np.degrees(r[k]['peak_acceleration']):.1f} deg/s2")
    print(f"open: {r['open']['lateral']:.3f} m/s2, below 4 Hz {r['open']['lateral_4hz']:.3f}")
    assert _db(r["lqg+cancel"]["lateral_4hz"], r["lqg"]["lateral_4hz"]) <= -2.0
    assert _db(r["lqg+cancel"]["lateral"], r["lqg"]["lateral"]) <= 0.3
    assert _db(r["cancel alone"]["lateral_4hz"], r["open"]["lateral_4hz"]) <= -1.5
    assert _db(r["cancel alone"]["lateral"], r["open"]["lateral"]) <= 0.3
    # the cancellation's own slew correction (alone: all of it) within the drive's rate and acceleration
    limits = SlewLimits.of(crossover)
    assert r["cancel alone"]["peak_rate"] <= limits.max_rate_rad_s
    assert r["cancel alone"]["peak_acceleration"] <= limits.max_acceleration_rad_s2
    assert r["lqg+cancel"]["peak_rate"] <= limits.max_rate_rad_s * (1 + 1e-9)  # LateralLoop's limits
    assert r["lqg+cancel"]["peak_acceleration"] <= limits.max_acceleration_rad_s2 * (1 + 1e-9)


@pytest.mark.slow
def test_the_lateral_lqg_lowers_the_crossover_response_within_the_drive(crossover, crossover_runs):
    """lqg-lateral alone on boom40-crossover pumping (long-span, 0.47 Hz, 60 s): the lateral tip-5 acceleration RMS
    over the last 20 s is not worse than the open loop's, broadband and below 4 Hz, and the slew correction stays
    within the drive's rate and acceleration (LateralLoop limits both). Measured: 1.873 against 1.925 m/s² (−0.24 dB),
    0.251 against 0.271 below 4 Hz (−0.68 dB); correction peak rate 0.19°/s, acceleration 5.0°/s² (the loop's limit
    engaged). Before the estimator modelled the pipe's lateral forces and the loop limited the acceleration: 2.633
    (+2.7 dB) / 0.963 (+11.0 dB), 5.2°/s and 220°/s² (controllers/lateral.py, docs/control.md)."""
    r = crossover_runs
    limits = SlewLimits.of(crossover)
    assert r["lqg"]["lateral"] < r["open"]["lateral"] and r["lqg"]["lateral_4hz"] < r["open"]["lateral_4hz"]
    assert r["lqg"]["peak_acceleration"] <= limits.max_acceleration_rad_s2 * (1 + 1e-9)
    assert r["lqg"]["peak_rate"] <= limits.max_rate_rad_s * (1 + 1e-9)


@pytest.mark.slow
def test_the_centred_boom_stays_still():
    """boom40-spatial (the line on the axis: no lateral forcing), the same pumping with lqg-lateral and the
    cancellation: the tip stays laterally still (std over the last 20 s below 5 cm, as test_spatial_control's
    stillness) and the canceller's amplitudes stay at noise level. Measured: std 2.05 mm (0.117 m/s² RMS, from the sensor
    noise; open loop exactly 0), max |θ| 1.7e-4° (floor 1e-3°)."""
    spatial = load_boom(models.path("boom40-spatial.toml"))
    r = _pumping(spatial, make_controller("lqg-lateral", spatial, reject_harmonics=True))
    c = r["sim"].controller
    print(f"centred: lateral std {r['lateral_std_m'] * 1e3:.2f} mm, max |theta| {np.degrees(np.abs(c.theta).max()):.2e} deg")
    assert c.stroke_clock.locked and r["lateral_std_m"] < 0.05
    assert np.degrees(np.abs(c.theta).max()) < 1e-3


@pytest.mark.slow
def test_both_loops_with_their_cancellations_together(crossover, crossover_runs):
    """``CoSimulation(controller=(vertical, lateral))`` on boom40-crossover, both with the cancellation (lqg through
    the cylinders, lqg-lateral through the slew drive), the same pumping: neither loop makes the other's plane
    worse (within 0.5 dB of each loop alone, broadband and below 4 Hz)."""
    vertical = make_controller("lqg", crossover, reject_harmonics=True)
    alone_v = _pumping(crossover, vertical)
    vertical = make_controller("lqg", crossover, reject_harmonics=True)
    both = _pumping(crossover, (vertical, make_controller("lqg-lateral", crossover, reject_harmonics=True)))
    alone_l = crossover_runs["lqg+cancel"]
    o = crossover_runs["open"]
    print(f"vertical RMS: open {o['vertical']:.3f}, vertical loop alone {alone_v['vertical']:.3f}, both "
          f"{both['vertical']:.3f} m/s2 (below 4 Hz {o['vertical_4hz']:.3f} / {alone_v['vertical_4hz']:.3f} / "
          f"{both['vertical_4hz']:.3f}); lateral RMS: lateral loop alone {alone_l['lateral']:.3f}, vertical alone "
          f"{alone_v['lateral']:.3f}, both {both['lateral']:.3f} (below 4 Hz {alone_l['lateral_4hz']:.3f} / "
          f"{alone_v['lateral_4hz']:.3f} / {both['lateral_4hz']:.3f})")
    sim = both["sim"]
    assert sim.control_loop.samples > 0 and sim.lateral_loop.samples > 0 and sim.lateral_loop.controller.stroke_clock.locked
    for key in ("vertical", "vertical_4hz"):
        assert _db(both[key], alone_v[key]) <= 0.5, key
    for key in ("lateral", "lateral_4hz"):
        assert _db(both[key], alone_l[key]) <= 0.5, key
