"""Moving the boom as an operator does (issue 17): IK of the deflected boom, time laws and shapers, tip moves in
scenarios, and `boompump motion-eval`.

Truth: the deflected tip at rest is taken from a freshly built boom's MuJoCo static equilibrium
(`BoomPhysics.set_configuration` on a new model, not the IK's scratch one); the shapers and the optimal law are
checked on a damped oscillator driven by the law's acceleration, integrated by scipy's `lsim` (an independent
path from the closed forms they are designed by).
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy.signal import lsim

from boompump.boom.boomfile import load_boom
from boompump.boom.physics import BoomPhysics
from boompump.cosim.scenario import parse_scenario
from boompump.errors import InputError
from boompump.motion import evaluate as ev
from boompump.motion import ik, shaping
from boompump.motion import trajectory as tr


@pytest.fixture(scope="module")
def boom():
    return load_boom()


@pytest.fixture(scope="module")
def kin(boom):
    return ik.BoomKinematics(boom)


def _truth_tip(boom, q):
    p = BoomPhysics(boom, angles_deg=list(np.degrees(q)))
    sites = [p.tip_site(i + 1) for i in range(boom.n_links)]
    return p.tip_position_m(boom.n_links), p.data.site_xpos[sites][:, 2].min()


def _random_targets(kin, boom, n, seed):
    """Reachable targets by construction: the deflected tips of random poses within the usable bounds that the
    boom can hold with the clearance kept, in the working envelope: at most 38 m from the joint-0 pivot (the last
    2 m before the 40 m of the stretched, kinematically singular boom are left out: there the solver missed one
    target in 200, see docs/motion.md)."""
    rng = np.random.default_rng(seed)
    out = []
    lo, hi = kin.bounds_rad[:, 0], kin.bounds_rad[:, 1]
    while len(out) < n:
        q = lo + rng.random(len(lo)) * (hi - lo)
        try:
            pose = kin.deflected(q)
        except InputError:
            continue
        if pose.points_m[:, 1].min() >= kin.limits.min_clearance_m + 0.5 and np.hypot(*(pose.tip_m - kin.pivot_m)) <= 38.0:
            out.append(pose.tip_m)
    return out


def _check_targets(boom, kin, targets, start):
    worst, fails = 0.0, []
    for i, target in enumerate(targets):
        pose = kin.solve(target, ik.Posture("near", start), boom.angles(start), label=f"target {i}")
        q = pose.angles_rad
        assert np.all(q >= kin.bounds_rad[:, 0] - 1e-9) and np.all(q <= kin.bounds_rad[:, 1] + 1e-9), i
        for j, jt in enumerate(boom.joints):  # strokes inside the cylinder (geometric)
            s = float(np.asarray(__import__("boompump.boom.cylinders", fromlist=["x"]).stroke_m(jt.cylinder, q[j])))
            assert -1e-9 <= s <= jt.cylinder.stroke_m + 1e-9
        tip, low = _truth_tip(boom, q)
        err = float(np.hypot(*(tip - target)))
        worst = max(worst, err)
        assert low >= kin.limits.min_clearance_m - 1e-3, i
        if err > 0.020:
            fails.append((i, err))
    assert not fails, f"targets missed by more than 20 mm: {fails[:5]}"
    return worst


def test_ik_reaches_random_targets_within_20_mm_fast(boom, kin):
    """20 random reachable targets from m-fold: the deflected tip (fresh model's equilibrium) within 20 mm."""
    worst = _check_targets(boom, kin, _random_targets(kin, boom, 20, seed=1), "m-fold")
    assert worst < 0.020


@pytest.mark.slow
def test_ik_reaches_200_random_targets_within_20_mm(boom, kin):
    worst = _check_targets(boom, kin, _random_targets(kin, boom, 200, seed=17), "m-fold")
    assert worst < 0.020


def test_sag_compensation_matters(boom, kin):
    """Without the sag compensation the rigid IK misses the deflected target by the sag (about 0.8 m in
    long-span): the compensated solution is what reaches it (a test that can fail)."""
    q0 = boom.angles("long-span")
    start = kin.deflected(q0)
    assert np.hypot(*start.deflection_m) > 0.5
    target = start.tip_m + np.array([-3.0, 2.0])
    pose = kin.solve(target, ik.Posture("near", "long-span"), q0)
    tip, _ = _truth_tip(boom, pose.angles_rad)
    assert np.hypot(*(tip - target)) < 0.005
    rigid = kin.rigid_tip(pose.angles_rad)
    assert np.hypot(*(rigid - target)) > 0.3


def test_straight_line_is_continuous(boom, kin):
    """Along a straight line the joints move continuously: halving the spacing of the path's points halves the
    largest joint step (a jump would not shrink), and the tips lie on the line."""
    q0 = boom.angles("m-fold")
    end = kin.deflected(q0).tip_m + np.array([5.0, 0.0])
    steps = []
    for n in (16, 31):
        plan = ik.plan_line(kin, q0, end, ik.Posture("near", "m-fold"), n)
        steps.append(np.abs(np.diff(plan.angles_rad, axis=0)).max())
        line = plan.start_m + plan.sigma[:, None] * (plan.end_m - plan.start_m)
        assert np.abs(plan.tips_m - line).max() < 2.5e-3
    assert steps[1] < 0.6 * steps[0]
    assert steps[1] < math.radians(1.0)


def test_path_off_the_stretched_start_is_reproducible(boom, kin):
    """The stretched boom is singular (its tip Jacobian has rank one: `ik.stretched`); a line leaving it bends the
    joints as the square root of the way. Warm-started on it alone, the first path point of high-reach's -5 m line
    depended on round-off (0.59 deg on joint 1 between one and two BLAS threads, a kink: joint 1 at -0.46 deg, then
    +0.25). Now that point is the least-cost solution from the start nudged both ways as well: the path is smooth
    there (the first point's joint-1 angle between the start's and the second point's) and the same solved from
    the start bent a hair (1e-9 rad, a stand-in for round-off) to 1e-4 deg."""
    q0 = boom.angles("high-reach")
    assert ik.stretched(kin, q0) and not ik.stretched(kin, boom.angles("m-fold"))
    end = kin.deflected(q0).tip_m + np.array([-5.0, 0.0])
    plans = [ik.plan_line(kin, q0 + dq, end, ik.Posture("near", "high-reach"), 31) for dq in (0.0, 1e-9)]
    q = np.degrees(plans[0].angles_rad)
    assert 0.0 <= q[1, 1] <= q[2, 1]
    assert np.degrees(np.abs(plans[0].angles_rad - plans[1].angles_rad)).max() < 1e-4


@pytest.mark.parametrize("posture", ["minimum-motion", "link1-still", "near:high-reach", "flow-weighted"])
def test_postures(boom, kin, posture):
    q0 = boom.angles("high-reach")
    end = kin.deflected(q0).tip_m + np.array([-3.0, -2.0])
    pose = kin.solve(end, ik.parse_posture(posture, boom), q0)
    if posture == "link1-still":
        assert pose.angles_rad[0] == pytest.approx(q0[0], abs=1e-12)
    assert np.hypot(*(pose.tip_m - end)) < 0.003


def test_minimum_motion_moves_less_than_a_distant_preference(boom, kin):
    q0 = boom.angles("high-reach")
    end = kin.deflected(q0).tip_m + np.array([-3.0, -2.0])
    near = kin.solve(end, ik.Posture("minimum-motion"), q0)
    far = kin.solve(end, ik.Posture("near", "m-fold"), q0)
    assert np.linalg.norm(near.angles_rad - q0) < np.linalg.norm(far.angles_rad - q0)


@pytest.mark.parametrize("target, words", [((60.0, 10.0), "beyond the boom's reach"),
                                           ((20.0, 0.5), "below the minimum ground clearance"),
                                           ((-10.0, 20.0), "no pose within")])
def test_unreachable_targets_refused_with_a_reason(boom, kin, target, words):
    with pytest.raises(InputError, match=words) as exc:
        kin.solve(np.array(target), ik.Posture("near", "m-fold"), boom.angles("m-fold"), label="to_m")
    assert "\n" not in str(exc.value) and str(exc.value).startswith("to_m:")


def test_too_fast_move_refused(boom):
    """The straight boom is kinematically singular: pulling its tip in 5 m in 3 s asks cylinder 0 for several
    times its valve's flow, and the refusal says how long the move needs."""
    with pytest.raises(InputError, match=r"--duration: the move asks cylinder0 for \d+ % .* at least \d+\.\d s"):
        ev.prepare("long-span", [-5.0, 0.0], 3.0, boom)


def test_flow_weighted_posture_makes_the_long_span_move_feasible(boom, kin):
    """The redundancy resolved in units of each joint's top speed (`ik.Posture("flow-weighted")`): the joint rate
    limits at long-span's pose, stroke-rate limit over dstroke/dθ, are independent of that formula (the valve's
    flow over the piston or annulus area, the stroke's finite difference) within 1e-6; with them, long-span's -5 m
    in 3 s, refused with near:long-span (cylinder 0 at 595 % of its usable flow), needs at most 80 % of every
    cylinder's (measured 74 % on cylinder 2; the base cylinder, 2.8 deg/s, 34 %)."""
    from boompump.boom import cylinders

    q0 = boom.angles("long-span")
    rate = kin.joint_rate_limits_rad_s(q0)
    ext, ret = tr.stroke_rate_limits_m_s(boom, kin.limits, q0[None, :])
    for j, jt in enumerate(boom.joints):
        ds = (float(cylinders.stroke_m(jt.cylinder, q0[j] + 1e-4)) - float(cylinders.stroke_m(jt.cylinder, q0[j] - 1e-4))) / 2e-4
        assert rate[j] == pytest.approx(min(ext[0, j], ret[0, j]) / abs(ds), rel=1e-6)
    assert rate[0] < rate[-1] / 10.0
    move = ev.prepare("long-span", [-5.0, 0.0], 3.0, boom, posture="flow-weighted")
    share = tr.peak_flow_share(boom, move.plan, move.law, move.limits)
    print(f"long-span -5 m / 3 s, flow-weighted: flow shares {np.round(100 * share).tolist()} %")
    assert share.max() < 0.8
    with pytest.raises(InputError, match="cylinder0 for 5"):
        ev.prepare("long-span", [-5.0, 0.0], 3.0, boom)


def _oscillator_residual(law, f_hz, zeta, after_s=15.0):
    t = law.times_s()
    tt = np.arange(0.0, t[-1] + after_s, law.dt_s)
    s = np.interp(tt, t, law.sigma, right=1.0)
    a = np.gradient(np.gradient(s, law.dt_s), law.dt_s)
    w = 2 * math.pi * f_hz
    _, y, _ = lsim(([1.0], [1.0, 2 * zeta * w, w * w]), a, tt)
    return float(np.sqrt(np.mean(y[tt > t[-1]] ** 2)))


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_shapers_on_an_oscillator(kind):
    """On a damped oscillator (0.47 Hz, 1.4 %) driven by the law's acceleration (lsim): the shaped minimum-jerk
    move's residual over the unshaped one's is the shaper's V(ω) (`residual_share`), designed on the exact
    frequency and 20 % off it; ZV and ZVD cancel the residual at the design frequency, the EI leaves its 5 %
    tolerance there and stays below 10 % (-20 dB) over ±20 %, where ZV leaves 25-37 %."""
    f, z = 0.47, 0.014
    law = tr.minimum_jerk_law(3.0)
    r0 = _oscillator_residual(law, f, z)
    for err in (-0.2, 0.0, 0.2):
        s = shaping.shaper(kind, f * (1 + err), z)
        shaped = shaping.shape_law(law, s, kind)
        assert np.all(np.diff(shaped.sigma) >= -1e-9) and shaped.sigma[-1] == pytest.approx(1)
        ratio = _oscillator_residual(shaped, f, z) / r0
        v = shaping.residual_share(s, f, z)
        assert ratio == pytest.approx(v, rel=0.1, abs=2e-3), err
        if kind == "ei":
            assert v < 0.10
        if kind == "zv" and err:
            assert v > 0.25
    if kind == "ei":
        assert shaping.residual_share(shaping.shaper("ei", f, z), f, z) == pytest.approx(shaping.EI_TOLERANCE, rel=0.05)
    else:
        assert shaping.residual_share(shaping.shaper(kind, f, z), f, z) < 1e-12


def test_optimal_law_leaves_no_residual_in_the_move_time():
    """The model-based law: monotone, at rest at both ends, in the move's own 3 s, and its residual on the two
    modes it was designed on below 1 % of the unshaped move's (lsim), on each mode."""
    modes_hz, zetas = [0.47, 1.51], [0.014, 0.015]
    law = tr.minimum_jerk_law(3.0)
    opt = shaping.shaped_law("optimal", law, modes_hz, zetas)
    assert opt.duration_s == pytest.approx(3.0) and opt.added_s == pytest.approx(0.0)
    assert np.all(np.diff(opt.sigma) >= -1e-9) and opt.sigma[-1] == pytest.approx(1.0, abs=1e-9)
    for f, z in zip(modes_hz, zetas):
        assert _oscillator_residual(opt, f, z) < 0.01 * _oscillator_residual(law, f, z)


def _constant_path_modes(f_hz, zeta):
    """A path model (`pathmodal.PathModes`) of one oscillator whose coefficients do not change along the path,
    forced by σ'' alone (g1 = 1): the oscillator `_oscillator_residual` integrates independently (lsim)."""
    from boompump.motion import pathmodal

    sig = np.linspace(0.0, 1.0, 5)
    one = np.ones((5, 1))
    return pathmodal.PathModes(sig, 2 * math.pi * f_hz * one, zeta * one, one, 0 * one, 0 * one, np.array([[1.0, 0.0]]))


def test_path_modal_model_against_lsim():
    """The path model's exact-step integration (`pathmodal.modal_end_state`) against scipy's lsim on a constant
    oscillator: the end states (η, η') of the unshaped law and of ZVD agree to 1e-3 of the unshaped one; the robust
    zero-residual law (`zero_residual_law`) leaves below 1e-4 of the unshaped residual on lsim, and with the
    frequency 5 % off below 5 % (its zero slope; measured 2.8 %), the non-robust one 18 %."""
    from boompump.motion import pathmodal

    f, z = 0.47, 0.014
    pm = _constant_path_modes(f, z)
    law = tr.minimum_jerk_law(3.0)
    r0 = _oscillator_residual(law, f, z)
    w = 2 * math.pi * f
    amp0 = None
    for lw in (law, shaping.shaped_law("zvd", law, [f], [z])):
        x = pathmodal.modal_end_state(pm, lw)[0]
        t = lw.times_s()
        a = np.gradient(np.gradient(lw.sigma, lw.dt_s), lw.dt_s)
        _, _, xs = lsim(([[0.0, 1.0], [-w * w, -2 * z * w]], [[0.0], [1.0]], np.eye(2), [[0.0], [0.0]]), a, t)
        amp0 = amp0 or math.hypot(xs[-1, 0], xs[-1, 1] / w)
        assert math.hypot(*((x - xs[-1]) * [1.0, 1.0 / w])) < 1e-3 * amp0
    robust = tr.TimeLaw(law.dt_s, pathmodal.zero_residual_law(pm, 3.6, law.dt_s, robust=True), 3.0)
    plain = tr.TimeLaw(law.dt_s, pathmodal.zero_residual_law(pm, 3.6, law.dt_s, robust=False), 3.0)
    assert _oscillator_residual(robust, f, z) < 1e-4 * r0
    off = [_oscillator_residual(lw, f * 1.05, z) / _oscillator_residual(law, f * 1.05, z) for lw in (robust, plain)]
    assert off[0] < 0.05 and off[1] > 3 * off[0], off  # measured 2.8 % and 18 %


def test_path_optimal_law_zeroes_the_path_model(m_fold_move):
    """The design's own check on m-fold's +5 m line: the path's modes change (f1 0.574 -> 0.531 Hz, the slope
    gain g1 nearly doubles), the frozen-model 'optimal' law leaves most of the unshaped line's modal residual (0.73
    of it measured), the path-optimal law zero to round-off (< 1e-9 of it), and at +-5 % frequency error at most 10 %
    (its robustness criterion); monotone, within the valves' flow, deterministic (the same law twice)."""
    from boompump.motion import pathmodal

    move = m_fold_move
    law = ev.strategy_law(move, "path-optimal")
    pm = move.path_modes
    f = pm.frequencies_hz[:, 0]
    assert f[0] - f[-1] > 0.03 and pm.g1[-1, 0] > 1.5 * pm.g1[0, 0]
    unshaped = pathmodal.residual_tip_m(pm, pathmodal.modal_end_state(pm, move.law))
    frozen = pathmodal.residual_tip_m(pm, pathmodal.modal_end_state(pm, ev.strategy_law(move, "optimal")))
    res = pathmodal.residual_tip_m(pm, pathmodal.modal_end_state(pm, law))
    print(f"m-fold path model: unshaped {unshaped * 1e3:.1f} mm, optimal (frozen) {frozen * 1e3:.1f} mm, "
          f"path-optimal {res * 1e3:.2g} mm (+{law.added_s:.2f} s)")
    assert frozen > 0.5 * unshaped
    assert res < 1e-9 * unshaped
    for e in (0.95, 1.05):
        assert pathmodal.residual_tip_m(pm, pathmodal.modal_end_state(pm, law, e)) <= 0.1 * unshaped + 1e-12
    assert np.all(np.diff(law.sigma) >= -1e-9) and law.sigma[-1] == pytest.approx(1.0, abs=1e-9)
    assert tr.peak_flow_share(move.boom, move.plan, law, move.limits).max() <= 1.0
    assert 0.0 <= law.added_s < 2.68  # ZVD's on the end pose's two modes
    again = ev.strategy_law(move, "path-optimal")
    assert np.array_equal(again.sigma, law.sigma)


def test_added_time_of_each_shaper():
    """ZV adds half a damped period per shaped mode, ZVD and EI a whole one; the optimal law none when it is
    monotone in the move's own duration."""
    f, z = 0.5, 0.0
    law = tr.minimum_jerk_law(3.0)
    assert shaping.shaped_law("zv", law, [f], [z]).added_s == pytest.approx(1.0, abs=2e-3)
    assert shaping.shaped_law("zvd", law, [f], [z]).added_s == pytest.approx(2.0, abs=2e-3)
    assert shaping.shaped_law("ei", law, [f], [z]).added_s == pytest.approx(2.0, abs=2e-3)
    assert shaping.shaped_law("zv", law, [f, 1.5], [z, z]).added_s == pytest.approx(1.0 + 1 / 3, abs=4e-3)


def test_tip_moves_in_scenario_files():
    text = ('duration_s = 20.0\nconfig = "m-fold"\n[[tip_moves]]\nstart_s = 1.0\nduration_s = 4.0\nby_m = [5.0, 0.0]\n'
            '[[tip_moves]]\nstart_s = 6.0\nduration_s = 4.0\nto_m = [30.0, 20.0]\nposture = "near:m-fold"\n')
    sc = parse_scenario(tomllib.loads(text))
    assert sc.tip_moves[0].by_m == (5.0, 0.0) and sc.tip_moves[1].to_m == (30.0, 20.0)
    bad = {"by_m = [5.0]": "by_m: must be", "by_m = [5.0, 0.0]\nto_m = [1.0, 2.0]": "exactly one of to_m, by_m"}
    for body, words in bad.items():
        with pytest.raises(InputError, match=words):
            parse_scenario(tomllib.loads(f"duration_s = 5.0\n[[tip_moves]]\nstart_s = 0.0\nduration_s = 1.0\n{body}\n"))
    with pytest.raises(InputError, match="tip_velocity: must be"):
        parse_scenario(tomllib.loads("duration_s = 5.0\ntip_velocity = [[0.0, 1.0]]\n"))
    with pytest.raises(InputError, match="either joint-space"):
        parse_scenario(tomllib.loads("duration_s = 5.0\ntip_velocity = [[0.0, 0.1, 0.0], [1.0, 0.0, 0.0]]\n"
                                     "[[movements]]\nstart_s = 0.0\nduration_s = 1.0\ndelta_deg = [1.0, 0, 0, 0, 0]\n"))


def test_scenario_tip_move_runs_on_the_line(boom):
    """A scenario's tip move, run by the co-simulation: the tip ends on its target and follows the line (its
    distance from the line stays below the move's own vibration bound, 0.3 m, and ends small)."""
    from boompump.motion.simulate import run_tip_scenario

    text = ('duration_s = 14.0\nconfig = "m-fold"\n[[tip_moves]]\nstart_s = 1.0\nduration_s = 6.0\nby_m = [3.0, 1.0]\n'
            'posture = "near:m-fold"\n')
    res = run_tip_scenario(parse_scenario(tomllib.loads(text)), boom=boom)
    assert res.status == "complete"
    pos = res.signals["tip5_position"]
    start = pos[0]
    target = start + np.array([3.0, 1.0])
    d = (target - start) / np.hypot(*(target - start))
    off_line = np.abs((pos - start) @ np.array([-d[1], d[0]]))
    assert off_line.max() < 0.3
    assert np.hypot(*(pos[-50:].mean(axis=0) - target)) < 0.06


def test_motion_eval_cli_refuses_bad_input_with_status_2():
    for args, words in ((["--by-m", "5", "--duration", "3"], "--by-m: must be DX,DZ"),
                        (["--by-m", "-5,0", "--duration", "3", "--config", "long-span"], "--duration: the move asks"),
                        (["--by-m", "0,0.1", "--duration", "3", "--controller", "pid"], "--controller: must be")):
        p = subprocess.run([sys.executable, "-m", "boompump", "motion-eval", *args], capture_output=True, text=True)
        assert p.returncode == 2, p.stderr
        assert words in p.stderr and "Traceback" not in p.stderr and p.stderr.count("\n") == 1


@pytest.mark.slow
def test_motion_eval_json(tmp_path):
    p = subprocess.run([sys.executable, "-m", "boompump", "motion-eval", "--config", "m-fold", "--by-m", "5,0",
                        "--duration", "3", "--shaper", "zv", "--json", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    import json

    rep = json.loads(p.stdout)
    keys = {"shaper", "controller", "final_tip_error_mm", "residual_tip_rms_mm", "residual_tip_peak_mm",
            "settling_time_s", "added_move_time_s", "max_cylinder_force_n"}
    assert [r["shaper"] for r in rep["strategies"]] == ["joint", "zv"]
    assert all(keys <= set(r) for r in rep["strategies"])
    assert (tmp_path / "motion_eval.png").stat().st_size > 10000


@pytest.fixture(scope="module")
def m_fold_move(boom):
    return ev.prepare("m-fold", [5.0, 0.0], 3.0, boom)


def test_move_starts_from_rest_under_the_line_forces(boom):
    """The co-simulation's pre-roll switches the full line's static pipe forces onto a boom trimmed under gravity
    alone: the plain co-simulation then rings (m-fold: tens of mm over 12 s), the trajectory simulation, settled
    under those forces after the same pre-roll (`motion.rest.settle`), stays at rest to a fraction of a mm; its
    rest is the plain run's mean to a few mm (the same physics, without the ring-down)."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.motion import simulate

    sc = simulate.rest_scenario("m-fold", None, 12.0)
    plain = CoSimulation(sc, boom=boom)
    u0 = plain.start_commands[plain.physics.actuators]
    ring = plain.run(progress=False).signals["tip5_position"]
    held = tr.CommandTrajectory(1.0, tr.SAMPLE_S, np.array([u0, u0]), boom.angles("m-fold"))
    still = simulate.TrajectorySimulation(sc, held, boom=boom).run(progress=False).signals["tip5_position"]
    assert np.hypot(*(ring - ring[0]).T).max() > 0.030
    assert np.hypot(*(still - still[0]).T).max() < 0.5e-3
    assert np.hypot(*(still[0] - ring.mean(axis=0))) < 0.010


def test_valve_play_and_its_compensation():
    """The deadband's play (`trajectory.valve_rest_m`): a slow approach stops a set-point one half-width short on
    the side it comes from, a reversal inside the band moves nothing; `deadband_compensated` lands it on the end
    (the first row and the path kept)."""
    w_ext, w_ret = np.array([1e-4, 2e-4]), np.array([3e-4, 4e-4])
    ramp = np.linspace(0.0, 1.0, 201)[:, None] * np.array([0.01, -0.01])
    np.testing.assert_allclose(tr.valve_rest_m(ramp, w_ext, w_ret), [0.01 - 1e-4, -0.01 + 4e-4], atol=1e-15)
    # column 0: up 2e-4 (a follows to 1e-4), back 1e-4 (inside its 4e-4 wide band: a stays); column 1 stays inside
    wiggle = np.array([[0.0, 0.0], [2e-4, 1e-4], [1e-4, -3e-4]])
    np.testing.assert_allclose(tr.valve_rest_m(wiggle, w_ext, w_ret), [1e-4, 0.0], atol=1e-15)
    traj = tr.CommandTrajectory(1.0, 0.01, ramp, np.zeros(5))
    comp, delta = tr.deadband_compensated(traj, w_ext, w_ret)
    np.testing.assert_allclose(delta, [1e-4, -4e-4], atol=1e-12)
    np.testing.assert_allclose(tr.valve_rest_m(comp.commands_m, w_ext, w_ret), ramp[-1], atol=1e-12)
    assert np.array_equal(comp.commands_m[0], ramp[0])


def test_valves_stop_on_the_plan_with_the_deadband_compensated(boom):
    """The co-simulation's proportional valves (`boompump.boom.valves`, the truth here), m-fold, every cylinder
    moved 5 mm (minimum jerk, 2 s; cylinders 0 and 3 retracting): without the compensation each set-point stops
    d/K short of its command on the side it came from (measured 0.10, 0.06, 0.10, 0.39, 0.61 mm: d/K of the
    direction, `deadband_widths_m`, and the play predicts it to 0.3 um); with it, on the command to 0.3 um."""
    from boompump.motion import simulate

    sc = simulate.rest_scenario("m-fold", None, 5.0)
    p = BoomPhysics(boom, "m-fold")
    u0 = p.data.ctrl[p.actuators].copy()
    law = tr.minimum_jerk_law(2.0)
    step = np.array([-5e-3, 5e-3, 5e-3, -5e-3, 5e-3])
    traj = tr.CommandTrajectory(1.0, law.dt_s, np.ascontiguousarray(u0 + law.sigma[:, None] * step),
                                boom.angles("m-fold"))
    end = traj.commands_m[-1]
    for compensated in (False, True):
        sim = simulate.TrajectorySimulation(sc, traj, boom=boom, deadband_compensation=compensated)
        w_ext, w_ret = sim.deadband_widths_m()
        sim.run(progress=False)
        m, d = sim.physics.model, sim.physics.data
        a = d.act[[m.actuator_actadr[i] for i in sim.physics.actuators]]
        if compensated:
            np.testing.assert_allclose(sim.deadband_offset_m, np.where(step > 0, w_ext, -w_ret), rtol=1e-9)
            assert np.abs(a - end).max() < 2e-6
        else:
            short = np.where(step > 0, -w_ext, w_ret)
            np.testing.assert_allclose(a - end, short, rtol=0.02)
            assert np.abs(short).max() > 5e-4  # cylinder 4's 0.6 mm: a test that can fail
            np.testing.assert_allclose(tr.valve_rest_m(traj.commands_m, w_ext, w_ret), a, atol=2e-6)


def _db(ref, r):
    return 20 * math.log10(ref["residual_tip_rms_mm"] / r["residual_tip_rms_mm"])


@pytest.fixture(scope="module")
def high_reach_move(boom):
    return ev.prepare("high-reach", [-5.0, 0.0], 3.0, boom, n_modes=3)


@pytest.mark.slow
@pytest.mark.parametrize("pose, kinds, floor_db", [("m-fold", ("zvd", "ei", "path-optimal"), 20.0),
                                                   ("high-reach", ("zvd",), 20.0)])
def test_issue_20_db_by_shaping_alone(m_fold_move, high_reach_move, pose, kinds, floor_db):
    """Issue 17's figure: 5 m horizontal in 3 s, no pumping, the residual tip vibration (RMS about the final rest,
    10 s after the move) cut by >= 20 dB against the unshaped joint-space move of the same duration, in m-fold
    (ZVD and EI on 2 modes; measured 21.5 / 23.1 dB for +2.68 s; the model-based path-optimal law 22.5 dB for
    +0.60 s, the same with one or two BLAS threads) and in high-reach (ZVD on 3 modes: 21.1 dB for +3.64 s, 71.5 mm
    with one BLAS thread or two; it was 19.6 / 20.1 dB, 84.7 / 80.2 mm, while the IK's first path point off the
    stretched start depended on round-off: test_path_off_the_stretched_start_is_reproducible). Long-span's
    5 m in 3 s is refused by the valves (test_too_fast_move_refused). Reproduce:
    boompump motion-eval --config m-fold --by-m 5,0 --duration 3 (and --config high-reach --by-m -5,0 --modes 3)."""
    move = m_fold_move if pose == "m-fold" else high_reach_move
    rows = {}
    ref = ev.run(move, "joint")
    for kind in kinds:
        r = ev.run(move, kind)
        rows[(move.config, kind)] = _db(ref, r)
        print(f"{move.config} {kind}: {rows[(move.config, kind)]:.1f} dB for +{r['added_move_time_s']:.2f} s")
    assert min(rows.values()) >= floor_db, rows


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="ZV (no robustness) on m-fold's first two modes cuts the residual by 9.7 dB "
                                       "(+1.34 s), below the 10 dB floor measured before the start was settled "
                                       "(14.0 dB then, about the window mean)")
def test_zv_cuts_the_residual_in_m_fold(m_fold_move):
    ref = ev.run(m_fold_move, "joint")
    r = ev.run(m_fold_move, "zv")
    assert r["max_cylinder_force_share"] < 1.0
    assert _db(ref, r) > 10.0


@pytest.mark.slow
def test_robust_shaper_at_20_percent_frequency_error(m_fold_move, high_reach_move):
    """EI designed on modes 20 % off the true ones still cuts the residual by >= 10 dB (issue 17): measured m-fold
    32.1 / 14.6 dB, high-reach 14.9 / 18.4 dB at -20 / +20 % (14.1 / 17.0 before the first path point's fix). Reproduce: boompump motion-eval --config m-fold
    --by-m 5,0 --duration 3 --shaper ei --frequency-error 0.2 (and -0.2)."""
    for move in (m_fold_move, high_reach_move):
        ref = ev.run(move, "joint")
        for err in (-0.2, 0.2):
            db = _db(ref, ev.run(move, "ei", frequency_error=err))
            print(f"{move.config} EI at {100 * err:+.0f} %: {db:.1f} dB")
            assert db >= 10.0, (move.config, err, db)


@pytest.mark.slow
def test_scheduled_lqg_holds_m_fold_still_at_rest(boom):
    """The scheduled LQG in the loop at rest in m-fold (the start's commands held): the tip stays put. Measured:
    noiseless 0.1 mm, with the sensors' noise 0.8 mm RMS over 10-20 s (peak 1.5 mm). With the estimator's former
    disturbance intensities (dynamic pressure 5e5 Pa, pressure gradient 2e3 Pa/m; now 1.5e4 / 60, controllers/lqg.py)
    it wandered 14.6 mm RMS noiseless (corrections to 1.6 mm of stroke): the 'drift at rest' that kept shaping +
    LQG below shaping alone in m-fold."""
    from boompump.motion import simulate

    lqg = ev._controller("lqg", boom, "m-fold")
    p = BoomPhysics(boom, "m-fold")
    u0 = p.data.ctrl[p.actuators].copy()
    held = tr.CommandTrajectory(1.0, tr.SAMPLE_S, np.array([u0, u0]), boom.angles("m-fold"))
    sc = simulate.rest_scenario("m-fold", None, 20.0)
    for noise, peak_mm, rms_mm in ((None, 1.0, 1.0), ("default", 5.0, 3.0)):
        res = simulate.TrajectorySimulation(sc, held, boom=boom, controller=lqg, noise=noise).run(progress=False)
        pos, t = res.signals["tip5_position"], res.time_s
        d = np.hypot(*(pos - pos[0]).T) * 1e3
        print(f"m-fold LQG at rest, noise {noise}: peak {d.max():.1f} mm, RMS {np.sqrt(np.mean(d[t > 10] ** 2)):.1f} mm")
        assert d.max() < peak_mm and np.sqrt(np.mean(d[t > 10] ** 2)) < rms_mm, noise


@pytest.mark.slow
def test_shaping_plus_lqg_beats_either_alone(m_fold_move):
    """Issue 17 (2) in m-fold, now that the scheduled LQG holds still at rest (the test above): +5 m in 3 s,
    residual against the joint-space move. Measured: EI alone 23.1 dB, the LQG alone (tracking the plan,
    `motion.tracking`) 11.7 dB, both 26.4 dB; ZVD 21.5, both 26.8 dB."""
    ref = ev.run(m_fold_move, "joint")
    lqg = ev._controller("lqg", m_fold_move.boom, "m-fold")
    alone = ev.run(m_fold_move, "ei")
    fb = ev.run(m_fold_move, "joint", lqg, "lqg")
    both = ev.run(m_fold_move, "ei", lqg, "lqg")
    print(f"m-fold ei: alone {_db(ref, alone):.1f} dB, LQG alone {_db(ref, fb):.1f} dB, both {_db(ref, both):.1f} dB")
    assert _db(ref, both) > max(_db(ref, alone), _db(ref, fb))


@pytest.mark.slow
def test_shaping_plus_lqg_beats_either_alone_in_high_reach(high_reach_move):
    """Issue 17 (2), where the LQG works through the valves (high-reach: none of its samples limited, README "Active
    vibration control"): -5 m in 3 s, residual against the joint-space move. Measured: ZVD alone 20.3 dB, the LQG
    alone (tracking the joint-space plan) 12.7 dB, both 31.2 dB; EI 16.3 / 12.7 / 29.8 dB (re-measured with the swivel
    crossing and the LQG's current intensities: ZVD 19.6 / 14.2 / 31.0, EI 15.5 / 14.2 / 28.8 dB; since the first
    path point's fix, ZVD 21.1 / 14.2 / 31.3, EI 16.3 / 14.2 / 29.3 dB). Final tip errors
    with the LQG: EI 4.5, ZVD 12.3 mm, the joint-space move 90.7 mm (docs/motion.md: the deadband compensation
    with a controller in the loop)."""
    move = high_reach_move
    ref = ev.run(move, "joint")
    lqg = ev._controller("lqg", move.boom, "high-reach")
    fb = _db(ref, ev.run(move, "joint", lqg, "lqg"))
    for shaper in ("zvd", "ei"):
        alone = _db(ref, ev.run(move, shaper))
        both = _db(ref, ev.run(move, shaper, lqg, "lqg"))
        print(f"high-reach {shaper}: alone {alone:.1f} dB, LQG alone {fb:.1f} dB, both {both:.1f} dB")
        assert both > max(alone, fb) + 3.0, (shaper, alone, fb, both)


# ---------------------------------------------------------------------- configuration-crossing and long-span moves
CROSS_BY_M = (13.7, -0.7)  # m-fold's tip (25.27, 4.26) m to (38.97, 3.56) m: long-span's (39.99, 3.08) bent 1 m in
CROSS_DURATION_S = 12.0  # cylinder 0's valve needs at least 10.2 s (the refusal's figure)


@pytest.fixture(scope="module")
def crossing(boom):
    """m-fold to a long-span pose as a tip move (minimum-motion: a continuous branch; near:long-span reconfigures
    29 deg of joint 1 in the path's first step), the line's static offsets compensated (`prepare(line_offsets=True)`),
    shaped on the end pose's modes; the joint-space move and the unshaped tip line as references."""
    move = ev.prepare("m-fold", CROSS_BY_M, CROSS_DURATION_S, boom, posture="minimum-motion", line_offsets=True)
    return move, ev.run(move, "joint"), ev.run(move, "none"), ev.run(move, "ei")


@pytest.mark.slow
def test_configuration_crossing_move_stays_within_limits(boom, crossing):
    """Issue 17 (4): m-fold to long-span in 12 s. The path is continuous, every pose inside the joint/stroke bounds
    and the clearance, the valves within their flow, the cylinders within their force limits; the modes shift along
    the path (m-fold's f1 to the end pose's, on which EI is designed) and EI cuts the unshaped tip line's residual
    (measured with the swivel crossing: unshaped 33.0 mm RMS, EI 4.6 mm: 17.1 dB, for +2.78 s; the joint-space
    move 4.9 mm; the 20 dB of the chord crossing is the strict xfail below)."""
    from boompump.boom.modal import modes

    move, ref, plain, ei = crossing
    kin = move.kin
    q = move.plan.angles_rad
    assert np.degrees(np.abs(np.diff(q, axis=0))).max() < 6.0  # no joint jump between the 31 path points
    assert ((q >= kin.bounds_rad[:, 0] - 1e-9) & (q <= kin.bounds_rad[:, 1] + 1e-9)).all()
    assert move.plan.lowest_m.min() >= kin.limits.min_clearance_m - 1e-3
    assert abs(q[0, 0] - q[-1, 0]) > math.radians(30)  # a real change of configuration (joint 0: 60 -> 19.5 deg)
    f1 = []
    for i in (0, len(q) // 2, len(q) - 1):
        kin.physics.set_configuration(angles_rad=q[i])
        f1.append(float(modes(kin.physics, 1).frequencies_hz[0]))
    db = _db(plain, ei)
    print(f"crossing: f1 along the path {np.round(f1, 3)} Hz; residual RMS joint {ref['residual_tip_rms_mm']:.1f}, "
          f"tip line {plain['residual_tip_rms_mm']:.1f}, EI {ei['residual_tip_rms_mm']:.1f} mm ({db:.1f} dB, "
          f"+{ei['added_move_time_s']:.2f} s); final error {ei['final_tip_error_mm']:.1f} mm; force share "
          f"{ei['max_cylinder_force_share']:.2f}; flow share {ei['max_flow_share']:.2f}")
    assert abs(f1[0] - f1[-1]) > 0.03  # the modes move: m-fold's are not the end pose's
    np.testing.assert_allclose(move.frequencies_hz[0], f1[-1], rtol=1e-6)
    for r in (ref, plain, ei):
        assert r["max_cylinder_force_share"] < 1.0
    assert plain["max_flow_share"] <= 1.0 and ei["max_flow_share"] <= 1.0
    assert ei["residual_tip_peak_mm"] < 20.0
    assert db >= 15.0


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="with the swivel crossing (models/boom40.toml) EI cuts the crossing's unshaped "
                                       "tip-line residual by 17.1 dB, not 20 (33.0 -> 4.6 mm; chord crossing: 35.2 "
                                       "-> 2.5 mm, 23.0 dB): the stopped line's pipe forces change by kN along the "
                                       "move, with steps (link 1: -1.50 -> -1.86 kN in 0.5 s), a forcing no time "
                                       "law shapes; the joint-space move has the same floor (4.9 mm). With the line's "
                                       "forces frozen at the start's: EI 2.3 mm, joint 2.95 mm for either crossing")
def test_ei_cuts_the_crossing_residual_by_20_db(crossing):
    move, ref, plain, ei = crossing
    assert _db(plain, ei) >= 20.0


@pytest.mark.slow
def test_configuration_crossing_move_settles_within_20_mm(crossing):
    """Issue 17 (4): the crossing settles within +-20 mm. Its final error was static: the valves' residual deadband
    (1 % of the spool) stops each set-point d/K short of its command, on the side it comes from (K: the stroke
    loop's gain; 0.10, 0.06, 0.10, 0.21, 0.61 mm: the tip (-6.9, -21.4) mm, cylinder 4's share (-4.1, -10.4)),
    21.8 mm without the compensation (31.4 mm with the chord crossing, 9 mm of it the line's state after the move).
    The one-lever control aims its final commands past the plan's by those widths
    (`TrajectorySimulation.deadband_widths_m`): measured final error 1.5 mm (joint-space, tip line and EI alike),
    EI within the band from 13.6 s after the move's start (its move takes 14.8 s); the limits kept."""
    move, ref, plain, ei = crossing
    raw = ev.run(move, "ei", deadband_compensation=False)
    print(f"crossing: final tip error joint {ref['final_tip_error_mm']:.1f}, EI {ei['final_tip_error_mm']:.1f} mm "
          f"(uncompensated deadband {raw['final_tip_error_mm']:.1f} mm), settling joint {ref['settling_time_s']:.2f}, "
          f"EI {ei['settling_time_s']:.2f} s")
    for r in (ref, ei):
        assert math.isfinite(r["settling_time_s"]) and r["final_tip_error_mm"] < 20.0
        assert r["max_cylinder_force_share"] < 1.0
    assert ei["max_flow_share"] <= 1.0
    assert plain["final_tip_error_mm"] < 20.0  # static: the unshaped line ends there too, once it has rung out
    assert raw["final_tip_error_mm"] > ei["final_tip_error_mm"] + 10.0  # the cause: the valves' deadband


@pytest.mark.slow
def test_long_span_3_s_move_by_shaping_alone_with_the_flow_weighted_posture(boom):
    """Issue 17 (2) in long-span itself: -5 m in 3 s, feasible with the flow-weighted posture (the test above),
    residual against the joint-space move to the same end pose (675 mm RMS: it reaches the force limits). Measured:
    ZVD 25.5 mm (28.5 dB), EI 32.3 mm (26.4 dB), both for +2.53 s on the end pose's 0.507 / 1.813 Hz; the unshaped
    line 554 mm; final tip errors 88 mm (the line's static state in long-span, docs/motion.md)."""
    move = ev.prepare("long-span", [-5.0, 0.0], 3.0, boom, posture="flow-weighted")
    ref = ev.run(move, "joint")
    for kind in ("zvd", "ei"):
        r = ev.run(move, kind)
        print(f"long-span flow-weighted {kind}: {r['residual_tip_rms_mm']:.1f} mm, {_db(ref, r):.1f} dB for "
              f"+{r['added_move_time_s']:.2f} s (joint {ref['residual_tip_rms_mm']:.0f} mm)")
        assert _db(ref, r) >= 20.0 and r["max_cylinder_force_share"] < 1.0 and r["max_flow_share"] <= 1.0


@pytest.mark.slow
def test_long_span_3_s_move_robust_shaper_and_shaping_plus_lqg(boom):
    """Issue 17 (2)'s other two figures in long-span (-5 m in 3 s, flow-weighted posture), against the joint-space
    move: EI designed 20 % off still cuts >= 10 dB (measured 16.8 dB at -20 %, 22.2 dB at +20 %), and EI plus the
    scheduled LQG beats either alone (measured EI 26.4, the LQG tracking the joint-space plan 20.9, both 28.7 dB; ZVD
    28.5 / 20.9 / 28.8 dB, too close to assert). Final tip errors 88-93 mm with or without the LQG (the line's
    static state in long-span, docs/motion.md)."""
    move = ev.prepare("long-span", [-5.0, 0.0], 3.0, boom, posture="flow-weighted")
    ref = ev.run(move, "joint")
    for err in (-0.2, 0.2):
        db = _db(ref, ev.run(move, "ei", frequency_error=err))
        print(f"long-span EI at {100 * err:+.0f} %: {db:.1f} dB")
        assert db >= 10.0, (err, db)
    lqg = ev._controller("lqg", move.boom, "long-span")
    fb = _db(ref, ev.run(move, "joint", lqg, "lqg"))
    alone = _db(ref, ev.run(move, "ei"))
    both = _db(ref, ev.run(move, "ei", lqg, "lqg"))
    print(f"long-span ei: alone {alone:.1f} dB, LQG alone {fb:.1f} dB, both {both:.1f} dB")
    assert both > max(alone, fb) + 1.0, (alone, fb, both)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="long-span -5 m with near:long-span at the valves' shortest feasible "
                                       "duration (18 s; 3 s is refused: 595 % of cylinder 0's flow): the tip line "
                                       "leaves more than the joint-space move (RMS 3.7 mm), shaped or not: EI "
                                       "32.9 mm (-18.9 dB) (before the first path point's fix: joint 2.7, none "
                                       "33.5, EI 30.5 mm), 0.55 Hz: the path's joint motion off the singular "
                                       "stretched start, not the time law")
def test_shaping_on_the_feasible_long_span_move(boom):
    move = ev.prepare("long-span", [-5.0, 0.0], 18.0, boom)
    ref, r = ev.run(move, "joint"), ev.run(move, "ei")
    print(f"long-span -5 m / 18 s: joint {ref['residual_tip_rms_mm']:.1f} mm, EI {r['residual_tip_rms_mm']:.1f} mm "
          f"({_db(ref, r):.1f} dB, +{r['added_move_time_s']:.2f} s)")
    assert _db(ref, r) >= 20.0
