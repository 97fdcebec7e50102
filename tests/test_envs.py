"""dm_control environments of the boom (boompump.envs): dm_env conformance, specs, determinism, rewards, pumping;
the spatial boom's ``damp_slew`` and the planar tasks on the spatial boom."""

import math
import unittest

import numpy as np
import pytest
from dm_env import specs, test_utils

from boompump.envs import TASKS, load

SHORT_S = 0.2  # 10 control steps per conformance episode


class DampLongSpanConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("damp_long_span", task_kwargs={"random": 0}, time_limit=SHORT_S)


class MoveAndSettleConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("move_and_settle", task_kwargs={"random": 0}, time_limit=SHORT_S)


class PlaceTipConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("place_tip", task_kwargs={"random": 0}, time_limit=SHORT_S)


class DampSlewConformance(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return load("damp_slew", task_kwargs={"random": 0}, time_limit=SHORT_S)


# what each task documents: its action (name, size, bound) and its observations beyond the shared sensors (shapes)
ACTIONS = {"damp_long_span": ("stroke_correction", 5, 0.02), "move_and_settle": ("stroke_correction", 5, 0.02),
           "place_tip": ("stroke_correction", 5, 0.25), "damp_slew": ("slew_correction", 1, math.radians(2.0))}
EXTRA_OBSERVATIONS = {"place_tip": {"tip_position": (2,), "target": (2,)},
                      "damp_slew": {"slew_angle": (1,), "operator_slew_command": (1,),
                                    "tip3_lateral_acceleration": (1,), "tip5_lateral_acceleration": (1,),
                                    "tip5_lateral_position": (1,)}}


def _random_actions(name, n, seed=1):
    _, size, bound = ACTIONS[name]
    return np.random.default_rng(seed).uniform(-bound, bound, size=(n, size))


def _rollout(env, actions):
    ts = env.reset()
    obs, rew = [ts.observation], []
    for a in actions:
        ts = env.step(a)
        obs.append(ts.observation)
        rew.append(ts.reward)
    return obs, np.array(rew)


def test_registry():
    assert {"damp_long_span", "move_and_settle", "place_tip", "damp_slew"} <= set(TASKS)
    assert set(ACTIONS) == set(TASKS)  # every task's documented action is checked below
    with pytest.raises(KeyError):
        load("no_such_task")


@pytest.mark.parametrize("name", sorted(TASKS))
def test_specs_as_documented(name):
    env = load(name, task_kwargs={"random": 0}, time_limit=SHORT_S)
    a = env.action_spec()
    action_name, size, bound = ACTIONS[name]
    assert isinstance(a, specs.BoundedArray) and a.shape == (size,) and a.dtype == np.float64
    assert a.name == action_name
    np.testing.assert_allclose(a.minimum, -bound)
    np.testing.assert_allclose(a.maximum, bound)
    expected = {"inclinations": (5,), "tip3_acceleration": (2,), "tip5_acceleration": (2,),
                "cylinder_strokes": (5,), "cylinder_forces": (5,), **EXTRA_OBSERVATIONS.get(name, {})}
    obs_spec = env.observation_spec()
    assert list(obs_spec) == list(expected)
    for key, shape in expected.items():
        assert obs_spec[key].shape == shape and obs_spec[key].dtype == np.float64
    ts = env.reset()
    assert list(ts.observation) == list(expected)
    # the episode starts at rest in static equilibrium: cylinders hold the boom, the tips are (nearly) still
    assert (ts.observation["cylinder_forces"][:3] > 1e5).all()
    assert np.abs(ts.observation["tip5_acceleration"]).max() < 0.5
    # the boom's physics is boompump's, bound to dm_control's own MjModel/MjData
    bp = env.physics.boom_physics
    assert bp.data is env.physics.data.ptr and bp.model is env.physics.model.ptr
    env.step(np.zeros(size))
    assert np.abs(env.physics.data.qfrc_applied).max() > 0  # the Rayleigh alpha M qdot term


@pytest.mark.parametrize("name", sorted(TASKS))
def test_deterministic_given_seed(name):
    actions = _random_actions(name, 25)
    o1, r1 = _rollout(load(name, task_kwargs={"random": 7}, time_limit=1.0), actions)
    o2, r2 = _rollout(load(name, task_kwargs={"random": 7}, time_limit=1.0), actions)
    o3, _ = _rollout(load(name, task_kwargs={"random": 8}, time_limit=1.0), actions)
    np.testing.assert_array_equal(r1, r2)
    for a, b in zip(o1, o2):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    assert any(not np.array_equal(a["tip5_acceleration"], c["tip5_acceleration"]) for a, c in zip(o1, o3))
    # a second episode of the same environment is the same as a fresh one with the seed's next draw: nothing of
    # the first episode (boom state, pump, pipe forces, step counters) leaks into the second, bit for bit
    env = load(name, task_kwargs={"random": 7}, time_limit=1.0)
    _rollout(env, actions[:3])
    o4, r4 = _rollout(env, actions)
    fresh = load(name, task_kwargs={"random": 7}, time_limit=1.0)
    fresh.reset()  # the seed's first draw, no steps
    o5, r5 = _rollout(fresh, actions)
    np.testing.assert_array_equal(r4, r5)
    assert len(o4) == len(o5)
    for a, b in zip(o4, o5):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert any(not np.array_equal(a["tip5_acceleration"], b["tip5_acceleration"]) for a, b in zip(o1, o4))  # a new draw


def _tip_acc(obs):
    return np.array([np.linalg.norm(o["tip5_acceleration"]) for o in obs])


def test_damp_long_span_pumping_and_reward():
    """Pumping at resonance shakes the tip; a deliberately bad action (cylinder 0 driven at f1) shakes it more and
    earns less; rewards are in [0, 1]."""
    env = load("damp_long_span", task_kwargs={"random": 0}, time_limit=8.0)
    f1 = env.task.pump_frequency_hz
    assert 0.3 < f1 < 0.6
    n = int(round(8.0 / 0.02))
    zero = np.zeros((n, 5))
    obs0, r0 = _rollout(env, zero)
    t = np.arange(n) * 0.02
    bad = np.zeros((n, 5))
    bad[:, 0] = 0.02 * np.sign(np.sin(2 * np.pi * f1 * t))
    obs_bad, r_bad = _rollout(env, bad)
    quiet = load("damp_long_span", task_kwargs={"random": 0}, time_limit=8.0, pump_frequency_hz=0.0,
                 perturbation_rad_s=0.0)
    obs_q, r_q = _rollout(quiet, zero)
    for r in (r0, r_bad, r_q):
        assert ((r >= 0) & (r <= 1)).all()
    a0, a_bad, a_q = (np.sqrt(np.mean(_tip_acc(o)[n // 2:] ** 2)) for o in (obs0, obs_bad, obs_q))
    assert a0 > 0.2  # pumping near resonance: the tip accelerates (tenths of m/s2 and more)
    assert a_q < 0.1 * a0  # pump stopped: nearly still
    assert a_bad > 1.5 * a0
    assert r_bad.mean() < r0.mean() < r_q.mean()
    assert r_q.mean() > 0.9


def test_move_and_settle_reaches_target():
    env = load("move_and_settle", task_kwargs={"random": 0}, time_limit=8.0)
    n = int(round(8.0 / 0.02))
    obs, r = _rollout(env, np.zeros((n, 5)))
    assert ((r >= 0) & (r <= 1)).all()
    task = env.task
    start = obs[0]["inclinations"]
    end = obs[-1]["inclinations"]
    # the operator profile moved the boom by the target's 2 degrees on joint 0 (every link inclines by as much)
    np.testing.assert_allclose(end - start, np.radians(2.0), atol=np.radians(0.5))
    np.testing.assert_allclose(task.target_inclinations_rad - start, np.radians(2.0), atol=np.radians(0.05))
    assert r[:25].max() < 0.05  # not at the target before the move
    # jerking the cylinders during the settling makes the reward worse
    bad = np.zeros((n, 5))
    bad[n // 2:, 0] = 0.02 * np.sign(np.sin(2 * np.pi * 0.47 * np.arange(n - n // 2) * 0.02))
    _, r_bad = _rollout(env, bad)
    assert r_bad[n // 2:].mean() < r[n // 2:].mean()


def test_physics_copy_keeps_state():
    env = load("damp_long_span", task_kwargs={"random": 0}, time_limit=1.0)
    env.reset()
    for _ in range(10):
        env.step(np.zeros(5))
    p = env.physics
    c = p.copy()
    np.testing.assert_array_equal(c.data.qpos, p.data.qpos)
    np.testing.assert_array_equal(c.model.actuator_gainprm, p.model.actuator_gainprm)
    assert c.boom_physics.data is c.data.ptr
    np.testing.assert_allclose(c.cylinder_forces(), p.cylinder_forces())


def _hold_target(env, duration_s, move_s=4.0, start_s=1.0):
    """Episode of `place_tip` holding the target pose's commands, reached on a ZVD-shaped minimum-jerk ramp on the
    target pose's first two modes (`boompump.motion.shaping`): rewards, the last observation and the actions."""
    from boompump.boom.modal import modes
    from boompump.motion import shaping, trajectory

    ts = env.reset()
    task = env.task
    kin = task.kinematics
    kin.physics.set_configuration(angles_rad=task.target_angles_rad)
    md = modes(kin.physics, 2)
    law = shaping.shaped_law("zvd", trajectory.minimum_jerk_law(move_s, 0.02), md.frequencies_hz, md.damping_ratios)
    n = int(round(duration_s / 0.02))
    k = np.clip(np.arange(n) - int(round(start_s / 0.02)), 0, len(law.sigma) - 1)
    actions = law.sigma[k][:, None] * task.hold_action()
    obs, r = [ts.observation], []
    for a in actions:
        ts = env.step(a)
        obs.append(ts.observation)
        r.append(ts.reward)
    return np.array(r), obs, actions, 1.0 + law.duration_s


def test_place_tip_target_is_reachable_and_holding_its_commands_earns_the_reward():
    """The drawn target is reachable (the IK solves it within 20 mm and the limits); holding the target pose's
    commands, reached on a shaped ramp, puts the tip on it and keeps the reward near its maximum once settled;
    the same actions earn little against a target 2.2 m away, and nothing before the move."""
    from boompump.motion.ik import Posture

    env = load("place_tip", task_kwargs={"random": 3}, time_limit=16.0)
    r, obs, actions, end_s = _hold_target(env, 16.0)
    task = env.task
    assert ((r >= 0) & (r <= 1)).all()
    start, target = obs[0]["tip_position"], obs[0]["target"]
    assert np.linalg.norm(target - start) > 1.0  # a real move
    np.testing.assert_array_equal(obs[-1]["target"], target)
    kin = task.kinematics
    pose = kin.solve(target, Posture("near", "long-span"), kin.boom.angles("long-span"))
    assert np.linalg.norm(pose.tip_m - target) < 0.02
    kin.check_pose(pose, "target")
    assert np.abs(actions).max() <= 0.8 * 0.25 + 1e-12  # within the documented share of the bound
    settled = np.arange(1, len(r) + 1) * 0.02 > end_s + 4.0
    assert np.linalg.norm(obs[-1]["tip_position"] - target) < 0.05
    assert r[settled].mean() > 0.9 and r[settled].min() > 0.8
    assert r[:40].max() < 0.3  # the tip starts away from the target
    # the same hold against a target 2.2 m off (2 m in, 1 m up): far, so little reward however still the tip is
    far = load("place_tip", task_kwargs={"random": 3}, time_limit=16.0,
               target_m=(float(target[0]) - 2.0, float(target[1]) + 1.0))
    ts = far.reset()
    r_far = []
    for a in actions:
        r_far.append(far.step(a).reward)
    r_far = np.array(r_far)
    assert r_far[settled].mean() < 0.2 < r[settled].mean()


def test_place_tip_targets_differ_by_seed_and_stay_in_the_envelope():
    env = load("place_tip", task_kwargs={"random": 0}, time_limit=SHORT_S)
    targets = []
    for _ in range(5):
        env.reset()
        t = env.task
        targets.append(t.target_m.copy())
        pose = t.kinematics.deflected(t.target_angles_rad)
        t.kinematics.check_pose(pose, "target")  # joint, stroke and clearance limits
        np.testing.assert_allclose(pose.tip_m, t.target_m, atol=1e-9)
    targets = np.array(targets)
    assert len({tuple(x) for x in targets.round(6)}) == 5
    again = load("place_tip", task_kwargs={"random": 0}, time_limit=SHORT_S)
    again.reset()
    np.testing.assert_array_equal(again.task.target_m, targets[0])
