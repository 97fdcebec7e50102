"""The dm_control environments on the spatial boom (issue 16): ``damp_slew``'s ring-down against the first lateral
mode, damping policies against zero action, its bounds and bad input; the planar tasks on boom40-spatial; the
Gymnasium id ``boompump/DampSlew-v0`` and its default camera (the framed ``oblique``).

The generic conformance tests (dm_env's, specs, seeding) run over every task, ``damp_slew`` too, in test_envs.py."""

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import curve_fit

from boompump.envs import load
from boompump.errors import InputError

DT = 0.02


def _episode(env, policy, applied_plane=None):
    """One episode of ``policy(observation) -> action``: rewards, observations and the applied slew corrections;
    ``applied_plane``, a list, gets the tip's lateral position in the plane of the applied slew command per step
    (the co-simulation's ``tip5_lateral_position``)."""
    ts = env.reset()
    obs, rew, corr = [ts.observation], [], []
    while not ts.last():
        ts = env.step(policy(ts.observation))
        obs.append(ts.observation)
        rew.append(ts.reward)
        corr.append(getattr(env.task, "applied_correction_rad", 0.0))
        if applied_plane is not None:
            applied_plane.append(env.physics.tip_lateral_position(env.physics.boom.n_links))
    return np.array(rew), obs, np.array(corr)


def _series(obs, key):
    return np.array([o[key][0] for o in obs])


@pytest.fixture(scope="module")
def zero_run():
    env = load("damp_slew", task_kwargs={"random": 0})
    return env, _episode(env, lambda o: np.zeros(1))


def _damped_cosine(t, a, zeta, f, phase, offset):
    w = 2 * np.pi * f
    return a * np.exp(-zeta * w * t) * np.cos(w * np.sqrt(1 - zeta**2) * t + phase) + offset


def test_zero_action_ring_down_is_the_first_lateral_mode(zero_run):
    """After the slew stops, the tip's lateral position rings at the first lateral mode of `boompump.boom.modal.modes`
    (long span, spatial boom) within 2 % in frequency and 20 % in damping (fit from 2 s after the stop)."""
    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics

    env, (rew, obs, _) = zero_run
    md = modes(BoomPhysics(env.physics.boom, config="long-span"), 6)
    first = md.kinds.index("lateral")
    f_mode, zeta_mode = float(md.frequencies_hz[first]), float(md.damping_ratios[first])
    t = np.arange(len(obs)) * DT
    y = _series(obs, "tip5_lateral_position")
    window = t > env.task.slew_stop_s + 2.0
    tw = t[window] - t[window][0]
    p, _ = curve_fit(_damped_cosine, tw, y[window], p0=[y[window][0], 0.02, f_mode, 0.0, 0.0])
    f_fit, zeta_fit = p[2], p[1]
    print(f"lateral ring-down: {f_fit:.4f} Hz, zeta {zeta_fit:.4f}; mode {first + 1} ({md.kinds[first]}): "
          f"{f_mode:.4f} Hz, zeta {zeta_mode:.4f}; amplitude {abs(p[0]):.2f} m")
    assert md.kinds[0] == "lateral"  # long span: the lowest mode is lateral (0.28 Hz)
    assert abs(f_fit / f_mode - 1) < 0.02
    assert abs(zeta_fit / zeta_mode - 1) < 0.20
    assert abs(p[0]) > 0.5  # a real ring-down (about 1.5 m at the tip)
    assert ((rew >= 0) & (rew <= 1)).all()
    # the operator's 30 deg were reached and held; the tip rings about the operator's plane
    assert _series(obs, "operator_slew_command")[-1] == pytest.approx(math.radians(30.0), abs=1e-12)
    assert abs(_series(obs, "slew_angle")[-1] - math.radians(30.0)) < math.radians(0.5)
    assert abs(p[4]) < 0.05


def test_the_boom_plane_read_outs_turn_with_the_slew(zero_run):
    """Slewed by 30 deg the inclinometers and the in-plane accelerations read as unslewed: the inclinations stay within
    2 mrad of the start's, the in-plane tip acceleration stays a small share of the lateral one."""
    _, (_, obs, _) = zero_run
    incl0, incl1 = obs[0]["inclinations"], obs[-1]["inclinations"]
    assert np.abs(incl1 - incl0).max() < 2e-3
    late = obs[-500:]
    a_plane_x = np.array([o["tip5_acceleration"][0] for o in late])
    a_lat = _series(late, "tip5_lateral_acceleration")
    assert np.sqrt(np.mean(a_plane_x**2)) < 0.1 * np.sqrt(np.mean(a_lat**2))


