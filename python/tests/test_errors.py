"""Each bad input raises the documented exception with a clear message; none crashes."""

import subprocess

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import NameNotFound, ResetNeeded, VersionNotFound

import lvmdrive
from conftest import bench_path, scenario_text


@pytest.fixture
def env():
    e = lvmdrive.DrivingEnv("ring", obs_mode="state")
    e.reset(seed=0)
    yield e
    e.close()


@pytest.mark.parametrize("action", [np.zeros(3), np.zeros((1, 2)), np.zeros(()), [0.0]])
def test_wrong_action_shape_is_a_value_error(env, action):
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(action)


@pytest.mark.parametrize(
    "action", [np.zeros(2, dtype=np.int64), np.array([True, False]), ["a", "b"], "go", None]
)
def test_wrong_action_dtype_is_a_type_error(env, action):
    with pytest.raises(TypeError, match="float32 or float64"):
        env.step(action)


@pytest.mark.parametrize("actions", ["physical", "normalised"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_is_a_value_error(actions, bad):
    e = lvmdrive.DrivingEnv("ring", obs_mode="state", actions=actions)
    e.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        e.step(np.array([0.0, bad]))
    # The env is untouched and still usable.
    e.step(np.zeros(2))
    e.close()


def drive_off_the_road(e):
    for _ in range(2000):
        _, _, terminated, truncated, info = e.step(np.array([2.0, 0.4]))
        if terminated or truncated:
            return info
    raise AssertionError("full steering never ended the episode")


def test_step_after_the_episode_ended_needs_a_reset(env):
    info = drive_off_the_road(env)
    assert info["ended"] in ("off_road", "collision")
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(np.zeros(2))
    env.reset()
    env.step(np.zeros(2))


def test_step_after_the_end_needs_a_reset_through_gym_make_too():
    e = gym.make("lvmdrive/ring-v1", obs_mode="state")
    e.reset(seed=0)
    drive_off_the_road(e)
    with pytest.raises(ResetNeeded):
        e.step(np.zeros(2, np.float32))
    e.close()


def test_step_before_reset_needs_a_reset():
    e = lvmdrive.DrivingEnv("ring", obs_mode="state")
    with pytest.raises(ResetNeeded):
        e.step(np.zeros(2))
    e.close()


def test_bad_scenario_file_gives_the_cli_message(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(scenario_text("ring").replace("radius_m = 50.0", "radius_m = -50.0"))
    with pytest.raises(lvmdrive.ScenarioError) as raised:
        lvmdrive.DrivingEnv(str(path))
    message = str(raised.value)
    assert str(path) in message and "road.radius_m" in message
    cli = subprocess.run(
        [bench_path(), "scenarios", "validate", str(path)], capture_output=True, text=True
    )
    assert cli.returncode != 0
    assert message in cli.stderr
    # A ScenarioError is a ValueError, and gym.make passes it through.
    with pytest.raises(ValueError, match="radius_m"):
        gym.make("lvmdrive/ring-v1", scenario=str(path))


def test_unparsable_scenario_file_names_the_line(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text(scenario_text("ring").replace("lanes = 2", "lanes = 2\nlane_count = 2"))
    with pytest.raises(lvmdrive.ScenarioError, match=rf"{path}:\d+: .*lane_count"):
        lvmdrive.DrivingEnv(str(path))


def test_unknown_ids_and_names():
    with pytest.raises(NameNotFound):
        gym.make("lvmdrive/no-such-road-v1")
    with pytest.raises(VersionNotFound):
        gym.make("lvmdrive/ring-v7")
    with pytest.raises(lvmdrive.ScenarioError, match="unknown scenario `no-such-road`.*ring"):
        lvmdrive.DrivingEnv("no-such-road")


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"actions": "metric"}, "actions"),
        ({"render_mode": "human"}, "render_mode"),
        ({"render_scale": 0}, "render_scale"),
        ({"episode_seed_stride": 0}, "episode_seed_stride"),
        ({"action_repeat": 0}, "action_repeat"),
        ({"action_repeat": 2**32}, "action_repeat"),
    ],
)
def test_bad_constructor_arguments_are_value_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lvmdrive.DrivingEnv("ring", **kwargs)


def test_bad_seeds_and_options(env):
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=2**63)
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed=1.5)
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"start": 3})


def test_vector_env_rejects_bad_batches_and_stays_usable():
    envs = lvmdrive.DrivingVectorEnv(2, obs_mode="state")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        envs.step(np.zeros(2))
    with pytest.raises(TypeError, match="float"):
        envs.step(np.zeros((2, 2), dtype=np.int32))
    with pytest.raises(ValueError, match="env 1"):
        envs.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))
    _, _, _, _, info = envs.step(np.zeros((2, 2)))
    assert list(info["step"]) == [lvmdrive.DEFAULT_ACTION_REPEAT] * 2
    with pytest.raises(ValueError, match="num_envs"):
        lvmdrive.DrivingVectorEnv(0)
    envs.close()


def test_closed_env_raises(env):
    env.close()
    env.close()  # closing twice is allowed
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(2))


def test_render_without_render_mode_warns_and_returns_none(env):
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
