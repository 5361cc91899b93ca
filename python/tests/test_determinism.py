"""The same seed gives the same bytes; another seed gives other bytes."""

import hashlib
import struct

import numpy as np

import lvmdrive

STEPS = 1000


def rollout_digest(seed: int, steps: int = STEPS) -> tuple[str, int]:
    """SHA-256 of every image and state byte and every reward of `steps` steps under a fixed
    random action sequence (the same for every seed), resetting without a seed at each end."""
    env = lvmdrive.DrivingEnv("ring", obs_mode="both")
    actions = np.random.default_rng(7).uniform(env.action_space.low, env.action_space.high, (steps, 2))
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    episodes = 1
    for a in actions:
        h.update(obs["image"].tobytes())
        h.update(obs["state"].tobytes())
        obs, reward, terminated, truncated, _ = env.step(a)
        h.update(struct.pack("<d", reward))
        if terminated or truncated:
            obs, _ = env.reset()
            episodes += 1
    env.close()
    return h.hexdigest(), episodes


def test_same_seed_same_bytes_other_seed_other_bytes():
    a, episodes = rollout_digest(3)
    b, _ = rollout_digest(3)
    c, _ = rollout_digest(4)
    assert a == b
    assert a != c
    # The random actions end episodes, so resets without a seed are covered too.
    assert episodes > 1