def _deflection_rate_policy(env, gain=0.02, washout_s=3.0):
    """A simple damping policy from the observations only: the correction's rate is proportional to the tip's lateral
    deflection relative to the turret (q = y5 - r (slew angle - operator command), r the tip's radius), which feeds
    the lateral mode energy out (the base's acceleration then opposes the tip's velocity), with a washout."""
    state = {"c": 0.0, "r": None}

    def policy(o):
        if state["r"] is None:
            state["r"] = float(env.physics.tip_position(env.physics.boom.n_links)[0])
        q = o["tip5_lateral_position"][0] - state["r"] * (o["slew_angle"][0] - o["operator_slew_command"][0])
        state["c"] += DT * (gain * q - state["c"] / washout_s)
        return np.array([state["c"]])

    return policy


def _lqg_policy(env):
    """The project's lateral LQG (`make_controller("lqg-lateral")`, long span, 50 Hz) in `LateralLoop`, as in the
    co-simulation, reading the same physics; noise off."""
    from boompump.boom.sensors import SensorBus
    from boompump.controllers import make_controller
    from boompump.cosim.control_loop import LateralLoop

    bp = env.physics.boom_physics
    ctl = make_controller("lqg-lateral", env.physics.boom, "long-span", scheduled=False, sample_rate_hz=1.0 / DT)
    loop = LateralLoop(ctl, SensorBus(bp), bp, noise=None)
    return lambda o: loop.update(env.task.operator_slew_command(env.physics.data.time)).copy()


def test_damping_policies_earn_more_than_zero_action_within_the_drive(zero_run):
    env, (r0, obs0, _) = zero_run
    slew = env.physics.boom.spatial.slew
    bound = math.radians(2.0)
    results = {}
    for name, make in (("deflection-rate", _deflection_rate_policy), ("lqg-lateral", _lqg_policy)):
        in_applied_plane = []
        rew, obs, corr = _episode(env, make(env), in_applied_plane)
        results[name] = rew.sum()
        steps = np.abs(np.diff(np.concatenate([[0.0], corr])))
        assert steps.max() <= slew.max_rate_rad_s * DT * (1 + 1e-12)  # the drive's rate limit
        assert np.abs(corr).max() <= bound * (1 + 1e-12)
        after = np.arange(1, len(obs)) * DT > env.task.slew_stop_s
        y0, y = _series(obs0, "tip5_lateral_position")[1:][after], _series(obs, "tip5_lateral_position")[1:][after]
        db = 20 * math.log10(np.sqrt(np.mean(y**2)) / np.sqrt(np.mean(y0**2)))
        print(f"{name}: return {rew.sum():.0f} (zero action {r0.sum():.0f}), residual lateral tip position "
              f"{db:+.1f} dB, corrections up to {math.degrees(np.abs(corr).max()):.2f} deg, "
              f"{math.degrees(steps.max() / DT):.2f} deg/s")
        assert db < -3.0
        if name == "lqg-lateral":
            # the co-simulation's measure (tests/test_lateral_loop.py: -18.9 dB): RMS about the mean after the stop of
            # the tip's position normal to the *applied* command's plane, which leaves out the correction's own
            # offset (the LQG cannot see the turret angle: its washed-out correction costs reward in the task)
            ya = np.array(in_applied_plane)[after]
            db_applied = 20 * math.log10(np.std(ya) / np.std(y0))
            print(f"{name}: residual in the applied command's plane, about its mean {db_applied:+.1f} dB")
            assert db_applied <= -15.0
    assert results["deflection-rate"] > 2.0 * r0.sum()
    assert results["lqg-lateral"] > 1.2 * r0.sum()


def test_the_slew_correction_is_bounded_rate_limited_and_added_to_the_operator():
    env = load("damp_slew", task_kwargs={"random": 0}, time_limit=2.0)
    env.reset()
    task, physics = env.task, env.physics
    step = physics.boom.spatial.slew.max_rate_rad_s * DT
    applied = []
    for _ in range(40):
        env.step(np.array([1.0]))  # far beyond the 2 deg bound
        applied.append(task.applied_correction_rad)
        t = physics.data.time - DT  # the command was written at the step's start
        assert physics.slew_command() == pytest.approx(task.operator_slew_command(t) + applied[-1], abs=1e-15)
    np.testing.assert_allclose(applied[:5], step * np.arange(1, 6), rtol=1e-12)
    assert applied[-1] == pytest.approx(math.radians(2.0), rel=1e-12)


@pytest.mark.parametrize("options, match", [
    ({"boom": "boom40"}, "no slew drive"),
    ({"slew_duration_s": 3.0}, "slew_duration_s 3 s is too short"),
    ({"slew_deg": 200.0}, "slew_deg 200 is outside the slew range"),
    ({"slew_profile": "sudden"}, "slew_profile must be one of"),
])
def test_bad_damp_slew_input_is_one_line(options, match):
    with pytest.raises(InputError, match=match) as info:
        load("damp_slew", **options)
    assert "\n" not in str(info.value)


