"""The Rust vector env against N single envs in Gymnasium's SyncVectorEnv, step for step.

Everything is compared bit for bit, the camera images included: every camera of a batch is
drawn at the same pixel coordinates as a lone env's.
"""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import lvmdrive

N = 3


def assert_same_batch(a, b, names, when):
    for x, y, what in zip(a, b, names):
        if what == "obs" and isinstance(x, dict):
            assert data_equivalence(x["state"], y["state"], exact=True), f"states differ at {when}"
            for i in range(N):
                differ = int(np.sum(np.any(x["image"][i] != y["image"][i], axis=-1)))
                assert differ == 0, f"env {i}'s image differs at {when} in {differ} pixel(s)"
        else:
            assert data_equivalence(x, y, exact=True), f"{what} differs at {when}"


@pytest.mark.parametrize(
    "obs_mode,repeat", [("both", 1), ("both", None), ("state", 1), ("state", None)]
)
def test_vector_env_matches_sync_vector_env_through_autoresets(short_ring, obs_mode, repeat):
    vec = lvmdrive.DrivingVectorEnv(N, scenario=short_ring, obs_mode=obs_mode, action_repeat=repeat)
    sync = SyncVectorEnv(
        [
            lambda: lvmdrive.DrivingEnv(
                short_ring, obs_mode=obs_mode, episode_seed_stride=N, action_repeat=repeat
            )
            for _ in range(N)
        ],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    assert vec.single_observation_space == sync.single_observation_space
    assert vec.single_action_space == sync.single_action_space
    assert vec.observation_space == sync.observation_space

    a, b = vec.reset(seed=11), sync.reset(seed=11)
    assert_same_batch(a, b, ["obs", "info"], "reset")
    rng = np.random.default_rng(0)
    low, high = vec.single_action_space.low, vec.single_action_space.high
    ends = restarts = 0
    for t in range(70):
        actions = rng.uniform(low, high, (N, 2))
        a, b = vec.step(actions), sync.step(actions)
        assert_same_batch(a, b, ["obs", "reward", "terminated", "truncated", "info"], f"step {t}")
        ends += int(np.sum(a[2] | a[3]))
        restarts += int(np.sum(a[4]["step"] == 0))
    # 25-step episodes: every env truncated and restarted at least twice.
    assert ends >= 2 * N and restarts >= 2 * N
    vec.close()
    sync.close()


def test_make_vec_finds_the_rust_vector_env():
    envs = gym.make_vec("lvmdrive/ring-v1", num_envs=4, obs_mode="state")
    assert isinstance(envs.unwrapped, lvmdrive.DrivingVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert envs.num_envs == 4
    assert envs.single_observation_space.shape == (8,)
    assert envs.single_action_space.shape == (2,)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4, 8) and obs.dtype == np.float32
    assert list(info["seed"]) == [0, 1, 2, 3]
    obs2, rewards, terminated, truncated, info = envs.step(np.zeros((4, 2), np.float32))
    assert rewards.shape == (4,) and terminated.dtype == np.bool_
    assert not np.shares_memory(obs, obs2)
    envs.close()


def test_batched_render_returns_each_camera_scaled_up():
    envs = gym.make_vec("lvmdrive/ring-v1", num_envs=2, render_mode="rgb_array")
    obs, _ = envs.reset(seed=5)
    frames = envs.render()
    assert len(frames) == 2
    for frame, image in zip(frames, obs):
        assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
        assert np.array_equal(frame[::4, ::4], image)
    assert not np.array_equal(frames[0], frames[1])
    envs.close()


def test_list_of_seeds_must_be_consecutive():
    envs = lvmdrive.DrivingVectorEnv(2, obs_mode="state")
    _, info = envs.reset(seed=[7, 8])
    assert list(info["seed"]) == [7, 8]
    try:
        envs.reset(seed=[7, 9])
    except ValueError as e:
        assert "base + i" in str(e)
    else:
        raise AssertionError("non-consecutive seeds were accepted")
    envs.close()
