"""Under the default settings a Python episode is the harness's: the same seed and actions give
the rewards of `bench run`'s job loop (action repeat included), pinned by the Rust test
`run::episode::tests::the_harness_episode_matches_the_python_fixture` in
data/harness_episode.json."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lvmdrive

FIXTURE = json.loads((Path(__file__).parent / "data" / "harness_episode.json").read_text())


def actions():
    return [np.array(a, dtype=np.float32) for a in FIXTURE["actions"]]


def test_a_default_python_episode_gives_the_harness_rewards():
    env = gym.make(f"lvmdrive/{FIXTURE['scenario']}-v1", actions="normalised")
    assert env.unwrapped.action_repeat == FIXTURE["action_repeat"] == lvmdrive.DEFAULT_ACTION_REPEAT
    env.reset(seed=FIXTURE["seed"])
    rewards, steps, ended = [], [], False
    for a in actions():
        _, reward, terminated, truncated, info = env.step(a)
        rewards.append(reward)
        steps.append(info["step"])
        ended = terminated or truncated
    assert rewards == FIXTURE["rewards"]
    assert steps == FIXTURE["steps"]
    assert ended, "the fixture's episode ends on its last decision"
    env.close()


def test_the_vector_env_gives_the_harness_rewards_too():
    envs = gym.make_vec(f"lvmdrive/{FIXTURE['scenario']}-v1", num_envs=2, actions="normalised")
    envs.reset(seed=FIXTURE["seed"])
    rewards = []
    for a in actions():
        _, reward, _, _, _ = envs.step(np.stack([a, a]))
        rewards.append(reward[0])
    assert rewards == FIXTURE["rewards"]
    envs.close()


def test_a_repeated_step_is_the_single_steps_summed_with_the_last_frame():
    single = lvmdrive.DrivingEnv("ring", obs_mode="both", action_repeat=1)
    repeated = lvmdrive.DrivingEnv("ring", obs_mode="both", action_repeat=3)
    single.reset(seed=5)
    repeated.reset(seed=5)
    action = np.array([1.0, 0.05])
    total = 0.0
    for _ in range(3):
        obs, reward, _, _, info = single.step(action)
        total += reward
    robs, rreward, _, _, rinfo = repeated.step(action)
    assert rreward == total
    assert rinfo["step"] == 3 and rinfo == info
    assert np.array_equal(robs["image"], obs["image"]) and np.array_equal(robs["state"], obs["state"])
    assert repeated.metadata["render_fps"] == round(20 / 3)
    single.close()
    repeated.close()


def test_a_decision_stops_where_the_episode_ends(short_ring):
    env = lvmdrive.DrivingEnv(short_ring, obs_mode="state", action_repeat=2)
    policy = lvmdrive.ScriptedPolicy("lane-follow", short_ring)
    _, info = env.reset(seed=0)
    for decision in range(1, 14):
        _, _, terminated, truncated, info = env.step(policy.act(info))
        assert not terminated and truncated == (decision == 13)
    assert info["step"] == 25 and info["ended"] == "time_limit"
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))
    env.close()


@pytest.mark.parametrize("bad,error", [(0, ValueError), (-1, ValueError), (True, TypeError), (1.5, TypeError)])
def test_action_repeat_is_a_positive_int(bad, error):
    with pytest.raises(error, match="action_repeat"):
        lvmdrive.DrivingEnv("ring", obs_mode="state", action_repeat=bad)
    with pytest.raises(error, match="action_repeat"):
        lvmdrive.DrivingVectorEnv(2, obs_mode="state", action_repeat=bad)
    with pytest.raises(ValueError, match="action_repeat"):
        lvmdrive._core.CoreEnv("ring", obs_mode="state", action_repeat=0)