def test_the_planar_tasks_on_the_spatial_boom():
    """damp_long_span and move_and_settle run on boom40-spatial with the planar specs; damp_long_span pumps at the first
    vertical mode (0.47 Hz), not at the lower lateral one; place_tip (planar IK) is refused at load."""
    for name in ("damp_long_span", "move_and_settle"):
        planar = load(name, task_kwargs={"random": 0}, time_limit=0.2)
        spatial = load(name, task_kwargs={"random": 0}, time_limit=0.2, boom="boom40-spatial")
        assert spatial.action_spec() == planar.action_spec()
        assert {k: v.shape for k, v in spatial.observation_spec().items()} == \
            {k: v.shape for k, v in planar.observation_spec().items()}
    env = load("damp_long_span", task_kwargs={"random": 0}, time_limit=6.0, boom="boom40-spatial")
    assert env.task.pump_frequency_hz == pytest.approx(0.470, abs=0.005)
    rew, obs, _ = _episode(env, lambda o: np.zeros(5))
    acc = np.array([np.linalg.norm(o["tip5_acceleration"]) for o in obs])
    assert np.sqrt(np.mean(acc[len(acc) // 2:] ** 2)) > 0.2  # pumping near resonance shakes the tip in its plane
    assert ((rew >= 0) & (rew <= 1)).all()
    with pytest.raises(InputError, match="place_tip: boom 'boom40-spatial' is spatial"):
        load("place_tip", boom="boom40-spatial")


# ---------------------------------------------------------------------- Gymnasium
gym = pytest.importorskip("gymnasium")


def test_gym_damp_slew_conformance_spaces_and_seeding():
    from gymnasium.utils.env_checker import check_env

    import boompump.envs.gym as boom_gym

    assert boom_gym.SPATIAL_IDS == {"boompump/DampSlew-v0": "damp_slew"}
    env = gym.make("boompump/DampSlew-v0", time_limit=1.0).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    unexpected = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not unexpected, unexpected
    assert env.action_space.shape == (1,)
    np.testing.assert_allclose(env.action_space.high, math.radians(2.0))
    assert env.observation_space.shape == (24,)
    assert env.observation_names[19:] == ("slew_angle", "operator_slew_command", "tip3_lateral_acceleration",
                                          "tip5_lateral_acceleration", "tip5_lateral_position")
    assert env.observation_units[19:] == ("rad", "rad", "m/s2", "m/s2", "m")
    actions = np.random.default_rng(5).uniform(-0.03, 0.03, size=(30, 1))
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        traj = [obs] + [env.step(a)[0] for a in actions]
        runs.append(np.array(traj))
    np.testing.assert_array_equal(runs[0], runs[1])


def _in_picture(scene, point, width, height):
    """Whether a world point lies inside the picture of the scene's (first) camera (a pinhole, the scene's frustum)."""
    cam = scene.camera[0]
    pos, fwd, up = np.array(cam.pos), np.array(cam.forward), np.array(cam.up)
    right = np.cross(fwd, up)
    rel = point - pos
    depth = rel @ fwd
    ty = (cam.frustum_top - cam.frustum_bottom) / 2 / cam.frustum_near
    tx = ty * width / height
    return depth > 0 and abs(rel @ right / depth) < tx and abs(rel @ up / depth) < ty


def test_gym_render_opens_a_spatial_boom_on_the_framed_oblique_view():
    """The default camera is ``oblique`` on a spatial boom (framed over the task's slew: the tip stays in the picture
    before and after the 30 deg slew) and ``side`` on a planar one."""
    import boompump.envs.gym  # noqa: F401

    planar = gym.make("boompump/DampLongSpan-v0", render_mode="rgb_array", time_limit=0.2).unwrapped
    assert planar._camera == "side"
    w, h = 320, 240
    env = gym.make("boompump/DampSlew-v0", render_mode="rgb_array", width=w, height=h, time_limit=8.0).unwrapped
    assert env._camera == "oblique"
    env.reset(seed=0)
    frames = [env.render()]
    physics = env.dm_env.physics
    tip = physics.boom_physics.tip_site(physics.boom.n_links)
    inside = [_in_picture(env._renderer._scene, physics.data.site_xpos[tip].copy(), w, h)]
    for _ in range(399):
        env.step(np.zeros(1))
    frames.append(env.render())
    inside.append(_in_picture(env._renderer._scene, physics.data.site_xpos[tip].copy(), w, h))
    env.close()
    assert physics.slew_angle() > math.radians(25.0)
    assert all(inside)
    assert all(f.shape == (h, w, 3) and f.std() > 5 for f in frames)
    assert np.abs(frames[0].astype(int) - frames[1]).mean() > 1.0  # the boom slewed in a still picture
