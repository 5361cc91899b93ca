"""Gymnasium's own env checker on every shipped scenario, camera and state observations."""

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env

import lvmdrive

# What the checker says of every env of this kind, by design: the state's entries have no
# natural bounds, and the physical action box is the scenario's [-4, 2] x [-0.4, 0.4].
EXPECTED_WARNINGS = (
    "A Box observation space minimum value is -infinity",
    "A Box observation space maximum value is infinity",
    "For Box action spaces, we recommend using a symmetric and normalized space",
)


def test_every_shipped_scenario_is_registered():
    ids = lvmdrive.env_ids()
    names = lvmdrive.scenario_names()
    assert len(ids) == len(names) >= 7
    assert "lvmdrive/ring-v1" in ids
    for name in names:
        assert f"lvmdrive/{lvmdrive.scenario_info(name)['id']}" in ids


@pytest.mark.parametrize("obs_mode", ["image", "state"])
@pytest.mark.parametrize("env_id", lvmdrive.env_ids())
def test_check_env_passes(env_id, obs_mode):
    env = gym.make(env_id, obs_mode=obs_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    unexpected = [
        str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED_WARNINGS)
    ]
    assert unexpected == []


def test_check_env_passes_with_normalised_actions_and_both_observations():
    env = gym.make("lvmdrive/ring-v1", obs_mode="both", actions="normalised")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    env.close()
    messages = [str(w.message) for w in caught]
    # A normalised box draws no advice on the action space.
    assert not any(EXPECTED_WARNINGS[2] in m for m in messages)
    assert all(any(e in m for e in EXPECTED_WARNINGS) for m in messages)
