"""Gymnasium wrappers of the boom tasks (boompump.envs.gym): conformance, seeding, observation scales, episode ends."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium", reason="gymnasium is not installed: pip install -e '.[rl]' (it is in the "
                                               "test extra, so CI runs these tests)")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import boompump.envs.gym as boom_gym  # noqa: E402  (registers the ids)

IDS = sorted(boom_gym.IDS)


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    env = gym.make(env_id, time_limit=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # the raw env (make's wrappers would warn); its spec lets it try rgb_array too
    env.close()
    # the only remarks allowed are the documented infinite observation bounds (accelerations have none)
    unexpected = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not unexpected, unexpected


def test_spaces_and_names_as_documented():
    env = gym.make("boompump/DampLongSpan-v0", time_limit=0.2).unwrapped
    assert env.action_space.shape == (5,) and env.action_space.dtype == np.float64
    np.testing.assert_allclose(env.action_space.low, -0.02)
    np.testing.assert_allclose(env.action_space.high, 0.02)
    assert env.observation_space.shape == (19,) and env.observation_space.dtype == np.float64
    names = env.observation_names
    assert names[:5] == tuple(f"link{i}_inclination" for i in range(1, 6))
    assert names[5:9] == ("tip3_acceleration_x", "tip3_acceleration_z", "tip5_acceleration_x", "tip5_acceleration_z")
    assert names[9:14] == tuple(f"cylinder{j}_stroke" for j in range(5))
    assert names[14:] == tuple(f"cylinder{j}_force" for j in range(5))
    assert env.observation_units[9] == "m" and env.observation_units[14] == "N"
    boom = env.dm_env.physics.boom
    np.testing.assert_allclose(env.observation_scales[9:14], [j.cylinder.stroke_m for j in boom.joints])
    np.testing.assert_allclose(env.observation_scales[14:], [j.cylinder.max_force_n for j in boom.joints])
    # the flattened observation is the dm_control dict in its order
    obs, info = env.reset(seed=0)
    flat = np.concatenate([np.ravel(v) for v in env.dm_env.task.get_observation(env.dm_env.physics).values()])
    np.testing.assert_array_equal(obs, flat)
    assert info["time_s"] == 0.0


def test_place_tip_observation_ends_with_the_tip_and_the_target():
    env = gym.make("boompump/PlaceTip-v0", time_limit=0.2).unwrapped
    assert env.observation_space.shape == (23,)
    assert env.observation_names[19:] == ("tip_position_x", "tip_position_z", "target_x", "target_z")
    obs, _ = env.reset(seed=0)
    task = env.dm_env.task
    np.testing.assert_array_equal(obs[21:], task.target_m)
    np.testing.assert_allclose(env.action_space.high, 0.25)


def test_module_prefixed_id_imports_and_registers():
    env = gym.make("boompump.envs.gym:boompump/MoveAndSettle-v0", time_limit=0.2)
    assert env.unwrapped.task_name == "move_and_settle"
    env.close()


def _trajectory(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        assert not terminated
    return np.array(out), np.array(rewards)


@pytest.mark.parametrize("env_id", IDS)
def test_reset_with_a_seed_is_deterministic(env_id):
    actions = np.random.default_rng(5).uniform(-0.02, 0.02, size=(30, 5))
    env = gym.make(env_id, time_limit=2.0)
    o1, r1 = _trajectory(env, 11, actions)
    o2, r2 = _trajectory(env, 11, actions)  # the same environment, reset with the same seed
    o3, r3 = _trajectory(gym.make(env_id, time_limit=2.0), 11, actions)  # a fresh one
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(o1, o3)
    np.testing.assert_array_equal(r1, r3)
    o4, _ = _trajectory(env, 12, actions[:1])
    assert not np.array_equal(o1[0], o4[0])  # another seed: another initial perturbation
    # without a seed, reset continues the seeded sequence: reproducible too
    env.reset(seed=11)
    a, _ = env.reset()
    env.reset(seed=11)
    b, _ = env.reset()
    np.testing.assert_array_equal(a, b)


def test_normalised_observations_are_order_one_over_an_episode():
    """Pumping at resonance for 8 s with slow corrections: every normalised entry stays O(1) (the raw ones span
    1e-3 rad to 1e6 N), and normalising is exactly a division by the documented scales."""
    kwargs = dict(time_limit=8.0)
    env = gym.make("boompump/DampLongSpan-v0", normalize_observations=True, **kwargs)
    raw_env = gym.make("boompump/DampLongSpan-v0", **kwargs)
    scales = env.unwrapped.observation_scales
    t = np.arange(400) * 0.02
    actions = 0.005 * np.sin(2 * np.pi * 0.3 * t)[:, None] * np.array([1.0, -1.0, 0.5, -0.5, 1.0])
    obs, _ = _trajectory(env, 4, actions)
    raw, _ = _trajectory(raw_env, 4, actions)
    np.testing.assert_allclose(obs * scales, raw, rtol=1e-12, atol=1e-300)
    assert np.abs(raw).max() > 1e5 and np.abs(raw[:, :5]).min() < 0.1  # raw: six decades apart
    assert np.isfinite(obs).all() and np.abs(obs).max() < 5.0
    strokes, forces, acc = obs[:, 9:14], obs[:, 14:], obs[:, 5:9]
    assert (strokes >= 0).all() and (strokes <= 1).all()
    assert (forces >= -1).all() and (forces <= 1).all() and (forces > 0.1).all()  # the cylinders hold the boom
    assert 0.1 < np.abs(acc).max() < 5.0  # the tip moves (pumping near resonance), in units of 1 m/s2


def test_episode_ends_truncated_at_the_time_limit():
    env = gym.make("boompump/MoveAndSettle-v0", time_limit=0.2).unwrapped
    env.reset(seed=0)
    flags = [env.step(np.zeros(5))[2:4] for _ in range(10)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(5))


def test_rgb_array_render():
    env = gym.make("boompump/DampLongSpan-v0", render_mode="rgb_array", width=320, height=240, time_limit=0.2)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    env.close()  # closing twice is allowed
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 5
