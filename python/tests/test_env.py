"""The single env's observations, info, actions and rendering."""

import gymnasium as gym
import numpy as np
import pytest

import lvmdrive


def test_observation_modes_and_spaces():
    image = lvmdrive.DrivingEnv("ring")
    obs, _ = image.reset(seed=2)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8 and obs in image.observation_space
    state = lvmdrive.DrivingEnv("ring", obs_mode="state")
    s, info = state.reset(seed=2)
    assert s.shape == (8,) and s.dtype == np.float32
    assert s[lvmdrive.STATE_NAMES.index("lateral_m")] == np.float32(info["lateral_error_m"])
    both = lvmdrive.DrivingEnv("ring", obs_mode="both")
    b, _ = both.reset(seed=2)
    assert set(b) == {"image", "state"}
    # The camera-less state env and the camera env see the same state.
    assert np.array_equal(b["image"], obs) and np.array_equal(b["state"], s)
    for e in (image, state, both):
        e.close()


def test_every_step_returns_new_arrays():
    env = lvmdrive.DrivingEnv("ring", obs_mode="both")
    first, info0 = env.reset(seed=0)
    second, _, _, _, info1 = env.step(np.zeros(2))
    for key in ("image", "state"):
        assert not np.shares_memory(first[key], second[key])
        assert first[key].flags.owndata or first[key].base is not second[key].base
    assert info0["reward_terms"] is not info1["reward_terms"]
    env.close()


def test_info_holds_reward_terms_lateral_error_and_how_the_episode_ended():
    # One simulator step per call: the reward is that step's terms.
    env = lvmdrive.DrivingEnv("ring", obs_mode="state", action_repeat=1)
    _, info = env.reset(seed=4)
    assert info["ended"] is None and info["step"] == 0 and info["seed"] == 4
    _, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
    terms = info["reward_terms"]
    assert set(terms) == {"alive", "lateral", "heading", "yaw_rate", "slip", "speed", "steer", "accel"}
    penalties = sum(v for k, v in terms.items() if k != "alive")
    assert reward == pytest.approx(max(terms["alive"] - penalties, 0.0))
    assert terms["lateral"] == pytest.approx(0.2 * info["lateral_error_m"] ** 2)
    assert not (terminated or truncated) and info["ended"] is None
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.4]))
    assert terminated and info["ended"] in ("off_road", "collision")
    env.close()


def test_time_limit_is_the_only_truncation(short_ring):
    env = lvmdrive.DrivingEnv(short_ring, obs_mode="state", action_repeat=1)
    policy = lvmdrive.ScriptedPolicy("lane-follow", short_ring)
    _, info = env.reset(seed=0)
    for step in range(1, 26):
        _, _, terminated, truncated, info = env.step(policy.act(info))
        assert not terminated
        assert truncated == (step == 25)
    assert info["ended"] == "time_limit"
    env.close()


# The map's own test values (sim/src/action_scale.rs): normalised -> physical on the ring.
HARNESS_MAP = [
    ((-1.0, 1.0), (-4.0, 0.4)),
    ((0.0, 0.0), (0.0, 0.0)),
    ((0.25, -0.5), (0.5, -0.2)),
    ((-0.25, 0.0), (-1.0, 0.0)),
    ((1.0, 0.0), (2.0, 0.0)),
]


@pytest.mark.parametrize("normalised,physical", HARNESS_MAP)
def test_normalised_actions_follow_the_harness_mapping(normalised, physical):
    # The applied action reaches the command after the rate limits: step until it settles.
    env = lvmdrive.DrivingEnv("ring", obs_mode="state", actions="normalised")
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(np.array(normalised))
    assert (info["applied_accel_mps2"], info["applied_steer_rad"]) == pytest.approx(physical)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    # The policies give normalised actions too, the inverse map of the harness.
    policy = lvmdrive.ScriptedPolicy("random", "ring", actions="normalised")
    assert np.all(np.abs(policy.act(info)) <= 1.0)
    env.close()


def test_physical_action_space_is_the_scenarios_bounds():
    env = lvmdrive.DrivingEnv("ring")
    assert np.allclose(env.action_space.low, [-4.0, -0.4])
    assert np.allclose(env.action_space.high, [2.0, 0.4])
    env.close()


def test_rgb_array_render_is_the_camera_scaled_up():
    env = gym.make("lvmdrive/ring-v1", render_mode="rgb_array", render_scale=3)
    obs, _ = env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (192, 192, 3) and frame.dtype == np.uint8
    assert np.array_equal(frame[::3, ::3], obs)
    env.close()
    # A state-only env renders its camera on demand: the same picture.
    state = lvmdrive.DrivingEnv("ring", obs_mode="state", render_mode="rgb_array")
    state.reset(seed=1)
    assert np.array_equal(state.render(), np.repeat(np.repeat(obs, 4, 0), 4, 1))
    state.close()
