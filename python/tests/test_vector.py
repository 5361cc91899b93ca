"""The Rust vector env against N single envs in Gymnasium's SyncVectorEnv, step for step.

Everything is compared bit for bit, the camera images included: every camera of a batch is
drawn at the same pixel coordinates as a lone env's.
"""

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import batch_space

import lvmdrive
from conftest import scenario_text, with_max_steps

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


def assert_same_obs(x, y, when):
    """One env's observation, bit for bit (a dict of image and state, or one array)."""
    if isinstance(x, dict):
        assert x.keys() == y.keys(), f"final_obs keys differ at {when}"
        for k in x:
            assert data_equivalence(x[k], y[k], exact=True), f"final_obs[{k!r}] differs at {when}"
    else:
        assert data_equivalence(x, y, exact=True), f"final_obs differs at {when}"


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


@pytest.fixture
def stalling_ring(tmp_path):
    """25-step episodes starting at 8 m/s, where a car below 7.5 m/s for 0.25 s stalls: one
    that brakes ends its episode steps before the others reach the time limit."""
    text = scenario_text("ring")
    for key, value in [("start_speed_mps", "[8.0, 8.0]"), ("stall_speed_mps", "7.5"), ("stall_after_s", "0.25")]:
        text, n = re.subn(rf"(?m)^{key}\s*=.*$", f"{key} = {value}", text)
        assert n == 1, key
    path = tmp_path / "stalling-ring.toml"
    path.write_text(with_max_steps(text, 25))
    return str(path)


@pytest.mark.parametrize("obs_mode,repeat", [("both", 1), ("state", None)])
def test_same_step_autoreset_matches_sync_vector_env(stalling_ring, obs_mode, repeat):
    short_ring = stalling_ring
    vec = lvmdrive.DrivingVectorEnv(
        N, scenario=short_ring, obs_mode=obs_mode, action_repeat=repeat,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    sync = SyncVectorEnv(
        [
            lambda: lvmdrive.DrivingEnv(
                short_ring, obs_mode=obs_mode, episode_seed_stride=N, action_repeat=repeat
            )
            for _ in range(N)
        ],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    assert vec.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert_same_batch(vec.reset(seed=4), sync.reset(seed=4), ["obs", "info"], "reset")
    rng = np.random.default_rng(1)
    low, high = vec.single_action_space.low, vec.single_action_space.high
    ends = mixed = 0
    for t in range(60):
        # Env 0 brakes and stalls; the others drive on to the time limit.
        actions = rng.uniform(low, high, (N, 2))
        actions[0, 0] = low[0]
        actions[1:, 0] = rng.uniform(0.0, high[0], N - 1)
        a, b = vec.step(actions), sync.step(actions)
        info_a, info_b = a[4], b[4]
        ended = a[2] | a[3]
        assert ("final_obs" in info_a) == bool(ended.any()), f"final_obs present iff an end, step {t}"
        if ended.any():
            assert list(info_a["_final_obs"]) == list(ended)
            for i in range(N):
                if ended[i]:
                    assert info_a["final_info"]["ended"][i] is not None
                    assert info_a["ended"][i] is None and info_a["step"][i] == 0
                    assert_same_obs(info_a["final_obs"][i], info_b["final_obs"][i], f"step {t}")
                else:
                    assert info_a["final_obs"][i] is None
            info_a = {k: v for k, v in info_a.items() if k != "final_obs"}
            info_b = {k: v for k, v in info_b.items() if k != "final_obs"}
        assert_same_batch(a[:4] + (info_a,), b[:4] + (info_b,),
                          ["obs", "reward", "terminated", "truncated", "info"], f"step {t}")
        ends += int(ended.sum())
        mixed += int(0 < ended.sum() < N)
    assert ends >= 2 * N and mixed >= 1, (ends, mixed)
    vec.close()
    sync.close()


def test_autoreset_mode_takes_gymnasiums_enum_or_its_value_and_refuses_disabled():
    with pytest.raises(ValueError, match="autoreset_mode must be"):
        lvmdrive.DrivingVectorEnv(2, obs_mode="state", autoreset_mode=AutoresetMode.DISABLED)
    with pytest.raises(ValueError, match="'nextstep'"):
        lvmdrive.DrivingVectorEnv(2, obs_mode="state", autoreset_mode="nextstep")
    envs = gym.make_vec("lvmdrive/ring-v1", num_envs=2, obs_mode="state", autoreset_mode="SameStep")
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert lvmdrive.DrivingVectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    envs.close()


@pytest.mark.parametrize("actions", ["physical", "normalised"])
def test_batched_action_space_samples_what_gymnasiums_box_samples(actions):
    envs = lvmdrive.DrivingVectorEnv(4, obs_mode="state", actions=actions)
    box = batch_space(envs.single_action_space, 4)
    assert envs.action_space == box and isinstance(envs.action_space, gym.spaces.Box)
    envs.action_space.seed(3)
    box.seed(3)
    for _ in range(5):
        ours, theirs = envs.action_space.sample(), box.sample()
        assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs)
    with pytest.raises(gym.error.Error, match="mask"):
        envs.action_space.sample(mask=np.ones((4, 2), np.int8))
    envs.close()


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
